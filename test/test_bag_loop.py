"""
The real nodes recorded by ``bag_recorder``, then analysed: the bag agrees with the monitor.

One run of the paper's setup: the crater move 0 -> 0.27 m, then the S-curve back, with
``bag_recorder`` recording the loop's default topics.  Checked on the bag alone:

- the setpoint stream in the bag has no gap or repeat (consecutive stamps one period apart),
  and ``tip_accel`` has one sample per setpoint over the same span: nothing was lost;
- the recorded ``vibration_report`` messages equal what a live subscriber received;
- ``analyze`` recomputes each move from raw ``tip_accel`` + ``move_plan`` and agrees with the
  monitor's report within ``AGREE``: the settling instants within 1 us (the same samples and the
  same measurement; the monitor stops observing earlier, after its settle hold, which cannot
  move a settling instant once the tip stays inside), the residual peak to 1e-9 relative, the
  ring frequency within 0.05 Hz (fitted over a longer stretch of ring here);
- without ``move_plan``, the moves found from the setpoint stream start and end within one
  sample of the plans.
"""

from pathlib import Path
import signal

from ascurve_ros.bag import analyze, find_moves, load_loop
from ascurve_ros.cli.demo import monitor_hears_tips
from ascurve_ros.launching.processes import start_recorder
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from std_msgs.msg import Float64

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper_setup.yaml'
NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
TOPICS = ('/setpoint', '/tip_accel', '/joint_states', '/move_plan', '/vibration_report',
          '/diagnostics')
DT_NS = 1e9 / 333.0
#: Largest |bag analysis - monitor report| accepted per metric.
AGREE = {'settling_time_s': 1e-6, 'settled_at_s': 1e-6, 'fn_estimate_hz': 0.05}


@pytest.mark.ros
def test_recorded_run_agrees_with_monitor(launch, probe, ros_domain, tmp_path):
    nodes = [launch(n, params_file=CONFIG) for n in NODES]
    bag = tmp_path / 'run'
    rec = start_recorder(bag, 'mcap', env=ros_domain.env, log_path=tmp_path / 'recorder.log')
    try:
        plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
        # A fresh monitor: history brings a report sent before its writer matched us.
        reports = probe.subscribe(DiagnosticStatus, 'vibration_report', history=True)
        diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
        goal = probe.publisher(Float64, 'move_goal')
        probe.wait_for_subscribers(goal, timeout=20)
        g = probe.node
        probe.wait_until(lambda: g.count_subscribers('tip_accel') >= 1
                         and g.count_subscribers('tip_accel_batch') >= 1
                         and g.count_subscribers('move_plan') >= 3, 20,
                         'the monitor and the recorder to match their topics')
        assert rec.wait_subscribed(TOPICS, timeout=20), rec.lines
        # A subscription seen in the graph is not yet matched by the publisher: wait until the
        # recorder has written samples of both streams, so the first move is recorded whole.
        for topic in ('/setpoint', '/tip_accel'):
            assert rec.wait_for_count(topic, 1, timeout=20), rec.lines[-3:]
        # The monitor's own tip subscription may be matched later than the recorder's.
        probe.wait_until(lambda: monitor_hears_tips(diagnostics.messages), 30,
                         'the monitor to receive tip samples')
        for move_id, target in ((1, 0.27), (2, 0.0)):
            if move_id == 2:
                res = probe.set_parameters('profile_server', {'profile': 'scurve', 'beta': 0.5})
                assert all(r.successful for r in res), [r.reason for r in res]
            goal.publish(Float64(data=target))
            plans.wait_for(lambda m, i=move_id: values_of(m).get('move_id') == str(i), 10)
            reports.wait_for(lambda m, i=move_id: values_of(m).get('move_id') == str(i), 15)
        # The recorder is a separate subscriber: wait until it has written the last report.
        assert rec.wait_for_count('/vibration_report', 2, timeout=10), rec.lines[-3:]
    finally:
        code = rec.stop(signal.SIGINT, timeout=15)
    assert code == 0, (tmp_path / 'recorder.log').read_text()
    for n in nodes:
        assert n.running(), n.describe()

    data = load_loop(bag)
    assert data.raw.complete and not data.warnings, data.warnings
    assert set(TOPICS) <= set(data.raw.types)
    sp, tip = data.setpoint, data.tip_accel
    steps = np.rint(np.diff(sp.stamp_ns) / DT_NS).astype(int)
    assert len(sp) > 1500 and np.all(steps == 1), np.flatnonzero(steps != 1)[:10]
    # The servo answers every setpoint with a tip sample.  The two subscriptions of the
    # recorder match a fraction of a second apart, so compare over the span both cover.
    lo, hi = max(sp.stamp_ns[0], tip.stamp_ns[0]), min(sp.stamp_ns[-1], tip.stamp_ns[-1])
    assert (hi - lo) / 1e9 > 5.0
    sp_in = sp.stamp_ns[(sp.stamp_ns >= lo) & (sp.stamp_ns <= hi)]
    tip_in = tip.stamp_ns[(tip.stamp_ns >= lo) & (tip.stamp_ns <= hi)]
    np.testing.assert_array_equal(tip_in, sp_in)
    live = [(ord(r.level) if isinstance(r.level, bytes) else r.level, r.message, values_of(r))
            for r in reports.snapshot()]
    bagged = [(r['level'], r['message'], {k: str(v) for k, v in r['values'].items()})
              for r in data.vibration_report]
    assert len(bagged) == 2
    assert [b[:2] for b in bagged] == [x[:2] for x in live]
    for (_, _, mine), (_, _, theirs) in zip(bagged, live):
        assert mine.keys() == theirs.keys()
        for key in mine:  # numbers went through float(): equal as numbers
            try:
                a, b = float(mine[key]), float(theirs[key])
            except ValueError:
                assert mine[key] == theirs[key], key
            else:
                assert a == b or (np.isnan(a) and np.isnan(b)), key

    rows = analyze(data)
    assert [r['move_id'] for r in rows] == [1, 2]
    for row in rows:
        assert row['status'] == 'ok' and row['monitor'], row
        mon = row['monitor']
        for key, tol in AGREE.items():
            assert abs(row[key] - float(mon[key])) <= tol, (key, row[key], mon[key])
        assert row['residual_peak'] == pytest.approx(float(mon['residual_peak']), rel=1e-9)
    assert rows[1]['settling_time_s'] > rows[0]['settling_time_s']  # S-curve rings longer

    data.move_plan = []
    found = find_moves(data)
    plan_rows = {r['move_id']: r for r in rows}
    assert len(found) == 2
    for move, mid in zip(found, (1, 2)):
        assert abs(move['start_ns'] - plan_rows[mid]['start_ns']) <= DT_NS + 1
        assert abs(move['end_ns'] - plan_rows[mid]['end_ns']) <= DT_NS + 1
