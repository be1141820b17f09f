"""
XY stage through the nodes: the issue's diagonal run by the real processes, per-axis settling.

The three nodes run with ``config/xy_stage.yaml`` (X beam 15.87 Hz, Y beam 12.5 Hz, zeta 0.015,
both joints 0.14 m/s, 1.4 m/s^2, 28 m/s^3) in a ROS domain of their own; for each case the
server gets its profile and tuning as parameters, a ``joint_goal`` sends the 0.2 m x 0.1 m
diagonal (and the next case brings the stage back first), and the monitor's
``vibration_report`` gives each axis's settling instant from the move's start, measured on the
tip samples servo_sim streamed.  ``benchmarks/xy_stage.py`` computes the same cases offline;
``ascurve demo --setup xy_stage`` runs these cases too (``ascurve_ros.cli.xy_demo``), with a
figure.

Run::

    .venv/bin/python benchmarks/xy_nodes.py [--json]
"""

import sys
import tempfile

from ascurve_ros.cli import xy_demo
from bench_util import bench_main, require_nodes, ROOT

CONFIG = ROOT / 'config' / 'xy_stage.yaml'
NODES = xy_demo.NODES
CASES = xy_demo.CASES
TARGET = xy_demo.TARGET


class NodesUnavailable(RuntimeError):
    """The nodes cannot run here."""


def run(args=None):
    """Run every case through the nodes (``ascurve_ros.cli.xy_demo``); return the figures."""
    require_nodes(NODES, NodesUnavailable)
    return xy_demo.run_cases(CONFIG, tempfile.mkdtemp(prefix='ascurve_xy_'))


def texts(res):
    """Return the table."""
    return ['XY diagonal 0.2 m x 0.1 m through the nodes (config/xy_stage.yaml), settling '
            'instants from the start of the move as vibration_monitor reported them:\n\n%s'
            % xy_demo.table(res['rows'])]


def main(argv=None):
    """Run the benchmark from the command line."""
    return bench_main(argv, __doc__.strip().splitlines()[0], lambda ap: None, run, texts,
                      NodesUnavailable, 'XY nodes benchmark')


if __name__ == '__main__':
    sys.exit(main())
