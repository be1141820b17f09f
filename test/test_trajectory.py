"""Tests of the move -> JTC trajectory conversion against a model of JTC's rules."""

import math

from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.trajectory import STEP_GAP_NS, trajectory_points
from ascurve_ros.core.tuning import tune
from hypothesis import given, settings
from hypothesis import strategies as st
import jtc_model as jtc
import numpy as np
import pytest

VMAX, AMAX, FN = 0.14, 1.4, 15.87  # the paper's setup
JOINT = 'stage'
PARAMS = jtc.Params(joints=[JOINT])  # JTC's defaults for a one-joint controller
POSITION_TOL = 1e-6  # [m], what the interface promises
VELOCITY_TOL = 1e-5  # [m/s]


def shapes():
    """Return ``(label, beta, gamma)`` for every profile the server plans."""
    crater = tune('crater', FN, VMAX, AMAX)
    chasm = tune('chasm', FN, VMAX, AMAX, beta=0.75)
    return [('trapezoid', 0.0, 1.0), ('scurve', 0.5, 1.0), ('scurve_beta1', 1.0, 1.0),
            ('crater', crater.beta, crater.gamma), ('chasm', chasm.beta, chasm.gamma),
            ('manual_gamma_20', 0.3, 20.0), ('manual_trapezoid_gamma', 0.0, 1.6)]


def moves():
    """Return ``(id, MoveProfile)`` for every shape over long and short moves, both ways."""
    out = []
    for label, beta, gamma in shapes():
        for start, target in ((0.0, 0.27), (0.27, 0.0), (-0.3, 0.6), (0.1, 0.115),
                              (0.2, 0.1985), (0.05, 0.05 + 2e-6)):
            m = plan_move(start, target, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
            out.append(('%s-%s-%g-%g' % (label, m.case, start, target), m))
    return out


MOVES = moves()


def check_followed(move, points, stamp_ns=0):
    """Assert that JTC accepts ``points`` and its interpolation reproduces ``move``."""
    traj = jtc.from_points(points, JOINT, stamp_ns)
    assert jtc.rejection(traj, PARAMS, now_ns=stamp_ns) is None
    times = np.asarray(points.time_from_start_ns)
    assert times[0] == 0 and np.all(np.diff(times) > 0)
    assert points.velocities[-1] == 0.0 and points.accelerations[-1] == 0.0
    assert points.positions[-1] == move.target and points.positions[0] == move.start
    end = int(times[-1])
    grid = np.unique(np.concatenate((
        np.linspace(0, end + 10_000_000, 3001).astype(np.int64),
        times, times + 1, np.maximum(times - 1, 0), times + STEP_GAP_NS // 2)))
    start_ns = 5_000_000_000  # any start instant: only differences matter
    got = np.array([jtc.sample(traj, start_ns, start_ns + int(t)) for t in grid])
    want_p, want_v, _, _ = move.sample(grid * 1e-9)
    np.testing.assert_allclose(got[:, 0], want_p, rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(got[:, 1], want_v, rtol=0, atol=VELOCITY_TOL)
    return np.max(np.abs(got[:, 0] - want_p))


# ---------------------------------------------------------------- the JTC model itself

def test_model_quintic_reproduces_a_cubic_and_rejects_what_jtc_rejects():
    # The quintic through the end values of a cubic is that cubic (hand-made cubic).
    c = [0.1, -0.2, 0.7, 1.9]
    T = 0.37

    def cubic(s):
        return (c[0] + s * (c[1] + s * (c[2] + s * c[3])), c[1] + s * (2 * c[2] + 3 * c[3] * s),
                2 * c[2] + 6 * c[3] * s)
    pa, pb = cubic(0.0), cubic(T)
    for s in (0.0, 0.05, 0.2, 0.369):
        np.testing.assert_allclose(jtc._quintic(*pa, *pb, T, s), cubic(s), atol=1e-12)
    ok = jtc.Trajectory(0, [JOINT], [jtc.Point(0, [0.0], [0.0], [0.0]),
                                     jtc.Point(10, [1.0], [0.0], [0.0])])
    assert jtc.rejection(ok, PARAMS) is None
    equal_times = jtc.Trajectory(0, [JOINT], [jtc.Point(10, [0.0]), jtc.Point(10, [1.0])])
    assert 'strictly increasing' in jtc.rejection(equal_times, PARAMS)
    moving_end = jtc.Trajectory(0, [JOINT], [jtc.Point(0, [0.0], [0.1])])
    assert 'not zero' in jtc.rejection(moving_end, PARAMS)
    past = jtc.Trajectory(100, [JOINT], [jtc.Point(0, [0.0], [0.0])])
    assert 'ends in the past' in jtc.rejection(past, PARAMS, now_ns=101)
    assert jtc.rejection(past, PARAMS, now_ns=100) is None
    assert "doesn't match" in jtc.rejection(jtc.Trajectory(0, ['other'], ok.points), PARAMS)
    two_joints = jtc.Params(joints=[JOINT, 'other'])  # allow_partial_joints_goal false
    assert "don't match the controller joints" in jtc.rejection(ok, two_joints)
    assert 'Mismatch' in jtc.rejection(
        jtc.Trajectory(0, [JOINT], [jtc.Point(0, [0.0], [0.0, 1.0])]), PARAMS)


def test_model_rejects_a_one_point_setpoint_stamped_with_its_own_time():
    # The streamed setpoint: one point at time_from_start 0, stamped with the sample's time,
    # which has passed when it arrives; during a move its velocity is not zero.
    sample_ns = 1_000_000_000
    cruise = jtc.Trajectory(sample_ns, [JOINT], [jtc.Point(0, [0.1], [0.14], [0.0])])
    assert 'not zero' in jtc.rejection(cruise, PARAMS, now_ns=sample_ns + 500_000)
    lenient = jtc.Params(joints=[JOINT], allow_nonzero_velocity_at_trajectory_end=True)
    assert 'ends in the past' in jtc.rejection(cruise, lenient, now_ns=sample_ns + 500_000)
    hold = jtc.Trajectory(sample_ns, [JOINT], [jtc.Point(0, [0.1], [0.0], [0.0])])
    assert 'ends in the past' in jtc.rejection(hold, PARAMS, now_ns=sample_ns + 500_000)


def test_model_window_of_upcoming_samples_needs_nonzero_end_velocity_allowed():
    # A window of the samples from the one due now to 0.1 s ahead (MoveIt Servo's format):
    # stamped with the first sample's time, it ends in the future; during a move its last
    # point moves, which JTC's default refuses.
    now = 1_000_000_000
    window = jtc.Trajectory(now - 1_000_000, [JOINT], [
        jtc.Point(k * 3_000_000, [0.1 + 0.14 * k * 0.003], [0.14], [0.0]) for k in range(34)])
    assert 'not zero' in jtc.rejection(window, PARAMS, now_ns=now)
    lenient = jtc.Params(joints=[JOINT], allow_nonzero_velocity_at_trajectory_end=True)
    assert jtc.rejection(window, lenient, now_ns=now) is None
    # Delivered later than its 0.1 s reach, it has ended in the past.
    assert 'ends in the past' in jtc.rejection(window, lenient, now_ns=now + 100_000_000)


# ---------------------------------------------------------------- the conversion

@pytest.mark.parametrize('move', [m for _, m in MOVES], ids=[i for i, _ in MOVES])
def test_every_profile_is_accepted_and_followed_exactly(move):
    points = trajectory_points(move)
    assert check_followed(move, points) < POSITION_TOL
    # Stamped with the move's start instead of zero: accepted while it has not ended.
    check_followed(move, points, stamp_ns=7_000_000_000)


def test_paper_move_points_are_the_segment_boundaries():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    pts = trajectory_points(m)
    bounds = np.concatenate((m.t0, [m.duration]))
    np.testing.assert_array_equal(pts.time_from_start_ns, np.round(bounds * 1e9))
    np.testing.assert_allclose(pts.velocities[3:5], [VMAX, VMAX], rtol=1e-12)
    assert pts.accelerations[1] == pytest.approx(AMAX, rel=1e-12)
    assert check_followed(m, pts) < 1e-10


def test_trapezoid_steps_are_two_points_a_gap_apart():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    pts = trajectory_points(m)
    # rest -> +A at 0, +A -> 0 at 0.1 s, 0 -> -A at the end of cruise, -A -> rest at the end.
    gaps = np.diff(pts.time_from_start_ns)
    assert list(gaps).count(STEP_GAP_NS) == 4
    assert len(pts) == 8
    np.testing.assert_allclose(pts.accelerations, [0, AMAX, AMAX, 0, 0, -AMAX, -AMAX, 0],
                               atol=1e-9)


def test_empty_move_is_one_point_at_rest():
    m = plan_move(0.2, 0.2, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.0)
    pts = trajectory_points(m)
    assert len(pts) == 1 and pts.positions[0] == 0.2 and pts.velocities[0] == 0.0
    assert jtc.rejection(jtc.from_points(pts, JOINT), PARAMS) is None


def test_segments_shorter_than_a_nanosecond_give_no_equal_times():
    # A constant-acceleration segment of ~1e-12 s (distance just above the threshold where
    # amax is reached) and a tiny beta: boundaries that round to the same nanosecond.
    d_a = (1 + 1.0) * 0.5 ** 2 * (VMAX / AMAX) * VMAX
    for beta, d in ((0.5, d_a * (1 + 1e-11)), (1e-10, 0.27), (1e-7, 0.27), (0.0, 1e-9)):
        m = plan_move(0.0, d, vmax=VMAX, amax=AMAX, beta=beta, gamma=1.0)
        pts = trajectory_points(m)
        assert np.all(np.diff(pts.time_from_start_ns) > 0)
        check_followed(m, pts)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(start=st.floats(-2.0, 2.0), distance=st.floats(1e-7, 3.0), sign=st.sampled_from([-1, 1]),
       vmax=st.floats(0.01, 2.0), amax=st.floats(0.1, 20.0), beta=st.floats(0.0, 1.0),
       gamma=st.floats(0.3, 4.0))
def test_random_moves_are_accepted_and_followed(start, distance, sign, vmax, amax, beta, gamma):
    m = plan_move(start, start + sign * distance, vmax=vmax, amax=amax, beta=beta, gamma=gamma)
    assert math.isfinite(m.duration)
    check_followed(m, trajectory_points(m))


@pytest.mark.parametrize('move', [m for _, m in MOVES[::3]], ids=[i for i, _ in MOVES[::3]])
def test_the_rest_of_a_running_move_is_followed_exactly(move):
    for fraction in (0.0, 0.013, 0.2, 0.5, 0.77, 0.999, 1.0, 1.5):
        since = fraction * move.duration
        pts = trajectory_points(move, since=since)
        traj = jtc.from_points(pts, JOINT)
        assert jtc.rejection(traj, PARAMS) is None
        assert pts.time_from_start_ns[0] == 0
        np.testing.assert_allclose(
            [pts.positions[0], pts.velocities[0]], move.sample(since)[:2], rtol=0, atol=1e-12)
        end = int(pts.time_from_start_ns[-1])
        grid = np.linspace(0, end + 1_000_000, 1001).astype(np.int64)
        got = np.array([jtc.sample(traj, 0, int(t))[0] for t in grid])
        np.testing.assert_allclose(got, move.sample(since + grid * 1e-9)[0], rtol=0,
                                   atol=POSITION_TOL)


@pytest.mark.parametrize('index', [0, 40, 150, 400, 700, 5000])
def test_schedule_points_reproduce_the_streamed_samples_from_any_sample(index):
    # Two moves on a 333 Hz grid (a trapezoid, then a crater back), from any first sample:
    # before, inside and between the moves, and after both.
    from ascurve_ros.core.stream import Schedule
    from ascurve_ros.core.trajectory import schedule_points
    rate = 333.0
    schedule = Schedule(0.05, rate)
    a = plan_move(0.05, 0.3, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    crater = tune('crater', FN, VMAX, AMAX)
    b = plan_move(0.3, 0.1, vmax=VMAX, amax=AMAX, beta=crater.beta, gamma=crater.gamma)
    last_b = schedule.place(b, schedule.place(a, 100) + 1)
    pts = schedule_points(schedule, index)
    traj = jtc.from_points(pts, JOINT)
    assert jtc.rejection(traj, PARAMS) is None
    n = np.arange(index, max(last_b, index) + 50)
    offsets = np.round(n * 1e9 / rate).astype(np.int64) - int(round(index * 1e9 / rate))
    got = np.array([jtc.sample(traj, 0, int(t)) for t in offsets])
    p, v, _ = schedule.at(n)
    np.testing.assert_allclose(got[:, 0], p, rtol=0, atol=POSITION_TOL)
    np.testing.assert_allclose(got[:, 1], v, rtol=0, atol=VELOCITY_TOL)
    assert pts.positions[-1] == 0.1 and pts.velocities[-1] == 0.0
