"""
``ascurve prepare``: compile the robust tuner's kernels now, not at a node's first start.

The kernels (:mod:`ascurve_ros.core.kernels`, numba) compile the first time they run on a
machine, about 20 s here, and numba caches them on disk beside their source; a later process
only loads them (about a second). ``scripts/setup`` runs this command for the repository's
``.venv``. A colcon install space holds a copy of the source, so its kernels compile once more:
run ``ascurve prepare`` from the sourced workspace after ``colcon build``, or profile_server's
first start with ``tuning: robust`` or ``dual`` compiles them and its first goal waits.
"""

import time

from ascurve_ros.cli.output import emit


def add_arguments(parser):
    """Declare the arguments of ``ascurve prepare``."""
    parser.add_argument('--json', action='store_true', help='print one JSON document')


def run(args):
    """Load the kernels (compiling them if this install has none cached); report the time."""
    from ascurve_ros.core import kernels, robust
    t0 = time.perf_counter()
    robust.prepare()
    seconds = time.perf_counter() - t0
    text = 'compiled kernels of the robust tuner ready in %.2f s (%s)' % (seconds,
                                                                          kernels.__file__)
    emit(args, {'seconds': seconds, 'source': kernels.__file__}, text)
    return 0
