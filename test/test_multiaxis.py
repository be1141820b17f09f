"""Tests of synchronized straight-line multi-joint moves: hand cases, limits, random sweeps."""

from ascurve_ros.core import ringing
from ascurve_ros.core.measure import settling_from_samples
from ascurve_ros.core.multiaxis import (path_limits, plan_sync_move, predict_axes,
                                        tune_sync_move, weighted_modes)
from ascurve_ros.core.plant import BeamPlant
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.ringing import Mode
from ascurve_ros.core.robust import check_modes, tune_robust
from ascurve_ros.core.tuning import tune_crater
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


# --- Tuning against the modes of every axis -------------------------------------------------

XY_START, XY_TARGET = [0.0, 0.0], [0.2, 0.1]  # the XY case: X beam 15.87 Hz, Y 12.5 Hz
XY_MODES = [[(15.87, 0.015)], [(12.5, 0.015)]]
XY_LIMITS = {'vmax': [VMAX, VMAX], 'amax': [AMAX, AMAX], 'jmax': [28.0, 28.0]}
DT_SIM = 1e-4  # fine enough that the sampled settling is within a few 0.1 ms of the exact


def _simulate_axes(move, joint_modes, tol, dt=DT_SIM, after=1.5):
    """Run each joint's base acceleration through its own BeamPlant; return per-joint metrics."""
    t = np.arange(0.0, move.duration + after, dt)
    _, _, a, _ = move.sample(t)
    out = []
    for i, modes in enumerate(joint_modes):
        tip = np.zeros(t.size)
        for f, z in modes:
            tip += BeamPlant(f, z, dt).simulate(a[:, i])
        out.append(settling_from_samples(t, tip, 0.0, move.duration, tol))
    return out


def test_weighted_modes_scale_by_distance_and_skip_still_joints():
    modes, joints = weighted_modes([0.2, 0.0, -0.05], [[(15.87, 0.015, 0.1)], [(9.0, 0.01)],
                                                       [(12.5, 0.015), (40.0, 0.02)]])
    assert joints == (0, 2, 2)
    assert [m.gain for m in modes] == [0.2, 0.05, 0.05]
    assert modes[0] == Mode(15.87, 0.015, 0.1, 0.2)
    with pytest.raises(AscurveValueError, match=r'joint_modes must have 2 entries'):
        weighted_modes([0.1, 0.1], [[(10.0, 0.01)]])
    with pytest.raises(AscurveValueError, match=r'joint 1 mode 1 frequency_hz'):
        weighted_modes([0.1, 0.1], [[(10.0, 0.01)], [(-3.0, 0.01)]])
    with pytest.raises(AscurveValueError, match=r'joint 0 mode 1 band must be in \[0, 1\)'):
        weighted_modes([0.1], [[(10.0, 0.01, 1.0)]])


def test_mode_gain_is_the_tolerance_divided_by_it():
    # A mode of gain g against tol rings like the same mode of gain 1 against tol / g.
    args = (1.0, 0.7, 7.0, np.array([0.5, 0.6]), np.array([1.26, 1.1]))
    w_gain, _ = ringing.band_worst(*args, [Mode(15.87, 0.015, 0.1, 0.2)], 0.1)
    w_tol, _ = ringing.band_worst(*args, [Mode(15.87, 0.015, 0.1)], 0.5)
    np.testing.assert_array_equal(w_gain, w_tol)
    assert check_modes([(15.87, 0.015, 0.1, 0.2)])[0].gain == 0.2
    for bad in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(AscurveValueError, match=r'mode 1 gain'):
            check_modes([(15.87, 0.015, 0.1, bad)])


def test_a_still_joint_imposes_nothing():
    # Only X moves: the synchronized robust tuning is the one-axis robust tuning of X's move.
    jm = [[(15.87, 0.015, 0.1)], [(12.5, 0.015, 0.1)]]
    p = tune_sync_move([0.0, 0.3], [0.2, 0.3], joint_modes=jm, tuning='robust', **XY_LIMITS)
    one = tune_robust(15.87, VMAX, AMAX, 0.2, band=0.1, damping_ratio=0.015, jmax=28.0)
    assert p.joints == (0,)
    assert p.tuning.beta == pytest.approx(one.beta, rel=1e-9)
    assert p.tuning.gamma == pytest.approx(one.gamma, rel=1e-9)
    assert p.tuning.worst_settled_at_s == pytest.approx(one.worst_settled_at_s, rel=1e-9)
    # dual with one excited mode is the crater on it, and says so.
    d = tune_sync_move([0.0, 0.3], [0.2, 0.3], joint_modes=jm, tuning='dual', **XY_LIMITS)
    assert (d.tuning.mode, d.tuning.beta, d.note) == ('crater', 0.5, d.note) and d.note


@pytest.mark.parametrize('tuning', ['robust', 'dual', 'crater'])
def test_residual_per_axis_is_what_the_tuner_predicted(tuning):
    p = tune_sync_move(XY_START, XY_TARGET, joint_modes=XY_MODES, tuning=tuning, **XY_LIMITS)
    predicted = predict_axes(p.move, XY_MODES, tol=0.1)
    measured = _simulate_axes(p.move, XY_MODES, tol=0.1)
    for pr, me in zip(predicted, measured):
        assert me['settled']
        assert me['settled_at_s'] == pytest.approx(pr.settled_at_s, abs=3 * DT_SIM)
    if tuning != 'crater':
        # The tuner's own worst case (ringing.band_worst, each mode against tol / |d_i|) is
        # the later of the axes' settling instants, or the end of the move.
        worst = max(p.move.duration, *(m['settled_at_s'] for m in measured))
        assert p.tuning.worst_settled_at_s == pytest.approx(worst, abs=3 * DT_SIM)


def test_residual_amplitude_per_axis_scales_with_its_distance():
    p = tune_sync_move(XY_START, XY_TARGET, joint_modes=XY_MODES, tuning='crater', **XY_LIMITS)
    predicted = predict_axes(p.move, XY_MODES, tol=0.1)
    dt = DT_SIM
    t = np.arange(0.0, p.move.duration + 0.5, dt)
    _, _, a, _ = p.move.sample(t)
    for i, (f, z) in enumerate(m[0] for m in XY_MODES):
        plant = BeamPlant(f, z, dt)
        tip = plant.simulate(a[:, i])
        # The envelope at the end: the free ring's amplitude, from its state there.
        end = int(np.searchsorted(t, p.move.duration))
        wn = 2 * np.pi * f
        seg = tip[end:end + int(1.0 / (f * dt)) + 1]
        envelope = np.max(np.abs(seg)) / np.exp(-z * wn * 0.5 / f)  # peak within one period
        assert envelope == pytest.approx(predicted[i].amplitudes[0], rel=0.05)


def test_synchronized_tuning_beats_each_axis_crater_on_the_xy_case():
    # The shape tuned for both axes settles both no later than either axis's own crater
    # applied to the whole path (measured by simulation of each axis).
    robust = tune_sync_move(XY_START, XY_TARGET, joint_modes=XY_MODES, tuning='robust',
                            **XY_LIMITS)
    tau = robust.move.limits.tau_m
    worst_robust = max(robust.move.duration,
                       *(m['settled_at_s'] for m in _simulate_axes(robust.move, XY_MODES, 0.1)))
    for f in (15.87, 12.5):
        c = tune_crater(f, VMAX, VMAX / tau)
        move = plan_sync_move(XY_START, XY_TARGET, beta=c.beta, gamma=c.gamma, **XY_LIMITS)
        worst = max(move.duration,
                    *(m['settled_at_s'] for m in _simulate_axes(move, XY_MODES, 0.1)))
        assert worst_robust <= worst + 3 * DT_SIM


def test_tune_sync_move_errors_name_the_problem():
    with pytest.raises(AscurveValueError, match='none of the joints that move has one'):
        tune_sync_move([0, 0], [0.1, 0], joint_modes=[[], [(10.0, 0.01)]], vmax=[1, 1],
                       amax=[1, 1])
    with pytest.raises(AscurveValueError, match='dual tuning needs two modes.*got 3'):
        tune_sync_move([0, 0], [0.1, 0.1], joint_modes=[[(10.0, 0.01), (30.0, 0.01)],
                                                        [(12.0, 0.01)]],
                       vmax=[1, 1], amax=[1, 1], tuning='dual')
    with pytest.raises(AscurveValueError, match='tuning mode must be one of'):
        tune_sync_move([0, 0], [0.1, 0.1], joint_modes=XY_MODES, vmax=[1, 1], amax=[1, 1],
                       tuning='bogus')


def test_a_jerk_limit_the_shape_breaks_is_named_by_the_joint():
    # Y (half of X's distance) has the tighter limit: 0.5 gives it 14 m/s^3 against 5.
    with pytest.raises(AscurveValueError,
                       match=r'^beta 0\.5 gives joint y a jerk of 14 m/s\^3, above its limit 5 '
                             r'\(beta must be >= 1\)$'):
        plan_sync_move([0.0, 0.0], [0.2, 0.1], vmax=[0.14, 0.14], amax=[1.4, 1.4], beta=0.5,
                       gamma=1.26, jmax=[28.0, 5.0], names=['x', 'y'])
