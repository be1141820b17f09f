"""
A monitor that matches ``move_plan`` late still learns of the moves (transient-local plans).

The monitor is started while a move is running: it must report that move (incomplete, since
it has not seen its start) instead of saying nothing, skip a plan whose observation ended
before it started, and report the next move normally.
"""

from pathlib import Path

from ascurve_ros.cli.demo import monitor_hears_tips
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper_setup.yaml'
#: The late monitor's observation window [s]: it must be up (imports done) before move 2's
#: window ends, or move 2 is history to it too; twice the default leaves a busy machine room.
LATE_WINDOW_S = 6.0


@pytest.mark.ros
def test_monitor_started_late_reports_the_running_move_and_skips_history(launch, probe):
    launch('profile_server', params_file=CONFIG)
    launch('servo_sim', params_file=CONFIG)
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    # The monitor started during move 2 may report it before its writer has matched this
    # reader: its history (transient local) still brings the report.
    reports = probe.subscribe(DiagnosticStatus, 'vibration_report', history=True)
    tips = probe.subscribe(Imu, 'tip_accel')
    diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    tips.wait_for_count(10, timeout=20)
    # Move 1 runs and its observation window (as the late monitor's) ends with no monitor.
    goal.publish(Float64(data=0.05))
    plan1 = plans.wait_for(lambda m: values_of(m).get('move_id') == '1', 10)
    end1 = int(values_of(plan1)['end_stamp_ns'])
    tips.wait_for(lambda m: m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  > end1 + (LATE_WINDOW_S + 0.2) * 1e9, 30)
    # Move 2 starts; the monitor comes up during it.
    goal.publish(Float64(data=0.27))
    plans.wait_for(lambda m: values_of(m).get('move_id') == '2', 10)
    monitor = launch('vibration_monitor', params_file=CONFIG,
                     params={'observation_window_s': LATE_WINDOW_S})
    rep2 = reports.wait_for(lambda m: values_of(m).get('move_id') == '2', 20)
    assert rep2.level == DiagnosticStatus.WARN, rep2.message
    assert values_of(rep2)['complete'] == 'False', values_of(rep2)
    # It heard the tips only after move 2 began, or (a busy machine: its subscription matched
    # the servo after the move's end) none of them: the reason says so, not that the servo
    # stopped, and not that its history dropped samples.
    reason = values_of(rep2)['reason']
    assert ('tip samples start' in reason
            or 'no tip_accel_batch sample heard since this monitor started' in reason), reason
    # Move 3 is seen from its start and reported normally; move 1 never was (history).  Its
    # goal waits until the monitor says it receives tip samples (the servo's writer may match
    # its reader only after move 2's report, whose reason above allows for that).
    probe.wait_until(lambda: monitor_hears_tips(diagnostics.messages), 20,
                     'the monitor to receive tip samples')
    goal.publish(Float64(data=0.0))
    rep3 = reports.wait_for(lambda m: values_of(m).get('move_id') == '3', 20)
    assert rep3.level == DiagnosticStatus.OK, rep3.message
    assert not [m for m in reports.snapshot() if values_of(m).get('move_id') == '1']
    assert monitor.running(), monitor.describe()


@pytest.mark.ros
def test_a_monitor_that_never_hears_a_tip_says_so(launch, probe):
    # No servo_sim: the monitor learns of the move from its plan but no tip sample ever comes.
    launch('profile_server', params_file=CONFIG)
    launch('vibration_monitor', params_file=CONFIG)
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    reports = probe.subscribe(DiagnosticStatus, 'vibration_report', history=True)
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_until(lambda: probe.node.count_subscribers('move_plan') >= 2, 20,
                     'the monitor to subscribe to move_plan')
    goal.publish(Float64(data=0.05))
    plans.wait_for(lambda m: values_of(m).get('move_id') == '1', 10)
    rep = reports.wait_for(lambda m: values_of(m).get('move_id') == '1', 30)
    assert rep.level == DiagnosticStatus.WARN and values_of(rep)['complete'] == 'False'
    reason = values_of(rep)['reason']
    assert 'no tip_accel_batch sample heard since this monitor started' in reason, reason
