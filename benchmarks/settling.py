"""
Settling benchmark: every profile planned for the model fn, run on a true fn swept +-20 %.

The paper's plant (0.27 m, vmax 0.14 m/s, amax 1.4 m/s^2, zeta 0.015, tolerance 0.1 m/s^2):
each profile is planned (or shaped) for the *model* natural frequency 15.87 Hz and evaluated on
the exact damped beam model (``core.beam``) at each *true* frequency of the sweep.  The
settling instant is counted from the start of the move: the last time the tip's relative
acceleration is outside the tolerance band, or the end of the motion if that is later (a
move is not settled before the stage has arrived).

Adding a profile is one entry in :data:`PROFILES` (a name and a function returning the
motion).  Run::

    .venv/bin/python benchmarks/settling.py            # table on stdout, plot in docs/img
    .venv/bin/python benchmarks/settling.py --json     # machine-readable
"""

import dataclasses
from dataclasses import dataclass
import math
import sys
from typing import Callable

from ascurve_ros.cli.output import markdown_table
from ascurve_ros.core import beam as beam_model
from ascurve_ros.core import robust, tuning
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.shapers import (make_shaper, SegmentedMotion, shape,
                                      shaper_insensitivity, shaper_vibration)
from bench_util import (bench_main, PAPER, Progress, robust_tuner, ROOT, RuckigMove,
                        tune_robust_for)
import numpy as np

PLOT = ROOT / 'docs' / 'img' / 'settling_vs_fn_error.png'


def _plan(setup, beta, gamma):
    """
    Plan the benchmark move with a given shape.

    Parameters
    ----------
    setup : PaperSetup
        The plant and move.
    beta, gamma : float
        Smoothness and asymmetry.

    Returns
    -------
    MoveProfile
        The planned move.

    """
    return plan_move(0.0, setup.distance, vmax=setup.vmax, amax=setup.amax, beta=beta, gamma=gamma)


def _tuned(mode, **kwargs):
    """
    Return a builder that tunes with ``mode`` for the model fn and plans the move.

    Parameters
    ----------
    mode : str
        Tuning mode of ``core.tuning.tune``.
    **kwargs
        Extra tuner arguments (``beta``, ``gamma``).

    Returns
    -------
    callable
        ``build(setup) -> MoveProfile``.

    """
    def build(setup):
        t = tuning.tune(mode, setup.fn_model, setup.vmax, setup.amax, **kwargs)
        return _plan(setup, t.beta, t.gamma)
    return build


def _fixed(beta, gamma):
    """
    Return a builder for a fixed (untuned) shape.

    Parameters
    ----------
    beta, gamma : float
        Smoothness and asymmetry.

    Returns
    -------
    callable
        ``build(setup) -> MoveProfile``.

    """
    return lambda setup: _plan(setup, beta, gamma)


def _ruckig(setup):
    """
    Plan the move with Ruckig at the S-curve's jerk limit.

    Parameters
    ----------
    setup : PaperSetup
        The plant and move.

    Returns
    -------
    SegmentedMotion
        Ruckig's trajectory, exact.

    """
    return RuckigMove(0.0, setup.distance, setup.vmax, setup.amax, setup.jmax).motion()


def _shaped(shaper_name, base):
    """
    Return a builder that shapes a base motion for the model fn and damping.

    Parameters
    ----------
    shaper_name : str
        ``'zv'``, ``'zvd'`` or ``'ei'``.
    base : callable
        Builder of the unshaped motion.

    Returns
    -------
    callable
        ``build(setup) -> SegmentedMotion``.

    """
    def build(setup):
        return shape(base(setup), make_shaper(shaper_name, setup.fn_model, setup.zeta))
    return build


def _robust(setup):
    """
    Tune robustly over the setup's band (with its jerk limit, damping, tolerance) and plan.

    Parameters
    ----------
    setup : PaperSetup
        The plant and move.

    Returns
    -------
    MoveProfile
        The planned move.

    """
    t = tune_robust_for(setup)
    return _plan(setup, t.beta, t.gamma)


@dataclass(frozen=True)
class ProfileEntry:
    """
    One line of the benchmark table.

    Attributes
    ----------
    name : str
        Label in the table and the plot legend.
    build : callable
        ``build(setup) -> motion`` (a ``MoveProfile`` or a ``SegmentedMotion``), planned for
        ``setup.fn_model``.
    available : callable
        ``available() -> bool``; an entry whose feature is not in the core yet is skipped.

    """

    name: str
    build: Callable
    available: Callable = lambda: True


_trapezoid = _fixed(0.0, 1.0)

#: The profiles compared, in table order.  One entry per profile.
PROFILES = [
    ProfileEntry('trapezoid', _trapezoid),
    ProfileEntry('S-curve (0.5, 1)', _fixed(0.5, 1.0)),
    ProfileEntry('Ruckig (jerk 28)', _ruckig),
    ProfileEntry('ZV * trapezoid', _shaped('zv', _trapezoid)),
    ProfileEntry('ZVD * trapezoid', _shaped('zvd', _trapezoid)),
    ProfileEntry('EI * trapezoid', _shaped('ei', _trapezoid)),
    ProfileEntry('ZV * Ruckig', _shaped('zv', _ruckig)),
    ProfileEntry('ZVD * Ruckig', _shaped('zvd', _ruckig)),
    ProfileEntry('EI * Ruckig', _shaped('ei', _ruckig)),
    ProfileEntry('crater (paper)', _tuned('crater')),
    ProfileEntry('chasm (paper, beta 0.75)', _tuned('chasm', beta=0.75)),
    ProfileEntry('robust (+-10 %, jerk <= 28)', _robust, lambda: robust_tuner() is not None),
]


def peak_jerk(motion):
    """
    Return the largest jerk magnitude of a motion (``inf`` for acceleration steps).

    Parameters
    ----------
    motion : MoveProfile or SegmentedMotion
        The motion.

    Returns
    -------
    float
        Peak jerk [m/s^3].

    """
    seg = motion if isinstance(motion, SegmentedMotion) else SegmentedMotion.from_profile(
        motion)
    return seg.peak_jerk


def settled_at(motion, fn_true, setup):
    """
    Return the settling instant of a motion on a beam of the given true frequency.

    Parameters
    ----------
    motion : MoveProfile or SegmentedMotion
        The motion.
    fn_true : float
        True natural frequency [Hz].
    setup : PaperSetup
        Damping and tolerance.

    Returns
    -------
    float
        The instant (from the start) from which the stage is at its target and the tip
        acceleration stays within the tolerance: the later of the motion's end and the last
        time ``|tip| >= tol`` [s].

    """
    return float(robust.settled_at(motion, beam_model.Beam(fn_true, setup.zeta),
                                   setup.tolerance))


def error_grid(span=0.2, step=0.001, marks=(-0.1, 0.0, 0.1)):
    """
    Return the relative fn errors swept: a uniform grid plus the table's marks.

    Parameters
    ----------
    span : float
        Largest relative error (both signs).
    step : float
        Grid step.
    marks : sequence of float
        Errors that must be on the grid.

    Returns
    -------
    numpy.ndarray
        Sorted relative errors ``fn_true / fn_model - 1``.

    """
    n = int(round(span / step))
    grid = np.arange(-n, n + 1) * step
    return np.unique(np.round(np.concatenate([grid, marks]), 12))


def run(setup=PAPER, span=0.2, step=0.001, band=None, profiles=None, quiet=False):
    """
    Run the settling sweep.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.
    span, step : float
        Sweep of the relative fn error.
    band : float, optional
        Uncertainty band for the worst case (``+-band``), default ``setup.band``.
    profiles : sequence of ProfileEntry, optional
        Default :data:`PROFILES` (those available).
    quiet : bool
        No progress lines.

    Returns
    -------
    dict
        ``setup``, ``errors`` (the grid), ``band``, and ``rows``: per profile ``name``,
        ``motion_time_s``, ``peak_jerk``, ``settled_at_s`` (list over the grid),
        ``at`` (dict of mark -> settling instant), ``worst_s`` (max over the band) and
        ``worst_ratio`` (worst over the rigid-body limit).

    """
    band = setup.band if band is None else band
    setup = dataclasses.replace(setup, band=band)
    entries = [p for p in (PROFILES if profiles is None else profiles) if p.available()]
    errors = error_grid(span, step, (-band, 0.0, band))
    progress = Progress(len(entries) * errors.size, 'settling', quiet)
    rows = []
    for entry in entries:
        motion = entry.build(setup)
        values = []
        for e in errors:
            values.append(settled_at(motion, setup.fn_model * (1.0 + e), setup))
            progress.step(entry.name)
        values = np.asarray(values)
        worst, worst_error = worst_case(motion, setup, errors, values, band, step)
        at = {}
        for mark in (-band, 0.0, band):
            at['%+g' % mark] = float(values[np.argmin(np.abs(errors - mark))])
        rows.append({
            'name': entry.name,
            'motion_time_s': float(motion.duration),
            'peak_jerk': peak_jerk(motion),
            'beta': getattr(motion, 'beta', None),
            'gamma': getattr(motion, 'gamma', None),
            'settled_at_s': values.tolist(),
            'at': at,
            'worst_s': worst,
            'worst_error': worst_error,
            'worst_ratio': worst / setup.rigid_limit,
        })
    return {'setup': dataclasses.asdict(setup), 'rigid_limit_s': setup.rigid_limit,
            'errors': errors.tolist(), 'band': band, 'step': step,
            'refine': REFINE, 'rows': rows}


#: Candidates refined around, and subdivisions of a grid step, for the worst case.
REFINE = (3, 20)


def worst_case(motion, setup, errors, values, band, step):
    """
    Return the worst settling instant over the band, refined around the grid's worst points.

    The settling instant jumps with fn (by half periods of the ringing), so the grid's
    maximum is refined on a finer grid (``REFINE[1]`` subdivisions of a step) within one step
    of the ``REFINE[0]`` largest grid values.

    Parameters
    ----------
    motion : MoveProfile or SegmentedMotion
        The motion.
    setup : PaperSetup
        Plant.
    errors, values : numpy.ndarray
        The sweep grid and its settling instants.
    band : float
        Half-width of the band.
    step : float
        Grid step.

    Returns
    -------
    tuple of float
        ``(worst instant [s], relative fn error where it occurs)``.

    """
    in_band = np.abs(errors) <= band + 1e-12
    e_band, v_band = errors[in_band], values[in_band]
    best_i = int(np.argmax(v_band))
    worst, where = float(v_band[best_i]), float(e_band[best_i])
    count, sub = REFINE
    for i in np.argsort(v_band)[::-1][:count]:
        fine = e_band[i] + np.linspace(-step, step, 2 * sub + 1)
        for e in fine[np.abs(fine) <= band + 1e-12]:
            v = settled_at(motion, setup.fn_model * (1.0 + e), setup)
            if v > worst:
                worst, where = v, float(e)
    return worst, where


def shaper_table(setup=PAPER, tol=0.05):
    """
    Tabulate the shapers used: impulses, added time and insensitivity (computed here).

    Parameters
    ----------
    setup : PaperSetup
        Model fn and damping the shapers are designed for.
    tol : float
        Vibration tolerance of the insensitivity band.

    Returns
    -------
    str
        Markdown table.

    """
    rows = []
    for name in ('zv', 'zvd', 'ei'):
        s = make_shaper(name, setup.fn_model, setup.zeta)
        undamped = shaper_insensitivity(make_shaper(name, setup.fn_model, 0.0), tol)
        damped = shaper_insensitivity(s, tol)
        rows.append([name.upper(), ', '.join('%.4f' % a for a in s.amplitudes),
                     ', '.join('%.2f' % (1e3 * t) for t in s.times), '%.2f' % (1e3 * s.duration),
                     '%.4f' % shaper_vibration(s, setup.fn_model), '%.3f' % undamped.width,
                     '%.3f' % damped.width])
    pct = '%g %%' % (100 * tol)
    return markdown_table(
        ['shaper', 'amplitudes', 'impulse times [ms]', 'added time [ms]',
         'residual at the design fn', '%s width, undamped' % pct,
         '%s width, zeta %g' % (pct, setup.zeta)], rows, pad=False)


def _jerk_text(j):
    """
    Format a peak jerk for the table.

    Parameters
    ----------
    j : float
        Jerk [m/s^3].

    Returns
    -------
    str
        ``'inf (steps)'`` or the value.

    """
    return 'inf (steps)' if math.isinf(j) else '%.1f' % j


def table(result):
    """
    Format the settling table.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Markdown table.

    """
    b = result['band']
    pct = int(round(100 * b))
    headers = ['profile', 'motion time [s]', 'settled at, fn -%d %% [s]' % pct,
               'settled at, fn exact [s]', 'settled at, fn +%d %% [s]' % pct,
               'worst over +-%d %% [s]' % pct, 'worst / rigid limit', 'peak jerk [m/s^3]']
    rows = []
    for r in result['rows']:
        rows.append([r['name'], '%.4f' % r['motion_time_s'], '%.3f' % r['at']['%+g' % -b],
                     '%.3f' % r['at']['+0'], '%.3f' % r['at']['%+g' % b],
                     '%.3f' % r['worst_s'], '%.3f' % r['worst_ratio'],
                     _jerk_text(r['peak_jerk'])])
    return markdown_table(headers, rows, pad=False)


def plot(result, path=PLOT):
    """
    Plot the settling instant against the fn error, one line per profile.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.
    path : pathlib.Path or str
        Image file to write.

    Returns
    -------
    pathlib.Path
        The file written.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    err = 100.0 * np.asarray(result['errors'])
    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5), sharex=True)
    colors = plt.get_cmap('tab20').colors
    b = 100.0 * result['band']
    s = result['setup']
    rigid = result['rigid_limit_s']
    for ax in axes:
        for i, r in enumerate(result['rows']):
            # Ruckig-based lines dashed: at these limits Ruckig's move is the S-curve's.
            style = '--' if 'Ruckig' in r['name'] else '-'
            ax.plot(err, r['settled_at_s'], style, color=colors[(2 * i) % 20 + (i >= 10)],
                    lw=2.2 if r['name'].startswith(('crater', 'robust')) else 1.3,
                    label=r['name'])
        ax.axvspan(-b, b, color='0.93', zorder=0)
        ax.axhline(rigid, color='k', lw=0.8, ls=':', label='rigid-body limit')
        ax.set_xlabel('true fn error relative to the model [%]')
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('settling instant from the move start [s]')
    axes[0].set_title('all profiles')
    axes[1].set_ylim(rigid - 0.03, rigid + 0.6)
    axes[1].set_title('zoom near the rigid-body limit')
    axes[1].legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    fig.suptitle('%.2f m move, model fn %.2f Hz, zeta %.3f, tolerance %.2f m/s$^2$ '
                 '(band +-%g %% shaded)'
                 % (s['distance'], s['fn_model'], s['zeta'], s['tolerance'], b))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: The profiles of the focused plot (issue: crater, robust and ZVD), by name prefix.
FOCUS = ('crater', 'robust', 'ZVD * Ruckig', 'ZVD * trapezoid')


def plot_focus(result, path, names=FOCUS):
    """
    Plot the settling instant against the fn error for a few profiles only.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.
    path : pathlib.Path or str
        Image file to write.
    names : tuple of str
        Name prefixes of the profiles to draw, in legend order.

    Returns
    -------
    pathlib.Path
        The file written.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    err = 100.0 * np.asarray(result['errors'])
    b = 100.0 * result['band']
    fig, ax = plt.subplots(figsize=(9, 5))
    styles = {'crater': ('C0', '-'), 'robust': ('C3', '-'), 'ZVD * Ruckig': ('C2', '--'),
              'ZVD * trapezoid': ('C7', ':')}
    for prefix in names:
        for r in result['rows']:
            if r['name'].startswith(prefix):
                color, ls = styles.get(prefix, (None, '-'))
                ax.plot(err, r['settled_at_s'], ls, color=color, lw=2.0, label=r['name'])
    ax.axvspan(-b, b, color='0.93', zorder=0, label='+-%g %% band' % b)
    ax.axhline(result['rigid_limit_s'], color='k', lw=0.8, ls=':', label='rigid-body limit')
    ax.set_ylim(result['rigid_limit_s'] - 0.03, result['rigid_limit_s'] + 0.8)
    ax.set_xlabel('true fn error relative to the model [%]')
    ax.set_ylabel('settling instant from the move start [s]')
    ax.set_title('Settling instant against frequency error (0.27 m, exact damped beam)')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc='upper center')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    """Run the benchmark from the command line (see ``--help``)."""
    def add(ap):
        ap.add_argument('--span', type=float, default=0.2, help='largest relative fn error')
        ap.add_argument('--step', type=float, default=0.001, help='fn error grid step')
        ap.add_argument('--band', type=float, default=None,
                        help='uncertainty band of the worst case (default 0.1)')
        ap.add_argument('--plot', default=str(PLOT), help='image file ("" for none)')

    def measure(args):
        result = run(span=args.span, step=args.step, band=args.band, quiet=args.quiet)
        if args.plot:
            plot(result, args.plot)
        return result
    return bench_main(argv, __doc__.splitlines()[1], add, measure, lambda r: [table(r)])


if __name__ == '__main__':
    sys.exit(main())
