"""
``ascurve demo``: the paper's experiment (Section VI) with the three nodes as ROS 2 processes.

The demo takes a ROS domain of its own, starts ``profile_server``, ``servo_sim`` and
``vibration_monitor`` with ``config/paper_setup.yaml``, and runs the paper's cases S-curve
(0.5, 1), crater (0.5, 1.26) and chasm (0.75, 1.26), each with the beam's true natural frequency
at 15.87 Hz (the model) and at 14.28 Hz (the 10 % modelling error), switching the server's
profile and the servo's frequency through their parameter services.  Each case is one 0.27 m
move (alternately out and back).  It prints the monitor's settling times beside the core's exact
prediction (``core.beam.settling``) and the paper's reported percentages, writes
``demo.json``, ``demo_table.txt`` and a Fig. 13-like ``demo_traces.png`` into ``--out``, and
exits 0; on any failure it names it, shows the end of the node logs and exits 1.
"""

import json
import math
from pathlib import Path
import sys
import time

from ascurve_ros.core.beam import Beam, settling, tip_response
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stream import flatten_windows
from ascurve_ros.launching.processes import DomainLease, node_env, NodeProcess, start_recorder
from ascurve_ros.messages import (DIAGNOSTICS, MOVE_GOAL, MOVE_PLAN, MovePlan, SETPOINT,
                                  TIP_ACCEL, TIP_ACCEL_BATCH, tip_batch_of, VIBRATION_REPORT,
                                  VibrationReport, window_of)
import numpy as np

NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
DISTANCE = 0.27
TRUE_FN = (15.87, 14.28)
DAMPING = 0.015
TOLERANCE = 0.1
#: (key, label, profile_server parameters) of the paper's cases.
CASES = (
    ('scurve', 'S-curve (0.5, 1)', {'profile': 'scurve', 'beta': 0.5}),
    ('crater', 'crater (0.5, 1.26)', {'profile': 'ascurve', 'tuning': 'crater'}),
    ('chasm', 'chasm (0.75, 1.26)', {'profile': 'ascurve', 'tuning': 'chasm',
                                     'chasm_beta': 0.75}),
)
#: ``--cases`` by default: all of them.
DEFAULT_CASES = ','.join(c[0] for c in CASES)
#: The paper's reported changes of settling time [%] (Section VI, measured on hardware).
PAPER = {
    'crater_vs_scurve': -28.7,
    'crater_fn_error': 22.01,
    'chasm_fn_error': 43.44,
}
STARTUP_TIMEOUT_S = 30.0
MOVE_TIMEOUT_S = 20.0
#: Times a case whose move came back incomplete is run again (a busy machine can delay or
#: drop tip samples; the physics does not change, so a repeat measures the same case).
MOVE_RETRIES = 2


class DemoError(RuntimeError):
    """The demo could not complete (the message says what failed)."""


def add_arguments(parser):
    """Declare the options of ``ascurve demo``."""
    parser.add_argument('--out', default='out/demo', metavar='DIR',
                        help='directory for demo.json, demo_table.txt, demo_traces.png and '
                             'the node logs (default: %(default)s)')
    parser.add_argument('--bag', default=None, metavar='DIR',
                        help='also record the topics to a rosbag2 bag in DIR')
    parser.add_argument('--cases', default=DEFAULT_CASES, metavar='LIST',
                        help='comma-separated subset of %s (default: all)'
                             % ', '.join(c[0] for c in CASES))
    parser.add_argument('--no-beyond', dest='beyond', action='store_false',
                        help='skip the runs beyond the paper (robust tuning, frequency '
                             'adaptation)')
    parser.add_argument('--json', action='store_true',
                        help='print the results as one JSON document instead of the table')
    parser.add_argument('--setup', default='paper', choices=('paper', 'xy_stage'),
                        help="paper: the paper's experiment (default); xy_stage: the XY "
                             'diagonal of config/xy_stage.yaml through the nodes, per-axis '
                             'settling table and xy_traces.png')


def find_config(name='paper_setup.yaml'):
    """
    Locate a parameter file of the package (source tree, then install share directories).

    The share directories: the one of the install this copy of the package belongs to (a
    colcon workspace's ``<prefix>/lib/pythonX.Y/site-packages/ascurve_ros`` has its files in
    ``<prefix>/share/ascurve_ros``), ``sys.prefix/share`` (a pip install), then the package's
    in the ament index.

    Parameters
    ----------
    name : str
        File name under ``config/``.

    Returns
    -------
    pathlib.Path or None
        The file, or None when not found.

    """
    package = Path(__file__).resolve().parents[1]
    share = Path('share') / 'ascurve_ros' / 'config' / name
    candidates = [package.parent / 'config' / name]
    lib = next((p for p in package.parents if p.name == 'lib'), None)
    if lib is not None:
        candidates.append(lib.parent / share)
    candidates.append(Path(sys.prefix) / share)
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('ascurve_ros')) / 'config' / name)
    except (ImportError, LookupError, OSError, ValueError):
        pass
    for c in candidates:
        if c.is_file():
            return c
    return None


class _Progress:
    def __init__(self, quiet):
        self.quiet = quiet
        self.t0 = time.monotonic()

    def __call__(self, text):
        stream = sys.stderr if self.quiet else sys.stdout
        print('[%5.1f s] %s' % (time.monotonic() - self.t0, text), file=stream, flush=True)


def _start_bag(path, domain_id, logs):
    return start_recorder(path, env=node_env(domain_id), log_path=logs / 'bag_recorder.log')


def _percent(new, old):
    return 100.0 * (new - old) / old if old else math.nan


def monitor_hears_tips(diagnostics):
    """
    Return True once a vibration_monitor status in ``diagnostics`` counts received tip samples.

    The graph shows the monitor's subscription before the servo's writer has matched it, so
    a goal sent once the graph is complete could start before the monitor hears the tip.
    """
    from ascurve_ros.nodes.runtime import values_of
    for arr in diagnostics:
        for s in arr.status:
            if (s.name.endswith('/vibration_monitor')
                    and int(values_of(s).get('samples_received', 0)) > 0):
                return True
    return False


class _Session:
    """The running nodes, the probe and what was recorded."""

    def __init__(self, domain_id, logs, progress):
        from ascurve_ros.launching.probe import Probe
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from std_msgs.msg import Float64
        from trajectory_msgs.msg import JointTrajectory
        self.Float64 = Float64
        self.OK = DiagnosticStatus.OK
        self.progress = progress
        cfg = find_config()
        self.nodes = []
        for exe in NODES:
            self.nodes.append(NodeProcess(exe, domain_id, logs / ('%s.log' % exe),
                                          params_file=cfg))
        self.probe = Probe(domain_id, 'ascurve_demo')
        p = self.probe
        # History: a plan sent before the server matched the probe still arrives (see Probe).
        self.plans = p.subscribe(DiagnosticStatus, MOVE_PLAN, history=True)
        self.reports = p.subscribe(DiagnosticStatus, VIBRATION_REPORT, history=True)
        self.setpoints = p.subscribe(JointTrajectory, SETPOINT)
        self.tips = p.subscribe(JointTrajectory, TIP_ACCEL_BATCH)
        self.diagnostics = p.subscribe(DiagnosticArray, DIAGNOSTICS)
        self.goal = p.publisher(Float64, MOVE_GOAL)

    def monitor_hears_tips(self):
        """Return True once the monitor's /diagnostics count tip samples it received."""
        return monitor_hears_tips(self.diagnostics.messages)

    def wait_ready(self, recorder=None):
        p, g = self.probe, self.probe.node
        self.check_alive()
        p.wait_until(lambda: (self.goal.get_subscription_count() >= 1
                              and g.count_subscribers(TIP_ACCEL_BATCH) >= 2
                              and g.count_subscribers(MOVE_PLAN) >= 2
                              and g.count_publishers(VIBRATION_REPORT) >= 1
                              and len(self.tips.messages) >= 10
                              # The monitor's reader may match the servo after the graph
                              # shows it: wait until it says it receives tip samples.
                              and self.monitor_hears_tips()) or not self.alive(),
                     STARTUP_TIMEOUT_S, 'the three nodes to connect')
        self.check_alive()
        if recorder is not None:
            topics = ['/' + t for t in (MOVE_PLAN, SETPOINT, TIP_ACCEL, VIBRATION_REPORT)]
            if hasattr(recorder, 'wait_subscribed') and not recorder.wait_subscribed(
                    topics, timeout=STARTUP_TIMEOUT_S):
                raise DemoError('the bag recorder did not subscribe to %s' % ', '.join(topics))
            # One more subscriber on each topic than without the recorder, seen in the graph.
            want = {MOVE_PLAN: 3, SETPOINT: 3, TIP_ACCEL: 1, VIBRATION_REPORT: 2}
            p.wait_until(lambda: all(g.count_subscribers(t) >= n for t, n in want.items()),
                         STARTUP_TIMEOUT_S, 'the bag recorder to appear on the topics')

    def alive(self):
        return all(n.running() for n in self.nodes)

    def check_alive(self):
        for n in self.nodes:
            if not n.running():
                raise DemoError('%s exited with code %s' % (n.exe, n.proc.returncode))

    def set_params(self, node, values):
        for r, (k, v) in zip(self.probe.set_parameters(node, values), values.items()):
            if not r.successful:
                raise DemoError('%s refused %s=%r: %s' % (node, k, v, r.reason))

    def move(self, target):
        """Send one goal; return its plan and the report message of its move."""
        from ascurve_ros.nodes.runtime import values_of
        before = len(self.plans.messages)
        self.goal.publish(self.Float64(data=target))
        msg = self.plans.wait_for_count(before + 1, 5.0)[before]
        if msg.level != self.OK:
            raise DemoError('goal %g m rejected: %s' % (target, msg.message))
        plan = MovePlan.from_values(values_of(msg))

        def mine(m):
            return values_of(m).get('move_id') == str(plan.move_id)

        report = self.reports.wait_for(
            lambda m: mine(m) or not self.alive(), MOVE_TIMEOUT_S,
            'the vibration report of move %s' % plan.move_id)
        self.check_alive()
        return plan, report

    def traces(self, start, until_ns):
        """Return the recorded base and tip accelerations from ``start`` to ``until_ns``."""
        windows = [window_of(m, 'stage')[0] for m in self.setpoints.snapshot()]
        flat = flatten_windows([w for w in windows if w is not None])
        sp = list(zip(flat['stamp_ns'], flat['a']))
        tip = [s for m in self.tips.snapshot() for s in tip_batch_of(m)]
        out = []
        for series in (sp, tip):
            a = np.array(series, dtype=float).reshape(-1, 2)
            keep = (a[:, 0] >= start) & (a[:, 0] <= until_ns)
            out.append(((a[keep, 0] - start) * 1e-9, a[keep, 1]))
        return out

    def close(self):
        codes = {}
        if getattr(self, 'probe', None) is not None:
            self.probe.close()
        for n in self.nodes:
            codes[n.exe] = n.stop()
        return codes


def _other(target):
    """Return the other end of the back-and-forth moves."""
    return 0.0 if target == DISTANCE else DISTANCE


def complete_move(move, target, what, progress, retries=MOVE_RETRIES):
    """
    Run a move; run it again (the other way) while its report says it is incomplete.

    Parameters
    ----------
    move : callable
        ``move(target) -> (MovePlan, report message)`` (as ``_Session.move``).
    target : float
        Where the first attempt goes [m]; a retry goes back to where the one before started.
    what : str
        The case, for the messages.
    progress : callable
        Prints one line: each retry is announced with the incomplete report's reason.
    retries : int
        Incomplete moves run again at most this many times.

    Returns
    -------
    plan : MovePlan
        The plan of the complete move.
    report : message
        Its report.
    values : VibrationReport
        The report's values.
    target : float
        Where the next move goes (the other end).

    Raises
    ------
    DemoError
        When the move was still incomplete after ``retries`` retries, with the last reason.

    """
    from ascurve_ros.nodes.runtime import values_of
    for attempt in range(retries + 1):
        plan, report = move(target)
        target = _other(target)
        rv = VibrationReport.from_values(values_of(report))
        if rv.complete is True:
            return plan, report, rv, target
        if attempt == retries:
            raise DemoError('move %s (%s) incomplete: %s (the case was run %d times)'
                            % (plan.move_id, what, report.message, retries + 1))
        progress('move %s (%s) came back incomplete: %s; running the case again (retry %d of '
                 '%d)' % (plan.move_id, what, report.message, attempt + 1, retries))


def _measure(session, progress, cases=CASES, true_fns=TRUE_FN):
    results = []
    target = DISTANCE
    total = len(cases) * len(true_fns)
    for fn in true_fns:
        session.set_params('servo_sim', {'natural_frequency_hz': fn})
        for key, label, server_params in cases:
            session.set_params('profile_server', server_params)
            what = '%s, true fn %g Hz' % (label, fn)
            plan, report, rv, target = complete_move(session.move, target, what, progress)
            profile = plan_move(plan.start_position, plan.target_position, vmax=plan.vmax,
                                amax=plan.amax, beta=plan.beta, gamma=plan.gamma)
            core = settling(profile, Beam(fn, DAMPING), TOLERANCE)
            if rv.settled is not True:
                raise DemoError("move %s (%s, true fn %g Hz) did not settle in the monitor's "
                                'window: %s' % (plan.move_id, label, fn, report.message))
            row = {
                'case': key, 'label': label, 'true_fn_hz': fn,
                'model_fn_hz': plan.natural_frequency_hz,
                'move_id': plan.move_id,
                'start_position': profile.start, 'target_position': profile.target,
                'beta': profile.beta, 'gamma': profile.gamma, 'duration_s': profile.duration,
                'settling_time_s': rv.settling_time_s,
                'settled_at_s': rv.settled_at_s,
                'core_settling_time_s': core.settling_time_s,
                'core_settled_at_s': core.settled_at_s,
                'residual_peak': rv.residual_peak,
                'residual_a_star': rv.residual_a_star,
                'fn_estimate_hz': rv.fn_estimate_hz,
                'predicted_residual_model': plan.predicted_residual,
                'start_stamp_ns': plan.start_stamp_ns,
            }
            note = _borderline_note(profile, fn, core, row)
            if note:
                row['note'] = note
            results.append(row)
            progress('[%d/%d] %-19s true fn %5.2f Hz: %.2f -> %.2f m, settled %.3f s after '
                     'the end (core %.3f), %.3f s after the start (core %.3f)'
                     % (len(results), total, label, fn, profile.start, profile.target,
                        row['settling_time_s'], core.settling_time_s, row['settled_at_s'],
                        core.settled_at_s))
            row['_until_ns'] = plan.start_stamp_ns + int((rv.settled_at_s + 1.0) * 1e9)
    return results


def _beyond_the_paper(session, progress, target):
    """Run the two additions to the paper on the beam with the 10 % error (true fn 14.28 Hz)."""
    # ``tuning: robust`` (+-10 % band, jerk <= 28 m/s^3), then crater moves with
    # ``adapt_frequency``: the first rings, the server takes the monitor's fit, the second settles.
    # An incomplete move is run again: the server adapts only from complete reports.
    rows = []
    fn_true = TRUE_FN[-1]
    session.set_params('servo_sim', {'natural_frequency_hz': fn_true})
    runs = (('robust (+-10 %, jerk <= 28)',
             {'profile': 'ascurve', 'tuning': 'robust', 'frequency_band': 0.1,
              'jerk_max': 28.0, 'natural_frequency_hz': TRUE_FN[0]}),
            ('crater, adapting: move 1', {'tuning': 'crater', 'adapt_frequency': True}),
            ('crater, adapting: move 2', {}))
    for label, params in runs:
        if params:
            session.set_params('profile_server', params)
        plan, report, rv, target = complete_move(session.move, target,
                                                 '%s, true fn %g Hz' % (label, fn_true),
                                                 progress)
        rows.append({'label': label, 'true_fn_hz': fn_true,
                     'model_fn_hz': plan.natural_frequency_hz,
                     'beta': plan.beta, 'gamma': plan.gamma, 'duration_s': plan.duration_s,
                     'settling_time_s': rv.settling_time_s, 'settled_at_s': rv.settled_at_s,
                     'fn_estimate_hz': rv.fn_estimate_hz})
        progress('[+] %-27s model fn %5.2f Hz, true %5.2f Hz: settled %.3f s after the end'
                 % (label, rows[-1]['model_fn_hz'], fn_true, rows[-1]['settling_time_s']))
        if label.endswith('move 1'):
            # The server adopts the fit when the report arrives: wait for it (bounded).
            session.probe.wait_until(
                lambda: session.probe.get_parameters('profile_server', ['natural_frequency_hz'])[
                    'natural_frequency_hz'] != TRUE_FN[0], 10.0,
                'the profile server to adopt the fitted frequency')
    session.set_params('profile_server', {'adapt_frequency': False})
    return rows


def format_beyond(rows):
    """Render the rows of :func:`_beyond_the_paper` as a text table."""
    head = 'Beyond the paper, on the beam with the 10 %% error (true fn %g Hz):' % TRUE_FN[-1]
    lines = ['', head,
             '', '%-28s %9s %14s %7s %11s %11s %9s'
             % ('run', 'model fn', '(beta, gamma)', 'move', 'after end', 'from start',
                'fit fn'),
             '%-28s %9s %14s %7s %11s %11s %9s'
             % ('', '[Hz]', '', '[s]', '[s]', '[s]', '[Hz]'),
             '-' * 95]
    for r in rows:
        lines.append('%-28s %9.3f %14s %7.3f %11.3f %11.3f %9.3f'
                     % (r['label'], r['model_fn_hz'], '(%.3g, %.3g)' % (r['beta'], r['gamma']),
                        r['duration_s'], r['settling_time_s'], r['settled_at_s'],
                        r['fn_estimate_hz']))
    return '\n'.join(lines) + '\n'


def _borderline_note(profile, fn, core, row, limit_s=0.01):
    """Explain a measured settling instant far from the core's: a barely-crossing peak."""
    diff = row['settled_at_s'] - core.settled_at_s
    if abs(diff) <= limit_s or core.settled_at_s <= 0.0:
        return None
    period = 1.0 / fn
    t = np.linspace(max(0.0, core.settled_at_s - 0.25 * period), core.settled_at_s, 400)
    _, tip = tip_response(profile, Beam(fn, DAMPING), t)
    peak = float(np.max(np.abs(tip)))
    over = 100.0 * (peak / TOLERANCE - 1.0)
    text = ("%s at %g Hz is %+.0f ms from the core: the core's last excursion beyond the band "
            'peaks at %.4f m/s^2 (%.1f %% over the tolerance)'
            % (row['label'], fn, 1e3 * diff, peak, over))
    if over < 2.0:
        text += (', which the 3 ms samples catch or miss depending on their phase (half a '
                 'period of the ringing is %.0f ms)' % (500.0 * period))
    return text


def _comparisons(results):
    by = {(r['case'], r['true_fn_hz']): r for r in results}
    fn0, fn1 = TRUE_FN
    out = []

    def add(key, text, new, old):
        if new is None or old is None:
            return
        out.append({'key': key, 'text': text, 'paper_percent': PAPER[key],
                    'demo_percent': _percent(new['settled_at_s'], old['settled_at_s']),
                    'core_percent': _percent(new['core_settled_at_s'],
                                             old['core_settled_at_s'])})

    add('crater_vs_scurve', 'crater vs S-curve (true fn %g Hz)' % fn0,
        by.get(('crater', fn0)), by.get(('scurve', fn0)))
    add('crater_fn_error', 'crater with the 10 %% error (%g vs %g Hz)' % (fn1, fn0),
        by.get(('crater', fn1)), by.get(('crater', fn0)))
    add('chasm_fn_error', 'chasm with the 10 %% error (%g vs %g Hz)' % (fn1, fn0),
        by.get(('chasm', fn1)), by.get(('chasm', fn0)))
    return out


def format_table(results, comparisons):
    """
    Render the settling-time table and the comparison with the paper.

    Parameters
    ----------
    results : list of dict
        One row per run (from the demo).
    comparisons : list of dict
        The percentage changes (demo, core, paper).

    Returns
    -------
    str
        Plain-text table.

    """
    lines = [
        'Settling of the tip acceleration into +-%g m/s^2 after a %g m move (Vmax 0.14 m/s, '
        'Amax 1.4 m/s^2, model fn %g Hz, zeta %g):' % (TOLERANCE, DISTANCE, TRUE_FN[0], DAMPING),
        '',
        '%-20s %7s %7s | %-16s | %-16s | %8s %8s' % (
            'case (beta, gamma)', 'true fn', 'move', 'after end [s]', 'from start [s]',
            'residual', 'ringing'),
        '%-20s %7s %7s | %7s %8s | %7s %8s | %8s %8s' % (
            '', '[Hz]', '[s]', 'demo', 'core', 'demo', 'core', '[m/s^2]', '[Hz]'),
        '-' * 99,
    ]
    for r in results:
        lines.append('%-20s %7.2f %7.3f | %7.3f %8.3f | %7.3f %8.3f | %8.3f %8.2f'
                     % (r['label'], r['true_fn_hz'], r['duration_s'], r['settling_time_s'],
                        r['core_settling_time_s'], r['settled_at_s'], r['core_settled_at_s'],
                        r['residual_peak'], r['fn_estimate_hz']))
    lines += ['', "Change of the settling time counted from the move's start:",
              '%-48s %9s %9s %9s' % ('', 'demo', 'core', 'paper')]
    for c in comparisons:
        lines.append('%-48s %+8.1f%% %+8.1f%% %+8.2f%%' % (c['text'], c['demo_percent'],
                                                           c['core_percent'],
                                                           c['paper_percent']))
    lines.append('(paper: measured on hardware with friction and belt effects; demo: the '
                 'simulated stage and beam over DDS; core: exact continuous-time prediction)')
    notes = [r['note'] for r in results if r.get('note')]
    if notes:
        lines += [''] + ['Note: ' + n for n in notes]
    return '\n'.join(lines) + '\n'


def _figure(session, results, path):
    from ascurve_ros.plots.traces import save_traces, Trace
    traces = []
    for r in results:
        (tb, ab), (tt, at) = session.traces(r['start_stamp_ns'], r['_until_ns'])
        sign = 1.0 if r['target_position'] > r['start_position'] else -1.0
        traces.append(Trace(case=r['label'], run='true fn %g Hz' % r['true_fn_hz'],
                            t_base=tb, base_acc=sign * ab, t_tip=tt, tip_acc=sign * at,
                            duration=r['duration_s'], settled_at=r['settled_at_s'],
                            tolerance=TOLERANCE))
    t_max = max(r['settled_at_s'] for r in results) + 0.8
    return save_traces(traces, path, title='ascurve demo: base acceleration and tip vibration '
                       'per case, 0.27 m moves (those back to 0 drawn mirrored)', t_max=t_max)


def _refused_path(args):
    """Say why ``--out`` or ``--bag`` cannot be used (before any node starts); True if so."""
    out, bag = Path(args.out), getattr(args, 'bag', None)
    problem = None
    if out.exists() and not out.is_dir():
        problem = '--out %s is not a directory' % out
    elif bag and Path(bag).exists():
        problem = 'bag output %s already exists' % bag
    if problem:
        print('ascurve demo: error: %s' % problem, file=sys.stderr)
    return problem is not None


def run(args):
    """Run the demo (see the module docstring)."""
    if getattr(args, 'setup', 'paper') == 'xy_stage':
        from ascurve_ros.cli import xy_demo
        # Options of the paper's demo that the XY demo does not have: refused, not ignored.
        unused = [opt for opt, given in (
            ('--bag', getattr(args, 'bag', None) is not None),
            ('--cases', getattr(args, 'cases', DEFAULT_CASES) != DEFAULT_CASES),
            ('--no-beyond', getattr(args, 'beyond', True) is False)) if given]
        if unused:
            verb = 'is' if len(unused) == 1 else 'are'
            print('ascurve demo: error: %s %s only for the paper demo (--setup paper); the XY '
                  'demo runs its four cases' % (', '.join(unused), verb), file=sys.stderr)
            return 2
        if _refused_path(args):
            return 2
        config = find_config('xy_stage.yaml')
        if config is None:
            print('ascurve demo: error: config/xy_stage.yaml not found', file=sys.stderr)
            return 2
        Path(args.out).mkdir(parents=True, exist_ok=True)
        return xy_demo.run(args, config)
    progress = _Progress(getattr(args, 'json', False))
    keys = [k.strip() for k in getattr(args, 'cases', '').split(',') if k.strip()] or \
        [c[0] for c in CASES]
    known = {c[0]: c for c in CASES}
    unknown = [k for k in keys if k not in known]
    if unknown:
        print('ascurve demo: error: unknown case(s) %s; choose from %s'
              % (', '.join(unknown), ', '.join(known)), file=sys.stderr)
        return 2
    cases = [known[k] for k in keys]
    if _refused_path(args):
        return 2
    out = Path(args.out)
    logs = out / 'logs'
    logs.mkdir(parents=True, exist_ok=True)
    lease = DomainLease()
    session = recorder = None
    codes = {}
    try:
        if getattr(args, 'beyond', True):
            # Compiled on first use and cached on disk: the server, which switches to robust
            # tuning during the demo, then only loads them (its plan is awaited for 5 s).
            from ascurve_ros.core import robust
            progress('robust tuner kernels ready in %.1f s (compiled once, on first use)'
                     % robust.prepare())
        progress('starting %s in ROS domain %d (logs in %s)'
                 % (', '.join(NODES), lease.domain_id, logs))
        if getattr(args, 'bag', None):
            recorder = _start_bag(args.bag, lease.domain_id, logs)
            progress('recording the topics to %s' % args.bag)
        session = _Session(lease.domain_id, logs, progress)
        session.wait_ready(recorder)
        progress('nodes connected; running %d case(s) x %d true frequencies'
                 % (len(cases), len(TRUE_FN)))
        results = _measure(session, progress, cases)
        comparisons = _comparisons(results)
        table = format_table(results, comparisons)
        beyond = []
        if getattr(args, 'beyond', True):
            last = results[-1]['target_position'] if results else 0.0
            beyond = _beyond_the_paper(session, progress, _other(last))
            table += format_beyond(beyond)
        (out / 'demo_table.txt').write_text(table)
        png = _figure(session, results, out / 'demo_traces.png')
        for r in results:
            r.pop('_until_ns', None)
        doc = {'results': results, 'comparisons': comparisons, 'beyond_the_paper': beyond,
               'tolerance': TOLERANCE,
               'distance_m': DISTANCE, 'figure': str(png)}
        codes = session.close()
        session = None
        if recorder is not None:
            recorder.stop()
            recorder = None
        bad = {k: c for k, c in codes.items() if c != 0}
        if bad:
            raise DemoError('nodes did not exit cleanly: %s' % bad)
        doc['wall_time_s'] = round(time.monotonic() - progress.t0, 2)
        (out / 'demo.json').write_text(json.dumps(doc, indent=2) + '\n')
        if getattr(args, 'json', False):
            print(json.dumps(doc, indent=2))
        else:
            print()
            print(table, end='')
            print('\nwrote %s, %s and %s (%.1f s)' % (out / 'demo_table.txt', out / 'demo.json',
                                                      png, doc['wall_time_s']))
        return 0
    except KeyboardInterrupt:
        print('ascurve demo: interrupted', file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: B902 - any failure ends the demo with its reason
        from ascurve_ros.launching.probe import WaitTimeout
        if not isinstance(exc, (DemoError, WaitTimeout, OSError)):
            raise
        print('ascurve demo: error: %s' % exc, file=sys.stderr)
        if session is not None:
            for n in session.nodes:
                print(n.describe(tail=1500), file=sys.stderr)
        return 1
    finally:
        if session is not None:
            session.close()
        if recorder is not None:
            recorder.stop()
        lease.release()
