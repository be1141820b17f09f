"""The band-robust jerk-limited shape beats ZVD on a trapezoid over +-10 % within jerk 28."""

from ascurve_ros.core.bandshape import plan_band_shape
from ascurve_ros.core.beam import Beam, residual
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.robust import settled_at
from ascurve_ros.core.shapers import make_shaper, shape
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

#: The paper's plant and move (DESIGN.md), jerk limit 28 m/s^3, +-10 % band.
D, VMAX, AMAX, JMAX, FN, ZETA, TOL, BAND = 0.27, 0.14, 1.4, 28.0, 15.87, 0.015, 0.1, 0.1
#: ZVD on a trapezoid, the best worst case before (infinite jerk), and the rigid-body limit.
ZVD_WORST = 2.092
RIGID = D / VMAX + VMAX / AMAX


@pytest.fixture(scope='module')
def paper():
    return plan_band_shape(D, VMAX, AMAX, JMAX, FN, band=BAND, damping_ratio=ZETA, tol=TOL)


def _band(n):
    return FN * np.linspace(1.0 - BAND, 1.0 + BAND, n)


def test_worst_case_over_a_dense_sweep_beats_zvd_on_a_trapezoid(paper):
    freqs = _band(2001)
    values = np.array([settled_at(paper.motion, Beam(f, ZETA), TOL) for f in freqs])
    worst = float(values.max())
    assert worst < ZVD_WORST
    # Settled at the end of the move on every frequency: the worst case is the duration,
    # which is above the rigid-body limit, and the planner reports the same figure.
    np.testing.assert_allclose(values, paper.duration_s, rtol=0, atol=1e-12)
    assert RIGID < paper.duration_s
    assert paper.worst_settled_at_s == pytest.approx(worst, abs=1e-12)
    # ZVD on a trapezoid, shaped and evaluated the same way, on the same frequencies.
    trap = plan_move(0.0, D, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    zvd = shape(trap, make_shaper('zvd', FN, ZETA))
    zvd_worst = max(settled_at(zvd, Beam(f, ZETA), TOL) for f in freqs[::4])
    assert worst < zvd_worst - 0.005


def test_the_ringing_left_matches_the_exact_beam_at_the_designed_frequencies(paper):
    freqs = _band(paper.frequencies)
    amp = np.array([residual(paper.motion, Beam(f, ZETA)).amplitude for f in freqs])
    np.testing.assert_allclose(amp.max(), paper.residual_bound, rtol=1e-6)
    assert amp.max() <= 0.9 * TOL * (1.0 + 1e-9)


def test_jerk_acceleration_and_speed_limits_hold_and_the_move_lands(paper):
    m = paper.motion
    assert m.peak_jerk <= JMAX
    assert np.isfinite(m.peak_jerk) and m.peak_accel <= AMAX
    assert m.peak_velocity <= VMAX * (1.0 + 1e-12)
    assert m.target == pytest.approx(D, abs=1e-12)
    t = np.linspace(0.0, m.duration, 40001)
    p, v, a, j = m.sample(t)
    assert np.all(np.abs(j) <= JMAX) and np.all(np.abs(a) <= AMAX * (1.0 + 1e-12))
    # No reversal: the speed stays in [0, vmax], the position never passes the target.
    assert v.min() >= -1e-12 and np.all(np.diff(p) >= -1e-15)
    # The acceleration is continuous (finite jerk): its steps are what jerk 28 gives.
    assert np.max(np.abs(np.diff(a))) <= JMAX * (t[1] - t[0]) * (1.0 + 1e-9)
    assert paper.time_optimal_s < paper.duration_s


def test_a_negative_move_from_any_start_mirrors_the_positive_one():
    up = plan_band_shape(D, VMAX, AMAX, JMAX, FN, band=0.0, damping_ratio=ZETA)
    down = plan_band_shape(-D, VMAX, AMAX, JMAX, FN, band=0.0, damping_ratio=ZETA, start=0.5)
    assert down.motion.start == 0.5 and down.motion.target == pytest.approx(0.5 - D, abs=1e-12)
    t = np.linspace(0.0, up.duration_s, 501)
    np.testing.assert_allclose(0.5 - down.motion.sample(t)[0], up.motion.sample(t)[0],
                               atol=1e-12)
    assert down.worst_settled_at_s == up.worst_settled_at_s


@pytest.mark.parametrize('kwargs, match', [
    ({'distance': 0.0}, r'distance must be non-zero, got 0\.0'),
    ({'distance': 0.01}, r'distance must be at least 0\.0\d+ m .* got 0\.01'),
    ({'vmax': float('nan')}, r'vmax must be finite and > 0, got nan'),
    ({'jmax': -1.0}, r'jmax must be finite and > 0, got -1\.0'),
    ({'fn': 0.0}, r'fn must be finite and > 0, got 0\.0'),
    ({'band': 0.6}, r'band must be in \[0, 0\.5\], got 0\.6'),
    ({'damping_ratio': 1.0}, r'damping_ratio must be in \[0, 0\.99\], got 1\.0'),
    ({'tol': 0.0}, r'tol must be finite and > 0, got 0\.0'),
    ({'margin': 0.0}, r'margin must be in \(0, 0\.5\], got 0\.0'),
    ({'step': 0.05}, r'step must be at most 0\.01\d+ s .* got 0\.05'),
])
def test_bad_input_names_the_value_and_the_limit(kwargs, match):
    args = {'distance': D, 'vmax': VMAX, 'amax': AMAX, 'jmax': JMAX, 'fn': FN}
    args.update(kwargs)
    pos = [args.pop(k) for k in ('distance', 'vmax', 'amax', 'jmax', 'fn')]
    with pytest.raises(AscurveValueError, match=match):
        plan_band_shape(*pos, **args)


@pytest.mark.slow
@pytest.mark.parametrize('d, vmax, amax, jmax, fn, band, zeta, tol', [
    (0.5, 0.2, 1.0, 12.5, 12.3, 0.15, 0.02, 0.1),
    (0.12, 0.3, 3.0, 100.0, 22.0, 0.08, 0.01, 0.2),
    (0.27, 0.14, 1.4, 28.0, 15.87, 0.2, 0.015, 0.1),
    (0.4, 0.14, 1.4, 28.0, 5.0, 0.1, 0.005, 0.1),
])
def test_on_other_plants_it_settles_no_later_than_the_robust_as_curve(
        d, vmax, amax, jmax, fn, band, zeta, tol):
    from ascurve_ros.core.robust import tune_robust
    s = plan_band_shape(d, vmax, amax, jmax, fn, band=band, damping_ratio=zeta, tol=tol)
    freqs = fn * np.linspace(1.0 - band, 1.0 + band, 4001)
    worst = max(settled_at(s.motion, Beam(f, zeta), tol) for f in freqs)
    assert worst == pytest.approx(s.worst_settled_at_s, abs=1e-9)
    assert s.motion.peak_jerk <= jmax and s.motion.target == pytest.approx(d, abs=1e-12)
    robust = tune_robust(fn, vmax, amax, d, band=band, damping_ratio=zeta, jmax=jmax, tol=tol)
    assert worst <= robust.worst_settled_at_s
