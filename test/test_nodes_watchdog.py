"""
Promise: a setpoint stream that stops mid-move is detected, logged, restarted, and the move ends.

The three nodes run with the paper's setup.  Two moves of 0.27 m, each stalled 0.5 s after its
start:

1. the server's setpoint timer is cancelled (``test_cancel_stream_timer``, as if it had stopped
   firing, the failure a soak once showed): the watchdog thread logs the stall at ERROR with its
   length and the limit, recreates the timer, the stream resumes (logged with the gap) and
   /diagnostics counts the stall and the restart;
2. the whole server process is stopped for 1 s (SIGSTOP, then SIGCONT): its executor and the
   watchdog stall together; whichever runs first afterwards, the stall is counted and logged
   once, with its length (about 1 s).

After each stall the server sends the samples that came due meanwhile at once (the grid is
indexed by time), so every sample of the move is sent exactly once; the monitor's report says
the move is complete, or incomplete with a reason, never nothing.
"""

import re
import signal
import time

from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from reliability_util import by_id, move_samples, start_stack, wait_monitor_hears_tips
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

#: Stall limit of the server's watchdog in this test [s].
STALL_LIMIT_S = 0.2


def wait_log(probe, node, pattern, timeout):
    """Wait for a line of the node's log matching ``pattern``; return the match."""
    found = []

    def seen():
        found[:] = re.findall(pattern, node.log())
        return bool(found)
    probe.wait_until(seen, timeout, 'the %s log to match %r' % (node.exe, pattern))
    return found


def stalled_move(probe, recs, goal, target, stall):
    """Send a goal, call ``stall()`` 0.5 s into the move, return (plan, report)."""
    n = len(recs['plan'].messages)
    goal.publish(Float64(data=target))
    plan = recs['plan'].wait_for_count(n + 1, 20)[n]
    assert plan.level == DiagnosticStatus.OK, plan.message
    v = values_of(plan)
    at = int(v['start_stamp_ns']) + 500_000_000
    recs['setpoint'].wait_for(lambda m: to_ns(m.header.stamp) >= at, 10,
                              'a setpoint 0.5 s into the move')
    stall()
    report = by_id(recs['report'], v['move_id'], timeout=30)
    return v, report


def check_move(plan, report, setpoints):
    k = move_samples(plan, setpoints)
    np.testing.assert_array_equal(k, np.arange(int(plan['samples'])),
                                  err_msg='move %s: samples missing or repeated' % plan['move_id'])
    r = values_of(report)
    if r['complete'] != 'True':
        assert report.level == DiagnosticStatus.WARN and r.get('reason'), r


@pytest.mark.ros
def test_a_stalled_stream_is_detected_restarted_and_the_move_ends(launch, probe):
    nodes, recs, goal = start_stack(launch, probe,
                                    params={'stall_timeout_s': STALL_LIMIT_S,
                                            'diagnostics_period_s': 0.2})
    server = nodes['profile_server']
    wait_monitor_hears_tips(probe, recs)

    def cancel_timer():
        result = probe.set_parameters('profile_server', {'test_cancel_stream_timer': True})
        assert result[0].successful, result[0].reason

    plan, report = stalled_move(probe, recs, goal, 0.27, cancel_timer)
    stalled = wait_log(probe, server, r'setpoint stream stalled: no message for ([0-9.]+) s '
                       r'\(limit ([0-9.]+) s\) while move (\d+) runs', 10)
    gap, limit, move_id = stalled[0]
    assert float(gap) > STALL_LIMIT_S and float(limit) == STALL_LIMIT_S
    assert int(move_id) == int(plan['move_id'])
    assert 'setpoint timer recreated' in server.log()
    resumed = wait_log(probe, server, r'setpoint stream resumed: ([0-9.]+) s without', 10)
    assert float(resumed[0]) > STALL_LIMIT_S
    check_move(plan, report, recs['setpoint'].snapshot())

    def server_status():
        return [values_of(s) for arr in recs['diag'].snapshot() for s in arr.status
                if s.name.endswith('/profile_server')]
    probe.wait_until(lambda: any(int(s['stream_stalls']) >= 1 and int(s['timer_restarts']) >= 1
                                 for s in server_status()), 10,
                     'the server to count the stall and the restart on /diagnostics')

    def sigstop():
        server.proc.send_signal(signal.SIGSTOP)
        try:
            time.sleep(1.0)  # the stall itself, not a synchronisation
        finally:
            server.proc.send_signal(signal.SIGCONT)

    stall_re = r'setpoint stream stalled: no message for ([0-9.]+) s'
    resumed_re = r'setpoint stream resumed: ([0-9.]+) s without'
    before = len(re.findall(resumed_re, server.log()))
    plan, report = stalled_move(probe, recs, goal, 0.0, sigstop)
    check_move(plan, report, recs['setpoint'].snapshot())
    # A stall of the busy machine's own may be logged without its end yet: wait for it.
    probe.wait_until(lambda: len(re.findall(stall_re, server.log()))
                     == len(re.findall(resumed_re, server.log())), 10,
                     lambda: 'every logged stall to be resumed: ' + server.log()[-2000:])
    log = server.log()
    stalls = re.findall(stall_re, log)
    resumed = re.findall(resumed_re, log)
    # Every stall logged once and resumed; the SIGSTOP's is the one of about 1 s.  A busy
    # machine can add stalls of its own (seen: 0.35 s while idle after start-up), which the
    # watchdog reports the same way.
    assert len(stalls) == len(resumed) >= 2, log[-3000:]
    assert sum(float(g) >= 0.9 for g in resumed[before:]) == 1, log[-3000:]
    probe.wait_until(lambda: any(int(s['stream_stalls']) == len(stalls)
                                 for s in server_status()), 10,
                     'the server to count every logged stall on /diagnostics')
    for node in nodes.values():
        assert node.running(), node.describe()


@pytest.mark.ros
def test_a_stall_of_the_idle_xy_server_is_logged_with_its_positions(launch, probe):
    # The stall line names the held position: an array for several joints (its %g formatting
    # once killed the watchdog thread of the XY server with a TypeError).
    from pathlib import Path
    xy = Path(__file__).resolve().parents[1] / 'config' / 'xy_stage.yaml'
    setpoints = probe.subscribe(JointTrajectory, 'setpoint')
    server = launch('profile_server', params_file=xy,
                    params={'stall_timeout_s': STALL_LIMIT_S, 'start_position_timeout_s': 0.0})
    probe.wait_for_node('profile_server', timeout=20)
    # The watchdog measures from the last message sent: it is armed by the first one (on a
    # busy machine the node answers parameter sets before its first timer tick).
    setpoints.wait_for_count(1, 20)
    result = probe.set_parameters('profile_server', {'test_cancel_stream_timer': True})
    assert result[0].successful, result[0].reason
    wait_log(probe, server, r'stalled: no message for [0-9.]+ s \(limit [0-9.]+ s\) while '
             r'idle at \[0, 0\] m', 10)
    wait_log(probe, server, r'setpoint timer recreated', 10)
    assert 'Traceback' not in server.log(), server.log()
    assert server.running(), server.describe()
