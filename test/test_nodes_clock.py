"""The setpoint grid is paced by the steady clock: a system clock step cannot stall it."""

from ascurve_ros.nodes.profile_server import ProfileServer
import pytest


class FakeClock:
    """A clock whose ``now()`` is set by the test."""

    def __init__(self, ns):
        self.ns = ns

    def now(self):
        from rclpy.time import Time
        return Time(nanoseconds=self.ns)


@pytest.mark.ros
@pytest.mark.parametrize('step_s', [-100, 100])
@pytest.mark.parametrize('mode', ['window', 'point'])
def test_a_system_clock_step_neither_stalls_nor_rushes_the_stream(ros_domain, mode, step_s):
    import rclpy
    rclpy.init(domain_id=ros_domain.domain_id,
               args=['--ros-args', '-p', 'setpoint_mode:=%s' % mode])
    try:
        server = ProfileServer()
        server._start_at(0.0, 'initial_position')  # (no joint_states to wait for)
        # Window mode sends 0.1 s (34 samples) beyond the one due; point mode up to it.
        ahead = server.window_samples - 1 if mode == 'window' else 0
        steady = FakeClock(0)
        server.steady, server.t0_steady_ns, server.next_index = steady, 0, 0
        server.last_due = -1
        sent0 = server.sent
        steady.ns = 500_000_000            # half a second of steady time: samples 0..166 due
        server._tick()
        assert server.sent - sent0 == 167 + ahead
        # The system (ROS) clock steps back or ahead by 100 s: the grid keeps its pace.
        system = FakeClock(server.t0_ns + step_s * 1_000_000_000)
        server.get_clock = lambda: system
        steady.ns = 1_000_000_000
        server._tick()
        assert server.sent - sent0 == 334 + ahead
        assert server.stamp_ns(333) == server.t0_ns + 1_000_000_000
        server.destroy_node()
    finally:
        rclpy.try_shutdown()
