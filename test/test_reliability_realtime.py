"""
Promise: with real-time priority no setpoint is lost under load; without, overload is visible.

Both tests run the three nodes with the paper's setup and moves of 0.27 m back and forth, each
sent once the report of the one before has arrived, while busy-loop processes of this test
(one per core) saturate the machine.

1. ``realtime_priority: 50`` on profile_server and servo_sim (SCHED_FIFO, logged; skipped where
   the system refuses it): during ``LOAD_S`` (15 s in CI, 60 s with ``-m slow``) every move's
   samples reach servo_sim once and each is answered by a tip sample, servo_sim's counters show
   no stamp gap and no ignored setpoint (its setpoint timeouts and underruns are reported), and
   every report is complete.
2. Normal scheduling under the same load.  On this machine the lean stack keeps up with two
   busy loops at normal priority (servo_sim about 10-35 ms behind; even under SCHED_IDLE), so
   to exercise the overload path servo_sim is also starved completely for ``STARVE_S`` (SIGSTOP)
   during one move: its lag is reported on /diagnostics (WARN, ``behind real time``), every move
   is reported either complete with every sample or incomplete with a reason (only the starved
   one may be), and after the load everything recovers by itself: the diagnostics return to OK
   and the next move is complete, every sample once, with no restart of anything.
"""

import re
import signal
import time

from ascurve_ros.launching.processes import executable, NodeProcess
from ascurve_ros.messages import tip_batch_of, to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from reliability_util import (by_id, CONFIG, figures, Load, move_samples, NODES, samples_of,
                              wait_monitor_hears_tips, wait_readers)
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

#: Seconds of load: (CI, slow).
LOAD_S = (15.0, 60.0)
#: How long servo_sim is starved completely (stopped) in the degradation test [s]: longer
#: than the monitor's stream_timeout_s (2 s), so the move is cut off.
STARVE_S = 2.5
RT = {'realtime_priority': 50}


class Stack:
    """The three nodes as processes (optionally under ``nice``), the probe's recorders."""

    def __init__(self, probe, domain, tmp_path, params, prefix=()):
        prefix = list(prefix)
        self.probe = probe
        self.nodes = {n: NodeProcess(prefix + [executable(n)], domain,
                                     tmp_path / ('%s.log' % n), params_file=CONFIG,
                                     params=dict(params.get(n, {}), diagnostics_period_s=0.5))
                      for n in NODES}
        self.plan = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
        self.report = probe.subscribe(DiagnosticStatus, 'vibration_report')
        self.setpoint = probe.subscribe(JointTrajectory, 'setpoint', depth=100000)
        self.tips = probe.subscribe(JointTrajectory, 'tip_accel_batch', depth=100000)
        self.diag = probe.subscribe(DiagnosticArray, '/diagnostics')
        self.goal = probe.publisher(Float64, 'move_goal', depth=100)
        g = probe.node
        probe.wait_for_subscribers(self.goal, timeout=30)
        probe.wait_until(lambda: g.count_subscribers('tip_accel_batch') >= 2
                         and g.count_subscribers('move_plan') >= 2
                         and g.count_subscribers('setpoint') >= 2
                         and g.count_publishers('vibration_report') >= 1, 30,
                         'the stack to match its topics')
        wait_readers(probe, [self.plan, self.report, self.setpoint, self.tips])
        wait_monitor_hears_tips(probe, {'diag': self.diag}, timeout=30.0)
        self.moves = []  # (phase, plan values, report)
        self.target = 0.27

    def status(self, node, since=0):
        """Return the key/values (with ``_level`` and ``_message``) of a node's statuses."""
        out = []
        for arr in self.diag.snapshot()[since:]:
            for s in arr.status:
                if s.name.endswith('/' + node):
                    out.append(dict(values_of(s), _level=s.level, _message=s.message))
        return out

    def move(self, phase, timeout=60.0, stall=None):
        n = len(self.plan.messages)
        self.goal.publish(Float64(data=self.target))
        plan = self.plan.wait_for_count(n + 1, timeout)[n]
        assert plan.level == DiagnosticStatus.OK, plan.message
        v = values_of(plan)
        if stall is not None:
            at = int(v['start_stamp_ns']) + 500_000_000
            self.setpoint.wait_for(lambda m: to_ns(m.header.stamp) >= at, 10,
                                   'a setpoint 0.5 s into the move')
            stall()
        report = by_id(self.report, v['move_id'], timeout=timeout)
        self.moves.append((phase, v, report))
        self.target = 0.27 - self.target
        return v, report

    def check_complete(self, plan, report):
        """Every sample of the move sent once and answered by a tip sample; report complete."""
        setpoints = self.setpoint.snapshot()
        k = move_samples(plan, setpoints)
        np.testing.assert_array_equal(k, np.arange(int(plan['samples'])),
                                      err_msg='move %s: samples missing or repeated'
                                      % plan['move_id'])
        lo, hi = int(plan['start_stamp_ns']), int(plan['last_sample_stamp_ns'])
        sp = samples_of(setpoints)['stamp_ns']
        tips = np.array([s for m in self.tips.snapshot() for s, _ in tip_batch_of(m)],
                        dtype=np.int64)
        np.testing.assert_array_equal(tips[(tips >= lo) & (tips <= hi)],
                                      sp[(sp >= lo) & (sp <= hi)],
                                      err_msg='move %s: a sample not answered by servo_sim'
                                      % plan['move_id'])
        r = values_of(report)
        assert r['complete'] == 'True', (plan['move_id'], report.message)

    def close(self):
        return {n: p.stop() for n, p in self.nodes.items()}


def starve(node, seconds):
    """Stop a node for ``seconds`` (it gets no CPU at all), then let it go on."""
    node.proc.send_signal(signal.SIGSTOP)
    try:
        time.sleep(seconds)  # the starvation itself, not a synchronisation
    finally:
        node.proc.send_signal(signal.SIGCONT)


def fifo_or_skip(stack):
    """Check that both loop nodes say they run under SCHED_FIFO; skip where not permitted."""
    for name in ('profile_server', 'servo_sim'):
        log = stack.nodes[name].log()
        if 'not permitted' in log:
            pytest.skip('SCHED_FIFO not permitted here: %s' % log.splitlines()[0])
        assert re.search(r'running under SCHED_FIFO priority 50 \(\d+ threads\)', log), log


@pytest.mark.ros
@pytest.mark.parametrize('full', [False, pytest.param(True, marks=pytest.mark.slow)])
def test_realtime_priority_loses_no_setpoint_under_load(ros_domain, probe, tmp_path, full):
    load_s = LOAD_S[full]
    stack = Stack(probe, ros_domain.domain_id, tmp_path,
                  {'profile_server': RT, 'servo_sim': RT})
    try:
        fifo_or_skip(stack)
        with Load(load_s + 60.0) as load:
            start = time.monotonic()
            while time.monotonic() - start < load_s:
                stack.move('loaded')
            busy = load.cpu_seconds() / (time.monotonic() - start) / load.n
            assert load.running(), 'the load ended before the moves did'
            wall = time.monotonic() - start
        for _, plan, report in stack.moves:
            stack.check_complete(plan, report)
        servo = stack.status('servo_sim')[-1]
        server = stack.status('profile_server')
        # No setpoint lost: no gap in sample time, none refused.  A setpoint timeout (no
        # message and nothing due for 0.1 s) is counted, not a loss: on this shared machine one
        # came once even under SCHED_FIFO, with every sample still arriving.
        for key in ('stamp_gaps', 'ignored_setpoints'):
            assert int(servo[key]) == 0, (key, servo, stack.nodes['servo_sim'].log()[-3000:])
        figures('realtime_load', load_s=round(wall, 1), load_cpu_share=round(busy, 2),
                moves=len(stack.moves), servo_samples=int(servo['samples']),
                servo_underruns=int(servo['underruns']),
                servo_setpoint_timeouts=int(servo['setpoint_timeouts']),
                servo_max_lag_s=max(float(s['lag_s']) for s in stack.status('servo_sim')),
                server_max_lag_s=max(float(s['lag_s']) for s in server),
                server_late_samples=int(server[-1]['late_samples']),
                server_stalls=int(server[-1]['stream_stalls']))
    finally:
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes


@pytest.mark.ros
@pytest.mark.parametrize('full', [False, pytest.param(True, marks=pytest.mark.slow)])
def test_overload_without_realtime_priority_is_reported_and_recovers(
        ros_domain, probe, tmp_path, full):
    load_s = LOAD_S[full]
    stack = Stack(probe, ros_domain.domain_id, tmp_path, {})
    servo = stack.nodes['servo_sim']
    try:
        stack.move('before')
        n_diag = len(stack.diag.messages)
        with Load(load_s + 60.0) as load:
            start = time.monotonic()
            stack.move('loaded')
            stack.move('starved', stall=lambda: starve(servo, STARVE_S))
            while time.monotonic() - start < load_s:
                stack.move('loaded', timeout=load_s + 60.0)
            busy = load.cpu_seconds() / (time.monotonic() - start) / load.n
            wall = time.monotonic() - start
        # Overload is visible: the starved servo reports its lag on /diagnostics.
        lagging = [s for node in ('profile_server', 'servo_sim')
                   for s in stack.status(node, n_diag)
                   if s['_level'] == DiagnosticStatus.WARN and 'behind real time' in s['_message']]
        assert any(float(s['lag_s']) >= STARVE_S * 0.8 for s in lagging), [
            (s['_message'], s['lag_s']) for s in stack.status('servo_sim', n_diag)]
        # No move goes missing: each is complete with every sample, or says why not.
        incomplete = {}
        for phase, plan, report in stack.moves:
            r = values_of(report)
            if r['complete'] == 'True':
                stack.check_complete(plan, report)
            else:
                assert report.level == DiagnosticStatus.WARN and r.get('reason'), r
                incomplete[plan['move_id']] = (phase, r['reason'])
        assert all(phase == 'starved' for phase, _ in incomplete.values()), incomplete
        # Recovery by itself: a complete move, and OK diagnostics again.
        plan, report = stack.move('after')
        stack.check_complete(plan, report)
        n_after = len(stack.diag.messages)

        def latest():
            return {node: stack.status(node, n_after)[-1:] for node in
                    ('profile_server', 'servo_sim', 'vibration_monitor')}
        probe.wait_until(lambda: all(s and s[0]['_level'] == DiagnosticStatus.OK
                                     for s in latest().values()), 60,
                         lambda: 'the diagnostics to return to OK: %s' % latest())
        for node in stack.nodes.values():
            assert node.running(), node.describe()
        figures('overload', load_s=round(wall, 1), load_cpu_share=round(busy, 2),
                moves=len(stack.moves), incomplete=incomplete,
                max_lag_s={node: max([float(s['lag_s']) for s in stack.status(node, n_diag)]
                                     or [0.0]) for node in ('profile_server', 'servo_sim')},
                lag_warnings=len(lagging))
    finally:
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
