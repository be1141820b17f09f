"""
The XY nodes recorded by ``bag_recorder``, then analysed: per axis the bag agrees with the monitor.

One diagonal move of config/xy_stage.yaml with ``tuning: crater`` (the X beam's crater, which
leaves Y ringing), recorded with the loop's default topics.  ``analyze`` recomputes each axis
from the raw ``tip_accel`` (``.x`` and ``.y``) and the plan, and agrees with the monitor's
per-axis report: the settling instants within 1 us (the same samples, the same measurement).
The bag holds every joint's setpoints, and the move's figure draws both joints' bases and tips.
"""

from pathlib import Path
import signal

from ascurve_ros.bag import analyze, load_loop
from ascurve_ros.cli.demo import monitor_hears_tips
from ascurve_ros.launching.processes import start_recorder
from ascurve_ros.nodes.runtime import values_of
from ascurve_ros.plots.traces import move_figure
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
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
        # A fresh monitor: history brings a report sent before its writer matched us.
        reports = probe.subscribe(DiagnosticStatus, 'vibration_report', history=True)
        diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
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
        # The monitor's own tip subscription may be matched later than the recorder's.
        probe.wait_until(lambda: monitor_hears_tips(diagnostics.messages), 30,
                         'the monitor to receive tip samples')
        goal.publish(JointState(name=['x', 'y'], position=[0.2, 0.1]))
        live = reports.wait_for(lambda m: True, 30, 'the report of the XY move')
        assert rec.wait_for_count('/vibration_report', 1, timeout=10), rec.lines[-3:]
    finally:
        code = rec.stop(signal.SIGINT, timeout=15)
    assert code == 0, (tmp_path / 'recorder.log').read_text()
    mon = values_of(live)
    assert live.level == DiagnosticStatus.OK, live.message

    data = load_loop(bag)
    rows = analyze(data)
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

    # Every joint's setpoints are in the bag: each on the straight line from the start to its
    # target, Y's base acceleration half of X's; joint_states of both joints too.
    assert data.setpoint_joints == ['x', 'y'] and data.joint_states_joints == ['x', 'y']
    sp = data.setpoint
    inside = (sp.stamp_ns >= row['start_ns']) & (sp.stamp_ns <= row['end_ns'])
    assert inside.sum() > 400
    p, a = sp['positions'][inside], sp['accelerations'][inside]
    np.testing.assert_allclose(p[:, 1], p[:, 0] / 2, rtol=0, atol=1e-12)
    assert sp['positions'][sp.stamp_ns > row['end_ns']][0].tolist() == [0.2, 0.1]
    np.testing.assert_allclose(a[:, 1], a[:, 0] / 2, rtol=0, atol=1e-12)
    assert np.abs(a[:, 0]).max() == pytest.approx(1.4, rel=1e-6)
    assert data.joint_states['positions'][-1].tolist() == pytest.approx([0.2, 0.1], abs=1e-9)
    # analyze --png draws both joints' base accelerations and both tips.
    ax_base, ax_tip = move_figure(data, row).axes
    bases = {ln.get_label(): ln.get_ydata() for ln in ax_base.get_lines()}
    assert np.abs(bases['x']).max() == pytest.approx(1.4, rel=1e-6)
    assert np.abs(bases['y']).max() == pytest.approx(0.7, rel=1e-6)
    tips = [ln.get_label() for ln in ax_tip.get_lines()]
    assert 'x tip (relative)' in tips and 'y tip (relative)' in tips
