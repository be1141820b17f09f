"""Tests of core.analysis: sensitivity curve (Fig. 9), insensitivity (Table I), a* map (Fig. 5)."""

import math

from ascurve_ros.core.analysis import contour_map, insensitivity, sensitivity_curve
from ascurve_ros.core.tuning import a_star, tune_chasm, tune_crater
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

X = 1.587  # fn tau_m of the paper's setup
CRATER = tune_crater(15.87, 0.14, 1.4)
CHASM = tune_chasm(15.87, 0.14, 1.4)


def brute_band(beta, gamma, x, tol, lo=0.3, hi=3.0, n=2_000_001):
    """Return the band around 1 with a* < tol found on a dense grid (spacing (hi-lo)/(n-1))."""
    r = np.linspace(lo, hi, n)
    inside = a_star(beta, gamma, r * x) < tol
    i1 = int(np.argmin(np.abs(r - 1.0)))
    assert inside[i1]
    below = np.flatnonzero(~inside[:i1])
    above = np.flatnonzero(~inside[i1:])
    return r[below[-1]], r[i1 + above[0]], r[1] - r[0]


def test_crater_is_about_three_times_as_insensitive_as_the_chasm():
    crater = insensitivity(CRATER.beta, CRATER.gamma, X)
    chasm = insensitivity(CHASM.beta, CHASM.gamma, X)
    # Measured: crater 0.14485 (0.93031 .. 1.07516), chasm 0.04777 (0.97670 .. 1.02447).
    ratio = crater.width / chasm.width
    print('insensitivity crater %.5f [%.5f, %.5f], chasm %.5f [%.5f, %.5f], ratio %.3f'
          % (crater.width, crater.low, crater.high, chasm.width, chasm.low, chasm.high, ratio))
    assert 2.7 < ratio < 3.3
    assert crater.low < chasm.low < 1.0 < chasm.high < crater.high
    # The rounded shapes of the experiment give the same picture.
    rounded = insensitivity(0.5, 1.26, X).width / insensitivity(0.75, 1.26, X).width
    assert rounded == pytest.approx(ratio, rel=0.01)


@pytest.mark.parametrize('beta, gamma', [(0.5, CRATER.gamma), (0.75, CHASM.gamma),
                                         (1.0 / 3.0, 3.0 / X), (0.3, 2.0 / X),
                                         (1.0, 2.0)])
def test_band_edges_match_a_dense_grid_and_sit_on_the_tolerance(beta, gamma):
    band = insensitivity(beta, gamma, X, tol=0.05)
    lo, hi, h = brute_band(beta, gamma, X, 0.05)
    # The grid's last outside points bracket the refined edges to within one grid step.
    assert lo <= band.low <= lo + h
    assert hi - h <= band.high <= hi
    assert a_star(beta, gamma, band.low * X) == pytest.approx(0.05, abs=1e-10)
    assert a_star(beta, gamma, band.high * X) == pytest.approx(0.05, abs=1e-10)
    assert band.width == pytest.approx(band.high - band.low, rel=1e-15)


def test_no_band_when_the_model_point_is_already_outside():
    # The S-curve and trapezoid at fn tau = 1.587 leave a* = 0.47 and 1.93 at the model.
    for beta, gamma in ((0.5, 1.0), (0.0, 1.0)):
        assert a_star(beta, gamma, X) > 0.05
        band = insensitivity(beta, gamma, X)
        assert band.width == 0.0 and math.isnan(band.low) and math.isnan(band.high)


def test_unbounded_band_and_band_down_to_zero():
    # 2 / gamma < tol: a* never reaches the tolerance.
    band = insensitivity(0.5, 50.0, X)
    assert band.width == math.inf and band.low == 0.0 and band.high == math.inf
    # Above the ratio where the envelope 2 / (pi beta gamma^2 r x) falls below tol the band
    # cannot end: a lower edge only.
    band = insensitivity(1.0, 6.0 / X, X, tol=0.3)
    assert 0.0 < band.low < 1.0 and band.high == math.inf
    assert a_star(1.0, 6.0 / X, band.low * X) == pytest.approx(0.3, abs=1e-10)
    # A mode far below the profile's bandwidth (fn tau = 0.005): a* ~ 2 pi fn tau r < tol.
    band = insensitivity(0.5, 1.0, 0.005)
    assert band.low == 0.0 and 1.0 < band.high < math.inf
    assert a_star(0.5, 1.0, band.high * 0.005) == pytest.approx(0.05, abs=1e-10)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.floats(0.05, 1.0), st.floats(0.6, 3.0), st.floats(0.3, 6.0))
def test_band_is_contiguous_and_below_tolerance(beta, gamma, x):
    band = insensitivity(beta, gamma, x)
    if band.width == 0.0:
        assert a_star(beta, gamma, x) >= 0.05
        return
    assert band.low <= 1.0 <= band.high
    hi = min(band.high, 50.0)
    r = np.linspace(band.low, hi, 20001)[1:-1]
    assert np.all(a_star(beta, gamma, r * x) < 0.05 + 1e-12)


def test_sensitivity_curve_is_eq12_over_the_ratio():
    r, a = sensitivity_curve(CRATER.beta, CRATER.gamma, X)
    assert r[0] == 0.5 and r[-1] == 1.5 and r.shape == a.shape
    np.testing.assert_allclose(a, [a_star(CRATER.beta, CRATER.gamma, ri * X) for ri in r],
                               rtol=1e-13, atol=1e-16)
    assert a[np.argmin(np.abs(r - 1.0))] < 1e-12
    r2, a2 = sensitivity_curve(0.75, 1.26, X, ratios=[0.9, 1.0, 1.1])
    assert list(r2) == [0.9, 1.0, 1.1] and a2.shape == (3,)
    # Within the crater's band the crater is lower than the chasm at a 10 % error.
    assert a_star(CRATER.beta, CRATER.gamma, 0.9 * X) < a_star(CHASM.beta, CHASM.gamma, 0.9 * X)


def test_contour_map_shape_values_and_zeros():
    betas = np.linspace(0.0, 1.0, 101)
    gammas = np.linspace(0.5, 2.5, 201)
    z = contour_map(X, betas, gammas)
    assert z.shape == (201, 101)
    assert z[37, 12] == pytest.approx(a_star(betas[12], gammas[37], X), rel=1e-14)
    # The C2 line gamma = 2 / X is a zero for every beta (a chasm valley of Fig. 5).
    line = contour_map(X, betas, [2.0 / X])
    assert np.all(line < 1e-12)


@pytest.mark.parametrize('call, message', [
    (lambda: insensitivity(0.5, 1.26, X, tol=0.0), r'tol must be finite and > 0, got 0\.0'),
    (lambda: insensitivity(1.2, 1.26, X), r'beta must be in \[0, 1\], got 1\.2'),
    (lambda: insensitivity(0.5, 1.26, -1.0), r'fn_tau must be in \[0.001, 1000\], got -1\.0'),
    (lambda: sensitivity_curve(0.5, 1.26, X, ratios=[1.0, -0.5]),
     r'ratios must be finite and > 0, got -0\.5'),
    (lambda: contour_map(X, [0.5, math.nan], [1.0]), r'betas must be in \[0, 1\], got nan'),
    (lambda: contour_map(X, [0.5], [0.0]), r'gammas must be finite and > 0, got 0\.0'),
])
def test_invalid_input(call, message):
    with pytest.raises(AscurveValueError, match=message):
        call()


@pytest.mark.parametrize('fn_tau', [1e-300, 1e-4, 1e4, 1e300])
def test_insensitivity_outside_the_searchable_range_is_an_error_not_a_hang(fn_tau):
    with pytest.raises(AscurveValueError, match=r'fn_tau must be in \[0.001, 1000\]'):
        insensitivity(0.5, 1.26, fn_tau)
