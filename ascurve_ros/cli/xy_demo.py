"""
``ascurve demo --setup xy_stage``: the XY diagonal through the real nodes.

servo_sim, profile_server and vibration_monitor run as processes with ``config/xy_stage.yaml``
(X beam 15.87 Hz, Y beam 12.5 Hz, zeta 0.015, both joints 0.14 m/s, 1.4 m/s^2, 28 m/s^3) in a
ROS domain of their own.  For each case the server gets its profile and tuning as parameters,
a ``joint_goal`` sends the 0.2 m x 0.1 m diagonal (and the stage is brought back before the
next case); the monitor's ``vibration_report`` gives each axis's settling instant from the
move's start, beside the plan's prediction, and the tip samples servo_sim streamed on
``tip_accel`` (``.x``, ``.y``) make the figure.  ``benchmarks/xy_nodes.py`` runs the same.

Each case starts with both beams at rest, as the plan's prediction assumes: after the move back
the next case waits until both tips have stayed within :data:`REST_SHARE` of the tolerance for
:data:`REST_HOLD_S` (the move back is settled, within the band, but its ringing dies away only
at the beams' damping; started at once, a case inherited a little of it, and its settling
instants moved by up to 0.5 ms from run to run).
"""

import json
from pathlib import Path
import sys

from ascurve_ros.cli.output import markdown_table

NODES = ('servo_sim', 'profile_server', 'vibration_monitor')
JOINTS = ('x', 'y')
TARGET = (0.2, 0.1)
#: (label, profile_server parameters) per case.
CASES = (
    ('S-curve (0.5, 1)', {'profile': 'scurve', 'beta': 0.5}),
    ('crater of the joint moving farthest (X)', {'profile': 'ascurve', 'tuning': 'crater'}),
    ('dual, both beams', {'profile': 'ascurve', 'tuning': 'dual'}),
    ('robust, both beams', {'profile': 'ascurve', 'tuning': 'robust',
                            'frequency_band': 0.0}),
)
#: Tip samples kept for the figure after a move's start [s].
TRACE_S = 3.2
#: A case starts once both tips have rung within this share of the tolerance ...
REST_SHARE = 0.01
#: ... for this long [s] (several periods of both beams).
REST_HOLD_S = 0.3
#: Longest wait for the beams to come to rest [s] (from 100 % of the band: about 4 s here).
REST_TIMEOUT_S = 30.0


class RestWatch:
    """
    Tell from the ``tip_accel`` samples when both beams have come to rest.

    Reads only the samples that arrived since it last looked (the check runs on every sample).

    Parameters
    ----------
    tips : object
        The probe's ``tip_accel`` subscription (``messages``: ``sensor_msgs/Imu``).
    limit : float
        Largest tip acceleration of a beam at rest [m/s^2] (both axes).

    """

    def __init__(self, tips, limit):
        self.tips = tips
        self.limit = float(limit)
        self.seen = 0
        self.newest_ns = None
        self.loud_ns = None

    def _read(self):
        from ascurve_ros.messages import to_ns
        msgs = self.tips.messages
        if len(msgs) < self.seen:  # cleared meanwhile
            self.seen = 0
        for m in msgs[self.seen:]:
            ns = to_ns(m.header.stamp)
            a = m.linear_acceleration
            if abs(a.x) > self.limit or abs(a.y) > self.limit:
                self.loud_ns = ns if self.loud_ns is None else max(self.loud_ns, ns)
            self.newest_ns = ns if self.newest_ns is None else max(self.newest_ns, ns)
        self.seen = len(msgs)

    def at_rest(self, after_ns, hold_s=REST_HOLD_S):
        """
        Tell whether both tips have stayed within the limit for ``hold_s`` up to a recent sample.

        Parameters
        ----------
        after_ns : int
            Only samples after this stamp count for the quiet stretch (the end of the last move).
        hold_s : float
            Length of the quiet stretch [s].

        Returns
        -------
        bool
            True when the newest sample is at least ``hold_s`` after ``after_ns`` and after the
            last sample beyond the limit.

        """
        self._read()
        if self.newest_ns is None:
            return False
        quiet_from = after_ns if self.loud_ns is None else max(after_ns, self.loud_ns)
        return self.newest_ns - quiet_from >= hold_s * 1e9


def run_cases(config, logs, progress=lambda text: None, traces=False):
    """
    Run every case through the nodes; return the per-axis figures.

    Parameters
    ----------
    config : str or Path
        The parameter file (``config/xy_stage.yaml``).
    logs : Path
        Directory for the node logs.
    progress : callable
        Called with a line of text as the run goes on.
    traces : bool
        Also keep each case's tip samples (``tip_accel``) for the figure.

    Returns
    -------
    dict
        ``rows`` (one per case: shape, motion time, each axis's settling instant measured by
        the monitor and predicted by the plan), ``exit_codes`` of the nodes, ``logs``; with
        ``traces``, ``traces``: per case ``(t, x, y)`` lists from the move's start.

    """
    from ascurve_ros.cli.demo import monitor_hears_tips
    from ascurve_ros.launching.probe import Probe
    from ascurve_ros.launching.processes import DomainLease, NodeProcess
    from ascurve_ros.messages import to_ns
    from ascurve_ros.nodes.runtime import values_of
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import Imu, JointState
    logs = Path(logs)
    logs.mkdir(parents=True, exist_ok=True)
    lease = DomainLease()
    nodes, probe, rows, kept = [], None, [], []
    codes = {}
    try:
        progress('starting %s in ROS domain %d (logs in %s)'
                 % (', '.join(NODES), lease.domain_id, logs))
        nodes = [NodeProcess(exe, lease.domain_id, logs / (exe + '.log'), params_file=config)
                 for exe in NODES]
        probe = Probe(lease.domain_id, name='xy_demo')
        # With history: the server may match the probe after the probe matched it (discovery
        # is not symmetric), and a plan sent before then reaches only a subscription with it.
        plans = probe.subscribe(DiagnosticStatus, 'move_plan', history=True)
        reports = probe.subscribe(DiagnosticStatus, 'vibration_report', history=True)
        diagnostics = probe.subscribe(DiagnosticArray, 'diagnostics')
        tips = probe.subscribe(Imu, 'tip_accel', depth=100000)
        goal = probe.publisher(JointState, 'joint_goal')
        probe.wait_for_subscribers(goal, timeout=60)
        probe.wait_for_publishers(reports, timeout=60)
        probe.wait_until(lambda: monitor_hears_tips(diagnostics.messages), 60,
                         'the monitor to receive tip samples')
        move_id = 0

        def send(position):
            nonlocal move_id
            move_id += 1
            goal.publish(JointState(name=list(JOINTS), position=[float(x) for x in position]))
            plan = plans.wait_for(lambda m, i=move_id: values_of(m).get('move_id') == str(i),
                                  60, 'the plan of move %d' % move_id)
            if plan.level != DiagnosticStatus.OK:
                raise RuntimeError('move %d rejected: %s' % (move_id, plan.message))
            report = reports.wait_for(lambda m, i=move_id: values_of(m).get('move_id') == str(i),
                                      60, 'the report of move %d' % move_id)
            return values_of(plan), values_of(report)

        for label, params in CASES:
            res = probe.set_parameters('profile_server', params, timeout=20)
            if not all(r.successful for r in res):
                raise RuntimeError('%s: %s' % (label, [r.reason for r in res]))
            tips.clear()
            plan, rep = send(TARGET)
            if traces:
                start = int(plan['start_stamp_ns'])
                samples = sorted((to_ns(m.header.stamp), m.linear_acceleration.x,
                                  m.linear_acceleration.y) for m in tips.snapshot())
                samples = [s for s in samples if 0 <= s[0] - start <= TRACE_S * 1e9]
                kept.append({'name': label, 't': [(s[0] - start) * 1e-9 for s in samples],
                             'x': [s[1] for s in samples], 'y': [s[2] for s in samples],
                             'duration_s': float(plan['duration_s'])})
            row = {'name': label, 'beta': float(plan['beta']), 'gamma': float(plan['gamma']),
                   'duration_s': float(plan['duration_s']),
                   'x_settled_at_s': float(rep['x.settled_at_s']),
                   'y_settled_at_s': float(rep['y.settled_at_s']),
                   'settled_at_s': max(float(plan['duration_s']), float(rep['settled_at_s'])),
                   'settled': rep['settled'] == 'True',
                   'x_predicted_s': float(plan['x.predicted_settled_at_s']),
                   'y_predicted_s': float(plan['y.predicted_settled_at_s'])}
            rows.append(row)
            progress('%s: X settled at %.3f s, Y at %.3f s' % (label, row['x_settled_at_s'],
                                                               row['y_settled_at_s']))
            back, back_rep = send((0.0, 0.0))
            if label == CASES[-1][0]:
                continue
            limit = REST_SHARE * float(back_rep['tolerance'])
            watch = RestWatch(tips, limit)
            end_ns = int(back['start_stamp_ns']) + int(float(back['duration_s']) * 1e9)
            probe.wait_until(lambda: watch.at_rest(end_ns), REST_TIMEOUT_S,
                             lambda: 'both beams to ring within %g m/s^2 for %g s after the '
                             'move back (last sample beyond it at %s)'
                             % (limit, REST_HOLD_S, watch.loud_ns))
    finally:
        if probe is not None:
            probe.close()
        codes = {n.exe if hasattr(n, 'exe') else str(i): n.stop() for i, n in enumerate(nodes)}
        lease.release()
    base = rows[0]['settled_at_s']
    for r in rows:
        r['vs_scurve'] = r['settled_at_s'] / base
    out = {'rows': rows, 'exit_codes': codes, 'logs': str(logs)}
    if traces:
        out['traces'] = kept
    return out


def table(rows):
    """Return the markdown of the per-axis settling instants of the rows of :func:`run_cases`."""
    head = ['case', 'beta, gamma', 'motion [s]', 'X settled [s]', 'Y settled [s]',
            'move settled [s]', 'vs S-curve', 'predicted X, Y [s]']
    body = [[r['name'], '%.3f, %.3f' % (r['beta'], r['gamma']), '%.3f' % r['duration_s'],
             '%.3f' % r['x_settled_at_s'], '%.3f' % r['y_settled_at_s'],
             '%.3f' % r['settled_at_s'] + ('' if r['settled'] else ' (not)'),
             '%.3f' % r['vs_scurve'], '%.3f, %.3f' % (r['x_predicted_s'], r['y_predicted_s'])]
            for r in rows]
    return markdown_table(head, body)


def figure(traces, path, tolerance=0.1):
    """Draw each case's X and Y tip vibration (one axis each) to ``path``; return the path."""
    from ascurve_ros.plots.figures import new_figure, save_figure
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    colors = ('#aaaaaa', '#1f77b4', '#d62728', '#2ca02c')
    for tr, color in zip(traces, colors):
        for ax, key in zip(axes, 'xy'):
            ax.plot(tr['t'], tr[key], color=color, lw=0.9, label=tr['name'])
            ax.axvline(tr['duration_s'], color=color, lw=0.6, ls=':')
    for ax, axis in zip(axes, 'XY'):
        ax.axhspan(-tolerance, tolerance, color='#dddddd', zorder=0)
        ax.set_ylabel('%s tip acc. [m/s$^2$]' % axis)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc='upper right')
    axes[1].set_xlabel('time from the start of the move [s] (dotted: end of each motion)')
    fig.suptitle('XY diagonal %g m x %g m through the nodes (tip_accel), band +-%g m/s$^2$'
                 % (TARGET[0], TARGET[1], tolerance), fontsize=10)
    path = Path(path)
    save_figure(fig, path)
    return path


def run(args, config):
    """Run the XY demo: print the table, write ``xy_demo.json``, the table and the figure."""
    out = Path(args.out)
    as_json = getattr(args, 'json', False)

    def progress(text):
        print('ascurve demo: %s' % text, file=sys.stderr if as_json else sys.stdout,
              flush=True)
    res = run_cases(config, out / 'logs', progress, traces=True)
    text = ('XY diagonal %g m x %g m through the nodes (%s), settling instants from the start '
            'of the move as vibration_monitor reported them:\n\n%s\n'
            % (TARGET[0], TARGET[1], Path(config).name, table(res['rows'])))
    (out / 'xy_table.txt').write_text(text)
    png = figure(res['traces'], out / 'xy_traces.png')
    doc = {k: v for k, v in res.items() if k != 'traces'}
    doc['figure'] = str(png)
    (out / 'xy_demo.json').write_text(json.dumps(doc, indent=1))
    if as_json:
        print(json.dumps(doc))
    else:
        print(text)
        print('figure: %s' % png)
    bad = {k: c for k, c in res['exit_codes'].items() if c != 0}
    if bad:
        print('ascurve demo: error: node exit codes %s' % bad, file=sys.stderr)
        return 1
    return 0
