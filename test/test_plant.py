"""Tests of core.plant: the sampled beam (first-order hold) and the stage models."""

import math

from ascurve_ros.core.beam import Beam, tip_response
from ascurve_ros.core.plant import BeamPlant, StageModel
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

DT = 0.003  # the paper's sampling period
ZETA = 0.015


def aligned_move():
    """Return a move whose every segment boundary falls on the 3 ms grid."""
    vmax, amax, beta, gamma = 0.084, 1.4, 0.5, 1.5  # tau_m = 60 ms: 30 ms and 45 ms segments
    d_l = (1 + beta) * (1 + gamma) * (vmax / amax) * vmax / 2
    # 300 ms cruise
    move = plan_move(0.0, d_l + vmax * 0.3, vmax=vmax, amax=amax, beta=beta, gamma=gamma)
    ends = np.concatenate((move.t0, [move.duration])) / DT
    assert np.allclose(ends, np.round(ends), atol=1e-9)
    return move


def sampled(move, seconds_after=1.0):
    n = int(math.ceil((move.duration + seconds_after) / DT))
    t = np.arange(n + 1) * DT
    return t, move.sample(t)


def run_beam(fn, acc):
    plant = BeamPlant(fn, ZETA, DT)
    return np.concatenate(([plant.tip_acc], plant.simulate(acc[1:]))), plant


def test_foh_is_exact_when_kinks_fall_on_samples():
    move = aligned_move()
    t, (_, _, acc, _) = sampled(move)
    tip, _ = run_beam(14.28, acc)
    exact = tip_response(move, Beam(14.28, ZETA), t)[1]
    assert np.max(np.abs(exact)) > 0.3
    np.testing.assert_allclose(tip, exact, atol=1e-10)


@pytest.mark.parametrize('shape, bound', [((0.5, 1.0), 6e-3), ((0.5, 1.26), 4e-3)])
def test_paper_moves_at_3ms(shape, bound):
    # Kinks at 50 ms, 63 ms, ... straddle samples: there the FOH replaces the corner by a
    # chord, a tip-acceleration error of ~wn * jerk_change * dt^2 / 4. Measured max error
    # 5.03e-3 m/s^2 (S-curve) and 3.02e-3 m/s^2 (crater) at fn = 14.28 Hz, against the
    # 0.1 m/s^2 tolerance of the experiment; before the first kink the match is exact.
    move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=shape[0], gamma=shape[1])
    t, (_, _, acc, _) = sampled(move)
    tip, _ = run_beam(14.28, acc)
    exact = tip_response(move, Beam(14.28, ZETA), t)[1]
    err = np.abs(tip - exact)
    assert err.max() < bound
    assert np.all(err[t < move.t0[1]] < 1e-12)


def test_a_gap_of_samples_equals_the_steps_it_skips_on_a_ramp():
    # On a constant-jerk ramp the FOH is exact over any span, so one 4-sample step equals four.
    plant_a = BeamPlant(15.87, ZETA, DT)
    plant_b = BeamPlant(15.87, ZETA, DT)
    jerk = 20.0
    for k in range(1, 9):
        plant_a.step(jerk * k * DT)
    plant_b.step(jerk * 4 * DT, dt=4 * DT)
    tip_b = plant_b.step(jerk * 8 * DT, dt=4 * DT)
    assert tip_b == pytest.approx(plant_a.tip_acc, abs=1e-12)
    np.testing.assert_allclose(plant_b.state, plant_a.state, atol=1e-15)


def test_expm_is_cached_per_step_length():
    plant = BeamPlant(15.87, ZETA, DT)
    assert plant.expm_evaluations == 1
    for _ in range(500):
        plant.step(0.5)
    assert plant.expm_evaluations == 1
    for _ in range(10):
        plant.step(0.5, dt=3 * DT)
        plant.step(0.5, dt=DT)
    assert plant.expm_evaluations == 2


def test_beam_plant_free_ring_and_reset():
    plant = BeamPlant(14.28, ZETA, DT)
    plant.reset(x2=1e-3)
    beam = Beam(14.28, ZETA)
    tips = plant.simulate(np.zeros(200))
    s = DT * np.arange(1, 201)
    # Free vibration from x2 = 1e-3 at rest: tip = -wn^2 x2 - 2 sigma x2'.
    decay = 1e-3 * np.exp(-beam.sigma * s)
    x = decay * (np.cos(beam.wd * s) + beam.sigma / beam.wd * np.sin(beam.wd * s))
    v = -decay * beam.wn ** 2 / beam.wd * np.sin(beam.wd * s)
    np.testing.assert_allclose(tips, -beam.wn ** 2 * x - 2 * beam.sigma * v, atol=1e-10)
    plant.reset()
    assert plant.state == (0.0, 0.0) and plant.tip_acc == 0.0 and plant.base_acc == 0.0


def test_ideal_stage_follows_setpoints():
    stage = StageModel('ideal', DT)
    assert stage.step(0.1, 0.2, 0.3) == (0.1, 0.2, 0.3)
    assert stage.state == (0.1, 0.2, 0.3)


def test_servo_with_feedforward_tracks_a_consistent_reference():
    move = aligned_move()
    t, (p, v, a, _) = sampled(move)
    stage = StageModel('servo', DT, bandwidth_hz=20.0, damping=0.7)
    out = np.array([stage.step(p[k], v[k], a[k]) for k in range(1, t.size)])
    np.testing.assert_allclose(out[:, 0], p[1:], atol=1e-12)
    np.testing.assert_allclose(out[:, 1], v[1:], atol=1e-10)
    np.testing.assert_allclose(out[:, 2], a[1:], atol=1e-8)


@pytest.mark.parametrize('bandwidth, damping', [(20.0, 0.7), (8.0, 0.3), (5.0, 1.5)])
def test_servo_step_response_is_the_second_order_loop(bandwidth, damping):
    # A 1 mm jump of the setpoint: the error e'' + 2 z wc e' + wc^2 e = 0 from e(0) = 1 mm.
    stage = StageModel('servo', DT, bandwidth_hz=bandwidth, damping=damping)
    stage.step(1e-3, 0.0, 0.0)  # the jump is seen from this sample on
    pos = np.array([stage.step(1e-3, 0.0, 0.0)[0] for _ in range(300)])
    s = DT * np.arange(1, 301)
    wc = 2 * math.pi * bandwidth
    if damping < 1.0:
        wd = wc * math.sqrt(1 - damping ** 2)
        e = np.exp(-damping * wc * s) * (np.cos(wd * s) + damping * wc / wd * np.sin(wd * s))
    else:
        r1, r2 = wc * (-damping + math.sqrt(damping ** 2 - 1)), \
            wc * (-damping - math.sqrt(damping ** 2 - 1))
        e = (r2 * np.exp(r1 * s) - r1 * np.exp(r2 * s)) / (r2 - r1)
    np.testing.assert_allclose(pos, 1e-3 * (1.0 - e), atol=1e-12)


def test_servo_gap_uses_one_cached_step():
    stage = StageModel('servo', DT)
    stage.reset(position=0.5)
    assert stage.state == (0.5, 0.0, 0.0)
    before = stage.expm_evaluations
    stage.step(0.5, 0.0, 0.0, dt=5 * DT)
    stage.step(0.5, 0.0, 0.0, dt=5 * DT)
    assert stage.expm_evaluations == before + 1
    assert stage.state[0] == pytest.approx(0.5, abs=1e-15)


@pytest.mark.parametrize('make, message', [
    (lambda: BeamPlant(0.0, ZETA, DT), r'fn must be finite and > 0, got 0\.0'),
    (lambda: BeamPlant(math.nan, ZETA, DT), r'fn must be finite and > 0, got nan'),
    (lambda: BeamPlant(15.0, 1.0, DT), r'zeta must be in \[0, 0\.99\], got 1\.0'),
    (lambda: BeamPlant(15.0, -0.5, DT), r'zeta must be in \[0, 0\.99\], got -0\.5'),
    (lambda: BeamPlant(15.0, ZETA, 0.0), r'dt must be finite and > 0, got 0\.0'),
    (lambda: BeamPlant(15.0, ZETA, math.inf), r'dt must be finite and > 0, got inf'),
    (lambda: BeamPlant(15.0, ZETA, DT).step(math.nan), 'base_acc_next must be finite'),
    (lambda: BeamPlant(15.0, ZETA, DT).step(1.0, dt=-DT), r'dt must be finite and > 0'),
    (lambda: StageModel('perfect'), r"mode must be one of ideal, servo, got 'perfect'"),
    (lambda: StageModel('servo', DT, bandwidth_hz=0.0),
     r'bandwidth_hz must be finite and > 0, got 0\.0'),
    (lambda: StageModel('servo', DT, damping=-1.0), r'damping must be finite and > 0'),
    (lambda: StageModel('servo', DT).step(0.0, math.inf, 0.0), 'setpoint must be finite'),
])
def test_invalid_input(make, message):
    with pytest.raises(AscurveValueError, match=message):
        make()
