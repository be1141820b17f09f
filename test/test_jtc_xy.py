"""
The ``joint_trajectory`` of synchronized XY moves against the model of JTC (``jtc_model``).

A server of several joints sends each move (and a stop) once as the points of
``core.trajectory.sync_schedule_points`` (``profile_server.joints_schedule_message`` puts them
in a message).  Here a two-joint controller with JTC's default parameters must accept them and
its quintic splines must give every joint's planned samples: for the XY case's beams with every
profile and tuning the server plans, in several directions, long and short, and over its
update loop when a queued move or a stop replaces the running move.
"""

from pathlib import Path

from ascurve_ros.core.planning import plan_sync_goal, plan_sync_stop
from ascurve_ros.core.stream import Schedule
from ascurve_ros.core.trajectory import sync_schedule_points
from ascurve_ros.params import defaults
import jtc_model as jtc
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
JOINTS = ['x', 'y']
DEFAULT = jtc.Params(joints=JOINTS)  # JTC's defaults for a two-joint controller
POSITION_TOL = 1e-6  # [m], on every joint
VELOCITY_TOL = 1e-5  # [m/s]
RATE_HZ = 333.0
WINDOW = 33  # samples a window reaches ahead (window_s 0.1 s)
UPDATE_NS = 1_000_000  # a 1 kHz controller
T0_NS = 1_000_000_000  # the grid's sample 0
MOVE_AT = 100


def xy_settings(**changes):
    """Return the server's node-wide settings and the joints' from config/xy_stage.yaml."""
    config = yaml.safe_load((ROOT / 'config' / 'xy_stage.yaml').read_text())
    server = config['/**/profile_server']['ros__parameters']
    settings = dict(defaults('profile_server'))
    settings.update({k: v for k, v in server.items() if not isinstance(v, dict)})
    settings.update(changes)
    joints = [dict({'mode2_frequency_hz': 0.0, 'mode2_damping_ratio': 0.015}, **server[j])
              for j in JOINTS]
    return settings, joints


#: Every profile and tuning of the server: ``(id, settings changes)``.
SHAPES = [
    ('trapezoid', {'profile': 'trapezoid'}),
    ('scurve', {'profile': 'scurve', 'beta': 0.5}),
    ('crater', {'profile': 'ascurve', 'tuning': 'crater'}),
    ('chasm', {'profile': 'ascurve', 'tuning': 'chasm'}),
    ('manual', {'profile': 'ascurve', 'tuning': 'manual', 'beta': 0.7, 'gamma': 1.4}),
    ('dual', {'profile': 'ascurve', 'tuning': 'dual'}),
    ('robust', {'profile': 'ascurve', 'tuning': 'robust', 'frequency_band': 0.0}),
    ('robust_band', {'profile': 'ascurve', 'tuning': 'robust', 'frequency_band': 0.1}),
]
#: ``(id, start, target)``: the diagonal both ways, across, one joint alone, short ones.
PATHS = [
    ('diagonal', (0.0, 0.0), (0.2, 0.1)),
    ('back', (0.2, 0.1), (0.0, 0.0)),
    ('x_up_y_down', (0.05, 0.28), (0.45, 0.02)),
    ('x_alone', (0.1, 0.15), (0.3, 0.15)),
    ('y_alone_back', (0.2, 0.25), (0.2, 0.05)),
    ('short', (0.1, 0.1), (0.104, 0.098)),
    ('very_short', (0.1, 0.1), (0.10002, 0.10001)),
]


def plan(shape, start, target):
    settings, joints = xy_settings(**dict(SHAPES)[shape])
    return settings, plan_sync_goal(settings, joints, start, target)


def stamp(index):
    return T0_NS + int(round(index * 1e9 / RATE_HZ))


def message(schedule, due):
    """Return the joint_trajectory the server sends when sample ``due`` is due."""
    return jtc.from_points(sync_schedule_points(schedule, due), JOINTS, stamp_ns=stamp(due))


@pytest.mark.parametrize('path', PATHS, ids=[p[0] for p in PATHS])
@pytest.mark.parametrize('shape', [s for s, _ in SHAPES])
def test_a_synchronized_move_is_accepted_and_followed_on_every_joint(shape, path):
    _, start, target = path
    _, goal = plan(shape, start, target)
    move = goal.move
    schedule = Schedule(list(start), RATE_HZ)
    last = schedule.place(move, MOVE_AT)
    due = MOVE_AT - WINDOW  # placed a window ahead in window mode: the hold, then the move
    traj = message(schedule, due)
    assert jtc.rejection(traj, DEFAULT, now_ns=stamp(due) + 2_000_000) is None
    assert traj.points[-1].positions == [float(x) for x in move.target]
    assert traj.points[-1].velocities == [0.0, 0.0]
    # Every grid sample the stream sends, and a fine grid through the move's points.
    n = np.arange(due, last + 50)
    offsets = np.array([stamp(k) for k in n]) - stamp(due)
    got = np.array([jtc.sample_joints(traj, 0, int(t)) for t in offsets])  # (n, 3, joints)
    p, v, _ = schedule.at(n)
    np.testing.assert_allclose(got[:, 0], p, rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(got[:, 1], v, rtol=0, atol=VELOCITY_TOL)
    move_ns = stamp(MOVE_AT) - stamp(due)
    times = np.array([pt.time_from_start_ns for pt in traj.points])
    fine = np.unique(np.concatenate((
        np.linspace(move_ns, times[-1] + 5_000_000, 2001).astype(np.int64), times,
        times + 1, times - 1)))
    fine = fine[fine >= move_ns]
    got = np.array([jtc.sample_joints(traj, 0, int(t)) for t in fine])
    want_p, want_v, _, _ = move.sample((fine - move_ns) * 1e-9)
    np.testing.assert_allclose(got[:, 0], want_p, rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(got[:, 1], want_v, rtol=0, atol=VELOCITY_TOL)
    # Joints on the line: every point's positions are start + s * distance for one s.
    moving = np.abs(move.distance) > 0
    for pt in traj.points:
        s = (np.array(pt.positions) - move.start)[moving] / move.distance[moving]
        assert np.ptp(s) < 1e-9


def follow(messages, delays_ns, from_desired):
    """Run the two-joint controller over ``[(send_ns, message)]``; return times and desired."""
    return jtc.follow(messages, DEFAULT, delays_ns, from_desired, UPDATE_NS,
                      tail_ns=50_000_000, to_last_point=True)


def reference(parts, times):
    """Return every joint's exact positions for moves ``[(first_index, SyncMove)]`` in turn."""
    return jtc.planned(parts, times, stamp)


@pytest.mark.parametrize('from_desired', [False, True])
@pytest.mark.parametrize('delay_ms', [0.0, 4.0, 25.0])
@pytest.mark.parametrize('shape', ['scurve', 'dual', 'robust'])
def test_a_queued_xy_move_replaces_the_running_one_without_a_seam(shape, delay_ms,
                                                                  from_desired):
    # The next move is placed when the one before has been sent, about a window before its
    # end: its message carries the rest of the running move, then the next one.  A queued
    # goal naming only x keeps y where the move before left it.
    _, a = plan(shape, (0.0, 0.0), (0.2, 0.1))
    _, b = plan(shape, (0.2, 0.1), (0.05, 0.1))
    schedule = Schedule([0.0, 0.0], RATE_HZ)
    last_a = schedule.place(a.move, MOVE_AT)
    msgs = [(stamp(MOVE_AT - WINDOW), message(schedule, MOVE_AT - WINDOW))]
    due = last_a - WINDOW + 2
    schedule.place(b.move, last_a + 1)
    msgs.append((stamp(due), message(schedule, due)))
    times, desired, ctl = follow(msgs, [delay_ms * 1e6] * 2, from_desired)
    assert ctl.rejections == [] and ctl.accepted == 2
    want = reference([(MOVE_AT, a.move), (last_a + 1, b.move)], times)
    assert np.max(np.abs(desired - want)) < POSITION_TOL
    assert desired[-1].tolist() == pytest.approx([0.05, 0.1], abs=1e-12)


@pytest.mark.parametrize('from_desired', [False, True])
@pytest.mark.parametrize('fraction', [0.05, 0.3, 0.6, 0.9])
@pytest.mark.parametrize('shape', ['trapezoid', 'crater', 'dual'])
def test_a_stop_replaces_the_running_xy_move_without_a_seam(shape, fraction, from_desired):
    # The stop acts from the first sample not yet sent (a window ahead of the one due); its
    # message begins at the sample due with the part of the move before the stop, and every
    # joint stops on the line.
    settings, a = plan(shape, (0.0, 0.28), (0.4, 0.02))
    schedule = Schedule([0.0, 0.28], RATE_HZ)
    schedule.place(a.move, MOVE_AT)
    msgs = [(stamp(MOVE_AT - WINDOW), message(schedule, MOVE_AT - WINDOW))]
    due = MOVE_AT + int(fraction * a.move.duration * RATE_HZ)
    k_stop = due + WINDOW - MOVE_AT
    stopped = plan_sync_stop(settings, a, k_stop / RATE_HZ)
    schedule.replace_last(stopped)
    msgs.append((stamp(due), message(schedule, due)))
    times, desired, ctl = follow(msgs, [3e6, 3e6], from_desired)
    assert ctl.rejections == []
    assert np.max(np.abs(desired - reference([(MOVE_AT, stopped)], times))) < POSITION_TOL
    np.testing.assert_allclose(desired[-1], stopped.target, rtol=0, atol=1e-12)
    assert msgs[1][1].points[-1].velocities == [0.0, 0.0]


def test_the_servers_message_carries_the_points():
    # profile_server.joints_schedule_message is these points in a JointTrajectory.
    pytest.importorskip('rclpy')
    from ascurve_ros.nodes.profile_server import joints_schedule_message
    _, goal = plan('dual', (0.0, 0.0), (0.2, 0.1))
    schedule = Schedule([0.0, 0.0], RATE_HZ)
    schedule.place(goal.move, MOVE_AT)
    msg = jtc.from_message(joints_schedule_message(schedule, 70, JOINTS, stamp(70)))
    assert msg == message(schedule, 70)
