"""
profile_server: plans each ``move_goal`` with the core and streams it as 333 Hz setpoints.

Topics (relative names):

- in ``move_goal`` (``std_msgs/Float64``): absolute target of the stage [m].
- out ``setpoint`` (``trajectory_msgs/JointTrajectory``, one point, stamped with the sample's
  time), streamed all the time, holding position when idle.
- out ``move_plan`` (``diagnostic_msgs/DiagnosticStatus``): one per goal, OK with the plan or
  ERROR with the reason.
- out ``/diagnostics``.
- in ``vibration_report`` (``diagnostic_msgs/DiagnosticStatus``): with ``adapt_frequency`` the
  monitor's fit of a move's ringing becomes the model frequency of the next move.

Sample grid: sample ``n`` has the time ``t0 + n / rate_hz``.  Each timer tick sends every sample
whose time has come and that has not been sent, in order, so a late tick neither drops nor
stretches the profile.  A move starts on the next unsent sample; its ``k``-th sample is the
profile at ``k / rate_hz``, the last one the target at rest.
"""

from concurrent.futures import ThreadPoolExecutor
import math

from ascurve_ros.core.adapt import adapt_frequency
from ascurve_ros.core.planning import plan_goal
from ascurve_ros.core.tuning import tau_m
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import (MOVE_GOAL, MOVE_PLAN, MovePlan, RejectedGoal, SETPOINT,
                                  VIBRATION_REPORT, VibrationReport)
from ascurve_ros.nodes.runtime import (DiagnosticsPublisher, ERROR, key_values, NodeParameters,
                                       OK, plan_qos, reliable_qos, run, to_stamp, values_of,
                                       WARN)
from ascurve_ros.params import shape_parameters
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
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


class Planning:
    """A goal being planned on the planner thread."""

    def __init__(self, move_id, target, settings, future):
        self.move_id = move_id
        self.target = target
        self.settings = settings
        self.future = future


class Move:
    """A planned move placed on the sample grid."""

    def __init__(self, move_id, profile, first_index, rate_hz):
        self.move_id = move_id
        self.profile = profile
        self.first_index = first_index
        self.last_k = int(math.ceil(profile.duration * rate_hz - 1e-9))
        self.last_index = first_index + self.last_k


class ProfileServer(Node):
    """The profile server node (see the module docstring)."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = NodeParameters(self, NODE_NAME, on_change=self._on_params)
        self.add_on_set_parameters_callback(self._check_limits)
        settings = self.params.values
        self.rate_hz = settings['rate_hz']
        self.joint_name = settings['joint_name']
        self.position = settings['initial_position']
        # The grid is paced by the steady clock (a step of the system clock must neither
        # freeze nor rush the stream); stamps are ROS time: t0 plus the grid offset.
        self.t0_ns = self.get_clock().now().nanoseconds
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.t0_steady_ns = self.steady.now().nanoseconds
        self.next_index = 0
        self.move = None
        self.planning = None
        self.planner = ThreadPoolExecutor(max_workers=1, thread_name_prefix='planner')
        self.goals = 0
        self.accepted = 0
        self.accepted_id = None
        self.rejected = 0
        self.sent = 0
        self.late_ticks = 0
        self.max_backlog = 0
        self.skipped_idle = 0
        self.last_reason = ''
        self.setpoint_pub = self.create_publisher(JointTrajectory, SETPOINT, reliable_qos(1000))
        self.plan_pub = self.create_publisher(DiagnosticStatus, MOVE_PLAN, plan_qos())
        self.goal_sub = self.create_subscription(Float64, MOVE_GOAL, self._on_goal, GOAL_QOS)
        self.report_sub = self.create_subscription(DiagnosticStatus, VIBRATION_REPORT,
                                                   self._on_report, reliable_qos(100))
        self.adaptations = 0
        self.timer = self.create_timer(1.0 / self.rate_hz, self._tick, clock=self.steady)
        self.diagnostics = DiagnosticsPublisher(self, settings['diagnostics_period_s'],
                                                self._health, self.joint_name)
        self.get_logger().info(
            'streaming %s setpoints at %g Hz from %g m; limits [%g, %g] m; profile %s, '
            'tuning %s, model fn %g Hz' % (self.joint_name, self.rate_hz, self.position,
                                           settings['position_min'], settings['position_max'],
                                           settings['profile'], settings['tuning'],
                                           settings['natural_frequency_hz']))

    # -- sample grid -------------------------------------------------------------------------

    def stamp_ns(self, index):
        """Return the time of grid sample ``index`` [ns]."""
        return self.t0_ns + int(round(index * 1e9 / self.rate_hz))

    def due_index(self):
        """Return the last grid sample whose time has come (by the steady clock)."""
        return int(math.floor((self.steady.now().nanoseconds - self.t0_steady_ns)
                              * self.rate_hz / 1e9))

    def _tick(self):
        if self.planning is not None and self.planning.future.done():
            self._planned()
        due = self.due_index()
        count = due - self.next_index + 1
        if count <= 0:
            return
        if count > 1:
            self.late_ticks += 1
            self.max_backlog = max(self.max_backlog, count - 1)
        if self.move is None and count > MAX_IDLE_BACKLOG_S * self.rate_hz:
            self.skipped_idle += count - 1
            self.next_index = due
            count = 1
        indices = np.arange(self.next_index, due + 1)
        if self.move is None:
            x = np.full(count, self.position)
            v = np.zeros(count)
            a = np.zeros(count)
        else:
            x, v, a = self._move_samples(indices)
        for i, n in enumerate(indices):
            self._publish(int(n), float(x[i]), float(v[i]), float(a[i]))
        self.next_index = due + 1
        if self.move is not None and self.next_index > self.move.last_index:
            self.position = self.move.profile.target
            self.get_logger().info('move %d done at %g m' % (self.move.move_id, self.position))
            self.move = None

    def _move_samples(self, indices):
        move = self.move
        k = indices - move.first_index
        t = np.clip(k, 0, move.last_k) / self.rate_hz
        p, v, a, _ = move.profile.sample(t)
        p, v, a = (np.array(x, dtype=float, copy=True) for x in (p, v, a))
        after = k >= move.last_k
        # (sample() keeps p within [start, target], a span inside the travel limits.)
        p[after] = move.profile.target
        v[after] = 0.0
        a[after] = 0.0
        return p, v, a

    def _publish(self, index, p, v, a):
        msg = JointTrajectory()
        msg.header.stamp = to_stamp(self.stamp_ns(index))
        msg.joint_names = [self.joint_name]
        msg.points = [JointTrajectoryPoint(positions=[p], velocities=[v], accelerations=[a])]
        self.setpoint_pub.publish(msg)
        self.sent += 1

    # -- goals -------------------------------------------------------------------------------

    def _on_goal(self, msg):
        self.goals += 1
        move_id = self.goals
        target = msg.data
        reason = self._check_goal(target)
        if reason is not None:
            self._reject(move_id, target, reason)
            return
        # Plan off the executor thread (robust tuning searches for a while), so the stream
        # keeps its pace; the tick that sees the plan ready places it on the grid.
        settings = dict(self.params.values)
        future = self.planner.submit(plan_goal, settings, self.position, target)
        self.planning = Planning(move_id, target, settings, future)

    def _planned(self):
        planning, self.planning = self.planning, None
        try:
            goal = planning.future.result()
        except AscurveValueError as exc:
            self._reject(planning.move_id, planning.target, 'cannot plan: %s' % exc)
            return
        except Exception as exc:  # noqa: B902 - a planning bug must not stop the stream
            self._reject(planning.move_id, planning.target, 'planning failed: %r' % (exc,))
            return
        self._accept(planning.move_id, planning.settings, goal)

    def _check_goal(self, target):
        lo, hi = self.params['position_min'], self.params['position_max']
        if not math.isfinite(target):
            return 'target must be finite, got %r' % target
        if not lo <= target <= hi:
            return ('target %r m is outside [position_min, position_max] = [%r, %r] m'
                    % (target, lo, hi))
        if self.planning is not None:
            return ('goal %d is still being planned; preemption is not supported'
                    % self.planning.move_id)
        if self.move is not None:
            left = (self.move.last_index - self.next_index + 1) / self.rate_hz
            return ('move %d is still running (%.3f s left); preemption is not supported'
                    % (self.move.move_id, left))
        if abs(target - self.position) <= SAME_POSITION_M:
            return 'target %r m equals the current position %r m' % (target, self.position)
        return None

    def _accept(self, move_id, settings, goal):
        # Start on the grid sample of the moment the plan is ready; the samples sent while it
        # was planned held the start position.
        profile, shape, predicted = goal.profile, goal.shape, goal.predicted
        move = Move(move_id, profile, max(self.next_index, self.due_index()), self.rate_hz)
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
        self.accepted += 1
        self.accepted_id = move_id
        summary = ('move %d: %g -> %g m, %s/%s beta=%.4g gamma=%.4g, %s case, %.4g s, '
                   'peak v %.4g m/s, predicted a* %.3g at fn %g Hz'
                   % (move_id, profile.start, profile.target, settings['profile'], shape.label,
                      profile.beta, profile.gamma, profile.case, profile.duration,
                      profile.peak_velocity, predicted.a_star, settings['natural_frequency_hz']))
        self.get_logger().info(summary)
        self.plan_pub.publish(DiagnosticStatus(level=OK, name=self.get_fully_qualified_name(),
                                               message=summary, hardware_id=self.joint_name,
                                               values=key_values(plan.to_values())))

    def _reject(self, move_id, target, reason):
        self.rejected += 1
        self.last_reason = reason
        self.get_logger().warning('goal %d rejected: %s' % (move_id, reason))
        rejected = RejectedGoal(move_id=move_id, target_position=target,
                                start_position=self.position, reason=reason)
        self.plan_pub.publish(DiagnosticStatus(level=ERROR, name=self.get_fully_qualified_name(),
                                               message='rejected: ' + reason,
                                               hardware_id=self.joint_name,
                                               values=key_values(rejected.to_values())))

    def _on_report(self, msg):
        """With ``adapt_frequency``, retune the model from the last move's fitted ringing."""
        settings = self.params.values
        if not settings['adapt_frequency']:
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
        if not {'position_min', 'position_max'} & set(proposed):
            return SetParametersResult(successful=True)
        lo = proposed.get('position_min', self.params['position_min'])
        hi = proposed.get('position_max', self.params['position_max'])
        if not (isinstance(lo, float) and isinstance(hi, float) and lo < hi):
            # Not a valid pair at all: the parameter table refuses it with its own reason.
            return SetParametersResult(successful=True)
        keep = [('the current position', self.position)]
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
        if set(names) & SHAPE_PARAMETERS:
            self.get_logger().info('shape parameters changed: they apply from the next move')

    def _health(self):
        state = 'moving (move %d)' % self.move.move_id if self.move else 'idle'
        level = OK
        message = state
        if self.rejected and self.last_reason:
            message += '; last rejection: ' + self.last_reason
        if self.skipped_idle:
            level = WARN
            message += '; the stream lagged by more than %g s' % MAX_IDLE_BACKLOG_S
        return level, message, {
            'state': state, 'position': self.position, 'goals': self.goals,
            'accepted': self.accepted, 'rejected': self.rejected, 'samples_sent': self.sent,
            'late_ticks': self.late_ticks, 'max_backlog_samples': self.max_backlog,
            'skipped_idle_samples': self.skipped_idle, 'rate_hz': self.rate_hz,
            'model_fn_hz': self.params['natural_frequency_hz'], 'adaptations': self.adaptations}

    def destroy_node(self):
        """Stop the planner thread, then destroy the node."""
        self.planner.shutdown(wait=False, cancel_futures=True)
        return super().destroy_node()


def main(args=None):
    """Run the profile server."""
    return run(ProfileServer, args)


if __name__ == '__main__':
    raise SystemExit(main())
