"""
Planning cost: microseconds per goal (tune + plan) and per sample, beside Ruckig's calculate().

Everything runs in one process and one run, on the same move (the paper's 0 -> 0.27 m at
vmax 0.14 m/s, amax 1.4 m/s^2; Ruckig at jerk 28 m/s^3).  Each call is timed on its own with
``time.perf_counter_ns`` (the timer's own cost, measured on an empty call, is reported beside
the figures and not subtracted); the measurements of the different rows are interleaved so
that they see the same machine state.  Run::

    .venv/bin/python benchmarks/planning_cost.py [--goals 5000] [--json]
"""

import sys
import time

from ascurve_ros.cli.output import markdown_table
from ascurve_ros.core import tuning
from ascurve_ros.core.profile import plan_move
from bench_util import (bench_main, PAPER, percentiles, Progress, robust_tuner, RuckigMove,
                        tune_robust_for)
import numpy as np


def _timed(func, *args):
    """
    Call ``func(*args)`` once and return the elapsed wall time.

    Parameters
    ----------
    func : callable
        What to time.
    *args
        Its arguments.

    Returns
    -------
    float
        Microseconds.

    """
    t0 = time.perf_counter_ns()
    func(*args)
    return (time.perf_counter_ns() - t0) / 1000.0


def run(setup=PAPER, goals=5000, mode='crater', quiet=False, robust_plants=None):
    """
    Measure the planning and sampling costs.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.
    goals : int
        Number of timed goals (and of timed samples per sampling row); the robust tuning,
        when the core has it, is timed on ``max(goals // 250, 5)`` goals.
    mode : str
        Tuning mode timed for our planner.
    quiet : bool
        No progress lines.
    robust_plants : int or None
        Seeded random plants the robust tuning is timed on, one goal each: the first of those
        of the stored references (``robust_reference.stored_plants``: 60 of seed 13, the
        tuner's development set, then 40 of seed 29, 60 each of seeds 31, 37 and 41), or all
        of them (None).

    Returns
    -------
    dict
        ``rows``: list of ``{name, unit, p50, p99, max, n}`` in microseconds, ``ratios``
        (ours over Ruckig, medians), ``timer_overhead_us``, ``samples_per_move``.

    """
    fn, vmax, amax, d = setup.fn_model, setup.vmax, setup.amax, setup.distance

    def tune_and_plan():
        t = tuning.tune(mode, fn, vmax, amax)
        return plan_move(0.0, d, vmax=vmax, amax=amax, beta=t.beta, gamma=t.gamma)

    rk = RuckigMove(0.0, d, vmax, amax, setup.jmax)
    profile = tune_and_plan()
    times = np.arange(int(np.ceil(profile.duration / setup.dt)) + 1) * setup.dt
    at_time = rk.trajectory.at_time
    sample = profile.sample
    for _ in range(200):  # warm-up: imports, caches, branch predictors
        tune_and_plan()
        rk.calculate()
        sample(0.5)
        at_time(0.5)

    plan_us, ruckig_us, sample_us, at_us, empty_us = [], [], [], [], []
    progress = Progress(goals, 'planning', quiet)
    for i in range(goals):
        t = float(times[i % times.size])
        plan_us.append(_timed(tune_and_plan))
        ruckig_us.append(_timed(rk.calculate))
        sample_us.append(_timed(sample, t))
        at_us.append(_timed(at_time, t))
        empty_us.append(_timed(int))
        progress.step()
    # Vectorised evaluation of the whole move's sample grid, per sample.
    vector_us = []
    for _ in range(max(goals // 50, 20)):
        vector_us.append(_timed(sample, times) / times.size)

    def row(name, unit, values):
        stats = percentiles(values)
        return {'name': name, 'unit': unit, 'p50': stats['p50'], 'p99': stats['p99'],
                'max': stats['max'], 'n': len(values)}

    rows = [
        row('ascurve tune(%r) + plan_move' % mode, 'per goal', plan_us),
        row('Ruckig calculate()', 'per goal', ruckig_us),
        row('ascurve MoveProfile.sample(t), scalar', 'per sample', sample_us),
        row('Ruckig Trajectory.at_time(t), scalar', 'per sample', at_us),
        row('ascurve MoveProfile.sample(grid), vectorised', 'per sample', vector_us),
    ]
    if robust_tuner() is not None:
        # The robust search is a grid search per goal (milliseconds): fewer repetitions.
        # Its compiled kernels are loaded first, as profile_server does at start.
        from ascurve_ros.core.robust import clear_cache, prepare
        prepare()

        def robust_and_plan():
            t = tune_robust_for(setup)
            return plan_move(0.0, d, vmax=vmax, amax=amax, beta=t.beta, gamma=t.gamma)
        robust_us, cached_us = [], []
        for _ in range(max(goals // 250, 5)):
            clear_cache()  # a new goal: tuned from scratch
            robust_us.append(_timed(robust_and_plan))
            cached_us.append(_timed(robust_and_plan))  # the same goal again: from the cache
        rows.append(row('ascurve tune_robust(band %g) + plan_move' % setup.band, 'per goal',
                        robust_us))
    if robust_tuner() is not None and robust_plants != 0:
        # The robust tuning on seeded random plants of the wide ranges (one goal each, after
        # one warm-up call per plant), the figure the p99 target is about.
        from robust_reference import stored_plants
        plants = stored_plants(robust_plants)
        for search in ('fast', 'thorough'):
            plant_us = []
            for plant in plants:
                plant.tune(search)
                clear_cache()
                plant_us.append(_timed(plant.tune, search))
            rows.append(row('ascurve tune_robust, %d random plants%s'
                            % (len(plants), ', thorough search' if search == 'thorough' else ''),
                            'per goal', plant_us))
        rows.append(row('ascurve tune_robust(band %g), the same goal again (cached)'
                        % setup.band, 'per goal', cached_us))
    med = {r['name']: r['p50'] for r in rows}
    ratios = {
        'plan': med[rows[0]['name']] / med[rows[1]['name']],
        'sample': med[rows[2]['name']] / med[rows[3]['name']],
    }
    return {'rows': rows, 'ratios': ratios, 'timer_overhead_us': float(np.median(empty_us)),
            'samples_per_move': int(times.size), 'mode': mode,
            'ruckig_duration_s': rk.trajectory.duration, 'profile_duration_s': profile.duration}


def table(result):
    """
    Format the planning-cost table.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Markdown table followed by the ratios line.

    """
    rows = [[r['name'], r['unit'], '%.2f' % r['p50'], '%.2f' % r['p99'], '%.1f' % r['max'],
             str(r['n'])] for r in result['rows']]
    text = markdown_table(['operation', 'unit', 'median [us]', 'p99 [us]', 'max [us]', 'n'],
                          rows, pad=False)
    q = result['ratios']
    text += ('\n\nRatio of medians, ours / Ruckig: planning %.1fx, scalar sampling %.1fx '
             '(timer overhead %.3f us per call, not subtracted; %d samples per move).'
             % (q['plan'], q['sample'], result['timer_overhead_us'],
                result['samples_per_move']))
    return text


def main(argv=None):
    """Run the benchmark from the command line (see ``--help``)."""
    def add(ap):
        ap.add_argument('--goals', type=int, default=5000, help='timed goals per row')
        ap.add_argument('--mode', default='crater', help='tuning mode to time')
        ap.add_argument('--robust-plants', type=int, default=None,
                        help='random plants the robust tuning is timed on (default: all of '
                        'the stored references)')
    return bench_main(argv, __doc__.splitlines()[1], add,
                      lambda a: run(goals=a.goals, mode=a.mode, quiet=a.quiet,
                                    robust_plants=a.robust_plants),
                      lambda r: [table(r)])


if __name__ == '__main__':
    sys.exit(main())
