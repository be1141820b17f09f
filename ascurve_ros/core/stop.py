"""
Stopping a running move: the earliest jerk-limited end whose deceleration is shaped for the beam.

A stop requested at time ``t_s`` into a move keeps the move's samples up to ``t_s`` and then
continues from the state there ``(p, v, a)`` (velocity and acceleration counted in the
direction of motion):

1. While the move still accelerates (``a > 0``), the acceleration is ramped down to zero with
   the move's own jerk, as the move's acceleration phase would (with ``beta = 0``: at once),
   which ends at the velocity ``v1 = v + a**2 / (2 J)``.
2. A deceleration pulse removes ``v1``: the acceleration ramps to ``-D`` in ``w1``, holds, and
   ramps back to zero, ``w1 + w2`` in all, ``D = v1 / w2``, jerk ``D / w1``.  The pulse is the
   convolution of two boxes of lengths ``w1`` and ``w2``, so its spectrum has zeros at the
   multiples of ``1 / w1`` and of ``1 / w2``: shaped for a beam of frequency ``fn``, both are
   integer multiples of ``1 / fn`` (the crater's double zero on the pole, as in an AS-curve's
   deceleration phase), the shortest such pair within the move's own limits: ``D`` at most
   ``amax`` (or the move's deceleration peak, where ``gamma < 1`` makes it higher) and a jerk
   no higher than the move's largest.  Unshaped (``fn`` None), the pulse is the time-optimal
   one within those limits.

The stop never reverses (the velocity stays of one sign) and ends at rest no farther than the
move's target, so inside any travel limits the move was inside.  When the shaped stop would
not end before the move does (short moves, or a stop during the move's own deceleration,
which is already shaped), the stop is the rest of the move.
"""

from dataclasses import dataclass, replace
import math

from ascurve_ros.core.validation import AscurveValueError, check_finite, check_positive
import numpy as np

#: What the stop does: decelerate now, finish the (already stopping) move, or nothing.
KINDS = ('deceleration', 'rest_of_move', 'at_rest')
#: Relative slack on the limits against rounding of the shaped pulse widths.
LIMIT_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class StoppedMove:
    """
    A move cut short by a stop: the move's segments up to the stop, then the stop's.

    Attributes
    ----------
    move : MoveProfile
        The move that was stopped.
    stop_time : float
        When the stop began, from the move's start [s].
    kind : str
        One of :data:`KINDS`.
    start, target : float
        The move's start and where the stopped move ends at rest [m].
    direction : int
        The move's direction.
    amax : float
        The move's acceleration limit (``a* = amplitude / amax`` of a residual).
    t0, durations, p0, v0, a0, jerk : numpy.ndarray
        The constant-jerk segments, as in a ``MoveProfile`` (any number of them); the stop's
        deceleration pulse begins with segment ``pulse_index``.
    duration : float
        When the stopped move is at rest, from the move's start [s].
    pulse_index : int
        Index of the first segment of the deceleration pulse (``len(t0)`` if there is none).
    peak_decel, stop_jerk : float
        Magnitude of the pulse's deceleration and jerk (0 without a pulse; ``inf`` jerk for an
        unshaped stop of a move with infinite jerk).
    pulse_widths : tuple of float
        ``(w1, w2)`` [s] of the pulse, ``(0, 0)`` without one.
    shaped_for_hz : float or None
        The beam frequency the pulse was shaped for, None if unshaped.

    """

    move: object
    stop_time: float
    kind: str
    start: float
    target: float
    direction: int
    amax: float
    t0: np.ndarray
    durations: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    jerk: np.ndarray
    duration: float
    pulse_index: int
    peak_decel: float
    stop_jerk: float
    pulse_widths: tuple
    shaped_for_hz: object

    @property
    def distance(self):
        """Signed distance from the move's start to where it ends [m]."""
        return self.target - self.start

    def sample(self, t):
        """
        Evaluate the stopped move at time(s) ``t`` from the move's start.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s]; before 0 the start at rest, from ``duration`` on the end at rest.

        Returns
        -------
        p, v, a, j : float or numpy.ndarray
            Position (within ``[start, target]``), velocity, acceleration and jerk.

        """
        tt = np.asarray(t, dtype=float)
        if np.isnan(tt).any():
            raise AscurveValueError('t must not be NaN, got %r' % (t,))
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        p = np.where(tt < 0.0, self.start, self.target).astype(float)
        v, a, j = (np.zeros_like(tt) for _ in range(3))
        inside = (tt >= 0.0) & (tt < self.duration)
        if inside.any():
            ti = tt[inside]
            k = np.searchsorted(self.t0, ti, side='right') - 1
            s = ti - self.t0[k]
            lo, hi = sorted((self.start, self.target))
            p[inside] = np.clip(self.p0[k] + s * (self.v0[k] + s * (
                self.a0[k] / 2.0 + s * self.jerk[k] / 6.0)), lo, hi)
            v[inside] = self.v0[k] + s * (self.a0[k] + s * self.jerk[k] / 2.0)
            a[inside] = self.a0[k] + s * self.jerk[k]
            j[inside] = self.jerk[k]
        if scalar:
            return float(p[0]), float(v[0]), float(a[0]), float(j[0])
        return p, v, a, j

    def deceleration_only(self):
        """
        Return a copy in which only the stop's deceleration pulse moves the base.

        Returns
        -------
        StoppedMove
            The same segments with zero acceleration and jerk before ``pulse_index``, for the
            residual of the pulse alone on a beam at rest (``core.beam.residual``).

        """
        a0, jerk = np.array(self.a0), np.array(self.jerk)
        a0[:self.pulse_index] = 0.0
        jerk[:self.pulse_index] = 0.0
        return replace(self, a0=_readonly(a0), jerk=_readonly(jerk))


def _readonly(values):
    """Return a read-only float array."""
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


def pulse_widths(v1, amax, jmax, natural_frequency_hz=None):
    """
    Return the widths ``(w1, w2)`` of the shortest deceleration pulse that removes ``v1``.

    Parameters
    ----------
    v1 : float
        Velocity to remove [m/s], >= 0.
    amax : float
        Deceleration limit [m/s^2], > 0.
    jmax : float
        Jerk limit [m/s^3], > 0 (``inf`` allowed).
    natural_frequency_hz : float or None
        With a frequency, both widths are whole multiples of its period (``w1 <= w2``);
        without, the time-optimal pulse.

    Returns
    -------
    tuple of float
        ``(w1, w2)`` [s]: the pulse's deceleration is ``v1 / w2``, its jerk ``v1 / (w1 w2)``.

    Examples
    --------
    >>> w1, w2 = pulse_widths(0.14, 1.4, 28.0, 15.87)  # the paper's setup: fn w = 1, 2
    >>> round(w1 * 15.87, 9), round(w2 * 15.87, 9)
    (1.0, 2.0)

    """
    v1 = check_finite('v1', v1)
    if v1 < 0.0:
        raise AscurveValueError('v1 must be >= 0, got %r' % v1)
    amax = check_positive('amax', amax)
    if not (jmax > 0.0):
        raise AscurveValueError('jmax must be > 0, got %r' % (jmax,))
    if v1 == 0.0:
        return 0.0, 0.0
    if natural_frequency_hz is None:
        w2 = v1 / amax
        if math.isfinite(jmax):
            w2 = max(w2, math.sqrt(v1 / jmax))
            return min(v1 / (w2 * jmax), w2), w2
        return 0.0, w2
    fn = check_positive('natural_frequency_hz', natural_frequency_hz)
    # w1 = k / fn, w2 = m / fn, k <= m: D = v1 fn / m <= amax, jerk = v1 fn^2 / (k m) <= jmax.
    m_lo = max(1, math.ceil(v1 * fn / amax * (1.0 - LIMIT_RTOL)))
    c = v1 * fn * fn / jmax * (1.0 - LIMIT_RTOL) if math.isfinite(jmax) else 0.0
    m_hi = max(m_lo, math.ceil(math.sqrt(c))) + 1
    if m_hi - m_lo > 1_000_000:
        raise AscurveValueError(
            'natural_frequency_hz %r is too high to shape a stop of %r m/s: over a million '
            'candidate pulse widths' % (fn, v1))
    m = np.arange(m_lo, m_hi + 1, dtype=float)
    k = np.maximum(1.0, np.ceil(c / m))
    total = np.where(k <= m, k + m, np.inf)
    # Shortest pulse; among equals the larger k (the lower jerk).
    best = np.lexsort((-k, total))[0]
    return float(k[best]) / fn, float(m[best]) / fn


def plan_stop(move, t_stop, natural_frequency_hz=None):
    """
    Plan the stop of ``move`` requested ``t_stop`` seconds after its start.

    Parameters
    ----------
    move : MoveProfile
        The running move.
    t_stop : float
        When the stop begins, from the move's start [s] (clipped to ``[0, duration]``).
    natural_frequency_hz : float or None
        The model beam's frequency the deceleration is shaped for; None for the time-optimal
        (unshaped) deceleration.

    Returns
    -------
    StoppedMove
        The move up to ``t_stop`` followed by the stop.

    Raises
    ------
    AscurveValueError
        If ``t_stop`` is NaN or the frequency is invalid.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> stop = plan_stop(move, 1.0, 15.87)  # during the cruise
    >>> stop.kind, round(stop.target, 6), round(stop.duration - 1.0, 6)
    ('deceleration', 0.142733, 0.189036)

    """
    t_stop = float(t_stop)
    if math.isnan(t_stop):
        raise AscurveValueError('t_stop must not be NaN, got %r' % t_stop)
    t_s = min(max(t_stop, 0.0), float(move.duration))
    p, v, a, _ = move.sample(t_s)
    s = float(move.direction)
    vd, ad = s * v, s * a  # in the direction of motion
    if t_s <= 0.0:
        return _at_rest(move, t_s, p)
    if t_s >= move.duration or t_s >= move.t0[4] or ad < 0.0:
        return _rest_of_move(move, t_s)
    jmax = max(move.jerk_accel, move.jerk_decel)
    j_ramp = move.jerk_accel
    if ad > 0.0 and math.isfinite(j_ramp):
        t_ramp = ad / j_ramp
        v1 = vd + ad * ad / (2.0 * j_ramp)
    else:
        t_ramp, v1 = 0.0, vd
    if v1 <= 0.0:  # not moving yet (a stop within rounding of the start)
        return _at_rest(move, t_s, p)
    # The move's own limits: amax, or its deceleration peak where higher (gamma < 1).
    w1, w2 = pulse_widths(v1, max(move.amax, move.peak_decel), jmax, natural_frequency_hz)
    d_ramp = vd * t_ramp + ad * t_ramp ** 2 / 2.0 - j_ramp * t_ramp ** 3 / 6.0 if t_ramp else 0.0
    end = p + s * (d_ramp + v1 * (w1 + w2) / 2.0)
    if t_s + t_ramp + w1 + w2 >= move.duration or s * (end - move.target) > 0.0:
        return _rest_of_move(move, t_s)
    decel = v1 / w2
    pulse_jerk = decel / w1 if w1 > 0.0 else math.inf
    # Segments after t_s: (duration, a0, jerk) in the direction of motion.
    stop = [(t_ramp, ad, -j_ramp if t_ramp > 0.0 else 0.0)]
    stop += [(w1, 0.0, -pulse_jerk if w1 > 0.0 else 0.0),
             (w2 - w1, -decel, 0.0),
             (w1, -decel, pulse_jerk if w1 > 0.0 else 0.0)]
    return _compose(move, t_s, stop, 'deceleration', decel, pulse_jerk, (w1, w2),
                    natural_frequency_hz)


def _kept_segments(move, t_s):
    """Return the move's segments before ``t_s`` as lists, the last one cut at ``t_s``."""
    keep = [k for k in range(len(move.t0)) if move.t0[k] < t_s]
    segs = []
    for k in keep:
        dur = min(float(move.durations[k]), t_s - float(move.t0[k]))
        segs.append([float(move.t0[k]), dur, float(move.p0[k]), float(move.v0[k]),
                     float(move.a0[k]), float(move.jerk[k])])
    return segs


def _compose(move, t_s, stop, kind, decel, stop_jerk, widths, fn):
    """Return the StoppedMove of the kept segments and the stop's (integrated from t_s)."""
    segs = _kept_segments(move, t_s)
    p, v, _, _ = move.sample(t_s)
    s = float(move.direction)
    t = t_s
    pulse_index = len(segs) + 1
    for dur, a0, jerk in stop:
        a0, jerk = s * a0, s * jerk
        segs.append([t, dur, p, v, a0, jerk])
        p += dur * (v + dur * (a0 / 2.0 + dur * jerk / 6.0))
        v += dur * (a0 + dur * jerk / 2.0)
        t += dur
    cols = list(zip(*segs))
    return StoppedMove(
        move=move, stop_time=t_s, kind=kind, start=float(move.start), target=float(p),
        direction=int(move.direction), amax=float(move.amax), t0=_readonly(cols[0]),
        durations=_readonly(cols[1]), p0=_readonly(cols[2]), v0=_readonly(cols[3]),
        a0=_readonly(cols[4]), jerk=_readonly(cols[5]), duration=float(t),
        pulse_index=pulse_index, peak_decel=float(decel), stop_jerk=float(stop_jerk),
        pulse_widths=tuple(float(w) for w in widths),
        shaped_for_hz=None if fn is None else float(fn))


def _rest_of_move(move, t_s):
    """Return the move itself as its stop (it is already stopping, or stops soonest)."""
    n = len(move.t0)
    return StoppedMove(
        move=move, stop_time=t_s, kind='rest_of_move', start=float(move.start),
        target=float(move.target), direction=int(move.direction), amax=float(move.amax),
        t0=move.t0, durations=move.durations, p0=move.p0, v0=move.v0, a0=move.a0,
        jerk=move.jerk, duration=float(move.duration), pulse_index=n, peak_decel=0.0,
        stop_jerk=0.0, pulse_widths=(0.0, 0.0), shaped_for_hz=None)


def _at_rest(move, t_s, p):
    """Return the stop of a move that has not started moving: it ends where it is."""
    segs = _kept_segments(move, t_s) or [[0.0, 0.0, float(p), 0.0, 0.0, 0.0]]
    cols = list(zip(*segs))
    return StoppedMove(
        move=move, stop_time=t_s, kind='at_rest', start=float(move.start), target=float(p),
        direction=int(move.direction), amax=float(move.amax), t0=_readonly(cols[0]),
        durations=_readonly(cols[1]), p0=_readonly(cols[2]), v0=_readonly(cols[3]),
        a0=_readonly(cols[4]), jerk=_readonly(cols[5]), duration=float(t_s),
        pulse_index=len(segs), peak_decel=0.0, stop_jerk=0.0, pulse_widths=(0.0, 0.0),
        shaped_for_hz=None)
