"""Tests of core.tuning: eq. (12), the free-vibration conditions, crater/chasm/manual tuning."""

import math

from ascurve_ros.core import tuning
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.tuning import (a_star, free_vibration_conditions, tau_m, tune,
                                     tune_chasm, tune_crater, Tuning)
from ascurve_ros.core.validation import AscurveValueError
from ascurve_ros.params import specs
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

VMAX, AMAX, FN = 0.14, 1.4, 15.87  # the paper's setup: fn tau_m = 1.587


def scurve_a_star(beta, x):
    """Eq. (12) with gamma = 1 written out independently (the S-curve)."""
    return 2.0 / (math.pi * beta * x) * abs(math.sin(math.pi * beta * x) * math.sin(math.pi * x))


# ---------------------------------------------------------------- the paper's numbers

def test_tau_m_is_vmax_over_amax():
    assert tau_m(VMAX, AMAX) == pytest.approx(0.1, rel=1e-15)


def test_paper_crater_example():
    # fn tau_m = 1.587: S2 gives m = 2, gamma = 2 / 1.587 = 1.2602; S3 beta = 1/2.
    t = tune_crater(FN, VMAX, AMAX)
    assert t.mode == 'crater'
    assert t.fn_tau == pytest.approx(1.587, rel=1e-14)
    assert t.m == 2 and t.k == 1
    assert t.beta == 0.5
    assert t.gamma == pytest.approx(2.0 / 1.587, rel=1e-14)
    assert round(t.gamma, 2) == 1.26
    assert t.a_star < 1e-12  # a double zero on the pole
    cond = free_vibration_conditions(t.beta, t.gamma, t.fn_tau)
    assert cond == {'c1': True, 'c2': True, 'k': 1, 'm': 2}


def test_paper_chasm_example():
    t = tune_chasm(FN, VMAX, AMAX)
    assert (t.beta, t.m, t.k) == (0.75, 2, None)
    assert t.gamma == pytest.approx(1.2602394, rel=1e-7)
    assert t.a_star < 1e-12  # one zero on the pole (C2)
    cond = free_vibration_conditions(t.beta, t.gamma, t.fn_tau)
    assert cond['c2'] and not cond['c1']


def test_rounded_paper_crater_is_near_zero():
    # The experiment ran the rounded (0.5, 1.26): a* is small but no longer zero.
    assert 0.0 < a_star(0.5, 1.26, 1.587) < 1e-6


def test_gamma_one_is_the_scurve():
    for beta in (0.1, 0.5, 0.9, 1.0):
        for x in (0.3, 1.587, 2.2, 7.1):
            assert a_star(beta, 1.0, x) == pytest.approx(scurve_a_star(beta, x), rel=1e-12)
    # Eqs. (16), (17): S-curve conditions beta fn tau = k and fn tau = m.
    assert free_vibration_conditions(0.5, 1.0, 2.0) == {'c1': True, 'c2': True, 'k': 1, 'm': 2}


def test_beta_to_zero_is_the_trapezoid():
    # The limit 2 |sin(pi gamma x)| / gamma, approached continuously as beta -> 0.
    for x in (0.4, 1.587, 3.3):
        limit = 2.0 * abs(math.sin(math.pi * x))
        assert a_star(0.0, 1.0, x) == pytest.approx(limit, rel=1e-14)
        for beta in (1e-3, 1e-6, 1e-9):
            assert a_star(beta, 1.0, x) == pytest.approx(limit, rel=10 * beta)
    # Eq. (18): only fn tau = m remains.
    assert free_vibration_conditions(0.0, 1.0, 3.0) == {'c1': False, 'c2': True, 'k': None,
                                                        'm': 3}


def test_a_star_broadcasts():
    betas = np.linspace(0.0, 1.0, 5)
    gammas = np.array([[0.8], [1.0], [1.26]])
    out = a_star(betas, gammas, 1.587)
    assert out.shape == (3, 5)
    for i, g in enumerate(gammas[:, 0]):
        for j, b in enumerate(betas):
            assert out[i, j] == pytest.approx(a_star(b, g, 1.587), rel=1e-14)
    assert isinstance(a_star(0.5, 1.0, 1.0), float)


# ---------------------------------------------------------------- invariants (seeded sweeps)

@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.05, 5.0), st.floats(0.01, 20.0))
def test_a_star_bounds(beta, gamma, x):
    a = a_star(beta, gamma, x)
    assert 0.0 <= a <= 2.0 / gamma * (1 + 1e-12)
    if beta > 0:
        assert a <= 2.0 / (math.pi * beta * gamma ** 2 * x) * (1 + 1e-12)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.floats(0.5, 200.0), st.floats(0.01, 2.0), st.floats(0.1, 20.0))
def test_crater_always_meets_both_conditions(fn, vmax, amax):
    t = tune_crater(fn, vmax, amax)
    x = fn * vmax / amax
    assert t.fn_tau == pytest.approx(x, rel=1e-14)
    assert t.gamma >= 1.0 - 1e-12
    assert t.m - 1 < x <= t.m * (1 + 1e-12)  # the smallest such m: the fastest crater
    assert t.gamma * x == pytest.approx(t.m, rel=1e-12)
    assert t.beta * t.gamma * x == pytest.approx(1.0, rel=1e-12)
    assert t.k == 1 and 0.0 < t.beta <= 1.0
    assert t.a_star < 1e-9


@settings(max_examples=100, derandomize=True, deadline=None)
@given(st.floats(0.5, 200.0), st.floats(0.05, 1.0))
def test_chasm_meets_c2(fn, beta):
    t = tune_chasm(fn, VMAX, AMAX, beta=beta)
    assert t.beta == beta and t.m is not None
    assert t.a_star < 1e-9


# ---------------------------------------------------------------- dispatch and extension

def test_tune_dispatches_modes():
    assert tune('crater', FN, VMAX, AMAX) == tune_crater(FN, VMAX, AMAX)
    assert tune('chasm', FN, VMAX, AMAX, beta=0.6).beta == 0.6
    manual = tune('manual', FN, VMAX, AMAX, beta=0.5, gamma=1.0)
    assert (manual.beta, manual.gamma, manual.mode) == (0.5, 1.0, 'manual')
    assert manual.a_star == pytest.approx(scurve_a_star(0.5, 1.587), rel=1e-12)
    assert manual.k is None and manual.m is None
    assert manual.as_dict()['a_star'] == manual.a_star


def test_a_new_mode_can_be_registered():
    def slow(fn, vmax, amax, beta=None, gamma=None, context=None):
        return Tuning(1.0, 2.0, 'slow_test', None, None, fn * vmax / amax, 0.0)

    tuning.register_tuner('slow_test', slow)
    try:
        assert tune('slow_test', FN, VMAX, AMAX).gamma == 2.0
        with pytest.raises(AscurveValueError, match='already registered'):
            tuning.register_tuner('slow_test', slow)
    finally:
        del tuning.TUNERS['slow_test']


def test_unknown_mode_and_missing_manual_values():
    with pytest.raises(AscurveValueError, match=r"tuning mode must be one of .*got 'fast'"):
        tune('fast', FN, VMAX, AMAX)
    with pytest.raises(AscurveValueError, match='manual tuning needs beta and gamma, but gamma '
                                                'is not given'):
        tune('manual', FN, VMAX, AMAX, beta=0.5)
    with pytest.raises(AscurveValueError, match='but beta and gamma are not given'):
        tune('manual', FN, VMAX, AMAX)


def test_a_manual_gamma_below_1_is_refused_with_the_deceleration_it_would_take():
    # The deceleration phase peaks at amax / gamma: below 1 it would exceed the limit amax.
    below = r'gamma must be in \[1, 64\], got 0\.5: below 1 the deceleration peaks at amax / gamma'
    with pytest.raises(AscurveValueError, match=below + ' = 2 amax'):
        tune('manual', FN, VMAX, AMAX, beta=0.5, gamma=0.5)
    with pytest.raises(AscurveValueError, match=r'gamma must be in \[1, 64\], got 64\.5$'):
        tune('manual', FN, VMAX, AMAX, beta=0.5, gamma=64.5)
    for gamma in (1.0, 64.0):
        t = tune('manual', FN, VMAX, AMAX, beta=0.5, gamma=gamma)
        profile = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=t.beta, gamma=t.gamma)
        a = profile.sample(np.linspace(0.0, profile.duration, 20001))[2]
        assert np.max(np.abs(a)) <= AMAX * (1 + 1e-12)
    # The server's parameter gives the same reason.
    gamma = next(p for p in specs('profile_server') if p.name == 'gamma')
    assert gamma.check(0.5).endswith('= 2 amax, above the acceleration limit')
    assert gamma.check(1.26) is None


# ---------------------------------------------------------------- invalid input

@pytest.mark.parametrize('fn, vmax, amax, message', [
    (0.0, VMAX, AMAX, r'fn must be finite and > 0, got 0\.0'),
    (-15.0, VMAX, AMAX, r'fn must be finite and > 0, got -15\.0'),
    (math.nan, VMAX, AMAX, r'fn must be finite and > 0, got nan'),
    (math.inf, VMAX, AMAX, r'fn must be finite and > 0, got inf'),
    (FN, -1.0, AMAX, r'vmax must be finite and > 0, got -1\.0'),
    (FN, VMAX, 0.0, r'amax must be finite and > 0, got 0\.0'),
    (FN, VMAX, math.inf, r'amax must be finite and > 0, got inf'),
])
def test_tuners_reject_bad_limits(fn, vmax, amax, message):
    for mode in ('crater', 'chasm'):
        with pytest.raises(AscurveValueError, match=message):
            tune(mode, fn, vmax, amax)


@pytest.mark.parametrize('beta, gamma, x, message', [
    (1.5, 1.0, 1.0, r'beta must be in \[0, 1\], got 1\.5'),
    (-0.1, 1.0, 1.0, r'beta must be in \[0, 1\], got -0\.1'),
    (math.nan, 1.0, 1.0, r'beta must be in \[0, 1\], got nan'),
    (0.5, 0.0, 1.0, r'gamma must be finite and > 0, got 0\.0'),
    (0.5, -1.26, 1.0, r'gamma must be finite and > 0, got -1\.26'),
    (0.5, math.inf, 1.0, r'gamma must be finite and > 0, got inf'),
    (0.5, 1.0, 0.0, r'fn_tau must be finite and > 0, got 0\.0'),
    (0.5, 1.0, math.nan, r'fn_tau must be finite and > 0, got nan'),
])
def test_shape_functions_reject_bad_values(beta, gamma, x, message):
    with pytest.raises(AscurveValueError, match=message):
        a_star(beta, gamma, x)
    with pytest.raises(AscurveValueError, match=message):
        free_vibration_conditions(beta, gamma, x)


def test_array_error_names_the_first_bad_element():
    with pytest.raises(AscurveValueError, match=r'gamma must be finite and > 0, got -2\.0'):
        a_star(0.5, [1.0, -2.0, 0.0], 1.0)
    with pytest.raises(ValueError):  # AscurveValueError is a ValueError
        tune('manual', FN, VMAX, AMAX, beta=2.0, gamma=1.0)


def test_overflowing_fn_tau_is_an_input_error():
    with pytest.raises(AscurveValueError, match='fn \\* tau_m must be finite'):
        tune('crater', 1e308, 1e10, 1e-10)
    # C1/C2 of values too large to round to an integer are simply not met.
    assert free_vibration_conditions(0.5, 1e300, 1e300)['m'] is None
