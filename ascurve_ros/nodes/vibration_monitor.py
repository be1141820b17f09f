"""
vibration_monitor: measures the residual vibration of every move from the tip acceleration.

Topics (relative names):

- in ``tip_accel_batch`` (``trajectory_msgs/JointTrajectory``: servo_sim's tip samples, several
  per message, the acceleration in ``accelerations[0]``, each at ``header.stamp +
  time_from_start``), or with ``tip_topic: tip_accel`` one ``sensor_msgs/Imu`` per sample
  (``linear_acceleration.x``), as a real sensor publishes; and ``move_plan``.
- out ``vibration_report`` (``diagnostic_msgs/DiagnosticStatus``, transient local: a late
  ``ros2 topic echo`` still gets the recent reports): one per accepted move, OK
  with ``move_id, settling_time_s, settled_at_s, residual_peak, residual_a_star,
  fn_estimate_hz, tolerance`` (and more), WARN when the tip did not settle in the window or the
  move's samples were incomplete (then without numbers).  A stopped move (its plan published
  again with ``stopped``) is measured against the stopped move's end and says where it ended.
- out ``/diagnostics``.

A plan of several joints (``joint_names`` in ``move_plan``) is measured on every joint's tip
(the columns of ``tip_accel_batch``, or ``linear_acceleration.x, .y, .z`` of ``tip_accel``,
in ``joint_names`` order): each axis as a move of its own (``core.measure.observe_axes``), the
move settled when every axis is; the report gives the move as a whole and ``<joint>.<key>``
per axis.

The tip samples are matched to a move by their stamps (the server's sample clock).  A move is
reported ``observation_window_s`` after its commanded end, or earlier once the tip has stayed
inside the band for ``settle_hold_s`` after the end (the free vibration of a damped mode only
decays), or when the next move starts, or when no tip sample has arrived for
``stream_timeout_s`` (incomplete). A check that comes more than ``HELD_UP_S`` (or half the
timeout, if less) after the one before (the monitor was held up: a long report, no CPU) runs
before the samples queued meanwhile, so it judges the silence up to that check before
(``core.stream.SilenceCheck``): a hold-up adds at most half the timeout to the silence judged,
and a stopped stream is still reported within the timeout and that hold-up.
"""

from collections import deque
import math
import time

from ascurve_ros.core.measure import history_reason, observe_axes, observe_move
from ascurve_ros.core.stream import HELD_UP_PERIODS, SilenceCheck
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import (axes_of, AXIS_PLAN_KEYS, axis_values, MOVE_PLAN, MovePlan,
                                  names_of, TIP_ACCEL, tip_rows_of, to_ns, VIBRATION_REPORT,
                                  VibrationReport)
from ascurve_ros.nodes.runtime import (DiagnosticsPublisher, key_values, NodeParameters, OK,
                                       plan_qos, reliable_qos, run, values_of, WARN)
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'vibration_monitor'
#: Tip samples kept per second of ``buffer_s`` (above the 333 Hz stream, for other rates).
BUFFER_RATE_HZ = 1000
#: Moves waiting for their samples at most (older ones are reported incomplete).
MAX_PENDING = 16
#: Rate assumed for "samples behind" until a move_plan gives the stream's rate [Hz].
DEFAULT_RATE_HZ = 333.0
#: Period of the stream check [s], and the gap between two of its ticks beyond which this node
#: was held up (the later tick then judges the silence up to the earlier one; so does one
#: more than half the timeout later, if that is less).
CHECK_PERIOD_S = 0.1
HELD_UP_S = HELD_UP_PERIODS * CHECK_PERIOD_S


class PendingMove:
    """An accepted move waiting for its samples."""

    def __init__(self, msg, plan, now, axes=None):
        self.hardware_id = msg.hardware_id
        self.plan = plan
        self.joints = names_of(plan.joint_names)
        self.axes = axes or {}  # the plan's <joint>.<key> values, several joints
        self.move_id = plan.move_id
        self.start_ns = plan.start_stamp_ns
        self.end_ns = plan.end_stamp_ns
        self.last_outside_ns = None
        self.last_sample_wall = now


class VibrationMonitor(Node):
    """The vibration monitor node (see the module docstring)."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = NodeParameters(self, NODE_NAME, on_change=self._on_params)
        settings = self.params.values
        self.buffer = deque(maxlen=int(settings['buffer_s'] * BUFFER_RATE_HZ))
        # Stamp of the newest sample pushed out of the full history (None: none dropped).
        self.dropped_ns = None
        self.pending = []
        self.last_stamp = None
        self.reports = 0
        self.plans_received = 0
        self.warnings = 0
        self.out_of_order = 0
        self.samples_received = 0
        self.tip_messages = 0
        self.rate_hz = DEFAULT_RATE_HZ
        self.anchor_ns = None
        self.max_behind_ns = 0
        self.last_report = ''
        self.last_level = OK
        # Transient local, as move_plan: a subscriber that matches after a report still
        # gets it (``ros2 topic echo`` started just after the goal, or a monitor started
        # during a move, which reports that move at once).
        self.report_pub = self.create_publisher(DiagnosticStatus, VIBRATION_REPORT, plan_qos())
        if settings['tip_topic'] == TIP_ACCEL:
            self.tip_sub = self.create_subscription(Imu, TIP_ACCEL, self._on_imu,
                                                    reliable_qos(1000))
        else:
            self.tip_sub = self.create_subscription(JointTrajectory, settings['tip_topic'],
                                                    self._on_batch, reliable_qos(1000))
        # Transient local: plans published before this node matched still arrive; those whose
        # observation ended before it started are history and skipped (see _on_plan).
        self.start_ns = self.get_clock().now().nanoseconds
        self.started_wall = time.monotonic()
        self.history_skipped = 0
        self.plan_sub = self.create_subscription(DiagnosticStatus, MOVE_PLAN, self._on_plan,
                                                 plan_qos())
        self.silence = SilenceCheck(CHECK_PERIOD_S)
        self.watchdog = self.create_timer(CHECK_PERIOD_S, self._check_stream)
        self.diagnostics = DiagnosticsPublisher(self, settings['diagnostics_period_s'],
                                                self._health)
        self.get_logger().info('monitoring %s: tolerance +-%g m/s^2, window %g s after '
                               'each move, early report after %g s inside the band'
                               % (settings['tip_topic'], settings['tolerance'],
                                  settings['observation_window_s'], settings['settle_hold_s']))

    # -- inputs ------------------------------------------------------------------------------

    def _on_plan(self, msg):
        self.plans_received += 1
        if msg.level != OK:
            return
        try:
            values = values_of(msg)
            plan = MovePlan.from_values(values)
            axes = axes_of(values, names_of(plan.joint_names), AXIS_PLAN_KEYS)
            move = PendingMove(msg, plan, time.monotonic(), axes)
        except ValueError as exc:
            self.get_logger().warning('move_plan without usable stamps ignored: %s' % exc)
            return
        window_ns = int(self.params['observation_window_s'] * 1e9)
        if move.end_ns + window_ns < self.start_ns:
            self.history_skipped += 1
            return
        if move.plan.rate_hz:
            self.rate_hz = float(move.plan.rate_hz)
        if move.plan.stopped:
            for earlier in self.pending:
                if earlier.move_id == move.move_id and earlier.start_ns == move.start_ns:
                    # The same move, stopped: it now ends earlier, where the stop ends it.
                    earlier.plan, earlier.end_ns = move.plan, move.end_ns
                    earlier.axes = move.axes
                    return
        for earlier in list(self.pending):
            if earlier.start_ns < move.start_ns:
                continue
            # A restarted server starts a new sample clock; older plans cannot complete.
            self._finish(earlier, limit_ns=None, incomplete='superseded by a later move_plan '
                         'with an earlier start stamp')
        self.pending.append(move)
        while len(self.pending) > MAX_PENDING:
            self._finish(self.pending[0], None, 'too many moves pending')

    def _on_imu(self, msg):
        self.tip_messages += 1
        a = msg.linear_acceleration
        self._on_sample(to_ns(msg.header.stamp), (float(a.x), float(a.y), float(a.z)),
                        time.monotonic_ns())

    def _on_batch(self, msg):
        self.tip_messages += 1
        now = time.monotonic_ns()
        for stamp, acc in tip_rows_of(msg):
            self._on_sample(stamp, acc, now)

    def _on_sample(self, stamp, acc, now_ns):
        """Take one tip sample: ``acc`` holds one value per axis (the first for one joint)."""
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self.out_of_order += 1
            return
        if not all(math.isfinite(x) for x in acc):
            self.out_of_order += 1
            return
        self.last_stamp = stamp
        self.samples_received += 1
        # Map stamps to this node's steady clock by the earliest arrival seen (as the servo
        # does), to say how far behind real time the newest sample is.
        anchor = stamp - now_ns
        if self.anchor_ns is None or anchor > self.anchor_ns:
            self.anchor_ns = anchor
        now = now_ns * 1e-9
        settings = self.params.values
        # A new move's samples end the observation of the moves before it.
        for move in list(self.pending):
            later = [m for m in self.pending if m.start_ns > move.start_ns]
            if later and stamp >= later[0].start_ns:
                self._finish(move, later[0].start_ns, cut_by_next=True)
        if len(self.buffer) == self.buffer.maxlen:
            self.dropped_ns = self.buffer[0][0]
        self.buffer.append((stamp, acc))
        tol = settings['tolerance']
        window_ns = int(settings['observation_window_s'] * 1e9)
        hold_ns = int(settings['settle_hold_s'] * 1e9)
        for move in list(self.pending):
            if stamp < move.start_ns:
                continue
            move.last_sample_wall = now
            if max(abs(x) for x in acc[:max(len(move.joints), 1)]) >= tol:
                move.last_outside_ns = stamp
            if stamp >= move.end_ns + window_ns:
                self._finish(move, move.end_ns + window_ns)
            elif hold_ns > 0 and stamp >= move.end_ns + hold_ns:
                quiet_since = max(move.end_ns, move.last_outside_ns or move.start_ns)
                if stamp - quiet_since >= hold_ns:
                    self._finish(move, stamp)

    def _behind_ns(self):
        """Return how far the newest tip sample is behind real time [ns]."""
        if self.anchor_ns is None:
            return 0
        return max(0, time.monotonic_ns() + self.anchor_ns - self.last_stamp)

    def _check_stream(self):
        self.max_behind_ns = max(self.max_behind_ns, self._behind_ns())
        timeout = self.params['stream_timeout_s']
        now = time.monotonic()
        # Held up since the last check (its own callback, such as a report's first fit, or no
        # CPU): the silence is judged up to that check; the next, on time, sees the samples
        # queued meanwhile taken.
        since = self.silence.since(now, timeout)
        for move in list(self.pending):
            if since - move.last_sample_wall > timeout:
                if self.anchor_ns is None:
                    # Not one tip sample heard since this monitor started: say that, not
                    # that a stream it never heard stopped.
                    why = ('no %s sample heard since this monitor started (%.3g s ago)'
                           % (self.params['tip_topic'], time.monotonic() - self.started_wall))
                else:
                    why = ('no %s sample for %.3g s (the servo or the server stopped)'
                           % (self.params['tip_topic'], now - move.last_sample_wall))
                self._finish(move, None, why)

    # -- reports -----------------------------------------------------------------------------

    def _history_reason(self, move):
        """Return why the buffered samples do not reach back to the move's start, or None."""
        first = self.buffer[0][0] if self.buffer else None
        return history_reason(first, self.dropped_ns, move.start_ns)

    def _finish(self, move, limit_ns, incomplete=None, cut_by_next=False):
        """Report ``move`` on its samples up to ``limit_ns`` (``cut_by_next``: the next start)."""
        if move in self.pending:
            self.pending.remove(move)
        settings = self.params.values
        stamps = np.fromiter((s for s, _ in self.buffer), dtype=np.int64, count=len(self.buffer))
        # A move followed at once by the next one (queued goals) is seen only until that start.
        when = ', when the next move began' if cut_by_next else ''
        if move.joints:
            return self._finish_joints(move, stamps, limit_ns, incomplete, when)
        accs = np.fromiter((a[0] for _, a in self.buffer), dtype=float, count=len(self.buffer))
        if incomplete is None:
            incomplete = self._history_reason(move)
        plan = move.plan
        head = {'move_id': move.move_id, 'tolerance': settings['tolerance'],
                'start_stamp_ns': move.start_ns, 'end_stamp_ns': move.end_ns,
                'natural_frequency_hz': plan.natural_frequency_hz,
                'predicted_residual': plan.predicted_residual,
                'stopped': True if plan.stopped else None,
                'end_position': plan.end_position if plan.stopped else None}
        what = ('move %s (stopped at %.6g m)' % (move.move_id, plan.end_position) if plan.stopped
                else 'move %s' % move.move_id)
        if incomplete is not None:
            samples = int(np.count_nonzero(stamps >= move.start_ns))
        else:
            try:
                seen = observe_move(stamps, accs, move.start_ns, move.end_ns,
                                    settings['tolerance'], stop_ns=limit_ns, amax=plan.amax,
                                    max_gap_s=settings['max_sample_gap_s'],
                                    model_fn_hz=plan.natural_frequency_hz)
            except AscurveValueError as exc:
                inside = (stamps >= move.start_ns) & (stamps <= (limit_ns or stamps.max()))
                report = VibrationReport(samples=int(np.count_nonzero(inside)), complete=False,
                                         reason=str(exc), **head)
                self._finish_report(move, WARN, '%s not measurable: %s' % (what, exc), report)
                return
            incomplete, samples = seen.reason, seen.samples
        if incomplete is not None:
            report = VibrationReport(samples=samples, complete=False, reason=incomplete, **head)
            self._finish_report(move, WARN, '%s incomplete: %s' % (what, incomplete), report)
            return
        m = seen.metrics
        report = VibrationReport(
            samples=seen.samples, settling_time_s=m['settling_time_s'],
            settled_at_s=m['settled_at_s'], residual_peak=m['residual_peak'],
            residual_a_star=m['residual_a_star'], fn_estimate_hz=m['fn_estimate_hz'],
            fn_uncertainty_hz=m['fn_uncertainty_hz'], zeta_estimate=m['zeta_estimate'],
            settled=m['settled'], complete=True, observed_after_end_s=seen.observed_after_end_s,
            max_gap_s=seen.max_gap_s, **head)
        if m['settled']:
            level = OK
            message = ('%s settled %.3f s after its end (%.3f s after its start); '
                       'residual peak %.3g m/s^2 (a* %.3g), ringing at %.3g Hz'
                       % (what, m['settling_time_s'], m['settled_at_s'],
                          m['residual_peak'], m['residual_a_star'], m['fn_estimate_hz']))
        else:
            level = WARN
            message = ('%s did not settle within %.3f s after its end%s (residual peak '
                       '%.3g m/s^2)' % (what, seen.observed_after_end_s, when,
                                        m['residual_peak']))
        self._finish_report(move, level, message, report)

    def _finish_joints(self, move, stamps, limit_ns, incomplete, when=''):
        """Report a move of several joints: per axis, settled when every axis is."""
        settings = self.params.values
        names, plan = move.joints, move.plan
        n = len(names)
        accs = np.full((len(self.buffer), n), np.nan)
        for i, (_, a) in enumerate(self.buffer):
            k = min(len(a), n)
            accs[i, :k] = a[:k]
        if incomplete is None:
            incomplete = self._history_reason(move)
        head = {'move_id': move.move_id, 'tolerance': settings['tolerance'],
                'start_stamp_ns': move.start_ns, 'end_stamp_ns': move.end_ns,
                'natural_frequency_hz': plan.natural_frequency_hz,
                'predicted_residual': plan.predicted_residual,
                'stopped': True if plan.stopped else None, 'joint_names': plan.joint_names}
        what = 'move %s (%s%s)' % (move.move_id, plan.joint_names,
                                   ', stopped' if plan.stopped else '')
        end = limit_ns if limit_ns is not None else (stamps.max() if stamps.size else 0)
        inside = (stamps >= move.start_ns) & (stamps <= end)
        if incomplete is None:
            try:
                amax = [move.axes[j]['amax'] or None for j in names]
                fn = [move.axes[j]['natural_frequency_hz'] for j in names]
                seen = observe_axes(stamps, accs, move.start_ns, move.end_ns,
                                    settings['tolerance'], names=names, stop_ns=limit_ns,
                                    amax=amax, max_gap_s=settings['max_sample_gap_s'],
                                    model_fn_hz=fn)
                incomplete = seen.reason
            except AscurveValueError as exc:
                incomplete = 'not measurable: %s' % exc
        if incomplete is not None:
            report = VibrationReport(samples=int(np.count_nonzero(inside)), complete=False,
                                     reason=incomplete, **head)
            self._finish_report(move, WARN, '%s incomplete: %s' % (what, incomplete), report)
            return
        m = seen.metrics
        last = seen.axes[m['axis']]
        per = {j: {key: obs.metrics[key] for key in ('settled_at_s', 'settling_time_s',
                                                     'residual_peak', 'residual_a_star',
                                                     'fn_estimate_hz', 'settled')}
               for j, obs in zip(names, seen.axes)}
        a_star = [x['residual_a_star'] for x in per.values()
                  if x['residual_a_star'] is not None and math.isfinite(x['residual_a_star'])]
        report = VibrationReport(
            samples=last.samples, settling_time_s=m['settling_time_s'],
            settled_at_s=m['settled_at_s'], residual_peak=m['residual_peak'],
            residual_a_star=max(a_star) if a_star else None,
            fn_estimate_hz=last.metrics['fn_estimate_hz'], settled=m['settled'], complete=True,
            observed_after_end_s=last.observed_after_end_s,
            max_gap_s=max(o.max_gap_s for o in seen.axes), **head)
        axes_text = ', '.join('%s %.3f s' % (j, per[j]['settled_at_s']) for j in names)
        if m['settled']:
            level = OK
            message = ('%s settled %.3f s after its end (%.3f s after its start, when %s did); '
                       'per axis settled at %s after the start; residual peak %.3g m/s^2'
                       % (what, m['settling_time_s'], m['settled_at_s'], names[m['axis']],
                          axes_text, m['residual_peak']))
        else:
            level = WARN
            message = ('%s did not settle within %.3f s after its end%s (%s not settled; '
                       'residual peak %.3g m/s^2)'
                       % (what, last.observed_after_end_s, when,
                          ', '.join(j for j in names if not per[j]['settled']),
                          m['residual_peak']))
        self._finish_report(move, level, message, report, axis_values(per))

    def _finish_report(self, move, level, message, report, extra=None):
        self.reports += 1
        if level != OK:
            self.warnings += 1
            self.get_logger().warning(message)
        else:
            self.get_logger().info(message)
        self.last_report = message
        self.last_level = level
        self.report_pub.publish(DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                                 message=message,
                                                 hardware_id=move.hardware_id,
                                                 values=key_values(dict(report.to_values(),
                                                                        **(extra or {})))))

    # -- parameters and health ---------------------------------------------------------------

    def _on_params(self, names):
        if 'diagnostics_period_s' in names:
            self.diagnostics.set_period(self.params['diagnostics_period_s'])

    def _health(self):
        # The health of now: the last report's level (``warnings`` counts them all), so an
        # incomplete move under load does not leave the monitor WARN for good.
        level = self.last_level
        message = self.last_report or 'no move reported yet'
        behind_ns, self.max_behind_ns = max(self.max_behind_ns, self._behind_ns()), 0
        behind = int(round(behind_ns * 1e-9 * self.rate_hz))
        if behind_ns * 1e-9 > self.params['lag_warn_s']:
            level = WARN
            message = ('%d samples (%.3f s) behind real time (limit %g s); %s'
                       % (behind, behind_ns * 1e-9, self.params['lag_warn_s'], message))
        return level, message, {'pending_moves': len(self.pending), 'reports': self.reports,
                                'samples_behind': behind, 'behind_s': behind_ns * 1e-9,
                                'samples_received': self.samples_received,
                                'tip_messages': self.tip_messages,
                                'warnings': self.warnings, 'buffered_samples': len(self.buffer),
                                'ignored_samples': self.out_of_order,
                                # Whether it hears both streams; a (re)started monitor gets
                                # recent plans from the server's history and skips the old.
                                'plans_received': self.plans_received,
                                'history_plans_skipped': self.history_skipped,
                                # Stream checks more than HELD_UP_S after the one before.
                                'hold_ups': self.silence.hold_ups,
                                'plan_publishers': self.plan_sub.get_publisher_count(),
                                'tip_publishers': self.tip_sub.get_publisher_count()}


def main(args=None):
    """Run the vibration monitor."""
    return run(VibrationMonitor, args)


if __name__ == '__main__':
    raise SystemExit(main())
