"""
``ascurve analyze`` on bags written directly through ``rosbags`` (not by our recorder).

The bags hold a synthetic run of the loop: two planned moves streamed at 3 ms, the tip
acceleration of the damped beam sampled exactly (``core.beam.tip_response``, superposed over
the moves), the plans on ``move_plan`` and monitor-style reports on ``vibration_report``.  The
recomputed settling instants are checked against the exact continuous ones
(``core.beam.settling``), which nothing in the analysis uses.
"""

import argparse
import csv
import io
import json
from pathlib import Path
import re
import shutil

from ascurve_ros.bag import analyze, BagError, find_moves, load_loop, read_bag
from ascurve_ros.cli.analyze import add_arguments as add_analyze_arguments
from ascurve_ros.cli.analyze import run as run_analyze
from ascurve_ros.core.beam import Beam, settling, tip_response
from ascurve_ros.core.profile import plan_move
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

DT_NS = 3_000_000
T0_NS = 1_700_000_000 * 1_000_000_000
VMAX, AMAX, FN, ZETA, TOL = 0.14, 1.4, 15.87, 0.015, 0.1
# (start, target, beta, gamma): the S-curve and the crater AS-curve of the paper.
MOVES = [(0.0, 0.27, 0.5, 1.0), (0.27, 0.0, 0.5, 1.26)]
LEAD_S, GAP_S = 0.3, 3.5
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def _time(ns):
    return T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns):
    return T['std_msgs/msg/Header'](stamp=_time(ns), frame_id='base')


def _status(level, name, message, values):
    kv = T['diagnostic_msgs/msg/KeyValue']
    return T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name=name, message=message, hardware_id='sim',
        values=[kv(key=k, value=str(v)) for k, v in values.items()])


def synthetic_run(gap_s=GAP_S):
    """Plan the moves on a 3 ms grid, ``gap_s`` apart; return (beam, profiles, starts, n)."""
    beam = Beam(FN, ZETA)
    profiles, starts = [], []
    t = LEAD_S
    for start, target, beta, gamma in MOVES:
        prof = plan_move(start, target, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        k0 = int(round(t / 3e-3))
        profiles.append(prof)
        starts.append(k0)
        t = k0 * 3e-3 + prof.duration + gap_s
    n = int(round((t - gap_s + GAP_S) / 3e-3))  # GAP_S of samples after the last move
    return beam, profiles, starts, n


def write_loop_bag(path, storage='mcap', plans=True, reports=True, version=8, missing=(),
                   gap_s=GAP_S):
    """
    Write the synthetic run as a rosbag2 bag; return the exact settling of each move.

    ``missing``: ``(from_s, to_s)`` spans of the run (from its first sample) whose setpoint and
    tip samples the bag does not hold, as when the recording starts late or loses samples.
    """
    beam, profiles, starts, n = synthetic_run(gap_s)
    k = np.arange(n)
    t = k * 3e-3
    pos = np.full(n, MOVES[0][0])
    vel = np.zeros(n)
    acc = np.zeros(n)
    tip = np.zeros(n)
    for prof, k0 in zip(profiles, starts):
        s = t - k0 * 3e-3
        live = s >= 0
        p, v, a, _ = prof.sample(s[live])
        pos[live], vel[live], acc[live] = p, v, a
        tip += tip_response(prof, beam, np.maximum(s, 0.0))[1] * live
    exact = [settling(prof, beam, TOL) for prof in profiles]
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=version, storage_plugin=plugin) as w:
        c_sp = w.add_connection('/setpoint', 'trajectory_msgs/msg/JointTrajectory',
                                typestore=STORE)
        c_tip = w.add_connection('/tip_accel', 'sensor_msgs/msg/Imu', typestore=STORE)
        c_plan = w.add_connection('/move_plan', 'diagnostic_msgs/msg/DiagnosticStatus',
                                  typestore=STORE) if plans else None
        c_rep = w.add_connection('/vibration_report', 'diagnostic_msgs/msg/DiagnosticStatus',
                                 typestore=STORE) if reports else None
        vec = T['geometry_msgs/msg/Vector3']
        quat = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
        point = T['trajectory_msgs/msg/JointTrajectoryPoint']
        dur = T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0)
        events = []
        for i, (prof, k0) in enumerate(zip(profiles, starts), start=1):
            start_ns = T0_NS + k0 * DT_NS
            end_ns = start_ns + int(round(prof.duration * 1e9))
            if plans:
                events.append((start_ns - DT_NS, c_plan, _status(0, 'profile_server', 'accepted', {
                    'move_id': i, 'start_position': prof.start, 'target_position': prof.target,
                    'profile': 'ascurve', 'tuning': 'manual', 'beta': prof.beta,
                    'gamma': prof.gamma, 'vmax': VMAX, 'amax': AMAX,
                    'natural_frequency_hz': FN, 'damping_ratio': ZETA,
                    'duration_s': prof.duration, 'start_stamp_ns': start_ns,
                    'end_stamp_ns': end_ns})))
            if reports:
                ex = exact[i - 1]
                events.append((end_ns + int(2.5e9), c_rep, _status(0, 'vibration_monitor', 'ok', {
                    'move_id': i, 'settling_time_s': ex.settling_time_s,
                    'settled_at_s': ex.settled_at_s,
                    'fn_estimate_hz': FN, 'tolerance': TOL})))
        for j in range(n):
            stamp = T0_NS + j * DT_NS
            sp = T['trajectory_msgs/msg/JointTrajectory'](
                header=_header(stamp), joint_names=['stage'],
                points=[point(positions=np.array([pos[j]]), velocities=np.array([vel[j]]),
                              accelerations=np.array([acc[j]]), effort=np.array([]),
                              time_from_start=dur)])
            imu = T['sensor_msgs/msg/Imu'](
                header=_header(stamp), orientation=quat, orientation_covariance=np.zeros(9),
                angular_velocity=vec(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vec(x=float(tip[j]), y=0.0, z=0.0),
                linear_acceleration_covariance=np.zeros(9))
            if any(a <= j * 3e-3 < b for a, b in missing):
                continue
            # Receive times a little after the sample time, as a recorder would see them.
            events.append((stamp + 400_000, c_sp, sp))
            events.append((stamp + 700_000, c_tip, imu))
        events.sort(key=lambda e: e[0])
        for stamp, conn, msg in events:
            w.write(conn, stamp, STORE.serialize_cdr(msg, conn.msgtype))
    return exact, profiles


def analyze_cli(*argv):
    """Run ``ascurve analyze`` in-process; return (exit code, stdout, stderr)."""
    parser = argparse.ArgumentParser()
    add_analyze_arguments(parser)
    out, err = io.StringIO(), io.StringIO()
    code = run_analyze(parser.parse_args([str(a) for a in argv]), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """One bag of each storage plus variants (version 9; no plans), written once."""
    root = tmp_path_factory.mktemp('bags')
    exact, profiles = write_loop_bag(root / 'mcap', 'mcap')
    write_loop_bag(root / 'sqlite3', 'sqlite3', version=9)
    write_loop_bag(root / 'noplan', 'mcap', plans=False, reports=False)
    return root, exact, profiles


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_settling_recomputed_from_samples_matches_exact(bags, storage):
    root, exact, profiles = bags
    data = load_loop(root / storage)
    assert data.raw.storage == storage and data.raw.complete and not data.warnings
    rows = analyze(data)
    assert [r['move_id'] for r in rows] == [1, 2]
    for row, ex, prof in zip(rows, exact, profiles):
        assert row['status'] == 'ok' and row['settled']
        assert row['tolerance'] == TOL
        np.testing.assert_allclose(row['move_time_s'], prof.duration, atol=1e-9)
        # Sampled at 3 ms, interpolated to the band edge: within 1 ms of the exact instant.
        np.testing.assert_allclose(row['settling_time_s'], ex.settling_time_s, atol=1e-3)
        np.testing.assert_allclose(row['settled_at_s'], ex.settled_at_s, atol=1e-3)
        np.testing.assert_allclose(row['fn_estimate_hz'], FN * np.sqrt(1 - ZETA ** 2),
                                   rtol=0.01)
        np.testing.assert_allclose(row['residual_a_star'], row['residual_peak'] / AMAX)
        assert row['monitor']['settling_time_s'] == pytest.approx(ex.settling_time_s)
    # The crater AS-curve settles faster than the S-curve (the paper's claim, in simulation).
    assert rows[1]['settling_time_s'] < rows[0]['settling_time_s']


def test_moves_found_from_setpoints_without_plans(bags):
    root, exact, profiles = bags
    data = load_loop(root / 'noplan')
    assert data.move_plan == [] and data.vibration_report == []
    moves = find_moves(data)
    assert [m['source'] for m in moves] == ['setpoint', 'setpoint']
    planned = analyze(load_loop(root / 'mcap'))
    rows = analyze(data, tolerance=TOL)
    for row, ref, prof in zip(rows, planned, profiles):
        assert row['status'] == 'ok' and row['monitor'] == {}
        # Start and end are known to one sample period from the stream alone.
        assert abs(row['start_ns'] - ref['start_ns']) <= DT_NS
        assert abs(row['end_ns'] - ref['end_ns']) <= DT_NS
        assert row['target_position'] == pytest.approx(prof.target, abs=1e-12)
        np.testing.assert_allclose(row['settled_at_s'] + row['start_ns'] / 1e9,
                                   ref['settled_at_s'] + ref['start_ns'] / 1e9, atol=1e-6)


def test_cli_table_json_csv_png(bags, tmp_path):
    root, exact, _ = bags
    code, out, err = analyze_cli(root / 'mcap')
    assert code == 0, err
    assert '/tip_accel' in out and 'sensor_msgs/msg/Imu' in out
    lines = out.splitlines()
    header = next(i for i, ln in enumerate(lines) if ln.split()[:2] == ['move', 'profile'])
    assert len(lines[header + 1].split()) == len(lines[header].split())
    assert 'largest |bag - monitor| difference' in out

    code, out, err = analyze_cli(root / 'sqlite3', '--json', '--csv', tmp_path / 'm.csv',
                                 '--png', tmp_path / 'png')
    assert code == 0, err
    doc = json.loads(out)
    assert doc['storage'] == 'sqlite3' and doc['complete'] is True
    assert doc['topics']['/setpoint']['count'] == doc['topics']['/tip_accel']['count'] > 3000
    assert [m['move_id'] for m in doc['moves']] == [1, 2]
    assert doc['max_difference']['settling_time_s'] < 1e-3
    with open(tmp_path / 'm.csv') as f:
        table = list(csv.DictReader(f))
    assert [float(r['settling_time_s']) for r in table] == pytest.approx(
        [m['settling_time_s'] for m in doc['moves']])
    assert float(table[0]['monitor_settling_time_s']) == pytest.approx(exact[0].settling_time_s)
    pngs = sorted(p.name for p in (tmp_path / 'png').iterdir())
    assert pngs == ['move_1.png', 'move_2.png']
    assert (tmp_path / 'png' / 'move_1.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def strict_json(text):
    """Parse JSON as a strict parser does: NaN and Infinity are not JSON."""
    def refuse(name):
        raise ValueError('not JSON: %s' % name)
    return json.loads(text, parse_constant=refuse)


def test_a_frequency_no_fit_gives_is_null_in_json_and_a_dash_in_the_table(bags):
    # 5 ms after each move's end hold under a tenth of a period at 15.87 Hz: no fit.
    root, _, _ = bags
    code, out, err = analyze_cli(root / 'mcap', '--json', '--window', 0.005)
    assert code == 0, err
    moves = strict_json(out)['moves']
    assert [m['fn_estimate_hz'] for m in moves] == [None, None]
    code, out, err = analyze_cli(root / 'mcap', '--window', 0.005)
    assert code == 0, err
    lines = out.splitlines()
    header = next(i for i, ln in enumerate(lines) if ln.split()[:2] == ['move', 'profile'])
    column = lines[header].split().index('fn_hz')
    assert [lines[header + k].split()[column] for k in (1, 2)] == ['-', '-']
    assert 'nan' not in out


def test_moves_the_bag_does_not_cover_are_incomplete(tmp_path):
    _, profiles, starts, _ = synthetic_run()
    end_2 = starts[1] * 3e-3 + profiles[1].duration
    # The recording starts 1 s after the second move ends; the plans and reports (transient
    # local) are still in it, as the recorder gets them from the history.
    write_loop_bag(tmp_path / 'late', missing=[(0.0, end_2 + 1.0)])
    rows = analyze(load_loop(tmp_path / 'late'))
    assert [r['status'] for r in rows] == ['incomplete', 'incomplete']
    assert rows[0]['reason'] == 'no tip samples during the move'
    # The first sample held is the first of the 3 ms grid at or after the recording's start.
    late = re.fullmatch(r'first tip sample (\S+) s after the move start', rows[1]['reason'])
    assert late and 0 <= float(late[1]) - (end_2 + 1.0 - starts[1] * 3e-3) < 3.5e-3
    assert 'settled_at_s' not in rows[1]
    code, out, err = analyze_cli(tmp_path / 'late')
    assert code == 0, err
    assert 'move 2 incomplete: %s' % rows[1]['reason'] in out
    # The monitor's reports are not compared with measurements the bag cannot make.
    assert 'largest |bag - monitor| difference' not in out

    # 0.2 s of samples lost during the first move: incomplete at the monitor's 0.05 s limit,
    # measured with --max-gap 0.3 (the tip rings on through the gap).
    t1 = starts[0] * 3e-3 + 0.5
    write_loop_bag(tmp_path / 'gap', missing=[(t1, t1 + 0.2)])
    rows = analyze(load_loop(tmp_path / 'gap'))
    assert [r['status'] for r in rows] == ['incomplete', 'ok']
    assert rows[0]['reason'].startswith('gap of 0.20')
    code, out, err = analyze_cli(tmp_path / 'gap', '--max-gap', '0.3', '--json')
    assert code == 0, err
    assert [m['status'] for m in json.loads(out)['moves']] == ['ok', 'ok']
    code, out, err = analyze_cli(tmp_path / 'gap', '--max-gap', 'inf', '--json')
    assert code == 0, err
    assert [m['status'] for m in json.loads(out)['moves']] == ['ok', 'ok']
    code, _, err = analyze_cli(tmp_path / 'gap', '--csv', tmp_path / 'gap.csv')
    assert code == 0, err
    with open(tmp_path / 'gap.csv') as f:
        table = list(csv.DictReader(f))
    assert [r['reason'] for r in table] == [rows[0]['reason'], '']

    # A gap later than the monitor's observation window after the end, the stage idle: the
    # monitor never looks there, and neither does the coverage check.
    ends = [k0 * 3e-3 + prof.duration for prof, k0 in zip(profiles, starts)]
    write_loop_bag(tmp_path / 'idle_gap', missing=[(e + 3.2, e + 3.3) for e in ends])
    assert [r['status'] for r in analyze(load_loop(tmp_path / 'idle_gap'))] == ['ok', 'ok']


def test_a_move_followed_at_once_by_the_next_says_why_it_is_not_settled(tmp_path):
    # Queued goals: the next move starts a sample after the last one's end, so the first is
    # seen only until then (as by the monitor) and the reason says so; the window's end does
    # not name the next move.
    write_loop_bag(tmp_path / 'queued', gap_s=3e-3)
    rows = analyze(load_loop(tmp_path / 'queued'))
    assert [r['status'] for r in rows] == ['incomplete', 'ok'], rows
    cut = re.fullmatch(r'not settled within the samples observed \((\S+) s after its end, when '
                       r'the next move began\)', rows[0]['reason'])
    assert cut and 0.0 <= float(cut[1]) <= 3e-3, rows[0]['reason']
    write_loop_bag(tmp_path / 'apart')
    rows = analyze(load_loop(tmp_path / 'apart'), window_s=0.01)
    assert rows[0]['reason'] == ('not settled within the samples observed (%.3f s after its '
                                 'end)' % rows[0]['observed_s']), rows[0]


def test_single_storage_file_is_read(bags):
    root, _, _ = bags
    raw = read_bag(root / 'mcap' / 'mcap.mcap')
    ref = read_bag(root / 'mcap')
    assert raw.complete and raw.counts() == ref.counts()
    assert raw.messages['/tip_accel'] == ref.messages['/tip_accel']


def one_line_error(path, match):
    code, out, err = analyze_cli(path)
    assert code == 2
    assert out == ''
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith('ascurve analyze: error: ') and match in err, err
    return err


def test_not_a_bag(tmp_path):
    one_line_error(tmp_path / 'missing', 'no such file or directory')
    (tmp_path / 'empty_dir').mkdir()
    one_line_error(tmp_path / 'empty_dir', 'empty directory')
    (tmp_path / 'empty.mcap').write_bytes(b'')
    one_line_error(tmp_path / 'empty.mcap', 'is empty')
    (tmp_path / 'notes.txt').write_text('not a bag\n')
    one_line_error(tmp_path / 'notes.txt', 'not a rosbag2 storage file')
    (tmp_path / 'other').mkdir()
    (tmp_path / 'other' / 'data.csv').write_text('a,b\n')
    one_line_error(tmp_path / 'other', 'not a rosbag2 bag')


def test_bag_without_messages(tmp_path):
    with Writer(tmp_path / 'b', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection('/tip_accel', 'sensor_msgs/msg/Imu', typestore=STORE)
    one_line_error(tmp_path / 'b', 'holds no messages')


def test_damaged_storage(bags, tmp_path):
    root, _, _ = bags
    bag = tmp_path / 'damaged'
    shutil.copytree(root / 'mcap', bag)
    mcap = bag / 'mcap.mcap'
    data = bytearray(mcap.read_bytes())
    data[8:] = bytes([0xFF]) * (len(data) - 8)  # records overwritten, magic kept
    mcap.write_bytes(bytes(data))
    one_line_error(bag, 'damaged')
    db = tmp_path / 'garbage.db3'
    db.write_bytes(b'SQLite format 3\x00' + bytes(range(256)) * 8)
    err = one_line_error(db, 'garbage.db3')
    assert 'damaged' in err or 'cannot open' in err


def test_truncated_mcap_yields_what_it_holds(bags, tmp_path):
    root, exact, _ = bags
    bag = tmp_path / 'cut'
    shutil.copytree(root / 'mcap', bag)
    mcap = bag / 'mcap.mcap'
    full = read_bag(root / 'mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.7)])
    code, out, err = analyze_cli(bag, '--json')
    assert code == 0
    assert 'warning' in err and 'cut off' in err
    doc = json.loads(out)
    assert doc['complete'] is False and doc['warnings']
    got = read_bag(bag)
    n = len(got.messages['/tip_accel'])
    assert 0 < n < len(full.messages['/tip_accel'])
    assert got.messages['/tip_accel'] == full.messages['/tip_accel'][:n]
    # The first move is entirely inside what is left, and measures as before.
    first = doc['moves'][0]
    assert first['status'] == 'ok'
    assert first['settling_time_s'] == pytest.approx(exact[0].settling_time_s, abs=1e-3)


def test_unfinished_sqlite_bag_without_metadata(bags, tmp_path):
    root, _, _ = bags
    bag = tmp_path / 'unfinished'
    shutil.copytree(root / 'sqlite3', bag)
    (bag / 'metadata.yaml').unlink()
    code, out, err = analyze_cli(bag)
    assert code == 0 and 'no metadata.yaml' in err
    assert read_bag(bag).counts() == read_bag(root / 'sqlite3').counts()


def test_bad_options(bags):
    root, _, _ = bags
    code, _, err = analyze_cli(root / 'mcap', '--tolerance', '-1')
    assert (code, err) == (2, 'ascurve analyze: error: --tolerance must be finite and > 0, got '
                              '-1.0\n')
    for bad, shown in (('0', '0.0'), ('nan', 'nan'), ('-1', '-1.0')):
        code, _, err = analyze_cli(root / 'mcap', '--max-gap', bad)
        assert (code, err) == (2, 'ascurve analyze: error: --max-gap must be > 0 (inf: no gap '
                                  'check), got %s\n' % shown)
    # A file it cannot write: exit 1 (as for every command), one line naming it.
    code, _, err = analyze_cli(root / 'mcap', '--csv', str(root / 'no_such_dir' / 'moves.csv'))
    assert code == 1 and err.splitlines()[-1] == (
        'ascurve analyze: error: cannot write %s: No such file or directory'
        % (root / 'no_such_dir' / 'moves.csv')), err


def test_bag_error_is_one_line(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        read_bag(Path(tmp_path) / 'nope')


def test_cut_off_sqlite_bag_yields_what_it_holds(bags, tmp_path):
    root, exact, _ = bags
    bag = tmp_path / 'cut'
    shutil.copytree(root / 'sqlite3', bag)
    (bag / 'metadata.yaml').unlink()
    db = bag / 'sqlite3.db3'
    full = read_bag(root / 'sqlite3')
    db.write_bytes(db.read_bytes()[:int(db.stat().st_size * 0.3)])
    code, out, err = analyze_cli(bag, '--json')
    assert code == 0 and 'cut off' in err
    got = read_bag(bag)
    n = len(got.messages['/tip_accel'])
    assert 0 < n < len(full.messages['/tip_accel'])
    assert got.messages['/tip_accel'] == full.messages['/tip_accel'][:n]
    # The data stops while the first move's tip still rings: not reported as settled.
    first = json.loads(out)['moves'][0]
    assert first['start_ns'] + exact[0].settled_at_s * 1e9 > got.messages['/tip_accel'][-1][0]
    assert first['status'] == 'incomplete' and first['reason']


def test_rejected_and_unusable_plans_say_why():
    from types import SimpleNamespace
    plans = [{'values': {'move_id': 1}, 'level': 2, 'message': 'move 1 rejected: 0.7 m is '
              'above position_max 0.5 m'},
             {'values': {'move_id': 2, 'start_position': 0.0, 'target_position': 0.1},
              'level': 0, 'message': 'move 2: 0 -> 0.1 m'}]
    data = SimpleNamespace(move_plan=plans, vibration_report=[], tip_accel=None, setpoint=None)
    rows = analyze(data)
    assert [(r['status'], r['reason']) for r in rows] == [
        ('rejected', plans[0]['message']),
        ('rejected', 'its move_plan has no usable start_stamp_ns / end_stamp_ns')]
