"""
Synchronized straight-line moves of several joints: one AS-curve along the path, scaled per joint.

A move from ``start`` to ``target`` (vectors, one entry per joint) follows the straight segment
between them: ``p(t) = start + s(t) * (target - start)`` with one path profile ``s(t)`` from 0
to 1, planned by :func:`ascurve_ros.core.profile.plan_move`.  Every joint therefore starts and
stops with the others, and its motion is the path's scaled by its own distance ``d_i``, so its
velocity, acceleration and jerk are the path's times ``|d_i|``.  The path limits are the
tightest of the joints' limits divided by their distances; a joint that does not move sets no
limit.

Because each joint's acceleration is a scaled copy of the path's, the profile's zeros are the
same on every axis: a ``beta, gamma`` tuned for a mode with the path's ``tau_m = V / A`` places
that zero for whichever axis carries the mode, and a mode on a joint that does not move is not
excited at all.  The ringing of a beam on joint ``i`` is ``|d_i|`` times the ringing the path's
own acceleration would give it, so against a settling band ``tol`` it counts as a mode of
``gain = |d_i|`` (:class:`ascurve_ros.core.ringing.Mode`, measured against ``tol / |d_i|``);
:func:`tune_sync_move` tunes the path's shape for the modes of every moving joint so weighted,
with any of the tuners of :func:`ascurve_ros.core.tuning.tune`, and :func:`predict_axes` gives
each joint's residual and settling instant from the exact beam response (:mod:`.beam`).
"""

from dataclasses import dataclass
import math
from typing import Optional

from ascurve_ros.core.beam import Beam, residual, settling
from ascurve_ros.core.profile import MoveProfile, plan_move
from ascurve_ros.core.ringing import Mode
from ascurve_ros.core.tuning import MoveContext, tune, Tuning
from ascurve_ros.core.validation import (AscurveValueError, check_damping, check_finite,
                                         check_positive, check_range)
import numpy as np


@dataclass(frozen=True)
class PathLimits:
    """
    Limits of the normalized path ``s in [0, 1]`` and the joints that set them.

    Attributes
    ----------
    vmax, amax : float
        Path velocity [1/s] and acceleration [1/s^2] limits.
    jmax : float
        Path jerk limit [1/s^3], ``inf`` when no joint has one.
    vmax_joint, amax_joint, jmax_joint : int or None
        Index of the joint whose limit binds (``None`` for an unbounded jerk).

    """

    vmax: float
    amax: float
    jmax: float
    vmax_joint: int
    amax_joint: int
    jmax_joint: object

    @property
    def tau_m(self):
        """Return the path's ``vmax / amax`` [s], eq. (2) of the paper on the path."""
        return self.vmax / self.amax

    @property
    def beta_min(self):
        """Return the least ``beta`` whose jerk ``amax / (beta tau_m)`` keeps ``jmax``."""
        return 0.0 if math.isinf(self.jmax) else min(1.0, self.amax / (self.jmax * self.tau_m))


def _vector(name, values, n=None):
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise AscurveValueError('%s must be a non-empty list of numbers, got %r' % (name, values))
    if n is not None and arr.size != n:
        raise AscurveValueError('%s must have %d entries (one per joint), got %d'
                                % (name, n, arr.size))
    return arr


def path_limits(distances, vmax, amax, jmax=None):
    """
    Return the limits of the normalized path for joint distances ``distances``.

    Parameters
    ----------
    distances : array_like, shape (n,)
        Signed distance of each joint [joint units]; at least one non-zero.
    vmax, amax : array_like, shape (n,)
        Velocity and acceleration limits of each joint, finite and > 0.
    jmax : array_like, shape (n,), optional
        Jerk limits of each joint, > 0 (``inf`` for none).  ``None``: no jerk limit.

    Returns
    -------
    PathLimits
        The path's limits: for the velocity ``min_i vmax_i / |d_i|`` over moving joints, and
        likewise for the acceleration and jerk.

    Raises
    ------
    AscurveValueError
        If an input is not finite, a limit is not > 0, the lengths differ, or no joint moves.

    Examples
    --------
    >>> lim = path_limits([0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4])
    >>> round(lim.vmax, 6), lim.vmax_joint
    (0.7, 0)

    """
    d = _vector('distances', distances)
    n = d.size
    for i, x in enumerate(d):
        check_finite('distances[%d]' % i, x)
    vm = _vector('vmax', vmax, n)
    am = _vector('amax', amax, n)
    for i in range(n):
        check_positive('vmax[%d]' % i, vm[i])
        check_positive('amax[%d]' % i, am[i])
    if jmax is None:
        jm = np.full(n, math.inf)
    else:
        jm = _vector('jmax', jmax, n)
        for i, x in enumerate(jm):
            if not x > 0.0:
                raise AscurveValueError('jmax[%d] must be > 0 (inf for none), got %r' % (i, x))
    moving = np.abs(d) > 0.0
    if not moving.any():
        raise AscurveValueError('no joint moves: every distance is 0')
    ad = np.where(moving, np.abs(d), np.nan)

    def bound(limit):
        with np.errstate(over='ignore'):  # a tiny distance sets no limit: inf
            ratio = np.where(moving, limit / ad, np.inf)
        k = int(np.argmin(ratio))
        return float(ratio[k]), k

    v, kv = bound(vm)
    a, ka = bound(am)
    j, kj = bound(jm)
    return PathLimits(vmax=v, amax=a, jmax=j, vmax_joint=kv, amax_joint=ka,
                      jmax_joint=None if math.isinf(j) else kj)


@dataclass(frozen=True)
class SyncMove:
    """
    A planned synchronized straight-line move of several joints.

    Attributes
    ----------
    start, target, distance : numpy.ndarray, shape (n,)
        Start and target of each joint and ``target - start``.
    limits : PathLimits
        The normalized path's limits.
    path : MoveProfile
        The path profile ``s(t)`` from 0 to 1 (dimensionless position).

    """

    start: np.ndarray
    target: np.ndarray
    distance: np.ndarray
    limits: PathLimits
    path: MoveProfile

    @property
    def duration(self):
        """Return the move's duration [s] (the same for every joint)."""
        return self.path.duration

    def with_path(self, path):
        """
        Return the move along the same line with another path profile (e.g. a stop).

        Parameters
        ----------
        path : MoveProfile or StoppedMove
            A profile of ``s`` from 0 that ends at rest at ``path.target`` (1 for the whole
            line, less for a stop).

        Returns
        -------
        SyncMove
            ``target`` is where that path ends on the line; ``distance`` stays the line's.

        """
        end = np.where(path.target >= 1.0, self.target, self.start + path.target * self.distance)
        end.setflags(write=False)
        return SyncMove(start=self.start, target=end, distance=self.distance,
                        limits=self.limits, path=path)

    def sample(self, t):
        """
        Evaluate every joint at time(s) ``t`` from the move's start.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s]; before 0 the start, from ``duration`` on the target, at rest.

        Returns
        -------
        p, v, a, j : numpy.ndarray
            Shape ``(n,)`` for a scalar ``t``, ``t.shape + (n,)`` otherwise.  Positions stay
            within each joint's ``[start, target]`` and equal ``target`` exactly at the end.

        """
        s, sv, sa, sj = self.path.sample(t)
        s = np.asarray(s, dtype=float)[..., None]
        p = np.where(s >= self.path.target, self.target, self.start + s * self.distance)
        p = np.clip(p, np.minimum(self.start, self.target), np.maximum(self.start, self.target))
        d = self.distance
        return (p, np.asarray(sv)[..., None] * d, np.asarray(sa)[..., None] * d,
                np.asarray(sj)[..., None] * d)


def plan_sync_move(start, target, *, vmax, amax, beta, gamma, jmax=None, names=None):
    """
    Plan a synchronized straight-line move of several joints.

    Parameters
    ----------
    start, target : array_like, shape (n,)
        Start and target of each joint, finite; at least one joint moves.
    vmax, amax : array_like, shape (n,)
        Each joint's velocity and acceleration limits, > 0.
    beta, gamma : float
        Smoothness and asymmetry of the path profile (see ``plan_move``).
    jmax : array_like, shape (n,), optional
        Each joint's jerk limit; checked against the planned path, not used to choose ``beta``
        (:attr:`PathLimits.beta_min` gives the least ``beta`` that keeps it).
    names : sequence of str, optional
        The joints' names, for the messages (default ``joint 0``, ``joint 1``, ...).

    Returns
    -------
    SyncMove
        The move; each joint's velocity, acceleration and jerk stay within its limits.

    Raises
    ------
    AscurveValueError
        On invalid input, or when ``beta`` is below the path's ``beta_min`` (the message names
        the joint whose jerk limit it breaks).

    Examples
    --------
    >>> m = plan_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4],
    ...                    beta=0.5, gamma=1.26)
    >>> p, v, a, j = m.sample(m.duration)
    >>> p.tolist()
    [0.2, 0.1]

    """
    s0 = _vector('start', start)
    s1 = _vector('target', target, s0.size)
    for i in range(s0.size):
        check_finite('start[%d]' % i, s0[i])
        check_finite('target[%d]' % i, s1[i])
    d = s1 - s0
    if not np.isfinite(d).all():
        raise AscurveValueError('target - start must be finite, got %r' % (d.tolist(),))
    lim = path_limits(d, vmax, amax, jmax)
    path = plan_move(0.0, 1.0, vmax=lim.vmax, amax=lim.amax, beta=beta, gamma=gamma)
    jerk = max(path.jerk_accel, path.jerk_decel)
    if jerk > lim.jmax * (1.0 + 1e-12):
        k = lim.jmax_joint
        joint = 'joint %d' % k if names is None else 'joint %s' % names[k]
        raise AscurveValueError(
            'beta %r gives %s a jerk of %.6g m/s^3, above its limit %.6g (beta must be >= '
            '%.6g)' % (beta, joint, jerk * abs(d[k]), lim.jmax * abs(d[k]), lim.beta_min))
    for arr in (s0, s1, d):
        arr.setflags(write=False)
    return SyncMove(start=s0, target=s1, distance=d, limits=lim, path=path)


def _joint_mode(joint, k, mode):
    """Validate one mode of a joint: a Mode or ``(frequency_hz, damping_ratio[, band])``."""
    if not isinstance(mode, Mode):
        try:
            mode = Mode(*mode)
        except TypeError:
            raise AscurveValueError('joint %d mode %d must be (frequency_hz, damping_ratio'
                                    '[, band]), got %r' % (joint, k + 1, mode)) from None
    name = 'joint %d mode %d ' % (joint, k + 1)
    f = check_positive(name + 'frequency_hz', mode.frequency_hz)
    z = check_damping(name + 'damping_ratio', mode.damping_ratio)
    b = check_range(name + 'band', mode.band, 0.0, 1.0)
    if b >= 1.0:
        raise AscurveValueError('%sband must be in [0, 1), got %r' % (name, b))
    return Mode(f, z, b, check_positive(name + 'gain', mode.gain))


def weighted_modes(distance, joint_modes):
    """
    Return the modes of every moving joint, weighted by the joint's share of the path.

    Parameters
    ----------
    distance : array_like, shape (n,)
        Signed distance of each joint (``target - start``).
    joint_modes : sequence of sequences
        Per joint, its modes: :class:`~ascurve_ros.core.ringing.Mode` or
        ``(frequency_hz, damping_ratio[, band])`` (an empty list: a rigid joint).

    Returns
    -------
    (modes, joints) : tuple
        The modes with ``gain = |d_i| * gain`` (tuples, in joint order), and the index of the
        joint each belongs to.  Joints that do not move contribute none.

    Raises
    ------
    AscurveValueError
        When ``joint_modes`` does not have one entry per joint or a mode is invalid.

    Examples
    --------
    >>> modes, joints = weighted_modes([0.2, -0.1, 0.0], [[(15.87, 0.015)], [(12.5, 0.015)],
    ...                                                  [(9.0, 0.01)]])
    >>> [round(m.gain, 3) for m in modes], joints
    ([0.2, 0.1], (0, 1))

    """
    d = _vector('distance', distance)
    try:
        per_joint = [list(m) for m in joint_modes]
    except TypeError:
        raise AscurveValueError('joint_modes must be one list of modes per joint, got %r'
                                % (joint_modes,)) from None
    if len(per_joint) != d.size:
        raise AscurveValueError('joint_modes must have %d entries (one per joint), got %d'
                                % (d.size, len(per_joint)))
    modes, joints = [], []
    for i, items in enumerate(per_joint):
        checked = [_joint_mode(i, k, m) for k, m in enumerate(items)]
        if d[i] == 0.0:
            continue
        for m in checked:
            modes.append(Mode(m.frequency_hz, m.damping_ratio, m.band,
                              float(m.gain * abs(d[i]))))
            joints.append(i)
    return tuple(modes), tuple(joints)


@dataclass(frozen=True)
class SyncPlan:
    """
    A synchronized move with the shape tuned for the modes of every moving joint.

    Attributes
    ----------
    move : SyncMove
        The move.
    tuning : Tuning
        The shape's tuning on the normalized path (``fn_tau`` and ``a_star`` refer to the
        mode it was tuned on, ``modes[primary]``); a
        :class:`~ascurve_ros.core.robust.RobustTuning` for ``robust`` and ``dual``, whose
        worst case is over every weighted mode.
    label : str
        The tuning asked for.
    modes : tuple of Mode
        The weighted modes (gain ``|d_i|``) the shape was tuned against.
    joints : tuple of int
        The joint of each mode.
    primary : int or None
        Index in ``modes`` of the mode ``crater``, ``chasm`` and ``manual`` refer to (the first
        mode of the joint with the largest gain), None without modes.
    note : str or None
        What the tuning did instead of the label, when it did (``dual`` with one mode).

    """

    move: SyncMove
    tuning: Optional[Tuning]
    label: str
    modes: tuple
    joints: tuple
    primary: Optional[int]
    note: Optional[str] = None


def _primary(modes):
    """Return the index of the mode with the largest gain (the first of equals)."""
    if not modes:
        return None
    return max(range(len(modes)), key=lambda k: (modes[k].gain, -k))


def tune_sync_move(start, target, *, vmax, amax, joint_modes, tuning='robust', jmax=None,
                   tol=0.1, beta=None, gamma=None, names=None, search='fast'):
    """
    Plan a synchronized straight-line move with its shape tuned against every joint's modes.

    The path's limits come from :func:`path_limits`; the shape is chosen by the tuner
    ``tuning`` of :func:`ascurve_ros.core.tuning.tune` on the normalized path (distance 1,
    the path's ``vmax, amax`` and jerk limit) for the weighted modes of
    :func:`weighted_modes`: ``robust`` minimises the worst settling instant over every mode's
    band (each against ``tol / |d_i|``), ``dual`` places C2 on one mode and C1 on the other
    (two weighted modes; with one, the crater on it, noted in :attr:`SyncPlan.note`), and
    ``crater``, ``chasm`` and ``manual`` use the primary mode (:attr:`SyncPlan.primary`).

    Parameters
    ----------
    start, target : array_like, shape (n,)
        Start and target of each joint; at least one joint moves.
    vmax, amax : array_like, shape (n,)
        Each joint's limits, > 0.
    joint_modes : sequence of sequences
        Per joint, its modes (see :func:`weighted_modes`).
    tuning : str
        A tuner name of :data:`ascurve_ros.core.tuning.TUNERS`.
    jmax : array_like, shape (n,), optional
        Each joint's jerk limit (robust and dual keep ``beta >= beta_min``).
    tol : float
        Settling band on every axis's tip acceleration [m/s^2], > 0.
    beta, gamma : float or None
        For ``chasm`` (beta) and ``manual`` (both).
    names : sequence of str, optional
        The joints' names, for the messages.
    search : str
        The search of ``robust`` tuning (:data:`ascurve_ros.core.tuning.SEARCHES`).

    Returns
    -------
    SyncPlan
        The move and its tuning.

    Raises
    ------
    AscurveValueError
        On invalid input, when no moving joint has a mode, or when the tuner fails.

    Examples
    --------
    >>> p = tune_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4],
    ...                    joint_modes=[[(15.87, 0.015)], [(12.5, 0.015)]], tuning='dual')
    >>> tau = p.move.limits.tau_m  # C2 (m = 2) on X's 15.87 Hz, C1 (k = 1) on Y's 12.5 Hz
    >>> b, g = p.tuning.beta, p.tuning.gamma
    >>> round(g * 15.87 * tau, 9), round(b * g * 12.5 * tau, 9)
    (2.0, 1.0)

    """
    s0 = _vector('start', start)
    s1 = _vector('target', target, s0.size)
    lim = path_limits(s1 - s0, vmax, amax, jmax)
    tol = check_positive('tol', tol)
    modes, joints = weighted_modes(s1 - s0, joint_modes)
    k = _primary(modes)
    if k is None:
        raise AscurveValueError('tuning %r needs a mode on a moving joint, but none of the '
                                'joints that move has one' % (tuning,))
    mode, note = tuning, None
    if tuning == 'dual' and len(modes) < 2:
        mode, note = 'crater', 'dual with one excited mode: the crater on it'
    if tuning == 'dual' and len(modes) > 2:
        raise AscurveValueError('dual tuning needs two modes on the moving joints, got %d'
                                % len(modes))
    primary = modes[k]
    context = MoveContext(distance=1.0, band=primary.band, damping_ratio=primary.damping_ratio,
                          jmax=None if math.isinf(lim.jmax) else lim.jmax, tol=tol,
                          modes=modes if mode in ('robust', 'dual') else None, search=search)
    t = tune(mode, primary.frequency_hz, lim.vmax, lim.amax, beta=beta, gamma=gamma,
             context=context)
    move = plan_sync_move(s0, s1, vmax=vmax, amax=amax, beta=t.beta, gamma=t.gamma, jmax=jmax,
                          names=names)
    return SyncPlan(move=move, tuning=t, label=tuning, modes=modes, joints=joints, primary=k,
                    note=note)


@dataclass(frozen=True)
class AxisPrediction:
    """
    What a synchronized move leaves on one joint's beam (exact, per mode, at the model).

    Attributes
    ----------
    joint : int
        The joint.
    amplitudes : tuple of float
        Residual envelope of each of its modes at the end of the move [m/s^2].
    settled_at_s : float
        When the tip acceleration of its slowest mode last reaches the band, from the move's
        start [s] (each mode against ``tol``; 0 for a joint that does not move).

    """

    joint: int
    amplitudes: tuple
    settled_at_s: float


def predict_axes(move, joint_modes, tol=0.1):
    """
    Return each joint's residual and settling instant on its model beam(s).

    A joint with distance ``d_i`` sees the base acceleration ``d_i s''(t)``, so its tip rings
    ``|d_i|`` times as much as a beam under the path ``s(t)``: the residual is ``|d_i|`` times
    the path's (:func:`ascurve_ros.core.beam.residual`) and it settles when the path's ringing
    last reaches ``tol / |d_i|`` (:func:`ascurve_ros.core.beam.settling`).  With several modes
    on one joint each is counted on its own (the same convention as the tuners).

    Parameters
    ----------
    move : SyncMove
        The move.
    joint_modes : sequence of sequences
        Per joint, its modes (see :func:`weighted_modes`).
    tol : float
        Settling band [m/s^2], > 0.

    Returns
    -------
    list of AxisPrediction
        One per joint.

    Examples
    --------
    >>> m = plan_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4],
    ...                    beta=0.5, gamma=1.26)  # the crater of X's 15.87 Hz beam
    >>> x, y = predict_axes(m, [[(15.87, 0.015)], [(12.5, 0.015)]])
    >>> round(x.settled_at_s, 3), round(y.settled_at_s, 3), round(m.duration, 3)
    (1.591, 2.163, 1.598)

    """
    tol = check_positive('tol', tol)
    d = move.distance
    per_joint = list(joint_modes)
    if len(per_joint) != d.size:
        raise AscurveValueError('joint_modes must have %d entries (one per joint), got %d'
                                % (d.size, len(per_joint)))
    out = []
    for i, items in enumerate(per_joint):
        amps, at = [], 0.0
        for k, m in enumerate(items):
            m = _joint_mode(i, k, m)
            g = abs(d[i]) * m.gain
            if g == 0.0:
                amps.append(0.0)
                continue
            beam = Beam(m.frequency_hz, m.damping_ratio)
            amps.append(float(g * residual(move.path, beam).amplitude))
            at = max(at, float(settling(move.path, beam, tol / g).settled_at_s))
        out.append(AxisPrediction(joint=i, amplitudes=tuple(amps), settled_at_s=at))
    return out
