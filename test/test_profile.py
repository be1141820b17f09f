"""Tests of the motion-profile planner: paper cases by hand, invalid input, random sweeps."""

import math

from ascurve_ros.core.profile import (acceleration_threshold, long_distance_threshold,
                                      plan_move)
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

VMAX, AMAX = 0.14, 1.4  # the paper's Table II
RTOL = 1e-9  # relative tolerance for quantities that are exact up to float rounding
LIMITS = ('vmax', 'amax', 'beta', 'gamma')  # plan_move's keyword-only arguments


def dense_times(m, n=1500):
    """Return a grid over the move plus every segment boundary and a bit on either side."""
    edges = np.concatenate((m.t0, [m.duration]))
    return np.unique(np.concatenate((np.linspace(-0.1 * m.duration, 1.1 * m.duration, n),
                                     edges)))


# ---------------------------------------------------------------- hand-checked paper cases

def test_paper_crater_move_long_case():
    # Crater (0.5, 1.26) on the paper's 0.27 m move at 0.14 m/s, 1.4 m/s^2: tau_m = 0.1 s.
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    tau = 0.1
    d_l = 1.5 * 2.26 * tau * VMAX / 2  # 0.023730 m, eq. (3)
    assert m.case == 'long'
    assert long_distance_threshold(VMAX, AMAX, 0.5, 1.26) == pytest.approx(d_l, rel=1e-12)
    assert d_l == pytest.approx(0.02373, rel=1e-12)
    t_v = (0.27 - d_l) / VMAX  # eq. (4)
    assert t_v == pytest.approx(1.759071428571, rel=1e-10)
    expected = [0.05, 0.05, 0.05, t_v, 0.063, 0.063, 0.063]
    np.testing.assert_allclose(m.durations, expected, rtol=1e-12)
    assert m.duration == pytest.approx(1.5 * tau + t_v + 1.26 * 1.5 * tau, rel=1e-12)
    assert m.duration == pytest.approx(2.098071428571, rel=1e-10)
    assert m.jerk_accel == pytest.approx(28.0, rel=1e-12)
    assert m.jerk_decel == pytest.approx(28.0 / 1.26 ** 2, rel=1e-12)
    assert m.peak_velocity == VMAX
    assert m.peak_accel == AMAX
    assert m.peak_decel == pytest.approx(AMAX / 1.26, rel=1e-12)
    np.testing.assert_allclose(m.jerk, [28, 0, -28, 0, -28 / 1.26 ** 2, 0, 28 / 1.26 ** 2],
                               rtol=1e-12)
    p, v, a, j = m.sample(m.t0[3] + t_v / 2)  # mid-cruise
    assert v == pytest.approx(VMAX, rel=1e-12) and a == 0.0 and j == 0.0
    assert m.sample(m.duration) == (0.27, 0.0, 0.0, 0.0)


def test_paper_scurve_equals_ruckig_duration():
    # S-curve (0.5, 1): jerk 28 m/s^3; the time-optimal jerk-limited move is 2.0786 s.
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.0)
    np.testing.assert_allclose(m.durations[:3], [0.05, 0.05, 0.05], rtol=1e-12)
    assert m.duration == pytest.approx(0.3 + (0.27 - 0.021) / VMAX, rel=1e-12)
    assert m.duration == pytest.approx(2.0786, abs=5e-5)


def test_trapezoid_has_acceleration_steps():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    t_v = (0.27 - 0.014) / VMAX
    np.testing.assert_allclose(m.durations, [0, 0.1, 0, t_v, 0, 0.1, 0], rtol=1e-12, atol=0)
    np.testing.assert_allclose(m.a0, [0, 1.4, 1.4, 0, 0, -1.4, -1.4], rtol=1e-12)
    assert np.all(m.jerk == 0.0)
    assert math.isinf(m.jerk_accel) and math.isinf(m.jerk_decel)
    _, _, a, j = m.sample(np.array([0.0, 0.05, 0.1 + t_v / 2, m.duration - 0.05]))
    np.testing.assert_allclose(a, [1.4, 1.4, 0.0, -1.4], rtol=1e-12)
    assert np.all(j == 0.0)


def test_short_velocity_case_by_hand():
    # S-curve (0.5, 1): d_a = 0.007 m, d_l = 0.021 m.  At 0.014 m the peak velocity solves
    # V^2 / 1.4 + 0.05 V = 0.014.
    assert acceleration_threshold(VMAX, AMAX, 0.5, 1.0) == pytest.approx(0.007, rel=1e-12)
    m = plan_move(0.0, 0.014, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.0)
    v_peak = 0.7 * (-0.05 + math.sqrt(0.0025 + 0.04))
    assert m.case == 'short_velocity'
    assert m.peak_velocity == pytest.approx(v_peak, rel=1e-12)
    assert m.peak_accel == AMAX
    ta = v_peak / AMAX - 0.05
    np.testing.assert_allclose(m.durations, [0.05, ta, 0.05, 0, 0.05, ta, 0.05], rtol=1e-12)


def test_short_acceleration_case_by_hand():
    # 1 mm with S-curve (0.5, 1): A = (d J^2 / 2)^(1/3) with J = 28, no constant segment.
    m = plan_move(0.0, 0.001, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.0)
    a_peak = (0.001 * 28.0 ** 2 / 2.0) ** (1.0 / 3.0)
    assert m.case == 'short_acceleration'
    assert m.peak_accel == pytest.approx(a_peak, rel=1e-12)
    assert m.peak_velocity == pytest.approx(a_peak ** 2 / 28.0, rel=1e-12)
    tj = a_peak / 28.0
    np.testing.assert_allclose(m.durations, [tj, 0, tj, 0, tj, 0, tj], rtol=1e-12, atol=0)
    assert m.jerk_accel == pytest.approx(28.0, rel=1e-12)


def test_negative_move_from_any_start_mirrors_positive():
    up = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    down = plan_move(1.5, 1.5 - 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    assert down.direction == -1 and down.distance == pytest.approx(-0.27)
    np.testing.assert_allclose(down.durations, up.durations, rtol=1e-12)
    t = dense_times(up)
    pu, vu, au, ju = up.sample(t)
    pd, vd, ad, jd = down.sample(t)
    np.testing.assert_allclose(1.5 - pd, pu, atol=1e-12)
    np.testing.assert_allclose(vd, -vu, atol=1e-12)
    np.testing.assert_allclose(ad, -au, atol=1e-9)
    np.testing.assert_allclose(jd, -ju, atol=1e-9)


def test_zero_move():
    m = plan_move(0.3, 0.3, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    assert m.case == 'zero' and m.duration == 0.0 and np.all(m.durations == 0)
    assert m.sample(0.0) == (0.3, 0.0, 0.0, 0.0)
    assert m.sample(-1.0) == (0.3, 0.0, 0.0, 0.0)


def test_sample_scalar_and_vector_agree_and_clamp_outside():
    m = plan_move(-0.2, 0.5, vmax=VMAX, amax=AMAX, beta=0.3, gamma=1.7)
    out = m.sample(0.4)
    assert all(isinstance(x, float) for x in out)
    p, v, a, j = m.sample(np.array([[-1.0, 0.4], [m.duration, np.inf]]))
    assert p.shape == (2, 2)
    assert (p[0, 1], v[0, 1], a[0, 1], j[0, 1]) == out
    assert (p[0, 0], v[0, 0], a[0, 0]) == (-0.2, 0.0, 0.0)
    assert (p[1, 0], p[1, 1], v[1, 1], a[1, 1]) == (0.5, 0.5, 0.0, 0.0)
    with pytest.raises(AscurveValueError, match='t must not be NaN'):
        m.sample([0.1, float('nan')])


def test_profile_arrays_are_read_only():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    with pytest.raises(ValueError):
        m.durations[0] = 1.0


def test_exact_case_boundaries():
    for beta, gamma in [(0.5, 1.26), (0.75, 1.26), (1.0, 1.0), (0.2, 0.6), (0.0, 2.0)]:
        d_l = long_distance_threshold(VMAX, AMAX, beta, gamma)
        m = plan_move(0.0, d_l, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        assert m.case == 'long' and m.durations[3] == 0.0
        below = plan_move(0.0, d_l * (1 - 1e-12), vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        np.testing.assert_allclose(below.durations, m.durations, rtol=1e-9, atol=1e-14)
        d_a = acceleration_threshold(VMAX, AMAX, beta, gamma)
        if d_a > 0:
            at = plan_move(0.0, d_a, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
            under = plan_move(0.0, d_a * (1 - 1e-12), vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
            assert under.case == 'short_acceleration'
            assert at.peak_accel == AMAX
            assert at.durations[1] == pytest.approx(0.0, abs=1e-12)
            np.testing.assert_allclose(under.durations, at.durations, rtol=1e-9, atol=1e-13)
            assert_valid(at)


def test_beta_one_has_no_constant_acceleration():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=1.0, gamma=1.26)
    assert m.case == 'long'
    assert m.durations[1] == 0.0 and m.durations[5] == 0.0
    np.testing.assert_allclose(m.durations[[0, 2]], 0.1, rtol=1e-12)


def test_extreme_but_representable_limits():
    for vmax, amax, d in [(1e-6, 1e6, 1e-9), (1e4, 1e-4, 1e3), (1e3, 1e3, 1e-12),
                          (1.0, 1.0, 1e-280), (0.14, 1.4, 1e6)]:
        for beta in (0.0, 1e-9, 0.5, 1.0):
            m = plan_move(0.0, d, vmax=vmax, amax=amax, beta=beta, gamma=1.26)
            assert_valid(m)
    # Subnormal beta * tau_m: the jerk segments cannot be resolved, so the move is a trapezoid.
    for args in [(0.0, 1619883477.4, 31609.37, 3.614e-06, 5e-324, 0.09295),
                 (611.01447871, 611.01447875, 1.8078e-4, 1.518e-10, 5e-324, 1.9833),
                 (0.0, -1.0, 1.0, 1.0, 5e-324, 1.0)]:
        m = plan_move(*args[:2], **dict(zip(LIMITS, args[2:])))
        assert math.isinf(m.jerk_accel) and np.all(m.durations[[0, 2, 4, 6]] == 0.0)
        assert_valid(m)
    with pytest.raises(AscurveValueError, match='not representable'):
        plan_move(0.0, 1.0, vmax=1.0, amax=1e10, beta=0.5, gamma=1e-300)
    with pytest.raises(AscurveValueError, match='vmax / amax'):
        plan_move(0.0, 1.0, vmax=1e300, amax=1e-300, beta=0.5, gamma=1.0)
    with pytest.raises(AscurveValueError, match='too large'):
        plan_move(0.0, 1e308, vmax=1e-10, amax=1.0, beta=0.5, gamma=1.0)


# ---------------------------------------------------------------- invalid input

def test_limits_and_shape_are_keyword_only():
    # A swapped beta/gamma must not pass silently: only start and target are positional.
    with pytest.raises(TypeError, match='positional argument'):
        plan_move(0.0, 0.27, VMAX, AMAX, 0.5, 1.26)


NAN, INF = float('nan'), float('inf')
GOOD = {'start': 0.0, 'target': 0.27, 'vmax': VMAX, 'amax': AMAX, 'beta': 0.5,
        'gamma': 1.26}


@pytest.mark.parametrize('name, value, message', [
    ('vmax', 0.0, r'vmax must be finite and > 0, got 0\.0'),
    ('vmax', -1.0, r'vmax must be finite and > 0, got -1\.0'),
    ('vmax', NAN, r'vmax must be finite and > 0, got nan'),
    ('vmax', INF, r'vmax must be finite and > 0, got inf'),
    ('amax', 0.0, r'amax must be finite and > 0, got 0\.0'),
    ('amax', -2.5, r'amax must be finite and > 0, got -2\.5'),
    ('amax', NAN, r'amax must be finite and > 0, got nan'),
    ('amax', -INF, r'amax must be finite and > 0, got -inf'),
    ('beta', -0.1, r'beta must be in \[0, 1\], got -0\.1'),
    ('beta', 1.5, r'beta must be in \[0, 1\], got 1\.5'),
    ('beta', NAN, r'beta must be in \[0, 1\], got nan'),
    ('gamma', 0.0, r'gamma must be finite and > 0, got 0\.0'),
    ('gamma', -1.26, r'gamma must be finite and > 0, got -1\.26'),
    ('gamma', INF, r'gamma must be finite and > 0, got inf'),
    ('start', NAN, r'start must be finite, got nan'),
    ('start', INF, r'start must be finite, got inf'),
    ('target', NAN, r'target must be finite, got nan'),
    ('target', -INF, r'target must be finite, got -inf'),
    ('vmax', 'fast', r"vmax must be a real number, got 'fast'"),
    ('beta', None, r'beta must be a real number, got None'),
])
def test_invalid_input_names_value_and_limit(name, value, message):
    kwargs = dict(GOOD, **{name: value})
    with pytest.raises(AscurveValueError, match=message):
        plan_move(**kwargs)


def test_error_is_a_value_error():
    assert issubclass(AscurveValueError, ValueError)


# ---------------------------------------------------------------- invariants of a move

def assert_valid(m):
    """Check every invariant a planned move must hold, on a dense grid and at its boundaries."""
    arrays = (m.durations, m.t0, m.p0, m.v0, m.a0, m.jerk)
    assert all(np.isfinite(x).all() for x in arrays)
    assert np.all(m.durations >= 0.0)
    np.testing.assert_allclose(m.t0[1:], np.cumsum(m.durations)[:-1], rtol=1e-12, atol=0)
    assert m.duration == pytest.approx(m.t0[-1] + m.durations[-1], rel=1e-15)
    scale_p = max(abs(m.start), abs(m.target))
    tol_p = RTOL * scale_p + 1e-300
    tol_v = RTOL * m.vmax
    a_lim = max(m.amax, m.amax / m.gamma)
    tol_a = RTOL * a_lim
    s = m.direction

    # Exact landing: the integrated end of the last segment is the target at rest.
    p_end, v_end, a_end = m.segment_end_state()
    assert abs(p_end[-1] - m.target) <= tol_p
    assert abs(v_end[-1]) <= tol_v
    if math.isfinite(m.jerk_accel):  # (a trapezoid's deceleration steps to 0 at the end)
        assert abs(a_end[-1]) <= tol_a
    assert m.sample(m.duration) == (m.target, 0.0, 0.0, 0.0)

    # Continuity of p and v across segment boundaries, and of a for finite jerk.
    np.testing.assert_allclose(p_end[:-1], m.p0[1:], rtol=0, atol=tol_p)
    np.testing.assert_allclose(v_end[:-1], m.v0[1:], rtol=0, atol=tol_v)
    if math.isfinite(m.jerk_accel):
        np.testing.assert_allclose(a_end[:-1], m.a0[1:], rtol=0, atol=tol_a)
    assert m.p0[0] == m.start and m.v0[0] == 0.0 and m.a0[0] == 0.0

    t = dense_times(m)
    p, v, a, j = m.sample(t)
    assert np.isfinite(p).all() and np.isfinite(v).all() and np.isfinite(a).all()
    assert np.isfinite(j).all()
    # Limits: velocity, acceleration per phase, jerk per phase.
    assert np.all(np.abs(v) <= m.vmax + tol_v)
    assert np.all(s * v >= -tol_v)  # never moves backwards
    accel = (t >= 0) & (t < m.t0[3])
    decel = (t >= m.t0[4]) & (t < m.duration)
    assert np.all(s * a[accel] >= -tol_a) and np.all(s * a[accel] <= m.amax + tol_a)
    assert np.all(s * a[decel] <= tol_a) and np.all(-s * a[decel] <= m.amax / m.gamma + tol_a)
    assert np.all(a[(t >= m.t0[3]) & (t < m.t0[4])] == 0.0)
    if math.isfinite(m.jerk_accel) and m.case != 'zero':
        assert np.all(np.abs(j[accel]) <= m.jerk_accel * (1 + RTOL))
        assert np.all(np.abs(j[decel]) <= m.jerk_decel * (1 + RTOL))
    assert m.peak_velocity <= m.vmax
    assert m.peak_accel <= m.amax and m.peak_decel <= m.amax / m.gamma * (1 + 1e-15)
    # Monotone position between start and target.
    assert np.all(s * np.diff(p) >= -tol_p)
    lo, hi = min(m.start, m.target), max(m.start, m.target)
    assert np.all(p >= lo - tol_p) and np.all(p <= hi + tol_p)
    # The case matches the distance thresholds.
    d = abs(m.distance)
    if m.case == 'long':
        assert d >= long_distance_threshold(m.vmax, m.amax, m.beta, m.gamma)
        assert m.peak_velocity == m.vmax
    elif m.case == 'short_velocity':
        assert m.peak_accel == m.amax and m.peak_velocity <= m.vmax


def log_uniform(lo, hi):
    """Return a strategy of floats spread evenly in log10 between ``lo`` and ``hi``."""
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0 ** x)


betas = st.one_of(st.sampled_from([0.0, 1.0, 0.5]), st.floats(0.0, 1.0))
gammas = st.one_of(st.sampled_from([1.0, 1.26]), log_uniform(0.2, 5.0))


@st.composite
def moves(draw):
    """Draw limits, tuning and a distance that is short or long relative to ``d_l``."""
    vmax = draw(log_uniform(1e-3, 1e3))
    amax = draw(log_uniform(1e-3, 1e3))
    beta = draw(betas)
    gamma = draw(gammas)
    d_l = long_distance_threshold(vmax, amax, beta, gamma)
    ratio = draw(st.one_of(log_uniform(1e-6, 1.0), log_uniform(1.0, 100.0),
                           st.sampled_from([1.0])))
    sign = draw(st.sampled_from([-1.0, 1.0]))
    start = draw(st.floats(-10.0, 10.0))
    return start, start + sign * ratio * d_l, vmax, amax, beta, gamma


@settings(derandomize=True, max_examples=500, deadline=None)
@given(moves())
def test_random_moves_hold_every_invariant(args):
    assert_valid(plan_move(*args[:2], **dict(zip(LIMITS, args[2:]))))


@settings(derandomize=True, max_examples=100, deadline=None)
@given(log_uniform(1e-2, 1e2), log_uniform(1e-2, 1e2), st.floats(0.05, 1.0),
       log_uniform(1e-4, 1e2))
def test_scurve_is_symmetric_and_time_optimal(vmax, amax, beta, d):
    # gamma = 1: the decel phase mirrors the accel phase, and the move takes as long as the
    # time-optimal jerk-limited move Ruckig computes with the same jerk.
    ruckig = pytest.importorskip('ruckig')
    m = plan_move(0.0, d, vmax=vmax, amax=amax, beta=beta, gamma=1.0)
    np.testing.assert_allclose(m.durations[4:], m.durations[2::-1], rtol=1e-12)
    assert m.peak_decel == m.peak_accel and m.jerk_decel == m.jerk_accel
    t = np.linspace(0.0, m.duration, 301)
    p, v, a, _ = m.sample(t)
    pr, vr, ar, _ = m.sample(m.duration - t)
    np.testing.assert_allclose(p + pr, d, atol=1e-9 * d)
    np.testing.assert_allclose(v, vr, atol=1e-9 * vmax)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [d]
    inp.max_velocity, inp.max_acceleration = [vmax], [amax]
    inp.max_jerk = [m.jerk_accel]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
    assert traj.duration == pytest.approx(m.duration, rel=1e-6)


def test_small_beta_converges_to_trapezoid():
    trap = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.26)
    t = np.linspace(0.0, trap.duration + 0.01, 4001)
    pt, vt, _, _ = trap.sample(t)
    errs = []
    for beta in (1e-2, 1e-3, 1e-4):
        m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=beta, gamma=1.26)
        p, v, _, _ = m.sample(t)
        errs.append((np.max(np.abs(p - pt)), np.max(np.abs(v - vt)), m.duration))
    for (ep, ev, dur), beta in zip(errs, (1e-2, 1e-3, 1e-4)):
        # The AS-curve lasts beta (1 + gamma) tau_m / 2 longer; its velocity differs from the
        # trapezoid's by at most amax times that shift.
        shift = beta * 2.26 * 0.1 / 2
        assert dur - trap.duration == pytest.approx(shift, rel=1e-6)
        assert ev <= AMAX * 1.26 * shift * 1.01
        assert ep <= VMAX * shift * 1.01
    assert errs[2][1] < errs[0][1] / 50  # converges (linearly in beta)


def test_positions_never_round_past_the_ends_of_the_move():
    # Found by the travel-limit property test: 0 -> 1 m at vmax 10, amax 1e-3 evaluates a few
    # 1e-16 m past the target near the end unless clamped to the move's span.
    for start, target, vmax, amax in ((0.0, 1.0, 10.0, 1e-3), (1.0, 0.0, 10.0, 1e-3),
                                      (0.3, 0.7, 0.14, 1.4)):
        prof = plan_move(start, target, vmax=vmax, amax=amax, beta=0.5, gamma=1.26)
        t = np.linspace(0.0, prof.duration, 200001)
        p = prof.sample(t)[0]
        assert p.min() >= min(start, target) and p.max() <= max(start, target)
