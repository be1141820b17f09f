"""Tests of core.measure: settling and ring frequency from sampled tip acceleration."""

import math

from ascurve_ros.core.beam import Beam, settling, tip_response
from ascurve_ros.core.measure import estimate_ring, history_reason, settling_from_samples
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

DT, ZETA, TOL = 0.003, 0.015, 0.1


def ring(fn, zeta, amp, t, phase=0.4):
    wn = 2 * math.pi * fn
    return amp * np.exp(-zeta * wn * t) * np.cos(wn * math.sqrt(1 - zeta ** 2) * t + phase)


def test_ring_fit_on_a_clean_14_28_hz_ring():
    t = np.arange(0.0, 2.0, DT)
    fit = estimate_ring(t, ring(14.28, ZETA, 0.3, t))
    assert fit.fn_hz == pytest.approx(14.28, rel=1e-8)
    assert fit.zeta == pytest.approx(ZETA, rel=1e-6)
    assert fit.amplitude == pytest.approx(0.3, rel=1e-6)
    assert fit.n_samples == t.size


@pytest.mark.parametrize('noise', [0.01, 0.05])
def test_ring_fit_with_noise_and_jitter(noise):
    # Sensor noise (1/30 and 1/6 of the initial amplitude) and 0.2 ms timestamp jitter, seeded.
    rng = np.random.default_rng(14)
    t = np.arange(0.0, 2.0, DT) + rng.uniform(-2e-4, 2e-4, 667)
    y = ring(14.28, ZETA, 0.3, t) + rng.normal(0.0, noise, t.size)
    fit = estimate_ring(t, y)
    assert abs(fit.fn_hz - 14.28) < 0.01 * 14.28  # the 1 % the retuning needs
    assert abs(fit.fn_hz - 14.28) < 5 * fit.fn_std_hz  # an honest uncertainty
    assert 0.0 < fit.fn_std_hz < 0.05
    assert fit.zeta == pytest.approx(ZETA, rel=0.15)
    assert fit.rms_residual == pytest.approx(noise, rel=0.15)


def test_ring_fit_across_frequencies():
    t = np.arange(0.0, 1.5, DT)
    for fn in (3.0, 9.5, 15.87, 40.0, 90.0):
        assert estimate_ring(t, ring(fn, 0.03, 1.0, t, phase=1.1)).fn_hz == pytest.approx(
            fn, rel=1e-6)


def test_ring_fit_needs_a_signal():
    t = np.arange(0.0, 1.0, DT)
    assert math.isnan(estimate_ring(t, np.zeros_like(t)).fn_hz)
    assert math.isnan(estimate_ring(t[:5], ring(14.28, ZETA, 1.0, t[:5])).fn_hz)


def simulated_move(shape, fn, seconds_after=3.0, t_start=100.0):
    move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=shape[0], gamma=shape[1])
    t = np.arange(int((move.duration + seconds_after) / DT)) * DT
    tip = tip_response(move, Beam(fn, ZETA), t)[1]
    return move, t + t_start, tip, t_start


@pytest.mark.parametrize('shape, fn', [((0.5, 1.0), 15.87), ((0.5, 1.0), 14.28),
                                       ((0.5, 1.26), 14.28), ((0.75, 1.26), 14.28)])
def test_sampled_settling_agrees_with_the_exact_instant(shape, fn):
    move, t, tip, t0 = simulated_move(shape, fn)
    m = settling_from_samples(t, tip, t0, t0 + move.duration, TOL, amax=1.4)
    exact = settling(move, Beam(fn, ZETA), TOL)
    # Interpolated crossing: well within a sample period of the exact one (measured < 0.5 ms
    # here; a crossing that only grazes the band between samples can be off by more).
    assert m['settled_at_s'] == pytest.approx(exact.settled_at_s, abs=DT)
    assert m['settling_time_s'] == pytest.approx(exact.settling_time_s, abs=DT)
    assert m['settled'] is True
    after = t > t0 + move.duration
    assert m['residual_peak'] == pytest.approx(np.max(np.abs(tip[after])))
    assert m['residual_a_star'] == pytest.approx(m['residual_peak'] / 1.4)
    assert m['fn_estimate_hz'] == pytest.approx(fn, rel=1e-6)
    assert m['zeta_estimate'] == pytest.approx(ZETA, rel=1e-4)
    assert m['tolerance'] == TOL


def test_not_settled_inside_the_window_and_quiet_moves():
    move, t, tip, t0 = simulated_move((0.5, 1.0), 14.28, seconds_after=0.4)
    m = settling_from_samples(t, tip, t0, t0 + move.duration, TOL)
    assert m['settled'] is False
    assert m['settled_at_s'] == pytest.approx(t[-1] - t0)
    assert math.isnan(m['residual_a_star'])
    quiet = settling_from_samples(t, tip, t0, t0 + move.duration, 100.0)
    assert quiet['settled'] and quiet['settled_at_s'] == 0.0 and quiet['settling_time_s'] == 0.0


def test_no_samples_after_the_end():
    t = np.arange(0.0, 1.0, DT)
    m = settling_from_samples(t, np.sin(t), 0.0, 2.0, TOL)
    assert m['residual_peak'] == 0.0 and math.isnan(m['fn_estimate_hz'])


@pytest.mark.parametrize('args, message', [
    (([0.0, 0.1], [0.0], 0.0, 1.0, TOL), 'same length'),
    (([0.0, 0.0], [0.0, 0.0], 0.0, 1.0, TOL), 'strictly increasing'),
    (([0.0, math.nan], [0.0, 0.0], 0.0, 1.0, TOL), 'finite'),
    (([0.0, 0.1], [0.0, math.inf], 0.0, 1.0, TOL), 'finite'),
    (([0.0, 0.1], [0.0, 0.0], 0.0, 1.0, 0.0), r'tol must be finite and > 0, got 0\.0'),
    (([0.0, 0.1], [0.0, 0.0], 1.0, 0.5, TOL), 't_end must be >= t_start'),
    (([0.0, 0.1], [0.0, 0.0], math.nan, 1.0, TOL), 't_start must be finite, got nan'),
])
def test_invalid_input(args, message):
    with pytest.raises(AscurveValueError, match=message):
        settling_from_samples(*args)


def test_a_record_cut_while_still_ringing_is_not_settled():
    # A lightly damped S-curve rings for seconds after its end; cutting the record at any phase
    # of the ringing (here 22 cuts over one period, some next to a zero crossing with the last
    # sample inside the band) must never report it settled.
    from ascurve_ros.core.beam import Beam, settling, tip_response
    from ascurve_ros.core.profile import plan_move
    prof = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.0)
    beam = Beam(15.87, 0.005)
    assert settling(prof, beam, 0.1).settled_at_s > 6.0
    dt = 1 / 333.0
    for window in np.linspace(3.0, 3.063, 22):
        t = np.arange(0.0, prof.duration + window, dt)
        _, tip = tip_response(prof, beam, t)
        m = settling_from_samples(t, tip, 0.0, prof.duration, 0.1, amax=1.4)
        assert not m['settled'], (window, m['settled_at_s'])


def test_history_reason_tells_a_late_start_from_a_dropped_history():
    start = 10_000_000_000
    # The history reaches the start (or holds nothing): no reason.
    assert history_reason(None, None, start) is None
    assert history_reason(start, None, start) is None
    assert history_reason(start - 3, start + 5, start) is None
    # Samples began after the start and none were dropped: the monitor heard them late.
    assert history_reason(start + 250_000_000, None, start) == (
        "tip samples start 0.250 s after the move's start")
    # Only samples from before the start were dropped: still a late (or gapped) start.
    assert 'start 0.100 s after' in history_reason(start + 100_000_000, start - 1, start)
    # The bounded history dropped samples of the move: it is longer than the history.
    assert history_reason(start + 100_000_000, start, start) == (
        'the move is longer than the sample history (buffer_s)')
    assert 'sample history' in history_reason(start + 100_000_000, start + 99_000_000, start)
