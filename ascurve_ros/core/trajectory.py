"""
A planned move as the few points of a trajectory that ros2_control's JTC follows exactly.

joint_trajectory_controller (JTC) joins consecutive points that carry positions, velocities
and accelerations by the quintic polynomial that matches both end points' values.  A quintic
that matches the ends of a cubic piece is that cubic, so a move made of constant-jerk segments
is reproduced exactly by one point per segment boundary.  Three details make it work on JTC:

- ``time_from_start`` is whole nanoseconds: each boundary is rounded to the nanosecond and its
  state is the segment's exact state at the rounded time (evaluated within the segment), so a
  rounding error costs about ``velocity x 0.5 ns`` of position.
- Zero-length segments (``beta = 0``) are not points: JTC refuses equal times.  Where the
  acceleration steps (trapezoid), one point cannot carry both sides of the step, so the step
  is two points :data:`STEP_GAP_NS` apart: the segment before it at its end, the segment after
  it ``STEP_GAP_NS`` in.
- The last point is the target at rest (JTC's default refuses a non-zero last velocity).

:func:`trajectory_points` works on any move made of constant-jerk segments, a
:class:`~ascurve_ros.core.profile.MoveProfile` or a move cut short by a stop.
"""

from dataclasses import dataclass
import math
from types import SimpleNamespace

import numpy as np

#: Two points this far apart [ns] carry the two sides of a step in acceleration; the position
#: between them departs from the step's by at most ``|step| x (1 us)^2 / 8``, about 2e-13 m.
STEP_GAP_NS = 1000
#: A jump in acceleration larger than this fraction of the move's largest acceleration is a
#: step; smaller ones are the rounding of a continuous profile.
STEP_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class TrajectoryPoints:
    """
    The points of a move's trajectory, in the units of ``trajectory_msgs/JointTrajectoryPoint``.

    Attributes
    ----------
    time_from_start_ns : numpy.ndarray of int
        Strictly increasing times from the move's start [ns]; the first is 0.
    positions, velocities, accelerations : numpy.ndarray
        The move's state at those times [m, m/s, m/s^2]; the last point is the move's end at
        rest.

    """

    time_from_start_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    def __len__(self):
        """Return the number of points."""
        return len(self.time_from_start_ns)


def _segment_state(move, k, t):
    """Return ``(p, v, a)`` of segment ``k``'s polynomial at move time ``t`` (any ``t``)."""
    s = t - float(move.t0[k])
    j, a, v = float(move.jerk[k]), float(move.a0[k]), float(move.v0[k])
    p = float(move.p0[k]) + s * (v + s * (a / 2.0 + s * j / 6.0))
    return p, v + s * (a + s * j / 2.0), a + s * j


def trajectory_points(move, since=0.0):
    """
    Return the points from which JTC's spline interpolation reproduces ``move``.

    Parameters
    ----------
    move : MoveProfile or StoppedMove
        A move of constant-jerk segments: ``t0, durations, p0, v0, a0, jerk`` per segment,
        ``duration``, ``start`` and ``target`` (its end position).
    since : float
        Where the trajectory begins, from the move's start [s]: 0 for the whole move, later
        for the rest of a running one (its first point is the move's state then, moving).

    Returns
    -------
    TrajectoryPoints
        One point at each boundary between segments of non-zero length (two across a step in
        acceleration), from the start (at rest, or the state at ``since``) at time 0 to the end
        at rest; strictly increasing times from ``since``.  An empty move, or one that has
        ended by ``since``, gives the one point where it rests.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> pts = trajectory_points(plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26))
    >>> len(pts), int(pts.time_from_start_ns[-1]), float(pts.positions[-1])
    (8, 2098071429, 0.27)

    """
    rest_end = (float(move.target), 0.0, 0.0)
    if since > 0.0:
        if since >= float(move.duration):
            return _points([(0, rest_end)])
        move = _tail(move, float(since))
        rest_start = _segment_state(move, 0, 0.0)  # not at rest: where the move is then
    else:
        rest_start = (float(move.start), 0.0, 0.0)
    duration = float(move.duration)
    if duration <= 0.0:
        return _points([(0, rest_start)])
    gap = STEP_GAP_NS * 1e-9
    # Pieces shorter than the gap are bridged (the points around them are at most a few
    # microseconds apart); the rests before and after the move are pieces without an end.
    pieces = [k for k in range(len(move.durations)) if move.durations[k] >= gap]
    scale = max(float(np.max(np.abs(move.a0))), 1e-300)

    def at(k, t_ns, rest):
        # State of piece k at a point's time, or the rest before / after the move.
        return rest if k is None else _segment_state(move, k, t_ns * 1e-9)

    def length(k):
        return math.inf if k is None else float(move.durations[k])

    raw = []
    for before, after in zip([None] + pieces, pieces + [None]):
        end = 0.0 if before is None else float(move.t0[before] + move.durations[before])
        begin = duration if after is None else float(move.t0[after])
        left = at(before, end * 1e9, rest_start)
        right = at(after, begin * 1e9, rest_end)
        tau, tau_next = int(round(end * 1e9)), int(round(begin * 1e9))
        if abs(left[2] - right[2]) <= STEP_RTOL * scale and tau_next - tau < STEP_GAP_NS:
            # Continuous: the longer piece's state at the rounded time (within a gap of its
            # end), so the interpolation error of the rounding stays on the shorter piece.
            if length(before) >= length(after):
                raw.append((tau, at(before, tau, rest_start)))
            else:
                raw.append((tau, at(after, tau, rest_end)))
            continue
        # A step (or bridged pieces): the piece before at its end, the piece after from a gap
        # later (it is at least a gap long).
        raw.append((tau, at(before, tau, rest_start)))
        tau_next = max(tau_next, tau + STEP_GAP_NS)
        raw.append((tau_next, at(after, tau_next, rest_end)))
    return _points(_strictly_increasing(raw))


def _tail(move, since):
    """Return the segments of ``move`` after ``since``, re-based to start at time 0."""
    ends = np.asarray(move.t0) + np.asarray(move.durations)
    rows = []
    for k in range(len(move.durations)):
        if ends[k] <= since:
            continue
        t = max(float(move.t0[k]), since)
        p, v, a = _segment_state(move, k, t)
        rows.append((t - since, float(ends[k]) - t, p, v, a, float(move.jerk[k])))
    t0, durations, p0, v0, a0, jerk = (np.array(c) for c in zip(*rows))
    return SimpleNamespace(t0=t0, durations=durations, p0=p0, v0=v0, a0=a0, jerk=jerk,
                           duration=float(move.duration) - since, start=p0[0],
                           target=float(move.target))


def _strictly_increasing(raw):
    """Drop points whose time does not exceed the one before (pieces shorter than a gap)."""
    kept = [raw[0]]
    for tau, state in raw[1:-1]:
        if tau > kept[-1][0]:
            kept.append((tau, state))
    tau, state = raw[-1]
    while len(kept) > 1 and kept[-1][0] >= tau:
        kept.pop()
    kept.append((max(tau, kept[-1][0] + 1), state))
    return kept


def _points(pairs):
    """Return :class:`TrajectoryPoints` of ``(time_ns, (p, v, a))`` pairs."""
    times = np.array([t for t, _ in pairs], dtype=np.int64)
    states = np.array([s for _, s in pairs], dtype=float).reshape(-1, 3)
    arrays = [times] + [np.ascontiguousarray(states[:, i]) for i in range(3)]
    for arr in arrays:
        arr.setflags(write=False)
    return TrajectoryPoints(*arrays)


def schedule_points(schedule, index):
    """
    Return the points of what a sample schedule streams from grid sample ``index`` on.

    The trajectory begins at sample ``index`` (time 0) with the state the stream has there,
    the rest of a move running then or the position held, and goes on through every move
    placed after it, to the last one's end at rest.  Sent with ``header.stamp`` = sample
    ``index``'s time, no later than that sample is due, it replaces the trajectory a
    controller follows without a seam: up to the first change (a new move, a stop) it is
    the same motion.

    Parameters
    ----------
    schedule : Schedule
        The stream's :class:`~ascurve_ros.core.stream.Schedule` (``hold``, ``rate_hz`` and
        ``moves`` as ``(first_index, last_index, profile)``).
    index : int
        The first grid sample of the trajectory.

    Returns
    -------
    TrajectoryPoints
        Times from sample ``index``'s time [ns], exact grid offsets (sample ``n`` at
        ``round(n * 1e9 / rate_hz)``).

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> from ascurve_ros.core.stream import Schedule
    >>> s = Schedule(0.0, 333.0)
    >>> _ = s.place(plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26), 40)
    >>> pts = schedule_points(s, 7)  # 33 samples of holding at 0, then the move
    >>> int(pts.time_from_start_ns[1]), float(pts.positions[1]), float(pts.positions[-1])
    (99099099, 0.0, 0.27)

    """
    index = int(index)
    rate = float(schedule.rate_hz)

    def grid_ns(n):
        return int(round(n * 1e9 / rate))

    pairs = []
    moves = [(first, profile) for first, last, profile in schedule.moves if last >= index]
    if not moves or moves[0][0] > index:
        held = schedule.at([index])[0][0]
        pairs.append((0, (float(held), 0.0, 0.0)))
    for first, profile in moves:
        if first < index:
            pts, offset = trajectory_points(profile, since=(index - first) / rate), 0
        else:
            pts, offset = trajectory_points(profile), grid_ns(first) - grid_ns(index)
        for t, p, v, a in zip(pts.time_from_start_ns, pts.positions, pts.velocities,
                              pts.accelerations):
            if not pairs or int(t) + offset > pairs[-1][0]:
                pairs.append((int(t) + offset, (float(p), float(v), float(a))))
    return _points(pairs)


def sync_schedule_points(schedule, index):
    """
    Return the points of what a schedule of synchronized moves streams from ``index`` on.

    The counterpart of :func:`schedule_points` for several joints: the position held (or the
    rest of the move running) at sample ``index``, then every move placed after it, each the
    points of its path ``s(t)`` (:func:`trajectory_points`) mapped to the joints (``start + s *
    distance``, velocities and accelerations scaled likewise).  Each joint is then an affine
    image of the path's constant-jerk pieces, which JTC's quintic splines reproduce exactly.

    Parameters
    ----------
    schedule : Schedule
        The stream's :class:`~ascurve_ros.core.stream.Schedule` of
        :class:`~ascurve_ros.core.multiaxis.SyncMove` moves (a vector ``hold``).
    index : int
        The first grid sample of the trajectory (time 0).

    Returns
    -------
    TrajectoryPoints
        ``positions``, ``velocities``, ``accelerations`` of shape ``(points, joints)``; times
        from sample ``index``'s time [ns] on the grid's exact offsets; the last point each
        joint's target at rest.

    Examples
    --------
    >>> from ascurve_ros.core.multiaxis import plan_sync_move
    >>> from ascurve_ros.core.stream import Schedule
    >>> m = plan_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4],
    ...                    beta=0.5, gamma=1.26)
    >>> s = Schedule([0.0, 0.0], 333.0)
    >>> _ = s.place(m, 40)
    >>> pts = sync_schedule_points(s, 7)
    >>> pts.positions.shape, pts.positions[-1].tolist()
    ((9, 2), [0.2, 0.1])

    """
    index = int(index)
    rate = float(schedule.rate_hz)

    def grid_ns(n):
        return int(round(n * 1e9 / rate))

    rows = []
    moves = [(first, m) for first, last, m in schedule.moves if last >= index]
    if not moves or moves[0][0] > index:
        held = np.atleast_1d(np.asarray(schedule.at([index])[0][0], dtype=float))
        rows.append((0, held, np.zeros(held.size), np.zeros(held.size)))
    for first, move in moves:
        if first < index:
            pts, offset = trajectory_points(move.path, since=(index - first) / rate), 0
        else:
            pts, offset = trajectory_points(move.path), grid_ns(first) - grid_ns(index)
        d = np.asarray(move.distance, dtype=float)
        for t, u, uv, ua in zip(pts.time_from_start_ns, pts.positions, pts.velocities,
                                pts.accelerations):
            if rows and int(t) + offset <= rows[-1][0]:
                continue
            p = (np.asarray(move.target, dtype=float) if u >= move.path.target
                 else move.start + u * d)
            rows.append((int(t) + offset, p, uv * d, ua * d))
    times = np.array([r[0] for r in rows], dtype=np.int64)
    arrays = [times] + [np.array([r[i] for r in rows], dtype=float) for i in (1, 2, 3)]
    for arr in arrays:
        arr.setflags(write=False)
    return TrajectoryPoints(*arrays)
