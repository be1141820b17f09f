"""
XY stage through the nodes: the issue's diagonal run by the real processes, per-axis settling.

The three nodes run with ``config/xy_stage.yaml`` (X beam 15.87 Hz, Y beam 12.5 Hz, zeta 0.015,
both joints 0.14 m/s, 1.4 m/s^2, 28 m/s^3) in a ROS domain of their own; for each case the
server gets its profile and tuning as parameters, a ``joint_goal`` sends the 0.2 m x 0.1 m
diagonal (and the next case brings the stage back first), and the monitor's
``vibration_report`` gives each axis's settling instant from the move's start, measured on the
tip samples servo_sim streamed.  ``benchmarks/xy_stage.py`` computes the same cases offline.

Run::

    .venv/bin/python benchmarks/xy_nodes.py [--json]
"""

from pathlib import Path
import sys
import tempfile

from ascurve_ros.cli.output import markdown_table
from bench_util import bench_main, require_nodes, ROOT

CONFIG = ROOT / 'config' / 'xy_stage.yaml'
NODES = ('servo_sim', 'profile_server', 'vibration_monitor')
#: (label, profile_server parameters) per case.
CASES = (
    ('S-curve (0.5, 1)', {'profile': 'scurve', 'beta': 0.5}),
    ('crater of the joint moving farthest (X)', {'profile': 'ascurve', 'tuning': 'crater'}),
    ('dual, both beams', {'profile': 'ascurve', 'tuning': 'dual'}),
    ('robust, both beams', {'profile': 'ascurve', 'tuning': 'robust',
                            'frequency_band': 0.0}),
)
TARGET = (0.2, 0.1)


class NodesUnavailable(RuntimeError):
    """The nodes cannot run here."""


def run(args=None):
    """Run every case through the nodes; return the per-axis figures."""
    require_nodes(NODES, NodesUnavailable)
    from ascurve_ros.launching.probe import Probe
    from ascurve_ros.launching.processes import DomainLease, NodeProcess
    from ascurve_ros.nodes.runtime import values_of
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState
    logs = Path(tempfile.mkdtemp(prefix='ascurve_xy_'))
    lease = DomainLease()
    nodes, probe, rows = [], None, []
    try:
        nodes = [NodeProcess(exe, lease.domain_id, logs / (exe + '.log'), params_file=CONFIG)
                 for exe in NODES]
        probe = Probe(lease.domain_id, name='xy_benchmark')
        plans = probe.subscribe(DiagnosticStatus, 'move_plan')
        reports = probe.subscribe(DiagnosticStatus, 'vibration_report')
        goal = probe.publisher(JointState, 'joint_goal')
        probe.wait_for_subscribers(goal, timeout=60)
        probe.wait_for_publishers(reports, timeout=60)
        move_id = 0

        def send(position):
            nonlocal move_id
            move_id += 1
            goal.publish(JointState(name=['x', 'y'], position=[float(x) for x in position]))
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
            plan, rep = send(TARGET)
            rows.append({'name': label, 'beta': float(plan['beta']),
                         'gamma': float(plan['gamma']), 'duration_s': float(plan['duration_s']),
                         'x_settled_at_s': float(rep['x.settled_at_s']),
                         'y_settled_at_s': float(rep['y.settled_at_s']),
                         'settled_at_s': max(float(plan['duration_s']),
                                             float(rep['settled_at_s'])),
                         'settled': rep['settled'] == 'True',
                         'x_predicted_s': float(plan['x.predicted_settled_at_s']),
                         'y_predicted_s': float(plan['y.predicted_settled_at_s'])})
            send((0.0, 0.0))
    finally:
        if probe is not None:
            probe.close()
        codes = {n.exe if hasattr(n, 'exe') else str(i): n.stop() for i, n in enumerate(nodes)}
        lease.release()
    base = rows[0]['settled_at_s']
    for r in rows:
        r['vs_scurve'] = r['settled_at_s'] / base
    return {'rows': rows, 'exit_codes': codes, 'logs': str(logs)}


def texts(res):
    """Return the table."""
    head = ['case', 'beta, gamma', 'motion [s]', 'X settled [s]', 'Y settled [s]',
            'move settled [s]', 'vs S-curve', 'predicted X, Y [s]']
    body = [[r['name'], '%.3f, %.3f' % (r['beta'], r['gamma']), '%.3f' % r['duration_s'],
             '%.3f' % r['x_settled_at_s'], '%.3f' % r['y_settled_at_s'],
             '%.3f' % r['settled_at_s'] + ('' if r['settled'] else ' (not)'),
             '%.3f' % r['vs_scurve'], '%.3f, %.3f' % (r['x_predicted_s'], r['y_predicted_s'])]
            for r in res['rows']]
    return ['XY diagonal 0.2 m x 0.1 m through the nodes (config/xy_stage.yaml), settling '
            'instants from the start of the move as vibration_monitor reported them:\n\n%s'
            % markdown_table(head, body)]


def main(argv=None):
    """Run the benchmark from the command line."""
    return bench_main(argv, __doc__.strip().splitlines()[0], lambda ap: None, run, texts,
                      NodesUnavailable, 'XY nodes benchmark')


if __name__ == '__main__':
    sys.exit(main())
