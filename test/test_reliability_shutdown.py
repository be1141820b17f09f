"""
Promise: a signal ends each node cleanly; a node that cannot start says why and exits non-zero.

- Two full stacks run in one domain, in namespaces ``/int`` and ``/term``, each in the middle of
  a move (streaming, simulating, monitoring).  Every node of ``/int`` gets SIGINT, every node of
  ``/term`` SIGTERM, all at once: each exits with code 0 within a bounded time and its output
  has no traceback.
- SIGINT while a node converts a taken message (rclpy's ``take_message``): each node runs with
  its takes slowed down (``test/slow_take_node.py``) and the server flooded with
  vibration_reports to take, so that a signal lands inside one, and all three get SIGINT
  together, several times.  Python's default SIGINT
  handler raised ``KeyboardInterrupt`` there, which pybind11 turns into ``RuntimeError:
  Unable to convert call argument '0'``, and on a busy machine the node exited 1 with that
  traceback.  Each exits 0 without a traceback, and no ``KeyboardInterrupt`` is raised
  inside a take at all.
- Each node is started with bad start-up input, all concurrently: a parameter file that is not
  valid YAML, one with a value of the wrong type, one with a list for a number, one with a
  value out of range, a missing file, a ``-p`` override of the wrong type, an unknown
  ``--ros-args`` option.  Each exits with code 2, without a traceback, printing exactly one
  ``error:`` line that names the cause.
- SIGINT or SIGTERM while a node is still importing its modules ends it with exit 0, without a
  traceback.
- A node whose shutdown hangs (in its clean-up after SIGINT, in a callback that never returns
  after SIGTERM) ends itself ``SHUTDOWN_TIMEOUT_S`` after the signal with exit 1, and its
  output says so and shows where its main thread was; one whose exit hangs after its clean-up
  (an at-exit handler) ends itself ``EXIT_TIMEOUT_S`` after it, with exit 1 and the stacks.
"""

import random
import signal
import subprocess
import sys
import time

from ascurve_ros.launching.processes import executable, NodeProcess
from ascurve_ros.nodes.runtime import EXIT_TIMEOUT_S, SHUTDOWN_TIMEOUT_S
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from reliability_util import CONFIG, NODES, ROOT
from ros_harness import wait_until_importing_numpy
import slow_take_node
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

#: Seconds a signalled node may take to exit.
EXIT_WITHIN_S = 5.0


@pytest.mark.ros
def test_sigint_and_sigterm_end_every_node_cleanly_mid_move(launch, probe):
    groups = {'int': signal.SIGINT, 'term': signal.SIGTERM}
    nodes = {g: [launch(n, params_file=CONFIG, extra=['-r', '__ns:=/%s' % g]) for n in NODES]
             for g in groups}
    for g in groups:
        plans = probe.subscribe(DiagnosticStatus, '/%s/move_plan' % g, history=True)
        goal = probe.publisher(Float64, '/%s/move_goal' % g)
        probe.wait_for_subscribers(goal, timeout=20)
        probe.wait_until(lambda: probe.node.count_subscribers('/%s/setpoint' % g) >= 1
                         and probe.node.count_subscribers('/%s/tip_accel_batch' % g) >= 1, 20,
                         'the /%s stack to match' % g)
        goal.publish(Float64(data=0.27))
        assert plans.wait_for_count(1, 10)[0].level == DiagnosticStatus.OK
    for g, sig in groups.items():
        for node in nodes[g]:
            node.proc.send_signal(sig)
    deadline = time.monotonic() + EXIT_WITHIN_S
    for g in groups:
        for node in nodes[g]:
            try:
                code = node.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                code = 'still running after %.0f s' % EXIT_WITHIN_S
            out = node.log()
            assert code == 0, '%s /%s: exit %s\n%s' % (node.exe, g, code, out[-2000:])
            assert 'Traceback' not in out, out


#: Times the three nodes are started with slow takes and interrupted together.
TAKE_ROUNDS = 3


@pytest.mark.ros
def test_sigint_inside_a_message_take_exits_cleanly(ros_domain, probe, tmp_path):
    rng = random.Random(11)
    helper = str(ROOT / 'test' / 'slow_take_node.py')
    batches = probe.subscribe(JointTrajectory, 'tip_accel_batch')
    reports = probe.publisher(DiagnosticStatus, 'vibration_report')
    failures = []
    for r in range(TAKE_ROUNDS):
        nodes = [NodeProcess([sys.executable, helper, n], ros_domain.domain_id,
                             tmp_path / ('%s-%d.log' % (n, r)), params_file=CONFIG)
                 for n in NODES]
        try:
            # servo_sim takes the setpoint windows and the monitor the tip batches; the
            # server takes the reports of the burst below (and ignores them).
            probe.wait_until(lambda: probe.node.count_subscribers('tip_accel_batch') >= 2
                             and probe.node.count_subscribers('vibration_report') >= 1, 30,
                             'round %d: the monitor and the server to match' % r)
            batches.wait_for_count(len(batches.messages) + 20, 20)
            for _ in range(20):
                reports.publish(DiagnosticStatus(name='not a report'))
            time.sleep(rng.uniform(0.1, 0.3))  # a different phase of the takes each round
            for node in nodes:
                node.proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + EXIT_WITHIN_S
            for node in nodes:
                try:
                    code = node.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    code = 'still running after %.0f s' % EXIT_WITHIN_S
                out = node.log()
                if (code != 0 or 'Traceback' in out
                        or slow_take_node.INTERRUPTED in out):
                    failures.append('round %d, %s: exit %s\n%s'
                                    % (r, node.exe, code, out[-2000:]))
        finally:
            for node in nodes:
                node.stop()
    assert not failures, '\n\n'.join(failures)


@pytest.mark.ros
@pytest.mark.parametrize('where, sig', [('cleanup', signal.SIGINT), ('callback', signal.SIGTERM)])
def test_a_node_whose_shutdown_hangs_ends_itself_and_says_where(
        ros_domain, tmp_path, where, sig):
    # rclpy's handlers only shut the context down, so before the guard neither SIGINT nor
    # SIGTERM could end a node stuck there: only SIGKILL did, and its log said nothing.
    helper = str(ROOT / 'test' / 'hanging_node.py')
    node = NodeProcess([sys.executable, helper, where], ros_domain.domain_id,
                       tmp_path / 'hanging.log', read_lines=True)
    try:
        assert node.wait_for_line(lambda line: line.strip() == 'ready', timeout=30), node.log()
        node.proc.send_signal(sig)
        code = node.proc.wait(timeout=SHUTDOWN_TIMEOUT_S + 10.0)
    finally:
        node.stop()
    out = node.log()
    assert code == 1, out
    assert ('error: hanging_node still not shut down %g s after %s; ending it (exit 1).'
            % (SHUTDOWN_TIMEOUT_S, sig.name)) in out, out
    frame = {'cleanup': 'in destroy_node', 'callback': 'in tick'}[where]
    assert frame in out, out  # the stack of the main thread, where it hung


@pytest.mark.ros
def test_a_node_whose_exit_hangs_after_its_clean_up_ends_itself(ros_domain, tmp_path):
    # Its clean-up finishes after SIGINT; then an at-exit handler never returns, as the
    # interpreter's exit could hang in the middleware. faulthandler's thread, armed by the
    # first at-exit handler (registered when the clean-up finished), ends it EXIT_TIMEOUT_S
    # later with exit 1 and the stacks.
    helper = str(ROOT / 'test' / 'hanging_node.py')
    node = NodeProcess([sys.executable, helper, 'exit'], ros_domain.domain_id,
                       tmp_path / 'hanging.log', read_lines=True)
    try:
        assert node.wait_for_line(lambda line: line.strip() == 'ready', timeout=30), node.log()
        node.proc.send_signal(signal.SIGINT)
        code = node.proc.wait(timeout=EXIT_TIMEOUT_S + 20.0)
    finally:
        node.stop()
    out = node.log()
    assert code == 1, out
    assert 'Timeout (0:00:%02d)!' % EXIT_TIMEOUT_S in out, out
    assert 'in hang_at_exit' in out and 'still not shut down' not in out, out


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_a_node_imports_ends_it_quietly(ros_domain, tmp_path, sig):
    # Ctrl-C just after `ros2 launch` started: the nodes are still importing numpy, scipy and
    # rclpy.  Python's default handler raised KeyboardInterrupt in the import (a traceback and
    # death by the signal); SIGTERM killed the node.  The entry point records the signal and
    # exits 0 without starting the node.
    codes, failures = {}, []
    for name in NODES:
        node = NodeProcess(name, ros_domain.domain_id, tmp_path / ('%s.log' % name),
                           params_file=CONFIG)
        try:
            assert wait_until_importing_numpy(node.proc), 'no numpy import in %s' % name
            node.proc.send_signal(sig)
            codes[name] = node.proc.wait(timeout=60)
        finally:
            node.stop()
        out = node.log()
        if codes[name] != 0 or 'Traceback' in out or 'KeyboardInterrupt' in out:
            failures.append('%s: exit %s\n%s' % (name, codes[name], out[-2000:]))
    assert not failures, '\n\n'.join(failures)


BAD_FILES = {
    'not_yaml': '/**/{node}:\n  ros__parameters:\n    {name}: [0.1\n',
    'wrong_type': '/**/{node}:\n  ros__parameters:\n    {name}: fast\n',
    'list': '/**/{node}:\n  ros__parameters:\n    {name}: [1.0, 2.0]\n',
    'range': '/**/{node}:\n  ros__parameters:\n    {name}: -5.0\n',
    # A misspelled name: rclpy keeps it and never applies it, so the default stayed in force.
    'misspelled': '/**/{node}:\n  ros__parameters:\n    {name}s: 0.5\n',
}
#: A double parameter of each node, and what names the cause in the error line.
TARGET = {'profile_server': 'vmax', 'servo_sim': 'damping_ratio',
          'vibration_monitor': 'tolerance'}


@pytest.mark.ros
def test_bad_start_input_says_why_in_one_line(ros_domain, tmp_path):
    cases = []
    for node, name in TARGET.items():
        for kind, text in BAD_FILES.items():
            path = tmp_path / ('%s-%s.yaml' % (node, kind))
            path.write_text(text.format(node=node, name=name))
            why = {'not_yaml': 'params file',
                   'misspelled': '%ss is not a parameter of %s (did you mean %s?)'
                   % (name, node, name)}.get(kind, name)
            cases.append((node, kind, ['--params-file', str(path)], why))
        cases.append((node, 'missing', ['--params-file', str(tmp_path / 'nope.yaml')],
                      'nope.yaml'))
        cases.append((node, 'p_type', ['-p', '%s:=fast' % name], name))
        cases.append((node, 'p_misspelled', ['-p', '%ss:=0.5' % name],
                      '%ss is not a parameter of %s' % (name, node)))
        cases.append((node, 'bad_option', ['--bogus'], '--bogus'))
    failures = []
    # One node's cases at a time (9 processes): 27 starting at once on a busy 2-core machine
    # took one of them past the bound of its wait.
    for batch in [[c for c in cases if c[0] == n] for n in TARGET]:
        procs = []
        for node, kind, args, why in batch:
            log = open(tmp_path / ('%s-%s.log' % (node, kind)), 'w+b')
            proc = subprocess.Popen([executable(node), '--ros-args'] + args, env=ros_domain.env,
                                    stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)
            procs.append((node, kind, why, proc, log))
        for node, kind, why, proc, log in procs:
            try:
                code = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = 'still running'
            log.seek(0)
            out = log.read().decode(errors='replace')
            log.close()
            errors = [ln for ln in out.splitlines() if ln.startswith('error: ')]
            others = [ln for ln in out.splitlines()
                      if ln.strip() and not ln.startswith('error: ')]
            ok = (code == 2 and len(errors) == 1 and why in errors[0] and 'Traceback' not in out
                  and all(ln.startswith('[ERROR] [rcl]') for ln in others))
            if not ok:
                failures.append('%s %s: exit %s\n%s' % (node, kind, code, out))
    assert not failures, '\n\n'.join(failures)
