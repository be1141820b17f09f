"""
servo_sim's ``joint_states`` before any setpoint, and the report of a stopped move.

Real processes over DDS.  servo_sim alone reports its ``initial_position`` at rest on
``joint_states``; a profile_server started next to it streams from there; a move stopped
mid-way is published again with ``stopped``, where it ends and the stop's predicted residual,
and the monitor's ``vibration_report`` of that move says it was stopped and where it ended.
"""

from ascurve_ros.messages import MovePlan
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from reliability_util import wait_monitor_hears_tips
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

pytestmark = pytest.mark.ros

START = 0.2


def test_joint_states_before_any_setpoint_and_the_report_of_a_stopped_move(launch, probe):
    states = probe.subscribe(JointState, 'joint_states')
    servo = launch('servo_sim', params={'initial_position': START})
    first = states.wait_for_count(1, timeout=20)[0]  # no server runs: no setpoint yet
    assert list(first.name) == ['stage'] and first.position[0] == START
    assert first.velocity[0] == 0.0

    server = launch('profile_server')
    monitor = launch('vibration_monitor', params={'diagnostics_period_s': 0.2})
    recs = {'plan': probe.subscribe(DiagnosticStatus, 'move_plan', history=True),
            'report': probe.subscribe(DiagnosticStatus, 'vibration_report', history=True),
            'diag': probe.subscribe(DiagnosticArray, '/diagnostics')}
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_until(lambda: 'from 0.2 m (joint_states)' in server.log(), 20,
                     lambda: 'the server to start from joint_states: ' + server.log())
    probe.wait_for_subscribers(goal, timeout=20)
    wait_monitor_hears_tips(probe, recs)
    # The stop client is matched before the move, so the stop reaches the server at once.
    probe.wait_for_service(Trigger, '/profile_server/stop', timeout=20)

    goal.publish(Float64(data=0.45))
    # Stop once the move is under way: the servo has played it 0.05 m on (about 0.45 s in).
    # Read from the live joint_states, not timed from the plan's arrival: move_plan keeps its
    # last message for a reader that matches late, which on a loaded machine can get it
    # seconds after the move began.
    states.wait_for(lambda m: m.position[0] > START + 0.05, 10, 'the stage 0.05 m on')
    answer = probe.call(Trigger, '/profile_server/stop', Trigger.Request(), timeout=10)
    assert answer.success, answer.message
    plan = recs['plan'].wait_for(lambda m: m.level == DiagnosticStatus.OK, 10, 'the plan')
    assert float(values_of(plan)['start_position']) == START

    stopped_msg = recs['plan'].wait_for(lambda m: values_of(m).get('stopped') == 'True', 10,
                                        'the stopped plan')
    stopped = MovePlan.from_values(values_of(stopped_msg))
    assert stopped.move_id == 1 and START < stopped.end_position < 0.45
    assert stopped.stop_kind == 'deceleration'
    assert 0.0 <= stopped.stop_residual and 0.0 <= stopped.predicted_residual
    assert 'at rest at %.6g m' % stopped.end_position in answer.message, answer.message

    report = recs['report'].wait_for(lambda m: values_of(m).get('move_id') == '1', 20,
                                     'the report of the stopped move')
    v = values_of(report)
    assert v['stopped'] == 'True' and float(v['end_position']) == stopped.end_position, v
    # The text gives the position to a micrometre; end_position has it exactly.
    assert 'move 1 (stopped at %.6g m)' % stopped.end_position in report.message, report.message
    assert v['complete'] == 'True', v
    # The stage came to rest where the stop said.
    probe.wait_until(lambda: states.messages[-1].position[0] == stopped.end_position, 10,
                     lambda: 'joint_states at %r (last %r)'
                     % (stopped.end_position, states.messages[-1].position[0]))
    for node in (servo, server, monitor):
        assert node.running() and 'Traceback' not in node.log(), node.describe()
