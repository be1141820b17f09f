"""
servo_sim: the simulated belt stage and flexible beam, advanced by the setpoint samples.

Topics (relative names):

- in ``setpoint`` (``trajectory_msgs/JointTrajectory``): a window of samples per message
  (``header.stamp`` = the first sample's time, ``time_from_start`` each sample's offset from
  it), or one sample per message.
- out ``joint_states`` (``sensor_msgs/JointState``): stage position and velocity at
  ``joint_states_rate_hz``, all the time: ``initial_position`` at rest until the first
  setpoint, then the state after the last sample played, with that sample's stamp.
- out ``tip_accel`` (``sensor_msgs/Imu``, one message per sample): ``linear_acceleration.x``
  = tip acceleration relative to the base [m/s^2], stamped with the sample's time (published
  while anyone subscribes).
- out ``tip_accel_batch`` (``trajectory_msgs/JointTrajectory``): the same tip samples, those
  played since the last ``joint_states`` tick, in one message (``joint_names = [joint_name +
  '_tip']``, the tip acceleration in ``accelerations[0]``, ``header.stamp`` +
  ``time_from_start`` = each sample's time); what the monitor reads.  One sample per setpoint
  message is played on arrival, and a batch then holds the samples of about one
  ``joint_states`` period.
- out ``/diagnostics``.

With several ``joint_names`` the plant is one stage and one beam per joint
(``core.plant.MultiAxisPlant``, each beam from its ``<joint>.natural_frequency_hz`` ...
parameters), the setpoints must carry every joint, ``joint_states`` carries all of them,
``tip_accel`` has each joint's tip acceleration in ``linear_acceleration.x``, ``.y``, ``.z``
(in ``joint_names`` order, at most three) and ``tip_accel_batch`` one ``<joint>_tip`` column per
joint.

Each received sample is played once, in order, when its time has come
(``core.stream.Playback``, on the steady clock; a window's later samples wait, so a stall of
the transport shorter than the window's lead costs nothing).  The plant is advanced from one
sample stamp to the next (exact discretisation, core.plant), so the physics does not depend on
when the samples arrive or are played.  The first sample places the stage (beam at rest).  A
stamp gap of more than 1.5 sample periods (lost samples, a restarted server) is bridged by
holding the last position at rest.  A stream that stops (no new sample, and no received
sample due, for ``setpoint_timeout_s``) is logged once per stop; samples that keep coming late
are lag, reported on ``/diagnostics``, not timeouts.  A tick more than two periods (or half
the timeout, if less) after the one before (this node held up) judges that silence only up to
the tick before (``core.stream.SilenceCheck``; ``hold_ups`` on ``/diagnostics`` counts the
ticks more than two periods late).  A malformed or out-of-order message is logged (once per
distinct reason), counted, and changes nothing.
"""

import time

from ascurve_ros.core.plant import (AxisPlant, BeamPlant, ModalBeamPlant, MultiAxisPlant,
                                    StageModel)
from ascurve_ros.core.stream import Playback, SilenceCheck
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import (JOINT_STATES, joints_window_of, SETPOINT, TIP_ACCEL,
                                  TIP_ACCEL_BATCH, window_of)
from ascurve_ros.nodes.realtime import raise_priority
from ascurve_ros.nodes.runtime import (DiagnosticsPublisher, NodeParameters, OK, reliable_qos,
                                       run, to_stamp, WARN)
from ascurve_ros.params import joint_names, joint_settings
from builtin_interfaces.msg import Duration
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NODE_NAME = 'servo_sim'
#: Sample period assumed until two consecutive stamps have been seen [ns] (1 / 333 Hz, the
#: paper's 3 ms).
DEFAULT_DT_NS = 3_003_003
#: A stamp step above this many sample periods is a gap.
GAP_FACTOR = 1.5
#: Parameters that define the simulated beam.
BEAM_PARAMS = ('natural_frequency_hz', 'damping_ratio', 'mode2_frequency_hz',
               'mode2_damping_ratio')
#: Gaps longer than this are not simulated step by step: the beam has long come to rest [s].
MAX_BRIDGE_S = 30.0
#: Axes of the Imu's linear_acceleration, for the joints in order.
IMU_AXES = ('x', 'y', 'z')


def _duration(ns):
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class ServoSim(Node):
    """The simulated servo node (see the module docstring)."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = NodeParameters(self, NODE_NAME, on_change=self._on_params)
        p = self.params.values
        self.joint_names = joint_names(p)
        self.multi = len(self.joint_names) > 1
        self.joint_name = ','.join(self.joint_names) if self.multi else p['joint_name']
        self.dt_ns = DEFAULT_DT_NS
        self.joints = joint_settings(NODE_NAME, p) if self.multi else None
        if self.multi:
            joints = self.joints
            modes = []
            for j in self.joint_names:
                s = joints[j]
                modes.append([(s['natural_frequency_hz'], s['damping_ratio'])]
                             + ([(s['mode2_frequency_hz'], s['mode2_damping_ratio'])]
                                if s['mode2_frequency_hz'] > 0.0 else []))
            self.beam_text = '; '.join('%s beam %s Hz' % (j, ' + '.join('%g' % f for f, _ in m))
                                       for j, m in zip(self.joint_names, modes))
            self.plant = MultiAxisPlant(modes, self.dt_ns * 1e-9, p['tracking'],
                                        p['servo_bandwidth_hz'], p['servo_damping'])
            self.plant.reset([joints[j]['initial_position'] for j in self.joint_names])
        else:
            self.plant = AxisPlant(self._make_stage(), self._make_beam())
            self.plant.stage.reset(p['initial_position'], 0.0, 0.0)
        self.playback = Playback()
        #: Tip samples played and not yet published in a batch: (stamp, tip) pairs.
        self.unsent = []
        self.last_ns = None
        self.last_setpoint = None
        self.last_arrival = None  # when the last new sample arrived [ns, steady]
        self.silence = SilenceCheck(1e9 / p['joint_states_rate_hz'])  # ns
        self.last_play_ns = 0
        self.in_timeout = False
        self.samples = 0
        self.messages = 0
        self.gaps = 0
        self.timeouts = 0
        self.dropped = 0
        self.underruns = 0
        self.starved = False
        self.last_problem = ''
        self.tip_pub = self.create_publisher(Imu, TIP_ACCEL, reliable_qos(1000))
        self.batch_pub = self.create_publisher(JointTrajectory, TIP_ACCEL_BATCH,
                                               reliable_qos(1000))
        self.joint_pub = self.create_publisher(JointState, JOINT_STATES, reliable_qos(100))
        self.sub = self.create_subscription(JointTrajectory, SETPOINT, self._on_setpoint,
                                            reliable_qos(1000))
        self.timer = self.create_timer(1.0 / p['joint_states_rate_hz'], self._on_timer)
        self.diagnostics = DiagnosticsPublisher(self, p['diagnostics_period_s'], self._health,
                                                self.joint_name)
        self.realtime, text = raise_priority(p['realtime_priority'])
        (self.get_logger().info if self.realtime or not p['realtime_priority']
         else self.get_logger().warning)(text)
        if self.multi:
            self.get_logger().info('simulating %s from %s m: %s, zeta per joint, %s tracking; '
                                   'setpoint timeout %g s; joint_states at %g Hz'
                                   % (self.joint_name, self._held_text(), self.beam_text,
                                      p['tracking'], p['setpoint_timeout_s'],
                                      p['joint_states_rate_hz']))
            return
        self.get_logger().info(
            'simulating %s from %g m: beam fn %g Hz, zeta %g, %s tracking; setpoint timeout '
            '%g s; joint_states at %g Hz'
            % (self.joint_name, p['initial_position'], p['natural_frequency_hz'],
               p['damping_ratio'], p['tracking'], p['setpoint_timeout_s'],
               p['joint_states_rate_hz']))

    def _make_stage(self):
        p = self.params.values
        return StageModel(p['tracking'], self.dt_ns * 1e-9, p['servo_bandwidth_hz'],
                          p['servo_damping'])

    # -- stream ------------------------------------------------------------------------------

    def _problem(self, text):
        self.dropped += 1
        if text != self.last_problem:
            self.get_logger().warning('setpoint ignored: %s' % text)
            self.last_problem = text

    def _held_text(self):
        """Return the position held: each stage's with several joints, else the last setpoint's."""
        if self.multi:
            return '[%s]' % ', '.join('%.6g' % x for x in self.plant.state[0])
        return '%g' % (self.last_setpoint[0] if self.last_setpoint else float('nan'))

    def _on_setpoint(self, msg):
        now = time.monotonic_ns()
        self.messages += 1
        if self.multi:
            window, problem = joints_window_of(msg, self.joint_names)
        else:
            window, problem = window_of(msg, self.joint_name)
        received = self.playback.samples_received
        if problem is None:
            problem = self.playback.add(*window, now_ns=now)
        if problem:
            self._problem(problem)
            return
        changed, played = self.playback.last_changed
        if changed:
            self.get_logger().warning(
                'setpoint window at %d ns changes %d samples received before (%d of them '
                'already played, kept as played; the pending ones take the new values)'
                % (window[0], changed, played), throttle_duration_sec=1.0)
        if self.playback.samples_received == received:
            return  # no new sample: a sender repeating itself is no sign of a live stream
        if self.in_timeout:
            self.get_logger().info('setpoint stream resumed after %.3f s without a new sample'
                                   % ((now - self.last_arrival) * 1e-9))
            self.in_timeout = False
        self.last_arrival = now
        if len(msg.points) == 1:
            self._play(now)  # one sample per message: play it on arrival, as it comes
        # A window's samples are played by the timer, a few per wake-up.

    def _on_timer(self):
        now = time.monotonic_ns()
        # After this node itself was held up, its timer runs before the setpoints that arrived
        # meanwhile: the silence is judged only up to the tick before (those that came before
        # it have been taken by now).
        since = self.silence.since(now, self.params['setpoint_timeout_s'] * 1e9)
        self._play(now)
        self._publish_batch()
        self._publish_joint_state()
        self._check_timeout(now, since)

    def _play(self, now):
        """
        Play the received samples whose time has come; publish an Imu for each.

        Their tip samples wait in ``self.unsent`` for the timer's batch: with one sample per
        message, a batch per sample would cost each reader an executor wake-up per sample.
        """
        due = self.playback.take_due(now)
        if not due:
            lead = self.playback.lead_ns(now)
            # Behind: the samples due have not arrived, and none came for a while (samples
            # that keep coming late, one per message, are lag, not an underrun per tick).
            if (lead is not None and lead < -GAP_FACTOR * self.dt_ns and not self.starved
                    and now - self.last_play_ns > GAP_FACTOR * self.dt_ns):
                self.starved = True
                self.underruns += 1
            return
        self.starved = False
        self.last_play_ns = now
        played = []
        for stamp, p, v, a in due:
            tip = self._step(stamp, (p, v, a))
            if tip is not None:
                played.append((stamp, tip))
        if played:
            self.unsent.extend(played)
            self._publish_imus(played)

    def _step(self, stamp, setpoint):
        """
        Advance the plant to the sample at ``stamp``; return the tip acceleration or None.

        The tip is a float for one joint, an array (one per joint) for several.
        """
        try:
            if self.last_ns is None:
                self._log_placing(setpoint[0])
                tip = self.plant.place(*setpoint)
            else:
                step = stamp - self.last_ns
                if self.samples == 1 or step <= GAP_FACTOR * self.dt_ns:
                    self.dt_ns = step
                else:
                    self._bridge(step)
                tip = self.plant.step(*setpoint, dt=self.dt_ns * 1e-9)
        except AscurveValueError as exc:
            self._problem(str(exc))
            return None
        self.last_ns = stamp
        self.last_setpoint = setpoint
        self.samples += 1
        return tip

    def _log_placing(self, position):
        """Say where the first setpoint places the stage (each stage with several joints)."""
        if self.multi:
            self.get_logger().info('first setpoint at %s m: the stages are placed there '
                                   '(beams at rest)'
                                   % ('[%s]' % ', '.join('%.6g' % x for x in position)))
            return
        held = self.plant.state[0]
        if abs(position - held) > 1e-9:
            self.get_logger().info('first setpoint at %g m, %g m from the held %g m: '
                                   'the stage is placed there (beam at rest)'
                                   % (position, position - held, held))

    def _bridge(self, step):
        """Hold the last position at rest over a gap of ``step`` ns, up to the next sample."""
        self.gaps += 1
        self.get_logger().warning('setpoint gap of %.3f s in sample time: holding %s m'
                                  % (step * 1e-9, self._held_text()))
        held = self.last_setpoint[0]
        rest = [0.0] * len(held) if self.multi else 0.0
        hold_ns = step - self.dt_ns
        if hold_ns * 1e-9 > MAX_BRIDGE_S:
            self.plant.reset(held)
            return
        first = min(self.dt_ns, hold_ns)
        self.plant.step(held, rest, rest, dt=first * 1e-9)
        if hold_ns - first > 0:
            self.plant.step(held, rest, rest, dt=(hold_ns - first) * 1e-9)

    def _publish_batch(self):
        """Publish the tip samples played since the last batch, in one message."""
        played, self.unsent = self.unsent, []
        if not played:
            return
        base = played[0][0]
        batch = JointTrajectory()
        batch.header.stamp = to_stamp(base)
        tips = [j + '_tip' for j in self.joint_names] if self.multi else [self.joint_name + '_tip']
        batch.header.frame_id = tips[0]
        batch.joint_names = tips
        batch.points = [JointTrajectoryPoint(accelerations=[float(x) for x in
                                                            (tip if self.multi else [tip])],
                                             time_from_start=_duration(stamp - base))
                        for stamp, tip in played]
        self.batch_pub.publish(batch)

    def _publish_imus(self, played):
        """Publish one Imu per tip sample played, if anyone reads them."""
        if self.tip_pub.get_subscription_count() == 0:
            return  # an Imu per sample for nobody would be most of this node's work
        for stamp, tip in played:
            imu = Imu()
            imu.header.stamp = to_stamp(stamp)
            imu.header.frame_id = self.joint_name + '_tip'
            imu.orientation_covariance[0] = -1.0
            imu.angular_velocity_covariance[0] = -1.0
            if self.multi:
                for axis, x in zip(IMU_AXES, tip):
                    setattr(imu.linear_acceleration, axis, float(x))
            else:
                imu.linear_acceleration.x = float(tip)
            self.tip_pub.publish(imu)

    def _publish_joint_state(self):
        if self.multi:
            pos, vel, _ = self.plant.state
            js = JointState()
            js.header.stamp = (self.get_clock().now().to_msg() if self.last_ns is None
                               else to_stamp(self.last_ns))
            js.name = list(self.joint_names)
            js.position = [float(x) for x in pos]
            js.velocity = [float(x) for x in vel]
            self.joint_pub.publish(js)
            return
        pos, vel, _ = self.plant.state
        js = JointState()
        if self.last_ns is None:
            js.header.stamp = self.get_clock().now().to_msg()
        else:
            js.header.stamp = to_stamp(self.last_ns)
        js.name = [self.joint_name]
        js.position = [float(pos)]
        js.velocity = [float(vel)]
        self.joint_pub.publish(js)

    def _check_timeout(self, now, since):
        """Tell a stopped stream, judged on its silence up to ``since`` (``now`` or before)."""
        if self.last_arrival is None or self.in_timeout:
            return
        # A timeout is a stream that has stopped: no new sample for the limit, and the samples
        # received have run out for as long (a window's samples keep the stage going after its
        # message, so a late message alone is no timeout).  Samples that keep arriving, late,
        # are lag, which /diagnostics reports: counted as timeouts they logged two lines per
        # tick while this node caught up, and the logging (about 1 ms a line here) kept it
        # behind.

        def silence(at):
            lead = self.playback.lead_ns(at)
            return 0.0 if lead is None else -lead * 1e-9, (at - self.last_arrival) * 1e-9

        limit = self.params['setpoint_timeout_s']
        if min(silence(since)) > limit:
            idle, silent = silence(now)  # told as it is now
            self.in_timeout = True
            self.timeouts += 1
            self.get_logger().warning('setpoint timeout: no new setpoint for %.3f s and '
                                      'none due for %.3f s (limit %g s); holding %s m'
                                      % (silent, idle, limit, self._held_text()))

    # -- parameters and health ---------------------------------------------------------------

    def _make_beam(self):
        """Build the beam: one mode, or two when mode2_frequency_hz > 0 (tip = their sum)."""
        p = self.params.values
        if p['mode2_frequency_hz'] <= 0.0:
            return BeamPlant(p['natural_frequency_hz'], p['damping_ratio'], self.dt_ns * 1e-9)
        return ModalBeamPlant([(p['natural_frequency_hz'], p['damping_ratio']),
                               (p['mode2_frequency_hz'], p['mode2_damping_ratio'])],
                              self.dt_ns * 1e-9)

    def _on_params(self, names):
        p = self.params.values
        # With several joints the plant is fixed at start: the parameter table refuses changes
        # of the beams and the tracking then (params._fixed_with_joints).
        if set(names) & set(BEAM_PARAMS):
            beam = self.plant.beam
            states = getattr(beam, 'states', [beam.state])
            u = beam.base_acc
            beam = self.plant.beam = self._make_beam()
            if isinstance(beam, ModalBeamPlant):
                beam.reset(states[0][0], states[0][1], u, others=states[1:])
            else:
                beam.reset(states[0][0], states[0][1], u)
        if {'tracking', 'servo_bandwidth_hz', 'servo_damping'} & set(names):
            state = self.plant.state
            self.plant.stage = self._make_stage()
            self.plant.stage.reset(*state)
        if 'diagnostics_period_s' in names:
            self.diagnostics.set_period(p['diagnostics_period_s'])

    def _health(self):
        p = self.params.values
        now = time.monotonic_ns()
        late = self.playback.max_late_ns * 1e-9
        self.playback.reset_max_late()
        lead = self.playback.lead_ns(now)
        behind = max(late, 0.0 if lead is None else -lead * 1e-9)
        if self.last_arrival is None:
            level, message = WARN, 'waiting for setpoints'
        elif self.in_timeout:
            level, message = WARN, 'setpoint timeout: holding the last position'
        else:
            level, message = OK, 'tracking'
        if behind > p['lag_warn_s']:
            level = WARN
            message += '; behind real time by %.3f s (limit %g s)' % (behind, p['lag_warn_s'])
        if self.multi:
            pos, vel, _ = self.plant.state
            pos, vel = ', '.join('%.6g' % x for x in pos), ', '.join('%.6g' % x for x in vel)
        else:
            pos, vel, _ = self.plant.state
        return level, message, {
            'position': pos, 'velocity': vel, 'samples': self.samples,
            'setpoint_messages': self.messages, 'pending_samples': self.playback.pending(),
            'lead_s': 'none' if lead is None else lead * 1e-9, 'lag_s': behind,
            'underruns': self.underruns, 'stamp_gaps': self.gaps,
            'setpoint_timeouts': self.timeouts, 'ignored_setpoints': self.dropped,
            # Ticks more than two periods after the one before.
            'hold_ups': self.silence.hold_ups,
            'last_ignored': self.last_problem or 'none',
            'changed_samples': self.playback.changed,
            'changed_played_samples': self.playback.changed_played,
            'realtime': self.realtime, 'tracking': p['tracking'],
            # Several joints: each joint's beam (the node-wide values are only defaults).
            **({k: ', '.join('%s %r' % (j, float(self.joints[j][k])) for j in self.joint_names)
                for k in ('natural_frequency_hz', 'damping_ratio')} if self.multi else
               {'natural_frequency_hz': p['natural_frequency_hz'],
                'damping_ratio': p['damping_ratio']})}


def main(args=None):
    """Run the simulated servo."""
    return run(ServoSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
