"""
The bare rclpy chain the CPU benchmark compares the nodes with: our message pattern, no work.

Three roles, each a process (``python bare_chain.py ROLE``):

- ``talker``: a 333 Hz timer publishing a one-point ``JointTrajectory`` on ``setpoint``;
- ``relay``: for each ``setpoint``, one ``Imu`` on ``tip_accel`` and one ``JointState`` on
  ``joint_states``;
- ``listener``: subscribes to ``tip_accel``;
- ``ticker``: an empty 333 Hz timer and nothing else (what a wake-up costs).

This is what the one-point-per-message stream costs in rclpy with nothing else done: the
reference the nodes are measured against (``cpu_load.py``).  Each role prints ``ready`` when
its first message went through and, on SIGINT, how many it handled.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

RATE_HZ = 333.0
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


class Chain(Node):
    """One role of the chain."""

    def __init__(self, role):
        super().__init__('bare_' + role)
        self.count = 0
        if role == 'talker':
            self.pub = self.create_publisher(JointTrajectory, 'setpoint', QOS)
            self.timer = self.create_timer(1.0 / RATE_HZ, self._tick)
        elif role == 'relay':
            self.imu_pub = self.create_publisher(Imu, 'tip_accel', QOS)
            self.js_pub = self.create_publisher(JointState, 'joint_states', QOS)
            self.sub = self.create_subscription(JointTrajectory, 'setpoint', self._relay, QOS)
        elif role == 'ticker':
            self.timer = self.create_timer(1.0 / RATE_HZ, self._counted)
        else:
            self.sub = self.create_subscription(Imu, 'tip_accel', self._listen, QOS)

    def _counted(self):
        self.count += 1
        if self.count == 1:
            print('ready', flush=True)

    def _tick(self):
        msg = JointTrajectory()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.joint_names = ['stage']
        msg.points = [JointTrajectoryPoint(positions=[0.1], velocities=[0.0],
                                           accelerations=[0.0])]
        self.pub.publish(msg)
        self._counted()

    def _relay(self, msg):
        imu = Imu()
        imu.header.stamp = msg.header.stamp
        imu.linear_acceleration.x = 0.0
        self.imu_pub.publish(imu)
        js = JointState()
        js.header.stamp = msg.header.stamp
        js.name = list(msg.joint_names)
        js.position = [msg.points[0].positions[0]]
        js.velocity = [msg.points[0].velocities[0]]
        self.js_pub.publish(js)
        self._counted()

    def _listen(self, msg):
        self._counted()


def main(argv=None):
    """
    Run one role until SIGINT.

    Parameters
    ----------
    argv : list of str, optional
        ``[ROLE]`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.

    """
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in ('talker', 'relay', 'listener', 'ticker'):
        print('usage: bare_chain.py talker|relay|listener|ticker', file=sys.stderr)
        return 2
    rclpy.init()
    node = None
    try:
        node = Chain(argv[0])
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            print('handled %d' % node.count, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
