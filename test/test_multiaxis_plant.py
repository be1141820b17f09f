"""Tests of the multi-axis plant (core.plant) and per-axis settling (core.measure)."""

from ascurve_ros.core.measure import observe_axes, observe_move
from ascurve_ros.core.multiaxis import predict_axes, tune_sync_move
from ascurve_ros.core.plant import BeamPlant, ModalBeamPlant, MultiAxisPlant, StageModel
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

DT = 1.0 / 333.0  # the server's sample period
XY_MODES = [[(15.87, 0.015)], [(12.5, 0.015)]]
LIMITS = {'vmax': [0.14, 0.14], 'amax': [1.4, 1.4], 'jmax': [28.0, 28.0]}


def _setpoints(move, after=1.5):
    n = int(np.ceil((move.duration + after) / DT))
    t = np.arange(n + 1) * DT
    p, v, a, _ = move.sample(t)
    return t, p, v, a


@pytest.mark.parametrize('tracking', ['ideal', 'servo'])
def test_each_axis_is_the_one_joint_plant(tracking):
    modes = [[(15.87, 0.015)], [(12.5, 0.01), (40.0, 0.02)]]
    plan = tune_sync_move([0.1, -0.2], [0.3, -0.3], joint_modes=modes, tuning='robust',
                          **LIMITS)
    t, p, v, a = _setpoints(plan.move)
    plant = MultiAxisPlant(modes, DT, tracking)
    plant.place(p[0], v[0], a[0])
    tips = plant.simulate(p[1:], v[1:], a[1:])
    assert tips.shape == (t.size - 1, 2)
    singles = [(StageModel(tracking, DT), BeamPlant(15.87, 0.015, DT)),
               (StageModel(tracking, DT), ModalBeamPlant(modes[1], DT))]
    for i, (stage, beam) in enumerate(singles):
        stage.reset(p[0, i], v[0, i], a[0, i])
        beam.reset(0.0, 0.0, a[0, i])
        ref = []
        for k in range(1, t.size):
            _, _, acc = stage.step(p[k, i], v[k, i], a[k, i])
            ref.append(beam.step(acc))
        np.testing.assert_array_equal(tips[:, i], ref)
    pos, vel, _ = plant.state
    np.testing.assert_allclose(pos, [0.3, -0.3], atol=1e-6)
    np.testing.assert_allclose(vel, [0.0, 0.0], atol=1e-5)


def test_bad_plant_input_names_the_joint():
    with pytest.raises(AscurveValueError, match=r'joint 1: a joint\'s beam has 1 to 2 modes'):
        MultiAxisPlant([[(15.0, 0.01)], [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]], DT)
    with pytest.raises(AscurveValueError, match=r'joint 0: a joint\'s beam has 1 to 2 modes'):
        MultiAxisPlant([[]], DT)
    plant = MultiAxisPlant(XY_MODES, DT)
    with pytest.raises(AscurveValueError, match=r'setpoint p must have 2 entries'):
        plant.step([0.0], [0.0, 0.0], [0.0, 0.0])


def test_sampled_settling_per_axis_is_the_predicted():
    # The XY case streamed at 333 Hz through the two-axis plant: each axis settles when the
    # exact prediction says, within the interpolation between samples, and the move when the
    # later axis does.
    plan = tune_sync_move([0.0, 0.0], [0.2, 0.1], joint_modes=XY_MODES, tuning='crater',
                          **LIMITS)
    t, p, v, a = _setpoints(plan.move)
    plant = MultiAxisPlant(XY_MODES, DT)
    tips = np.vstack([plant.place(p[0], v[0], a[0]), plant.simulate(p[1:], v[1:], a[1:])])
    stamps = np.round(t * 1e9).astype(np.int64)
    end_ns = int(round(plan.move.duration * 1e9))
    obs = observe_axes(stamps, tips, 0, end_ns, 0.1, names=['x', 'y'], amax=[1.4, 0.7])
    predicted = predict_axes(plan.move, XY_MODES, 0.1)
    assert obs.complete and obs.metrics['settled']
    for axis, pred in zip(obs.axes, predicted):
        assert axis.metrics['settled_at_s'] == pytest.approx(pred.settled_at_s, abs=0.5 * DT)
    # The crater of X's beam leaves Y ringing: Y settles last, and sets the move's instant.
    assert obs.metrics['axis'] == 1
    assert obs.metrics['settled_at_s'] == obs.axes[1].metrics['settled_at_s']
    assert obs.metrics['settled_at_s'] > obs.axes[0].metrics['settled_at_s'] + 0.3
    assert obs.metrics['residual_peak'] == max(x.metrics['residual_peak'] for x in obs.axes)
    # One axis alone is the one-axis observation.
    alone = observe_move(stamps, tips[:, 1], 0, end_ns, 0.1, amax=0.7)
    assert alone.metrics == obs.axes[1].metrics


def test_the_move_settles_only_when_every_axis_has():
    stamps = np.arange(0, 1_500_000_000, 3_000_000)
    tip = np.zeros((stamps.size, 2))
    tip[-5:, 0] = 0.2  # X still outside the band when the samples end
    obs = observe_axes(stamps, tip, 0, 1_000_000_000, 0.1)
    assert not obs.axes[0].metrics['settled'] and obs.axes[1].metrics['settled']
    assert obs.metrics['settled'] is False and obs.metrics['axis'] == 0


def test_an_incomplete_axis_names_the_joint():
    stamps = np.arange(0, 2_000_000_000, 3_000_000)
    # The stamps are common to the axes: samples that stop early fail every axis alike, and
    # the reason names none of them (it once said `x: ...`, as if only X had stopped).
    obs = observe_axes(stamps, np.zeros((stamps.size, 2)), 0, 3_000_000_000, 0.1,
                       names=['x', 'y'])
    assert obs.reason == 'tip samples stop 1.002 s before the commanded end'
    assert obs.metrics is None and not obs.complete
    # A rule of one axis only (its own max_gap_s) fails that axis, named.
    gappy = np.delete(stamps, np.arange(100, 110))
    obs = observe_axes(gappy, np.zeros((gappy.size, 2)), 0, 1_000_000_000, 0.1,
                       names=['x', 'y'], max_gap_s=[1.0, 0.02])
    assert obs.axes[0].complete
    assert obs.axes[1].reason.startswith('gap of 0.033 s in the tip samples')
    assert obs.reason == 'y: ' + obs.axes[1].reason and not obs.complete
    with pytest.raises(AscurveValueError, match='names must have 2 entries'):
        observe_axes(stamps, np.zeros((stamps.size, 2)), 0, 1, 0.1, names=['x'])
    with pytest.raises(AscurveValueError, match='amax must have 2 entries'):
        observe_axes(stamps, np.zeros((stamps.size, 2)), 0, 1, 0.1, amax=[1.0])
