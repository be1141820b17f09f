"""Tests of synchronized straight-line multi-joint moves: hand cases, limits, random sweeps."""

from ascurve_ros.core.multiaxis import path_limits, plan_sync_move
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

VMAX, AMAX = 0.14, 1.4  # the paper's Table II


def test_single_joint_is_the_one_axis_move():
    m = plan_sync_move([0.0], [0.27], vmax=[VMAX], amax=[AMAX], beta=0.5, gamma=1.26)
    one = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    assert m.duration == pytest.approx(one.duration, rel=1e-12)
    t = np.linspace(0.0, one.duration, 701)
    p, v, a, _ = m.sample(t)
    p1, v1, a1, _ = one.sample(t)
    np.testing.assert_allclose(p[:, 0], p1, atol=1e-15)
    np.testing.assert_allclose(v[:, 0], v1, atol=1e-14)
    np.testing.assert_allclose(a[:, 0], a1, atol=1e-12)


def test_diagonal_move_is_limited_by_the_longer_joint():
    # 0.2 m x 0.1 m at 0.14 m/s and 1.4 m/s^2 on both joints: X binds, at its own limits,
    # and Y runs at half of them.
    m = plan_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[VMAX, VMAX], amax=[AMAX, AMAX],
                       beta=0.5, gamma=1.26)
    assert m.limits.vmax_joint == 0 and m.limits.amax_joint == 0
    assert m.limits.tau_m == pytest.approx(VMAX / AMAX, rel=1e-12)
    t = np.linspace(0.0, m.duration, 3001)
    _, v, a, _ = m.sample(t)
    assert np.max(np.abs(v[:, 0])) == pytest.approx(VMAX, rel=1e-12)
    assert np.max(np.abs(a[:, 0])) == pytest.approx(AMAX, rel=1e-9)
    assert np.max(np.abs(v[:, 1])) == pytest.approx(VMAX / 2, rel=1e-12)
    single = plan_move(0.0, 0.2, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    assert m.duration == pytest.approx(single.duration, rel=1e-12)


def test_slow_joint_sets_the_pace_and_a_still_joint_stays_put():
    m = plan_sync_move([0.0, 0.3, 1.0], [0.1, 0.3, 0.9], vmax=[1.0, 1.0, 0.02],
                       amax=[10.0, 10.0, 0.5], beta=0.4, gamma=1.1)
    assert m.limits.vmax_joint == 2 and m.limits.amax_joint == 2
    t = np.linspace(-0.1, m.duration + 0.1, 2001)
    p, v, _, _ = m.sample(t)
    assert np.all(p[:, 1] == 0.3) and np.all(v[:, 1] == 0.0)
    assert np.max(np.abs(v[:, 2])) == pytest.approx(0.02, rel=1e-12)


def test_jerk_limit_names_the_joint_and_beta_min():
    lim = path_limits([0.2, 0.1], [VMAX, VMAX], [AMAX, AMAX], jmax=[50.0, 28.0])
    # Path jerk limits: 50 / 0.2 = 250, 28 / 0.1 = 280: X binds; beta_min = A / (J tau_m).
    assert lim.jmax_joint == 0
    assert lim.beta_min == pytest.approx((AMAX / 0.2) / (250.0 * 0.1), rel=1e-12)
    with pytest.raises(AscurveValueError, match=r'joint 0 a jerk of 56.*above its limit 50'):
        plan_sync_move([0, 0], [0.2, 0.1], vmax=[VMAX, VMAX], amax=[AMAX, AMAX], beta=0.25,
                       gamma=1.0, jmax=[50.0, 28.0])
    m = plan_sync_move([0, 0], [0.2, 0.1], vmax=[VMAX, VMAX], amax=[AMAX, AMAX],
                       beta=lim.beta_min, gamma=1.0, jmax=[50.0, 28.0])
    assert m.path.jerk_accel * 0.2 == pytest.approx(50.0, rel=1e-12)


@pytest.mark.parametrize('ends, match', [
    (([0, 0], [0, 0]), 'no joint moves'),
    (([0, 0], [0.1]), r'target must have 2 entries'),
    (([0, float('nan')], [0.1, 0.1]), r'start\[1\]'),
    (([], []), 'non-empty'),
])
def test_bad_input_names_the_value(ends, match):
    start, target = ends
    with pytest.raises(AscurveValueError, match=match):
        plan_sync_move(start, target, vmax=[1.0] * 2, amax=[1.0] * 2, beta=0.5, gamma=1.0)


def test_bad_limits_name_the_joint():
    with pytest.raises(AscurveValueError, match=r'vmax\[1\]'):
        plan_sync_move([0, 0], [1, 1], vmax=[1.0, -1.0], amax=[1.0, 1.0], beta=0.5, gamma=1.0)
    with pytest.raises(AscurveValueError, match=r'jmax\[0\]'):
        path_limits([1, 1], [1, 1], [1, 1], jmax=[0.0, 1.0])


finite = st.floats(-2.0, 2.0, allow_nan=False)
positive = st.floats(0.01, 5.0)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 3).flatmap(lambda n: st.tuples(
    st.lists(finite, min_size=n, max_size=n), st.lists(finite, min_size=n, max_size=n),
    st.lists(positive, min_size=n, max_size=n), st.lists(positive, min_size=n, max_size=n))),
    st.floats(0.0, 1.0), st.floats(1.0, 2.0))  # gamma >= 1: decel peak amax / gamma
def test_sweep_straight_synchronized_within_limits(axes, beta, gamma):
    start, target, vmax, amax = (np.array(x) for x in axes)
    d = target - start
    if not np.any(np.abs(d) > 1e-6):
        return
    m = plan_sync_move(start, target, vmax=vmax, amax=amax, beta=beta, gamma=gamma)
    t = np.linspace(0.0, m.duration, 400)
    p, v, a, _ = m.sample(t)
    # Lands exactly, starts exactly, at rest at both ends.
    np.testing.assert_array_equal(m.sample(m.duration)[0], target)
    np.testing.assert_array_equal(m.sample(0.0)[0], start)
    assert np.all(m.sample(m.duration)[1] == 0.0)
    # Straight line: every sample is start + s * d for one s per time.
    k = int(np.argmax(np.abs(d)))
    s = (p[:, k] - start[k]) / d[k]
    np.testing.assert_allclose(p, start + s[:, None] * d, atol=1e-12 * (1 + np.abs(d).max()))
    # Limits per joint.
    assert np.all(np.abs(v) <= vmax * (1 + 1e-9) + 1e-15)
    assert np.all(np.abs(a) <= amax * (1 + 1e-9) + 1e-15)
    # Inside each joint's [start, target].
    assert np.all(p >= np.minimum(start, target)) and np.all(p <= np.maximum(start, target))
