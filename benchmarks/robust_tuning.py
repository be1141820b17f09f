"""
Robust tuning against the exact brute force, its cost per goal, and a two-mode plant.

Five tables, each measured in this run:

1. The ratio ``tuner / brute force`` of the worst settling instant over the continuous band on
   the seeded random plants of ``robust_reference.py``, per set: seed 13, the development set
   (the tuner's constants were chosen on it), seeds 29 and 31, held out at first and looked at
   while later parts of the tuner were chosen, and seeds 37 and 41, new: drawn after every
   choice of the search inside gamma <= 4 but the fast search's last walk, whose directions
   were chosen counting misses on all five sets. The references are
   read from ``robust_reference_seed<seed>.json``, which that script wrote; ``--recompute`` runs it
   again (seconds per plant).
2. The tuner's wall time per goal on all those plants (from scratch: the cache is cleared
   first), beside the crater's.
3. A two-mode plant (15.87 Hz and 12.5 Hz, each +-5 %, the paper's limits, jerk <= 28):
   the crater on either mode, ``dual`` and ``robust`` over both modes, side by side: the worst
   settling instant with each mode judged on its own over its band, and the settling instant
   of the summed tip (both modes ringing together) at the model frequencies and its worst
   over a 9 x 9 grid of true frequency pairs.
4. In the document (``--markdown``): each held-out or new plant where a search stays more than
   0.1 % above the brute force, judged again with the tolerance changed by 1 % and the damping
   ratios by 5 % (:func:`fragility`): whether the reference's margin outlasts a small error
   of the model.
5. In the document: the robust tuner of :data:`THEN_COMMIT`, which the 20 ms target was set
   against, timed beside this one on the three plants of that target (:func:`then_and_now`):
   how fast the machine was in this run.

Run::

    .venv/bin/python benchmarks/robust_tuning.py [--recompute] [--json] [--png FILE]
"""

import argparse
import dataclasses
import io
import json
from pathlib import Path
import subprocess
import sys
import tarfile
import tempfile
import time

from ascurve_ros.cli.output import markdown_table
from ascurve_ros.core import ringing, robust, tuning
from ascurve_ros.core.beam import Beam, tip_response
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.ringing import Mode
from ascurve_ros.plots.figures import new_figure, save_figure
from bench_util import percentiles
import numpy as np
import robust_reference

HERE = Path(__file__).resolve().parent
#: The reference sets: seed, random plants (after the paper's), role.
SETS = tuple((seed, n, 'development' if seed == robust_reference.DEVELOPMENT_SEED
              else 'new' if seed in robust_reference.NEW_SEEDS else 'held out')
             for seed, n in robust_reference.STORED)
PLOT = HERE.parent / 'docs' / 'img' / 'robust_vs_brute_force.png'
#: The targets of the robust tuning: within 0.1 % of the brute force, p99 <= 20 ms per goal.
RATIO_TARGET = 1.001
TIME_TARGET_MS = 20.0
#: Tunings of each plant from scratch, for the first and the least time.
REPEATS = 3
#: Changes of the model under which a miss is judged again (:func:`fragility`): label,
#: factor of the tolerance, factor of every damping ratio.
PERTURBED = (('tol -1 %', 0.99, 1.0), ('tol +1 %', 1.01, 1.0), ('zeta -5 %', 1.0, 0.95),
             ('zeta +5 %', 1.0, 1.05))
#: The commit whose robust tuner the issue of these targets timed (240-480 ms per goal on the
#: paper's plant, 620-720 ms on slower ones, then): timed again beside the tuner on the
#: issue's plants in every run (:func:`then_and_now`), it tells how fast this shared machine
#: is in that run compared with the day of those figures.
THEN_COMMIT = '6a04dc35c6af4b4a13f820d251fe60525ff48931'
#: What the issue measured with it, per goal [ms]: the paper's plant, slower plants.
THEN_ISSUE_MS = ('240-480', '620-720')
TWO_MODES = (Mode(15.87, 0.015, 0.05), Mode(12.5, 0.01, 0.05))
TWO_MODE_MOVE = {'distance': 0.27, 'vmax': 0.14, 'amax': 1.4, 'jmax': 28.0, 'tol': 0.1}


def reference_rows(recompute=False, plants=60, seed=13):
    """Return ``[{'plant', 'reference'}]`` of one seed: the saved reference, or a fresh one."""
    path = robust_reference.stored_path(seed)
    if not recompute and path.exists():
        return json.loads(path.read_text())
    rows = []
    for plant in [robust_reference.PAPER_PLANT] + robust_reference.random_plants(plants, seed):
        rows.append({'plant': plant.as_dict(), 'reference': robust_reference.brute_force(plant)})
    return rows


def reference_sets(recompute=False):
    """
    Return ``[(seed, role, rows)]`` of :data:`SETS`.

    Each stored reference starts with the paper's plant; the other sets leave it out (it is
    in the development set).
    """
    out = []
    for seed, plants, role in SETS:
        rows = reference_rows(recompute, plants, seed)
        out.append((seed, role, rows if role == 'development' else rows[1:]))
    return out


def from_scratch(plant, repeats):
    """Tune ``plant`` after a warm-up, ``repeats`` times with the cache cleared: (last, [ms])."""
    plant.tune()  # warm-up (imports, allocator)
    times = []
    for _ in range(repeats):
        robust.clear_cache()
        t0 = time.perf_counter()
        r = plant.tune()
        times.append((time.perf_counter() - t0) * 1e3)
    return r, times


def against_reference(rows, repeats=REPEATS):
    """
    Return the ratios to the brute force and the timings of the tuner and the crater.

    Each plant is tuned ``repeats`` times from scratch (the cache cleared) after a warm-up:
    ``tune_ms`` is the first of them (what a goal waits, interruptions of this shared machine
    included), ``tune_least_ms`` the least (the tuner's own cost). The thorough search is
    tuned once per plant from scratch (``thorough_ratios``, ``thorough_ms``), and the fast
    search once more kept inside ``gamma <= GAMMA_MAX`` (``boxed_ratios``, ``boxed_ms``:
    :func:`robust_reference.boxed`).
    """
    ratios, tune_ms, least_ms, crater_ms = [], [], [], []
    thorough, thorough_ms, shapes, inside, inside_ms = [], [], [], [], []
    for row in rows:
        plant = robust_reference.Plant.from_dict(row['plant'])
        r, times = from_scratch(plant, repeats)
        tune_ms.append(times[0])
        least_ms.append(min(times))
        t0 = time.perf_counter()
        tuning.tune('crater', plant.modes[0].frequency_hz, plant.vmax, plant.amax)
        crater_ms.append((time.perf_counter() - t0) * 1e3)
        ratios.append(r.worst_settled_at_s / row['reference']['worst_settled_at_s'])
        shape = [r.beta, r.gamma]
        robust.clear_cache()
        t0 = time.perf_counter()
        r = plant.tune('thorough')
        thorough_ms.append((time.perf_counter() - t0) * 1e3)
        thorough.append(r.worst_settled_at_s / row['reference']['worst_settled_at_s'])
        shapes.append(shape + [r.beta, r.gamma])
        with robust_reference.boxed():
            t0 = time.perf_counter()
            r = plant.tune()
            inside_ms.append((time.perf_counter() - t0) * 1e3)
            inside.append(r.worst_settled_at_s / row['reference']['worst_settled_at_s'])
    return {'ratios': np.array(ratios), 'tune_ms': np.array(tune_ms),
            'tune_least_ms': np.array(least_ms), 'crater_ms': np.array(crater_ms),
            'thorough_ratios': np.array(thorough), 'thorough_ms': np.array(thorough_ms),
            'shapes': np.array(shapes), 'boxed_ratios': np.array(inside),
            'boxed_ms': np.array(inside_ms), 'repeats': repeats}


#: Times the tuner of :data:`THEN_COMMIT` (its own ``ascurve_ros.core``, taken out of git) on
#: the plants of argv[2] in a process of its own: each once to warm up, then argv[3] times.
_THEN_SCRIPT = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from ascurve_ros.core.robust import tune_robust
out = []
for kwargs in json.loads(sys.argv[2]):
    tune_robust(**kwargs)
    ms = []
    for _ in range(int(sys.argv[3])):
        t0 = time.perf_counter()
        r = tune_robust(**kwargs)
        ms.append((time.perf_counter() - t0) * 1e3)
    out.append({'ms': ms, 'worst_settled_at_s': r.worst_settled_at_s})
print(json.dumps(out))
"""


def then_and_now(plants=robust_reference.ISSUE_PLANTS, repeats=REPEATS):
    """
    Return the tuner of :data:`THEN_COMMIT` and this one timed on the same plants, one run.

    The old tuner (one mode, no cache) runs from its own ``ascurve_ros/core`` of that commit,
    extracted with ``git archive`` into a temporary directory, in a child process; this one
    runs here, each plant tuned ``repeats`` times from scratch after a warm-up. Returns
    ``{'rows': [...], 'commit': ...}``, or ``{'skipped': reason}`` where git or the commit
    is not there (a copy without the history).
    """
    root = HERE.parent
    kwargs = [{'fn': p.modes[0].frequency_hz, 'vmax': p.vmax, 'amax': p.amax,
               'distance': p.distance, 'band': p.modes[0].band,
               'damping_ratio': p.modes[0].damping_ratio, 'jmax': p.jmax, 'tol': p.tol}
              for p in plants]
    with tempfile.TemporaryDirectory() as tmp:
        try:
            tar = subprocess.run(['git', '-C', str(root), 'archive', THEN_COMMIT,
                                  'ascurve_ros/__init__.py', 'ascurve_ros/core'],
                                 capture_output=True, check=True).stdout
            with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
                archive.extractall(tmp, filter='data')
        except (OSError, subprocess.CalledProcessError, tarfile.TarError) as exc:
            return {'skipped': 'the tuner of commit %s is not at hand (%s)'
                    % (THEN_COMMIT[:7], _why(exc))}
        try:
            rows = [_then_and_now_row(tmp, plant, k, repeats)
                    for plant, k in zip(plants, kwargs)]
        except (subprocess.CalledProcessError, ValueError, LookupError) as exc:
            return {'skipped': 'the tuner of commit %s failed (%s)' % (THEN_COMMIT[:7],
                                                                       _why(exc))}
    return {'rows': rows, 'commit': THEN_COMMIT[:7], 'repeats': repeats}


def _why(exc):
    """Return the last line a failed command printed on stderr, else the exception."""
    err = getattr(exc, 'stderr', None) or b''
    err = err.decode(errors='replace') if isinstance(err, bytes) else err
    return (err.strip().splitlines() or [str(exc)])[-1]


def _then_and_now_row(tmp, plant, kwargs, repeats):
    """Time the old tuner (extracted into ``tmp``), then this one, on one plant."""
    done = subprocess.run([sys.executable, '-c', _THEN_SCRIPT, tmp, json.dumps([kwargs]),
                           str(repeats)], capture_output=True, text=True, check=True)
    old = json.loads(done.stdout.strip().splitlines()[-1])[0]
    r, now = from_scratch(plant, repeats)
    m = plant.modes[0]
    return {'plant': '%g Hz +-%g %%, %g m' % (m.frequency_hz, 100 * m.band, plant.distance),
            'then_ms': old['ms'], 'then_worst_s': old['worst_settled_at_s'],
            'now_ms': now, 'now_worst_s': r.worst_settled_at_s}


def then_and_now_lines(result):
    """Return the lines of the document on :func:`then_and_now` (a table and a sentence)."""
    tn = result.get('then_and_now')
    if not tn:
        return []
    if 'skipped' in tn:
        return ['The tuner of the issue was not timed in this run: %s.' % tn['skipped'], '']
    rows = tn['rows']
    table = markdown_table(
        ['plant', 'then: first [ms]', 'then: least [ms]', 'now: first [ms]',
         'now: least [ms]', 'least, then / now', 'worst case, then [s]', 'now [s]'],
        [[r['plant'], '%.0f' % r['then_ms'][0], '%.0f' % min(r['then_ms']),
          '%.1f' % r['now_ms'][0], '%.1f' % min(r['now_ms']),
          '%.0f' % (min(r['then_ms']) / min(r['now_ms'])), '%.5f' % r['then_worst_s'],
          '%.5f' % r['now_worst_s']] for r in rows], pad=False)
    paper = min(rows[0]['then_ms'])
    return [
        'How fast this machine was in this run: the robust tuner of commit %s (what the '
        "issue that set the 20 ms target timed at %s ms per goal on the paper's plant and %s "
        'ms on slower plants, that day) and this one, on the three plants of that issue, each '
        'tuned %d times from scratch after a warm-up, side by side in this run:'
        % (tn['commit'], THEN_ISSUE_MS[0], THEN_ISSUE_MS[1], tn['repeats']), '', table, '',
        "The old tuner's least time on the paper's plant, %.0f ms, against that issue's %s ms "
        'puts this run at %.1f to %.1f times the time of that day.'
        % (paper, THEN_ISSUE_MS[0], paper / 480.0, paper / 240.0), '']


def perturbed_worst(plant, beta, gamma, tol_factor=1.0, zeta_factor=1.0):
    """Return shapes' continuous-band worst cases on the plant, tolerance and damping scaled."""
    modes = tuple(dataclasses.replace(m, damping_ratio=m.damping_ratio * zeta_factor)
                  for m in plant.modes)
    changed = dataclasses.replace(plant, modes=modes, tol=plant.tol * tol_factor)
    return robust_reference._dense(changed, np.atleast_1d(beta), np.atleast_1d(gamma))[0]


def fragility(sets):
    """
    Return, per held-out or new miss (a search above :data:`RATIO_TARGET`), its changed ratios.

    The tuner's shape and the reference's are both judged again with the tolerance or the
    damping ratio changed by the factors of :data:`PERTURBED`: a margin of the reference
    that vanishes there rests on knowing the model to better than that.
    """
    out = []
    for s in sets:
        if s['role'] == 'development':
            continue
        for i, row in enumerate(s['rows']):
            misses = [(search, s['shapes'][i][2 * k:2 * k + 2], float(s[key][i]))
                      for k, (search, key) in enumerate((('fast', 'ratios'),
                                                         ('thorough', 'thorough_ratios')))
                      if s[key][i] > RATIO_TARGET]
            if not misses:
                continue
            plant = robust_reference.Plant.from_dict(row['plant'])
            # The reference's shape first, then each miss's: one evaluation per change.
            shapes = np.array([[row['reference']['beta'], row['reference']['gamma']]]
                              + [shape for _, shape, _ in misses])
            worst = np.array([perturbed_worst(plant, shapes[:, 0], shapes[:, 1], tf, zf)
                              for _, tf, zf in PERTURBED])
            for k, (search, _, ratio) in enumerate(misses, start=1):
                out.append({'seed': s['seed'], 'plant': i + 1, 'search': search,
                            'ratio': ratio, 'changed': (worst[:, k] / worst[:, 0]).tolist()})
    return out


def _summed_settling(profile, f1, f2, modes, tol):
    """Settling instant of the tip when both modes ring together (sampled every 0.1 ms)."""
    t = np.arange(0.0, profile.duration + 8.0, 1e-4)
    tip = (tip_response(profile, Beam(f1, modes[0].damping_ratio), t)[1]
           + tip_response(profile, Beam(f2, modes[1].damping_ratio), t)[1])
    out = np.nonzero(np.abs(tip) >= tol)[0]
    if out.size == 0:
        return profile.duration
    i = out[-1]
    if i + 1 < t.size:  # the crossing between the last sample outside and the next one
        a, b = abs(tip[i]), abs(tip[i + 1])
        return max(profile.duration, t[i] + (t[i + 1] - t[i]) * (a - tol) / (a - b))
    return max(profile.duration, t[i])


def two_mode_rows(modes=TWO_MODES, move=TWO_MODE_MOVE, grid=9):
    """Return one row per tuning on the two-mode plant."""
    d, vmax, amax, jmax, tol = (move[k] for k in ('distance', 'vmax', 'amax', 'jmax', 'tol'))
    shapes = []
    for i, m in enumerate(modes):
        c = tuning.tune('crater', m.frequency_hz, vmax, amax)
        shapes.append(('crater on mode %d (%g Hz)' % (i + 1, m.frequency_hz), c.beta, c.gamma))
    dual = robust.tune_dual(modes, vmax, amax, d, jmax=jmax, tol=tol)
    shapes.append(('dual (k = %d, m = %d)' % (dual.k, dual.m), dual.beta, dual.gamma))
    rob = robust.tune_robust(modes[0].frequency_hz, vmax, amax, d, jmax=jmax, tol=tol,
                             modes=modes)
    shapes.append(('robust over both modes', rob.beta, rob.gamma))
    rows = []
    f1s = np.linspace(*modes[0].limits, grid)
    f2s = np.linspace(*modes[1].limits, grid)
    for name, b, g in shapes:
        prof = plan_move(0.0, d, vmax=vmax, amax=amax, beta=b, gamma=g)
        worst, _ = ringing.band_worst(d, vmax, amax, b, g, modes, tol)
        summed = [_summed_settling(prof, f1, f2, modes, tol) for f1 in f1s for f2 in f2s]
        rows.append({'name': name, 'beta': b, 'gamma': g, 'duration_s': prof.duration,
                     'jerk': prof.jerk_accel, 'worst_per_mode_s': float(worst[0]),
                     'summed_model_s': _summed_settling(prof, modes[0].frequency_hz,
                                                        modes[1].frequency_hz, modes, tol),
                     'summed_worst_s': float(max(summed))})
    return rows


def _ratio_row(label, ratios):
    """Return one row of the ratio table."""
    return [label, str(ratios.size), '%.5f' % ratios.min(), '%.5f' % np.median(ratios),
            '%.5f' % np.percentile(ratios, 90), '%.5f' % ratios.max(),
            str(int((ratios > RATIO_TARGET).sum())), str(int((ratios < 0.9999).sum()))]


def _set_label(s):
    """Return how a set is named in the tables."""
    return 'seed %d, %s' % (s['seed'], s['role'])


def tables(result):
    """Format the three tables of a result of :func:`run`."""
    q = [50, 90, 99, 100]
    sets = _sets(result)
    rows = []
    for key, search in (('ratios', 'fast'), ('thorough_ratios', 'thorough'),
                        ('boxed_ratios', 'fast inside gamma <= 4')):
        if not all(key in s for s in sets):
            continue
        rows += [_ratio_row(_set_label(s) + ', ' + search, np.asarray(s[key])) for s in sets]
        if sum(s['role'] == 'held out' for s in sets) > 1:
            rows.append(_ratio_row('held out, together, ' + search,
                                   pooled(result, key, 'held out')))
    text = markdown_table(['set', 'plants', 'min', 'median', 'p90', 'max', '> 1.001',
                           '< 0.9999'], rows, pad=False)
    n = result['repeats']
    timings = [('tune_robust (from scratch), first of %d' % n, 'tune_ms', '%.1f'),
               ('tune_robust (from scratch), least of %d' % n, 'tune_least_ms', '%.1f'),
               ('tune_robust, thorough search (from scratch), once', 'thorough_ms', '%.1f'),
               ('tune_robust kept inside gamma <= 4 (from scratch), once', 'boxed_ms', '%.1f'),
               ('tune crater', 'crater_ms', '%.3f')]
    text += '\n\n' + markdown_table(
        ['per goal', 'median [ms]', 'p90 [ms]', 'p99 [ms]', 'max [ms]'],
        [[label] + [fmt % np.percentile(pooled(result, key), x) for x in q]
         for label, key, fmt in timings], pad=False)
    text += '\n\n' + markdown_table(
        ['tuning', 'beta', 'gamma', 'move [s]', 'jerk [m/s^3]', 'worst, each mode [s]',
         'summed tip, model [s]', 'summed tip, worst [s]'],
        [[r['name'], '%.4f' % r['beta'], '%.4f' % r['gamma'], '%.4f' % r['duration_s'],
          '%.1f' % r['jerk'], '%.4f' % r['worst_per_mode_s'], '%.4f' % r['summed_model_s'],
          '%.4f' % r['summed_worst_s']] for r in result['two_modes']], pad=False)
    return text


def plot(result, path=PLOT):
    """
    Draw each plant's ratio to the brute force and the tuning times, beside their targets.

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
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    excess = 100.0 * (pooled(result, 'ratios') - 1.0)
    sets = _sets(result)
    role = np.concatenate([np.full(len(s['ratios']), s['role']) for s in sets])
    crater_ms = np.sort(pooled(result, 'crater_ms'))
    fig = new_figure(13.0, 5.0)
    left, right = fig.subplots(1, 2)
    order = np.argsort(excess, kind='stable')
    x = np.arange(excess.size)
    line = 100.0 * (RATIO_TARGET - 1.0)
    for mask, color, label in ((role[order] == 'development', 'tab:blue',
                                'development set (seed 13)'),
                               (role[order] == 'held out', 'tab:orange',
                                'held-out sets (seeds 29, 31)'),
                               (role[order] == 'new', 'tab:purple',
                                'new sets (seeds 37, 41)')):
        if mask.any():
            left.bar(x[mask], excess[order][mask], color=color, label=label)
    thorough = 100.0 * (pooled(result, 'thorough_ratios') - 1.0)
    left.plot(x, thorough[order], 'k.', ms=4, label='thorough search, same plant')
    left.axhline(line, color='tab:red', ls='--', lw=1.2, label='target: within 0.1 %')
    left.axhline(0.0, color='k', lw=0.8)
    left.set_yscale('symlog', linthresh=0.1)
    left.xaxis.set_major_locator(MaxNLocator(integer=True))
    left.set_xlabel('plant (sorted)')
    left.set_ylabel('worst settling instant, tuner vs brute force [%]')
    left.set_title('%d plants: %d above the target, max %+.2f %% (thorough: %d, %+.2f %%)'
                   % (excess.size, int((excess > line).sum()), excess.max(),
                      int((thorough > line).sum()), thorough.max()))
    left.legend(loc='upper left')
    left.grid(alpha=0.3, axis='y')
    share = 100.0 * np.arange(1, crater_ms.size + 1) / crater_ms.size
    for key, color, lw, which in (('tune_ms', 'tab:blue', 2.0, 'first'),
                                  ('tune_least_ms', 'tab:cyan', 1.5, 'least')):
        times = np.sort(pooled(result, key))
        right.step(times, share, where='post', color=color, lw=lw,
                   label='tune_robust, %s of %d (p99 %.1f ms)'
                   % (which, result['repeats'], np.percentile(times, 99)))
    times = np.sort(pooled(result, 'thorough_ms'))
    right.step(times, share, where='post', color='k', lw=1.5,
               label='thorough search, once (p99 %.1f ms)' % np.percentile(times, 99))
    right.step(crater_ms, share, where='post', color='tab:green', lw=2,
               label='crater (p99 %.2f ms)' % np.percentile(crater_ms, 99))
    right.axvline(TIME_TARGET_MS, color='tab:red', ls='--', lw=1.2,
                  label='target: p99 <= %g ms' % TIME_TARGET_MS)
    right.set_xscale('log')
    right.set_xlabel('tuning time per goal [ms] (wall clock, this machine)')
    right.set_ylabel('plants tuned within that time [%]')
    right.set_title('cost per goal')
    right.legend(loc='lower right')
    right.grid(alpha=0.3, which='both')
    fig.suptitle('tuning: robust on the seeded random plants of benchmarks/robust_reference.py')
    save_figure(fig, path, dpi=90)
    return path


def run(recompute=False):
    """Run the benchmark on the saved references (or fresh ones); return plain values."""
    sets = []
    for seed, role, rows in reference_sets(recompute):
        res = {k: np.asarray(v).tolist() for k, v in against_reference(rows).items()}
        sets.append(dict(res, seed=seed, role=role, rows=rows))
    return {'sets': sets, 'repeats': REPEATS, 'two_modes': two_mode_rows(),
            'fragility': fragility(sets), 'then_and_now': then_and_now()}


def _sets(result):
    """Return the sets of a :func:`run` result (one result of against_reference: seed 13's)."""
    one = dict(result, seed=robust_reference.DEVELOPMENT_SEED, role='development')
    return result.get('sets', [one])


def pooled(result, key, role=None):
    """Return ``key`` of every set of a :func:`run` result (of one ``role``) as one array."""
    if 'sets' not in result:  # one set, from against_reference
        return np.asarray(result[key])
    return np.concatenate([np.asarray(s[key], dtype=float) for s in result['sets']
                           if role is None or s['role'] == role])


def _over(s):
    """Return the plants of a set above the target, as text (index in the stored file)."""
    first = 0 if s['role'] == 'development' else 1  # the other sets leave out plant 0
    out = []
    for i, r in enumerate(np.asarray(s['ratios'])):
        if r > RATIO_TARGET:
            mode = s['rows'][i]['plant']['modes'][0] if s.get('rows') else None
            out.append('%d (%s%.4f)' % (i + first, 'band %.3f, ' % mode[2] if mode else '', r))
    return ', '.join(out) or 'none'


def _below_line(result):
    """Return the sentence on tunings below the brute force (a pocket it missed)."""
    below = sum(int((pooled(result, key) < 0.9999).sum())
                for key in ('ratios', 'thorough_ratios'))
    if not below:
        return ('No tuning, with either search, is more than 0.01 % below the brute force: '
                'on every plant the reference is as good as the tuner or better.')
    return ('Below 0.9999 (%d tunings) the tuner found a better shape than the grids and '
            'the walk of the reference reached.' % below)


def fragility_lines(result):
    """Return the lines of the document on the misses judged on changed models."""
    rows = result.get('fragility') or []
    if not rows:
        return []
    every = sum(max(r['changed']) <= RATIO_TARGET for r in rows)
    some = sum(min(r['changed']) <= RATIO_TARGET for r in rows)
    table = markdown_table(
        ['plant (seed, index)', 'search', 'ratio'] + [label for label, _, _ in PERTURBED],
        [['%d, %d' % (r['seed'], r['plant']), r['search'], '%.4f' % r['ratio']]
         + ['%.4f' % x for x in r['changed']] for r in rows], pad=False)
    return [
        'The misses on the held-out and new sets judged again with the model changed a '
        "little: the tuner's shape "
        "and the reference's, each on the same plant with the tolerance 1 % lower or higher, "
        'or every damping ratio 5 % lower or higher (exact continuous-band worst cases, '
        'their ratio):', '', table, '',
        'Of these %d misses, %d %s within 0.1 %% of the reference (or better) under every one '
        "of the changes: there the reference's margin holds only for a tolerance known to "
        'better than 1 %% and a damping known to better than 5 %%. %d %s within 0.1 %% under '
        'at least one of them.' % (len(rows), every, _are(every), some, _are(some)), '']


def _are(count):
    """Return the verb for ``count`` misses."""
    return 'is' if count == 1 else 'are'


def describe(result):
    """Return the section of docs/BENCHMARKS.md for a result of :func:`run`."""
    sets = _sets(result)
    bins = [0.0, 0.9999, 1.0001, 1.001, 1.01, 1.1, np.inf]
    per_set = []
    for s in sets:
        hist = np.histogram(np.asarray(s['ratios']), bins=bins)[0]
        per_set.append(
            'Seed %d (%s), ratios by range: below 0.9999 %d, 0.9999-1.0001 %d, 1.0001-1.001 %d, '
            '1.001-1.01 %d, 1.01-1.1 %d, above 1.1 %d; above 1.001 (index in '
            "`robust_reference_seed%d.json`, 0 = the paper's plant): %s."
            % ((s['seed'], s['role']) + tuple(hist) + (s['seed'], _over(s))))
    verdict = []
    for role, name in (('held out', 'held-out'), ('new', 'new')):
        group = [s for s in sets if s['role'] == role]
        if group:
            verdict.append('on the %d %s plants %d with the fast search and %d with the '
                           'thorough one'
                           % (sum(len(s['ratios']) for s in group), name,
                              int((pooled(result, 'ratios', role) > RATIO_TARGET).sum()),
                              int((pooled(result, 'thorough_ratios', role)
                                   > RATIO_TARGET).sum())))
    lines = [
        'The worst settling instant over the continuous band of `tune_robust` divided by that '
        'of the exhaustive brute force of `benchmarks/robust_reference.py` over beta in '
        '[beta_min, 1] and gamma in [1, 64] (a 0.005 grid over the box gamma <= 4 where a '
        'better shape can lie, pruned by exact lower bounds, finer grids around the best, the '
        'exact zeros of the ringing at nine band frequencies, then a pattern search in sixteen '
        'directions on the continuous-band worst case from the best ten, and a walk in 64 '
        'directions from the best along valleys thinner than the grids and oblique to both '
        'axes; then the same beyond gamma = 4 with gamma in steps of 0.5 %%, up to gamma 64 '
        'or, if less, where the move alone outlasts the best), on seeded random plants (fn '
        '3-50 Hz, band 0-25 %%, zeta 0.002-0.05, fn tau_m 0.3-5, tolerance and jerk limit '
        'binding or not, moves '
        "from a tenth to 30 times vmax tau_m). Seed 13 (the paper's plant and 60 random ones) "
        "is the development set: the tuner's constants were chosen on it, so its ratios "
        'flatter the tuner. Seeds 29 and 31 '
        '(40 and 60 plants, stored as `robust_reference_seed29.json` and `..._seed31.json`) '
        "were held out: drawn after the fast search's grids, polish and walks were fixed. "
        "Later parts of the tuner (the thorough search's scan and walk, the fast search's "
        'scan of the edges of the fine grid) were chosen while measuring on '
        'them too, so they flatter those parts. Seeds 37 and 41 (60 plants each, '
        '`..._seed37.json` and `..._seed41.json`) are new: drawn after every choice of the '
        "search inside gamma <= 4 but the last: the fast search's final walk (the thorough "
        "search's, in 16 directions) was added after looking at needles on seeds 13, 29 and "
        '41, and its directions chosen counting misses on all five sets at once. The search '
        'beyond gamma = 4 '
        'came after all five sets were drawn: its grid was set once, its comb teeth (up to '
        'gamma 6) were added after looking at misses on seed 31 and on the plants of the slow '
        'test (seed 2013), their effect measured on all five sets at once; the scans of the '
        'line beta = 1 beyond gamma = 4 were added after counting the stored optima on it (96 '
        'of the 154 beyond the box), measured on all five sets at once too. Last, three '
        "additions to the fast search's scan, each after looking at misses and measured on "
        "all five sets at once: the box's top edge gamma = 4 (plant 49 of seed 41, a pocket "
        "just beyond it), the jerk limit's line beyond the box (plant 28 of seed 41) and the "
        'two rows above gamma = 1 (plants 24 and 45 of seed 31, 2 of seed 37); then the last '
        "walk's reach in gamma growing with gamma (plants 17 and 31 of seed 37). Both sides use "
        'the same exact evaluation '
        '(closed-form ringing, checked against `core.beam` to 1e-10 s; the band worst case '
        'against 100k- and 200k-point sweeps to 1e-6). Tuning times: each plant tuned %d times '
        'from scratch (the cache cleared) after one warm-up call on the same plant, wall clock '
        'in this process, over all %d plants; "first" is what a goal waits, interruptions of '
        'this shared machine included, and "least" the cost of the tuner itself.'
        % (result['repeats'], pooled(result, 'ratios').size), '',
        tables(result), '',
        '![tuner against the brute force per plant, and the tuning times](img/%s)' % PLOT.name,
        '', ' '.join(per_set), '',
        ('More than 0.1 %% above the brute force (fast: the default; thorough: '
         "`search='thorough'`, parameter `robust_search`): %s. The target is not met on new "
         'plants.' % '; '.join(verdict)) if verdict else '', '',
        _below_line(result), '',
    ] + then_and_now_lines(result) + fragility_lines(result) + [
        'Two-mode plant: "worst, each mode" judges the ringing of each mode on its own over its '
        '+-5 % band (what `robust` minimises and `dual` is ranked by, as for an XY stage with '
        'one mode per axis); "summed tip" adds the exact responses of both modes, at the model '
        'frequencies and at the worst of a 9 x 9 grid of true frequency pairs.', '',
        'Command: `.venv/bin/python benchmarks/robust_tuning.py`',
    ]
    return '\n'.join(lines)


def main(argv=None):
    """Run the benchmark and print the tables (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--recompute', action='store_true', help='run the brute force again')
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--markdown', action='store_true', help='print the document section')
    ap.add_argument('--png', metavar='FILE', help='also draw the ratios and tuning times')
    args = ap.parse_args(argv)
    result = run(args.recompute)
    if args.png:
        plot(result, args.png)
    if args.json:
        sets = [{k: v for k, v in s.items() if k != 'rows'} for s in _sets(result)]
        json.dump(dict(result, sets=sets,
                       timing_us=percentiles(pooled(result, 'tune_ms') * 1e3)), sys.stdout)
    elif args.markdown:
        print(describe(result))
    else:
        print(tables(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
