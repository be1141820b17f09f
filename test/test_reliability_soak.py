"""
Promise: moves back to back for a long time are all reported, and no node grows.

- Process soak: the three nodes with the paper's setup run ``soak_moves`` moves back to back
  (20 in CI, 200 with ``-m slow``): short moves of 10 mm alternating between 0 and 0.01 m, each
  goal sent as soon as the previous move's last sample is out.  Every move gets exactly one
  report with every tip sample of the move (complete); OK when it settled, WARN with its
  numbers when the next move cut it while the beam still rang.  Every few moves the
  diagnostics period of all three nodes and the servo's setpoint timeout are changed (these
  recreate timers).  Resident memory (``VmRSS``), threads and open file descriptors of each
  node are read from ``/proc`` every tenth of the moves, after a warm-up (the monitor's tip
  history, ``buffer_s`` = 1 s here, is full by then) and at the end: RSS may grow by at most
  ``RSS_GROWTH_KB`` after the warm-up and, in a long soak, by ``SECOND_HALF_KB`` over the
  second half; threads and file descriptors not at all; the graph's publishers and
  subscriptions of each node are the same before and after.
- In-process: each node class is built in this process and its change-sensitive parameters are
  set back and forth many times; its timers, subscriptions, publishers, services and clients
  stay the same in number.
"""

import math

from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
import rclpy
from rclpy.parameter import Parameter
from reliability_util import (figures, NODES, open_fds, proc_status, rss_kb, size,
                              start_stack, wait_monitor_hears_tips)
from std_msgs.msg import Float64

#: Allowed growth of a node's resident memory from the warm-up to the end [kB].  The monitor
#: steps up once by up to ~3.3 MB within the first minute (middleware pools growing to the
#: largest backlog seen), so this bound only catches gross leaks in the short CI run.
RSS_GROWTH_KB = 8192
#: Allowed growth over the second half of a soak of at least ``LONG_SOAK`` moves [kB]
#: (measured: <= 80 kB; a leak of one small tuple per tip sample adds ~1.2 MB here).
SECOND_HALF_KB = 512
LONG_SOAK = 100
#: The monitor's tip history (``buffer_s``, read-only) is kept short so that it is full after
#: the warm-up: with the default 60 s it fills for 180 s at 333 Hz (about 185 B a sample).
MONITOR = {'buffer_s': 1.0}
#: Moves between parameter changes that recreate timers.
RETIME_EVERY = 5


def graph(probe):
    g = probe.node
    out = {}
    for name in NODES:
        pubs = sorted(t for t, _ in g.get_publisher_names_and_types_by_node(name, '/'))
        subs = sorted(t for t, _ in g.get_subscriber_names_and_types_by_node(name, '/'))
        out[name] = (pubs, subs)
    return out


def footprint(nodes):
    return {n: {'rss_kb': rss_kb(p.pid), 'threads': int(proc_status(p.pid)['Threads']),
                'fds': open_fds(p.pid)} for n, p in nodes.items()}


@pytest.mark.ros
@pytest.mark.parametrize('full', [False, pytest.param(True, marks=pytest.mark.slow)])
def test_soak_every_move_reported_memory_flat(launch, probe, full):
    n_moves = size('soak_moves', full)
    nodes, recs, goal = start_stack(launch, probe, monitor_params=MONITOR)
    for name in NODES:
        probe.wait_for_node(name, timeout=20)
    wait_monitor_hears_tips(probe, recs)
    before_graph = graph(probe)
    plans, reports, setpoints = recs['plan'], recs['report'], recs['setpoint']
    warmup = max(12, n_moves // 10)   # about 3 s: the monitor's history is full
    start_fp = None
    retimed = 0
    trace = {n: [] for n in NODES}
    for i in range(n_moves):
        if i % max(1, n_moves // 10) == 0:
            for name, fp in footprint(nodes).items():
                trace[name].append(fp['rss_kb'])
        if i == warmup:
            start_fp = footprint(nodes)
        if i and i % RETIME_EVERY == 0:
            period = 0.5 if (i // RETIME_EVERY) % 2 else 1.0
            for name in NODES:
                extra = {'setpoint_timeout_s': 0.1 + period / 10} if name == 'servo_sim' else {}
                res = probe.set_parameters(name, dict(diagnostics_period_s=period, **extra))
                assert all(r.successful for r in res), [r.reason for r in res]
            retimed += 1
        goal.publish(Float64(data=0.01 if i % 2 == 0 else 0.0))
        plan = plans.wait_for_count(i + 1, 20)[i]
        assert plan.level == DiagnosticStatus.OK, plan.message
        last = int(values_of(plan)['last_sample_stamp_ns'])
        probe.wait_until(lambda: to_ns(setpoints.messages[-1].header.stamp) > last, 20,
                         'the end of move %d' % (i + 1))
    # The last move is reported after settle_hold_s.
    got = reports.wait_for_count(n_moves, timeout=20)
    ids = sorted(int(values_of(m)['move_id']) for m in got)
    assert ids == list(range(1, n_moves + 1)), 'moves not reported exactly once'
    settled = 0
    for m in got:
        # Complete: every tip sample of the move was there.  A move cut short by the next one
        # while the beam still rings (repeated short moves can pump the mode) is a WARN with
        # its measured numbers, which is a report too.
        v = values_of(m)
        assert v['complete'] == 'True', m.message
        assert m.level == (DiagnosticStatus.OK if v['settled'] == 'True'
                           else DiagnosticStatus.WARN), m.message
        assert math.isfinite(float(v['residual_peak'])), v
        settled += v['settled'] == 'True'
    end_fp = footprint(nodes)
    assert graph(probe) == before_graph, 'publishers/subscriptions changed'
    growth = {n: end_fp[n]['rss_kb'] - start_fp[n]['rss_kb'] for n in NODES}
    # Over the second half of the moves (readings taken between moves, every tenth of them).
    second = {n: trace[n][-1] - trace[n][len(trace[n]) // 2] for n in NODES}
    figures('soak', moves=n_moves, reported=len(got), settled=settled, retimed=retimed,
            rss_growth_kb=growth, rss_second_half_growth_kb=second, footprint_start=start_fp,
            footprint_end=end_fp, rss_trace_kb=trace)
    for name in NODES:
        a, b = start_fp[name], end_fp[name]
        assert growth[name] <= RSS_GROWTH_KB, '%s grew by %d kB (bound %d kB)' % (
            name, growth[name], RSS_GROWTH_KB)
        if n_moves >= LONG_SOAK:
            assert second[name] <= SECOND_HALF_KB, (
                '%s grew by %d kB over the second half (bound %d kB)'
                % (name, second[name], SECOND_HALF_KB))
        assert b['threads'] == a['threads'], (name, a, b)
        assert b['fds'] <= a['fds'], (name, a, b)
    for node in nodes.values():
        assert node.running(), node.describe()


def counts(node):
    return {kind: len(list(getattr(node, kind)))
            for kind in ('timers', 'subscriptions', 'publishers', 'services', 'clients')}


@pytest.mark.ros
@pytest.mark.parametrize('name', NODES)
def test_parameter_changes_do_not_grow_timers_or_subscriptions(ros_domain, name):
    module = __import__('ascurve_ros.nodes.%s' % name, fromlist=['x'])
    cls = {'profile_server': 'ProfileServer', 'servo_sim': 'ServoSim',
           'vibration_monitor': 'VibrationMonitor'}[name]
    # The node classes build on the default context: init it here (this process's probe
    # fixtures use contexts of their own).
    rclpy.init(domain_id=ros_domain.domain_id,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    try:
        node = getattr(module, cls)()
        before = counts(node)
        changes = {
            'profile_server': [('diagnostics_period_s', 0.5, 1.0),
                               ('natural_frequency_hz', 14.28, 15.87)],
            'servo_sim': [('diagnostics_period_s', 0.5, 1.0), ('setpoint_timeout_s', 0.2, 0.1),
                          ('natural_frequency_hz', 14.28, 15.87), ('tracking', 'servo', 'ideal')],
            'vibration_monitor': [('diagnostics_period_s', 0.5, 1.0), ('tolerance', 0.2, 0.1)],
        }[name]
        for i in range(100):
            for pname, a, b in changes:
                res = node.set_parameters([Parameter(pname, value=a if i % 2 == 0 else b)])
                assert res[0].successful, res[0].reason
        assert counts(node) == before, (before, counts(node))
        assert before['timers'] >= 2 and before['subscriptions'] >= 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
