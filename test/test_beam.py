"""Tests of core.beam: the exact response of the damped beam to a whole planned move."""

import math

from ascurve_ros.core.beam import Beam, residual, settling, tip_response
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.tuning import a_star
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest
from scipy.integrate import solve_ivp

VMAX, AMAX, D, ZETA, TOL = 0.14, 1.4, 0.27, 0.015, 0.1  # the paper's experiment
SCURVE, CRATER, CHASM = (0.5, 1.0), (0.5, 1.26), (0.75, 1.26)


def paper_move(beta, gamma):
    return plan_move(0.0, D, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)


def test_matches_an_independent_ode_solution():
    # A tight-tolerance integration of x2'' + 2 zeta wn x2' + wn^2 x2 = -x1'' agrees with the
    # closed form to ~1e-9 m/s^2 (measured 7e-10 on this move).
    move = paper_move(*CRATER)
    beam = Beam(14.28, ZETA)
    wn = beam.wn

    def rhs(t, y):
        acc = move.sample(t)[2]
        return [y[1], -wn * wn * y[0] - 2 * ZETA * wn * y[1] - acc]

    t = np.linspace(0.0, 2.6, 261)
    sol = solve_ivp(rhs, (0.0, 2.6), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12,
                    max_step=2e-3)
    base = move.sample(t)[2]
    tip_ode = -wn * wn * sol.y[0] - 2 * ZETA * wn * sol.y[1] - base
    base_exact, tip = tip_response(move, beam, t)
    np.testing.assert_allclose(base_exact, base, atol=1e-12)
    np.testing.assert_allclose(tip, tip_ode, atol=1e-7)
    assert np.max(np.abs(tip)) > 0.5  # a response worth comparing


def test_eq12_equals_the_exact_deceleration_residual_on_an_undamped_beam():
    # zeta = 0 and the acceleration phase's contribution removed: by linearity the response is
    # the sum of the two phases', and on an undamped beam the acceleration phase's ring never
    # dies, so eq. (12), which models only the deceleration phase, is compared with the
    # response to the deceleration phase alone. Expected agreement: float rounding (1e-9).
    rng = np.random.default_rng(2013)
    worst = 0.0
    for _ in range(200):
        beta, gamma, fn = rng.uniform(0.02, 1.0), rng.uniform(0.5, 3.0), rng.uniform(1.0, 40.0)
        move = plan_move(0.0, 1.0, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        assert move.case == 'long'
        got = residual(move, Beam(fn, 0.0), phase='deceleration').a_star
        worst = max(worst, abs(got - a_star(beta, gamma, fn * VMAX / AMAX)))
    assert worst < 1e-9


def test_eq12_equals_the_whole_move_residual_for_tiny_damping_and_long_cruise():
    # zeta -> 0 with a cruise long enough (exp(-zeta wn t_v) = e^-25) for the acceleration
    # phase's ring to die: the whole move's residual then tends to eq. (12). The damping
    # during the deceleration phase itself costs a relative ~zeta wn T_dec < 1e-4.
    rng = np.random.default_rng(9)
    zeta = 1e-6
    for _ in range(40):
        beta, gamma, fn = rng.uniform(0.05, 1.0), rng.uniform(0.5, 3.0), rng.uniform(1.0, 40.0)
        t_v = 25.0 / (zeta * 2 * math.pi * fn)
        d = (1 + beta) * (1 + gamma) * (VMAX / AMAX) * VMAX / 2 + VMAX * t_v
        move = plan_move(0.0, d, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        expected = a_star(beta, gamma, fn * VMAX / AMAX)
        got = residual(move, Beam(fn, zeta)).a_star
        assert got == pytest.approx(expected, rel=1e-4, abs=1e-6)


def test_trapezoid_steps_and_limit():
    # beta = 0: acceleration steps (per-segment a0); the tip jumps by minus each step.
    move = plan_move(0.0, D, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    beam = Beam(15.87, ZETA)
    x = 15.87 * VMAX / AMAX
    dec = residual(move, Beam(15.87, 0.0), phase='deceleration')
    assert dec.a_star == pytest.approx(2 * abs(math.sin(math.pi * x)), rel=1e-9)
    t_step = move.t0[1] + move.durations[1]  # amax is on from 0 to tau_m
    eps = 1e-9
    b0, tip0 = tip_response(move, beam, t_step - eps)
    b1, tip1 = tip_response(move, beam, t_step + eps)
    assert b0 == pytest.approx(AMAX) and b1 == pytest.approx(0.0, abs=1e-12)
    assert tip1 - tip0 == pytest.approx(AMAX, abs=1e-6)
    # and a nearly-trapezoidal S-curve approaches it
    near = residual(plan_move(0.0, D, vmax=VMAX, amax=AMAX, beta=1e-6, gamma=1.0),
                    Beam(15.87, 0.0), 'deceleration')
    assert near.a_star == pytest.approx(dec.a_star, rel=1e-5)


def test_phases_superpose_and_residual_is_the_free_ring():
    move = paper_move(*SCURVE)
    beam = Beam(14.28, ZETA)
    t = np.linspace(-0.1, 4.0, 2001)
    _, both = tip_response(move, beam, t)
    _, acc = tip_response(move, beam, t, phase='acceleration')
    _, dec = tip_response(move, beam, t, phase='deceleration')
    np.testing.assert_allclose(acc + dec, both, atol=1e-12)
    assert np.all(both[t < 0] == 0.0)
    res = residual(move, beam)
    s = t[t > move.duration] - move.duration
    ring = res.amplitude * np.exp(-beam.sigma * s) * np.cos(beam.wd * s - res.phase_rad)
    np.testing.assert_allclose(both[t > move.duration], ring, atol=1e-12)
    assert res.a_star == pytest.approx(res.amplitude / AMAX)
    assert res.tip_acc == pytest.approx(tip_response(move, beam, move.duration)[1], abs=1e-12)


def test_direction_and_start_do_not_change_the_shape():
    beam = Beam(15.87, ZETA)
    t = np.linspace(0.0, 3.0, 301)
    beta, gamma = CRATER
    _, fwd = tip_response(plan_move(0.0, D, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma),
                          beam, t)
    _, back = tip_response(plan_move(1.0, 1.0 - D, vmax=VMAX, amax=AMAX, beta=beta,
                                     gamma=gamma), beam, t)
    np.testing.assert_allclose(back, -fwd, atol=1e-12)


def dense_last_outside(move, beam, tol, t_end=8.0, h=1e-5):
    t = np.arange(0.0, t_end, h)
    _, tip = tip_response(move, beam, t)
    out = np.flatnonzero(np.abs(tip) >= tol)
    return t[out[-1]] if out.size else 0.0


@pytest.mark.parametrize('fn', [15.87, 14.28])
@pytest.mark.parametrize('shape', [SCURVE, CRATER, CHASM, (0.0, 1.0)])
def test_settling_is_the_last_crossing(fn, shape):
    move = paper_move(*shape)
    beam = Beam(fn, ZETA)
    st = settling(move, beam, TOL)
    last = st.settled_at_s
    # |tip| equals the tolerance there (or steps through it), and stays inside afterwards;
    # a 10 us grid finds its last outside sample at most one step earlier.
    t_after = np.linspace(last + 1e-9, last + 6.0, 600001)
    assert np.all(np.abs(tip_response(move, beam, t_after)[1]) < TOL)
    grid = dense_last_outside(move, beam, TOL)
    assert grid <= last <= grid + 1e-5
    assert st.settling_time_s == pytest.approx(max(0.0, last - move.duration), abs=1e-15)


def test_settling_over_a_seeded_sweep_of_moves_and_beams():
    # Short and long moves, both directions, trapezoids included; zeta, fn and tol random.
    rng = np.random.default_rng(42)
    for _ in range(12):
        beta = 0.0 if rng.random() < 0.2 else rng.uniform(0.05, 1.0)
        gamma = rng.uniform(0.6, 2.5)
        d = rng.choice([-1.0, 1.0]) * rng.uniform(0.002, 0.4)
        move = plan_move(0.1, 0.1 + d, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
        beam = Beam(rng.uniform(4.0, 30.0), rng.uniform(0.01, 0.1))
        tol = rng.uniform(0.02, 0.3)
        last = settling(move, beam, tol).settled_at_s
        grid = dense_last_outside(move, beam, tol, t_end=move.duration + 6.0)
        assert grid <= last <= grid + 1e-5
        if last > 0.0:
            t_after = np.linspace(last + 1e-9, last + 4.0, 200001)
            assert np.all(np.abs(tip_response(move, beam, t_after)[1]) < tol)


def test_paper_setup_settling_ordering():
    # Numbers (from the move's start) are in the report; here the ordering the paper claims.
    st = {}
    for name, shape in (('scurve', SCURVE), ('crater', CRATER), ('chasm', CHASM)):
        for fn in (15.87, 14.28):
            st[name, fn] = settling(paper_move(*shape), Beam(fn, ZETA), TOL).settled_at_s
    assert st['crater', 15.87] < 0.8 * st['scurve', 15.87]
    grow_crater = st['crater', 14.28] / st['crater', 15.87] - 1
    grow_chasm = st['chasm', 14.28] / st['chasm', 15.87] - 1
    assert 0.0 < grow_crater < grow_chasm


def test_undamped_never_settles_and_tiny_ring_settles_at_once():
    move = paper_move(*SCURVE)
    st = settling(move, Beam(14.28, 0.0), TOL)
    assert st.settling_time_s == math.inf and st.settled_at_s == math.inf
    quiet = settling(move, Beam(15.87, ZETA), 100.0)
    assert (quiet.settling_time_s, quiet.settled_at_s) == (0.0, 0.0)


def test_zero_move_has_no_response():
    move = plan_move(0.2, 0.2, vmax=VMAX, amax=AMAX, beta=CRATER[0], gamma=CRATER[1])
    beam = Beam(15.87, ZETA)
    assert residual(move, beam).amplitude == 0.0
    assert settling(move, beam, TOL).settled_at_s == 0.0
    assert np.all(tip_response(move, beam, np.linspace(0, 1, 11))[1] == 0.0)


@pytest.mark.parametrize('fn, zeta, message', [
    (0.0, 0.0, r'natural_frequency_hz must be finite and > 0, got 0\.0'),
    (-3.0, 0.0, r'natural_frequency_hz must be finite and > 0, got -3\.0'),
    (math.nan, 0.0, r'natural_frequency_hz must be finite and > 0, got nan'),
    (math.inf, 0.0, r'natural_frequency_hz must be finite and > 0, got inf'),
    (15.0, 1.0, r'damping_ratio must be in \[0, 0\.99\], got 1\.0'),
    (15.0, 0.995, r'damping_ratio must be in \[0, 0\.99\], got 0\.995'),
    (15.0, -0.01, r'damping_ratio must be in \[0, 0\.99\], got -0\.01'),
    (15.0, math.nan, r'damping_ratio must be finite, got nan'),
])
def test_invalid_beam(fn, zeta, message):
    with pytest.raises(AscurveValueError, match=message):
        Beam(fn, zeta)


def test_invalid_arguments():
    move = paper_move(*CRATER)
    with pytest.raises(AscurveValueError, match=r'tol must be finite and > 0, got 0\.0'):
        settling(move, Beam(15.87, ZETA), 0.0)
    with pytest.raises(AscurveValueError, match=r"phase must be one of .*got 'cruise'"):
        residual(move, Beam(15.87, ZETA), phase='cruise')
    with pytest.raises(AscurveValueError, match='beam must be a Beam'):
        residual(move, 15.87)
