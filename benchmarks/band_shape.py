"""
Band-robust jerk-limited shape: worst settling over +-10 % beside ZVD, robust AS-curve, Ruckig.

The paper's plant and move (``bench_util.PAPER``): the shape of ``core.bandshape`` (separate,
free acceleration and deceleration phases within jerk 28 m/s^3, chosen by a linear programme
for the +-10 % band) is evaluated exactly like every profile of ``settling.py`` (the same
``settling.run``: exact damped beam, the true fn swept in steps of 0.1 %, the worst case over
the band refined around the largest values), beside ZVD on a trapezoid (infinite jerk), the
robust AS-curve and Ruckig at the same jerk limit. The planning time of the shape is measured
too (it is a per-plant design, not a per-goal one). Run::

    .venv/bin/python benchmarks/band_shape.py            # table on stdout
    .venv/bin/python benchmarks/band_shape.py --json     # machine-readable
"""

import sys
import time

from ascurve_ros.cli.output import markdown_table
from ascurve_ros.core import bandshape
from ascurve_ros.core.beam import Beam
from ascurve_ros.core.measure import settling_from_samples
from ascurve_ros.core.plant import BeamPlant
from ascurve_ros.core.robust import settled_at, tune_robust
from ascurve_ros.core.shapers import SegmentedMotion
from bench_util import bench_main, PAPER
import numpy as np
from scipy.optimize import minimize
import settling

#: Other plants (distance, vmax, amax, jmax, fn, band, zeta, tol): the two of issue 13's
#: table, a long move on the second, a +-20 % band on the paper's plant, a slow beam.
PLANTS = [
    (0.5, 0.2, 1.0, 12.5, 12.3, 0.15, 0.02, 0.1),
    (0.12, 0.3, 3.0, 100.0, 22.0, 0.08, 0.01, 0.2),
    (1.0, 0.3, 3.0, 100.0, 22.0, 0.08, 0.01, 0.2),
    (0.27, 0.14, 1.4, 28.0, 15.87, 0.2, 0.015, 0.1),
    (0.4, 0.14, 1.4, 28.0, 5.0, 0.1, 0.005, 0.1),
]
#: Frequencies of the dense check per band on the other plants.
N_DENSE_PLANTS = 4001

#: The profiles of settling.py shown beside the shape.
BESIDE = ('ZVD * trapezoid', 'Ruckig (jerk 28)', 'robust (+-10 %, jerk <= 28)')
NAME = 'band-robust shape (+-10 %, jerk <= 28)'


def plan(setup=PAPER):
    """
    Plan the band-robust shape for the setup's move, band, damping, jerk limit and tolerance.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.

    Returns
    -------
    BandShape
        The planned shape.

    """
    return bandshape.plan_band_shape(setup.distance, setup.vmax, setup.amax, setup.jmax,
                                     setup.fn_model, band=setup.band,
                                     damping_ratio=setup.zeta, tol=setup.tolerance)


SPLIT = 'AS-curve, beta per phase (best found)'
#: The search of the split-beta AS-curve: grid of beta_a, beta_d, gamma; frequencies of its
#: objective on the grid and in the local search; candidates refined; dense check.
SPLIT_GRID = (np.linspace(0.5, 1.0, 11), np.linspace(0.2, 1.0, 17), np.linspace(1.0, 1.6, 31))
SPLIT_FREQS = (41, 81)
SPLIT_REFINE = 3
SPLIT_ROUNDS = 3
SPLIT_DENSE = 4001


def split_beta_motion(setup, beta_a, beta_d, gamma):
    """
    Return the AS-curve with its own smoothness per phase, or None outside the limits.

    Acceleration: jerk ``amax / (beta_a tau_m)`` for ``beta_a tau_m``, ``amax`` for ``(1 -
    beta_a) tau_m``, then down; deceleration as the AS-curve's, stretched by ``gamma``, with
    ``beta_d`` (jerk ``amax / (beta_d gamma^2 tau_m)``); a cruise at ``vmax`` between.

    Parameters
    ----------
    setup : PaperSetup
        Move and limits (``jmax`` bounds both jerks).
    beta_a, beta_d, gamma : float
        Smoothness of each phase and the asymmetry.

    Returns
    -------
    SegmentedMotion or None
        The move, None when a jerk is above ``jmax`` or the move is too short for a cruise.

    """
    tm, a, v = setup.vmax / setup.amax, setup.amax, setup.vmax
    if not (0.0 < beta_a <= 1.0 and 0.0 < beta_d <= 1.0 and gamma >= 1.0):
        return None
    ja, jd = a / (beta_a * tm), a / (beta_d * gamma * gamma * tm)
    if max(ja, jd) > setup.jmax * (1.0 + 1e-12):
        return None
    cruise = (setup.distance - v * tm * (1.0 + beta_a) / 2.0
              - v * gamma * tm * (1.0 + beta_d) / 2.0) / v
    if cruise < 0.0:
        return None
    durs = [beta_a * tm, (1.0 - beta_a) * tm, beta_a * tm, cruise, beta_d * gamma * tm,
            (1.0 - beta_d) * gamma * tm, beta_d * gamma * tm]
    jerks = [ja, 0.0, -ja, 0.0, -jd, 0.0, jd]
    p, vel, acc, states = 0.0, 0.0, 0.0, []
    for t, j in zip(durs, jerks):
        states.append((p, vel, acc))
        p += t * (vel + t * (acc / 2.0 + t * j / 6.0))
        vel += t * (acc + t * j / 2.0)
        acc += t * j
    ps, vs, accs = zip(*states)
    return SegmentedMotion.from_segments(0.0, durs, ps, vs, accs, jerks, v, a,
                                         'split-beta AS-curve')


def _split_worst(setup, x, freqs):
    """Return the worst settling instant of a split-beta AS-curve on ``freqs`` (10 s if none)."""
    m = split_beta_motion(setup, *x)
    if m is None:
        return 10.0
    return max(settled_at(m, Beam(f, setup.zeta), setup.tolerance) for f in freqs)


def search_split_beta(setup=PAPER):
    """
    Search the split-beta AS-curve for the least worst settling instant over the band.

    A grid (:data:`SPLIT_GRID`, worst case on ``SPLIT_FREQS[0]`` band frequencies), then from
    its best :data:`SPLIT_REFINE` points :data:`SPLIT_ROUNDS` Nelder-Mead searches on
    ``SPLIT_FREQS[1]`` frequencies, each followed by a check over :data:`SPLIT_DENSE`
    frequencies whose worst one joins the next search's.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.

    Returns
    -------
    dict
        ``x`` (beta_a, beta_d, gamma), ``worst_s`` (dense), ``evaluated`` (shapes), and
        ``shorter_than`` (the best grid worst case among the shapes whose motion is shorter
        than ZVD on a trapezoid, with its motion time).

    """
    band = setup.fn_model * np.linspace(1.0 - setup.band, 1.0 + setup.band, 2)
    grid = [np.linspace(band[0], band[1], n) for n in SPLIT_FREQS + (SPLIT_DENSE,)]
    zvd_time = [p for p in settling.PROFILES if p.name == BESIDE[0]][0].build(setup).duration
    found, short = [], (np.inf, None, None)
    for x in ((a, b, g) for a in SPLIT_GRID[0] for b in SPLIT_GRID[1] for g in SPLIT_GRID[2]):
        m = split_beta_motion(setup, *x)
        if m is None:
            continue
        w = _split_worst(setup, x, grid[0])
        found.append((w, x))
        if m.duration < zvd_time and w < short[0]:
            short = (w, x, m.duration)
    found.sort()
    best = (np.inf, None)
    for _, x in found[:SPLIT_REFINE]:
        # Minimax by exchange: the dense check's worst frequency joins the objective's.
        freqs = grid[1]
        for _ in range(SPLIT_ROUNDS):
            r = minimize(lambda y: _split_worst(setup, y, freqs), x, method='Nelder-Mead',
                         options={'xatol': 1e-5, 'fatol': 1e-6, 'maxfev': 300})
            x = r.x
            m = split_beta_motion(setup, *x)
            if m is None:
                break
            values = [settled_at(m, Beam(f, setup.zeta), setup.tolerance) for f in grid[2]]
            w = max(values)
            if w < best[0]:
                best = (w, [float(v) for v in x])
            freqs = np.append(freqs, grid[2][int(np.argmax(values))])
    return {'x': best[1], 'worst_s': float(best[0]), 'evaluated': len(found),
            'shorter_than': {'worst_s': float(short[0]), 'x': [float(v) for v in short[1]],
                             'motion_time_s': float(short[2]), 'zvd_motion_s': zvd_time}}


#: Band frequencies of the sampled-data check, and the ringing observed after each move [s].
N_SAMPLED = 81
AFTER_S = 3.0


def run_sampled(motions, setup=PAPER, n=N_SAMPLED):
    """
    Stream each motion at the setpoint rate through the servo's sampled beam model.

    The base acceleration is sampled at ``setup.rate_hz`` from the move's start and fed to
    ``core.plant.BeamPlant`` (exact between samples with the acceleration linear between
    them, as servo_sim runs it); the settling instant is measured from the samples as the
    monitor does (``core.measure.settling_from_samples``), the later of the end of the motion
    and the last sample outside the band.

    Parameters
    ----------
    motions : dict
        Name -> motion (anything with ``duration`` and ``sample(t)``).
    setup : PaperSetup
        Plant, band and rate.
    n : int
        Frequencies across the band.

    Returns
    -------
    dict
        Name -> ``{'worst_s', 'frequency_hz', 'n'}``.

    """
    dt = setup.dt
    out = {}
    freqs = setup.fn_model * np.linspace(1.0 - setup.band, 1.0 + setup.band, n)
    for name, motion in motions.items():
        t = np.arange(0.0, motion.duration + AFTER_S, dt)
        acc = motion.sample(t)[2]
        worst, where = -np.inf, np.nan
        for f in freqs:
            plant = BeamPlant(f, setup.zeta, dt)
            tip = np.array([0.0] + [plant.step(a) for a in acc[1:]])
            res = settling_from_samples(t, tip, 0.0, motion.duration, setup.tolerance)
            value = max(motion.duration, float(res['settled_at_s']))
            if value > worst:
                worst, where = value, float(f)
        out[name] = {'worst_s': worst, 'frequency_hz': where, 'n': int(n)}
    return out


def run_plants(plants=PLANTS, n_dense=N_DENSE_PLANTS):
    """
    Plan the shape and tune the robust AS-curve on other plants; compare their worst cases.

    Parameters
    ----------
    plants : sequence of tuple
        ``(distance, vmax, amax, jmax, fn, band, zeta, tol)`` each.
    n_dense : int
        Frequencies of the dense check of the shape per band.

    Returns
    -------
    list of dict
        Per plant: its values, the shape's duration, its worst settling instant over
        ``n_dense`` frequencies (``core.robust.settled_at``), the time-optimal duration,
        the robust AS-curve's worst case (``tune_robust``, its continuous-band check) and
        the planning time of the shape.

    """
    out = []
    for d, vmax, amax, jmax, fn, band, zeta, tol in plants:
        t0 = time.perf_counter()
        shape = bandshape.plan_band_shape(d, vmax, amax, jmax, fn, band=band,
                                          damping_ratio=zeta, tol=tol)
        plan_s = time.perf_counter() - t0
        freqs = fn * np.linspace(1.0 - band, 1.0 + band, n_dense)
        dense = max(settled_at(shape.motion, Beam(f, zeta), tol) for f in freqs)
        rob = tune_robust(fn, vmax, amax, d, band=band, damping_ratio=zeta, jmax=jmax, tol=tol)
        out.append({'plant': [d, vmax, amax, jmax, fn, band, zeta, tol],
                    'duration_s': shape.duration_s, 'worst_s': float(dense),
                    'n_dense': int(n_dense), 'time_optimal_s': shape.time_optimal_s,
                    'peak_jerk': shape.motion.peak_jerk,
                    'robust_worst_s': float(rob.worst_settled_at_s), 'plan_s': plan_s})
    return out


def plants_table(rows):
    """
    Format the other plants' comparison.

    Parameters
    ----------
    rows : list of dict
        Output of :func:`run_plants`.

    Returns
    -------
    str
        Markdown table.

    """
    out = []
    for r in rows:
        d, vmax, amax, jmax, fn, band, zeta, tol = r['plant']
        out.append(['%g m, %g m/s, %g m/s^2, jerk <= %g' % (d, vmax, amax, jmax),
                    '%g Hz +-%g %%, zeta %g, tol %g' % (fn, 100 * band, zeta, tol),
                    '%.4f' % r['time_optimal_s'], '%.4f' % r['worst_s'],
                    '%.4f' % r['robust_worst_s'], '%.4f' % (r['worst_s'] / r['robust_worst_s']),
                    '%.2f' % r['plan_s']])
    return markdown_table(['move', 'beam', 'time-optimal motion [s]',
                           'band-robust shape, worst [s]', 'robust AS-curve, worst [s]',
                           'shape / robust', 'planning the shape [s]'], out, pad=False)


def run(setup=PAPER, span=0.1, step=0.001, repeats=3, quiet=False, plants=PLANTS):
    """
    Plan the shape, then evaluate it and the profiles beside it with ``settling.run``.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.
    span, step : float
        Sweep of the relative fn error (``settling.run``).
    repeats : int
        Planning runs timed.
    quiet : bool
        No progress lines.
    plants : sequence of tuple
        Other plants compared with the robust AS-curve (:data:`PLANTS`).

    Returns
    -------
    dict
        ``settling`` (the ``settling.run`` result), ``plan_s`` (planning times), ``shape``
        (duration, time-optimal duration, the planner's own worst case, residual bound,
        frequencies, step, segments), ``dense`` (worst over 20001 frequencies of the band),
        ``plants`` (:func:`run_plants` of ``plants``), ``sampled`` (:func:`run_sampled`
        of the shape, ZVD on a trapezoid and the robust AS-curve) and ``split``
        (:func:`search_split_beta`).

    """
    times, shape = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        shape = plan(setup)
        times.append(time.perf_counter() - t0)
    split = search_split_beta(setup)
    entries = [p for p in settling.PROFILES if p.name in BESIDE and p.available()]
    entries.append(settling.ProfileEntry(
        SPLIT, lambda s: split_beta_motion(s, *split['x'])))
    entries.append(settling.ProfileEntry(NAME, lambda s: shape.motion))
    res = settling.run(setup=setup, span=span, step=step, profiles=entries, quiet=quiet)
    freqs = setup.fn_model * np.linspace(1.0 - setup.band, 1.0 + setup.band, 20001)
    dense = [settling.settled_at(shape.motion, f, setup) for f in freqs]
    i = int(np.argmax(dense))
    built = {e.name: e.build(setup) for e in entries if e.name not in (BESIDE[1], SPLIT)}
    return {'settling': res, 'plan_s': times, 'plants': run_plants(plants), 'split': split,
            'sampled': run_sampled(built, setup),
            'shape': {'duration_s': shape.duration_s, 'time_optimal_s': shape.time_optimal_s,
                      'worst_settled_at_s': shape.worst_settled_at_s,
                      'residual_bound': shape.residual_bound,
                      'frequencies': shape.frequencies, 'step_s': shape.step_s,
                      'segments': int(shape.motion.durations.size),
                      'peak_jerk': shape.motion.peak_jerk,
                      'peak_accel': shape.motion.peak_accel,
                      'peak_velocity': shape.motion.peak_velocity},
            'dense': {'n': int(freqs.size), 'worst_s': float(dense[i]),
                      'frequency_hz': float(freqs[i])}}


def table(result):
    """
    Format the comparison table.

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        Markdown table: worst case, its ratio to ZVD's and to the rigid limit, peak jerk.

    """
    rows = result['settling']['rows']
    zvd = [r for r in rows if r['name'] == 'ZVD * trapezoid']
    ref = zvd[0]['worst_s'] if zvd else None
    out = []
    for r in rows:
        out.append([r['name'], '%.4f' % r['motion_time_s'], '%.4f' % r['worst_s'],
                    '%.4f' % (r['worst_s'] / ref) if ref else '-',
                    '%.4f' % r['worst_ratio'], settling._jerk_text(r['peak_jerk'])])
    return markdown_table(['profile', 'motion time [s]', 'worst settled at over +-10 % [s]',
                           'worst / ZVD * trapezoid', 'worst / rigid limit',
                           'peak jerk [m/s^3]'], out, pad=False)


def _than(value, row):
    """Return how ``value`` compares with a row's worst case, in words."""
    if row is None:
        return 'not compared with'
    return 'sooner than' if value < row['worst_s'] else 'not sooner than'


def describe(result):
    """
    Summarise the run in a paragraph (figures from the run).

    Parameters
    ----------
    result : dict
        Output of :func:`run`.

    Returns
    -------
    str
        The paragraph.

    """
    s, d = result['shape'], result['dense']
    rows = {r['name']: r for r in result['settling']['rows']}
    me = rows[NAME]
    text = ('The band-robust shape (`core.bandshape.plan_band_shape`) settles %.4f s after the '
            'start in the worst case over +-10 %% (the sweep and refinement of settling.py), and '
            '%.4f s over %d frequencies of the band (%.4f Hz worst); its motion takes %.4f s, '
            '%.1f ms longer than the time-optimal %.4f s, with peak jerk %.4g m/s^3, '
            'acceleration %.4g m/s^2 and speed %.4g m/s (%d constant-jerk segments; linear '
            'programme on %d band frequencies, grid %.2f ms, largest ringing left at them '
            '%.4f m/s^2 against the tolerance %.2f). Planning took %.2f-%.2f s (%d runs).'
            % (me['worst_s'], d['worst_s'], d['n'], d['frequency_hz'], s['duration_s'],
               1e3 * (s['duration_s'] - s['time_optimal_s']), s['time_optimal_s'],
               s['peak_jerk'], s['peak_accel'], s['peak_velocity'], s['segments'],
               s['frequencies'], 1e3 * s['step_s'], s['residual_bound'], PAPER.tolerance,
               min(result['plan_s']), max(result['plan_s']), len(result['plan_s'])))
    zvd = rows.get('ZVD * trapezoid')
    if zvd:
        text += (' That is %.1f ms sooner than ZVD on a trapezoid (%.4f s, infinite jerk)'
                 % (1e3 * (zvd['worst_s'] - me['worst_s']), zvd['worst_s']))
        rk = rows.get('Ruckig (jerk 28)')
        if rk:
            text += (' and %.2f s sooner than Ruckig (%.4f s: its move ends at %.4f s but '
                     'rings)' % (rk['worst_s'] - me['worst_s'], rk['worst_s'],
                                 rk['motion_time_s']))
        text += '.'
    sp = result.get('split')
    if sp:
        short = sp['shorter_than']
        text += (' The AS-curve with a smoothness of its own per phase (beta_a, beta_d, gamma; '
                 'search of %d shapes on a grid, then Nelder-Mead) gets no further than %.4f s '
                 '(%.4f, %.4f, %.4f; over %d frequencies; %s the robust AS-curve, %s ZVD on a '
                 'trapezoid). '
                 'Of its grid shapes whose motion is shorter than that of ZVD on a trapezoid '
                 '(%.4f s), the best settles at %.4f s (%.4f, %.4f, %.4f).'
                 % (sp['evaluated'], sp['worst_s'], sp['x'][0], sp['x'][1], sp['x'][2],
                    SPLIT_DENSE, _than(sp['worst_s'], rows.get(BESIDE[2])),
                    _than(sp['worst_s'], rows.get(BESIDE[0])), short['zvd_motion_s'],
                    short['worst_s'], short['x'][0], short['x'][1], short['x'][2]))
    sampled = result.get('sampled', {})
    if NAME in sampled:
        parts = ['%s %.4f s' % (k, v['worst_s']) for k, v in sampled.items()]
        n = sampled[NAME]['n']
        text += (' Streamed at %g Hz through the sampled beam model of servo_sim (`core.plant.'
                 'BeamPlant`, %d frequencies of the band) and measured from the samples as the '
                 'monitor does, the worst settling instants are: %s.'
                 % (PAPER.rate_hz, n, ', '.join(parts)))
    return text


#: What the other plants' table shows.
PLANTS_TEXT = ('On other plants (the worst case of the shape over %d frequencies of each band '
               "with `core.robust.settled_at`; the robust AS-curve's from `tune_robust`, its "
               'continuous-band check):' % N_DENSE_PLANTS)


def main(argv=None):
    """Run the benchmark from the command line (see ``--help``)."""
    def add(ap):
        ap.add_argument('--step', type=float, default=0.001, help='fn error grid step')
        ap.add_argument('--repeats', type=int, default=3, help='planning runs timed')

    def measure(args):
        return run(step=args.step, repeats=args.repeats, quiet=args.quiet)
    return bench_main(argv, __doc__.splitlines()[1], add, measure,
                      lambda r: [describe(r), table(r), PLANTS_TEXT, plants_table(r['plants'])])


if __name__ == '__main__':
    sys.exit(main())
