"""
Streaming benchmark: the 333 Hz setpoint loop through DDS with the real nodes as processes.

``profile_server`` and ``servo_sim`` run as child processes in a ROS domain of their own (a
``DomainLease``, so a concurrent test run never shares it); this process subscribes to
``setpoint`` and ``tip_accel`` and sends move goals back and forth (0.27 m and back) for the
whole measurement, once idle and once with both cores loaded by two bounded busy-loop
processes of its own.  For every sample a ``setpoint`` message carries (a window of upcoming
samples in the default mode, or one) it keeps the sample's stamp (its place on the sample
grid) and the message's source (publish) and reception timestamps.  Reported:

- samples expected (grid samples between the first and last received), received (distinct),
  missing, and how many messages carried each (copies, median);
- publish period: time between consecutive messages (the timer's ticks);
- arrival delay: a message's reception minus its stamp, and a sample's first reception minus
  its own time (negative when it arrived ahead of its time), p50/p99/max;
- ``tip_accel`` messages from the simulated servo for the recorded samples (it answers every
  setpoint with the tip acceleration stamped with the setpoint's time), and how many
  recorded samples got no answer.

Run::

    .venv/bin/python benchmarks/streaming.py [--seconds 20] [--json]
"""

import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time

from ascurve_ros.cli.output import markdown_table
from bench_util import bench_main, PAPER, percentiles, Progress, require_nodes
import numpy as np

#: Executables the benchmark starts.
NODES = ('profile_server', 'servo_sim')

# A busy loop that ends by itself after the given number of seconds.
_BUSY = 'import time\nend = time.monotonic() + %r\nwhile time.monotonic() < end:\n    pass\n'


class StreamingUnavailable(RuntimeError):
    """The streaming benchmark cannot run here (no rclpy, or the nodes are missing)."""


def _check_available():
    """
    Raise :class:`StreamingUnavailable` unless rclpy and the node executables are there.

    Returns
    -------
    None
        Nothing; raises when something is missing.

    """
    require_nodes(NODES, StreamingUnavailable)
    for exe in NODES:
        module = Path(__file__).resolve().parents[1] / 'ascurve_ros' / 'nodes' / (exe + '.py')
        if not module.exists():
            raise StreamingUnavailable('node module %s does not exist yet' % module.name)


class Load:
    """
    Two (or ``n``) busy-loop processes, each ending by itself after ``seconds``.

    Parameters
    ----------
    n : int
        Number of processes (default: the number of cores).
    seconds : float
        Upper bound of their life.

    """

    def __init__(self, n=None, seconds=30.0):
        self.n = (os.cpu_count() or 2) if n is None else int(n)
        self.seconds = float(seconds)
        self.procs = []

    def __enter__(self):
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, '-c', _BUSY % self.seconds],
                                               stdin=subprocess.DEVNULL))
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5.0)


class _Stream:
    """Setpoint and tip_accel arrivals, recorded with their middleware timestamps."""

    def __init__(self, probe):
        from ascurve_ros.messages import SETPOINT, TIP_ACCEL, to_ns
        from ascurve_ros.nodes.runtime import reliable_qos
        from sensor_msgs.msg import Imu
        from trajectory_msgs.msg import JointTrajectory
        self._to_ns = to_ns
        self.lock = threading.Lock()
        self.probe = probe
        self.rows = []
        self.msg_rows = []
        self.messages = 0
        self.tip_stamps = []
        self.tip_total = 0
        self.tip_last = 0
        self.last_stamp = 0
        self.pending_end = 0
        self.next_target = None
        self.recording = False
        probe.node.create_subscription(JointTrajectory, SETPOINT, self._on_setpoint,
                                       reliable_qos(10000))
        probe.node.create_subscription(Imu, TIP_ACCEL, self._on_tip, reliable_qos(10000))

    def _on_setpoint(self, msg, info):
        stamp = self._to_ns(msg.header.stamp)
        # Every sample the message carries (a window of upcoming ones, or one), with the
        # message's middleware timestamps; a sample sent again in a later window is a copy.
        stamps = [stamp + int(p.time_from_start.sec) * 1_000_000_000
                  + int(p.time_from_start.nanosec) for p in msg.points]
        with self.probe.cond:
            self.last_stamp = max(self.last_stamp, stamp)
            self.messages += 1
            if self.recording:
                src, rcv = int(info['source_timestamp']), int(info['received_timestamp'])
                self.msg_rows.append((stamp, src, rcv))
                for s in stamps:
                    self.rows.append((s, src, rcv))
            self.probe.cond.notify_all()

    def _on_tip(self, msg):
        stamp = self._to_ns(msg.header.stamp)
        with self.probe.cond:
            self.tip_total += 1
            self.tip_last = max(self.tip_last, stamp)
            # Kept whether recording or not: the servo's answer to the last recorded
            # setpoints may arrive after the recording stops.
            self.tip_stamps.append(stamp)
            self.probe.cond.notify_all()

    def start(self):
        with self.probe.cond:
            self.rows = []
            self.msg_rows = []
            self.tip_stamps = []
            self.recording = True

    def stop(self):
        """
        Stop recording and wait (bounded) for the servo's answers to the recorded samples.

        Returns
        -------
        tuple of numpy.ndarray
            ``rows`` (n, 3) per sample carried, ``msg_rows`` (m, 3) per message, and the
            ``tip_accel`` stamps in the recorded setpoint range.

        """
        with self.probe.cond:
            self.recording = False
            rows = np.array(self.rows, dtype=np.int64).reshape(-1, 3)
            msg_rows = np.array(self.msg_rows, dtype=np.int64).reshape(-1, 3)
        if rows.shape[0]:
            first, last = int(rows[:, 0].min()), int(rows[:, 0].max())
            try:
                self.probe.wait_until(lambda: self.tip_last >= last, timeout=5.0,
                                      what='tip_accel for the last recorded setpoint')
            except AssertionError:
                pass  # counted as missing below
            with self.probe.cond:
                tips = np.array(self.tip_stamps, dtype=np.int64)
            tips = tips[(tips >= first) & (tips <= last)]
        else:
            tips = np.zeros(0, dtype=np.int64)
        return rows, msg_rows, tips


def _measure(probe, stream, goal_pub, plans, seconds, setup, progress):
    """
    Record the stream for ``seconds`` while sending goals back and forth.

    Each goal is sent once the previous move's last sample has arrived (the server refuses
    goals during a move); a move still running when the measurement ends is waited for
    before the next one starts, outside the recording.

    Parameters
    ----------
    probe : Probe
        The probe (waits).
    stream : _Stream
        The recorder.
    goal_pub : Publisher
        ``move_goal`` publisher.
    plans : Recorder
        ``move_plan`` recorder.
    seconds : float
        Length of the measurement.
    setup : PaperSetup
        Move distance.
    progress : Progress
        Progress reporting (one step per goal).

    Returns
    -------
    tuple
        ``(rows, msg_rows, tips, goals, rate_hz)``.

    """
    from ascurve_ros.messages import MovePlan
    from ascurve_ros.nodes.runtime import values_of
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import Float64

    def wait_sample(stamp, timeout, what):
        probe.wait_until(lambda: stream.last_stamp >= stamp, timeout=timeout, what=what)

    wait_sample(stream.pending_end, 15.0, 'the end of the previous move')
    stream.start()
    end = time.monotonic() + seconds
    goals = 0
    rate_hz = None
    while goals == 0 or time.monotonic() < end:
        before = len(plans.snapshot())
        goal_pub.publish(Float64(data=float(stream.next_target)))
        plans.wait_for_count(before + 1, timeout=10.0)
        msg = plans.snapshot()[before]
        if msg.level != DiagnosticStatus.OK:
            raise RuntimeError('goal %r rejected: %s' % (stream.next_target, msg.message))
        plan = MovePlan.from_values(values_of(msg))
        goals += 1
        progress.step('goal %d' % goals)
        rate_hz = plan.rate_hz
        stream.pending_end = plan.last_sample_stamp_ns
        stream.next_target = 0.0 if stream.next_target else setup.distance
        left = end - time.monotonic()
        if left <= 0:
            break
        try:
            wait_sample(stream.pending_end, min(left, 15.0),
                        'the last sample of move %s' % plan.move_id)
        except AssertionError:
            if time.monotonic() < end - 0.05:
                raise
    rows, msg_rows, tip = stream.stop()
    return rows, msg_rows, tip, goals, rate_hz


def summarise(rows, tip, goals, rate_hz, msg_rows=None):
    """
    Turn recorded arrivals into the table's figures.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, 3)
        ``(sample stamp, source timestamp, reception timestamp)`` [ns], one row per sample
        carried by a message (a sample in several overlapping windows has several rows).
    tip : numpy.ndarray
        Stamps of the ``tip_accel`` messages received for the recorded samples.
    goals : int
        Goals sent.
    rate_hz : float
        Rate of the sample grid [Hz] (the server's ``rate_hz``).
    msg_rows : numpy.ndarray, shape (m, 3), optional
        The same per message (its stamp: its first sample); default ``rows``.

    Returns
    -------
    dict
        ``expected, received`` (distinct samples), ``missing``, ``copies`` (rows per distinct
        sample, median), ``messages``, ``period_ms`` (between messages), ``delay_ms``
        (reception of a message minus its stamp) and ``first_copy_ms`` (reception of a
        sample's first copy minus the sample's time: negative when it arrived ahead),
        percentile dicts; ``tip_received`` (distinct samples the servo answered),
        ``tip_missing``, ``goals``.

    """
    if rows.shape[0] < 2:
        raise RuntimeError('too few setpoints received (%d) to measure' % rows.shape[0])
    msg_rows = rows if msg_rows is None else msg_rows
    index = np.round((rows[:, 0] - rows[0, 0]) * rate_hz / 1e9).astype(np.int64)
    unique, first, copies = np.unique(index, return_index=True, return_counts=True)
    expected = int(index.max() - index.min() + 1)
    order = np.argsort(msg_rows[:, 1], kind='stable')
    period = np.diff(msg_rows[order, 1]) / 1e6
    delay = (msg_rows[:, 2] - msg_rows[:, 0]) / 1e6
    ahead = (rows[first, 2] - rows[first, 0]) / 1e6
    return {'expected': expected, 'received': int(unique.size),
            'missing': int(expected - unique.size),
            'copies': float(np.median(copies)), 'messages': int(msg_rows.shape[0]),
            'period_ms': percentiles(period), 'delay_ms': percentiles(delay),
            'first_copy_ms': percentiles(ahead),
            'tip_received': int(np.unique(tip).size),
            'tip_missing': int(unique.size - np.intersect1d(tip, rows[:, 0]).size),
            'goals': int(goals),
            'span_s': float((rows[:, 0].max() - rows[:, 0].min()) / 1e9)}


def run(seconds=20.0, setup=PAPER, quiet=False, log_dir=None, conditions=('idle', 'loaded')):
    """
    Run the streaming benchmark.

    Parameters
    ----------
    seconds : float
        Length of each measurement.
    setup : PaperSetup
        Plant and move.
    quiet : bool
        No progress lines.
    log_dir : str, optional
        Where the node logs go (default a temporary directory).
    conditions : sequence of str
        ``'idle'`` and/or ``'loaded'``.

    Returns
    -------
    dict
        ``seconds``, ``domain_id``, ``load_processes`` and ``rows`` (one per condition, see
        :func:`summarise`).

    Raises
    ------
    StreamingUnavailable
        When rclpy or the nodes are missing.

    """
    _check_available()
    from ascurve_ros.launching.probe import Probe
    from ascurve_ros.launching.processes import DomainLease, NodeProcess
    from ascurve_ros.messages import MOVE_GOAL, MOVE_PLAN
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import Float64

    if setup.distance <= 0:
        raise ValueError('the streaming benchmark needs a positive distance')
    logs = Path(log_dir or tempfile.mkdtemp(prefix='ascurve_streaming_'))
    lease = DomainLease()
    nodes = []
    result = {'seconds': seconds, 'domain_id': lease.domain_id, 'rows': [],
              'load_processes': os.cpu_count() or 2, 'logs': str(logs)}
    progress = Progress(len(conditions) * max(math.ceil(seconds / 2.15), 1), 'streaming', quiet)
    try:
        for exe in NODES:
            nodes.append(NodeProcess(exe, lease.domain_id, logs / (exe + '.log')))
        with Probe(lease.domain_id, name='streaming_benchmark') as probe:
            stream = _Stream(probe)
            stream.next_target = setup.distance
            plans = probe.subscribe(DiagnosticStatus, MOVE_PLAN)
            goal_pub = probe.publisher(Float64, MOVE_GOAL)
            try:
                probe.wait_for_subscribers(goal_pub, timeout=30.0)
                probe.wait_until(lambda: stream.last_stamp > 0 and stream.tip_total > 0,
                                 timeout=30.0, what='the first setpoint and tip_accel')
                # One unrecorded move first: the nodes' start-up and first-goal work (imports,
                # discovery) are not part of the steady state measured.
                _measure(probe, stream, goal_pub, plans, 0.0, setup, Progress(1, '', True))
            except AssertionError as exc:
                raise RuntimeError('%s\n%s' % (exc, '\n'.join(n.describe() for n in nodes)))
            for cond in conditions:
                if cond == 'loaded':
                    with Load(result['load_processes'], seconds + 10.0):
                        rows, msgs, tip, goals, rate = _measure(probe, stream, goal_pub, plans,
                                                                seconds, setup, progress)
                else:
                    rows, msgs, tip, goals, rate = _measure(probe, stream, goal_pub, plans,
                                                            seconds, setup, progress)
                row = summarise(rows, tip, goals, rate, msgs)
                row['condition'] = cond
                # The machine may be shared: the load average shows what else was running.
                row['loadavg_1min'] = os.getloadavg()[0]
                result['rows'].append(row)
    finally:
        for n in nodes:
            n.stop()
        lease.release()
    return result


def describe(result):
    """
    Describe the streaming measurement in a sentence.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Text for the document.

    """
    return ('profile_server and servo_sim ran as processes in ROS domain %d; this process '
            'subscribed to setpoint and tip_accel and, after one unrecorded warm-up move, sent '
            '0.27 m moves back and forth for %g s per condition, the server in its default '
            'window mode (each message the samples from the one due to 0.1 s ahead, every '
            '30 ms). "Loaded" adds %d busy-loop Python processes (one per core). Samples: '
            'distinct grid samples carried; copies: how many messages carried each (median). '
            'Publish period: time between consecutive setpoint messages (source timestamps); '
            "arrival delay: a message's reception minus its stamp (its first sample's time); "
            "first copy: a sample's first reception minus its own time (negative: it was there "
            'ahead of its time). "Idle" means no load of our own: the 1-minute load average at '
            'the end of each measurement shows what else the machine was running.'
            % (result['domain_id'], result['seconds'], result['load_processes']))


def table(result):
    """
    Format the streaming table.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Markdown table.

    """
    def three(d):
        return '%.3f / %.3f / %.3f' % (d['p50'], d['p99'], d['max'])

    rows = [[r['condition'], str(r['goals']), str(r['expected']), str(r['received']),
             str(r['missing']), '%g' % r['copies'], str(r['messages']), three(r['period_ms']),
             three(r['delay_ms']), three(r['first_copy_ms']),
             '%d (%d missing)' % (r['tip_received'], r['tip_missing']),
             '%.2f' % r['loadavg_1min']]
            for r in result['rows']]
    return markdown_table(['condition', 'goals', 'samples expected', 'received', 'missing',
                           'copies', 'messages', 'publish period p50 / p99 / max [ms]',
                           'arrival delay p50 / p99 / max [ms]',
                           'first copy p50 / p99 / max [ms]', 'tip_accel answers',
                           'load avg (1 min) at end'], rows, pad=False)


def main(argv=None):
    """Run the benchmark from the command line (exit status 2 without the nodes)."""
    def add(ap):
        ap.add_argument('--seconds', type=float, default=20.0, help='length of each measurement')
    return bench_main(argv, __doc__.splitlines()[1], add,
                      lambda a: run(seconds=a.seconds, quiet=a.quiet),
                      lambda r: [describe(r), table(r)], StreamingUnavailable,
                      'streaming benchmark')


if __name__ == '__main__':
    sys.exit(main())
