"""``ascurve analyze`` on a bag of XY moves: each joint's tip, the move settled when all are."""

from ascurve_ros.bag import analyze, load_loop
from ascurve_ros.core.multiaxis import predict_axes, tune_sync_move
from ascurve_ros.core.plant import MultiAxisPlant
import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from test_bag_analyze import _header, _status, analyze_cli, STORE, T

DT_NS = 3_000_000
T0_NS = 1_700_000_000 * 1_000_000_000
MODES = [[(15.87, 0.015)], [(12.5, 0.015)]]
LIMITS = {'vmax': [0.14, 0.14], 'amax': [1.4, 1.4], 'jmax': [28.0, 28.0]}
# Two diagonal moves: the X crater (Y rings on) and the dual tuning, 3.5 s apart.
GOALS = [([0.0, 0.0], [0.2, 0.1], 'crater'), ([0.2, 0.1], [0.0, 0.0], 'dual')]


def write_xy_bag(path):
    """Write the run; return each move's SyncMove and first grid sample."""
    moves, starts, k = [], [], 100
    for start, target, tuning in GOALS:
        plan = tune_sync_move(start, target, joint_modes=MODES, tuning=tuning, **LIMITS)
        moves.append(plan.move)
        starts.append(k)
        k += int(np.ceil(plan.move.duration / 3e-3)) + int(3.5 / 3e-3)
    n = k
    t = np.arange(n) * 3e-3
    p = np.tile(np.array(GOALS[0][0]), (n, 1))
    v, a = np.zeros((n, 2)), np.zeros((n, 2))
    for move, k0 in zip(moves, starts):
        s = t - k0 * 3e-3
        live = s >= 0
        p[live], v[live], a[live], _ = move.sample(s[live])
    plant = MultiAxisPlant(MODES, 3e-3)
    tips = np.vstack([plant.place(p[0], v[0], a[0]), plant.simulate(p[1:], v[1:], a[1:])])
    with Writer(path, version=8) as w:
        c_sp = w.add_connection('/setpoint', 'trajectory_msgs/msg/JointTrajectory',
                                typestore=STORE)
        c_tip = w.add_connection('/tip_accel', 'sensor_msgs/msg/Imu', typestore=STORE)
        c_plan = w.add_connection('/move_plan', 'diagnostic_msgs/msg/DiagnosticStatus',
                                  typestore=STORE)
        c_rep = w.add_connection('/vibration_report', 'diagnostic_msgs/msg/DiagnosticStatus',
                                 typestore=STORE)
        vec = T['geometry_msgs/msg/Vector3']
        quat = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
        events = []
        for i, (move, k0) in enumerate(zip(moves, starts), start=1):
            start_ns = T0_NS + k0 * DT_NS
            end_ns = start_ns + int(round(move.duration * 1e9))
            values = {'move_id': i, 'profile': 'ascurve', 'tuning': GOALS[i - 1][2],
                      'beta': move.path.beta, 'gamma': move.path.gamma, 'amax': 1.4,
                      'duration_s': move.duration, 'start_stamp_ns': start_ns,
                      'end_stamp_ns': end_ns, 'joint_names': 'x,y'}
            for j, name in enumerate('xy'):
                values.update({name + '.start_position': move.start[j],
                               name + '.target_position': move.target[j],
                               name + '.amax': 1.4,
                               name + '.natural_frequency_hz': MODES[j][0][0]})
            events.append((start_ns - DT_NS, c_plan, _status(0, 'profile_server', 'ok', values)))
            events.append((end_ns + int(3e9), c_rep, _status(0, 'vibration_monitor', 'ok', {
                'move_id': i, 'tolerance': 0.1, 'joint_names': 'x,y',
                'x.settled_at_s': 1.25, 'y.settled_at_s': 2.5})))
        for j in range(n):
            stamp = T0_NS + j * DT_NS
            imu = T['sensor_msgs/msg/Imu'](
                header=_header(stamp), orientation=quat, orientation_covariance=np.zeros(9),
                angular_velocity=vec(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vec(x=float(tips[j, 0]), y=float(tips[j, 1]), z=0.0),
                linear_acceleration_covariance=np.zeros(9))
            events.append((stamp + 700_000, c_tip, imu))
            # One point of both joints per message (point mode), as profile_server sends.
            sp = T['trajectory_msgs/msg/JointTrajectory'](
                header=_header(stamp), joint_names=['x', 'y'],
                points=[T['trajectory_msgs/msg/JointTrajectoryPoint'](
                    positions=p[j].copy(), velocities=v[j].copy(), accelerations=a[j].copy(),
                    effort=np.array([]),
                    time_from_start=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0))])
            events.append((stamp + 300_000, c_sp, sp))
        events.sort(key=lambda e: e[0])
        for stamp, conn, msg in events:
            w.write(conn, stamp, STORE.serialize_cdr(msg, conn.msgtype))
    return moves


@pytest.fixture(scope='module')
def xy_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('xy') / 'bag'
    return path, write_xy_bag(path)


def test_each_axis_is_measured_and_the_move_settles_when_both_have(xy_bag):
    path, moves = xy_bag
    rows = analyze(load_loop(path))
    assert [r['status'] for r in rows] == ['ok', 'ok']
    for row, move in zip(rows, moves):
        assert row['joint_names'] == 'x,y'
        predicted = predict_axes(move, MODES, 0.1)
        for name, pred in zip('xy', predicted):
            assert row[name + '.settled']
            assert row[name + '.settled_at_s'] == pytest.approx(pred.settled_at_s, abs=3e-3)
        assert row['settled_at_s'] == max(row['x.settled_at_s'], row['y.settled_at_s'])
        assert row['monitor']['x.settled_at_s'] == 1.25  # the recorded report, passed on
    # The X crater leaves Y ringing: Y settles last, long after X.
    assert rows[0]['y.settled_at_s'] > rows[0]['x.settled_at_s'] + 0.3
    assert rows[0]['target_position'] == '0.2,0.1'


def test_the_cli_prints_a_line_per_axis(xy_bag):
    path, _ = xy_bag
    code, out, err = analyze_cli(path)
    assert code == 0, err
    assert 'move 1 x: settled at 1.59' in out and 'move 1 y: settled at 2.16' in out
    assert '(monitor 1.250)' in out


def test_every_joints_setpoints_are_read(xy_bag):
    path, moves = xy_bag
    data = load_loop(path)
    assert data.setpoint_joints == ['x', 'y']
    sp = data.setpoint
    assert sp['positions'].shape == (len(sp), 2) and sp['accelerations'].shape == (len(sp), 2)
    np.testing.assert_array_equal(sp['position'], sp['positions'][:, 0])  # as for one joint
    k0 = int(np.searchsorted(sp.stamp_ns, T0_NS + 100 * DT_NS))
    t = (sp.stamp_ns[k0:k0 + 500] - sp.stamp_ns[k0]) * 1e-9
    p, v, a, _ = moves[0].sample(t)
    for name, got in (('positions', p), ('velocities', v), ('accelerations', a)):
        np.testing.assert_allclose(sp[name][k0:k0 + 500], got, rtol=0, atol=1e-12)
    # On the diagonal, Y's base acceleration is half of X's.
    assert np.abs(sp['accelerations'][:, 1]).max() == pytest.approx(
        np.abs(sp['accelerations'][:, 0]).max() / 2, rel=1e-9)


def test_png_draws_both_tips(xy_bag, tmp_path):
    path, _ = xy_bag
    code, _, err = analyze_cli(path, '--png', tmp_path / 'png')
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / 'png').iterdir()) == ['move_1.png', 'move_2.png']
    from ascurve_ros.plots.traces import plot_move
    data = load_loop(path)
    row = analyze(data)[0]
    out = plot_move(data, row, tmp_path / 'one.png')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # Every joint's base acceleration (from its setpoints) above, every joint's tip below.
    from ascurve_ros.plots.traces import move_figure
    ax_base, ax_tip = move_figure(data, row).axes
    base = {ln.get_label(): ln for ln in ax_base.get_lines() if ln.get_label() in 'xy'}
    assert sorted(base) == ['x', 'y']
    sp = data.setpoint
    for k, name in enumerate('xy'):
        got = base[name].get_ydata()
        assert len(got) > 500
        assert np.max(np.abs(got)) == pytest.approx(np.max(np.abs(sp['accelerations'][
            (sp.stamp_ns >= row['start_ns']) & (sp.stamp_ns <= row['end_ns']), k])))
    assert np.max(np.abs(base['y'].get_ydata())) == pytest.approx(
        np.max(np.abs(base['x'].get_ydata())) / 2, rel=1e-9)
    tips = [ln.get_label() for ln in ax_tip.get_lines()]
    assert 'x tip (relative)' in tips and 'y tip (relative)' in tips
