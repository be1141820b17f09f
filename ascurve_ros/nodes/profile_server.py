"""
profile_server: plans each ``move_goal`` with the core and streams it as 333 Hz setpoints.

Topics (relative names):

- in ``move_goal`` (``std_msgs/Float64``): absolute target of the stage [m] (a server of one
  joint).
- in ``joint_goal`` (``sensor_msgs/JointState``): targets of named joints (names +
  positions); joints not named stay where they are.  With several ``joint_names`` all joints
  move together on the straight line to the target (``core.multiaxis``), and the setpoints,
  ``joint_trajectory`` and ``move_plan`` carry every joint (``<joint>.<key>`` values).
- out ``setpoint`` (``trajectory_msgs/JointTrajectory``), streamed all the time, holding
  position when idle: in ``window`` mode (the default) every ``send_period_s`` a window of the
  samples from the one due now to ``window_s`` ahead (``header.stamp`` = the first sample's
  time, ``time_from_start`` each sample's exact offset from it); in ``point`` mode one sample
  per message, stamped with its time.
- out ``move_plan`` (``diagnostic_msgs/DiagnosticStatus``): one per goal, OK with the plan or
  ERROR with the reason; a stopped move's plan again, with ``stopped`` and where it ends.
- out ``joint_trajectory`` (``trajectory_msgs/JointTrajectory``): each accepted move once, when
  it is placed, as the few points from which joint_trajectory_controller's splines reproduce it
  exactly (``core.trajectory.schedule_points``), stamped with the sample due then and carrying
  what runs before the move (the rest of the move before it, or the hold), so that replacing
  the controller's trajectory leaves no seam; after a stop, the same once more.
- in ``joint_states`` (``sensor_msgs/JointState``): at start, the stage position to stream from
  (waiting at most ``start_position_timeout_s``, then ``initial_position`` with a WARN).
- service ``~/stop`` (``std_srvs/Trigger``): stop the running move as soon as the limits allow
  (``core.stop``) and clear the queued goals.
- out ``/diagnostics``.
- in ``vibration_report`` (``diagnostic_msgs/DiagnosticStatus``): with ``adapt_frequency`` the
  monitor's fit of a move's ringing becomes the model frequency of the next move.

Goals: with ``goal_policy: reject`` a goal that arrives while a move runs or is planned is
refused; with ``queue`` it waits (at most ``queue_size`` goals) and runs after the moves before
it.  The first queued goal is planned during the move before it (from that move's target), so
its move follows that move's last sample without waiting for a tuning.  Every goal is answered
on ``move_plan`` exactly once: accepted, or refused with the reason (also when a stop clears it
from the queue).

Sample grid: sample ``n`` has the time ``t0 + n / rate_hz``.  Each tick sends every sample
whose time has come (in window mode: up to ``window_s`` ahead) that has not been sent, in order,
so a late tick neither drops nor stretches the profile; a window also repeats the samples sent
before that are not yet due, with the same values (``core.stream.Schedule``).  A move (and a
stop) starts on the first sample not yet sent; a queued move whose plan is ready when the window
that sends the last move's end goes out (up to ``window_s`` before that end) starts in that
window, on the sample after that end.  A move's ``k``-th sample is the profile at
``k / rate_hz``, the last one the target at rest.
"""

from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
import math
import threading

from ascurve_ros.core import robust
from ascurve_ros.core.adapt import adapt_frequency
from ascurve_ros.core.multiaxis import predict_axes
from ascurve_ros.core.planning import (joint_modes, plan_goal, plan_goal_stop, plan_sync_goal,
                                       plan_sync_stop, search_of)
from ascurve_ros.core.stream import Schedule
from ascurve_ros.core.trajectory import schedule_points, sync_schedule_points
from ascurve_ros.core.tuning import tau_m
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import (axis_values, JOINT_GOAL, JOINT_STATES, JOINT_TRAJECTORY,
                                  MOVE_GOAL, MOVE_PLAN, MovePlan, RejectedGoal, SETPOINT,
                                  VIBRATION_REPORT, VibrationReport)
from ascurve_ros.nodes.realtime import raise_priority
from ascurve_ros.nodes.runtime import (DiagnosticsPublisher, ERROR, key_values, NodeParameters,
                                       OK, plan_qos, reliable_qos, run, to_stamp, values_of,
                                       WARN)
from ascurve_ros.nodes.watchdog import StreamWatchdog
from ascurve_ros.params import joint_names, joint_settings, shape_parameters
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


NODE_NAME = 'profile_server'
#: Idle samples are skipped (not sent late) when the stream lags by more than this [s].
MAX_IDLE_BACKLOG_S = 1.0
#: Goals are kept until taken (keep-all): a burst of goals is answered one by one, none is
#: dropped by a full subscription history (a keep-last depth of 100 lost all but ~115 of 600).
GOAL_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: A goal closer than this to the current position counts as equal to it [m].
SAME_POSITION_M = 1e-9
#: Parameters that shape the next move (a change applies from the next goal).
SHAPE_PARAMETERS = frozenset(shape_parameters(NODE_NAME))
#: The stage position is read best effort, which matches reliable publishers as well.
JOINT_STATES_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
#: joint_trajectory is volatile: a controller that starts late must not run an old move.
TRAJECTORY_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: A problem with the joint_states input is logged at most this often [s].
INPUT_LOG_PERIOD_S = 5.0


def trajectory_message(points, joint_name, stamp_ns=0):
    """
    Return a ``JointTrajectory`` of :class:`~ascurve_ros.core.trajectory.TrajectoryPoints`.

    Parameters
    ----------
    points : TrajectoryPoints
        The points.
    joint_name : str
        The one joint.
    stamp_ns : int
        ``header.stamp``: the time of the first point [ns] (0: JTC starts it on receipt).

    Returns
    -------
    trajectory_msgs.msg.JointTrajectory
        Every point with position, velocity and acceleration.

    """
    msg = JointTrajectory()
    msg.header.stamp = to_stamp(int(stamp_ns))
    msg.joint_names = [joint_name]
    for t, p, v, a in zip(points.time_from_start_ns, points.positions, points.velocities,
                          points.accelerations):
        t = int(t)
        msg.points.append(JointTrajectoryPoint(
            positions=[float(p)], velocities=[float(v)], accelerations=[float(a)],
            time_from_start=Duration(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)))
    return msg


def joints_schedule_message(schedule, index, joint_names, stamp_ns):
    """
    Return the ``JointTrajectory`` a schedule of synchronized moves streams from ``index`` on.

    The points are ``core.trajectory.sync_schedule_points``: the position held (or the rest
    of the move running) at sample ``index``, then every move placed after it, which JTC's
    quintic splines reproduce exactly on every joint.

    Parameters
    ----------
    schedule : Schedule
        The stream's schedule of ``SyncMove`` moves (vector ``hold``).
    index : int
        The first grid sample of the trajectory (time 0).
    joint_names : sequence of str
        The joints, in the moves' order.
    stamp_ns : int
        ``header.stamp``: sample ``index``'s time [ns].

    Returns
    -------
    trajectory_msgs.msg.JointTrajectory
        Every point with every joint's position, velocity and acceleration.

    """
    points = sync_schedule_points(schedule, index)
    msg = JointTrajectory()
    msg.header.stamp = to_stamp(int(stamp_ns))
    msg.joint_names = list(joint_names)
    for t, p, v, a in zip(points.time_from_start_ns, points.positions, points.velocities,
                          points.accelerations):
        t = int(t)
        msg.points.append(JointTrajectoryPoint(
            positions=[float(x) for x in p], velocities=[float(x) for x in v],
            accelerations=[float(x) for x in a],
            time_from_start=Duration(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)))
    return msg


def _shape_values(settings):
    """Return the values of the parameters that shape a move (all that planning reads)."""
    return {name: settings[name] for name in SHAPE_PARAMETERS}


def _band_note(tuning):
    """Return what a robust or dual tuning adds to a plan's summary: its worst case."""
    worst = getattr(tuning, 'worst_settled_at_s', None)
    if worst is None:
        return ''
    how = '%s, %s search' % (tuning.mode, tuning.search) if tuning.search else tuning.mode
    return '; %s: worst settling %.4g s from the start over the band, at %.4g Hz' % (
        how, worst, tuning.worst_frequency_hz)


def _fmt(x):
    """Format a position (one joint) or positions (several) for the log [m]."""
    return '%r' % x if np.ndim(x) == 0 else '[%s]' % ', '.join('%.6g' % v for v in x)


class Planning:
    """A goal being planned on the planner thread, from ``start``."""

    def __init__(self, move_id, target, settings, future, start):
        self.move_id = move_id
        self.target = target
        self.settings = settings
        self.future = future
        self.start = start


class Move:
    """A planned move placed on the sample grid."""

    def __init__(self, move_id, profile, first_index, rate_hz, settings=None):
        self.move_id = move_id
        self.first_index = first_index
        self.rate_hz = rate_hz
        self.settings = settings
        self.plan = None
        self.goal = None  # the PlannedSyncGoal of a move of several joints
        self.stopping = False
        self.place(profile)

    def place(self, profile):
        """Take ``profile`` as the move's (the first sample stays; a stop shortens it)."""
        self.profile = profile
        self.last_k = int(math.ceil(profile.duration * self.rate_hz - 1e-9))
        self.last_index = self.first_index + self.last_k


class ProfileServer(Node):
    """The profile server node (see the module docstring)."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = NodeParameters(self, NODE_NAME, on_change=self._on_params)
        self.add_on_set_parameters_callback(self._check_limits)
        settings = self.params.values
        self.rate_hz = settings['rate_hz']
        self.joint_names = joint_names(settings)
        self.multi = len(self.joint_names) > 1
        self.joints = joint_settings(NODE_NAME, settings) if self.multi else None
        self.joint_name = ','.join(self.joint_names) if self.multi else settings['joint_name']
        self.known = {}  # joint positions seen on joint_states before the start (several)
        # None until the stage position is known (joint_states, or initial_position after
        # start_position_timeout_s): nothing is streamed before, so nothing can jump.
        self.position = None
        self.schedule = None
        self.window_mode = settings['setpoint_mode'] == 'window'
        self.window_samples = max(int(round(settings['window_s'] * self.rate_hz)), 1)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start_grid()
        self.start_deadline_ns = (self.t0_steady_ns
                                  + int(settings['start_position_timeout_s'] * 1e9))
        self.move = None
        self.planning = None
        # The first queued goal planned ahead, during the move before it (see _plan_ahead).
        self.ahead = None
        self.planned_ahead = 0
        self.queue = deque()
        self.stops = 0
        self.bad_joint_states = 0
        self.start_source = None
        self.input_logged = {}
        self.planner = ThreadPoolExecutor(max_workers=1, thread_name_prefix='planner')
        self.kernels_asked = False
        self._prepare_kernels_if_needed()
        self.goals = 0
        self.accepted = 0
        self.accepted_id = None
        self.rejected = 0
        self.sent = 0
        self.late_ticks = 0
        self.max_backlog = 0
        self.skipped_idle = 0
        self.late_samples = 0
        self.max_lag_s = 0.0
        self.messages = 0
        self.last_reason = ''
        self.setpoint_pub = self.create_publisher(JointTrajectory, SETPOINT, reliable_qos(1000))
        self.trajectory_pub = self.create_publisher(JointTrajectory, JOINT_TRAJECTORY,
                                                    TRAJECTORY_QOS)
        self.plan_pub = self.create_publisher(DiagnosticStatus, MOVE_PLAN, plan_qos())
        self.goal_sub = self.create_subscription(Float64, MOVE_GOAL, self._on_goal, GOAL_QOS)
        self.joint_goal_sub = self.create_subscription(JointState, JOINT_GOAL,
                                                       self._on_joint_goal, GOAL_QOS)
        self.stop_srv = self.create_service(Trigger, '~/stop', self._on_stop)
        self.joint_sub = self.create_subscription(JointState, JOINT_STATES,
                                                  self._on_joint_states, JOINT_STATES_QOS)
        self.report_sub = self.create_subscription(DiagnosticStatus, VIBRATION_REPORT,
                                                   self._on_report, reliable_qos(100))
        self.adaptations = 0
        period = settings['send_period_s'] if self.window_mode else 1.0 / self.rate_hz
        self.timer = self.create_timer(period, self._tick, clock=self.steady)
        self.timer_period = period
        self.stalls_seen = 0
        self.watchdog = StreamWatchdog(self, settings['stall_timeout_s'], self._stream_state,
                                       self._restart_timer)
        self.diagnostics = DiagnosticsPublisher(self, settings['diagnostics_period_s'],
                                                self._health, self.joint_name)
        self.realtime, text = raise_priority(settings['realtime_priority'])
        (self.get_logger().info if self.realtime or not settings['realtime_priority']
         else self.get_logger().warning)(text)
        if self.window_mode:
            self.stream_text = ('windows of %d samples (%g s ahead) every %g s'
                                % (self.window_samples, settings['window_s'], period))
        else:
            self.stream_text = 'one sample per message'
        if settings['start_position_timeout_s'] > 0.0:
            self.get_logger().info('waiting up to %g s for the position of %s on joint_states'
                                   % (settings['start_position_timeout_s'], self.joint_name))

    # -- start position ----------------------------------------------------------------------

    def _start_grid(self):
        """Begin the sample grid now: sample 0 is the first one sent."""
        # The grid is paced by the steady clock (a step of the system clock must neither
        # freeze nor rush the stream); stamps are ROS time: t0 plus the grid offset.
        self.t0_ns = self.get_clock().now().nanoseconds
        self.t0_steady_ns = self.steady.now().nanoseconds
        self.next_index = 0  # the first sample not sent yet
        self.last_due = -1

    def _prepare_kernels_if_needed(self):
        """With ``tuning`` robust or dual, load the tuner's compiled kernels in the background."""
        if self.kernels_asked or self.params.values['tuning'] not in ('robust', 'dual'):
            return
        self.kernels_asked = True
        # A thread of its own that the process does not wait for at exit: the first start
        # after an install compiles them (about 20 s), and a Ctrl-C must not wait.
        # A goal planned meanwhile waits for the kernels it needs (numba's compile lock).
        self.get_logger().info('loading the compiled kernels of the robust tuner (compiled on '
                               'the first start after an install, then cached)')
        threading.Thread(target=self._prepare_kernels, name='kernels', daemon=True).start()

    def _prepare_kernels(self):
        """Load (or, the first time after an install, compile) the robust tuner's kernels."""
        seconds = robust.prepare()
        try:
            self.get_logger().info('compiled kernels of the robust tuner ready in %.2f s'
                                   % seconds)
        except Exception:  # noqa: B902  (the node was destroyed meanwhile: nobody to tell)
            pass

    def _start_at(self, position, source):
        """Take the stage position and begin streaming from it."""
        self.position = position
        self.schedule = Schedule(position, self.rate_hz)
        self.start_source = source
        if self.joint_sub is not None:
            self.destroy_subscription(self.joint_sub)
            self.joint_sub = None
        self._start_grid()
        self._next_goal()
        settings = self.params.values
        if self.multi:
            self.get_logger().info(
                'streaming %s setpoints at %g Hz from %s m (%s), %s; synchronized straight-line '
                'moves, profile %s, tuning %s; %s' % (
                    self.joint_name, self.rate_hz, _fmt(position), source, self.stream_text,
                    settings['profile'], settings['tuning'], '; '.join(
                        '%s: [%g, %g] m, %g m/s, %g m/s^2, model fn %g Hz'
                        % (j, s['min_position'], s['max_position'], s['max_velocity'],
                           s['max_acceleration'], s['natural_frequency_hz'])
                        for j, s in self.joints.items())))
            for j, x in zip(self.joint_names, position):
                lo, hi = self.joints[j]['min_position'], self.joints[j]['max_position']
                if not lo <= x <= hi:
                    self.get_logger().warning('%s is at %r m, outside its travel limits [%r, '
                                              '%r] m' % (j, x, lo, hi))
            return
        text = ('streaming %s setpoints at %g Hz from %g m (%s), %s; limits [%g, %g] m; '
                'profile %s, tuning %s, model fn %g Hz'
                % (self.joint_name, self.rate_hz, position, source, self.stream_text,
                   settings['position_min'], settings['position_max'], settings['profile'],
                   settings['tuning'], settings['natural_frequency_hz']))
        self.get_logger().info(text)
        lo, hi = settings['position_min'], settings['position_max']
        if not lo <= position <= hi:
            self.get_logger().warning('the stage is at %r m, outside the travel limits [%r, %r] '
                                      'm; goals must still lie within them' % (position, lo, hi))

    def _await_start(self):
        """Return whether the position is known, falling back when the wait is over."""
        if self.position is not None:
            return True
        if self.steady.now().nanoseconds < self.start_deadline_ns:
            return False
        settings = self.params.values
        x0, timeout = settings['initial_position'], settings['start_position_timeout_s']
        if self.multi:
            x0 = np.array([self.joints[j]['initial_position'] for j in self.joint_names])
            x0 = np.array([self.known.get(j, x) for j, x in zip(self.joint_names, x0)])
            if timeout > 0.0:
                self.get_logger().warning(
                    'no joint_states with the positions of all of %s within %g s (seen: %s): '
                    'starting from %s m' % (self.joint_name, timeout,
                                            sorted(self.known) or 'none', _fmt(x0)))
            self._start_at(x0, 'initial_position')
            return True
        if timeout > 0.0:
            self.get_logger().warning(
                'no joint_states with the position of %s within %g s: starting from '
                'initial_position %g m; if the stage is elsewhere, the first setpoint moves it '
                'there at once' % (self.joint_name, timeout, x0))
        self._start_at(x0, 'initial_position')
        return True

    def _on_joint_states(self, msg):
        if self.position is not None:
            return
        if self.multi:
            return self._on_joints_states(msg)
        names = list(msg.name)
        if self.joint_name not in names:
            return self._bad_joint_states('name', 'joint_states without %s (names %s): ignored'
                                          % (self.joint_name, names))
        i = names.index(self.joint_name)
        if i >= len(msg.position):
            return self._bad_joint_states('length', 'joint_states without a position for %s '
                                          '(%d names, %d positions): ignored'
                                          % (self.joint_name, len(names), len(msg.position)))
        x = float(msg.position[i])
        if not math.isfinite(x):
            return self._bad_joint_states('value', 'joint_states position of %s is %r: ignored'
                                          % (self.joint_name, x))
        self._start_at(x, 'joint_states')

    def _on_joints_states(self, msg):
        """Collect the start positions of several joints; start once all are known."""
        names = list(msg.name)
        for j in self.joint_names:
            if j not in names:
                continue
            i = names.index(j)
            x = float(msg.position[i]) if i < len(msg.position) else math.nan
            if not math.isfinite(x):
                self._bad_joint_states('value', 'joint_states position of %s is %r: ignored'
                                       % (j, x))
                continue
            self.known[j] = x
        if all(j in self.known for j in self.joint_names):
            self._start_at(np.array([self.known[j] for j in self.joint_names]), 'joint_states')

    def _bad_joint_states(self, kind, reason):
        # Logged once per kind of problem and period (joint_states may come at 100 Hz).
        self.bad_joint_states += 1
        self.last_reason = reason
        now = self.steady.now().nanoseconds
        if now - self.input_logged.get(kind, -math.inf) >= INPUT_LOG_PERIOD_S * 1e9:
            self.input_logged[kind] = now
            self.get_logger().warning(reason)

    # -- sample grid -------------------------------------------------------------------------

    def stamp_ns(self, index):
        """Return the time of grid sample ``index`` [ns]."""
        return self.t0_ns + int(round(index * 1e9 / self.rate_hz))

    def due_index(self):
        """Return the last grid sample whose time has come (by the steady clock)."""
        return int(math.floor((self.steady.now().nanoseconds - self.t0_steady_ns)
                              * self.rate_hz / 1e9))

    def _tick(self):
        if not self._await_start():
            return
        if self.planning is not None and self.planning.future.done():
            self._planned()
        due = self.due_index()
        if due <= self.last_due:
            return
        self.last_due = due
        overdue = due - self.next_index + 1  # samples whose time has come, not yet sent
        if overdue > 1:
            self.late_ticks += 1
            self.max_backlog = max(self.max_backlog, overdue - 1)
        if self.move is None and overdue > MAX_IDLE_BACKLOG_S * self.rate_hz:
            self.skipped_idle += overdue - 1
            self.next_index = due
            overdue = 1
        # How far behind real time the stream runs: the oldest sample sent now was due then.
        self.max_lag_s = max(self.max_lag_s, max(overdue - 1, 0) / self.rate_hz)
        self.late_samples += max(overdue - 1, 0)
        if self.window_mode:
            first = min(due, self.next_index)
            last = max(due + self.window_samples - 1, self.next_index - 1)
            if (self.move is not None and self.move.last_index <= last
                    and self._next_plan_ready()):
                # This window sends the move's last sample: the next move, its plan ready,
                # starts on the sample after it (not after the window's held samples).
                self._end_move()
            self.schedule.forget_before(first)
            self._publish_window(first, last)
            self.sent += last - self.next_index + 1
            self.next_index = last + 1
        else:
            if overdue <= 0:
                return
            first = self.next_index
            p, v, a = self.schedule.samples(first, due)
            for i in range(due - first + 1):
                self._publish_window(first + i, first + i, (p[i:i + 1], v[i:i + 1], a[i:i + 1]))
            self.sent += due - first + 1
            self.next_index = due + 1
            self.schedule.forget_before(due + 1)
        if self.move is not None and self.next_index > self.move.last_index:
            self._end_move()

    def _next_plan_ready(self):
        """Return whether the first queued goal's plan, made ahead, is ready to be placed."""
        return bool(not self.move.stopping and self.queue
                    and self._ahead_fits(self.ahead, self.queue[0][0], self.move.profile.target)
                    and self.ahead.future.done())

    def _end_move(self):
        """End the running move, its last sample sent (or in the window sent now)."""
        self.position = self.move.profile.target
        self.get_logger().info('move %d %s at %s m (its last sample sent)' % (
            self.move.move_id, 'stopped' if self.move.stopping else 'done',
            ('%g' % self.position) if not self.multi else _fmt(self.position)))
        self.move = None
        self._next_goal()

    def _first_free(self):
        """Return the first grid sample a new move can start on (not sent, due, after the last)."""
        after = self.schedule.moves[-1][1] + 1 if self.schedule.moves else 0
        return max(self.next_index, self.due_index(), after)

    def _publish_window(self, first, last, values=None):
        p, v, a = self.schedule.samples(first, last) if values is None else values
        base = self.stamp_ns(first)
        msg = JointTrajectory()
        msg.header.stamp = to_stamp(base)
        msg.joint_names = list(self.joint_names) if self.multi else [self.joint_name]
        points = []
        for i in range(last - first + 1):
            offset = self.stamp_ns(first + i) - base
            points.append(JointTrajectoryPoint(
                positions=np.atleast_1d(p[i]).tolist(), velocities=np.atleast_1d(v[i]).tolist(),
                accelerations=np.atleast_1d(a[i]).tolist(),
                time_from_start=Duration(sec=offset // 1_000_000_000,
                                         nanosec=offset % 1_000_000_000)))
        msg.points = points
        self.setpoint_pub.publish(msg)
        self.messages += 1
        self.watchdog.sent()

    def _stream_state(self):
        """Say what the stream is doing (for the stall watchdog's log line, from its thread)."""
        move = self.move
        if move is None:
            # One joint or several (the XY stage's position is an array).
            return 'idle at %s m (%d setpoint messages sent)' % (_fmt(self.position),
                                                                 self.messages)
        return 'move %d runs (%.3f s of it not sent yet)' % (move.move_id, self._time_left(move))

    def _restart_timer(self):
        """Recreate the stream timer and send what is due now (after a stall)."""
        self.timer.cancel()
        self.destroy_timer(self.timer)
        self.timer = self.create_timer(self.timer_period, self._tick, clock=self.steady)
        self.get_logger().info('setpoint timer recreated (restart %d)' % self.watchdog.restarts)
        self._tick()

    # -- goals -------------------------------------------------------------------------------

    def _on_goal(self, msg):
        self.goals += 1
        move_id = self.goals
        target = msg.data
        if self.multi:
            self._reject(move_id, target, 'move_goal is the goal of a single joint; this server '
                         'moves %s: send their targets on joint_goal' % self.joint_name)
            return
        self._goal(move_id, target)

    def _on_joint_goal(self, msg):
        self.goals += 1
        move_id = self.goals
        names, positions = list(msg.name), [float(x) for x in msg.position]
        target, reason = self._joint_target(names, positions)
        if reason is not None:
            self._reject(move_id, target, reason)
            return
        self._goal(move_id, target)

    def _joint_target(self, names, positions):
        """Return the goal of a joint_goal (a float, or {joint: target}), or why it is bad."""
        goal = dict(zip(names, positions))
        if not names:
            return goal, 'joint_goal names no joint'
        if len(positions) != len(names):
            return goal, ('joint_goal has %d names but %d positions'
                          % (len(names), len(positions)))
        unknown = [j for j in names if j not in self.joint_names]
        if unknown:
            return goal, ('joint_goal names %s, not joints of this server (%s)'
                          % (', '.join(unknown), ', '.join(self.joint_names)))
        twice = sorted({j for j in names if names.count(j) > 1})
        if twice:
            return goal, 'joint_goal names %s twice' % ', '.join(twice)
        for j, x in goal.items():
            if not math.isfinite(x):
                return goal, 'target of %s must be finite, got %r' % (j, x)
        return (goal if self.multi else goal[self.joint_name]), None

    def _goal(self, move_id, target):
        reason = self._refusal(target)
        if reason is None and self.position is None:
            reason = self._hold(move_id, target)
        elif reason is None and (self.planning is not None or self.move is not None):
            reason = self._busy(move_id, target)
        elif reason is None:
            self._plan(move_id, target)
        if reason is not None:
            self._reject(move_id, target, reason)

    def _refusal(self, target):
        """Return why a goal can never run now, or None."""
        if self.multi:
            for j, x in target.items():
                lo, hi = self.joints[j]['min_position'], self.joints[j]['max_position']
                if not lo <= x <= hi:
                    return ('target %r m of %s is outside [%s.min_position, %s.max_position] = '
                            '[%r, %r] m' % (x, j, j, j, lo, hi))
            return None
        lo, hi = self.params['position_min'], self.params['position_max']
        if not math.isfinite(target):
            return 'target must be finite, got %r' % target
        if not lo <= target <= hi:
            return ('target %r m is outside [position_min, position_max] = [%r, %r] m'
                    % (target, lo, hi))
        return None

    def _hold(self, move_id, target):
        """Keep a goal until the start position is known; return why not, or None."""
        if self.params['goal_policy'] == 'queue':
            limit = self.params['queue_size']
            rule = 'goal_policy queue, queue_size %d' % limit
        else:
            limit, rule = 1, 'goal_policy reject: one goal waits'
        if len(self.queue) >= limit:
            return ('%d %s already wait%s for the stage position (%s)'
                    % (len(self.queue), 'goal' if len(self.queue) == 1 else 'goals',
                       's' if len(self.queue) == 1 else '', rule))
        self.queue.append((move_id, target))
        self.get_logger().info('goal %d (%r m) waits for the stage position' % (move_id, target))
        return None

    def _busy(self, move_id, target):
        """Queue a goal that arrives during a move or its planning; return why not, or None."""
        if self.move is not None and self.move.stopping:
            return ('move %d is being stopped (at rest at %s m in %.3f s); send the goal after '
                    'it' % (self.move.move_id, _fmt(self.move.profile.target), self._time_left()))
        if self.params['goal_policy'] == 'queue':
            size = self.params['queue_size']
            if len(self.queue) >= size:
                return ('the goal queue is full: %d goals wait (queue_size %d)'
                        % (len(self.queue), size))
            self.queue.append((move_id, target))
            self.get_logger().info('goal %d (%r m) queued: %d waiting'
                                   % (move_id, target, len(self.queue)))
            self._plan_ahead()
            return None
        if self.planning is not None:
            return ('goal %d is still being planned (goal_policy reject); preemption is not '
                    'supported' % self.planning.move_id)
        return ('move %d is still running (%.3f s left; goal_policy reject); preemption is not '
                'supported' % (self.move.move_id, self._time_left()))

    def _time_left(self, move=None):
        """Return the time of the running move (or of ``move``) not sent yet [s]."""
        move = self.move if move is None else move
        return (move.last_index - self.next_index + 1) / self.rate_hz

    def _plan(self, move_id, target):
        goal_at = self._goal_position(target, self.position)
        if self._stays(goal_at, self.position):
            self._reject(move_id, target, 'target %s m equals the current position %s m'
                         % (_fmt(goal_at), _fmt(self.position)))
            return
        settings = dict(self.params.values)
        ahead, self.ahead = self.ahead, None
        if self._ahead_fits(ahead, move_id, self.position):
            # Planned ahead from where this move starts, with the same parameters of the shape:
            # its plan is this one (placed at once when ready, so the move follows the last
            # one's end). The other parameters (adapt_frequency, ...) are taken as they are now.
            self.planned_ahead += 1
            self.get_logger().info('goal %d was planned during the move before it' % move_id)
            self.planning = Planning(move_id, target, settings, ahead.future, ahead.start)
            if ahead.future.done():
                self._planned()
            return
        self._drop_ahead(ahead)
        # Plan off the executor thread (robust tuning searches for a while), so the stream
        # keeps its pace; the tick that sees the plan ready places it on the grid.
        self.planning = self._submit(move_id, target, settings, self.position)

    def _ahead_fits(self, ahead, move_id, start):
        """Return whether plan ``ahead`` is goal ``move_id``'s from ``start``, as set now."""
        return bool(ahead is not None and ahead.move_id == move_id
                    and _shape_values(ahead.settings) == _shape_values(self.params.values)
                    and np.array_equal(ahead.start, start))

    @staticmethod
    def _drop_ahead(ahead):
        """Cancel a plan made ahead that is not used (if it has not started yet)."""
        if ahead is not None:
            ahead.future.cancel()

    def _goal_position(self, goal, start):
        """Return the positions a goal moves to from ``start`` (several joints: {joint: x})."""
        if not self.multi:
            return goal
        # Joints the goal does not name stay where they are when the move starts.
        return np.array([goal.get(j, x) for j, x in zip(self.joint_names, start)])

    @staticmethod
    def _stays(goal_at, start):
        """Return whether positions ``goal_at`` are ``start`` (every joint, to SAME_POSITION_M)."""
        return bool(np.all(np.abs(np.asarray(goal_at) - start) <= SAME_POSITION_M))

    def _submit(self, move_id, target, settings, start, ahead=False):
        """
        Plan a goal from ``start`` on the planner thread; return its :class:`Planning`.

        ``ahead``: during the move before it, which picks the search of ``robust_search:
        auto`` (:func:`search_of`); the :class:`Planning` keeps ``settings`` as they were.
        """
        planned = dict(settings, robust_search=search_of(settings, ahead))
        if self.multi:
            joints = [self.joints[j] for j in self.joint_names]
            future = self.planner.submit(plan_sync_goal, planned, joints, start,
                                         self._goal_position(target, start))
        else:
            future = self.planner.submit(plan_goal, planned, start, target)
        return Planning(move_id, target, settings, future, start)

    def _plan_ahead(self):
        """
        Plan the first queued goal now, from the end of the move before it.

        A queued goal is otherwise planned only once that move has sent its last sample, and a
        robust tuning (tens of ms) would then pass between the two moves.  Planned ahead, the
        plan is used when the goal's turn comes if it starts where the stage then is and the
        parameters that shape a move (:data:`SHAPE_PARAMETERS`) are the same (else it is planned
        again then); a queue of goals is planned one goal ahead at most, so the planner thread
        never works through the queue before the goal that is due.
        """
        if not self.queue or (self.ahead is not None and self.ahead.move_id == self.queue[0][0]):
            return
        if self.move is not None and not self.move.stopping:
            start = self.move.profile.target
        elif self.move is None and self.planning is not None:
            start = self._goal_position(self.planning.target, self.position)
        else:
            return
        move_id, target = self.queue[0]
        if not self._stays(self._goal_position(target, start), start):
            self.ahead = self._submit(move_id, target, dict(self.params.values), start,
                                      ahead=True)

    def _next_goal(self):
        """Plan the first queued goal that can run (answering those that cannot)."""
        while self.queue and self.planning is None and self.move is None:
            move_id, target = self.queue.popleft()
            reason = self._refusal(target)
            if reason is not None:
                self._reject(move_id, target, reason)
            else:
                self._plan(move_id, target)

    def _planned(self):
        planning, self.planning = self.planning, None
        try:
            goal = planning.future.result()
        except AscurveValueError as exc:
            self._reject(planning.move_id, planning.target, 'cannot plan: %s' % exc)
            self._next_goal()
            return
        except Exception as exc:  # noqa: B902 - a planning bug must not stop the stream
            self._reject(planning.move_id, planning.target, 'planning failed: %r' % (exc,))
            self._next_goal()
            return
        if self.multi:
            self._accept_joints(planning.move_id, planning.settings, goal)
        else:
            self._accept(planning.move_id, planning.settings, goal)

    def _joint_plan_values(self, move, goal):
        """Return the ``<joint>.<key>`` values of a synchronized move's plan."""
        path = goal.move.path  # the planned path (a stopped move's a* is against its peak)
        per = {}
        for i, j in enumerate(self.joint_names):
            s, pr = self.joints[j], goal.predicted[i]
            d = abs(move.distance[i])
            amp = max(pr.amplitudes) if pr.amplitudes else 0.0
            peak = d * path.peak_accel
            per[j] = {'start_position': float(move.start[i]),
                      'target_position': float(goal.move.target[i]),
                      'end_position': float(move.target[i]) if move is not goal.move else None,
                      'vmax': s['max_velocity'], 'amax': s['max_acceleration'],
                      'natural_frequency_hz': s['natural_frequency_hz'],
                      'damping_ratio': s['damping_ratio'],
                      'predicted_residual': amp / peak if peak > 0.0 else 0.0,
                      'predicted_settled_at_s': pr.settled_at_s}
        return axis_values(per)

    def _accept_joints(self, move_id, settings, goal):
        sync = goal.move
        path = sync.path
        move = Move(move_id, sync, self._first_free(), self.rate_hz, settings)
        move.goal = goal
        self.schedule.place(sync, move.first_index)
        start_ns = self.stamp_ns(move.first_index)
        tuning = goal.shape.tuning
        d = np.abs(sync.distance)
        a_stars = [max(p.amplitudes, default=0.0) / (di * path.peak_accel) if di > 0 else 0.0
                   for p, di in zip(goal.predicted, d)]
        plan = MovePlan(
            move_id=move_id, profile=settings['profile'], tuning=goal.shape.label,
            beta=path.beta, gamma=path.gamma, vmax=float(np.max(d) * path.peak_velocity),
            amax=float(np.max(d) * path.peak_accel), jerk=path.jerk_accel,
            jerk_decel=path.jerk_decel, natural_frequency_hz=goal.primary_hz,
            duration_s=path.duration, start_stamp_ns=start_ns,
            end_stamp_ns=start_ns + int(round(path.duration * 1e9)),
            last_sample_stamp_ns=self.stamp_ns(move.last_index), samples=move.last_k + 1,
            rate_hz=self.rate_hz, case=path.case, fn_tau=goal.primary_hz * sync.limits.tau_m,
            predicted_residual=float(max(a_stars)),
            tuning_k=tuning.k if tuning is not None else None,
            tuning_m=tuning.m if tuning is not None else None,
            joint_names=','.join(self.joint_names))
        self.move = move
        move.plan = plan
        self.accepted += 1
        self.accepted_id = None  # adapt_frequency is for a single joint
        summary = ('move %d: %s -> %s m (%s), %s/%s beta=%.4g gamma=%.4g, %.4g s; predicted '
                   'settled at %s s' % (
                       move_id, _fmt(sync.start), _fmt(sync.target), self.joint_name,
                       settings['profile'], goal.shape.label, path.beta, path.gamma,
                       path.duration, _fmt([p.settled_at_s for p in goal.predicted]))
                   + ('; ' + goal.note if goal.note else '') + _band_note(goal.shape.tuning))
        self.get_logger().info(summary)
        self._publish_plan(summary, plan, self._joint_plan_values(sync, goal))
        self._publish_trajectory()
        self._plan_ahead()

    def _accept(self, move_id, settings, goal):
        # Start on the first sample free when the plan is ready (:meth:`_first_free`); the
        # samples sent while it was planned held the start position.
        profile, shape, predicted = goal.profile, goal.shape, goal.predicted
        move = Move(move_id, profile, self._first_free(), self.rate_hz, settings)
        self.schedule.place(profile, move.first_index)
        start_ns = self.stamp_ns(move.first_index)
        tuning = shape.tuning
        plan = MovePlan(
            move_id=move_id, start_position=profile.start, target_position=profile.target,
            profile=settings['profile'], tuning=shape.label, beta=profile.beta,
            gamma=profile.gamma, vmax=settings['vmax'], amax=settings['amax'],
            jerk=profile.jerk_accel, jerk_decel=profile.jerk_decel,
            natural_frequency_hz=settings['natural_frequency_hz'],
            damping_ratio=settings['damping_ratio'], duration_s=profile.duration,
            start_stamp_ns=start_ns, end_stamp_ns=start_ns + int(round(profile.duration * 1e9)),
            last_sample_stamp_ns=self.stamp_ns(move.last_index), samples=move.last_k + 1,
            rate_hz=self.rate_hz, case=profile.case, peak_velocity=profile.peak_velocity,
            fn_tau=settings['natural_frequency_hz'] * tau_m(settings['vmax'], settings['amax']),
            predicted_residual=predicted.a_star,
            tuning_k=tuning.k if tuning is not None else None,
            tuning_m=tuning.m if tuning is not None else None)
        self.move = move
        move.plan = plan
        self.accepted += 1
        # Only a move planned with adapt_frequency on may retune the model: the report of one
        # planned before it was switched on can arrive after the switch.
        self.accepted_id = move_id if settings['adapt_frequency'] else None
        summary = ('move %d: %g -> %g m, %s/%s beta=%.4g gamma=%.4g, %s case, %.4g s, '
                   'peak v %.4g m/s, predicted a* %.3g at fn %g Hz'
                   % (move_id, profile.start, profile.target, settings['profile'], shape.label,
                      profile.beta, profile.gamma, profile.case, profile.duration,
                      profile.peak_velocity, predicted.a_star, settings['natural_frequency_hz'])
                   + _band_note(tuning))
        self.get_logger().info(summary)
        self._publish_plan(summary, plan)
        self._publish_trajectory()
        self._plan_ahead()

    def _publish_plan(self, summary, plan, extra=None):
        values = dict(plan.to_values(), **(extra or {}))
        self.plan_pub.publish(DiagnosticStatus(level=OK, name=self.get_fully_qualified_name(),
                                               message=summary, hardware_id=self.joint_name,
                                               values=key_values(values)))

    # -- stop --------------------------------------------------------------------------------

    def _on_stop(self, request, response):
        response.success, response.message = self._stop()
        # (rclpy refuses one call site logging at two severities.)
        if response.success:
            self.get_logger().info('stop: ' + response.message)
        else:
            self.get_logger().warning('stop refused: ' + response.message)
        return response

    def _stop(self):
        """Stop whatever runs; return ``(success, what happened)``."""
        if self.position is None and not self.queue:
            return False, 'nothing to stop: the server waits for the stage position'
        if self.move is not None and self.move.stopping:
            return False, ('move %d is already stopping: at rest at %s m in %.3f s'
                           % (self.move.move_id, _fmt(self.move.profile.target),
                              self._time_left()))
        done = []
        if self.move is not None:
            done.append(self._stop_move())
        if self.planning is not None:
            planning, self.planning = self.planning, None  # its result is not used
            planning.future.cancel()
            self._reject(planning.move_id, planning.target,
                         'cancelled by a stop before it started')
            done.append('goal %d cancelled before it started' % planning.move_id)
        cleared = len(self.queue)
        self._drop_ahead(self.ahead)
        self.ahead = None
        while self.queue:
            move_id, target = self.queue.popleft()
            self._reject(move_id, target, 'cleared from the queue by a stop')
        if not done and not cleared:
            return False, 'no move is running: idle at %s m' % _fmt(self.position)
        self.stops += 1
        if cleared:
            done.append('%d queued goal%s cleared' % (cleared, '' if cleared == 1 else 's'))
        if self.move is None and self.position is not None:
            done.append('at rest at %s m' % _fmt(self.position))
        return True, '; '.join(done)

    def _stop_joints(self, move, k_stop):
        """Stop a synchronized move on its line (``_stop_move`` for several joints)."""
        stopped = plan_sync_stop(move.settings, move.goal, k_stop / self.rate_hz)
        modes = joint_modes([self.joints[j] for j in self.joint_names])
        predicted = predict_axes(stopped, [[(f, z) for f, z, _ in m] for m in modes],
                                 move.settings['settling_tolerance'])
        goal = replace(move.goal, predicted=predicted)
        after_s = self._put_stop(move, k_stop, stopped, stopped.path.kind)
        text = ('move %d stopped %.3f s after its start: at rest at %s m, %.3f s after the '
                'stop' % (move.move_id, k_stop / self.rate_hz, _fmt(stopped.target), after_s))
        self._announce_stop(text, move, stopped.path.kind,
                            self._joint_plan_values(stopped, goal))
        return text

    def _stop_move(self):
        """Replace the running move by its stop from the first sample not yet sent."""
        move = self.move
        k_stop = max(self.next_index - move.first_index, 0)
        if self.multi:
            return self._stop_joints(move, k_stop)
        planned = plan_goal_stop(move.settings, move.profile, k_stop / self.rate_hz)
        stopped = planned.stopped
        after_s = self._put_stop(move, k_stop, stopped, stopped.kind,
                                 end_position=stopped.target,
                                 predicted_residual=planned.predicted.a_star,
                                 stop_residual=planned.pulse.a_star)
        how = {'deceleration': 'decelerating now',
               'rest_of_move': 'it was decelerating already',
               'at_rest': 'it had not started'}[stopped.kind]
        text = ('move %d stopped %.3f s after its start (%s): at rest at %.6g m, %.3f s after '
                'the stop; predicted a* %.3g' % (move.move_id, k_stop / self.rate_hz, how,
                                                 stopped.target, after_s,
                                                 planned.predicted.a_star))
        self._announce_stop(text, move, stopped.kind)
        return text

    def _put_stop(self, move, k_stop, stopped, kind, **plan_changes):
        """
        Put ``stopped`` in place of the running move; return how long after the stop it rests.

        ``stopped`` starts where ``move`` starts and is the same up to sample ``k_stop``; it
        replaces the move in the schedule and the move's plan (with ``plan_changes`` besides).
        The time is from the stop's sample to the stopped move's end [s].
        """
        move.place(stopped)
        # The samples already sent are the move's up to the stop, so they stay as they are.
        self.schedule.replace_last(stopped)
        move.stopping = True
        start_ns = self.stamp_ns(move.first_index)
        stop_ns = self.stamp_ns(move.first_index + k_stop)
        end_ns = start_ns + int(round(stopped.duration * 1e9))
        move.plan = replace(
            move.plan, stopped=True, stop_stamp_ns=stop_ns, stop_kind=kind,
            end_stamp_ns=end_ns, duration_s=stopped.duration,
            last_sample_stamp_ns=self.stamp_ns(move.last_index), samples=move.last_k + 1,
            **plan_changes)
        return (end_ns - stop_ns) * 1e-9

    def _announce_stop(self, text, move, kind, extra=None):
        """Publish the stopped move's plan, and its trajectory unless it ends as planned."""
        self._publish_plan(text, move.plan, extra)
        if kind != 'rest_of_move':
            self._publish_trajectory()

    def _publish_trajectory(self):
        """Publish what the stream sends from the sample due now on, as JTC's trajectory."""
        # Stamped with a sample already due, so JTC starts inside it (never interpolating
        # from its own state) and, the motion being the same up to the change, without a
        # seam; it begins with the move still running in window mode (placed a window ahead).
        due = self.due_index()
        if self.multi:
            self.trajectory_pub.publish(joints_schedule_message(
                self.schedule, due, self.joint_names, self.stamp_ns(due)))
            return
        points = schedule_points(self.schedule, due)
        self.trajectory_pub.publish(trajectory_message(points, self.joint_name,
                                                       self.stamp_ns(due)))

    def _reject(self, move_id, target, reason):
        self.rejected += 1
        self.last_reason = reason
        self.get_logger().warning('goal %d rejected: %s' % (move_id, reason))
        extra = {}
        if isinstance(target, dict):  # a joint_goal: {joint: target}
            extra = axis_values({j: {'target_position': x} for j, x in target.items()})
            if self.multi and self.position is not None:
                extra.update(axis_values({j: {'start_position': float(x)} for j, x in
                                          zip(self.joint_names, self.position)}))
            target = math.nan
        start = self.position
        if start is not None and np.ndim(start) > 0:
            start = math.nan
        rejected = RejectedGoal(move_id=move_id, target_position=target,
                                start_position=start, reason=reason)
        values = dict(rejected.to_values(), **extra)
        if self.multi:
            values['joint_names'] = self.joint_name
        self.plan_pub.publish(DiagnosticStatus(level=ERROR, name=self.get_fully_qualified_name(),
                                               message='rejected: ' + reason,
                                               hardware_id=self.joint_name,
                                               values=key_values(values)))

    def _on_report(self, msg):
        """With ``adapt_frequency``, retune the model from the last move's fitted ringing."""
        settings = self.params.values
        if not settings['adapt_frequency'] or self.multi:
            return
        try:
            report = VibrationReport.from_values(values_of(msg))
        except ValueError as exc:
            self.get_logger().warning('vibration_report not used: %s' % exc)
            return
        if report.move_id is None or report.move_id != self.accepted_id:
            return  # not the report of this server's last move (or a repeated one)
        self.accepted_id = None
        model_fn = settings['natural_frequency_hz']
        decision = adapt_frequency(model_fn, report, settings['adapt_max_step'],
                                   settings['adapt_max_uncertainty'])
        if decision.new_fn_hz is None:
            self.get_logger().info('move %d: model fn kept at %g Hz: %s'
                                   % (report.move_id, model_fn, decision.reason))
            return
        result = self.set_parameters([Parameter('natural_frequency_hz',
                                                value=float(decision.new_fn_hz))])[0]
        if result.successful:
            self.adaptations += 1
            self.get_logger().info('move %d: adapted %s' % (report.move_id, decision.reason))
        else:
            self.get_logger().warning('move %d: adaptation to %g Hz refused: %s'
                                      % (report.move_id, decision.new_fn_hz, result.reason))

    # -- parameters and health ---------------------------------------------------------------

    def _check_limits(self, params):
        """Refuse travel limits that would leave the stage or a move outside them."""
        proposed = {param.name: param.value for param in params}
        if self.multi or not {'position_min', 'position_max'} & set(proposed):
            return SetParametersResult(successful=True)
        lo = proposed.get('position_min', self.params['position_min'])
        hi = proposed.get('position_max', self.params['position_max'])
        if not (isinstance(lo, float) and isinstance(hi, float) and lo < hi):
            # Not a valid pair at all: the parameter table refuses it with its own reason.
            return SetParametersResult(successful=True)
        keep = [] if self.position is None else [('the current position', self.position)]
        if self.move is not None:
            keep.append(('the target of move %d' % self.move.move_id, self.move.profile.target))
        if self.planning is not None:
            keep.append(('the target of goal %d' % self.planning.move_id, self.planning.target))
        for what, x in keep:
            if not lo <= x <= hi:
                reason = ('travel limits [%r, %r] m would leave %s %r m outside them'
                          % (lo, hi, what, x))
                self.get_logger().warning('refused parameter change: ' + reason)
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _on_params(self, names):
        if 'diagnostics_period_s' in names:
            self.diagnostics.set_period(self.params['diagnostics_period_s'])
        if 'stall_timeout_s' in names:
            self.watchdog.set_limit(self.params['stall_timeout_s'])
        if 'test_cancel_stream_timer' in names and self.params['test_cancel_stream_timer']:
            self.timer.cancel()
            self.get_logger().warning('test_cancel_stream_timer: the setpoint timer is cancelled')
        if set(names) & SHAPE_PARAMETERS:
            self.get_logger().info('shape parameters changed: they apply from the next move')
        if 'tuning' in names:
            self._prepare_kernels_if_needed()

    def _health(self):
        if self.position is None:
            state = 'waiting for the stage position'
        elif self.move is None:
            state = 'idle'
        else:
            state = '%s (move %d)' % ('stopping' if self.move.stopping else 'moving',
                                      self.move.move_id)
        level = OK
        message = state
        if self.rejected and self.last_reason:
            message += '; last rejection: ' + self.last_reason
        lag, self.max_lag_s = self.max_lag_s, 0.0
        if lag > self.params['lag_warn_s']:
            level = WARN
            message += ('; behind real time: a sample was sent %.3f s after its time (limit '
                        '%g s)' % (lag, self.params['lag_warn_s']))
        if self.skipped_idle:
            level = WARN
            message += '; the stream lagged by more than %g s' % MAX_IDLE_BACKLOG_S
        stalls, self.stalls_seen = self.watchdog.stalls - self.stalls_seen, self.watchdog.stalls
        if stalls:
            level = WARN
            message += ('; the stream stalled %d time%s since the last status (longest gap '
                        '%.3f s)' % (stalls, '' if stalls == 1 else 's', self.watchdog.max_gap_s))
        return level, message, {
            'setpoint_messages': self.messages, 'setpoint_mode': self.params['setpoint_mode'],
            'lag_s': lag, 'late_samples': self.late_samples, 'realtime': self.realtime,
            'state': state,
            'position': _fmt(self.position) if self.multi and self.position is not None
            else self.position, 'goals': self.goals,
            'accepted': self.accepted, 'rejected': self.rejected, 'samples_sent': self.sent,
            'late_ticks': self.late_ticks, 'max_backlog_samples': self.max_backlog,
            'skipped_idle_samples': self.skipped_idle, 'rate_hz': self.rate_hz,
            'model_fn_hz': self.params['natural_frequency_hz'] if not self.multi else ', '.join(
                '%s %r' % (j, float(self.joints[j]['natural_frequency_hz']))
                for j in self.joint_names),
            'adaptations': self.adaptations,
            'queued_goals': len(self.queue), 'planned_ahead': self.planned_ahead,
            'stops': self.stops,
            'start_position_from': self.start_source or 'not yet',
            'ignored_joint_states': self.bad_joint_states,
            'stream_stalls': self.watchdog.stalls, 'timer_restarts': self.watchdog.restarts,
            'max_send_gap_s': self.watchdog.max_gap_s}

    def destroy_node(self):
        """Stop the planner and watchdog threads, then destroy the node."""
        self.planner.shutdown(wait=False, cancel_futures=True)
        self.watchdog.close()
        return super().destroy_node()


def main(args=None):
    """Run the profile server."""
    return run(ProfileServer, args)


if __name__ == '__main__':
    raise SystemExit(main())
