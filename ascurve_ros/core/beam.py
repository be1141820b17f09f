"""
Exact response of the damped flexible beam to a whole planned move (both phases).

The beam's relative coordinate obeys ``x2'' + 2 zeta wn x2' + wn^2 x2 = -x1''`` where ``x1''``
is the base acceleration of the planned move: piecewise linear (constant jerk per segment, with
steps between segments when ``beta = 0``). On each segment the forced solution is linear in
time, so its acceleration is zero and the tip acceleration ``x2''`` is a pure damped sinusoid
``exp(-sigma s) (A cos(wd s) + B sin(wd s))`` of the time ``s`` into the segment. The module
carries the state ``(x2, x2')`` across the segment boundaries in closed form and keeps
``(A, B)`` per segment, which gives the response at any instant, the residual envelope after
the move and the exact settling instant (no ODE integrator, no grid).
"""

from dataclasses import dataclass
import math

import numpy as np

from .validation import AscurveValueError, check_damping, check_positive

#: Phases of the move whose base acceleration drives the beam (superposition: the responses
#: of ``'acceleration'`` and ``'deceleration'`` add up to ``'both'``).
PHASES = ('both', 'acceleration', 'deceleration')


@dataclass(frozen=True)
class Beam:
    """
    A lightly damped flexible beam on the moving base (one vibratory mode).

    Attributes
    ----------
    natural_frequency_hz : float
        Undamped natural frequency ``fn`` [Hz], > 0.
    damping_ratio : float
        Damping ratio ``zeta`` in [0, 0.99].

    Examples
    --------
    >>> b = Beam(15.87, 0.015)
    >>> round(b.wn, 2), round(b.wd, 2)
    (99.71, 99.7)

    """

    natural_frequency_hz: float
    damping_ratio: float = 0.0

    def __post_init__(self):
        """Validate the parameters."""
        object.__setattr__(self, 'natural_frequency_hz',
                           check_positive('natural_frequency_hz', self.natural_frequency_hz))
        object.__setattr__(self, 'damping_ratio',
                           check_damping('damping_ratio', self.damping_ratio))

    @property
    def wn(self):
        """Undamped natural angular frequency [rad/s]."""
        return 2.0 * math.pi * self.natural_frequency_hz

    @property
    def sigma(self):
        """Decay rate ``zeta wn`` [1/s]."""
        return self.damping_ratio * self.wn

    @property
    def wd(self):
        """Damped angular frequency ``wn sqrt(1 - zeta^2)`` [rad/s]."""
        return self.wn * math.sqrt(1.0 - self.damping_ratio ** 2)


def _free(beam, x0, v0, s):
    """Propagate the unforced beam by ``s`` seconds in closed form."""
    sig, wd, wn = beam.sigma, beam.wd, beam.wn
    e = math.exp(-sig * s)
    c, sn = math.cos(wd * s), math.sin(wd * s)
    x = e * (x0 * c + (v0 + sig * x0) / wd * sn)
    v = e * (v0 * c - (wn * wn * x0 + sig * v0) / wd * sn)
    return x, v


def _segments(profile, phase):
    """Return the base-acceleration segments of a move driving the beam in the given phase."""
    if phase not in PHASES:
        raise AscurveValueError('phase must be one of %s, got %r' % (', '.join(PHASES), phase))
    t0 = np.asarray(profile.t0, dtype=float)
    dur = np.asarray(profile.durations, dtype=float)
    a0 = np.array(profile.a0, dtype=float)
    jerk = np.array(profile.jerk, dtype=float)
    # An infinite jerk (beta = 0) acts over a zero-length segment: the step it makes is already
    # in the next segment's a0, so the segment itself contributes nothing.
    jerk[dur <= 0.0] = 0.0
    if phase == 'acceleration':
        a0[3:] = 0.0
        jerk[3:] = 0.0
    elif phase == 'deceleration':
        a0[:4] = 0.0
        jerk[:4] = 0.0
    return t0, dur, a0, jerk


class _Response:
    """
    Piecewise damped-sinusoid description of the tip acceleration of one move.

    Piece ``i`` starts at ``starts[i]`` (the last piece, the free vibration after the move,
    never ends) and there ``tip(s) = exp(-sigma s) (A[i] cos(wd s) + B[i] sin(wd s))``.
    """

    def __init__(self, profile, beam, phase='both'):
        if not isinstance(beam, Beam):
            raise AscurveValueError('beam must be a Beam, got %r' % (beam,))
        t0, dur, a0, jerk = _segments(profile, phase)
        self.beam = beam
        self.duration = float(profile.duration)
        self.amax = float(profile.amax)
        wn2 = beam.wn ** 2
        sig, wd = beam.sigma, beam.wd
        keep = dur > 0.0
        starts, lengths, coef_a, coef_b, base0, base_j = [], [], [], [], [], []
        x, v = 0.0, 0.0
        for ts, length, a, j in zip(t0[keep], dur[keep], a0[keep], jerk[keep]):
            # Forced solution of x'' + 2 sig x' + wn^2 x = -(a + j s): xp = c0 + c1 s.
            c1 = -j / wn2
            c0 = (-a - 2.0 * sig * c1) / wn2
            xh, vh = x - c0, v - c1
            self._append(starts, lengths, coef_a, coef_b, ts, length, xh, vh)
            base0.append(a)
            base_j.append(j)
            xh, vh = _free(beam, xh, vh, length)
            x, v = xh + c0 + c1 * length, vh + c1
        self._append(starts, lengths, coef_a, coef_b, self.duration, math.inf, x, v)
        base0.append(0.0)
        base_j.append(0.0)
        self.starts = np.array(starts)
        self.lengths = np.array(lengths)
        self.coef_a = np.array(coef_a)
        self.coef_b = np.array(coef_b)
        self.base0 = np.array(base0)
        self.base_j = np.array(base_j)
        self.end_state = (x, v)
        self.sigma, self.wd = sig, wd

    def _append(self, starts, lengths, coef_a, coef_b, ts, length, xh, vh):
        """Record one piece from the homogeneous state at its start."""
        beam = self.beam
        wn2, sig = beam.wn ** 2, beam.sigma
        acc = -wn2 * xh - 2.0 * sig * vh
        jrk = -wn2 * vh - 2.0 * sig * acc
        starts.append(float(ts))
        lengths.append(float(length))
        coef_a.append(acc)
        coef_b.append((jrk + sig * acc) / beam.wd)

    def piece_values(self, i, s):
        """Evaluate piece ``i`` at times ``s`` into it."""
        s = np.asarray(s, dtype=float)
        return np.exp(-self.sigma * s) * (self.coef_a[i] * np.cos(self.wd * s)
                                          + self.coef_b[i] * np.sin(self.wd * s))

    def evaluate(self, t):
        """Return base and tip acceleration at the move times ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(self.starts, t, side='right') - 1
        before = idx < 0
        idx = np.clip(idx, 0, len(self.starts) - 1)
        s = np.where(before, 0.0, t - self.starts[idx])
        tip = np.exp(-self.sigma * s) * (self.coef_a[idx] * np.cos(self.wd * s)
                                         + self.coef_b[idx] * np.sin(self.wd * s))
        base = self.base0[idx] + self.base_j[idx] * s
        tip = np.where(before, 0.0, tip)
        base = np.where(before, 0.0, base)
        return base, tip


def tip_response(profile, beam, t, phase='both'):
    """
    Return the base and beam-tip acceleration of a planned move at the given times (exact).

    Parameters
    ----------
    profile : MoveProfile
        Planned move; the beam is at rest relative to the base before it starts.
    beam : Beam
        The beam.
    t : array_like
        Times from the move's start [s] (any, before or after the move).
    phase : str
        ``'both'`` (the physical response), or only the ``'acceleration'`` / ``'deceleration'``
        phase's base motion driving the beam (superposition; the paper's eq. (9) is the
        ``'deceleration'`` response on an undamped beam).

    Returns
    -------
    base_acc : float or numpy.ndarray
        Base acceleration ``x1''`` (right-continuous at the steps of a trapezoid).
    tip_acc : float or numpy.ndarray
        Tip acceleration relative to the base ``x2''``.

    Examples
    --------
    >>> import numpy as np
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> base, tip = tip_response(move, Beam(15.87, 0.015), np.array([0.0, 1.0]))
    >>> tip.round(4)
    array([0.    , 0.1428])

    """
    resp = _Response(profile, beam, phase)
    scalar = np.ndim(t) == 0
    base, tip = resp.evaluate(np.atleast_1d(np.asarray(t, dtype=float)))
    if scalar:
        return float(base[0]), float(tip[0])
    return base, tip


@dataclass(frozen=True)
class Residual:
    """
    Free vibration left in the beam when the move ends.

    Attributes
    ----------
    amplitude : float
        Envelope amplitude of the tip acceleration at the end of the move [m/s^2] (after it,
        ``tip = amplitude exp(-zeta wn s) cos(wd s - phase_rad)``).
    a_star : float
        ``amplitude / amax`` (comparable with eq. (12)).
    end_time : float
        Duration of the move [s].
    phase_rad : float
        Phase of the free vibration at the end of the move [rad].
    tip_acc : float
        Tip acceleration at the end of the move [m/s^2].
    x2 : float
        Relative position of the tip at the end [m].
    x2_dot : float
        Relative velocity of the tip at the end [m/s].

    """

    amplitude: float
    a_star: float
    end_time: float
    phase_rad: float
    tip_acc: float
    x2: float
    x2_dot: float


def residual(profile, beam, phase='both'):
    """
    Return the residual vibration of the beam after a planned move (exact, with damping).

    Parameters
    ----------
    profile : MoveProfile
        Planned move.
    beam : Beam
        The beam.
    phase : str
        One of :data:`PHASES` (see :func:`tip_response`).

    Returns
    -------
    Residual
        Envelope amplitude at the end of the move and ``a* = amplitude / amax``.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> round(residual(move, Beam(15.87, 0.015)).a_star, 4)
    0.0211

    """
    resp = _Response(profile, beam, phase)
    a, b = resp.coef_a[-1], resp.coef_b[-1]
    amp = math.hypot(a, b)
    return Residual(amplitude=amp, a_star=amp / resp.amax, end_time=resp.duration,
                    phase_rad=math.atan2(b, a), tip_acc=a, x2=resp.end_state[0],
                    x2_dot=resp.end_state[1])


@dataclass(frozen=True)
class Settling:
    """
    When the tip acceleration last leaves the tolerance band.

    Attributes
    ----------
    settling_time_s : float
        Time after the move's end at which ``|tip_acc|`` last equals the tolerance (0 if it
        stays inside after the end; ``inf`` if an undamped beam never settles).
    settled_at_s : float
        The same instant counted from the move's start (0 if the band is never left).
    tolerance : float
        The tolerance [m/s^2].

    """

    settling_time_s: float
    settled_at_s: float
    tolerance: float


def _last_outside(resp, i, tol):
    """Return the last time into piece ``i`` at which ``|tip| >= tol``, or None."""
    # The piece is ``f(s) = R exp(-sigma s) cos(wd s - phi)``. Its extrema are at
    # ``wd s - phi = n pi - psi`` with ``tan psi = sigma / wd`` and ``|f| = R cos(psi)
    # exp(-sigma s)`` there, decreasing with ``n``; from an extremum to the next zero ``|f|``
    # decreases monotonically, so the last crossing is bracketed exactly and found with Brent's
    # method (absolute tolerance 1e-13 s).
    from scipy.optimize import brentq  # on first use (see ascurve_ros.core)
    a, b = resp.coef_a[i], resp.coef_b[i]
    length = resp.lengths[i]
    sig, wd = resp.sigma, resp.wd
    r = math.hypot(a, b)
    if r == 0.0:
        return None
    phi = math.atan2(b, a)
    psi = math.atan2(sig, wd)
    peak = r * math.cos(psi)

    def excess(s):
        return abs(float(resp.piece_values(i, s))) - tol

    if math.isfinite(length) and excess(length) >= 0.0:
        return length
    if peak >= tol:
        if sig == 0.0 and not math.isfinite(length):
            return math.inf
        horizon = length if sig == 0.0 else min(length, math.log(peak / tol) / sig)
        n_lo = math.ceil((psi - phi) / math.pi)
        n_hi = math.floor((wd * horizon + psi - phi) / math.pi)
        # Step back over an extremum that rounding put a hair past the horizon.
        for n in range(n_hi, max(n_lo, n_hi - 2) - 1, -1):
            s_peak = (n * math.pi - psi + phi) / wd
            if s_peak <= length and excess(s_peak) >= 0.0:
                right = min(((n + 0.5) * math.pi + phi) / wd, length)
                return brentq(excess, s_peak, right, xtol=1e-13)
    # No extremum outside the band: |f| can only be decreasing from the start to a zero.
    e0 = excess(0.0)
    if e0 < 0.0:
        return None
    n0 = math.ceil(-0.5 - phi / math.pi)
    right = min(((n0 + 0.5) * math.pi + phi) / wd, length)
    if e0 == 0.0 or right <= 0.0:
        return 0.0
    return brentq(excess, 0.0, right, xtol=1e-13)


def settling(profile, beam, tol):
    """
    Return the last instant at which the tip acceleration magnitude reaches ``tol`` (exact).

    Parameters
    ----------
    profile : MoveProfile
        Planned move.
    beam : Beam
        The beam.
    tol : float
        Tolerance on ``|x2''|`` [m/s^2], > 0 (paper: 0.1).

    Returns
    -------
    Settling
        The instant after the move's end and from its start.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> s = settling(move, Beam(14.28, 0.015), 0.1)
    >>> round(float(s.settling_time_s), 3), round(float(s.settled_at_s), 3)
    (0.452, 2.55)

    """
    tol = check_positive('tol', tol)
    resp = _Response(profile, beam)
    for i in range(len(resp.starts) - 1, -1, -1):
        s = _last_outside(resp, i, tol)
        if s is not None:
            last = resp.starts[i] + s
            return Settling(settling_time_s=max(0.0, last - resp.duration),
                            settled_at_s=float(last), tolerance=tol)
    return Settling(settling_time_s=0.0, settled_at_s=0.0, tolerance=tol)
