# noqa: A005 (a submodule of ascurve_ros.core; it shadows nothing on import)
"""
Point-to-point motion profiles: trapezoid, S-curve and asymmetric S-curve (AS-curve).

A move is seven constant-jerk segments ``[tj1, ta1, tj1, tv, tj2, td, tj2]``.  The acceleration
phase ramps the acceleration up with jerk ``J = amax / (beta * tau_m)``, holds it, and ramps it
down; the deceleration phase is the acceleration phase stretched by ``gamma`` in time and scaled
by ``1 / gamma`` in amplitude (jerk ``J / gamma**2``, peak ``A / gamma``), so it removes exactly
the velocity the acceleration phase built up.  ``beta = 0`` is the trapezoidal velocity profile
(infinite jerk: acceleration steps), ``gamma = 1`` the symmetric S-curve.

Three distance cases, all continuous in the distance ``d = |target - start|``:

- ``'long'``, ``d >= d_l = (1 + beta)(1 + gamma) tau_m vmax / 2``: cruise at ``vmax`` for
  ``(d - d_l) / vmax`` (the paper's case).
- ``'short_velocity'``: the peak velocity ``V < vmax`` but the acceleration still reaches
  ``amax`` (``V >= beta vmax``); ``V`` solves ``d = V (1 + gamma) / 2 (V / amax + beta tau_m)``.
- ``'short_acceleration'``: ``V < beta vmax``; the peak acceleration
  ``A = (d J**2 / (1 + gamma))**(1/3) < amax``, no constant-acceleration segment.

and ``'zero'`` for an empty move (``start == target``).
"""

from dataclasses import dataclass
import math
import sys

from ascurve_ros.core.validation import (AscurveValueError, check_finite, check_positive,
                                         check_range)
import numpy as np

CASES = ('long', 'short_velocity', 'short_acceleration', 'zero')
SEGMENT_NAMES = ('jerk_up', 'const_accel', 'jerk_down', 'cruise',
                 'jerk_decel_up', 'const_decel', 'jerk_decel_down')


def long_distance_threshold(vmax, amax, beta, gamma):
    """
    Return the shortest distance at which a move reaches ``vmax``, eq. (3) of the paper.

    Parameters
    ----------
    vmax : float
        Velocity limit [m/s], > 0.
    amax : float
        Acceleration limit [m/s^2], > 0.
    beta : float
        Smoothness in [0, 1].
    gamma : float
        Asymmetry, > 0.

    Returns
    -------
    float
        ``d_l = (1 + beta) (1 + gamma) tau_m vmax / 2`` [m].

    """
    vmax = check_positive('vmax', vmax)
    amax = check_positive('amax', amax)
    beta = check_range('beta', beta, 0.0, 1.0)
    gamma = check_positive('gamma', gamma)
    return _thresholds(vmax, amax, beta, gamma)[0]


def acceleration_threshold(vmax, amax, beta, gamma):
    """
    Return the shortest distance at which a move reaches ``amax``.

    Parameters
    ----------
    vmax : float
        Velocity limit [m/s], > 0.
    amax : float
        Acceleration limit [m/s^2], > 0.
    beta : float
        Smoothness in [0, 1].
    gamma : float
        Asymmetry, > 0.

    Returns
    -------
    float
        ``d_a = (1 + gamma) beta**2 tau_m vmax`` [m] (0 for the trapezoid).

    """
    vmax = check_positive('vmax', vmax)
    amax = check_positive('amax', amax)
    beta = check_range('beta', beta, 0.0, 1.0)
    gamma = check_positive('gamma', gamma)
    return _thresholds(vmax, amax, beta, gamma)[1]


def _thresholds(vmax, amax, beta, gamma):
    """Return ``(d_l, d_a)``, computed the one way the planner compares against."""
    scale = (vmax / amax) * vmax
    return ((1.0 + beta) * (1.0 + gamma) * scale / 2.0,
            (1.0 + gamma) * beta * beta * scale)


def _readonly(values):
    """Return a read-only float array of the given values."""
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MoveProfile:
    """
    A planned point-to-point move, exact and evaluable at any time.

    Attributes
    ----------
    start, target, distance : float
        Start and target positions [m] and the signed distance ``target - start``.
    direction : int
        +1 for a move towards larger positions (or an empty move), -1 otherwise.
    vmax, amax, beta, gamma : float
        The limits and tuning the move was planned with.
    case : str
        One of ``'long'``, ``'short_velocity'``, ``'short_acceleration'``, ``'zero'``.
    durations : numpy.ndarray, shape (7,)
        ``[tj1, ta1, tj1, tv, tj2, td, tj2]`` [s], all >= 0.
    t0 : numpy.ndarray, shape (7,)
        Start time of each segment, from the move's start [s].
    duration : float
        Total duration [s].
    p0, v0, a0, jerk : numpy.ndarray, shape (7,)
        Position, velocity, acceleration at each segment's start and the (signed) constant jerk
        in it.  For ``beta == 0`` the jerk segments have zero duration and the acceleration
        steps between segments: use each segment's own ``a0``.  The jerk of a zero-duration
        segment is reported as 0 (it acts during no time).
    peak_velocity, peak_accel, peak_decel : float
        Magnitudes of the cruise velocity, the acceleration and the deceleration peaks.
    jerk_accel, jerk_decel : float
        Magnitudes of the jerk in the acceleration and deceleration phases (``inf`` for
        ``beta == 0``, 0 for an empty move).

    """

    start: float
    target: float
    distance: float
    direction: int
    vmax: float
    amax: float
    beta: float
    gamma: float
    case: str
    durations: np.ndarray
    t0: np.ndarray
    duration: float
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    jerk: np.ndarray
    peak_velocity: float
    peak_accel: float
    peak_decel: float
    jerk_accel: float
    jerk_decel: float

    def sample(self, t):
        """
        Evaluate the move at time(s) ``t`` from its start.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].  Before 0 the stage is at the start at rest, from ``duration`` on at
            the target at rest.  ``inf`` is allowed, NaN is not.

        Returns
        -------
        p, v, a, j : float or numpy.ndarray
            Position [m] (always within ``[start, target]``), velocity [m/s], acceleration
            [m/s^2] and jerk [m/s^3]; scalars for a scalar ``t``, arrays of ``t``'s shape
            otherwise.

        Raises
        ------
        AscurveValueError
            If ``t`` contains NaN.

        """
        tt = np.asarray(t, dtype=float)
        if np.isnan(tt).any():
            raise AscurveValueError('t must not be NaN, got %r' % (t,))
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        p = np.empty_like(tt)
        v = np.zeros_like(tt)
        a = np.zeros_like(tt)
        j = np.zeros_like(tt)
        before = tt < 0.0
        after = tt >= self.duration
        inside = ~(before | after)
        p[before] = self.start
        p[after] = self.target
        if inside.any():
            ti = tt[inside]
            # The highest segment starting at or before ti: zero-duration segments share their
            # start with the next one, so they are never picked.
            k = np.searchsorted(self.t0, ti, side='right') - 1
            dt = ti - self.t0[k]
            jk = self.jerk[k]
            ak = self.a0[k]
            vk = self.v0[k]
            # The move is monotone within [start, target]; the polynomial may round a few ulps
            # past its ends, which would put a stage on a travel limit just beyond it.
            lo, hi = min(self.start, self.target), max(self.start, self.target)
            p[inside] = np.clip(self.p0[k] + dt * (vk + dt * (ak / 2.0 + dt * jk / 6.0)), lo, hi)
            v[inside] = vk + dt * (ak + dt * jk / 2.0)
            a[inside] = ak + dt * jk
            j[inside] = jk
        if scalar:
            return float(p[0]), float(v[0]), float(a[0]), float(j[0])
        return p, v, a, j

    def segment_end_state(self):
        """
        Return the state at the end of each segment, integrated from its start.

        Returns
        -------
        p, v, a : numpy.ndarray, shape (7,)
            Position, velocity and acceleration reached at the end of each segment (before any
            acceleration step into the next one).

        """
        dt = self.durations
        p = self.p0 + dt * (self.v0 + dt * (self.a0 / 2.0 + dt * self.jerk / 6.0))
        v = self.v0 + dt * (self.a0 + dt * self.jerk / 2.0)
        a = self.a0 + dt * self.jerk
        return p, v, a

    def summary(self):
        """
        Return the plan as a dict of plain Python values (for JSON and messages).

        Returns
        -------
        dict
            Limits, tuning, case, segment durations and start times, total duration, peaks.

        """
        return {
            'start': self.start,
            'target': self.target,
            'distance': self.distance,
            'direction': self.direction,
            'vmax': self.vmax,
            'amax': self.amax,
            'beta': self.beta,
            'gamma': self.gamma,
            'case': self.case,
            'segments': list(SEGMENT_NAMES),
            'durations': [float(x) for x in self.durations],
            't0': [float(x) for x in self.t0],
            'duration': self.duration,
            'peak_velocity': self.peak_velocity,
            'peak_accel': self.peak_accel,
            'peak_decel': self.peak_decel,
            'jerk_accel': _json_float(self.jerk_accel),
            'jerk_decel': _json_float(self.jerk_decel),
        }


def _json_float(x):
    """Return ``x`` as a float, or the string ``'inf'`` when it is infinite (JSON has no inf)."""
    return 'inf' if math.isinf(x) else float(x)


def plan_move(start, target, *, vmax, amax, beta, gamma):
    """
    Plan a move from ``start`` to ``target`` as an AS-curve.

    Parameters
    ----------
    start : float
        Start position [m], finite.
    target : float
        Target position [m], finite.
    vmax : float
        Velocity limit [m/s], finite and > 0.
    amax : float
        Acceleration limit of the acceleration phase [m/s^2], finite and > 0.  The deceleration
        phase peaks at ``amax / gamma``.
    beta : float
        Smoothness in [0, 1]: 0 is the trapezoidal velocity profile, 1 has no constant-
        acceleration segment.
    gamma : float
        Asymmetry, finite and > 0: the deceleration phase lasts ``gamma`` times the acceleration
        phase.  1 is the symmetric S-curve.

    Returns
    -------
    MoveProfile
        The planned move.

    Raises
    ------
    AscurveValueError
        If an input is invalid (the message names it, its value and the limit), or if the
        limits are so extreme that the move's times or distances are not representable.

    Notes
    -----
    Durations are clamped to >= 0 against rounding, and a ``beta`` so small that its jerk
    segments are not resolvable in floating point (subnormal ``beta * tau_m``) is planned as
    the trapezoid (``jerk_accel = inf``) while ``MoveProfile.beta`` keeps the value given.

    Examples
    --------
    >>> m = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> m.case, round(m.duration, 4), m.peak_velocity
    ('long', 2.0981, 0.14)

    """
    start = check_finite('start', start)
    target = check_finite('target', target)
    vmax = check_positive('vmax', vmax)
    amax = check_positive('amax', amax)
    beta = check_range('beta', beta, 0.0, 1.0)
    gamma = check_positive('gamma', gamma)

    tau = vmax / amax
    scale = tau * vmax  # distance unit vmax^2 / amax
    if not (math.isfinite(tau) and tau > 0.0 and math.isfinite(scale) and scale > 0.0):
        raise AscurveValueError(
            'vmax / amax and vmax**2 / amax must be finite and > 0, got vmax %r, amax %r'
            % (vmax, amax))

    distance = target - start
    if not math.isfinite(distance):
        raise AscurveValueError('target - start must be finite, got %r - %r' % (target, start))
    direction = -1 if distance < 0.0 else 1
    d = abs(distance)
    jerk_limit = amax / (beta * tau) if beta * tau > 0.0 else math.inf
    # A beta so small that a jerk segment would be subnormal (no longer a full-precision
    # float) or a jerk would overflow plans as the trapezoid: such a jerk segment lasts less
    # than any time step a float can resolve next to the others.
    normal = beta * tau * min(1.0, gamma) >= sys.float_info.min
    b = beta if normal and math.isfinite(jerk_limit / gamma / gamma) else 0.0
    jerk_limit = jerk_limit if b > 0.0 else math.inf

    if d == 0.0:
        zeros = np.zeros(7)
        return MoveProfile(
            start=start, target=target, distance=distance, direction=1, vmax=vmax, amax=amax,
            beta=beta, gamma=gamma, case='zero', durations=_readonly(zeros),
            t0=_readonly(zeros), duration=0.0, p0=_readonly(np.full(7, start)),
            v0=_readonly(zeros), a0=_readonly(zeros), jerk=_readonly(zeros),
            peak_velocity=0.0, peak_accel=0.0, peak_decel=0.0, jerk_accel=0.0, jerk_decel=0.0)

    d_l, d_a = _thresholds(vmax, amax, b, gamma)
    tv = 0.0
    if d >= d_l:
        case = 'long'
        peak_a = amax
        tj1 = b * tau
        ta1 = (1.0 - b) * tau
        peak_v = vmax
        tv = (d - d_l) / vmax
    elif d >= d_a:
        case = 'short_velocity'
        peak_a = amax
        tj1 = b * tau
        # V / vmax solves x**2 + beta x - c = 0; this root form has no cancellation.
        c = 2.0 * (d / scale) / (1.0 + gamma)
        x = 2.0 * c / (b + math.sqrt(b * b + 4.0 * c))
        x = min(max(x, b), 1.0)
        ta1 = max(x * tau - tj1, 0.0)
        peak_v = min(amax * (tj1 + ta1), vmax)
    else:
        case = 'short_acceleration'
        r = (d / d_a) ** (1.0 / 3.0)  # A / amax, in (0, 1)
        peak_a = amax * r
        tj1 = b * tau * r
        ta1 = 0.0
        peak_v = min(peak_a * tj1, vmax)

    tj2 = gamma * tj1
    td = gamma * ta1
    durations = np.array([tj1, ta1, tj1, tv, tj2, td, tj2])
    durations = np.maximum(durations, 0.0)
    if not np.isfinite(durations).all():
        raise AscurveValueError(
            'distance %r is too large for vmax %r: the move time is not representable'
            % (distance, vmax))
    t0 = np.concatenate(([0.0], np.cumsum(durations)[:-1]))
    duration = float(t0[-1] + durations[-1])

    s = float(direction)
    peak_dec = peak_a / gamma
    a0 = np.array([0.0, peak_a, peak_a, 0.0, 0.0, -peak_dec, -peak_dec])
    jerk = np.array([jerk_limit, 0.0, -jerk_limit, 0.0,
                     -jerk_limit / gamma / gamma, 0.0, jerk_limit / gamma / gamma])
    jerk[durations == 0.0] = 0.0
    # Velocity and displacement at the segment starts, from the closed form of each phase (the
    # phases are point-symmetric about their midpoints), so the move lands on its target.
    dv1 = peak_a * tj1 / 2.0  # velocity gained in one jerk segment of the acceleration phase
    dv2 = peak_dec * tj2 / 2.0  # and lost in one of the deceleration phase (the same amount)
    v0 = np.array([0.0, dv1, peak_v - dv1, peak_v, peak_v, peak_v - dv2, dv2])
    t_acc = 2.0 * tj1 + ta1
    t_dec = 2.0 * tj2 + td
    x1 = peak_a * tj1 * tj1 / 6.0
    x2 = x1 + dv1 * ta1 + peak_a * ta1 * ta1 / 2.0
    x3 = peak_v * t_acc / 2.0
    x4 = x3 + peak_v * tv
    x5 = x4 + peak_v * tj2 - peak_dec * tj2 * tj2 / 6.0
    x6 = x4 + peak_v * t_dec / 2.0 - peak_dec * tj2 * tj2 / 6.0
    disp = np.array([0.0, x1, x2, x3, x4, x5, x6])
    p0 = start + s * disp
    if not all(np.isfinite(x).all() for x in (p0, v0, a0, jerk)) or not math.isfinite(peak_dec):
        raise AscurveValueError(
            'the move is not representable in floating point for vmax %r, amax %r, beta %r, '
            'gamma %r, distance %r' % (vmax, amax, beta, gamma, distance))

    return MoveProfile(
        start=start, target=target, distance=distance, direction=direction, vmax=vmax,
        amax=amax, beta=beta, gamma=gamma, case=case, durations=_readonly(durations),
        t0=_readonly(t0), duration=duration, p0=_readonly(p0), v0=_readonly(s * v0),
        a0=_readonly(s * a0), jerk=_readonly(s * jerk), peak_velocity=float(peak_v),
        peak_accel=float(peak_a), peak_decel=float(peak_dec), jerk_accel=float(jerk_limit),
        jerk_decel=float(jerk_limit / gamma / gamma))
