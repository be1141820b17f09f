"""servo_sim simulates the two-mode beam when mode2_frequency_hz is set (in process)."""

from ascurve_ros.core.plant import BeamPlant, ModalBeamPlant
import pytest


@pytest.mark.ros
def test_servo_sim_switches_between_one_and_two_modes(ros_domain):
    import rclpy
    from rclpy.parameter import Parameter
    from ascurve_ros.nodes.servo_sim import ServoSim
    rclpy.init(domain_id=ros_domain.domain_id,
               args=['--ros-args', '-p', 'mode2_frequency_hz:=12.5',
                     '-p', 'mode2_damping_ratio:=0.01'])
    try:
        node = ServoSim()
        assert isinstance(node.plant.beam, ModalBeamPlant)
        assert [m.fn for m in node.plant.beam.modes] == [15.87, 12.5]
        ref = ModalBeamPlant([(15.87, 0.015), (12.5, 0.01)], node.plant.beam.dt)
        for u in (0.5, 1.0, 1.4, 1.4, 0.7, 0.0):
            assert node.plant.beam.step(u) == pytest.approx(ref.step(u), abs=1e-15)
        x2, x2_dot = node.plant.beam.state
        # Back to one mode at run time: the first mode's state carries over.
        result = node.set_parameters([Parameter('mode2_frequency_hz', value=0.0)])
        assert result[0].successful
        assert isinstance(node.plant.beam, BeamPlant) and node.plant.beam.state == (x2, x2_dot)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
