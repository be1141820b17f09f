"""Smoke runs of the benchmark scripts (a few cases, seconds), so they cannot rot."""

import math
from pathlib import Path
import shutil
import subprocess
import sys

from ascurve_ros.core.profile import plan_move
import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / 'benchmarks'
sys.path.insert(0, str(BENCH))

import bench_util  # noqa: E402, I100
import cpu_load  # noqa: E402
import planning_cost  # noqa: E402
import robust_reference  # noqa: E402
import robust_tuning  # noqa: E402
import settling  # noqa: E402
import streaming  # noqa: E402


def test_ruckig_adapter_is_exact_and_takes_the_known_time():
    move = bench_util.RuckigMove(0.0, 0.27, 0.14, 1.4, 28.0)
    np.testing.assert_allclose(move.trajectory.duration, 2.0786, atol=5e-5)
    m = move.motion()
    np.testing.assert_allclose(m.duration, move.trajectory.duration, rtol=1e-12)
    t = np.linspace(0.0, m.duration, 4001)
    want = np.array([move.trajectory.at_time(x) for x in t]).reshape(t.size, 3)
    got = np.stack(m.sample(t)[:3], axis=1)
    np.testing.assert_allclose(got, want, atol=1e-12)
    # With these limits Ruckig's time-optimal profile is the symmetric S-curve (beta 0.5).
    s = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    np.testing.assert_allclose(m.sample(t)[0], s.sample(t)[0], atol=1e-12)
    assert m.peak_jerk == pytest.approx(28.0)


def test_robust_tuning_figure_from_measured_rows(tmp_path):
    # Three stored reference plants, tuned here, drawn (the full run tunes all of them).
    rows = robust_tuning.reference_rows()[:3]
    res = robust_tuning.against_reference(rows, repeats=2)
    assert res['ratios'].shape == (3,) and np.all(res['ratios'] < robust_tuning.RATIO_TARGET)
    path = robust_tuning.plot(res, tmp_path / 'robust.png')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 20000


def test_the_tuner_the_issue_timed_is_timed_again_beside_this_one(monkeypatch):
    # The old tuner comes out of git (commit THEN_COMMIT); a copy without that history skips.
    root = Path(__file__).resolve().parents[1]
    if shutil.which('git') is None or subprocess.run(
            ['git', '-C', str(root), 'cat-file', '-e', robust_tuning.THEN_COMMIT + '^{commit}'],
            capture_output=True).returncode != 0:
        pytest.skip('commit %s is not in this copy' % robust_tuning.THEN_COMMIT)
    res = robust_tuning.then_and_now(robust_reference.ISSUE_PLANTS[:1], repeats=1)
    (row,) = res['rows']
    # The issue's figure for the old tuner on the paper's plant, 2.09950 s: it is that tuner.
    assert row['then_worst_s'] == pytest.approx(2.09950, abs=5e-6)
    assert row['now_worst_s'] < row['then_worst_s']
    assert len(row['then_ms']) == len(row['now_ms']) == 1
    text = ' '.join(robust_tuning.then_and_now_lines({'then_and_now': res}))
    assert 'commit %s' % robust_tuning.THEN_COMMIT[:7] in text and '15.87 Hz' in text
    # A commit that is not there: the section says so instead of failing the benchmark.
    monkeypatch.setattr(robust_tuning, 'THEN_COMMIT', '0' * 40)
    res = robust_tuning.then_and_now(robust_reference.ISSUE_PLANTS[:1], repeats=1)
    assert 'rows' not in res and 'is not at hand' in res['skipped'], res
    text = ' '.join(robust_tuning.then_and_now_lines({'then_and_now': res}))
    assert text.startswith('The tuner of the issue was not timed in this run')


def test_fragility_judges_a_held_out_miss_on_changed_models():
    # Plant 26 of seed 31: both searches stop 0.14 % above the reference; with the tolerance
    # 1 % lower or the damping 5 % lower the reference's shape loses its margin over both
    # (measured 0.9992 and 0.9990), with 1 % higher or 5 % more damping it keeps it (1.0012,
    # 1.0016). Plant 25 beside it is no miss.
    rows = robust_tuning.reference_rows(seed=31)
    plant = robust_reference.Plant.from_dict(rows[26]['plant'])
    ref = rows[26]['reference']
    assert robust_tuning.perturbed_worst(plant, ref['beta'], ref['gamma']) == pytest.approx(
        ref['worst_settled_at_s'], rel=1e-9)
    # As in the benchmark, a held-out set leaves out the paper's plant (index 0).
    # Plants are numbered as in the stored file when the rows start at 1.
    res = robust_tuning.against_reference(rows[1:27], repeats=1)
    got = robust_tuning.fragility([dict(res, seed=31, role='held out', rows=rows[1:27])])
    assert 25 not in [r['plant'] for r in got]
    got = [r for r in got if r['plant'] == 26]
    assert [(r['search'], r['plant']) for r in got] == [('fast', 26), ('thorough', 26)]
    for r in got:
        assert r['ratio'] > 1.001
        assert len(r['changed']) == len(robust_tuning.PERTURBED)
        assert min(r['changed']) <= robust_tuning.RATIO_TARGET, r
        assert max(r['changed']) > robust_tuning.RATIO_TARGET, r
    text = ' '.join(robust_tuning.fragility_lines({'fragility': got}))
    assert 'Of these 2 misses, 0 are within 0.1 %' in text
    assert '2 are within 0.1 % under at least one' in text


@pytest.fixture(scope='module')
def settling_result():
    return settling.run(span=0.1, step=0.05, quiet=True)


def test_settling_table_structure_and_sanity(settling_result):
    res = settling_result
    names = [r['name'] for r in res['rows']]
    assert names == [p.name for p in settling.PROFILES if p.available()]
    assert len(names) >= 11
    errors = np.asarray(res['errors'])
    np.testing.assert_allclose(errors, [-0.1, -0.05, 0.0, 0.05, 0.1], atol=1e-12)
    rows = {r['name']: r for r in res['rows']}
    for r in res['rows']:
        values = np.asarray(r['settled_at_s'])
        assert values.shape == errors.shape and np.all(np.isfinite(values))
        # A move is settled no earlier than the stage arrives, and no move beats rigid limits.
        assert np.all(values >= r['motion_time_s'] - 1e-12)
        assert r['motion_time_s'] >= res['rigid_limit_s'] - 1e-9
        # The worst case is the grid's maximum refined between grid points, inside the band.
        assert r['worst_s'] >= max(values) and r['worst_ratio'] >= 1.0 - 1e-9
        assert abs(r['worst_error']) <= res['band'] + 1e-12
        assert settling.settled_at(settling.PROFILES[names.index(r['name'])].build(
            bench_util.PAPER), 15.87 * (1 + r['worst_error']), bench_util.PAPER) == r['worst_s']
        assert r['at']['+0'] == values[2]
    np.testing.assert_allclose(rows['trapezoid']['motion_time_s'], res['rigid_limit_s'])
    np.testing.assert_allclose(rows['Ruckig (jerk 28)']['motion_time_s'], 2.0786, atol=5e-5)
    # The paper's claim: the crater settles much sooner than the S-curve at the nominal fn.
    assert rows['crater (paper)']['at']['+0'] < 0.8 * rows['S-curve (0.5, 1)']['at']['+0']
    # A shaper helps its base profile over the band; ZVD is more robust than ZV.
    for base in ('trapezoid', 'Ruckig'):
        assert rows['ZVD * ' + base]['worst_s'] < rows[
            base if base == 'trapezoid' else 'Ruckig (jerk 28)']['worst_s']
        assert rows['ZVD * ' + base]['worst_s'] <= rows['ZV * ' + base]['worst_s']
    assert math.isinf(rows['trapezoid']['peak_jerk'])
    np.testing.assert_allclose(rows['crater (paper)']['peak_jerk'], 28.0, rtol=1e-9)
    table = settling.table(res)
    assert table.count('\n') == len(names) + 1 and 'crater (paper)' in table


def test_settling_plot_is_written(settling_result, tmp_path):
    path = settling.plot(settling_result, tmp_path / 'img' / 's.png')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10000


def test_planning_cost_smoke():
    res = planning_cost.run(goals=100, quiet=True, robust_plants=3)
    names = [r['name'] for r in res['rows']]
    assert names[:5] == ["ascurve tune('crater') + plan_move", 'Ruckig calculate()',
                         'ascurve MoveProfile.sample(t), scalar',
                         'Ruckig Trajectory.at_time(t), scalar',
                         'ascurve MoveProfile.sample(grid), vectorised']
    assert len(names) == 5 + 4 * (bench_util.robust_tuner() is not None)
    assert sum('thorough search' in n for n in names) == (bench_util.robust_tuner() is not None)
    for r in res['rows']:
        assert r['n'] >= (3 if 'random plants' in r['name'] else 5)
        assert 0 < r['p50'] <= r['p99'] <= r['max'] < 1e6  # below a second per call
    assert res['ratios']['plan'] > 0 and res['ratios']['sample'] > 0
    np.testing.assert_allclose(res['ruckig_duration_s'], 2.0786, atol=5e-5)
    assert res['samples_per_move'] == math.ceil(res['profile_duration_s'] * 333.0) + 1
    assert 'Ruckig calculate()' in planning_cost.table(res)


def test_run_all_regenerates_the_document(tmp_path):
    out = tmp_path / 'BENCHMARKS.md'
    proc = subprocess.run([sys.executable, str(BENCH / 'run_all.py'), '--smoke',
                           '--skip-streaming', '--quiet', '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    for needle in ('## Machine', '- cpu: ', '- numpy: ', '## 1. Settling', '| crater (paper) |',
                   '## 2. Planning cost', '| Ruckig calculate() |', '## 3. Streaming',
                   'benchmarks/settling.py', 'benchmarks/planning_cost.py',
                   '--skip-streaming was given', '| ZVD | ', 'width, undamped',
                   '## 4. CPU per node', '## 6. XY stage', '| dual, both beams ',
                   'Through the nodes: not measured in this run (--skip-streaming was given)'):
        assert needle in text, needle
    assert (tmp_path / 'img' / 'settling_vs_fn_error_smoke.png').exists()


def test_only_settling_regenerates_section_1_and_keeps_the_others(tmp_path):
    out = tmp_path / 'BENCHMARKS.md'
    out.write_text("# B\n\n## 1. Settling on the paper's plant\n\nold 1\n\n## 2. Two\n\nkept 2\n")
    proc = subprocess.run([sys.executable, str(BENCH / 'run_all.py'), '--smoke', '--quiet',
                           '--only', 'settling', '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert 'old 1' not in text and text.endswith('## 2. Two\n\nkept 2\n'), text
    for needle in ('Measured ', '`run_all.py --only settling`', '| crater (paper) |',
                   '| ZVD | ', "- The robust tuning's cost per goal: sections 2 and 5.",
                   '](img/settling_vs_fn_error_smoke.png)'):
        assert needle in text, needle
    assert (tmp_path / 'img' / 'settling_vs_fn_error_smoke.png').exists()


def test_streaming_summary_counts_gaps_and_copies():
    rate = 333.0
    stamps = np.round(np.array([0, 1, 2, 2, 4, 5]) * 1e9 / rate).astype(np.int64) + 10**12
    source = stamps + np.array([0, 1, 2, 3, 9, 9]) * 10**5
    received = source + 2 * 10**5
    tips = stamps[[0, 1, 4, 4]]
    res = streaming.summarise(np.stack([stamps, source, received], axis=1), tips, 1, rate)
    assert (res['expected'], res['received'], res['missing'], res['messages']) == (6, 5, 1, 6)
    assert res['copies'] == 1.0
    assert (res['tip_received'], res['tip_missing']) == (3, 2)
    delays_ms = [0.2, 0.3, 0.4, 0.5, 1.1, 1.1]
    np.testing.assert_allclose(res['delay_ms']['p50'], np.median(delays_ms))
    np.testing.assert_allclose(res['period_ms']['max'], 2 * 1000 / rate + 0.6)


@pytest.mark.ros
def test_streaming_smoke_through_dds():
    try:
        res = streaming.run(seconds=2.5, quiet=True, conditions=('idle',))
    except streaming.StreamingUnavailable as exc:
        pytest.skip('nodes not available: %s' % exc)
    (row,) = res['rows']
    assert row['goals'] >= 1
    assert row['received'] >= 600 and row['missing'] == 0
    assert row['received'] == row['expected']
    # Default window mode: a message every 30 ms, each sample in about three of them, there
    # ahead of its time.
    assert 25.0 < row['period_ms']['p50'] < 35.0
    assert 2.5 <= row['copies'] <= 4.0 and row['first_copy_ms']['p50'] < 0
    assert 0 <= row['delay_ms']['p50'] < row['delay_ms']['max'] < 1000
    # The simulated servo answers every setpoint with a tip sample of the same stamp.
    assert row['tip_received'] == row['received'] and row['tip_missing'] == 0


def test_cpu_seconds_and_wakeups_read_this_process():
    import os
    import time
    pid = os.getpid()
    before, woken = cpu_load.cpu_seconds(pid), cpu_load.wakeups(pid)
    end = time.process_time() + 0.2
    while time.process_time() < end:
        pass
    time.sleep(0.01)
    assert 0.1 < cpu_load.cpu_seconds(pid) - before < 5.0
    assert cpu_load.wakeups(pid) > woken  # the sleep was a voluntary switch


def test_cpu_profile_categories_take_the_innermost_known_frame():
    wait = ('rclpy/executors.py', 697)
    spin = 'spin (rclpy/executors.py:300)'
    stack = [spin, 'Executor._wait_for_ready_callbacks (/v/rclpy/executors.py:697)']
    assert cpu_load._category(stack, wait) == 'rcl_wait'
    stack = [spin, 'ServoSim._on_setpoint (/x/ascurve_ros/nodes/servo_sim.py:10)',
             'BeamPlant.step (/x/ascurve_ros/core/plant.py:211)']
    assert cpu_load._category(stack, wait) == 'plant step'
    stack = [spin, 'ServoSim._publish (/x/ascurve_ros/nodes/servo_sim.py:20)',
             'Publisher.publish (/v/rclpy/publisher.py:70)']
    assert cpu_load._category(stack, wait) == 'publish'
    stack = [spin, 'Executor._take_subscription (/v/rclpy/executors.py:396)']
    assert cpu_load._category(stack, wait) == 'take message'
    stack = [spin, 'ServoSim._publish (/x/ascurve_ros/nodes/servo_sim.py:20)',
             'Imu.__init__ (/v/sensor_msgs/msg/_imu.py:130)']
    assert cpu_load._category(stack, wait) == 'node callback'
    assert cpu_load._category([spin], wait) == 'executor (wait set, dispatch)'
    assert cpu_load._category(['_worker (concurrent/futures/thread.py:81)'], wait) == 'other'
    assert cpu_load._wait_line()[0] == 'rclpy/executors.py'


def test_only_replaces_the_named_sections_and_keeps_the_others():
    from run_all import replace_sections
    doc = '# B\n\n## 1. One\n\nkept 1\n\n## 3. Three\n\nold 3\n\n## 5. Five\n\nkept 5\n'
    new = replace_sections(doc, {3: ['## 3. Three', '', 'new 3', ''],
                                 4: ['## 4. Four', '', 'new 4', '']})
    assert new == ('# B\n\n## 1. One\n\nkept 1\n\n## 3. Three\n\nnew 3\n\n## 4. Four\n\n'
                   'new 4\n\n## 5. Five\n\nkept 5')
    assert replace_sections('# B\n\n## 1. One\n', {4: ['## 4. Four', '']}) == \
        '# B\n\n## 1. One\n\n## 4. Four\n'
