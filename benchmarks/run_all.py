"""
Run every benchmark and regenerate ``docs/BENCHMARKS.md`` (tables and plots) from the run.

Nothing in the document is typed by hand: the tables, the figures quoted in the text and the
machine description all come from this run.  Run::

    .venv/bin/python benchmarks/run_all.py                    # full run, rewrites the document
    .venv/bin/python benchmarks/run_all.py --smoke --out /tmp/B.md   # seconds, for the tests
"""

import argparse
import datetime
import json
import math
import os
from pathlib import Path
import sys
import time

from ascurve_ros.core.profile import plan_move
import band_shape
from bench_util import cpu_model, machine, PAPER, ROOT, RuckigMove
import cpu_load
import numpy as np
import planning_cost
import robust_tuning
import settling
import streaming
import xy_nodes
import xy_stage

DOC = ROOT / 'docs' / 'BENCHMARKS.md'

#: Settings of a full run and of a smoke run (the tests use the smoke one).
FULL = {'span': 0.2, 'step': 0.001, 'goals': 5000, 'stream_seconds': 20.0, 'cpu_seconds': 20.0}
SMOKE = {'span': 0.1, 'step': 0.05, 'goals': 200, 'stream_seconds': 2.0, 'cpu_seconds': 3.0}


def _machine_table(info):
    """
    Format the machine description.

    Parameters
    ----------
    info : dict
        Output of :func:`bench_util.machine`.

    Returns
    -------
    str
        A markdown list.

    """
    return '\n'.join('- %s: %s' % (k, v) for k, v in info.items())


def _headline(sres):
    """
    Summarise the settling run in one sentence (figures from the run).

    Parameters
    ----------
    sres : dict
        Output of :func:`settling.run`.

    Returns
    -------
    str
        Sentence naming the best worst case and the crater/S-curve comparison.

    """
    rows = {r['name']: r for r in sres['rows']}
    best = min(sres['rows'], key=lambda r: r['worst_s'])
    pct = int(round(100 * sres['band']))
    text = ('Best worst case over +-%d %% of fn error: %s, settled %.3f s after the start '
            '(%.3f x the rigid-body limit %.4f s).'
            % (pct, best['name'], best['worst_s'], best['worst_ratio'], sres['rigid_limit_s']))
    limited = [r for r in sres['rows'] if r['peak_jerk'] <= PAPER.jmax * (1 + 1e-9)]
    if limited and best not in limited:
        lb = min(limited, key=lambda r: r['worst_s'])
        text += (' Among the profiles within the jerk limit %.0f m/s^3: %s, %.3f s (%.3f x).'
                 % (PAPER.jmax, lb['name'], lb['worst_s'], lb['worst_ratio']))
    crater, scurve = rows.get('crater (paper)'), rows.get('S-curve (0.5, 1)')
    if crater and scurve:
        gain = 100.0 * (1.0 - crater['at']['+0'] / scurve['at']['+0'])
        text += (" At the exact fn the crater settles at %.3f s against the S-curve's %.3f s "
                 '(%.1f %% sooner; the paper measured 28.7 %% on hardware).'
                 % (crater['at']['+0'], scurve['at']['+0'], gain))
    return text


def _settling_intro(sres, settings):
    """
    Describe the settling benchmark's setup (figures from the run's settings).

    Parameters
    ----------
    sres : dict
        Output of :func:`settling.run`.
    settings : dict
        Run settings.

    Returns
    -------
    str
        A paragraph.

    """
    s = PAPER
    band = int(round(100 * sres['band']))
    count, sub = sres['refine']
    return (
        'Move 0 -> %.2f m, vmax %.2f m/s, amax %.1f m/s^2, beam damping %.3f, settling band '
        "+-%.2f m/s^2 on the tip's relative acceleration. Every profile is planned (or "
        'shaped) for the *model* fn = %.2f Hz and evaluated on the exact damped beam model '
        '(`core.beam.settling`) with the *true* fn swept over +-%d %% in steps of %.2f %%. '
        '"Settled at" is counted from the start of the move: the later of the end of the '
        'motion and the last instant the tip acceleration reaches the band. The worst case is '
        'the maximum over the grid within +-%d %%, refined on a %d times finer grid around '
        'the %d largest values (the instant jumps with fn by half periods of the ringing). '
        'The rigid-body limit is d/vmax + vmax/amax = %.4f s. Ruckig runs at jerk %.0f '
        "m/s^3 (the S-curve's); its trajectory is read exactly from its phases "
        '(`Trajectory.profiles`), so no sampling error enters. The shapers use the model fn '
        'and damping; a shaped move is the sum of delayed, scaled copies of its base move '
        '(`core.shapers.shape`), evaluated exactly like a planned one.'
        % (s.distance, s.vmax, s.amax, s.zeta, s.tolerance, s.fn_model,
           int(round(100 * settings['span'])), 100 * settings['step'], band, sub, count,
           s.rigid_limit, s.jmax))


def _notes(sres, pres):
    """
    List what the reader should know about the table, each fact computed in this run.

    Parameters
    ----------
    sres : dict
        Result of the settling run.
    pres : dict or None
        Result of the planning-cost run of the same run (None: section 1 regenerated alone).

    Returns
    -------
    str
        A markdown list.

    """
    rk = RuckigMove(0.0, PAPER.distance, PAPER.vmax, PAPER.amax, PAPER.jmax).motion()
    sc = plan_move(0.0, PAPER.distance, vmax=PAPER.vmax, amax=PAPER.amax, beta=0.5, gamma=1.0)
    t = np.linspace(0.0, max(rk.duration, sc.duration), 20001)
    dp = float(np.max(np.abs(rk.sample(t)[0] - sc.sample(t)[0])))
    notes = ["- At these limits Ruckig's time-optimal trajectory is the S-curve (0.5, 1): "
             'largest position difference %.1e m over the move, so their rows agree.' % dp]
    steps = [r['name'] for r in sres['rows'] if math.isinf(r['peak_jerk'])]
    if steps:
        notes.append('- Infinite peak jerk (acceleration steps, not realisable by a jerk-limited '
                     'drive): %s.' % ', '.join(steps))
    robust = [r for r in pres['rows'] if 'robust' in r['name']] if pres is not None else []
    if pres is None:
        notes.append("- The robust tuning's cost per goal: sections 2 and 5.")
    if robust:
        notes.append('- The robust tuning searches per goal: median %.1f ms, p99 %.1f ms for '
                     "tune + plan on the paper's plant in this run (section 2)."
                     % (robust[0]['p50'] / 1e3, robust[0]['p99'] / 1e3))
    if len(robust) > 1:
        notes.append('- On %d seeded random plants (benchmarks/robust_reference.py): median '
                     '%.1f ms, p99 %.1f ms, max %.1f ms per goal.'
                     % (robust[1]['n'], robust[1]['p50'] / 1e3, robust[1]['p99'] / 1e3,
                        robust[1]['max'] / 1e3))
    return '\n'.join(notes)


def settling_section(sres, settings, note=None, pres=None):
    """Return the lines of section 1 (its figure: ``settings['settling_plot']``)."""
    return ["## 1. Settling on the paper's plant", ''] + ([note, ''] if note else []) + [
        _settling_intro(sres, settings), '',
        _headline(sres), '',
        settling.table(sres), '',
        _notes(sres, pres), '',
        'The shapers, designed for the model fn %.2f Hz and damping %.3f (residual and '
        'band widths from `core.shapers`; the published undamped 5 %% widths are 0.064, '
        '0.287 and 0.399):' % (PAPER.fn_model, PAPER.zeta), '',
        settling.shaper_table(), '',
        '![settling instant against fn error](%s)' % settings['settling_plot'], '',
        'Command: `.venv/bin/python benchmarks/settling.py --span %g --step %g`'
        % (settings['span'], settings['step']), '']


def run_settling(settings, img, quiet=True):
    """Run section 1's benchmark and draw its two figures (``img``: the first one's path)."""
    sres = settling.run(span=settings['span'], step=settings['step'], quiet=quiet)
    settling.plot(sres, img)
    settling.plot_focus(sres, img.with_name(img.name.replace('settling_vs_fn_error',
                                                             'robust_crater_zvd')))
    return sres


def planning_section(pres, settings, note=None):
    """Return the lines of section 2 (planning cost)."""
    return ['## 2. Planning cost', ''] + ([note, ''] if note else []) + [
        'Microseconds per call on the same move, timed one call at a time and interleaved, in '
        "one process (%d goals); the robust tuner's compiled kernels are loaded before the "
        'timing, as profile_server does at start. The random plants are those of section 5 '
        "(seed 13, the tuner's development set, seeds 29 and 31, and seeds 37 and 41, new), "
        'one goal each after a warm-up call, with the fast search (the default) '
        'and then the thorough '
        "one. Ruckig's `calculate()` on the same goal shows how fast the machine was in this "
        'run.' % settings['goals'], '',
        planning_cost.table(pres), '',
        'Command: `.venv/bin/python benchmarks/planning_cost.py --goals %d`' % settings['goals'],
        '']


def streaming_section(stres, settings, note=None):
    """Return the lines of section 3 (streaming through DDS)."""
    out = ['## 3. Streaming through DDS', ''] + ([note, ''] if note else [])
    if stres is None:
        return out + ['Not measured in this run: %s.'
                      % settings.get('streaming_skipped', 'skipped'), '']
    return out + [streaming.describe(stres), '', streaming.table(stres), '',
                  'Command: `.venv/bin/python benchmarks/streaming.py --seconds %g`'
                  % settings['stream_seconds'], '']


def cpu_section(cres, settings, note=None):
    """Return the lines of section 4 (CPU per node)."""
    out = ['## 4. CPU per node, against a bare rclpy chain', ''] + ([note, ''] if note else [])
    if cres is None:
        return out + ['Not measured in this run: %s.' % settings.get('cpu_skipped', 'skipped'),
                      '']
    out += [cpu_load.describe(cres), '', cpu_load.table(cres), '']
    if 'profile' in cres:
        out += [cpu_load.describe_profile(cres), '', cpu_load.profile_table(cres), '']
    return out + ['Command: `.venv/bin/python benchmarks/cpu_load.py --seconds %g%s`'
                  % (settings['cpu_seconds'], ' --profile' if 'profile' in cres else ''), '']


def robust_section(rres, settings, note=None):
    """Return the lines of section 5 (robust tuning against the brute force)."""
    return (['## 5. Robust tuning against the exact brute force', '']
            + ([note, ''] if note else []) + [robust_tuning.describe(rres), ''])


def run_xy(settings, quiet=True, plot=True):
    """
    Run the XY benchmarks: offline (``xy_stage``) and, unless skipped, through the nodes.

    Parameters
    ----------
    settings : dict
        Run settings; ``xy_nodes_skipped`` is set when the nodes part does not run.
    quiet : bool
        No progress lines.
    plot : bool
        Write ``docs/img/xy_stage_tips.png`` (off for a smoke run).

    Returns
    -------
    dict
        ``{'offline': xy_stage.run(), 'nodes': xy_nodes.run() or None}``.

    """
    args = argparse.Namespace(no_plot=not plot, quiet=quiet)
    res = {'offline': xy_stage.run(args), 'nodes': None}
    if settings.get('skip_streaming'):
        settings['xy_nodes_skipped'] = '--skip-streaming was given'
        return res
    try:
        res['nodes'] = xy_nodes.run(args)
    except xy_nodes.NodesUnavailable as exc:
        settings['xy_nodes_skipped'] = str(exc)
    return res


def xy_section(xres, settings, note=None):
    """Return the lines of section 6 (the XY stage: synchronized moves of two axes)."""
    out = ['## 6. XY stage: synchronized moves of two axes, each with its beam', '']
    out += ([note, ''] if note else [])
    if xres is None:
        return out + ['Not measured in this run.', '']
    off = xres['offline']
    out += [('The diagonal of issue 14: %g m along X and %g m along Y together, both axes %g '
             'm/s, %g m/s^2, %g m/s^3, X beam %g Hz, Y beam %g Hz, damping %g, tolerance '
             "+-%g m/s^2 on each tip's relative acceleration. Each case is one straight path "
             "scaled per axis (`core.multiaxis`), except Ruckig's time synchronization; each "
             'move is streamed at 333 Hz through the two-axis plant (`core.plant.'
             'MultiAxisPlant`) and measured per axis as the monitor does '
             '(`core.measure.observe_axes`), then again with both beams %d %% softer than the '
             'model. Below, the same diagonal through the three nodes as processes over DDS '
             '(`benchmarks/xy_nodes.py`, `config/xy_stage.yaml`).'
             % (xy_stage.TARGET[0], xy_stage.TARGET[1], xy_stage.VMAX, xy_stage.AMAX,
                xy_stage.JMAX, xy_stage.MODEL_HZ[0], xy_stage.MODEL_HZ[1], xy_stage.ZETA,
                xy_stage.TOL, int(round(100 * (1 - xy_stage.SOFTER))))), '']
    for text in xy_stage.texts(off):
        out += [text, '']
    if off.get('plot'):
        out += ['![X and Y tip vibration of the XY move](img/%s)'
                % Path(off['plot']).name, '']
    out += ['Command: `.venv/bin/python benchmarks/xy_stage.py`', '']
    nodes = xres.get('nodes')
    if nodes is None:
        out += ['Through the nodes: not measured in this run (%s).'
                % settings.get('xy_nodes_skipped', 'skipped'), '']
    else:
        codes = ', '.join('%s %s' % kv for kv in sorted(nodes['exit_codes'].items()))
        out += xy_nodes.texts(nodes) + ['', 'Exit codes of the nodes: %s. Command: '
                                        '`.venv/bin/python benchmarks/xy_nodes.py`' % codes, '']
    return out


def band_section(bres, settings, note=None):
    """Return the lines of section 7 (a finite-jerk shape against ZVD on a trapezoid)."""
    out = ['## 7. Finite jerk against ZVD: the band-robust shape', '']
    out += ([note, ''] if note else [])
    if bres is None:
        return out + ['Not measured in this run (%s).'
                      % settings.get('band_skipped', 'skipped'), '']
    return out + [band_shape.describe(bres), '', band_shape.table(bres), '',
                  band_shape.PLANTS_TEXT, '', band_shape.plants_table(bres['plants']), '',
                  'Command: `.venv/bin/python benchmarks/band_shape.py`', '']


#: Sections ``--only`` can regenerate alone: name -> (heading number, builder).
SECTIONS = {'settling': (1, settling_section), 'planning': (2, planning_section),
            'streaming': (3, streaming_section), 'cpu': (4, cpu_section),
            'robust': (5, robust_section), 'xy': (6, xy_section), 'band': (7, band_section)}


def replace_sections(text, blocks):
    """
    Put regenerated sections into an existing document, keeping every other section as it is.

    Parameters
    ----------
    text : str
        The document.
    blocks : dict
        Heading number -> the section's lines (starting with its ``## N.`` heading).

    Returns
    -------
    str
        The document with each section replaced, or inserted before the first section with a
        larger number (at the end when there is none).

    """
    lines = text.rstrip('\n').split('\n')
    for number, block in sorted(blocks.items()):
        heads = [(i, int(ln[3:].split('.')[0])) for i, ln in enumerate(lines)
                 if ln.startswith('## ') and ln[3:4].isdigit()]
        mine = [i for i, n in heads if n == number]
        if mine:
            start = mine[0]
            after = [i for i, _ in heads if i > start]
            end = after[0] if after else len(lines)
        else:
            later = [i for i, n in heads if n > number]
            start = end = later[0] if later else len(lines)
            if not later and lines[-1]:
                lines.append('')
                start = end = len(lines)
        lines[start:end] = list(block)
    return '\n'.join(lines)


def build_document(sres, pres, stres, info, settings, elapsed_s, smoke, cres=None,
                   rres=None, xres=None, bres=None):
    """
    Assemble the benchmark document.

    Parameters
    ----------
    sres, pres : dict
        Results of the settling and planning-cost runs.
    stres : dict or None
        Result of the streaming run, or None when it was skipped (with the reason in
        ``settings['streaming_skipped']``).
    cres : dict or None
        Result of the CPU run, or None when it was skipped (``settings['cpu_skipped']``).
    rres : dict or None
        Result of ``robust_tuning.run()`` (skipped in a smoke run).
    xres : dict or None
        Result of :func:`run_xy`.
    bres : dict or None
        Result of ``band_shape.run()`` (skipped in a smoke run).
    info : dict
        Machine description.
    settings : dict
        Run settings (``settling_plot``: section 1's figure, relative to the document).
    elapsed_s : float
        Wall time of the whole run.
    smoke : bool
        Whether this was a smoke run.

    Returns
    -------
    str
        Markdown text.

    """
    out = ['# Benchmarks', '',
           '<!-- Generated by benchmarks/run_all.py; do not edit by hand, re-run it. -->', '',
           'Measured %s UTC in %.0f s%s.'
           % (datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M'),
              elapsed_s, ' (smoke settings: coarse grid, few samples)' if smoke else ''),
           'Regenerate everything: `.venv/bin/python benchmarks/run_all.py`.', '',
           '## Machine', '', _machine_table(info), '',
           ] + settling_section(sres, settings, pres=pres) + planning_section(
               pres, settings) + streaming_section(stres, settings) + cpu_section(cres, settings)
    if rres is not None:
        out += robust_section(rres, settings)
    if xres is not None:
        out += xy_section(xres, settings)
    out += band_section(bres, settings)
    return '\n'.join(out)


def main(argv=None):
    """
    Run the benchmarks and write the document.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.

    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--smoke', action='store_true', help='a few cases only (seconds)')
    ap.add_argument('--out', default=str(DOC), help='markdown file to write')
    ap.add_argument('--skip-streaming', action='store_true',
                    help='no DDS parts (streaming, CPU)')
    ap.add_argument('--json', default='', help='also write the raw results to this file')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    ap.add_argument('--only', default='',
                    help='regenerate only these sections of the existing document (comma '
                    'separated: %s), keeping the others as they are' % ', '.join(SECTIONS))
    args = ap.parse_args(argv)
    settings = dict(SMOKE if args.smoke else FULL)
    # Section 1's figure, relative to the document.
    settings['settling_plot'] = 'img/settling_vs_fn_error%s.png' % ('_smoke' if args.smoke else '')
    out = Path(args.out)
    if args.only:
        return only(args, settings, out)
    img = out.parent / settings['settling_plot']
    info = machine()
    t0 = time.monotonic()
    sres = run_settling(settings, img, quiet=args.quiet)
    pres = planning_cost.run(goals=settings['goals'], quiet=args.quiet)
    stres = None
    if args.skip_streaming:
        settings['streaming_skipped'] = '--skip-streaming was given'
    else:
        try:
            stres = streaming.run(seconds=settings['stream_seconds'], quiet=args.quiet)
        except streaming.StreamingUnavailable as exc:
            settings['streaming_skipped'] = str(exc)
    cres = None
    if args.skip_streaming:
        settings['cpu_skipped'] = '--skip-streaming was given'
    else:
        try:
            cres = cpu_load.run(seconds=settings['cpu_seconds'], do_profile=not args.smoke,
                                quiet=args.quiet)
        except cpu_load.CpuUnavailable as exc:
            settings['cpu_skipped'] = str(exc)
    rres = None if args.smoke else robust_tuning.run()
    if rres is not None:
        robust_tuning.plot(rres, out.parent / 'img' / robust_tuning.PLOT.name)
    settings['skip_streaming'] = args.skip_streaming
    xres = run_xy(settings, quiet=args.quiet, plot=not args.smoke)
    bres = None
    if args.smoke:
        settings['band_skipped'] = 'a smoke run; `--only band` measures it'
    else:
        bres = band_shape.run(quiet=args.quiet)
    text = build_document(sres, pres, stres, info, settings,
                          time.monotonic() - t0, args.smoke,
                          cres, rres, xres, bres)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + '\n')
    if args.json:
        Path(args.json).write_text(json.dumps(
            {'settling': sres, 'planning': pres, 'streaming': stres, 'cpu': cres,
             'robust': rres, 'xy': xres, 'band': bres, 'settings': settings,
             'machine': info}, default=str))
    print('wrote %s and %s' % (out, img))
    return 0


def only(args, settings, out):
    """Regenerate the sections named by ``--only`` in the existing document ``out``."""
    names = [n.strip() for n in args.only.split(',') if n.strip()]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown or not out.exists():
        why = ('unknown section(s) %s; choose from %s' % (', '.join(unknown), ', '.join(SECTIONS))
               if unknown else '%s does not exist' % out)
        print('run_all.py: error: %s' % why, file=sys.stderr)
        return 2
    blocks, results = {}, {}
    for name in names:
        load = '%.2f / %.2f / %.2f' % os.getloadavg()
        t0 = time.monotonic()
        result = None
        try:
            if name == 'settling':
                result = run_settling(settings, out.parent / settings['settling_plot'],
                                      quiet=args.quiet)
            elif name == 'planning':
                result = planning_cost.run(goals=settings['goals'], quiet=args.quiet)
            elif name == 'streaming':
                result = streaming.run(seconds=settings['stream_seconds'], quiet=args.quiet)
            elif name == 'robust':
                result = robust_tuning.run()
                robust_tuning.plot(result, out.parent / 'img' / robust_tuning.PLOT.name)
            elif name == 'xy':
                result = run_xy(settings, quiet=args.quiet, plot=not args.smoke)
            elif name == 'band':
                result = band_shape.run(quiet=args.quiet)
            else:
                result = cpu_load.run(seconds=settings['cpu_seconds'], do_profile=not args.smoke,
                                      quiet=args.quiet)
        except (streaming.StreamingUnavailable, cpu_load.CpuUnavailable) as exc:
            settings['%s_skipped' % name] = str(exc)
        # The machine may not be the one of the header (machines of the same kind differ).
        note = ('Measured %s UTC in %.0f s on its own (`run_all.py --only %s`, cpu %s), load '
                'average (1/5/15 min) at its start %s.'
                % (datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M'),
                   time.monotonic() - t0, name, cpu_model(), load))
        number, build = SECTIONS[name]
        blocks[number] = build(result, settings, note)
        results[name] = result
    out.write_text(replace_sections(out.read_text(), blocks) + '\n')
    if args.json:
        Path(args.json).write_text(json.dumps({'sections': results, 'settings': settings},
                                              default=str))
    print('wrote %s (sections %s)' % (out, ', '.join(names)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
