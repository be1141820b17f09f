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
excited at all.
"""

from dataclasses import dataclass
import math

from ascurve_ros.core.profile import MoveProfile, plan_move
from ascurve_ros.core.validation import AscurveValueError, check_finite, check_positive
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
        p = np.where(s >= 1.0, self.target, self.start + s * self.distance)
        p = np.clip(p, np.minimum(self.start, self.target), np.maximum(self.start, self.target))
        d = self.distance
        return (p, np.asarray(sv)[..., None] * d, np.asarray(sa)[..., None] * d,
                np.asarray(sj)[..., None] * d)


def plan_sync_move(start, target, *, vmax, amax, beta, gamma, jmax=None):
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
        raise AscurveValueError(
            'beta %r gives joint %d a jerk of %.6g, above its limit %.6g (beta must be >= %.6g)'
            % (beta, lim.jmax_joint, jerk * abs(d[lim.jmax_joint]),
               lim.jmax * abs(d[lim.jmax_joint]), lim.beta_min))
    for arr in (s0, s1, d):
        arr.setflags(write=False)
    return SyncMove(start=s0, target=s1, distance=d, limits=lim, path=path)
