"""
Frequency identification and adaptation with the three nodes as processes.

Model 15.87 Hz, true beam 14.28 Hz, ``adapt_frequency: true``.

The first crater move is tuned for the wrong frequency and rings; the monitor fits the ringing
within 1 % of 14.28 Hz; the server takes the fit as its model, and the next move, tuned for it,
settles at its end.
"""

from pathlib import Path

from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from test_nodes_stream import move, start_stack

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper_setup.yaml'
TRUE_FN = 14.28


@pytest.mark.ros
def test_first_move_rings_the_estimate_is_taken_and_the_next_move_settles(launch, probe):
    nodes, recs, goal = start_stack(
        launch, probe,
        params={'profile_server': {'adapt_frequency': True},
                'servo_sim': {'natural_frequency_hz': TRUE_FN}})
    plan1, rep1 = move(probe, recs, goal, 0.27, 1)
    r1 = values_of(rep1)
    assert float(plan1['natural_frequency_hz']) == 15.87
    assert float(r1['settling_time_s']) > 0.3, r1          # rings: tuned for the wrong fn
    est = float(r1['fn_estimate_hz'])
    assert abs(est - TRUE_FN) / TRUE_FN < 0.01, r1
    # The server adopts the estimate (as its parameter, so users see it) before the next goal.

    def model_fn():
        return probe.get_parameters('profile_server', ['natural_frequency_hz'])[
            'natural_frequency_hz']

    probe.wait_until(lambda: abs(model_fn() - est) < 1e-6, 10,
                     'the server to adopt the fitted frequency')
    plan2, rep2 = move(probe, recs, goal, 0.0, 2)
    assert float(plan2['natural_frequency_hz']) == pytest.approx(est)
    assert float(plan2['gamma']) == pytest.approx(2 / (est * 0.1))   # the crater for the fit
    assert rep2.level == DiagnosticStatus.OK, rep2.message
    assert float(values_of(rep2)['settling_time_s']) == 0.0, values_of(rep2)
    for n in nodes:
        assert n.running(), n.describe()
