"""Frequency adaptation: which fits are taken, how far one report may move the model."""

from ascurve_ros.core.adapt import adapt_frequency
from ascurve_ros.core.beam import Beam, tip_response
from ascurve_ros.core.measure import settling_from_samples
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.tuning import tune_crater
from ascurve_ros.core.validation import AscurveValueError
import numpy as np
import pytest

RING = {'fn_estimate_hz': '14.281', 'fn_uncertainty_hz': '0.004', 'residual_peak': '0.18',
        'tolerance': '0.1', 'complete': 'True'}


def test_takes_a_good_fit_of_a_move_that_rang():
    a = adapt_frequency(15.87, RING)
    assert a.new_fn_hz == pytest.approx(14.281)
    assert '15.87 -> 14.28' in a.reason


@pytest.mark.parametrize('change, why', [
    ({'residual_peak': '0.05'}, 'within the tolerance'),
    ({'fn_uncertainty_hz': '0.5'}, 'fit too poor'),
    ({'fn_estimate_hz': 'nan'}, 'no usable frequency fit'),
    ({'fn_estimate_hz': ''}, 'no usable frequency fit'),
    ({'complete': 'False'}, 'incomplete'),
])
def test_refuses_what_it_cannot_trust(change, why):
    a = adapt_frequency(15.87, dict(RING, **change))
    assert a.new_fn_hz is None and why in a.reason


def test_step_is_bounded():
    a = adapt_frequency(15.87, dict(RING, fn_estimate_hz='5.0', fn_uncertainty_hz='0.001'),
                        max_step=0.1)
    assert a.new_fn_hz == pytest.approx(15.87 * 0.9) and 'bounded' in a.reason


def test_invalid_settings_name_the_value():
    with pytest.raises(AscurveValueError, match='max_step'):
        adapt_frequency(15.87, RING, max_step=0.0)
    with pytest.raises(AscurveValueError, match='model_fn_hz'):
        adapt_frequency(-1.0, RING)


def test_one_crater_move_on_the_wrong_beam_identifies_it_and_the_next_settles():
    # The paper's 10 % error: tuned for 15.87 Hz, the beam is at 14.28 Hz. The crater move
    # rings; the sampled ringing (3 ms) identifies the beam within 1 %; retuned for the
    # estimate, the next move settles at its end.
    vmax, amax, zeta, tol, dt = 0.14, 1.4, 0.015, 0.1, 1 / 333.0
    true = Beam(14.28, zeta)

    def run(fn_model):
        c = tune_crater(fn_model, vmax, amax)
        prof = plan_move(0.0, 0.27, vmax=vmax, amax=amax, beta=c.beta, gamma=c.gamma)
        t = np.arange(0.0, prof.duration + 3.0, dt)
        _, tip = tip_response(prof, true, t)
        return settling_from_samples(t, tip, 0.0, prof.duration, tol, amax=amax)

    first = run(15.87)
    assert first['settling_time_s'] > 0.3
    a = adapt_frequency(15.87, dict(first, complete=True))
    assert a.new_fn_hz is not None
    assert abs(a.new_fn_hz - 14.28) / 14.28 < 0.01
    second = run(a.new_fn_hz)
    assert second['settling_time_s'] == 0.0
