"""
The XY nodes recorded by ``bag_recorder``, then analysed: per axis the bag agrees with the monitor.

One diagonal move of config/xy_stage.yaml with ``tuning: crater`` (the X beam's crater, which
leaves Y ringing), recorded with the loop's default topics.  ``analyze`` recomputes each axis
from the raw ``tip_accel`` (``.x`` and ``.y``) and the plan, and agrees with the monitor's
per-axis report: the settling instants within 1 us (the same samples, the same measurement).
"""

from pathlib import Path
import signal

from ascurve_ros.bag import analyze, load_loop
from ascurve_ros.launching.processes import start_recorder
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from sensor_msgs.msg import JointState

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'xy_stage.yaml'
TOPICS = ('/setpoint', '/tip_accel', '/joint_states', '/move_plan', '/vibration_report')


@pytest.mark.ros
def test_recorded_xy_run_agrees_with_the_monitor_per_axis(launch, probe, ros_domain, tmp_path):
    launch('servo_sim', params_file=CONFIG)
    launch('profile_server', params_file=CONFIG, params={'tuning': 'crater'})
    launch('vibration_monitor', params_file=CONFIG)
    bag = tmp_path / 'run'
    rec = start_recorder(bag, 'mcap', env=ros_domain.env, log_path=tmp_path / 'recorder.log')
    try:
        reports = probe.subscribe(DiagnosticStatus, 'vibration_report')
        goal = probe.publisher(JointState, 'joint_goal')
        probe.wait_for_subscribers(goal, timeout=30)
        g = probe.node
        probe.wait_until(lambda: g.count_subscribers('tip_accel') >= 1
                         and g.count_subscribers('tip_accel_batch') >= 1
                         and g.count_subscribers('move_plan') >= 2, 30,
                         'the monitor and the recorder to match their topics')
        assert rec.wait_subscribed(TOPICS, timeout=30), rec.lines
        for topic in ('/setpoint', '/tip_accel', '/joint_states'):
            assert rec.wait_for_count(topic, 1, timeout=30), rec.lines[-3:]
        goal.publish(JointState(name=['x', 'y'], position=[0.2, 0.1]))
        live = reports.wait_for(lambda m: True, 30, 'the report of the XY move')
        assert rec.wait_for_count('/vibration_report', 1, timeout=10), rec.lines[-3:]
    finally:
        code = rec.stop(signal.SIGINT, timeout=15)
    assert code == 0, (tmp_path / 'recorder.log').read_text()
    mon = values_of(live)
    assert live.level == DiagnosticStatus.OK, live.message

    rows = analyze(load_loop(bag))
    assert len(rows) == 1
    row = rows[0]
    assert row['status'] == 'ok' and row['joint_names'] == 'x,y', row
    for j in 'xy':
        assert abs(row[j + '.settled_at_s'] - float(mon[j + '.settled_at_s'])) <= 1e-6, j
        assert row[j + '.residual_peak'] == pytest.approx(float(mon[j + '.residual_peak']),
                                                          rel=1e-9)
    # The X crater cancels X's beam and leaves Y's ringing: Y settles last.
    assert row['y.settled_at_s'] > row['x.settled_at_s'] + 0.3
    assert row['settled_at_s'] == row['y.settled_at_s']
