"""Robust tuning: vectorised residual, exact worst case, the target on the paper's plant."""

import math

from ascurve_ros.core import robust
from ascurve_ros.core.beam import Beam, residual, settling
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.robust import (envelope_settled_at, residual_phasor, settled_at,
                                     tune_robust, worst_case)
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

PAPER = {'vmax': 0.14, 'amax': 1.4}
FN, ZETA, TOL, D = 15.87, 0.015, 0.1, 0.27


def _random_moves(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        beta = 0.0 if rng.random() < 0.15 else rng.uniform(0.0, 1.0)
        gamma = rng.uniform(0.4, 3.0)
        start = rng.uniform(-1.0, 1.0)
        dist = rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-4, 0)
        yield plan_move(start, start + dist, vmax=rng.uniform(0.05, 1.0),
                        amax=rng.uniform(0.5, 20.0), beta=beta, gamma=gamma), rng.uniform(0.0, 0.2)


def test_residual_phasor_matches_exact_beam_response():
    # The kink-sum phasor and the segment-by-segment closed form of core.beam are two
    # independent derivations of the same free ringing; they must agree to rounding.
    for prof, zeta in _random_moves(60, seed=7):
        freqs = np.array([3.0, 9.5, 15.87, 40.0])
        a, b = residual_phasor(prof, freqs, zeta)
        for f, ai, bi in zip(freqs, a, b):
            ref = residual(prof, Beam(f, zeta))
            scale = max(1.0, ref.amplitude)
            assert math.hypot(ai, bi) == pytest.approx(ref.amplitude, abs=1e-9 * scale)
            assert ai == pytest.approx(ref.tip_acc, abs=1e-9 * scale)


def test_envelope_bound_is_an_upper_bound_within_half_a_period():
    for prof, zeta in _random_moves(30, seed=11):
        zeta = max(zeta, 0.005)
        freqs = np.array([5.0, 15.87, 31.0])
        bound = envelope_settled_at(prof, freqs, zeta, TOL)
        for f, ub in zip(freqs, bound):
            exact = settled_at(prof, Beam(f, zeta), TOL)
            assert exact <= ub + 1e-9
            assert exact >= ub - 0.5 / f - 1e-9


def test_worst_case_equals_brute_force_over_the_same_frequencies():
    prof = plan_move(0.0, D, beta=0.5, gamma=1.26, **PAPER)
    worst, f_worst = worst_case(prof, FN, 0.1, ZETA, TOL, n=41)
    brute = [max(prof.duration, settling(prof, Beam(f, ZETA), TOL).settled_at_s)
             for f in FN * np.linspace(0.9, 1.1, 41)]
    assert worst == pytest.approx(max(brute), abs=1e-12)
    assert f_worst == pytest.approx(FN * np.linspace(0.9, 1.1, 41)[int(np.argmax(brute))])


def test_paper_plant_target_beats_crater_and_zvd_figure():
    # Issue target: jerk <= 28 m/s^3, fn uncertain by +-10 %: worst settling instant <= 2.11 s
    # from the start of the 0.27 m move (crater about 2.55 s).
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    assert r.fallback is None
    assert r.worst_settled_at_s <= 2.11
    assert r.crater_worst_settled_at_s == pytest.approx(2.55, abs=0.01)
    assert r.worst_settled_at_s < r.crater_worst_settled_at_s - 0.4
    prof = plan_move(0.0, D, beta=r.beta, gamma=r.gamma, **PAPER)
    assert prof.jerk_accel <= 28.0 + 1e-9 and prof.jerk_decel <= 28.0 + 1e-9
    assert r.gamma >= 1.0
    # Independent check on a denser band than the tuner used, with the scalar exact instant.
    dense = [settled_at(prof, Beam(f, ZETA), TOL) for f in FN * np.linspace(0.9, 1.1, 401)]
    assert max(dense) <= 2.11
    assert max(dense) == pytest.approx(r.worst_settled_at_s, abs=1e-3)


def test_deterministic_and_direction_free():
    a = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    b = tune_robust(FN, distance=-D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    assert (a.beta, a.gamma, a.worst_settled_at_s) == (b.beta, b.gamma, b.worst_settled_at_s)


def test_short_move_is_tuned_for_its_own_timing():
    # A 2 cm move never reaches vmax, so the crater's zeros are off the pole; the robust
    # search plans every candidate for the real distance.
    r = tune_robust(FN, distance=0.02, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL,
                    **PAPER)
    assert r.worst_settled_at_s < r.crater_worst_settled_at_s


def test_falls_back_to_crater_with_reason(monkeypatch):
    # Restrict the search to the plain S-curve: only the crater (always a candidate) can win,
    # and then it is reported as a fallback, not as a robust result.
    monkeypatch.setattr(robust, '_grid', lambda lo, hi, step: np.array([lo]))
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    assert r.fallback is not None and 'crater' in r.fallback
    assert (r.beta, r.gamma) == pytest.approx((0.5, 2 / 1.587))
    assert r.worst_settled_at_s == r.crater_worst_settled_at_s


@pytest.mark.parametrize('kwargs, match', [
    ({'distance': 0.0}, 'distance must be non-zero'),
    ({'distance': math.nan}, 'distance'),
    ({'band': 0.7}, r'band must be in \[0, 0.5\]'),
    ({'jmax': 5.0}, 'jmax = 5.0 is below the smallest jerk'),
    ({'jmax': -1.0}, 'jmax'),
    ({'tol': 0.0}, 'tol'),
    ({'damping_ratio': 1.5}, 'damping_ratio'),
])
def test_invalid_input_names_the_value(kwargs, match):
    args = {'distance': D, 'band': 0.1, 'damping_ratio': ZETA, 'jmax': 28.0, 'tol': TOL}
    args.update(kwargs)
    with pytest.raises(AscurveValueError, match=match):
        tune_robust(FN, **args, **PAPER)


def test_registered_as_a_tuning_mode():
    from ascurve_ros.core.tuning import MoveContext, tune, TUNERS
    assert 'robust' in TUNERS
    ctx = MoveContext(distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL)
    r = tune('robust', FN, context=ctx, **PAPER)
    direct = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL,
                         **PAPER)
    assert (r.mode, r.beta, r.gamma) == ('robust', direct.beta, direct.gamma)
    with pytest.raises(AscurveValueError, match='robust tuning needs the move'):
        tune('robust', FN, **PAPER)


def test_jerk_limit_is_held_exactly_at_the_edge_of_the_search():
    # jmax = 14.1 puts beta_min = 1.4 / (14.1 * 0.1) = 0.99290780141... between grid points;
    # the chosen beta must not be rounded below it.
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=14.1, tol=TOL, **PAPER)
    prof = plan_move(0.0, D, beta=r.beta, gamma=r.gamma, **PAPER)
    assert prof.jerk_accel <= 14.1 and prof.jerk_decel <= 14.1
