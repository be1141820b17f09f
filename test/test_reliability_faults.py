"""
Promise: faults are survived.

Each node is killed (SIGKILL, no chance to clean up) and started again while the other two
keep running, with the paper's setup.

- ``servo_sim`` killed mid-move: the server keeps streaming (every sample of the move sent once,
  no gap in the stream), the monitor reports that move incomplete (WARN, ``complete=False``, a
  reason, no settling figures); after the restart the next move is reported normally and agrees
  with the core's prediction.
- ``profile_server`` killed mid-move: ``servo_sim`` logs a setpoint timeout and holds the last
  setpoint (its /diagnostics position stays that setpoint while the server is away), the
  monitor reports the move incomplete; the server is started again at the held position
  (``initial_position``, as an operator restarts it), the servo logs the stream's return, and
  the next move is reported normally.
- ``vibration_monitor`` killed: server and servo keep running with a gap-free stream; the
  restarted monitor reports the next move normally.
- ``profile_server`` killed with a servo whose tick (10 Hz) is longer than its setpoint
  timeout (0.05 s): the timeout is still told (its count on /diagnostics grows after the
  kill).
"""

import math
import time

from ascurve_ros.core.beam import Beam, settling
from ascurve_ros.core.profile import plan_move
from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from reliability_util import (by_id, CONFIG, endpoint_gids, move_samples, RATE_HZ,
                              sample_stamps, start_stack, wait_monitor_hears_tips,
                              wait_new_subscriptions)
from ros_harness import WaitTimeout
from std_msgs.msg import Float64

BEAM = Beam(15.87, 0.015)
#: Monitor against the exact core prediction from rest [s]: one ring period plus a sample.
#: The move starts with up to QUIET m/s^2 of ringing left from the one before, which can move
#: the last exit from the +-0.1 band by a half period (seen: 30 ms).
SETTLING_TOL_S = 1.0 / 15.87 + 1.0 / 333.0
#: Tip acceleration below which the beam counts as at rest before a clean move [m/s^2].
QUIET = 0.02


def gap_free(setpoints):
    stamps = sample_stamps(setpoints.snapshot())
    steps = np.rint(np.diff(stamps) * RATE_HZ / 1e9).astype(int)
    assert steps.size and np.all(steps == 1), 'stream gaps/repeats at %s' % (
        np.flatnonzero(steps != 1)[:10])


def wait_move_sent(probe, recs, plan, timeout=15.0):
    """Wait until the probe has the setpoint after the move's last sample."""
    last = int(plan['last_sample_stamp_ns'])
    probe.wait_until(lambda: recs['setpoint'].messages
                     and to_ns(recs['setpoint'].messages[-1].header.stamp) > last, timeout,
                     'the end of move %s' % plan['move_id'])


def wait_samples_into(probe, recs, plan, seconds, timeout=10.0):
    """Wait until tip samples from ``seconds`` into the move have arrived."""
    at = int(plan['start_stamp_ns']) + int(seconds * 1e9)
    probe.wait_until(lambda: recs['tip'].messages
                     and to_ns(recs['tip'].messages[-1].header.stamp) >= at, timeout,
                     'tip samples %.1f s into move %s' % (seconds, plan['move_id']))


def wait_quiet(probe, recs, after_ns, timeout=20.0, span_s=0.5):
    """Wait for ``span_s`` of tip samples stamped after ``after_ns``, all below QUIET."""
    def quiet():
        msgs = recs['tip'].messages[-int(span_s * RATE_HZ):]
        return (len(msgs) >= int(span_s * RATE_HZ) and to_ns(msgs[0].header.stamp) > after_ns
                and max(abs(m.linear_acceleration.x) for m in msgs) < QUIET)
    probe.wait_until(quiet, timeout, 'the beam at rest after %d ns' % after_ns)


def send(recs, goal, target, timeout=10.0):
    """Send a goal and return the key/values of its (OK) plan."""
    n = len(recs['plan'].messages)
    goal.publish(Float64(data=target))
    recs['plan'].wait_for(lambda m: float(values_of(m)['target_position']) == target
                          and m in recs['plan'].messages[n:], timeout,
                          'the plan of the goal %r' % target)
    plan = [m for m in recs['plan'].snapshot()[n:]
            if float(values_of(m)['target_position']) == target][0]
    assert plan.level == DiagnosticStatus.OK, plan.message
    return values_of(plan)


def assert_incomplete(report):
    v = values_of(report)
    assert report.level == DiagnosticStatus.WARN, report.message
    assert v['complete'] == 'False' and v['reason'], v
    assert 'incomplete' in report.message
    for key in ('settling_time_s', 'settled_at_s', 'residual_peak', 'fn_estimate_hz'):
        assert key not in v, 'an incomplete move reported %s' % key


def plan_of(plan):
    return plan_move(float(plan['start_position']), float(plan['target_position']),
                     vmax=float(plan['vmax']), amax=float(plan['amax']), beta=float(plan['beta']),
                     gamma=float(plan['gamma']))


def assert_normal(report, plan):
    v = values_of(report)
    assert report.level == DiagnosticStatus.OK, report.message
    assert v['complete'] == 'True' and v['settled'] == 'True', v
    want = settling(plan_of(plan), BEAM, 0.1)
    assert abs(float(v['settled_at_s']) - want.settled_at_s) <= SETTLING_TOL_S, (v, want)
    assert abs(float(v['settling_time_s']) - want.settling_time_s) <= SETTLING_TOL_S, (v, want)


def every_sample_once(plan, recs):
    k = move_samples(plan, recs['setpoint'].snapshot())
    np.testing.assert_array_equal(k, np.arange(int(plan['samples'])),
                                  err_msg='move %s: samples missing or repeated'
                                  % plan['move_id'])


@pytest.mark.ros
def test_servo_killed_mid_move(launch, probe):
    nodes, recs, goal = start_stack(launch, probe, monitor_params={'diagnostics_period_s': 0.2})
    plan1 = send(recs, goal, 0.27)
    wait_samples_into(probe, recs, plan1, 0.5)
    gids = endpoint_gids(probe, ['setpoint'])
    nodes['servo_sim'].proc.kill()
    nodes['servo_sim'].proc.wait(timeout=10)
    wait_move_sent(probe, recs, plan1)   # the server streams on without its servo
    servo = launch('servo_sim', params_file=CONFIG)
    wait_new_subscriptions(probe, gids)
    assert_incomplete(by_id(recs['report'], int(plan1['move_id']), timeout=20))
    restart_ns = to_ns(recs['setpoint'].messages[-1].header.stamp)
    wait_quiet(probe, recs, restart_ns)
    wait_monitor_hears_tips(probe, recs)
    plan2 = send(recs, goal, 0.0)
    assert_normal(by_id(recs['report'], plan2['move_id'], timeout=20), plan2)
    every_sample_once(plan1, recs)
    every_sample_once(plan2, recs)
    gap_free(recs['setpoint'])
    assert nodes['profile_server'].running() and nodes['vibration_monitor'].running()
    assert servo.running(), servo.describe()
    assert 'incomplete' in nodes['vibration_monitor'].log()


def diag_of(recs, name, after=0):
    out = []
    for arr in recs['diag'].snapshot()[after:]:
        out += [s for s in arr.status if s.name.endswith('/' + name)]
    return out


@pytest.mark.ros
def test_server_killed_mid_move(launch, probe):
    nodes, recs, goal = start_stack(launch, probe, servo_params={'diagnostics_period_s': 0.2},
                                    monitor_params={'diagnostics_period_s': 0.2})
    # The monitor must hold the plan before the server dies: its reader may match the server's
    # writer later than the probe's did, and a plan sent before that is lost with the server.
    wait_monitor_hears_plans(probe, recs, goal, 0)
    plan1 = send(recs, goal, 0.27)
    wait_samples_into(probe, recs, plan1, 0.6)
    gids = endpoint_gids(probe, ['move_goal'])
    nodes['profile_server'].proc.kill()
    nodes['profile_server'].proc.wait(timeout=10)
    last = [m.points[0].positions[0] for m in recs['setpoint'].snapshot()[-3:]]
    n_diag = len(recs['diag'].messages)
    # The servo notices, says so on /diagnostics and holds the last setpoint meanwhile.
    recs['diag'].wait_for(lambda a: any(s.name.endswith('/servo_sim') and 'timeout' in s.message
                                        for s in a.status), 10, 'servo_sim timeout status')
    assert_incomplete(by_id(recs['report'], int(plan1['move_id']), timeout=20))
    probe.wait_until(lambda: len(diag_of(recs, 'servo_sim', n_diag)) >= 5, 10,
                     'servo_sim diagnostics during the outage')
    held = {float(values_of(s)['position']) for s in diag_of(recs, 'servo_sim', n_diag)
            if 'timeout' in s.message}
    assert len(held) == 1, held
    held = held.pop()
    # The servo may have received a few samples more than the probe before the kill: the held
    # position is one of the move's samples, at or after the last one the probe got.
    k_probe = move_samples(plan1, recs['setpoint'].snapshot())[-1]
    k = np.arange(k_probe, int(plan1['samples']))
    p = plan_of(plan1).sample(k / RATE_HZ)[0]
    assert np.min(np.abs(p - held)) <= 1e-12, (held, last[-3:])
    assert 0.0 < held < 0.27
    assert 'setpoint timeout' in nodes['servo_sim'].log()

    n_diag = len(recs['diag'].messages)
    server = launch('profile_server', params_file=CONFIG, params={'initial_position': held})
    wait_new_subscriptions(probe, gids)
    probe.wait_until(lambda: any(s.message == 'tracking'
                                 for s in diag_of(recs, 'servo_sim', n_diag)), 20,
                     'servo_sim tracking again')
    wait_monitor_hears_plans(probe, recs, goal, monitor_plans(recs))
    wait_quiet(probe, recs, to_ns(recs['setpoint'].messages[-1].header.stamp))
    plan2 = send(recs, goal, 0.0)
    assert float(plan2['start_position']) == held
    report = recs['report'].wait_for(
        lambda m: values_of(m).get('start_stamp_ns') == plan2['start_stamp_ns'], 20,
        'the report of the first move of the restarted server')
    assert_normal(report, plan2)
    assert 'setpoint stream resumed' in nodes['servo_sim'].log()
    assert nodes['servo_sim'].running() and nodes['vibration_monitor'].running()
    assert server.running(), server.describe()


def monitor_plans(recs):
    """Return the latest ``plans_received`` of the monitor on /diagnostics (0 if none)."""
    seen = diag_of(recs, 'vibration_monitor')
    return int(values_of(seen[-1])['plans_received']) if seen else 0


def wait_monitor_hears_plans(probe, recs, goal, baseline, timeout=20.0):
    """
    Send NaN goals until the restarted monitor's /diagnostics count a received ``move_plan``.

    A reader discovered by the probe may not yet be matched by the server's writer; a plan
    sent before that is lost to it (volatile topic), so the test proves the path first.
    """
    deadline = time.monotonic() + timeout
    while True:
        n = len(recs['diag'].messages)
        goal.publish(Float64(data=math.nan))
        try:
            probe.wait_until(lambda: any(int(values_of(s)['plans_received']) > baseline
                                         for s in diag_of(recs, 'vibration_monitor', n)),
                             min(1.0, max(0.01, deadline - time.monotonic())),
                             'the monitor to count a move_plan')
            return
        except WaitTimeout:
            if time.monotonic() > deadline:
                raise


@pytest.mark.ros
def test_monitor_killed_and_restarted(launch, probe):
    nodes, recs, goal = start_stack(launch, probe)
    plan1 = send(recs, goal, 0.27)
    wait_samples_into(probe, recs, plan1, 0.3)
    gids = endpoint_gids(probe, ['move_plan', 'tip_accel_batch'])
    nodes['vibration_monitor'].proc.kill()
    nodes['vibration_monitor'].proc.wait(timeout=10)
    wait_move_sent(probe, recs, plan1)
    monitor = launch('vibration_monitor', params_file=CONFIG,
                     params={'diagnostics_period_s': 0.2})
    wait_new_subscriptions(probe, gids)
    wait_monitor_hears_plans(probe, recs, goal, 0)
    # The graph shows the new reader before the servo's writer has matched it: the tip
    # samples reach the monitor only from then on (seen: more than 2 s later under load).
    wait_monitor_hears_tips(probe, recs)
    wait_quiet(probe, recs, to_ns(recs['setpoint'].messages[-1].header.stamp))
    plan2 = send(recs, goal, 0.0)
    assert_normal(by_id(recs['report'], plan2['move_id'], timeout=20), plan2)
    # The move cut by the kill is not reported with numbers (a restarted monitor that still
    # receives its plan reports it incomplete: it never saw its start).
    for m in recs['report'].snapshot():
        if values_of(m)['move_id'] != plan2['move_id']:
            assert values_of(m)['move_id'] == plan1['move_id'], m.message
            assert_incomplete(m)
    every_sample_once(plan1, recs)
    gap_free(recs['setpoint'])
    tips = np.array([to_ns(m.header.stamp) for m in recs['tip'].snapshot()])
    assert np.all(np.diff(tips) > 0)
    assert nodes['profile_server'].running() and nodes['servo_sim'].running()
    assert monitor.running(), monitor.describe()


@pytest.mark.ros
def test_a_timeout_shorter_than_the_servo_s_tick_is_still_told(launch, probe):
    # servo_sim checks the stream on its joint_states tick: at 10 Hz each tick comes 0.1 s
    # after the one before, more than this 0.05 s timeout.  Such a tick judges the silence up
    # to the tick before, so the stop is told a tick later.  (Skipping the check on such
    # ticks, as servo_sim once did to excuse its own hold-ups, told it never.)
    nodes, recs, goal = start_stack(launch, probe, servo_params={
        'joint_states_rate_hz': 10.0, 'setpoint_timeout_s': 0.05, 'diagnostics_period_s': 0.2})
    plan = send(recs, goal, 0.27)
    wait_samples_into(probe, recs, plan, 0.6)
    probe.wait_until(lambda: diag_of(recs, 'servo_sim'), 10, 'servo_sim diagnostics')
    before = int(values_of(diag_of(recs, 'servo_sim')[-1])['setpoint_timeouts'])
    n_diag = len(recs['diag'].messages)
    nodes['profile_server'].proc.kill()
    nodes['profile_server'].proc.wait(timeout=10)

    def told():
        return [v for v in map(values_of, diag_of(recs, 'servo_sim', n_diag))
                if int(v['setpoint_timeouts']) > before]
    probe.wait_until(told, 10, 'a servo_sim setpoint timeout after the server was killed')
    assert 'hold_ups' in told()[-1]
    assert 'setpoint timeout:' in nodes['servo_sim'].log()
