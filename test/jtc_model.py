"""
A model of what ros2_control's joint_trajectory_controller does with a JointTrajectory.

JTC here is Jazzy's (ros2_controllers 4.x); the model is written from its published definitions.

Rules modelled (``JointTrajectoryController::validate_trajectory_msg`` and
``Trajectory::sample`` / ``interpolate_between_points`` in ``joint_trajectory_controller``):

- refused: joint names whose count differs from the controller's (``allow_partial_joints_goal``
  false, the default), an empty name list, no points, a name the controller does not have; a
  last point whose velocity exceeds single-precision epsilon while
  ``allow_nonzero_velocity_at_trajectory_end`` is false (the default); a non-zero
  ``header.stamp`` whose stamp + last ``time_from_start`` is before now ("ends in the past");
  ``time_from_start`` not strictly increasing; positions missing or of the wrong length (with
  ``allow_integration_in_goal_trajectories`` false, the default); velocities or accelerations
  neither empty nor of the joint count; effort given to a controller without an effort command
  interface.
- followed: a zero stamp starts the trajectory at the controller's first sample of it; between
  two points the position is the polynomial of lowest degree matching what both points give
  (linear from positions only, cubic with velocities, quintic with velocities and
  accelerations); before the first point's time the controller interpolates from the state it
  had when the message arrived; after the last, it holds the last point.

- over time (:class:`Controller`, ``JointTrajectoryController::update`` with
  ``Trajectory::set_point_before_trajectory_msg``): every accepted message replaces the
  trajectory being followed (``topic_callback`` always stores the newest); the state it starts
  from is the measured one, or the last command with ``interpolate_from_desired_state``.

Times are integer nanoseconds, as in ``builtin_interfaces/Duration`` and ``rclcpp::Time``.
The model works on plain Python data (no rclpy), see :func:`from_message` for a message.
"""

from dataclasses import dataclass, field

import numpy as np

FLOAT32_EPS = float(np.finfo(np.float32).eps)


@dataclass
class Point:
    """One trajectory point: ``time_from_start`` [ns] and the per-joint lists."""

    time_from_start_ns: int
    positions: list
    velocities: list = field(default_factory=list)
    accelerations: list = field(default_factory=list)
    effort: list = field(default_factory=list)


@dataclass
class Trajectory:
    """A JointTrajectory: ``header.stamp`` [ns], joint names and points."""

    stamp_ns: int
    joint_names: list
    points: list


@dataclass
class Params:
    """The JTC parameters that decide acceptance, with their Jazzy defaults."""

    joints: list
    allow_partial_joints_goal: bool = False
    allow_nonzero_velocity_at_trajectory_end: bool = False
    allow_integration_in_goal_trajectories: bool = False
    has_effort_command_interface: bool = False


def from_message(msg):
    """Return the :class:`Trajectory` of a ``trajectory_msgs/JointTrajectory`` message."""
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    points = [Point(p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec,
                    list(p.positions), list(p.velocities), list(p.accelerations),
                    list(p.effort)) for p in msg.points]
    return Trajectory(stamp, list(msg.joint_names), points)


def from_points(points, joint_name, stamp_ns=0):
    """
    Return the :class:`Trajectory` of :class:`~ascurve_ros.core.trajectory.TrajectoryPoints`.

    ``joint_name`` is one name (values one per point) or a list of names (values of shape
    ``(points, joints)``, as ``core.trajectory.sync_schedule_points`` gives them).
    """
    if isinstance(joint_name, str):
        names, rows = [joint_name], lambda x: [[float(v)] for v in x]
    else:
        names, rows = list(joint_name), lambda x: [[float(v) for v in r] for r in x]
    pts = [Point(int(t), p, v, a)
           for t, p, v, a in zip(points.time_from_start_ns, rows(points.positions),
                                 rows(points.velocities), rows(points.accelerations))]
    return Trajectory(int(stamp_ns), names, pts)


def rejection(traj, params, now_ns=0):
    """
    Return why JTC refuses ``traj``, or None when it accepts it.

    Parameters
    ----------
    traj : Trajectory
        The message.
    params : Params
        The controller's parameters.
    now_ns : int
        The controller's clock when the message arrives [ns].

    Returns
    -------
    str or None
        The reason, in JTC's words where it logs one.

    """
    n = len(traj.joint_names)
    if not params.allow_partial_joints_goal and n != len(params.joints):
        return "Joints on incoming trajectory don't match the controller joints."
    if n == 0:
        return 'Empty joint names on incoming trajectory.'
    if not traj.points:
        return 'Empty trajectory received.'
    for name in traj.joint_names:
        if name not in params.joints:
            return "Incoming joint %s doesn't match the controller's joints." % name
    if not params.allow_nonzero_velocity_at_trajectory_end:
        for name, v in zip(traj.joint_names, traj.points[-1].velocities):
            if abs(v) > FLOAT32_EPS:
                return 'Velocity of last trajectory point of joint %s is not zero: %.15f' % (
                    name, v)
    if traj.stamp_ns != 0 and traj.stamp_ns + traj.points[-1].time_from_start_ns < now_ns:
        return 'Received trajectory with non-zero start time that ends in the past'
    previous = 0
    for i, pt in enumerate(traj.points):
        if i > 0 and pt.time_from_start_ns <= previous:
            return ('Time between points %d and %d is not strictly increasing' % (i - 1, i))
        previous = pt.time_from_start_ns
        fields = (('positions', pt.positions), ('velocities', pt.velocities),
                  ('accelerations', pt.accelerations))
        if params.allow_integration_in_goal_trajectories:
            if not any(values for _, values in fields):
                return 'The given trajectory has no position, velocity, or acceleration points.'
            bad = [name for name, values in fields if values and len(values) != n]
        else:
            bad = [name for name, values in fields
                   if len(values) != n and not (values == [] and name != 'positions')]
        if bad:
            return 'Mismatch between joint_names size and %s at point #%d.' % (bad[0], i)
        if pt.effort and not params.has_effort_command_interface:
            return ('Trajectories with effort fields are only supported for controllers '
                    "using the 'effort' command interface.")
    return None


def _quintic(pa, va, aa, pb, vb, ab, T, s):
    """
    Return ``(p, v, a)`` at ``s`` of the quintic with the given values at 0 and ``T``.

    The three high coefficients solve the end conditions (a 3 x 3 linear system), the three
    low ones are the start values.
    """
    c0, c1, c2 = pa, va, aa / 2.0
    m = np.array([[T ** 3, T ** 4, T ** 5],
                  [3 * T ** 2, 4 * T ** 3, 5 * T ** 4],
                  [6 * T, 12 * T ** 2, 20 * T ** 3]])
    rhs = np.array([pb - (c0 + c1 * T + c2 * T * T), vb - (c1 + 2 * c2 * T), ab - 2 * c2])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    p = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    v = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    a = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return p, v, a


def _cubic(pa, va, pb, vb, T, s):
    """Return ``(p, v, a)`` at ``s`` of the cubic with the given values at 0 and ``T``."""
    m = np.array([[T ** 2, T ** 3], [2 * T, 3 * T ** 2]])
    c2, c3 = np.linalg.solve(m, np.array([pb - pa - va * T, vb - va]))
    return (pa + s * (va + s * (c2 + s * c3)), va + s * (2 * c2 + s * 3 * c3),
            2 * c2 + 6 * c3 * s)


def _segment(a, b, T, s, j):
    """Interpolate joint ``j`` between points ``a`` and ``b`` (``T`` apart) at ``s`` [s]."""
    if s < 0.0 or s > T:  # clamped to the segment, and then linear in JTC
        s = min(max(s, 0.0), T)
        vel = acc = False
    else:
        vel = bool(a.velocities) and bool(b.velocities)
        acc = bool(a.accelerations) and bool(b.accelerations)
    pa, pb = a.positions[j], b.positions[j]
    if vel and acc:
        return _quintic(pa, a.velocities[j], a.accelerations[j], pb, b.velocities[j],
                        b.accelerations[j], T, s)
    if vel:
        return _cubic(pa, a.velocities[j], pb, b.velocities[j], T, s)
    slope = (pb - pa) / T if T != 0.0 else 0.0
    return pa + slope * s, slope, 0.0


def sample(traj, start_ns, t_ns, before=None, j=0):
    """
    Return ``(p, v, a)`` of joint ``j`` that JTC commands at time ``t_ns``.

    Parameters
    ----------
    traj : Trajectory
        An accepted trajectory.
    start_ns : int
        When the trajectory starts: its stamp, or for a zero stamp the controller's first
        sample of it [ns].
    t_ns : int
        The controller's time [ns], >= the arrival time.
    before : Point or None
        The state when the message arrived (``time_from_start_ns`` = the arrival time); needed
        only when the first point lies in the future.
    j : int
        The joint's index in the message.

    Returns
    -------
    tuple of float
        Position, velocity, acceleration.

    """
    pts = traj.points
    first = start_ns + pts[0].time_from_start_ns
    if t_ns < first:
        if before is None:
            raise ValueError('the first point lies in the future: give the state before it')
        return _segment(before, pts[0], (first - before.time_from_start_ns) * 1e-9,
                        (t_ns - before.time_from_start_ns) * 1e-9, j)
    for a, b in zip(pts[:-1], pts[1:]):
        t0 = start_ns + a.time_from_start_ns
        t1 = start_ns + b.time_from_start_ns
        if t0 <= t_ns < t1:
            return _segment(a, b, (t1 - t0) * 1e-9, (t_ns - t0) * 1e-9, j)
    last = pts[-1]
    return (last.positions[j], last.velocities[j] if last.velocities else 0.0,
            last.accelerations[j] if last.accelerations else 0.0)


def sample_joints(traj, start_ns, t_ns, before=None):
    """Return ``(p, v, a)`` arrays, one value per joint of ``traj``, as :func:`sample`."""
    out = np.array([sample(traj, start_ns, t_ns, before, j)
                    for j in range(len(traj.joint_names))])
    return out[:, 0], out[:, 1], out[:, 2]


class Controller:
    """
    JTC's update loop, for messages arriving over time (``update`` in the controller).

    - An accepted message replaces the trajectory being followed, always (the topic callback
      stores it; the next update takes it in place of the current one, which is dropped).
    - On the first update with a new trajectory, the state it starts from ("the point before
      the trajectory") is the measured state at that update, or, with
      ``interpolate_from_desired_state``, the last command and the time of the update that
      computed it.  A missing acceleration in that state counts as zero when the trajectory
      gives accelerations.  That state matters only while the first point lies in the future.
    - A zero stamp starts the trajectory at that first update.  The trajectory's clock starts
      at that update's time and then advances by the update period.
    - Each update samples the desired state at the trajectory's clock and the command sent to
      the hardware one period later.

    Parameters
    ----------
    params : Params
        What decides acceptance.
    interpolate_from_desired_state : bool
        JTC's parameter of that name (default false: start from the measured state).

    Attributes
    ----------
    rejections : list of str
        The reason for each refused message.
    accepted : int
        Messages accepted.

    """

    def __init__(self, params, interpolate_from_desired_state=False):
        self.params = params
        self.from_desired = interpolate_from_desired_state
        self.pending = None
        self.current = None
        self.first_sample = True
        self.start_ns = None
        self.before = None
        self.clock_ns = None
        self.last_command = None
        self.last_command_ns = None
        self.rejections = []
        self.accepted = 0

    def receive(self, traj, now_ns):
        """Take a message arriving at ``now_ns``; return why it was refused, or None."""
        reason = rejection(traj, self.params, now_ns)
        if reason is None:
            self.pending = traj
            self.accepted += 1
        else:
            self.rejections.append(reason)
        return reason

    def update(self, time_ns, period_ns, measured):
        """
        Run one update.

        Parameters
        ----------
        time_ns : int
            The update's time [ns].
        period_ns : int
            The update period [ns].
        measured : Point
            The joints' measured state (positions, and velocities if the hardware has them).

        Returns
        -------
        tuple or None
            ``(desired, command)``, each ``(p, v, a)``, or None without a trajectory: floats
            for a controller of one joint, arrays (one value per joint, in the message's
            order) for several.

        """
        if self.pending is not None:
            self.current, self.pending = self.pending, None
            self.first_sample = True
        if self.current is None:
            return None
        if self.first_sample:
            self.first_sample = False
            if self.from_desired and self.last_command is not None:
                p, v, a = (list(np.atleast_1d(x)) for x in self.last_command)
                before = Point(self.last_command_ns, p, v, a)
            else:
                before = Point(time_ns, list(measured.positions), list(measured.velocities),
                               list(measured.accelerations))
            first = self.current.points[0]
            if not before.velocities and first.velocities:
                before.velocities = [0.0] * len(before.positions)
            if not before.accelerations and first.accelerations:
                before.accelerations = [0.0] * len(before.positions)
            self.before = before
            self.start_ns = self.current.stamp_ns or time_ns
            self.clock_ns = time_ns
        else:
            self.clock_ns += period_ns
        if len(self.params.joints) == 1:
            desired = sample(self.current, self.start_ns, self.clock_ns, self.before)
            command = sample(self.current, self.start_ns, self.clock_ns + period_ns,
                             self.before)
        else:
            desired = sample_joints(self.current, self.start_ns, self.clock_ns, self.before)
            command = sample_joints(self.current, self.start_ns, self.clock_ns + period_ns,
                                    self.before)
        self.last_command, self.last_command_ns = command, time_ns
        return desired, command


def follow(messages, params, delays_ns, from_desired=False, period_ns=1_000_000,
           tail_ns=200_000_000, to_last_point=False):
    """
    Run a :class:`Controller` over a stream; return the times, desired states and controller.

    The hardware follows the command exactly (position and velocity measured, no acceleration
    state interface); it starts at the first message's first point, at rest.

    Parameters
    ----------
    messages : list of (int, Trajectory)
        ``(send_ns, message)`` in the order sent.
    params : Params
        The controller's parameters.
    delays_ns : sequence of float
        Transport delay of each message [ns]; messages arrive in order (a late one holds back
        those after it, as a reliable DDS writer delivers).
    from_desired : bool
        ``interpolate_from_desired_state``.
    period_ns : int
        Update period [ns]; the updates run on its multiples from the first arrival on.
    tail_ns : int
        How long the updates go on after the last arrival [ns] (after the last message's
        last point if ``to_last_point`` and that is later).
    to_last_point : bool
        Run past the last message's last point too.

    Returns
    -------
    tuple
        ``(times, desired, controller)``: the trajectory clock of every update that had a
        trajectory and the desired positions there (floats for one joint, a row per update for
        several), and the controller, its ``arrivals`` the arrival time of each message.

    """
    ctl = Controller(params, interpolate_from_desired_state=from_desired)
    arrivals, last = [], 0
    for (send_ns, _), d in zip(messages, delays_ns):
        last = max(send_ns + int(d), last)
        arrivals.append(last)
    ctl.arrivals = arrivals
    end = max(arrivals)
    if to_last_point:
        last_msg = messages[-1][1]
        end = max(end, last_msg.stamp_ns + last_msg.points[-1].time_from_start_ns)
    end += tail_ns
    t = (arrivals[0] // period_ns + 1) * period_ns
    first = messages[0][1].points[0]
    i, times, desired = 0, [], []
    measured = Point(0, list(first.positions), [0.0] * len(first.positions))
    while t <= end:
        while i < len(messages) and arrivals[i] <= t:
            ctl.receive(messages[i][1], arrivals[i])
            i += 1
        out = ctl.update(t, period_ns, measured)
        if out is not None:
            (p, _, _), (pc, vc, _) = out
            measured = Point(0, np.atleast_1d(pc).tolist(), np.atleast_1d(vc).tolist())
            times.append(ctl.clock_ns)
            desired.append(p)
        t += period_ns
    return np.array(times), np.array(desired), ctl


def planned(parts, times_ns, stamp):
    """
    Return the planned positions of moves run one after another, to compare a run with.

    Parameters
    ----------
    parts : list of (int, move)
        ``(first_index, move)`` in order; a move has ``start`` and ``sample(t)`` (positions
        first), one joint's profile or a synchronized move of several.
    times_ns : numpy.ndarray
        The times [ns].
    stamp : callable
        ``stamp(index)``: the time of a grid sample [ns].

    Returns
    -------
    numpy.ndarray
        A position per time (one joint) or a row of them per time (several); the first move's
        start before it begins.

    """
    start = np.asarray(parts[0][1].start, dtype=float)
    out = np.empty(times_ns.shape + start.shape)
    out[...] = start
    for first, move in parts:
        after = times_ns >= stamp(first)
        out[after] = move.sample((times_ns[after] - stamp(first)) * 1e-9)[0]
    return out
