"""Robust tuning: the continuous-band worst case, the target on the paper's plant, bad input."""

import math
import warnings

from ascurve_ros.core import ringing, robust
from ascurve_ros.core.beam import Beam, settling
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.robust import settled_at, tune_robust, worst_case
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

PAPER = {'vmax': 0.14, 'amax': 1.4}
FN, ZETA, TOL, D = 15.87, 0.015, 0.1, 0.27


def test_worst_case_is_the_sup_over_the_continuous_band():
    # The reported worst case is never below any exact instant in the band, and a dense
    # scalar sweep with core.beam comes within 1e-6 of it.
    prof = plan_move(0.0, D, beta=0.5, gamma=1.26, **PAPER)
    worst, f_worst = worst_case(prof, FN, 0.1, ZETA, TOL)
    freqs = FN * np.linspace(0.9, 1.1, 801)
    brute = [max(prof.duration, settling(prof, Beam(f, ZETA), TOL).settled_at_s) for f in freqs]
    assert worst >= max(brute) - 1e-12
    assert worst == pytest.approx(max(brute), rel=1e-6)
    assert settled_at(prof, Beam(f_worst, ZETA), TOL) == pytest.approx(worst, rel=1e-6)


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
    # A search that finds only the plain S-curve (worse than the crater on this plant): the
    # crater is returned, as a fallback with its reason, not as a robust result.
    def s_curve_only(problem, seeds, tm, best_seed, search):
        w, f = problem.worst(0.5, 1.0)
        return (0.5, 1.0), float(w[0]), float(f[0])
    monkeypatch.setattr(robust, '_search', s_curve_only)
    robust.clear_cache()
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    assert r.fallback is not None and 'crater' in r.fallback
    assert (r.beta, r.gamma) == pytest.approx((0.5, 2 / 1.587))
    assert r.worst_settled_at_s == r.crater_worst_settled_at_s
    robust.clear_cache()


def test_a_repeated_problem_is_tuned_once():
    robust.clear_cache()
    args = dict(distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0, tol=TOL, **PAPER)
    first = tune_robust(FN, **args)
    assert tune_robust(FN, **args) is first
    assert tune_robust(FN, **dict(args, distance=-D)) is first  # the direction does not matter
    assert tune_robust(FN, **dict(args, distance=0.2)) is not first


@pytest.mark.parametrize('kwargs, match', [
    ({'distance': 0.0}, 'distance must be non-zero'),
    ({'distance': math.nan}, 'distance'),
    ({'band': 1.0}, r'band must be in \[0, 1\), got 1.0'),
    ({'band': math.nan}, 'band'),
    ({'damping_ratio': -0.1}, 'damping_ratio'),
    ({'jmax': 5.0}, 'jmax = 5.0 is below the smallest jerk'),
    ({'jmax': -1.0}, 'jmax'),
    ({'tol': 0.0}, 'tol'),
    ({'damping_ratio': 1.5}, 'damping_ratio'),
    ({'search': 'slow'}, "search must be one of fast, thorough, got 'slow'"),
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
    # The context's search reaches the tuner (and its cache keeps the two apart).
    thorough = tune('robust', FN, context=MoveContext(**dict(vars(ctx), search='thorough')),
                    **PAPER)
    assert thorough is tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=28.0,
                                   tol=TOL, search='thorough', **PAPER)
    assert thorough is not direct and thorough.candidates > direct.candidates


def test_jerk_limit_is_held_exactly_at_the_edge_of_the_search():
    # jmax = 14.1 puts beta_min = 1.4 / (14.1 * 0.1) = 0.99290780141... between grid points;
    # the chosen beta must not be rounded below it.
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=14.1, tol=TOL, **PAPER)
    prof = plan_move(0.0, D, beta=r.beta, gamma=r.gamma, **PAPER)
    assert prof.jerk_accel <= 14.1 and prof.jerk_decel <= 14.1


@pytest.mark.parametrize('beta_min', [0.997, 1.0])
@pytest.mark.parametrize('search', ['fast', 'thorough'])
def test_a_jerk_limit_that_leaves_beta_less_than_a_grid_step_still_tunes(beta_min, search):
    # The scans' fine grid is then two betas wide (one at beta_min = 1), and the line of the
    # box's top edge between its corners is empty: it raised IndexError before empty lines
    # were left out (with the tolerance 0.01, where the box reaches gamma 4; measured).
    # beta_min = 1 is the smallest jerk itself, amax^2 / vmax, as the error message names it.
    jmax = 1.4 ** 2 / 0.14 if beta_min == 1.0 else 1.4 / (beta_min * 0.1)
    tol = 0.01
    r = tune_robust(FN, distance=D, band=0.1, damping_ratio=ZETA, jmax=jmax, tol=tol,
                    search=search, **PAPER)
    prof = plan_move(0.0, D, beta=r.beta, gamma=r.gamma, **PAPER)
    assert r.beta >= beta_min - 1e-12
    assert prof.jerk_accel <= jmax * (1.0 + 1e-12) and prof.jerk_decel <= jmax * (1.0 + 1e-12)
    worst, _ = worst_case(prof, FN, 0.1, ZETA, tol)
    assert math.isfinite(r.worst_settled_at_s)
    assert r.worst_settled_at_s == pytest.approx(worst, rel=1e-9)


@settings(max_examples=25, derandomize=True, deadline=None)
@given(fn=st.floats(3.0, 50.0), fn_tau=st.floats(0.3, 5.0), amax=st.floats(0.5, 20.0),
       moves=st.floats(-1.0, 1.5), zeta=st.floats(0.002, 0.05),
       band=st.one_of(st.just(0.0), st.floats(0.0, 0.25)), tols=st.floats(-2.5, -0.7),
       beta_min=st.one_of(st.none(), st.sampled_from([0.05, 0.995, 0.999, 1.0]),
                          st.floats(0.05, 1.0)))
def test_any_plant_of_the_issue_s_ranges_tunes_to_a_shape_inside_the_limits(
        fn, fn_tau, amax, moves, zeta, band, tols, beta_min):
    # The ranges of benchmarks/robust_reference.py's random plants, with the jerk limit's
    # extremes drawn too (beta_min 0.997 raised IndexError once; the stored plants never drew
    # beta_min > 0.995). Both searches: the shape holds the limits, the reported worst case is
    # the one worst_case finds for it, thorough is never worse and neither is worse than a
    # crater that keeps the jerk limit.
    tau = fn_tau / fn
    vmax = amax * tau
    distance, tol = vmax * tau * 10.0 ** moves, amax * 10.0 ** tols
    jmax = None if beta_min is None else amax / (beta_min * tau)
    found = {}
    for search in ('fast', 'thorough'):
        r = tune_robust(fn, vmax, amax, distance, band=band, damping_ratio=zeta, jmax=jmax,
                        tol=tol, search=search)
        assert (beta_min or 0.0) - 1e-12 <= r.beta <= 1.0 and 1.0 <= r.gamma <= 64.0
        prof = plan_move(0.0, distance, beta=r.beta, gamma=r.gamma, vmax=vmax, amax=amax)
        if jmax is not None:
            assert max(prof.jerk_accel, prof.jerk_decel) <= jmax * (1.0 + 1e-9)
        worst, _ = worst_case(prof, fn, band, zeta, tol)
        assert r.worst_settled_at_s == pytest.approx(worst, rel=1e-9)
        if not r.crater_exceeds_jerk:
            assert r.worst_settled_at_s <= r.crater_worst_settled_at_s * (1.0 + 1e-12)
        found[search] = r.worst_settled_at_s
    assert found['thorough'] <= found['fast']


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.floats(0.001, 10.0), st.floats(0.01, 100.0))
def test_the_smallest_jerk_the_error_names_is_accepted(vmax, amax):
    # jmax = amax^2 / vmax gives beta_min = 1 in exact arithmetic, and came out a rounding
    # above 1, then refused, for about 17 % of limits (measured).
    problem, _ = robust._problem((robust.Mode(15.87, 0.01, 0.1),), vmax, amax, 0.27,
                                 amax ** 2 / vmax, 0.1)
    assert problem.beta_min == pytest.approx(1.0, rel=1e-12) and problem.beta_min <= 1.0
    with pytest.raises(AscurveValueError, match='below the smallest jerk'):
        robust._problem((robust.Mode(15.87, 0.01, 0.1),), vmax, amax, 0.27,
                        0.999 * amax ** 2 / vmax, 0.1)


def test_undamped_mode_rings_on_and_raises_no_warning():
    # zeta = 0: the ringing never decays, so over a band the worst case is the end of the move
    # where the residual amplitude stays below tol everywhere and inf where it reaches tol.
    # No RuntimeWarning (band_worst used to overflow on the infinite decay time).
    mode = ringing.Mode(FN, 0.0, 0.1)
    tm = ringing.move_timing(D, 0.14, 1.4, 0.5, 1.26)
    freqs = np.linspace(*mode.limits, 20001)
    peak = np.abs(ringing.end_phasor(tm, np.array([1.26]), freqs, 0.0)).max()
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        below, _ = ringing.band_worst(D, 0.14, 1.4, 0.5, 1.26, [mode], 1.001 * peak)
        above, _ = ringing.band_worst(D, 0.14, 1.4, 0.5, 1.26, [mode], 0.999 * peak)
        robust.clear_cache()
        r = tune_robust(FN, distance=D, band=0.1, damping_ratio=0.0, jmax=28.0, tol=0.3,
                        **PAPER)
    assert below[0] == pytest.approx(float(tm['duration']), rel=1e-12)
    assert above[0] == math.inf
    # The tuned shape ends settled: its ringing stays below the band over the whole band.
    assert r.worst_settled_at_s == pytest.approx(r.move_duration_s, rel=1e-12)
    tm_r = ringing.move_timing(D, 0.14, 1.4, r.beta, r.gamma)
    assert np.abs(ringing.end_phasor(tm_r, np.array([r.gamma]), freqs, 0.0)).max() < 0.3


def _paper_problem():
    mode = ringing.Mode(FN, ZETA, 0.1)
    problem, _ = robust._problem((mode,), 0.14, 1.4, D, 28.0, TOL)
    start = np.array([0.5, 1.26])
    windows = robust._windows(problem, start)
    worst, where = problem.worst(start[0], start[1])
    return problem, start, windows, float(where[0])


def test_compiled_pattern_search_makes_the_moves_of_one_step_at_a_time():
    # The kernel evaluates batches of steps, screened and limited by the centre's value; a
    # plain search, one step at a time on the full windows, must end at the same shape.
    problem, start, windows, where = _paper_problem()
    step = np.array([0.02, 0.03])
    estimate = robust._start_value(problem, start, windows)
    got, value = problem.search('pattern_search', start, estimate, windows, where,
                                float(step[0]), float(step[1]), robust.POLISH_OFFSETS,
                                robust.POLISH_STEPS, robust.POLISH_BATCH,
                                robust.POLISH_BATCH_AFTER_MOVE)
    lo, hi = np.array([problem.beta_min, 1.0]), np.array([1.0, robust.GAMMA_MAX])
    centre, best, moves = start, estimate, 0
    for _ in range(robust.POLISH_STEPS):
        pts = np.clip(centre + robust.POLISH_OFFSETS * step, lo, hi)
        v = problem.on_windows(pts, windows)
        j = int(np.argmin(v))
        if v[j] < best:
            centre, best, moves = pts[j], float(v[j]), moves + 1
        else:
            step = step / 2.0
    assert moves >= 2 and best < estimate
    np.testing.assert_allclose(got, centre, rtol=0, atol=1e-15)
    assert value == pytest.approx(best, rel=1e-12)
    assert value == pytest.approx(problem.on_windows(got[None], windows)[0], rel=1e-12)


def test_compiled_walk_makes_the_moves_of_one_step_at_a_time():
    problem, start, windows, where = _paper_problem()
    ang = np.arange(robust.VALLEY_DIRECTIONS) * (2.0 * np.pi / robust.VALLEY_DIRECTIONS)
    dirs = np.column_stack((np.cos(ang), np.sin(ang))) * np.array([0.01, 0.02])
    lengths = np.array([1.0, 0.25])
    estimate = robust._start_value(problem, start, windows)
    got, value = problem.search('walk_search', start, estimate, windows, where, dirs, lengths,
                                robust.WALK_SHRINK, robust.EDGE_LEAST, robust.EDGE_STEPS,
                                robust.VALLEY_BATCH, robust.VALLEY_BATCH_AFTER_MOVE)
    lo, hi = np.array([problem.beta_min, 1.0]), np.array([1.0, robust.GAMMA_MAX])
    centre, best, r, moves = start, estimate, 1.0, 0
    for _ in range(robust.EDGE_STEPS):
        pts = np.clip(centre + r * lengths[:, None, None] * dirs[None], lo, hi).reshape(-1, 2)
        v = problem.on_windows(pts, windows)
        j = int(np.argmin(v))
        if v[j] < best:
            centre, best, moves = pts[j], float(v[j]), moves + 1
            r = r * 2.0 * lengths[j // len(dirs)]
        else:
            r = r * lengths[-1] / robust.WALK_SHRINK
            if r < robust.EDGE_LEAST:
                break
    assert moves >= 2 and best < estimate
    np.testing.assert_allclose(got, centre, rtol=0, atol=1e-15)
    assert value == pytest.approx(best, rel=1e-12)
