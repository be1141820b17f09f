"""Tests of core.shapers: published shaper formulas, insensitivity, shaped motions on the beam."""

import math

from ascurve_ros.core.beam import Beam, residual, tip_response
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.shapers import (ei, make_shaper, SegmentedMotion, shape,
                                      shaper_insensitivity, shaper_vibration, zv, zvd)
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

FN = 15.87
ZETA = 0.015


@pytest.mark.parametrize('name', ['zv', 'zvd', 'ei'])
@pytest.mark.parametrize('zeta', [0.0, 0.015, 0.2])
def test_amplitudes_sum_to_one_and_times_increase(name, zeta):
    s = make_shaper(name, FN, zeta)
    np.testing.assert_allclose(s.amplitudes.sum(), 1.0, rtol=0, atol=1e-15)
    assert np.all(s.amplitudes > 0)
    assert s.times[0] == 0.0 and np.all(np.diff(s.times) > 0)
    td = 1.0 / (FN * math.sqrt(1.0 - zeta ** 2))
    # ZV lasts half a damped period, ZVD and EI a whole one.
    np.testing.assert_allclose(s.duration, td / 2 if name == 'zv' else td, rtol=1e-12)


def test_published_amplitudes_undamped():
    np.testing.assert_allclose(zv(10.0).amplitudes, [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(zvd(10.0).amplitudes, [0.25, 0.5, 0.25], atol=1e-15)
    np.testing.assert_allclose(ei(10.0).amplitudes, [1.05 / 4, 0.95 / 2, 1.05 / 4], atol=1e-15)
    np.testing.assert_allclose(zvd(10.0).times, [0.0, 0.05, 0.1], atol=1e-15)


@pytest.mark.parametrize('zeta', [0.0, 0.015, 0.1])
def test_zv_and_zvd_cancel_the_damped_mode_at_the_design_point(zeta):
    for s in (zv(FN, zeta), zvd(FN, zeta)):
        assert shaper_vibration(s, FN) < 1e-12
    # ZVD: the derivative with respect to frequency vanishes too (a double zero).
    s = zvd(FN, zeta)
    h = 1e-4 * FN
    slope = (shaper_vibration(s, FN + h) - shaper_vibration(s, FN - h)) / (2 * h)
    assert abs(slope) < 1e-6
    # ZV does not have it: a frequency error shows up linearly.
    assert shaper_vibration(zv(FN, zeta), FN * 1.01) > 0.01


def test_ei_leaves_its_tolerance_at_the_design_point():
    np.testing.assert_allclose(shaper_vibration(ei(FN), FN), 0.05, rtol=1e-12)
    np.testing.assert_allclose(shaper_vibration(ei(FN, tolerance=0.1), FN), 0.1, rtol=1e-12)


# Published undamped 5 % insensitivity widths (3 decimals) and their closed forms:
# ZV |cos(pi r / 2)|, ZVD cos^2(pi r / 2), EI |(1+V)/2 cos(pi r) + (1-V)/2|.
WIDTHS = {
    'zv': (0.064, 4 / math.pi * math.asin(0.05)),
    'zvd': (0.287, 4 / math.pi * math.asin(math.sqrt(0.05))),
    'ei': (0.399, 2 / math.pi * math.acos((1 - 3 * 0.05) / (1 + 0.05))),
}


@pytest.mark.parametrize('name', sorted(WIDTHS))
def test_undamped_insensitivity_widths(name):
    published, closed_form = WIDTHS[name]
    ins = shaper_insensitivity(make_shaper(name, FN, 0.0), tol=0.05)
    # Agrees with the published figure to its last digit (+-0.0005 rounding, +-0.001 here)...
    assert abs(ins.width - published) <= 1e-3
    # ...and with the closed form to the root finder's accuracy.
    np.testing.assert_allclose(ins.width, closed_form, atol=1e-9)
    # The undamped band is symmetric about the design frequency.
    np.testing.assert_allclose(1 - ins.low, ins.high - 1, atol=1e-9)


@pytest.mark.parametrize('zeta', [0.015, 0.05, 0.1])
def test_damped_ei_stays_within_its_tolerance_with_a_wider_band(zeta):
    s = ei(FN, zeta)
    assert shaper_vibration(s, FN) <= 0.05
    ins = shaper_insensitivity(s, tol=0.05)
    assert ins.low < 0.81 and ins.high > 1.19 and ins.width > WIDTHS['ei'][1]


def test_insensitivity_is_zero_when_the_design_point_is_outside():
    assert shaper_insensitivity(zv(FN), tol=0.01).width > 0
    ins = shaper_insensitivity(ei(FN, tolerance=0.1), tol=0.05)
    assert ins == (0.0, 1.0, 1.0)


def test_bad_inputs_name_the_value():
    with pytest.raises(AscurveValueError, match="shaper must be one of .*got 'zvdd'"):
        make_shaper('zvdd', FN)
    with pytest.raises(AscurveValueError, match='frequency_hz must be finite and > 0, got -1'):
        zv(-1.0)
    with pytest.raises(AscurveValueError, match=r'damping_ratio must be in \[0, 0.99\], got 1.0'):
        zvd(FN, 1.0)
    with pytest.raises(AscurveValueError, match='tolerance must be in'):
        ei(FN, tolerance=0.0)
    with pytest.raises(AscurveValueError, match='frequency_hz must be finite'):
        shaper_vibration(zv(FN), [10.0, float('nan')])


def _base(beta, gamma=1.0, distance=0.27):
    return plan_move(0.0, distance, vmax=0.14, amax=1.4, beta=beta, gamma=gamma)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(beta=st.sampled_from([0.0, 0.3, 0.5, 1.0]), gamma=st.floats(0.8, 1.6),
       distance=st.floats(-0.4, 0.4).filter(lambda d: abs(d) > 1e-4),
       name=st.sampled_from(['zv', 'zvd', 'ei']), zeta=st.sampled_from([0.0, 0.015, 0.1]))
def test_shaped_motion_is_the_sum_of_delayed_copies(beta, gamma, distance, name, zeta):
    base = plan_move(0.1, 0.1 + distance, vmax=0.14, amax=1.4, beta=beta, gamma=gamma)
    s = make_shaper(name, FN, zeta)
    m = shape(base, s)
    np.testing.assert_allclose(m.duration, base.duration + s.duration, rtol=1e-12)
    assert m.start == base.start and m.target == base.target
    t = np.linspace(-0.05, m.duration + 0.05, 3001)
    got = m.sample(t)
    for i in range(4):
        want = sum(a * base.sample(t - d)[i] for a, d in zip(s.amplitudes, s.times))
        # Jerk is compared away from the breakpoints, where one-sided values differ.
        if i == 3:
            far = np.min(np.abs(t[:, None] - (s.times[:, None] + np.r_[base.t0, base.duration])
                                .ravel()[None, :]), axis=1) > 1e-9
            np.testing.assert_allclose(got[i][far], want[far], atol=1e-9)
        else:
            np.testing.assert_allclose(got[i], want, atol=1e-12 * max(1.0, abs(distance)))
    # A convex combination of copies never exceeds the base motion's peaks.
    assert m.peak_accel <= max(base.peak_accel, base.peak_decel) * (1 + 1e-12)
    assert m.peak_velocity <= base.peak_velocity * (1 + 1e-12)


def test_segment_fields_are_consistent():
    m = shape(_base(0.5), zvd(FN, ZETA))
    p1 = m.p0 + m.durations * (m.v0 + m.durations * (m.a0 / 2 + m.durations * m.jerk / 6))
    v1 = m.v0 + m.durations * (m.a0 + m.durations * m.jerk / 2)
    a1 = m.a0 + m.durations * m.jerk
    # Position, velocity and (for a finite-jerk base) acceleration are continuous.
    np.testing.assert_allclose(p1[:-1], m.p0[1:], atol=1e-13)
    np.testing.assert_allclose(v1[:-1], m.v0[1:], atol=1e-13)
    np.testing.assert_allclose(a1[:-1], m.a0[1:], atol=1e-12)
    np.testing.assert_allclose(np.r_[m.t0[1:] - m.t0[:-1]], m.durations[:-1], atol=1e-15)
    np.testing.assert_allclose([p1[-1], v1[-1], a1[-1]], [0.27, 0.0, 0.0], atol=1e-12)
    assert m.peak_jerk < 28.0 and math.isinf(shape(_base(0.0), zv(FN)).peak_jerk)


def test_from_profile_reproduces_the_plan():
    base = _base(0.5, 1.26)
    m = SegmentedMotion.from_profile(base)
    t = np.linspace(-0.1, base.duration + 0.1, 2001)
    for got, want in zip(m.sample(t), base.sample(t)):
        np.testing.assert_allclose(got, want, atol=1e-14)
    assert m.sample(0.3) == base.sample(0.3)
    np.testing.assert_allclose(m.peak_jerk, base.jerk_accel, rtol=1e-12)


@pytest.mark.parametrize('beta', [0.0, 0.5])
@pytest.mark.parametrize('name', ['zv', 'zvd'])
def test_zero_residual_at_the_design_frequency_on_the_exact_beam(beta, name):
    base = _base(beta)
    beam = Beam(FN, ZETA)
    unshaped = residual(base, beam).amplitude
    assert unshaped > 0.05  # the base move does ring
    shaped = residual(shape(base, make_shaper(name, FN, ZETA)), beam).amplitude
    assert shaped < 1e-9 * unshaped


@pytest.mark.parametrize('name', ['zv', 'zvd', 'ei'])
@pytest.mark.parametrize('ratio', [0.85, 0.95, 1.0, 1.07, 1.2])
def test_shaped_residual_is_the_shaper_factor_times_the_base_residual(name, ratio):
    """LTI: after the move, the shaped ringing is the base ringing times V(f) exactly."""
    base = _base(0.5)
    s = make_shaper(name, FN, ZETA)
    beam = Beam(FN * ratio, ZETA)
    want = shaper_vibration(s, FN * ratio, ZETA) * residual(base, beam).amplitude
    got = residual(shape(base, s), beam).amplitude
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-12)


def test_tip_response_of_a_shaped_move_is_the_sum_of_copies():
    base = _base(0.0)
    s = ei(FN, ZETA)
    beam = Beam(FN * 0.9, ZETA)
    t = np.linspace(0.0, 3.0, 1501)
    _, tip = tip_response(shape(base, s), beam, t)
    want = sum(a * tip_response(base, beam, t - d)[1] for a, d in zip(s.amplitudes, s.times))
    np.testing.assert_allclose(tip, want, atol=1e-9)
