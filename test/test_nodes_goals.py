"""
Bad goals and bad parameter sets against a running profile_server (a real process over DDS).

Each bad goal gets an ERROR ``move_plan`` naming its reason and the node keeps running; a good
goal is accepted afterwards.  Invalid parameter sets (out of range, unknown choice, broken
cross-check, read-only) are refused with the reason and change nothing.
"""

import math
import re

from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from std_msgs.msg import Float64


def plans_for(probe, recs, goal, targets, timeout=5.0):
    before = len(recs.messages)
    for x in targets:
        goal.publish(Float64(data=x))
    return recs.wait_for_count(before + len(targets), timeout)[before:]


@pytest.mark.ros
def test_bad_goals_are_rejected_with_reason_then_a_good_one_runs(launch, probe):
    # No joint_states here: start at initial_position at once (a goal that needs the position
    # would otherwise wait for the start_position_timeout_s fallback).
    server = launch('profile_server', params={'start_position_timeout_s': 0.0})
    # With the kept plans: the first answer may be sent before the server has matched the
    # probe's subscription (the probe sees the match first).
    plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    probe.wait_for_publishers(plans, timeout=20)
    bad = [
        (math.nan, r'target must be finite, got nan'),
        (math.inf, r'target must be finite, got inf'),
        (-math.inf, r'target must be finite, got -inf'),
        (0.6, r'target 0.6 m is outside \[position_min, position_max\] = \[0.0, 0.5\] m'),
        (-0.01, r'target -0.01 m is outside'),
        (0.0, r'target 0.0 m equals the current position 0.0 m'),
    ]
    got = plans_for(probe, plans, goal, [x for x, _ in bad])
    assert len(got) == len(bad)
    for (x, reason), plan in zip(bad, got):
        assert plan.level == DiagnosticStatus.ERROR, (x, plan.message)
        assert pytest.approx(float(values_of(plan)['target_position']), nan_ok=True) == x
        assert re.search(reason, values_of(plan)['reason']), (x, values_of(plan)['reason'])
        assert plan.message.startswith('rejected: ')
    assert server.running(), server.describe()

    # The second goal comes while the first is being planned or running: rejected.  Its answer
    # may come first (a plan is published by the tick that places it on the sample grid).
    answers = {values_of(m)['move_id']: m for m in plans_for(probe, plans, goal, [0.27, 0.1])}
    ok, busy = answers[str(len(bad) + 1)], answers[str(len(bad) + 2)]
    assert ok.level == DiagnosticStatus.OK, ok.message
    v = values_of(ok)
    assert float(v['target_position']) == 0.27
    for key in ('start_position', 'profile', 'tuning', 'beta', 'gamma', 'vmax', 'amax', 'jerk',
                'natural_frequency_hz', 'damping_ratio', 'duration_s', 'start_stamp_ns',
                'end_stamp_ns', 'predicted_residual'):
        assert key in v, key
    assert busy.level == DiagnosticStatus.ERROR
    assert re.fullmatch(r'(move %s is still running \(\d\.\d+ s left; goal_policy reject\)|goal '
                        r'%s is still being planned \(goal_policy reject\)); preemption is not '
                        r'supported' % (v['move_id'], v['move_id']),
                        values_of(busy)['reason']), values_of(busy)['reason']
    assert server.running(), server.describe()
    assert server.stop() == 0, server.describe()
    assert 'Traceback' not in server.log()


@pytest.mark.ros
def test_invalid_parameter_sets_are_refused(launch, probe):
    launch('profile_server')
    launch('vibration_monitor')
    probe.wait_for_node('profile_server', timeout=20)
    probe.wait_for_node('vibration_monitor', timeout=20)
    refused = [
        ('profile_server', {'vmax': -1.0}, 'vmax'),
        ('profile_server', {'beta': 1.5}, 'beta'),
        ('profile_server', {'gamma': 0.5}, 'gamma out of range Min: 1.0'),
        ('profile_server', {'tuning': 'best'}, 'tuning must be one of crater, chasm, manual'),
        ('profile_server', {'profile': 'sine'}, 'profile must be one of'),
        ('profile_server', {'position_min': 0.6}, 'position_min must be < position_max'),
        ('profile_server', {'rate_hz': 100.0}, 'read-only'),
        ('profile_server', {'vmax': 'fast'}, 'Wrong parameter type'),
        ('vibration_monitor', {'settle_hold_s': 5.0},
         'settle_hold_s must be <= observation_window_s'),
    ]
    for node, values, reason in refused:
        res = probe.set_parameters(node, values)
        assert len(res) == 1 and not res[0].successful, (node, values)
        assert reason in res[0].reason, (values, res[0].reason)
    now = probe.get_parameters('profile_server', ['vmax', 'beta', 'gamma', 'tuning',
                                                  'position_min', 'rate_hz'])
    assert now == {'vmax': 0.14, 'beta': 0.5, 'gamma': 1.0, 'tuning': 'crater',
                   'position_min': 0.0, 'rate_hz': 333.0}
    assert probe.get_parameters('vibration_monitor', ['settle_hold_s']) == {'settle_hold_s': 1.0}
    res = probe.set_parameters('profile_server', {'natural_frequency_hz': 14.28,
                                                  'tuning': 'chasm'})
    assert all(r.successful for r in res), [r.reason for r in res]
    assert probe.get_parameters('profile_server', ['natural_frequency_hz', 'tuning']) == {
        'natural_frequency_hz': 14.28, 'tuning': 'chasm'}
