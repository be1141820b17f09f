"""
CPU benchmark: what the three nodes cost, idle and moving, beside a bare rclpy chain.

Each node runs as a process in a ROS domain of its own; its CPU is read from
``/proc/<pid>/stat`` (user + system time of all its threads) over a fixed window and given in
% of one core.  Measured in one run, one after the other (never at the same time, so they do
not compete for the cores):

1. the bare chain (``bare_chain.py``): a 333 Hz timer publishing a one-point JointTrajectory,
   a node republishing Imu + JointState for each message, a subscriber: the message pattern of
   a one-point-per-sample stream with no work done, in plain rclpy;
2. an empty 333 Hz timer in a process of its own (``bare_chain.py ticker``): what a wake-up
   costs;
3. the three nodes idle (holding position);
4. the three nodes while 0.27 m paper moves go back and forth, each goal sent when the previous
   move's ``vibration_report`` has arrived (the reports are checked: complete, every one).

The ratio is the nodes' total over the bare chain's.  With ``--profile`` each node is also
sampled with py-spy during moves (outside the CPU windows: py-spy pauses its target to read
it), and its CPU per setpoint sample is split into what the samples were doing: the executor's
wake-up and dispatch, taking (deserialising) a message, publishing, the plant step, the core's
sampling and measuring, the node's own Python.

With ``--joints x,y`` the nodes run with those ``joint_names`` (an XY stage: a stage and beam
per joint in servo_sim, every joint in each setpoint and tip sample) and the moves are
``joint_goal`` diagonals (the first joint 0.27 m, each further one half as far), so the cost of
a second axis can be read beside the one-joint figures.

Run::

    .venv/bin/python benchmarks/cpu_load.py [--seconds 20] [--profile] [--joints x,y] [--json]
"""

from collections import Counter
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from ascurve_ros.cli.output import markdown_table
from bench_util import bench_main, PAPER, Progress, require_nodes

HERE = Path(__file__).resolve().parent
#: The three nodes, in the table's order.
NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
#: The bare chain's roles (bare_chain.py), in the table's order.
BARE = ('talker', 'relay', 'listener')
CLK_TCK = os.sysconf('SC_CLK_TCK')


class CpuUnavailable(RuntimeError):
    """The CPU benchmark cannot run here (no rclpy, no /proc, or the nodes are missing)."""


def cpu_seconds(pid):
    """
    Return the CPU time a process has used so far (user + system, all threads) [s].

    Parameters
    ----------
    pid : int
        Process id.

    Returns
    -------
    float
        Seconds of CPU.

    """
    with open('/proc/%d/stat' % pid) as f:
        text = f.read()
    # The command name (field 2) may hold spaces; the fields after its ')' are fixed.
    fields = text[text.rindex(')') + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def wakeups(pid):
    """
    Return the voluntary context switches of a process's main thread so far.

    Each time the executor sleeps in rcl_wait and is woken counts one: the wake-ups.

    Parameters
    ----------
    pid : int
        Process id.

    Returns
    -------
    int
        The count.

    """
    with open('/proc/%d/task/%d/status' % (pid, pid)) as f:
        for line in f:
            if line.startswith('voluntary_ctxt_switches:'):
                return int(line.split()[1])
    return 0


def measure(pids, seconds, during=None):
    """
    Return each process's CPU over a window of ``seconds``, in % of one core.

    Parameters
    ----------
    pids : dict
        Name to process id.
    seconds : float
        Length of the window.
    during : callable, optional
        ``during(deadline)`` runs in the window (it must return by the monotonic
        ``deadline``); otherwise the window is waited out.

    Returns
    -------
    dict
        Name to % of one core, ``'wakeups'`` (name to main-thread wake-ups per second) and
        ``'window_s'`` the window measured.

    """
    t0 = time.monotonic()
    woken = {name: wakeups(pid) for name, pid in pids.items()}
    before = {name: cpu_seconds(pid) for name, pid in pids.items()}
    deadline = t0 + seconds
    if during is not None:
        during(deadline)
    left = deadline - time.monotonic()
    if left > 0:
        time.sleep(left)  # the window itself: nothing to wait for
    after = {name: cpu_seconds(pid) for name, pid in pids.items()}
    window = time.monotonic() - t0
    out = {name: 100.0 * (after[name] - before[name]) / window for name in pids}
    out['wakeups'] = {name: (wakeups(pid) - woken[name]) / window for name, pid in pids.items()}
    out['window_s'] = window
    return out


def _check_available():
    if not Path('/proc/self/stat').exists():
        raise CpuUnavailable('/proc is not available')
    require_nodes(NODES, CpuUnavailable)


class _Proc:
    """A bare-chain role as a child process, its output in a log file."""

    def __init__(self, role, domain_id, log_dir):
        from ascurve_ros.launching.processes import node_env
        self.role = role
        self.log_path = Path(log_dir) / ('bare_%s.log' % role)
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen([sys.executable, str(HERE / 'bare_chain.py'), role],
                                     stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, env=node_env(domain_id),
                                     start_new_session=True)
        self.pid = self.proc.pid
        self._reader = None  # NodeProcess.stop joins its line reader; this one has none
        self.returncode = None

    def text(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def stop(self):
        from ascurve_ros.launching.processes import NodeProcess
        NodeProcess.stop(self)  # the same SIGINT / SIGTERM / SIGKILL sequence
        return self.text()


def _wait_log(procs, word, timeout):
    """Wait (bounded) until every process's log holds ``word``; polls the files."""
    deadline = time.monotonic() + timeout
    while True:
        missing = [p.role for p in procs if word not in p.text()]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise RuntimeError('bare chain: %s did not print %r within %.0f s:\n%s'
                               % (', '.join(missing), word, timeout,
                                  '\n'.join(p.text()[-2000:] for p in procs)))
        time.sleep(0.05)  # a child's log file has no notification to wait on


def _handled(text):
    for line in text.splitlines():
        if line.startswith('handled '):
            return int(line.split()[1])
    return None


def run_bare(seconds, log_dir, roles=BARE, warmup_s=2.0):
    """
    Measure the bare chain (or the empty ticker) in a domain of its own.

    Parameters
    ----------
    seconds : float
        Window.
    log_dir : Path
        Where the logs go.
    roles : sequence of str
        Roles to start (``BARE`` or ``('ticker',)``).
    warmup_s : float
        Time after the first message before the window starts (discovery settles).

    Returns
    -------
    dict
        Role to % of one core, ``total``, ``handled`` (messages per role from the first one
        to the stop) and ``run_s`` (the time from the first message to the window's end).

    """
    from ascurve_ros.launching.processes import DomainLease
    lease = DomainLease()
    procs = []
    try:
        for role in roles:
            procs.append(_Proc(role, lease.domain_id, log_dir))
        _wait_log(procs, 'ready', 60.0)
        time.sleep(warmup_s)  # let discovery traffic die down before the window
        t0 = time.monotonic()
        cpu = measure({p.role: p.pid for p in procs}, seconds)
        span = time.monotonic() - t0
    finally:
        texts = {p.role: p.stop() for p in procs}
        lease.release()
    cpu['total'] = sum(cpu[r] for r in roles)
    cpu['handled'] = {r: _handled(texts[r]) for r in roles}
    cpu['run_s'] = span + warmup_s
    return cpu


class Stack:
    """The three nodes as processes, with a probe that sends goals and reads reports."""

    def __init__(self, log_dir, params=None, joints=None):
        from ascurve_ros.launching.probe import Probe
        from ascurve_ros.launching.processes import DomainLease, NodeProcess
        from ascurve_ros.messages import (DIAGNOSTICS, JOINT_GOAL, MOVE_GOAL, MOVE_PLAN,
                                          VIBRATION_REPORT)
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        self.joints = list(joints or [])
        self._joint_state = JointState
        self.lease = DomainLease()
        self.nodes = {}
        self.probe = None
        try:
            for exe in NODES:
                self.nodes[exe] = NodeProcess(exe, self.lease.domain_id,
                                              Path(log_dir) / (exe + '.log'),
                                              params=(params or {}).get(exe))
            self.probe = Probe(self.lease.domain_id, name='cpu_benchmark')
            self.plans = self.probe.subscribe(DiagnosticStatus, MOVE_PLAN)
            self.reports = self.probe.subscribe(DiagnosticStatus, VIBRATION_REPORT)
            self.diagnostics = self.probe.subscribe(DiagnosticArray, DIAGNOSTICS)
            self.goal_pub = (self.probe.publisher(JointState, JOINT_GOAL) if self.joints
                             else self.probe.publisher(Float64, MOVE_GOAL))
            self._float = Float64
            self.probe.wait_for_subscribers(self.goal_pub, timeout=60.0)
            self.probe.wait_for_publishers(self.reports, timeout=60.0)
            self.target = PAPER.distance
            self.goals = 0
        except BaseException:
            self.close()
            raise

    @property
    def pids(self):
        """Node name to process id."""
        return {name: n.pid for name, n in self.nodes.items()}

    def move(self, timeout=20.0):
        """
        Send one goal (alternating 0.27 m and 0) and wait for its report.

        Parameters
        ----------
        timeout : float
            Bound on the wait for the plan and for the report.

        Returns
        -------
        dict
            The report's key/values.

        """
        from ascurve_ros.nodes.runtime import values_of
        plans = len(self.plans.snapshot())
        if self.joints:
            self.goal_pub.publish(self._joint_state(
                name=self.joints, position=[float(self.target) / (2 ** min(i, 1))
                                            for i in range(len(self.joints))]))
        else:
            self.goal_pub.publish(self._float(data=float(self.target)))
        self.plans.wait_for_count(plans + 1, timeout)
        plan = values_of(self.plans.snapshot()[plans])
        if 'reason' in plan:
            raise RuntimeError('goal %r rejected: %s' % (self.target, plan['reason']))
        self.goals += 1
        self.target = 0.0 if self.target else PAPER.distance
        move_id = plan['move_id']
        report = self.reports.wait_for(lambda m: values_of(m).get('move_id') == move_id,
                                       timeout, 'the report of move %s' % move_id)
        return values_of(report)

    def moves_until(self, deadline, results):
        """Send goals back and forth until ``deadline``; the reports go to ``results``."""
        while time.monotonic() < deadline - 2.2:  # a paper move takes 2.1 s
            results.append(self.move())

    def describe(self):
        """Return the nodes' states and log tails."""
        return '\n'.join(n.describe() for n in self.nodes.values())

    def close(self):
        """Stop the probe and the nodes; return their exit codes."""
        if self.probe is not None:
            self.probe.close()
            self.probe = None
        codes = {name: n.stop() for name, n in self.nodes.items()}
        self.lease.release()
        return codes


def _wait_line():
    """Return ``(file, line)`` of the executor's call into rcl_wait (where it sleeps)."""
    import inspect
    from rclpy import executors
    lines, first = inspect.getsourcelines(executors.Executor._wait_for_ready_callbacks)
    for i, text in enumerate(lines):
        if 'wait_set.wait(' in text:
            return 'rclpy/executors.py', first + i
    return None


def _category(frames, wait_line):
    """
    Name what a py-spy stack (outermost first) was doing, from its innermost known frame.

    Parameters
    ----------
    frames : list of str
        ``'function (file:line)'`` entries, outermost first.
    wait_line : tuple or None
        From :func:`_wait_line`.

    Returns
    -------
    str
        One of :data:`CATEGORIES`.

    """
    for frame in reversed(frames):
        func, _, where = frame.partition(' (')
        func = func.rpartition('.')[2]
        path, _, line = where.rstrip(')').rpartition(':')
        if wait_line and path.endswith(wait_line[0]) and line == str(wait_line[1]):
            return 'rcl_wait'
        if path.endswith('rclpy/publisher.py'):
            return 'publish'
        if func in ('_take_subscription', 'take_message'):
            return 'take message'
        if 'core/plant.py' in path:
            return 'plant step'
        if 'ascurve_ros/core/' in path:
            return 'core (sampling, measuring)'
        if 'ascurve_ros/' in path or 'bare_chain.py' in path:
            return 'node callback'
        if 'rclpy/' in path:
            return 'executor (wait set, dispatch)'
    return 'other'


#: What the profile table splits each node's CPU into.
CATEGORIES = ('executor (wait set, dispatch)', 'rcl_wait', 'take message', 'publish',
              'plant step', 'core (sampling, measuring)', 'node callback', 'other')


def profile(pids, seconds, out_dir, rate=200):
    """
    Sample each process with py-spy for ``seconds`` (all at once) and categorise its stacks.

    Parameters
    ----------
    pids : dict
        Name to process id.
    seconds : float
        Duration.
    out_dir : Path
        Where the collapsed stacks go (``<name>.txt``).
    rate : int
        Samples per second.

    Returns
    -------
    dict
        Name to ``{category: fraction of the on-CPU samples}`` and ``'samples'``.

    """
    spy = shutil.which('py-spy') or str(Path(sys.executable).parent / 'py-spy')
    if not Path(spy).exists():
        raise CpuUnavailable('py-spy is not installed (pip install py-spy)')
    procs = {}
    for name, pid in pids.items():
        path = Path(out_dir) / ('%s.txt' % name)
        procs[name] = (path, subprocess.Popen(
            [spy, 'record', '--pid', str(pid), '--duration', str(int(seconds)), '--rate',
             str(rate), '--format', 'raw', '--nonblocking', '--output', str(path)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
    out = {}
    wait_line = _wait_line()
    for name, (path, proc) in procs.items():
        _, err = proc.communicate(timeout=seconds + 60)
        if proc.returncode != 0 or not path.exists():
            raise RuntimeError('py-spy on %s failed: %s' % (name, err.decode()[-500:]))
        counts = Counter()
        for line in path.read_text().splitlines():
            stack, _, n = line.rpartition(' ')
            if stack:
                counts[_category(stack.split(';'), wait_line)] += int(n)
        total = sum(counts.values()) or 1
        out[name] = {c: counts[c] / total for c in CATEGORIES}
        out[name]['samples'] = sum(counts.values())
    return out


def run(seconds=20.0, do_profile=False, quiet=False, log_dir=None, params=None, joints=None):
    """
    Run the CPU benchmark.

    Parameters
    ----------
    seconds : float
        Length of each window.
    do_profile : bool
        Also profile each node with py-spy during moves.
    quiet : bool
        No progress lines.
    log_dir : str, optional
        Where logs and profiles go (default a temporary directory).
    params : dict, optional
        Node name to parameter overrides for the three nodes.
    joints : sequence of str, optional
        Run the nodes with these ``joint_names`` and send ``joint_goal`` diagonals.

    Returns
    -------
    dict
        ``bare``, ``ticker``, ``idle``, ``moving`` (per-process %), ``reports`` (of the
        moving window), ``ratio_idle``, ``ratio_moving`` and, with ``do_profile``, ``profile``.

    Raises
    ------
    CpuUnavailable
        When rclpy, /proc or the nodes are missing.

    """
    _check_available()
    logs = Path(log_dir or tempfile.mkdtemp(prefix='ascurve_cpu_'))
    logs.mkdir(parents=True, exist_ok=True)
    progress = Progress(5 if do_profile else 4, 'cpu', quiet)
    result = {'seconds': seconds, 'logs': str(logs), 'params': params or {},
              'loadavg_start': os.getloadavg()[0]}
    result['bare'] = run_bare(seconds, logs)
    progress.step('bare chain')
    result['ticker'] = run_bare(seconds, logs, roles=('ticker',))
    progress.step('empty timer')
    if joints:
        params = {k: dict(v) for k, v in (params or {}).items()}
        for node in ('profile_server', 'servo_sim'):
            params.setdefault(node, {})['joint_names'] = list(joints)
        result['joints'] = list(joints)
    stack = Stack(logs, params, joints)
    try:
        try:
            stack.move()  # warm-up: first-goal work (imports, planning caches) is not measured
            time.sleep(2.0)  # the monitor reports early; the window starts with the stage still
            result['idle'] = measure(stack.pids, seconds)
            progress.step('nodes idle')
            reports = []
            result['moving'] = measure(stack.pids, seconds,
                                       lambda deadline: stack.moves_until(deadline, reports))
            result['reports'] = reports
            progress.step('nodes moving')
            if do_profile:
                spy_reports = []
                result['profile'] = subprocess_profile(stack, seconds, logs, spy_reports)
                result['profile_reports'] = len(spy_reports)
                progress.step('profile')
        except AssertionError as exc:
            raise RuntimeError('%s\n%s' % (exc, stack.describe())) from None
    finally:
        result['exit_codes'] = stack.close()
    result['loadavg_end'] = os.getloadavg()[0]
    for cond in ('idle', 'moving'):
        result[cond]['total'] = sum(result[cond][n] for n in NODES)
        result['ratio_' + cond] = result[cond]['total'] / result['bare']['total']
    return result


def subprocess_profile(stack, seconds, logs, reports):
    """
    Profile the nodes with py-spy while moves go on (the goals from a thread of this process).

    Parameters
    ----------
    stack : Stack
        The running nodes.
    seconds : float
        Duration.
    logs : Path
        Where the collapsed stacks go.
    reports : list
        Receives the reports of the moves made meanwhile.

    Returns
    -------
    dict
        See :func:`profile`.

    """
    import threading
    deadline = time.monotonic() + seconds + 1.0
    mover = threading.Thread(target=stack.moves_until, args=(deadline, reports), daemon=True)
    mover.start()
    try:
        return profile(stack.pids, seconds, logs)
    finally:
        mover.join(timeout=seconds + 30.0)


def _pct(x):
    return '%.1f' % x


def table(result):
    """
    Format the CPU table: one row per process, idle and moving, and the totals.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Markdown table.

    """
    bare, idle, moving = result['bare'], result['idle'], result['moving']
    rows = [['bare chain: ' + role, _pct(bare[role]), _pct(bare[role]),
             '%.0f' % bare['wakeups'][role], ''] for role in BARE]
    rows.append(['**bare chain total**', _pct(bare['total']), _pct(bare['total']), '',
                 '1.00'])
    rows += [[name, _pct(idle[name]), _pct(moving[name]), '%.0f' % moving['wakeups'][name], '']
             for name in NODES]
    rows.append(['**nodes total**', _pct(idle['total']), _pct(moving['total']), '',
                 '**%.2f** idle, **%.2f** moving'
                 % (result['ratio_idle'], result['ratio_moving'])])
    return markdown_table(['process', 'idle [% of one core]', 'moving [% of one core]',
                           'wake-ups per second (moving)', 'ratio to the bare chain'], rows,
                          pad=False)


def profile_table(result):
    """
    Format the profile: CPU per setpoint sample of each node, split by what it was doing.

    Parameters
    ----------
    result : dict
        Output of :func:`run` with a profile.

    Returns
    -------
    str
        Markdown table (microseconds per 3 ms sample).

    """
    rate = PAPER.rate_hz
    rows = []
    for name in NODES:
        share = result['profile'][name]
        per_sample_us = result['moving'][name] / 100.0 / rate * 1e6
        rows.append([name, '%.0f' % per_sample_us]
                    + ['%.0f' % (per_sample_us * share[c]) for c in CATEGORIES]
                    + [str(share['samples'])])
    return markdown_table(['node', 'CPU per sample [us]'] + ['%s [us]' % c for c in CATEGORIES]
                          + ['py-spy samples'], rows, pad=False)


def describe_profile(result):
    """
    Explain the per-sample cost from the profile, with the figures of this run.

    Parameters
    ----------
    result : dict
        Output of :func:`run` with a profile.

    Returns
    -------
    str
        A paragraph.

    """
    rate = PAPER.rate_hz
    moving, share = result['moving'], result['profile']
    parts = []
    for name in NODES:
        cpu_s = moving[name] / 100.0  # CPU seconds per second
        woken = moving['wakeups'][name]
        loop = sum(share[name][c] for c in ('executor (wait set, dispatch)', 'rcl_wait',
                                            'take message'))
        parts.append('%s wakes %.0f times a second at %.0f us of CPU each, %.0f %% of it in '
                     "the executor's wait-set building, rcl_wait and taking messages"
                     % (name, woken, 1e6 * cpu_s / max(woken, 1.0), 100 * loop))
    servo = moving['servo_sim'] / 100.0 * 1e6 / rate
    monitor = moving['vibration_monitor'] / 100.0 * 1e6 / rate
    return ('py-spy sampled each node at 200 Hz for %g s during moves (nonblocking, outside the '
            "CPU windows; %d moves reported meanwhile); the table splits each node's CPU per "
            '3 ms sample by the innermost frame of each stack. %s. The work itself is small: '
            "the plant step %.0f us and the monitor's own update %.0f us per sample, against "
            'an empty wake-up of %.0f us.'
            % (result['seconds'], result.get('profile_reports', 0), '; '.join(parts),
               servo * share['servo_sim']['plant step'],
               monitor * (share['vibration_monitor']['node callback']
                          + share['vibration_monitor']['core (sampling, measuring)']),
               wakeup_us(result)))


def wakeup_us(result):
    """
    Return the CPU of one wake-up of an empty 333 Hz timer [us].

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    float
        Microseconds of CPU per timer callback.

    """
    return result['ticker']['ticker'] / 100.0 / PAPER.rate_hz * 1e6


def describe(result):
    """
    Describe the measurement and its headline figures in a paragraph.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Text for the document.

    """
    reports = result['reports']
    complete = sum(1 for r in reports if r.get('complete') == 'True')
    joints = result.get('joints')
    moves = ('joint_goal diagonals of joints %s (%s 0.27 m, the others half as far)'
             % (', '.join(joints), joints[0]) if joints else '0.27 m paper moves')
    return ('Each process ran alone in a ROS domain of its own; CPU is user + system time from '
            '/proc over a %g s window, in %% of one core (this machine has %d). The bare chain '
            '(benchmarks/bare_chain.py: 333 Hz timer -> one-point JointTrajectory -> a node '
            'republishing Imu + JointState -> a subscriber) and the nodes were measured one '
            'after the other in the same run. "Moving": %s back and forth, '
            'each goal sent when the previous report came (%d moves, %d reports complete). An '
            'empty 333 Hz timer alone took %.1f %% of a core: %.0f us of CPU per wake-up. '
            'Load average (1 min) %.2f at the start, %.2f at the end.'
            % (result['seconds'], os.cpu_count() or 0, moves, len(reports), complete,
               result['ticker']['ticker'], wakeup_us(result), result['loadavg_start'],
               result['loadavg_end']))


def _overrides(specs):
    """Parse ``NODE:NAME:=VALUE`` overrides into ``{node: {name: value}}``."""
    params = {}
    for spec in specs:
        node, _, rest = spec.partition(':')
        name, _, value = rest.partition(':=')
        params.setdefault(node, {})[name] = json.loads(value) if value[:1] in '0123456789-[tf' \
            else value
    return params


def main(argv=None):
    """Run the benchmark from the command line (exit status 2 when it cannot run here)."""
    def add(ap):
        ap.add_argument('--seconds', type=float, default=20.0, help='length of each window')
        ap.add_argument('--profile', action='store_true', help='also profile the nodes (py-spy)')
        ap.add_argument('--log-dir', default='', help='keep logs and profiles here')
        ap.add_argument('-p', '--param', action='append', default=[],
                        metavar='NODE:NAME:=VALUE', help='a node parameter override')
        ap.add_argument('--joints', default='', help='joint_names, comma-separated (e.g. x,y)')

    def texts(result):
        out = [describe(result), table(result)]
        return out + [profile_table(result)] if 'profile' in result else out
    return bench_main(argv, __doc__.splitlines()[1], add,
                      lambda a: run(seconds=a.seconds, do_profile=a.profile, quiet=a.quiet,
                                    log_dir=a.log_dir or None, params=_overrides(a.param),
                                    joints=[j for j in a.joints.split(',') if j]),
                      texts, CpuUnavailable, 'CPU benchmark')


if __name__ == '__main__':
    sys.exit(main())
