"""Tests of the stop planner: hand-checked paper cases and random sweeps of its invariants."""

import math

from ascurve_ros.core.beam import Beam, residual
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stop import plan_stop, pulse_widths
from ascurve_ros.core.trajectory import trajectory_points
from ascurve_ros.core.tuning import tune
from ascurve_ros.core.validation import AscurveValueError
from hypothesis import given, settings
from hypothesis import strategies as st
import jtc_model as jtc
import numpy as np
import pytest

VMAX, AMAX, FN, ZETA = 0.14, 1.4, 15.87, 0.015  # the paper's setup
RTOL = 1e-9


def paper_move(start=0.0, target=0.27):
    """Return the paper's crater move."""
    return plan_move(start, target, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)


# ---------------------------------------------------------------- hand-checked cases

def test_stop_from_cruise_is_the_moves_own_deceleration_shape():
    # Crater tuning puts beta gamma fn tau_m = 1 and gamma fn tau_m = 2: the shortest pulse
    # with both widths on multiples of 1/fn within amax and the move's jerk is that one.
    m = paper_move()
    stop = plan_stop(m, 1.0, FN)
    assert stop.kind == 'deceleration'
    w1, w2 = stop.pulse_widths
    assert w1 * FN == pytest.approx(1.0, rel=1e-12) and w2 * FN == pytest.approx(2.0, rel=1e-12)
    assert stop.peak_decel == pytest.approx(VMAX * FN / 2, rel=1e-12)  # 1.1109 < 1.4
    assert stop.stop_jerk == pytest.approx(VMAX * FN ** 2 / 2, rel=1e-12)  # 17.63 < 28
    assert stop.duration - 1.0 == pytest.approx(3 / FN, rel=1e-12)
    p1 = m.sample(1.0)[0]
    assert stop.target == pytest.approx(p1 + VMAX * (3 / FN) / 2, rel=1e-12)
    # The pulse alone leaves the undamped model beam still; with damping as little as the
    # move's own deceleration does.
    assert residual(stop.deceleration_only(), Beam(FN, 0.0)).a_star < 1e-12
    assert (residual(stop.deceleration_only(), Beam(FN, ZETA)).a_star
            == pytest.approx(residual(m, Beam(FN, ZETA), 'deceleration').a_star, rel=1e-3))


def test_unshaped_stop_is_time_optimal_and_rings():
    m = paper_move()
    stop = plan_stop(m, 1.0, None)
    # From vmax at amax = 1.4 and jerk 28: 0.05 s ramps, 0.05 s hold.
    np.testing.assert_allclose(stop.pulse_widths, (0.05, 0.1), rtol=1e-12)
    assert stop.duration - 1.0 == pytest.approx(0.15, rel=1e-12)
    assert residual(stop.deceleration_only(), Beam(FN, 0.0)).a_star > 0.4


def test_stop_during_acceleration_ramps_down_first():
    m = paper_move()
    t = 0.02  # on the jerk-up segment: a = 28 * 0.02 = 0.56
    stop = plan_stop(m, t, FN)
    a = 28.0 * t
    v1 = 28.0 * t * t / 2 + a * a / (2 * 28.0)
    w1, w2 = stop.pulse_widths
    assert stop.durations[len(stop.durations) - 4] == pytest.approx(a / 28.0, rel=1e-12)
    assert stop.peak_decel == pytest.approx(v1 / w2, rel=1e-12)
    assert w1 * FN == pytest.approx(1.0, rel=1e-12) and w2 * FN == pytest.approx(1.0, rel=1e-12)
    assert stop.duration == pytest.approx(t + a / 28.0 + 2 / FN, rel=1e-12)


def test_stop_during_deceleration_or_after_is_the_rest_of_the_move():
    m = paper_move()
    for t in (m.t0[4], m.t0[5] + 0.01, m.duration, m.duration + 1.0):
        stop = plan_stop(m, t, FN)
        assert stop.kind == 'rest_of_move'
        assert stop.target == 0.27 and stop.duration == m.duration


def test_stop_before_the_move_moves_is_at_rest_where_it_started():
    m = paper_move(0.1, -0.2)
    stop = plan_stop(m, 0.0, FN)
    assert stop.kind == 'at_rest' and stop.target == 0.1 and stop.duration == 0.0
    assert stop.sample(0.5) == (0.1, 0.0, 0.0, 0.0)
    assert plan_stop(m, -1.0, FN).kind == 'at_rest'


def test_stop_of_a_short_move_that_cannot_end_sooner_finishes_it():
    m = plan_move(0.0, 0.002, vmax=VMAX, amax=AMAX, beta=0.5, gamma=1.26)
    assert m.case == 'short_acceleration'
    stop = plan_stop(m, m.duration * 0.3, FN)
    assert stop.kind == 'rest_of_move' and stop.target == 0.002


def test_trapezoid_stop_steps_unshaped_and_is_finite_jerk_shaped():
    m = plan_move(0.0, 0.27, vmax=VMAX, amax=AMAX, beta=0.0, gamma=1.0)
    unshaped = plan_stop(m, 0.05, None)  # in the constant acceleration
    assert unshaped.pulse_widths[0] == 0.0 and unshaped.stop_jerk == math.inf
    assert unshaped.peak_decel == pytest.approx(AMAX, rel=1e-12)
    shaped = plan_stop(m, 0.05, FN)
    assert math.isfinite(shaped.stop_jerk) and shaped.pulse_widths[0] * FN == pytest.approx(1)


def test_pulse_widths_are_the_shortest_shaped_pair_by_brute_force():
    for v1, amax, jmax, fn in ((0.14, 1.4, 28.0, 15.87), (0.5, 1.0, 3.0, 7.3),
                               (0.01, 5.0, 1e3, 40.0), (2.0, 0.5, 0.7, 2.2),
                               (0.3, 2.0, math.inf, 11.0)):
        w1, w2 = pulse_widths(v1, amax, jmax, fn)
        ok = [(k + m, k, m) for k in range(1, 60) for m in range(k, 60)
              if v1 * fn / m <= amax * (1 + RTOL) and v1 * fn * fn / (k * m) <= jmax * (1 + RTOL)]
        best = min(total for total, _, _ in ok)
        assert round(w1 * fn) + round(w2 * fn) == best
        assert v1 / w2 <= amax * (1 + RTOL) and v1 / (w1 * w2) <= jmax * (1 + RTOL)


def test_invalid_input_names_the_value():
    m = paper_move()
    with pytest.raises(AscurveValueError, match='t_stop must not be NaN'):
        plan_stop(m, math.nan, FN)
    with pytest.raises(AscurveValueError, match='natural_frequency_hz must be finite and > 0'):
        plan_stop(m, 1.0, -3.0)
    with pytest.raises(AscurveValueError, match='v1 must be >= 0, got -1.0'):
        pulse_widths(-1.0, 1.0, 1.0, 1.0)


# ---------------------------------------------------------------- invariants, random sweeps

def check_stop(m, t_stop, fn):
    """Assert every invariant of a stop of ``m`` at ``t_stop``; return the stop."""
    stop = plan_stop(m, t_stop, fn)
    t_s = min(max(t_stop, 0.0), m.duration)
    s = m.direction
    jmax = max(m.jerk_accel, m.jerk_decel)
    # Ends no later than the move and no farther than its target, at rest, never reversing.
    assert stop.duration <= m.duration * (1 + RTOL) + 1e-15
    assert t_s <= stop.duration + 1e-15
    lo, hi = sorted((m.start, m.target))
    assert lo <= stop.target <= hi
    assert s * (stop.target - m.sample(t_s)[0]) >= -1e-12
    grid = np.unique(np.concatenate((np.linspace(-0.01, stop.duration + 0.01, 801),
                                     stop.t0, stop.t0 + stop.durations)))
    p, v, a, j = stop.sample(grid)
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    vscale = max(m.peak_velocity, 1e-300)
    assert np.all(s * v >= -1e-9 * vscale)
    assert np.all(s * np.diff(p) >= -1e-12 * max(1.0, abs(m.distance)))
    assert np.all(np.abs(v) <= m.vmax * (1 + RTOL))
    assert np.all(np.abs(a) <= max(m.amax, m.peak_decel) * (1 + RTOL))
    moving = stop.durations > 0
    assert np.all(np.abs(stop.jerk[moving]) <= jmax * (1 + RTOL))
    # Identical to the move up to the stop.
    before = grid[grid <= t_s]
    np.testing.assert_allclose(stop.sample(before)[0], m.sample(before)[0], rtol=0,
                               atol=1e-12 * max(1.0, abs(m.distance)))
    # Continuous position and velocity across every segment boundary; at rest at the end.
    ends_p = stop.p0 + stop.durations * (stop.v0 + stop.durations * (
        stop.a0 / 2 + stop.durations * stop.jerk / 6))
    ends_v = stop.v0 + stop.durations * (stop.a0 + stop.durations * stop.jerk / 2)
    ends_a = stop.a0 + stop.durations * stop.jerk
    scale_p = 1e-9 * max(1.0, abs(m.distance))
    np.testing.assert_allclose(ends_p[:-1], stop.p0[1:], rtol=0, atol=scale_p)
    np.testing.assert_allclose(ends_v[:-1], stop.v0[1:], rtol=0, atol=1e-9 * vscale)
    if stop.kind == 'deceleration':
        assert abs(ends_v[-1]) <= 1e-9 * vscale
        if math.isfinite(stop.stop_jerk):  # (an unshaped trapezoid stop steps to rest)
            assert abs(ends_a[-1]) <= 1e-9 * m.amax
        assert ends_p[-1] == pytest.approx(stop.target, abs=scale_p)
        if math.isfinite(jmax):  # and continuous acceleration when the move's is
            np.testing.assert_allclose(ends_a[:-1], stop.a0[1:], rtol=0, atol=1e-9 * m.amax)
        if fn is not None:  # both pulse widths on whole periods of the model beam
            for w in stop.pulse_widths:
                assert w * fn == pytest.approx(round(w * fn), rel=1e-9) and round(w * fn) >= 1
            # so the pulse alone leaves the undamped model beam (nearly) still
            left = residual(stop.deceleration_only(), Beam(fn, 0.0)).amplitude
            assert left <= 1e-6 * stop.peak_decel
    # What the node publishes of it is accepted by JTC and followed exactly.
    pts = trajectory_points(stop)
    traj = jtc.from_points(pts, 'stage')
    assert jtc.rejection(traj, jtc.Params(joints=['stage'])) is None
    times = np.linspace(0, int(pts.time_from_start_ns[-1]), 301).astype(np.int64)
    got = np.array([jtc.sample(traj, 0, int(t))[0] for t in times])
    np.testing.assert_allclose(got, stop.sample(times * 1e-9)[0], rtol=0, atol=1e-6)
    return stop


@pytest.mark.parametrize('fraction', [0.0, 0.01, 0.03, 0.06, 0.1, 0.3, 0.6, 0.9, 0.93, 0.97, 1.0])
@pytest.mark.parametrize('shape', ['trapezoid', 'scurve', 'crater', 'chasm'])
@pytest.mark.parametrize('target', [0.27, -0.27, 0.02, 0.002])
def test_every_phase_of_every_profile(fraction, shape, target):
    if shape == 'trapezoid':
        beta, gamma = 0.0, 1.0
    elif shape == 'scurve':
        beta, gamma = 0.5, 1.0
    else:
        t = tune(shape, FN, VMAX, AMAX, beta=0.75)
        beta, gamma = t.beta, t.gamma
    m = plan_move(0.05, 0.05 + target, vmax=VMAX, amax=AMAX, beta=beta, gamma=gamma)
    for fn in (FN, None):
        check_stop(m, fraction * m.duration, fn if shape in ('crater', 'chasm') else None)
        check_stop(m, fraction * m.duration, fn)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(start=st.floats(-1.0, 1.0), distance=st.floats(1e-5, 2.0), sign=st.sampled_from([-1, 1]),
       vmax=st.floats(0.02, 1.0), amax=st.floats(0.2, 10.0), beta=st.floats(0.0, 1.0),
       gamma=st.floats(0.5, 3.0), fraction=st.floats(-0.1, 1.1),
       fn=st.one_of(st.none(), st.floats(0.5, 60.0)))
def test_random_stops_hold_every_invariant(start, distance, sign, vmax, amax, beta, gamma,
                                           fraction, fn):
    m = plan_move(start, start + sign * distance, vmax=vmax, amax=amax, beta=beta, gamma=gamma)
    check_stop(m, fraction * m.duration, fn)
