"""Vectorised ringing: timing, phasor and settling instant against core.beam; band worst case."""

import math

from ascurve_ros.core import ringing
from ascurve_ros.core.beam import Beam, residual, settling
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.ringing import Mode
import numpy as np
import pytest


def _random_moves(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        beta = 0.0 if rng.random() < 0.15 else rng.uniform(0.0, 1.0)
        gamma = rng.uniform(1.0, 4.0)
        vmax, amax = rng.uniform(0.05, 1.0), rng.uniform(0.5, 20.0)
        d = 10 ** rng.uniform(-3.0, 0.3)
        zeta = rng.uniform(0.002, 0.05)
        tol = 10 ** rng.uniform(-2.5, -0.5)
        yield plan_move(0.0, d, vmax=vmax, amax=amax, beta=beta, gamma=gamma), zeta, tol


def test_timing_matches_plan_move_in_every_distance_case():
    cases = set()
    for prof, _, _ in _random_moves(300, seed=3):
        tm = ringing.move_timing(prof.distance, prof.vmax, prof.amax, prof.beta, prof.gamma)
        assert float(tm['duration']) == pytest.approx(prof.duration, rel=1e-12, abs=1e-15)
        assert float(tm['peak']) == pytest.approx(prof.peak_accel, rel=1e-12)
        cases.add(prof.case)
    assert cases == {'long', 'short_velocity', 'short_acceleration'}


def test_phasor_and_settling_match_the_segment_by_segment_beam():
    # Two independent derivations: the closed form over the move's eight kinks here, the
    # state carried across the seven segments and Brent's root in core.beam.
    freqs = np.array([3.0, 7.7, 15.87, 33.0, 50.0])
    worst = 0.0
    for prof, zeta, tol in _random_moves(200, seed=1):
        tm = ringing.move_timing(prof.distance, prof.vmax, prof.amax, prof.beta, prof.gamma)
        w = ringing.end_phasor(tm, prof.gamma, freqs, zeta)[:, 0]
        after = ringing.settle_after(w[:, None], freqs, zeta, tol)[:, 0]
        for f, wi, li in zip(freqs, w, after):
            beam = Beam(f, zeta)
            ref = residual(prof, beam)
            scale = max(1.0, ref.amplitude)
            assert abs(wi) == pytest.approx(ref.amplitude, abs=1e-9 * scale)
            assert wi.real == pytest.approx(ref.tip_acc, abs=1e-9 * scale)
            exact = max(prof.duration, settling(prof, beam, tol).settled_at_s)
            worst = max(worst, abs(prof.duration + li - exact))
    assert worst < 1e-10


def test_band_phasor_recurrence_matches_direct_exponentials():
    prof, zeta, _ = next(_random_moves(1, seed=5))
    tm = ringing.move_timing(prof.distance, prof.vmax, prof.amax,
                             np.full(100, prof.beta), np.full(100, prof.gamma))
    grid = ringing.band_phasor(tm, np.full(100, prof.gamma), 3.0, 0.37, 300, zeta)
    direct = ringing.end_phasor(tm, np.full(100, prof.gamma), 3.0 + 0.37 * np.arange(300), zeta)
    np.testing.assert_allclose(grid, direct, rtol=0, atol=1e-10 * np.abs(direct).max())


def _windowed_moves(seed, k=40):
    rng = np.random.default_rng(seed)
    beta, gamma = rng.uniform(0.05, 1.0, k), rng.uniform(1.0, 3.0, k)
    mode = Mode(15.87, 0.015, 0.1)
    lo, hi = mode.limits
    # An evenly spaced sweep, windows inside the band and windows clipped at its ends
    # (repeated end frequencies: not evenly spaced, evaluated directly).
    windows = [(mode, np.linspace(lo, hi, 24))] + [
        (mode, np.clip(fp + 0.01 * np.linspace(-3.0, 3.0, 11), lo, hi))
        for fp in (lo + 0.005, 14.9, 15.87, hi - 0.01)]
    return beta, gamma, mode, windows


def _numpy_window_worst(beta, gamma, windows, tol):
    """Return the windows' worst case from the numpy forms (direct phasors, every crossing)."""
    tm = ringing.move_timing(0.27, 0.14, 1.4, beta, gamma)
    worst = np.full(beta.size, -np.inf)
    for mode, f in windows:
        w = ringing.end_phasor(tm, gamma, f, mode.damping_ratio)
        after, h, frac, _ = ringing.settle_after(w, f, mode.damping_ratio, tol, tangency=True)
        tv, _ = ringing.tangent_peaks(h, frac)
        worst = np.maximum(worst, tm['duration'] + np.maximum(after.max(axis=0),
                                                              tv.max(axis=0)))
    return worst


def test_compiled_window_worst_matches_the_numpy_forms():
    # The kernel sweeps even windows by recurrence, solves only the crossings that can be a
    # move's largest and evaluates one move at a time: the same instants as the numpy forms.
    beta, gamma, mode, windows = _windowed_moves(seed=8)
    for tol in (0.02, 0.1, 0.5):
        compiled = ringing.window_worst(0.27, 0.14, 1.4, beta, gamma, windows, tol)
        np.testing.assert_allclose(compiled, _numpy_window_worst(beta, gamma, windows, tol),
                                   rtol=1e-12)
    one = [ringing.window_worst(0.27, 0.14, 1.4, beta[i:i + 1], gamma[i:i + 1], windows, 0.1)[0]
           for i in range(beta.size)]
    np.testing.assert_array_equal(ringing.window_worst(0.27, 0.14, 1.4, beta, gamma, windows,
                                                       0.1), one)


def _random_problem(rng, undamped=None, banded=None):
    """
    Return ``(distance, vmax, amax, mode, tol)`` of a random move and mode.

    Long and short moves; undamped and without a band a fifth of the time each, unless told.
    """
    vmax, amax = rng.uniform(0.05, 1.0), rng.uniform(0.5, 20.0)
    d = vmax * vmax / amax * 10 ** rng.uniform(-1.5, 1.5)
    undamped = rng.random() < 0.2 if undamped is None else undamped
    zeta = 0.0 if undamped else 10 ** rng.uniform(-2.7, -1.3)
    banded = rng.random() >= 0.2 if banded is None else banded
    band = rng.uniform(0.02, 0.25) if banded else 0.0
    mode = Mode(10 ** rng.uniform(0.5, 1.7), zeta, band)
    return d, vmax, amax, mode, amax * 10 ** rng.uniform(-2.5, -0.7)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_compiled_bound_and_zero_search_match_the_numpy_forms(seed):
    # sampled_bound (the tuner's lower bound) against sampled_worst, the zero search against
    # end_phasor, on long and short moves, damped and undamped, with and without a band.
    rng = np.random.default_rng(seed)
    zeros_found = 0
    for _ in range(8):
        d, vmax, amax, mode, tol = _random_problem(rng)
        modes, zeta = [mode], mode.damping_ratio
        b, g = rng.uniform(0.0, 1.0, 30), rng.uniform(1.0, 4.0, 30)
        for n in (10, 48):
            ref, _, samples = ringing.sampled_worst(d, vmax, amax, b, g, modes, tol, n,
                                                    tangents=True)
            got, got_f = ringing.sampled_bound(d, vmax, amax, b, g, modes, tol, n)
            # The tuner keeps the packed sweeps and passes them in: the same values.
            kept = ringing.sampled_bound(d, vmax, amax, b, g, modes, tol, n,
                                         pack=ringing.sweeps_pack(modes, tol, n))
            np.testing.assert_array_equal(kept[0], got)
            ref = ringing.sampled_worst(d, vmax, amax, b, g, modes, tol, n)[0]
            np.testing.assert_allclose(got, ref, rtol=1e-12)
            # Where the worst instant lies (ties, such as moves that end settled, may go to
            # any of the frequencies that reach it).
            f, inst = samples[0]
            at = np.abs(f[:, None] - got_f[None, :]).argmin(axis=0)
            ok = np.isfinite(ref)
            np.testing.assert_allclose(inst[at, np.arange(b.size)][ok], ref[ok], rtol=1e-12)
        # The compiled zero search (direct phasors, Newton): where it says the ringing at a
        # frequency vanishes, the numpy phasor does.
        f = np.full(b.size, modes[0].frequency_hz)
        zb, zg, done = ringing.kernels().zeros(d, vmax, amax, b, g, f, zeta, 10, 0.0, 0.05,
                                               4.0, 1e-10 * amax)
        tm = ringing.move_timing(d, vmax, amax, zb[done], zg[done])
        w = ringing.end_phasor(tm, zg[done], f[:1], zeta)[0]
        assert np.all(np.abs(w) < 1e-9 * amax), np.abs(w).max()
        zeros_found += int(done.sum())
    assert zeros_found > 0


@pytest.mark.parametrize('seed', [0, 1])
def test_compiled_sweep_pieces_match_the_numpy_forms(seed):
    # The kernel behind the tuner's peak and margin windows: settle_after with its tangency
    # pieces and tangent_peaks, on the band_phasor sweep, damped and undamped.
    rng = np.random.default_rng(seed)
    tangencies = 0
    for i in range(6):
        d, vmax, amax, mode, tol = _random_problem(rng, undamped=i == 0, banded=True)
        zeta = mode.damping_ratio
        b, g = rng.uniform(0.0, 1.0), rng.uniform(1.0, 4.0)
        f, after, h, frac, value, position = ringing.sweep_pieces(d, vmax, amax, b, g, mode,
                                                                  tol, 257)
        f0, df, m = mode.grid(257)
        tm = ringing.move_timing(d, vmax, amax, b, g)
        w = ringing.band_phasor(tm, np.array([g]), f0, df, m, zeta)
        with np.errstate(divide='ignore', invalid='ignore'):
            ref, ref_h, ref_frac, _ = ringing.settle_after(w, f, zeta, mode.tolerance(tol),
                                                           tangency=True)
            ref_value, ref_position = ringing.tangent_peaks(ref_h, ref_frac)
        np.testing.assert_allclose(after, ref[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(h, ref_h[:, 0], rtol=1e-12)
        np.testing.assert_allclose(frac, ref_frac[:, 0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(value, ref_value[:, 0], rtol=1e-9)
        np.testing.assert_allclose(position, ref_position[:, 0], rtol=1e-6, atol=1e-9)
        tangencies += int(np.isfinite(value).sum())
    assert tangencies > 0


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_compiled_grid_screen_is_the_last_extremum_of_the_numpy_forms(seed):
    # The thorough search's screen: a grid point is out when its move lasts the limit or when
    # at a screening frequency its last extremum at or above the tolerance (settle_after's
    # h minus frac half periods, a lower bound of the exact instant) comes at or after it.
    # Long moves (the kernel's products along a row) and short ones (direct), damped and
    # undamped, two dampings and tolerances among the frequencies.
    rng = np.random.default_rng(seed)
    kept = out = 0
    for i in range(6):
        d, vmax, amax, mode, tol = _random_problem(rng, undamped=i == 0 and seed == 0)
        other = Mode(mode.frequency_hz * 1.3, mode.damping_ratio * 0.5, 0.0)
        freqs = np.concatenate((mode.frequency_hz * rng.uniform(0.8, 1.2, 3),
                                [other.frequency_hz]))
        zetas = np.array([mode.damping_ratio] * 3 + [other.damping_ratio])
        tols = np.array([tol] * 3 + [2.0 * tol])
        betas, gammas = np.linspace(0.05, 1.0, 40), np.linspace(1.0, 4.0, 30)
        bb, gg = np.meshgrid(betas, gammas)
        b, g = bb.ravel(), gg.ravel()
        tm = ringing.move_timing(d, vmax, amax, b, g)
        lower = np.zeros(b.size)
        for f, zeta, tol_f in zip(freqs, zetas, tols):
            w = ringing.end_phasor(tm, g, np.array([f]), zeta)
            with np.errstate(divide='ignore', invalid='ignore'):
                that, h, frac, _ = ringing.settle_after(w, np.array([f]), zeta, tol_f,
                                                        tangency=True)
                wd = 2.0 * np.pi * f * math.sqrt(1.0 - zeta * zeta)
                last = np.nan_to_num(h - frac * np.pi / wd, nan=0.0, neginf=0.0)
            last = np.where(np.abs(w) >= tol_f, np.inf, 0.0) if zeta == 0.0 else last
            assert np.all(that[0] >= np.maximum(last[0], 0.0) - 1e-12)  # a lower bound
            lower = np.maximum(lower, np.maximum(last[0], 0.0))
        dur = tm['duration']
        bound = dur + lower
        limit = float(np.median(bound[np.isfinite(bound)]))
        want = (dur < limit) & (bound < limit)
        got = ringing.kernels().grid_screen(d, vmax, amax, betas[0], betas[1] - betas[0],
                                            betas.size, gammas[0], gammas[1] - gammas[0],
                                            gammas.size, freqs, zetas, tols, limit)
        clear = np.abs(bound - limit) > 1e-9 * limit
        np.testing.assert_array_equal(got[clear], want[clear])
        kept, out = kept + int(got.sum()), out + int((~got).sum())
    assert kept > 0 and out > 0


def test_window_worst_above_keeps_exact_values_below_it():
    beta, gamma, _, windows = _windowed_moves(seed=9)
    exact = ringing.window_worst(0.27, 0.14, 1.4, beta, gamma, windows, 0.1)
    cap = np.full(beta.size, float(np.median(exact)))
    capped = ringing.window_worst(0.27, 0.14, 1.4, beta, gamma, windows, 0.1, above=cap)
    below = exact < cap
    assert below.any() and (~below).any()
    np.testing.assert_array_equal(capped[below], exact[below])
    assert np.all(capped[~below] >= cap[~below])
    assert np.all(capped <= exact * (1.0 + 1e-15))


def test_undamped_ringing_above_the_band_never_settles():
    prof = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    tm = ringing.move_timing(0.27, 0.14, 1.4, 0.5, 1.0)
    w = ringing.end_phasor(tm, 1.0, np.array([12.0]), 0.0)
    assert ringing.settle_after(w, np.array([12.0]), 0.0, 1e-3)[0, 0] == math.inf
    assert ringing.settle_after(w, np.array([12.0]), 0.0, 10.0)[0, 0] == 0.0
    assert prof.duration == pytest.approx(float(tm['duration']))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_band_worst_is_the_sup_of_a_very_dense_sweep(seed):
    # The dense sweep can only approach the sup from below; the band worst case (tangencies
    # located by the phase wrap) must equal it within 1e-6, from above or a hair below.
    rng = np.random.default_rng(seed)
    for _ in range(6):
        fn = 10 ** rng.uniform(0.5, 1.7)
        tau = 10 ** rng.uniform(-0.5, 0.7) / fn
        amax = rng.uniform(0.5, 10.0)
        vmax = amax * tau
        d = vmax * tau * 10 ** rng.uniform(-1.0, 1.5)
        modes = [Mode(fn, 10 ** rng.uniform(-2.7, -1.3), rng.uniform(0.02, 0.25))]
        tol = amax * 10 ** rng.uniform(-2.5, -0.7)
        b, g = rng.uniform(0.0, 1.0, 3), rng.uniform(1.0, 3.0, 3)
        worst, _ = ringing.band_worst(d, vmax, amax, b, g, modes, tol)
        sweep, _, _ = ringing.sampled_worst(d, vmax, amax, b, g, modes, tol, 100001)
        assert np.all(worst >= sweep * (1.0 - 1e-6))
        np.testing.assert_allclose(worst, sweep, rtol=1e-6)


@pytest.mark.parametrize('seed', [0, 1])
def test_band_worst_where_the_ringing_phase_turns_fast(seed):
    # Light damping, long moves and tight bands: the ringing lasts tens of seconds, so its
    # phase turns by thousands of half periods across the band and a wrap hides between any
    # coarse samples; the branch and bound resolves it where it matters (from the phase's
    # rate) and must still match a sweep of 200001 exact instants within 1e-6.
    rng = np.random.default_rng(100 + seed)
    for _ in range(4):
        fn = rng.uniform(3.0, 8.0)
        tau = rng.uniform(0.5, 0.8) / fn * 5.0
        amax = rng.uniform(0.5, 5.0)
        vmax = amax * tau
        d = vmax * tau * rng.uniform(3.0, 15.0)
        modes = [Mode(fn, rng.uniform(0.002, 0.004), rng.uniform(0.1, 0.22))]
        tol = amax * 10 ** rng.uniform(-2.5, -2.0)
        b, g = rng.uniform(0.2, 1.0, 3), rng.uniform(1.0, 4.0, 3)
        worst, _ = ringing.band_worst(d, vmax, amax, b, g, modes, tol)
        sweep, _, _ = ringing.sampled_worst(d, vmax, amax, b, g, modes, tol, 200001)
        assert np.all(sweep - ringing.move_timing(d, vmax, amax, b, g)['duration'] > 5.0)
        assert np.all(worst >= sweep * (1.0 - 1e-6))
        np.testing.assert_allclose(worst, sweep, rtol=1e-6)
