"""
Input shapers (ZV, ZVD, EI) and the piecewise-constant-jerk motions they produce.

An input shaper is a train of impulses ``A_i`` at times ``T_i`` with ``sum(A_i) = 1``.
Convolving a planned motion with it gives the sum of delayed, scaled copies of the motion:
the shaped stage position is ``sum_i A_i p(t - T_i)``.  When the base motion has piecewise
constant jerk (every :class:`~ascurve_ros.core.profile.MoveProfile`, and Ruckig's
trajectories), so has the shaped motion, with more segments.  :class:`SegmentedMotion` holds
such a motion with the same segment fields and the same ``sample(t)`` as a ``MoveProfile``,
so the exact beam model can evaluate a shaped move like any planned one.

Shaper formulas, with ``K = exp(-zeta pi / sqrt(1 - zeta^2))`` and
``Td = 1 / (f sqrt(1 - zeta^2))`` (the damped period):

- ZV:  amplitudes ``[1, K]``, times ``[0, Td/2]``;
- ZVD: amplitudes ``[1, 2K, K^2]``, times ``[0, Td/2, Td]``;
- EI (vibration tolerance ``V``): amplitudes ``[(1+V)/4, (1-V)/2 K, (1+V)/4 K^2]``, times
  ``[0, Td/2, Td]``; for ``zeta = 0`` this is the published undamped EI shaper, with damping
  the ``K`` weights are the usual first-order correction;

each normalised so that the amplitudes sum to 1.
"""

from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np

from .validation import AscurveValueError, check_damping, check_positive, check_range

# Breakpoints of a shaped motion closer than this are merged [s].
_TIME_EPS = 1e-12


@dataclass(frozen=True)
class Shaper:
    """
    An input shaper: impulse amplitudes and times.

    Parameters
    ----------
    name : str
        Short name (``'zv'``, ``'zvd'``, ``'ei'``).
    amplitudes : numpy.ndarray
        Impulse amplitudes, positive, summing to 1.
    times : numpy.ndarray
        Impulse times [s], increasing, the first one 0.
    frequency_hz : float
        Design (model) natural frequency [Hz].
    damping_ratio : float
        Design damping ratio.

    """

    name: str
    amplitudes: np.ndarray
    times: np.ndarray
    frequency_hz: float
    damping_ratio: float

    @property
    def duration(self):
        """
        Time from the first to the last impulse, added to every shaped move [s].

        Returns
        -------
        float
            ``times[-1]``.

        """
        return float(self.times[-1])


def _damped_constants(frequency_hz, damping_ratio):
    """Validate a design point and return ``K`` and the damped period ``Td``."""
    f = check_positive('frequency_hz', frequency_hz)
    z = check_damping('damping_ratio', damping_ratio)
    root = math.sqrt(1.0 - z * z)
    return math.exp(-z * math.pi / root), 1.0 / (f * root)


def _make(name, raw_amplitudes, times, frequency_hz, damping_ratio):
    """Build a :class:`Shaper` with its amplitudes normalised to sum 1."""
    a = np.asarray(raw_amplitudes, dtype=float)
    return Shaper(name, a / a.sum(), np.asarray(times, dtype=float), float(frequency_hz),
                  float(damping_ratio))


def zv(frequency_hz, damping_ratio=0.0):
    """
    Zero-vibration shaper: two impulses half a damped period apart.

    Parameters
    ----------
    frequency_hz : float
        Design natural frequency [Hz], > 0.
    damping_ratio : float, optional
        Design damping ratio in [0, 0.99], default 0.

    Returns
    -------
    Shaper
        The ZV shaper.

    """
    k, td = _damped_constants(frequency_hz, damping_ratio)
    return _make('zv', [1.0, k], [0.0, td / 2.0], frequency_hz, damping_ratio)


def zvd(frequency_hz, damping_ratio=0.0):
    """
    Zero-vibration-and-derivative shaper: three impulses over one damped period.

    Parameters
    ----------
    frequency_hz : float
        Design natural frequency [Hz], > 0.
    damping_ratio : float, optional
        Design damping ratio in [0, 0.99], default 0.

    Returns
    -------
    Shaper
        The ZVD shaper.

    """
    k, td = _damped_constants(frequency_hz, damping_ratio)
    return _make('zvd', [1.0, 2.0 * k, k * k], [0.0, td / 2.0, td], frequency_hz,
                 damping_ratio)


def ei(frequency_hz, damping_ratio=0.0, tolerance=0.05):
    """
    Extra-insensitive shaper: residual ``tolerance`` at the design frequency, wide band.

    Parameters
    ----------
    frequency_hz : float
        Design natural frequency [Hz], > 0.
    damping_ratio : float, optional
        Design damping ratio in [0, 0.99], default 0.
    tolerance : float, optional
        Vibration tolerance ``V`` in (0, 0.5], default 0.05.

    Returns
    -------
    Shaper
        The EI shaper.

    """
    v = check_range('tolerance', tolerance, 0.0, 0.5)
    if v == 0.0:
        raise AscurveValueError('tolerance must be in (0, 0.5], got 0.0')
    k, td = _damped_constants(frequency_hz, damping_ratio)
    return _make('ei', [(1.0 + v) / 4.0, (1.0 - v) / 2.0 * k, (1.0 + v) / 4.0 * k * k],
                 [0.0, td / 2.0, td], frequency_hz, damping_ratio)


SHAPERS = {'zv': zv, 'zvd': zvd, 'ei': ei}


def make_shaper(name, frequency_hz, damping_ratio=0.0):
    """
    Build a shaper by name.

    Parameters
    ----------
    name : str
        One of ``'zv'``, ``'zvd'``, ``'ei'``.
    frequency_hz : float
        Design natural frequency [Hz].
    damping_ratio : float, optional
        Design damping ratio, default 0.

    Returns
    -------
    Shaper
        The shaper.

    Raises
    ------
    AscurveValueError
        For an unknown name.

    Examples
    --------
    >>> zvd = make_shaper('zvd', 15.87)
    >>> zvd.amplitudes.tolist(), round(zvd.duration, 4)
    ([0.25, 0.5, 0.25], 0.063)

    """
    if name not in SHAPERS:
        raise AscurveValueError('shaper must be one of %s, got %r' % (sorted(SHAPERS), name))
    return SHAPERS[name](frequency_hz, damping_ratio)


def shaper_vibration(shaper, frequency_hz, damping_ratio=None):
    """
    Percentage residual vibration of a shaper on a mode (impulse-response ratio).

    The residual amplitude of the mode after the shaped impulse train, divided by that after
    a single unit impulse, both measured at the last impulse.

    Parameters
    ----------
    shaper : Shaper
        The shaper.
    frequency_hz : float or array_like
        True natural frequency of the mode [Hz], > 0.
    damping_ratio : float, optional
        True damping ratio; default the shaper's design damping.

    Returns
    -------
    numpy.ndarray or float
        ``V`` in [0, 1] (a float for a scalar frequency).

    """
    z = shaper.damping_ratio if damping_ratio is None else check_damping(
        'damping_ratio', damping_ratio)
    f = np.asarray(frequency_hz, dtype=float)
    if not np.all(np.isfinite(f) & (f > 0)):
        raise AscurveValueError('frequency_hz must be finite and > 0, got %r' % (frequency_hz,))
    wn = 2.0 * np.pi * f[..., None]
    wd = wn * math.sqrt(1.0 - z * z)
    t = shaper.times
    weight = shaper.amplitudes * np.exp(-z * wn * (t[-1] - t))
    c = np.sum(weight * np.cos(wd * t), axis=-1)
    s = np.sum(weight * np.sin(wd * t), axis=-1)
    v = np.hypot(c, s)
    return float(v) if v.ndim == 0 else v


class ShaperInsensitivity(NamedTuple):
    """Band of frequency ratios (true / design) around 1 where the residual is within tol."""

    width: float
    low: float
    high: float


def shaper_insensitivity(shaper, tol=0.05, damping_ratio=None, span=0.9):
    """
    Width of the contiguous band of frequency ratios around 1 with vibration ``<= tol``.

    Parameters
    ----------
    shaper : Shaper
        The shaper.
    tol : float, optional
        Vibration tolerance, default 0.05.
    damping_ratio : float, optional
        True damping ratio; default the shaper's design damping.
    span : float, optional
        Largest distance of a band edge from 1 searched, default 0.9.

    Returns
    -------
    ShaperInsensitivity
        ``(width, low, high)`` in ratios of the design frequency; all 0 (low = high = 1)
        when the design frequency itself is outside the tolerance.

    Examples
    --------
    >>> round(shaper_insensitivity(make_shaper('zvd', 15.87)).width, 3)
    0.287

    """
    tol = check_positive('tol', tol)
    f0 = shaper.frequency_hz
    # A shaper designed for exactly ``tol`` at the design point (EI) touches the limit there:
    # allow rounding-level slack so that point counts as inside.
    limit = tol * (1.0 + 1e-9)

    def excess(r):
        return shaper_vibration(shaper, r * f0, damping_ratio) - limit

    if excess(1.0) > 0:
        return ShaperInsensitivity(0.0, 1.0, 1.0)
    from scipy.optimize import brentq  # on first use (see ascurve_ros.core)
    step = 1e-3
    edges = []
    for sign in (-1.0, 1.0):
        r = 1.0 + sign * np.arange(1, int(span / step) + 1) * step
        out = np.nonzero(excess(r) > 0)[0]
        if out.size == 0:
            edges.append(1.0 + sign * span)
            continue
        i = out[0]
        inside = 1.0 if i == 0 else r[i - 1]
        edges.append(brentq(excess, inside, r[i], xtol=1e-12))
    low, high = edges
    return ShaperInsensitivity(float(high - low), float(low), float(high))


@dataclass(frozen=True)
class SegmentedMotion:
    """
    A rest-to-rest motion of piecewise constant jerk, with the ``MoveProfile`` segment fields.

    Segment ``k`` starts at ``t0[k]``, lasts ``durations[k]`` and starts in state
    ``(p0[k], v0[k], a0[k])`` with constant ``jerk[k]``; the acceleration may step between
    segments (a trapezoid).  Before 0 the motion is at ``start`` at rest, after ``duration``
    at ``target`` at rest.

    Parameters
    ----------
    start, target : float
        Start and end position [m].
    t0, durations, p0, v0, a0, jerk : numpy.ndarray
        Segment start times, lengths, initial states and jerks.
    vmax, amax : float
        Limits of the underlying plan (``amax`` normalises the residual, as for a profile).
    label : str
        What the motion is (e.g. ``'zvd * trapezoid'``).

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    >>> round(SegmentedMotion.from_profile(move).distance, 2)
    0.27

    """

    start: float
    target: float
    t0: np.ndarray
    durations: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    jerk: np.ndarray
    vmax: float
    amax: float
    label: str = ''
    case: str = field(default='segmented')

    @classmethod
    def from_segments(cls, start, durations, p0, v0, a0, jerk, vmax, amax, label=''):
        """
        Build a motion from per-segment lengths and states, dropping empty segments.

        Parameters
        ----------
        start : float
            Start position [m] (the motion ends where its last segment ends).
        durations, p0, v0, a0, jerk : array_like
            Segment lengths [s], initial position, velocity, acceleration and jerk.
        vmax, amax : float
            Limits of the underlying plan.
        label : str, optional
            Description.

        Returns
        -------
        SegmentedMotion
            The motion.

        """
        d = np.asarray(durations, dtype=float)
        if d.ndim != 1 or np.any(~np.isfinite(d)) or np.any(d < 0):
            raise AscurveValueError('durations must be finite and >= 0, got %r' % (durations,))
        arrays = [np.asarray(x, dtype=float) for x in (p0, v0, a0, jerk)]
        if any(x.shape != d.shape for x in arrays):
            raise AscurveValueError('segment arrays must all have shape %s' % (d.shape,))
        keep = d > 0
        t0 = np.concatenate([[0.0], np.cumsum(d)[:-1]])[keep] if d.size else d
        d = d[keep]
        p, v, a, j = (x[keep] for x in arrays)
        if d.size:
            target = float(_poly(p[-1], v[-1], a[-1], j[-1], d[-1])[0])
            # Re-base the start times on the kept segments (contiguous by construction).
            t0 = t0 - t0[0]
        else:
            target = float(start)
        return cls(float(start), target, t0, d, p, v, a, j, float(vmax), float(amax), label)

    @classmethod
    def from_profile(cls, profile, label=''):
        """
        Copy a planned move (anything with the ``MoveProfile`` segment fields).

        Parameters
        ----------
        profile : MoveProfile
            The planned move.
        label : str, optional
            Description.

        Returns
        -------
        SegmentedMotion
            The same motion, empty segments dropped.

        """
        m = cls.from_segments(profile.start, profile.durations, profile.p0, profile.v0,
                              profile.a0, profile.jerk, profile.vmax, profile.amax, label)
        # Keep the planned target exactly (the integrated end differs by rounding only).
        return cls(m.start, float(profile.target), m.t0, m.durations, m.p0, m.v0, m.a0,
                   m.jerk, m.vmax, m.amax, label)

    @property
    def duration(self):
        """
        Total motion time [s].

        Returns
        -------
        float
            End of the last segment (0 for an empty motion).

        """
        return float(self.t0[-1] + self.durations[-1]) if self.durations.size else 0.0

    @property
    def distance(self):
        """
        Signed distance [m].

        Returns
        -------
        float
            ``target - start``.

        """
        return self.target - self.start

    @property
    def direction(self):
        """
        Direction of the motion.

        Returns
        -------
        int
            +1 or -1 (+1 for an empty motion).

        """
        return -1 if self.distance < 0 else 1

    def _ends(self):
        """Return the state at the end of every segment."""
        return _poly(self.p0, self.v0, self.a0, self.jerk, self.durations)[:3]

    @property
    def peak_velocity(self):
        """
        Largest speed [m/s].

        Returns
        -------
        float
            Max of ``|v|`` over the motion (segment ends and interior extrema).

        """
        if not self.durations.size:
            return 0.0
        _, v1, _ = self._ends()
        cand = [np.abs(self.v0), np.abs(v1)]
        with np.errstate(divide='ignore', invalid='ignore'):
            tau = -self.a0 / self.jerk
        inside = np.isfinite(tau) & (tau > 0) & (tau < self.durations)
        if np.any(inside):
            _, vi, _, _ = _poly(self.p0[inside], self.v0[inside], self.a0[inside],
                                self.jerk[inside], tau[inside])
            cand.append(np.abs(vi))
        return float(max(np.max(c) for c in cand))

    @property
    def peak_accel(self):
        """
        Largest acceleration magnitude [m/s^2].

        Returns
        -------
        float
            Max of ``|a|`` (it is reached at a segment boundary).

        """
        if not self.durations.size:
            return 0.0
        _, _, a1 = self._ends()
        return float(max(np.max(np.abs(self.a0)), np.max(np.abs(a1))))

    @property
    def peak_jerk(self):
        """
        Largest jerk magnitude [m/s^3], ``inf`` if the acceleration steps anywhere.

        Returns
        -------
        float
            Max of ``|jerk|`` over segments, or ``inf`` for a step in acceleration.

        """
        if not self.durations.size:
            return 0.0
        _, _, a1 = self._ends()
        before = np.concatenate([[0.0], a1])
        after = np.concatenate([self.a0, [0.0]])
        scale = max(self.amax, 1e-300)
        if np.any(np.abs(after - before) > 1e-9 * scale):
            return math.inf
        return float(np.max(np.abs(self.jerk)))

    def sample(self, t):
        """
        Evaluate the motion exactly at time(s) ``t`` from its start.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].

        Returns
        -------
        tuple
            ``(p, v, a, j)``, floats for a scalar ``t``, arrays otherwise.

        """
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        p = np.full(tt.shape, self.start)
        v = np.zeros(tt.shape)
        a = np.zeros(tt.shape)
        j = np.zeros(tt.shape)
        if self.durations.size:
            p[tt >= self.duration] = self.target
            moving = (tt >= 0.0) & (tt < self.duration)
            tm = tt[moving]
            k = np.clip(np.searchsorted(self.t0, tm, side='right') - 1, 0, self.t0.size - 1)
            pk, vk, ak, jk = _poly(self.p0[k], self.v0[k], self.a0[k], self.jerk[k],
                                   tm - self.t0[k])
            p[moving], v[moving], a[moving], j[moving] = pk, vk, ak, jk
        if scalar:
            return float(p[0]), float(v[0]), float(a[0]), float(j[0])
        return p, v, a, j


def _poly(p0, v0, a0, j, dt):
    """Advance a constant-jerk state by ``dt``."""
    dt = np.asarray(dt, dtype=float)
    p = p0 + dt * (v0 + dt * (a0 / 2.0 + dt * j / 6.0))
    v = v0 + dt * (a0 + dt * j / 2.0)
    a = a0 + dt * j
    return np.asarray(p), np.asarray(v), np.asarray(a), np.broadcast_to(j, np.shape(a)) + 0.0


def shape(motion, shaper, label=None):
    """
    Convolve a planned motion with an input shaper.

    Parameters
    ----------
    motion : MoveProfile or SegmentedMotion
        The base rest-to-rest motion (anything with the ``MoveProfile`` segment fields).
    shaper : Shaper
        The shaper; its impulses delay and scale copies of the motion.
    label : str, optional
        Description; default ``'<shaper> * <motion label or case>'``.

    Returns
    -------
    SegmentedMotion
        ``sum_i A_i motion(t - T_i)``: same start and target, ``shaper.duration`` longer,
        accelerations never above the base motion's.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    >>> shaped = shape(SegmentedMotion.from_profile(move), make_shaper('zvd', 15.87))
    >>> round(shaped.duration - move.duration, 4)
    0.063

    """
    base = motion if isinstance(motion, SegmentedMotion) else SegmentedMotion.from_profile(
        motion)
    if label is None:
        label = '%s * %s' % (shaper.name, base.label or getattr(motion, 'case', 'motion'))
    amps = np.asarray(shaper.amplitudes, dtype=float)
    delays = np.asarray(shaper.times, dtype=float)
    if not (np.all(np.isfinite(amps)) and np.all(np.isfinite(delays)) and np.all(delays >= 0)):
        raise AscurveValueError('shaper amplitudes and times must be finite, times >= 0')
    if not math.isclose(float(amps.sum()), 1.0, rel_tol=0, abs_tol=1e-9):
        raise AscurveValueError('shaper amplitudes must sum to 1, got %r' % float(amps.sum()))
    if not base.durations.size:
        return SegmentedMotion(base.start, base.target, base.t0, base.durations, base.p0,
                               base.v0, base.a0, base.jerk, base.vmax, base.amax, label)
    local = np.concatenate([base.t0, [base.duration]])
    marks = np.sort((delays[:, None] + local[None, :]).ravel())
    keep = np.concatenate([[True], np.diff(marks) > _TIME_EPS])
    marks = marks[keep]
    starts, ends = marks[:-1], marks[1:]
    mids = 0.5 * (starts + ends)
    n = starts.size
    p = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    j = np.zeros(n)
    for amp, delay in zip(amps, delays):
        s_mid = mids - delay
        s_start = starts - delay
        before = s_mid < 0.0
        after = s_mid >= base.duration
        moving = ~(before | after)
        k = np.clip(np.searchsorted(base.t0, s_mid[moving], side='right') - 1, 0,
                    base.t0.size - 1)
        pk, vk, ak, jk = _poly(base.p0[k], base.v0[k], base.a0[k], base.jerk[k],
                               s_start[moving] - base.t0[k])
        p[before] += amp * base.start
        p[after] += amp * base.target
        p[moving] += amp * pk
        v[moving] += amp * vk
        a[moving] += amp * ak
        j[moving] += amp * jk
    # The shaped motion starts at the first impulse (time 0 of the result).
    origin = starts[0]
    return SegmentedMotion(base.start, base.target, starts - origin, ends - starts, p, v, a, j,
                           base.vmax, base.amax, label)
