"""
Helpers of the reliability tests: sizes, the three-node stack, a bounded load, /proc readings.

- :func:`size` picks the short (CI) or the full (``-m slow``) size of a load or soak test;
  full sizes can be overridden by environment variables (``ASCURVE_LOAD_S``,
  ``ASCURVE_SOAK_MOVES``).
- :func:`start_stack` starts ``profile_server``, ``servo_sim`` and ``vibration_monitor`` with
  the paper's parameter file and waits until every topic between them and the probe matches.
- :class:`Load` saturates the cores with busy-loop processes that end by themselves.
- :func:`proc_status` reads ``/proc/<pid>/status`` (``VmRSS``, ``Threads``), :func:`open_fds`.
- :func:`figures` prints measured figures on one line (``-rP`` shows them) and, when
  ``$ASCURVE_RELIABILITY_REPORT`` names a file, appends them to it as a JSON line.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

from ascurve_ros.core.stream import flatten_windows
from ascurve_ros.messages import window_of
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'paper_setup.yaml'
NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
RATE_HZ = 333.0

#: (short, full, environment variable overriding the full size) of each sized test.
SIZES = {
    'load_s': (4.0, 30.0, 'ASCURVE_LOAD_S'),
    'soak_moves': (20, 200, 'ASCURVE_SOAK_MOVES'),
}


def size(name, full):
    """
    Return the short or full size of a sized test.

    Parameters
    ----------
    name : str
        Key of :data:`SIZES`.
    full : bool
        True for the slow (full) variant.

    Returns
    -------
    float or int
        The size, of the type of the table entry.

    """
    short, long_, env = SIZES[name]
    if not full:
        return short
    return type(long_)(float(os.environ.get(env, long_)))


def start_stack(launch, probe, params=None, servo_params=None, monitor_params=None):
    """
    Start the three nodes with the paper's setup and wait until all topics match.

    Parameters
    ----------
    launch : callable
        The ``launch`` fixture.
    probe : Probe
        The ``probe`` fixture.
    params, servo_params, monitor_params : dict, optional
        Overrides for profile_server, servo_sim and vibration_monitor.

    Returns
    -------
    nodes : dict
        Executable name to :class:`NodeProcess`.
    recs : dict
        Recorders ``plan``, ``report``, ``setpoint``, ``tip``, ``diag``.
    goal : Publisher
        The ``move_goal`` publisher.

    """
    extra = {'profile_server': params, 'servo_sim': servo_params,
             'vibration_monitor': monitor_params}
    nodes = {n: launch(n, params_file=CONFIG, params=extra[n]) for n in NODES}
    recs = {
        'plan': probe.subscribe(DiagnosticStatus, 'move_plan', history=True),
        'report': probe.subscribe(DiagnosticStatus, 'vibration_report'),
        'setpoint': probe.subscribe(JointTrajectory, 'setpoint', depth=100000),
        'tip': probe.subscribe(Imu, 'tip_accel', depth=100000),
        'diag': probe.subscribe(DiagnosticArray, '/diagnostics'),
    }
    goal = probe.publisher(Float64, 'move_goal', depth=1000)
    wait_matched(probe, goal)
    wait_readers(probe, [recs[k] for k in ('plan', 'report', 'setpoint', 'tip')])
    return nodes, recs, goal


def wait_readers(probe, recorders, timeout=30.0):
    """
    Wait until each of the probe's recorders is matched with a publisher.

    The graph counts of :func:`wait_matched` do not show that the probe's own readers are
    matched: a plan reader matched late on a loaded machine gets the first plan late, and a
    test that times an action from that plan then acts late.

    Parameters
    ----------
    probe : Probe
        The probe.
    recorders : list of Recorder
        From :meth:`Probe.subscribe`.
    timeout : float
        Seconds for each.

    """
    for rec in recorders:
        probe.wait_for_publishers(rec, timeout=timeout)


def wait_matched(probe, goal, timeout=30.0):
    """
    Wait until the stack's topics are matched (server, servo, monitor and probe).

    Parameters
    ----------
    probe : Probe
        The probe.
    goal : Publisher
        The probe's ``move_goal`` publisher.
    timeout : float
        Seconds.

    """
    g = probe.node
    probe.wait_for_subscribers(goal, timeout=timeout)
    probe.wait_until(lambda: g.count_subscribers('tip_accel') >= 1
                     and g.count_subscribers('tip_accel_batch') >= 1
                     and g.count_subscribers('move_plan') >= 2
                     and g.count_subscribers('setpoint') >= 2
                     and g.count_publishers('vibration_report') >= 1
                     and g.count_publishers('tip_accel') >= 1, timeout,
                     lambda: 'the stack to match its topics (tip subs %d, batch subs %d, plan '
                     'subs %d, setpoint subs %d, report pubs %d)'
                     % (g.count_subscribers('tip_accel'), g.count_subscribers('tip_accel_batch'),
                        g.count_subscribers('move_plan'), g.count_subscribers('setpoint'),
                        g.count_publishers('vibration_report')))


def by_id(recorder, move_id, timeout):
    """
    Wait for the message of ``recorder`` whose ``move_id`` is ``move_id``.

    Parameters
    ----------
    recorder : Recorder
        ``plan`` or ``report`` recorder.
    move_id : int
        The move.
    timeout : float
        Seconds.

    Returns
    -------
    DiagnosticStatus
        The first such message.

    """
    return recorder.wait_for(lambda m: values_of(m).get('move_id') == str(move_id), timeout,
                             'move_id %s on %s' % (move_id, recorder.topic))


def samples_of(setpoints):
    """
    Return the samples a recorded setpoint stream carries, each once, copies checked equal.

    Parameters
    ----------
    setpoints : list of JointTrajectory
        Recorded messages (windows or single points) in arrival order.

    Returns
    -------
    dict
        As ``core.stream.flatten_windows`` (``stamp_ns``, ``p``, ``v``, ``a``, ``copies``,
        ``first_message``); it raises when two copies of a sample differ.

    """
    return flatten_windows([window_of(m, 'stage')[0] for m in setpoints])


def sample_stamps(setpoints):
    """Return the stamps of every sample carried by ``setpoints``, each once, sorted [ns]."""
    return samples_of(setpoints)['stamp_ns']


def move_samples(plan, setpoints):
    """
    Return the grid indices (from the move's start) of the samples inside a move, in order.

    Parameters
    ----------
    plan : dict
        Key/values of an OK ``move_plan``.
    setpoints : list of JointTrajectory
        Recorded setpoints in arrival order.

    Returns
    -------
    numpy.ndarray of int
        ``k`` of every sample stamped within the move, in stamp order (each once).

    """
    start = int(plan['start_stamp_ns'])
    last = int(plan['last_sample_stamp_ns'])
    stamps = sample_stamps(setpoints)
    inside = (stamps >= start) & (stamps <= last)
    return np.rint((stamps[inside] - start) * RATE_HZ / 1e9).astype(int)


class Load:
    """
    Busy-loop processes (one per core by default) that end by themselves after ``seconds``.

    They run under ``SCHED_OTHER`` even when started from a process under ``SCHED_FIFO``.

    Parameters
    ----------
    seconds : float
        Lifetime of each process [s]; they are also killed when the context exits.
    processes : int, optional
        Number of processes (default: the number of cores).

    """

    _BUSY = ('import time\nend = time.monotonic() + %r\n'
             'while time.monotonic() < end:\n    pass\n')

    def __init__(self, seconds, processes=None):
        self.seconds = float(seconds)
        self.n = processes or os.cpu_count() or 2
        self.procs = []

    def __enter__(self):
        code = self._BUSY % self.seconds
        # Always at normal priority, even when this process runs under SCHED_FIFO.
        prefix = ['chrt', '-o', '0'] if shutil.which('chrt') else []
        self.procs = [subprocess.Popen(prefix + [sys.executable, '-c', code])
                      for _ in range(self.n)]
        self.started = time.monotonic()
        return self

    def running(self):
        """Return True while every load process is still running."""
        return all(p.poll() is None for p in self.procs)

    def cpu_seconds(self):
        """Return the CPU time the load processes have used so far [s]."""
        tick = os.sysconf('SC_CLK_TCK')
        total = 0.0
        for p in self.procs:
            try:
                fields = Path('/proc/%d/stat' % p.pid).read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            total += (int(fields[11]) + int(fields[12])) / tick
        return total

    def __exit__(self, *exc):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)


def proc_status(pid):
    """
    Return ``/proc/<pid>/status`` as a dict of strings.

    Parameters
    ----------
    pid : int
        Process id.

    Returns
    -------
    dict
        Field name to its text (``VmRSS`` is e.g. ``'61234 kB'``).

    """
    out = {}
    for line in Path('/proc/%d/status' % pid).read_text().splitlines():
        key, _, value = line.partition(':')
        out[key] = value.strip()
    return out


def rss_kb(pid):
    """Return the resident set size of a process [kB]."""
    return int(proc_status(pid)['VmRSS'].split()[0])


def open_fds(pid):
    """Return the number of open file descriptors of a process."""
    return len(os.listdir('/proc/%d/fd' % pid))


def sched_policy(pid):
    """Return the scheduling policy number of a process (0 OTHER, 1 FIFO, 2 RR)."""
    fields = Path('/proc/%d/stat' % pid).read_text().rsplit(')', 1)[1].split()
    return int(fields[38])


def percentiles_ms(values_s):
    """
    Return p50, p99 and max of a series of durations in milliseconds.

    Parameters
    ----------
    values_s : array_like
        Durations [s].

    Returns
    -------
    dict
        ``p50_ms``, ``p99_ms``, ``max_ms`` rounded to 0.001 ms.

    """
    x = np.asarray(values_s, dtype=float) * 1e3
    return {'p50_ms': round(float(np.percentile(x, 50)), 3),
            'p99_ms': round(float(np.percentile(x, 99)), 3),
            'max_ms': round(float(np.max(x)), 3)}


def figures(test, **values):
    """
    Print measured figures on one line and append them to ``$ASCURVE_RELIABILITY_REPORT``.

    Parameters
    ----------
    test : str
        Name of the measurement.
    **values
        The figures (JSON-serialisable).

    """
    record = dict(test=test, loadavg=[round(x, 2) for x in os.getloadavg()], **values)
    line = json.dumps(record, sort_keys=True)
    print('reliability: ' + line)
    path = os.environ.get('ASCURVE_RELIABILITY_REPORT')
    if path:
        with open(path, 'a') as f:
            f.write(line + '\n')


def endpoint_gids(probe, topics):
    """
    Return the GIDs of the subscriptions on ``topics`` the probe's graph knows now.

    Parameters
    ----------
    probe : Probe
        The probe.
    topics : iterable of str
        Topic names (relative names resolve as the probe's).

    Returns
    -------
    dict
        Topic to a set of GIDs (bytes).

    """
    g = probe.node
    return {t: {bytes(i.endpoint_gid) for i in g.get_subscriptions_info_by_topic(
        g.resolve_topic_name(t))} for t in topics}


def wait_new_subscriptions(probe, before, timeout=30.0):
    """
    Wait until every topic of ``before`` has a subscription that was not there before.

    A killed node's endpoints stay in the graph until its lease expires (20 s), so a restarted
    node is recognised by endpoints the graph did not have before the kill.

    Parameters
    ----------
    probe : Probe
        The probe.
    before : dict
        From :func:`endpoint_gids`, taken before the kill.
    timeout : float
        Seconds.

    """
    def new():
        now = endpoint_gids(probe, before)
        return all(now[t] - before[t] for t in before)
    probe.wait_until(new, timeout, lambda: 'new subscriptions on %s' % ', '.join(before))


def monitor_values(arrays):
    """Return the values of every vibration_monitor status in ``/diagnostics`` arrays, in order."""
    return [values_of(s) for arr in arrays for s in arr.status
            if s.name.endswith('/vibration_monitor')]


def wait_monitor_hears_tips(probe, recs, timeout=20.0):
    """
    Wait until the monitor's count of received tip samples grows between two /diagnostics.

    A subscription shows in the graph well before the publisher's writer matches it (more
    than 2 s seen under load), so a goal sent once the graph is complete can start before the
    monitor receives any tip sample.  The count of received samples, not of buffered ones:
    a short history (``buffer_s``) is full, and stays at its size, once it has heard a while.
    """
    n = len(recs['diag'].messages)

    def growing():
        counts = [int(v['samples_received']) for v in monitor_values(recs['diag'].snapshot()[n:])]
        return len(counts) >= 2 and counts[-1] > counts[0]
    probe.wait_until(growing, timeout, 'the monitor to receive tip samples')
