"""
A restarted profile_server starts where the stage is, not at ``initial_position``.

Real processes over DDS: servo_sim (publishing ``joint_states`` all the time) and
profile_server.  The stage is moved to 0.27 m, the server is killed (SIGKILL, no chance to
clean up) and started again without ``initial_position`` (so its fallback is the default 0 m):
its first streamed sample must be the held 0.27 m at rest, its log must say where it started
and from what, the servo must not move, and the next move must start from 0.27 m.
"""

import time

from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from reliability_util import endpoint_gids, wait_new_subscriptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

HELD = 0.27


def test_a_server_restarted_without_initial_position_streams_from_the_held_position(
        launch, probe):
    servo = launch('servo_sim')
    server = launch('profile_server')
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    states = probe.subscribe(JointState, 'joint_states')
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_until(lambda: 'from 0 m (joint_states)' in server.log(), 20,
                     lambda: 'the first server to start from joint_states: ' + server.log())
    goal.publish(Float64(data=HELD))
    plan = plans.wait_for(lambda m: True, 10, 'the plan of the first move')
    assert plan.level == DiagnosticStatus.OK, plan.message
    last_ns = int(values_of(plan)['last_sample_stamp_ns'])
    # The servo has played the move's last sample when its joint_states say so (ideal tracking:
    # the stage is exactly at the setpoint).
    states.wait_for(lambda m: to_ns(m.header.stamp) >= last_ns and m.position[0] == HELD, 15,
                    'joint_states at the target')

    # The killed server's move_goal reader stays in the graph until its lease ends (20 s): the
    # restarted one is known by a subscription the graph did not have before.
    before = endpoint_gids(probe, ['move_goal'])
    server.proc.kill()
    server.proc.wait(timeout=10)
    killed_ns = time.time_ns()  # every stamp of the killed server is older (ROS time = system)
    restarted = launch('profile_server')
    first = setpoints.wait_for(lambda m: to_ns(m.header.stamp) > killed_ns, 20,
                               'a setpoint of the restarted server')
    pts = first.points
    assert pts and all((p.positions[0], p.velocities[0], p.accelerations[0]) == (HELD, 0.0, 0.0)
                       for p in pts), [(p.positions[0], p.velocities[0]) for p in pts]
    log = restarted.log()
    assert 'streaming stage setpoints at 333 Hz from 0.27 m (joint_states)' in log, log
    assert 'starting from initial_position' not in log, log

    # The servo stays where it was (it follows the new stream: no step to 0 m) ...
    probe.wait_until(lambda: 'setpoint stream resumed' in servo.log(), 10,
                     lambda: 'servo_sim to follow the new stream: ' + servo.log())
    resumed = time.time_ns()
    later = states.wait_for(lambda m: to_ns(m.header.stamp) > resumed, 10, 'joint_states')
    assert later.position[0] == HELD and later.velocity[0] == 0.0, later
    # ... and the next move starts from there (sent once this probe knows the new reader).
    wait_new_subscriptions(probe, before)
    n = len(plans.messages)
    goal.publish(Float64(data=0.1))
    plan2 = plans.wait_for(lambda m: m in plans.messages[n:], 10, 'the plan of the next move')
    assert plan2.level == DiagnosticStatus.OK, plan2.message
    assert float(values_of(plan2)['start_position']) == HELD
    assert restarted.running() and servo.running()
    assert 'Traceback' not in restarted.log() + servo.log()
