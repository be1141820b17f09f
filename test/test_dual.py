"""Dual tuning (C2 on one mode, C1 on the other), the modal beam, several modes in robust."""

from ascurve_ros.core import ringing
from ascurve_ros.core.beam import Beam, residual
from ascurve_ros.core.plant import BeamPlant, ModalBeamPlant
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.ringing import Mode
from ascurve_ros.core.robust import tune_dual, tune_robust
from ascurve_ros.core.tuning import MoveContext, tune
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

LIMITS = {'vmax': 0.14, 'amax': 1.4}
TWO = [Mode(15.87, 0.015, 0.0), Mode(12.5, 0.01, 0.0)]


def test_dual_places_c2_and_c1_on_the_two_model_frequencies():
    r = tune_dual(TWO, distance=0.27, jmax=28.0, **LIMITS)
    tm = 0.14 / 1.4
    c2 = [r.gamma * m.frequency_hz * tm for m in TWO]
    c1 = [r.beta * r.gamma * m.frequency_hz * tm for m in TWO]
    # One mode takes C2 with the integer m, the other C1 with the integer k.
    assert any(abs(x - r.m) < 1e-9 for x in c2)
    assert any(abs(x - r.k) < 1e-9 for x in c1)
    assert 1.0 <= r.gamma and 0.0 < r.beta <= 1.0 and r.beta >= 1.4 / (28.0 * tm) - 1e-12
    # Both poles cancelled: the deceleration phase leaves no ringing at either model frequency
    # (the paper's eq. (12) is this residual).
    prof = plan_move(0.0, 0.27, beta=r.beta, gamma=r.gamma, **LIMITS)
    for m in TWO:
        assert residual(prof, Beam(m.frequency_hz, 0.0), phase='deceleration').a_star < 1e-9
    assert residual(prof, Beam(14.0, 0.0), phase='deceleration').a_star > 1e-3


def test_dual_beats_crater_on_either_mode_over_both_bands():
    modes = [Mode(15.87, 0.015, 0.05), Mode(12.5, 0.01, 0.05)]
    dual = tune_dual(modes, distance=0.27, jmax=28.0, tol=0.1, **LIMITS)
    for m in modes:
        crater = tune('crater', m.frequency_hz, 0.14, 1.4)
        w, _ = ringing.band_worst(0.27, 0.14, 1.4, crater.beta, crater.gamma, modes, 0.1)
        assert dual.worst_settled_at_s < w[0]


def test_robust_over_two_modes_is_no_worse_than_dual():
    modes = [Mode(15.87, 0.015, 0.05), Mode(12.5, 0.01, 0.05)]
    dual = tune_dual(modes, distance=0.27, jmax=28.0, tol=0.1, **LIMITS)
    rob = tune_robust(15.87, distance=0.27, jmax=28.0, tol=0.1, modes=modes, **LIMITS)
    assert rob.worst_settled_at_s <= dual.worst_settled_at_s + 1e-9


def test_registered_modes_take_the_modes_from_the_context():
    ctx = MoveContext(distance=0.27, jmax=28.0, modes=tuple(TWO))
    assert tune('dual', 15.87, context=ctx, **LIMITS).mode == 'dual'
    with pytest.raises(AscurveValueError, match='dual tuning needs the move and two modes'):
        tune('dual', 15.87, context=MoveContext(distance=0.27), **LIMITS)


@pytest.mark.parametrize('modes, match', [
    ([], 'at least one mode, got an empty list'),
    ([(15.87, 0.01, 0.0)], 'exactly two modes, got 1'),
    ([(15.87, 0.01, 0.0), (15.87, 0.02, 0.1)], 'two different mode frequencies, got 15.87'),
    ([(-3.0, 0.01, 0.0), (12.5, 0.01, 0.0)], 'mode 1 frequency_hz must be finite and > 0, '
                                             'got -3.0'),
    ([(15.87, 0.01, 0.0), (float('nan'), 0.01, 0.0)], 'mode 2 frequency_hz .* got nan'),
    ([(15.87, 0.01, 1.0), (12.5, 0.01, 0.0)], r'mode 1 band must be in \[0, 1\), got 1.0'),
    ([(40.0, 0.01, 0.0), (1.0, 0.01, 0.0)], 'dual placement needs beta = .* > 1'),
])
def test_bad_modes_name_the_value(modes, match):
    with pytest.raises(AscurveValueError, match=match):
        tune_dual(modes, distance=0.27, jmax=28.0, **LIMITS)


def test_modal_beam_is_the_sum_of_its_modes():
    acc = np.concatenate((np.linspace(0, 1.4, 50), np.full(50, 1.4), np.linspace(1.4, 0, 50),
                          np.zeros(200)))
    two = ModalBeamPlant([(15.87, 0.015), (12.5, 0.01, 0.5)], 0.003).simulate(acc)
    a = BeamPlant(15.87, 0.015, 0.003).simulate(acc)
    b = BeamPlant(12.5, 0.01, 0.003).simulate(acc)
    np.testing.assert_allclose(two, a + 0.5 * b, rtol=0, atol=1e-12)
    with pytest.raises(AscurveValueError, match='empty list'):
        ModalBeamPlant([], 0.003)


def test_ring_fit_of_a_two_mode_beam_reports_the_dominant_mode():
    # The monitor fits one damped sinusoid (from the FFT peak): on a two-mode tip it follows
    # the mode that rings most after the move.
    from ascurve_ros.core.measure import estimate_ring
    prof = plan_move(0.0, 0.27, beta=0.5, gamma=1.0, **LIMITS)
    t = np.arange(0.0, prof.duration + 2.0, 0.003)
    acc = prof.sample(t)[2]
    for weights, dominant in (((1.0, 0.2), 15.87), ((0.2, 1.0), 11.0)):
        plant = ModalBeamPlant([(15.87, 0.015, weights[0]), (11.0, 0.01, weights[1])], 0.003)
        plant.reset(base_acc=acc[0])
        tip = plant.simulate(acc[1:])
        after = t[1:] > prof.duration
        fit = estimate_ring(t[1:][after], tip[after])
        assert fit.fn_hz == pytest.approx(dominant, rel=0.02)


def test_server_settings_with_a_second_mode():
    from ascurve_ros.core.planning import plan_goal
    from ascurve_ros.params import defaults, validate
    settings = dict(defaults('profile_server'), tuning='dual', mode2_frequency_hz=12.5,
                    jerk_max=28.0)
    goal = plan_goal(settings, 0.0, 0.27)
    assert goal.shape.label == 'dual' and goal.shape.tuning.m >= 1
    robust = plan_goal(dict(settings, tuning='robust', frequency_band=0.05), 0.0, 0.27)
    assert robust.shape.tuning.worst_settled_at_s <= goal.shape.tuning.worst_settled_at_s
    with pytest.raises(AscurveValueError, match='dual placement needs beta'):
        plan_goal(dict(settings, natural_frequency_hz=40.0, mode2_frequency_hz=1.0,
                       jerk_max=0.0), 0.0, 0.27)
    # A parameter set that asks for dual without a usable second mode is refused.
    assert any('mode2_frequency_hz must be > 0' in e
               for e in validate('profile_server', dict(settings, mode2_frequency_hz=0.0)))
    assert any('must differ from natural_frequency_hz' in e
               for e in validate('profile_server', dict(settings, mode2_frequency_hz=15.87)))
    assert validate('profile_server', settings) == []
