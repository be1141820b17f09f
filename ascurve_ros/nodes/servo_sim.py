"""
servo_sim: the simulated belt stage and flexible beam, advanced by the setpoint samples.

Topics (relative names):

- in ``setpoint`` (``trajectory_msgs/JointTrajectory``, one point per message).
- out ``joint_states`` (``sensor_msgs/JointState``): stage position and velocity.
- out ``tip_accel`` (``sensor_msgs/Imu``): ``linear_acceleration.x`` = tip acceleration
  relative to the base [m/s^2].
- out ``/diagnostics``.

Both outputs carry the stamp of the setpoint sample they answer.  The plant is advanced from
one sample stamp to the next (exact discretisation, core.plant), so the physics does not depend
on when the samples arrive.  The first sample places the stage (beam at rest).  A stamp gap of
more than 1.5 sample periods (lost samples, a restarted server) is bridged by holding the last
position at rest; a wall-clock gap in the stream longer than ``setpoint_timeout_s`` is logged
once per gap.
"""

import math
import time

from ascurve_ros.core.plant import BeamPlant, ModalBeamPlant, StageModel
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.messages import JOINT_STATES, SETPOINT, TIP_ACCEL, to_ns
from ascurve_ros.nodes.runtime import (DiagnosticsPublisher, NodeParameters, OK, reliable_qos,
                                       run, WARN)
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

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


class ServoSim(Node):
    """The simulated servo node (see the module docstring)."""

    NODE_NAME = NODE_NAME

    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = NodeParameters(self, NODE_NAME, on_change=self._on_params)
        p = self.params.values
        self.joint_name = p['joint_name']
        self.dt_ns = DEFAULT_DT_NS
        self.beam = self._make_beam()
        self.stage = self._make_stage()
        self.last_ns = None
        self.last_setpoint = None
        self.last_arrival = None
        self.in_timeout = False
        self.samples = 0
        self.gaps = 0
        self.timeouts = 0
        self.dropped = 0
        self.last_problem = ''
        self.tip_pub = self.create_publisher(Imu, TIP_ACCEL, reliable_qos(1000))
        self.joint_pub = self.create_publisher(JointState, JOINT_STATES, reliable_qos(100))
        self.sub = self.create_subscription(JointTrajectory, SETPOINT, self._on_setpoint,
                                            reliable_qos(1000))
        self.watchdog = self.create_timer(self._watchdog_period(), self._check_timeout)
        self.diagnostics = DiagnosticsPublisher(self, p['diagnostics_period_s'], self._health,
                                                self.joint_name)
        self.get_logger().info(
            'simulating %s: beam fn %g Hz, zeta %g, %s tracking; setpoint timeout %g s'
            % (self.joint_name, p['natural_frequency_hz'], p['damping_ratio'], p['tracking'],
               p['setpoint_timeout_s']))

    def _make_stage(self):
        p = self.params.values
        return StageModel(p['tracking'], self.dt_ns * 1e-9, p['servo_bandwidth_hz'],
                          p['servo_damping'])

    def _watchdog_period(self):
        return min(0.05, self.params['setpoint_timeout_s'] / 2.0)

    # -- stream ------------------------------------------------------------------------------

    def _problem(self, text):
        self.dropped += 1
        if text != self.last_problem:
            self.get_logger().warning('setpoint ignored: %s' % text)
            self.last_problem = text

    def _parse(self, msg):
        if self.joint_name not in msg.joint_names:
            return None, 'joint_names %s do not include %r' % (list(msg.joint_names),
                                                               self.joint_name)
        j = list(msg.joint_names).index(self.joint_name)
        if len(msg.points) != 1:
            return None, 'expected one trajectory point, got %d' % len(msg.points)
        pt = msg.points[0]
        try:
            p = pt.positions[j]
            v = pt.velocities[j] if len(pt.velocities) else 0.0
            a = pt.accelerations[j] if len(pt.accelerations) else 0.0
        except IndexError:
            return None, 'point arrays are shorter than joint_names'
        if not all(math.isfinite(x) for x in (p, v, a)):
            return None, 'non-finite setpoint p=%r v=%r a=%r' % (p, v, a)
        return (float(p), float(v), float(a)), None

    def _on_setpoint(self, msg):
        now = time.monotonic()
        setpoint, problem = self._parse(msg)
        if problem:
            self._problem(problem)
            return
        stamp = to_ns(msg.header.stamp)
        if self.in_timeout:
            self.get_logger().info('setpoint stream resumed after %.3f s'
                                   % (now - self.last_arrival))
            self.in_timeout = False
        self.last_arrival = now
        try:
            if self.last_ns is None:
                self.stage.reset(*setpoint)
                self.beam.reset(0.0, 0.0, setpoint[2])
                tip = self.beam.tip_acc
            else:
                step = stamp - self.last_ns
                if step <= 0:
                    self._problem('stamp %d ns is not after the previous one (%d ns)'
                                  % (stamp, self.last_ns))
                    return
                if self.samples == 1 or step <= GAP_FACTOR * self.dt_ns:
                    self.dt_ns = step
                else:
                    self._bridge(step)
                pos, vel, acc = self.stage.step(*setpoint, dt=self.dt_ns * 1e-9)
                tip = self.beam.step(acc, dt=self.dt_ns * 1e-9)
        except AscurveValueError as exc:
            self._problem(str(exc))
            return
        self.last_ns = stamp
        self.last_setpoint = setpoint
        self.samples += 1
        self._publish(msg.header.stamp, tip)

    def _bridge(self, step):
        """Hold the last position at rest over a gap of ``step`` ns, up to the next sample."""
        self.gaps += 1
        held = (self.last_setpoint[0], 0.0, 0.0)
        hold_ns = step - self.dt_ns
        self.get_logger().warning('setpoint gap of %.3f s in sample time: holding %g m'
                                  % (step * 1e-9, held[0]))
        if hold_ns * 1e-9 > MAX_BRIDGE_S:
            self.stage.reset(*held)
            self.beam.reset(0.0, 0.0, 0.0)
            return
        first = min(self.dt_ns, hold_ns)
        _, _, acc = self.stage.step(*held, dt=first * 1e-9)
        self.beam.step(acc, dt=first * 1e-9)
        rest = hold_ns - first
        if rest > 0:
            _, _, acc = self.stage.step(*held, dt=rest * 1e-9)
            self.beam.step(acc, dt=rest * 1e-9)

    def _publish(self, stamp, tip):
        pos, vel, acc = self.stage.state
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = self.joint_name + '_tip'
        imu.orientation_covariance[0] = -1.0
        imu.angular_velocity_covariance[0] = -1.0
        imu.linear_acceleration.x = float(tip)
        self.tip_pub.publish(imu)
        js = JointState()
        js.header.stamp = stamp
        js.name = [self.joint_name]
        js.position = [float(pos)]
        js.velocity = [float(vel)]
        self.joint_pub.publish(js)

    def _check_timeout(self):
        if self.last_arrival is None or self.in_timeout:
            return
        idle = time.monotonic() - self.last_arrival
        if idle > self.params['setpoint_timeout_s']:
            self.in_timeout = True
            self.timeouts += 1
            held = self.last_setpoint[0] if self.last_setpoint else float('nan')
            self.get_logger().warning('setpoint timeout: no setpoint for %.3f s (limit %g s); '
                                      'holding %g m' % (idle, self.params['setpoint_timeout_s'],
                                                        held))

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
        if set(names) & set(BEAM_PARAMS):
            states = getattr(self.beam, 'states', [self.beam.state])
            u = self.beam.base_acc
            self.beam = self._make_beam()
            if isinstance(self.beam, ModalBeamPlant):
                self.beam.reset(states[0][0], states[0][1], u, others=states[1:])
            else:
                self.beam.reset(states[0][0], states[0][1], u)
        if {'tracking', 'servo_bandwidth_hz', 'servo_damping'} & set(names):
            state = self.stage.state
            self.stage = self._make_stage()
            self.stage.reset(*state)
        if 'setpoint_timeout_s' in names:
            self.watchdog.cancel()
            self.destroy_timer(self.watchdog)
            self.watchdog = self.create_timer(self._watchdog_period(), self._check_timeout)
        if 'diagnostics_period_s' in names:
            self.diagnostics.set_period(p['diagnostics_period_s'])

    def _health(self):
        p = self.params.values
        if self.last_arrival is None:
            level, message = WARN, 'waiting for setpoints'
        elif self.in_timeout:
            level, message = WARN, 'setpoint timeout: holding the last position'
        else:
            level, message = OK, 'tracking'
        pos, vel, _ = self.stage.state
        return level, message, {
            'position': pos, 'velocity': vel, 'samples': self.samples,
            'stamp_gaps': self.gaps, 'setpoint_timeouts': self.timeouts,
            'ignored_setpoints': self.dropped, 'natural_frequency_hz': p['natural_frequency_hz'],
            'damping_ratio': p['damping_ratio'], 'tracking': p['tracking']}


def main(args=None):
    """Run the simulated servo."""
    return run(ServoSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
