"""
XY benchmark: a synchronized diagonal move of two axes, each carrying its own beam.

The case of issue 14: 0.2 m along X and 0.1 m along Y at the same time, both axes limited to
0.14 m/s, 1.4 m/s^2 and 28 m/s^3, the X beam at 15.87 Hz and the Y beam at 12.5 Hz, zeta
0.015, tolerance 0.1 m/s^2 on each tip's relative acceleration.  Every case is one straight
path scaled per axis (``core.multiaxis``), except Ruckig's time synchronization, which is not
straight.  Each move is streamed at 333 Hz through the two-axis plant (``core.plant.
MultiAxisPlant``, an ideal stage per axis) and measured as the monitor does
(``core.measure.observe_axes``): per axis the settling instant from the start, the move
settled when both axes are.  The same is run with both beams 10 % softer than the model
(14.28 Hz and 11.25 Hz, the paper's extra mass on each axis).

Cases: the S-curve (0.5, 1); X's crater applied to the whole path; Y's crater likewise; the
``dual`` tuning (C2 on one beam, C1 on the other); ``robust`` over both beams (band 0, and
band 0.1 for the softer plant); Ruckig 0.19 with phase synchronization (a straight line) and
with its default time synchronization.  Run::

    .venv/bin/python benchmarks/xy_stage.py            # tables, figure docs/img/xy_stage_tips.png
    .venv/bin/python benchmarks/xy_stage.py --json
"""

import math
from pathlib import Path
import sys
import time

from ascurve_ros.cli.output import markdown_table
from ascurve_ros.core.measure import observe_axes
from ascurve_ros.core.multiaxis import plan_sync_move, predict_axes, tune_sync_move
from ascurve_ros.core.plant import MultiAxisPlant
from ascurve_ros.core.tuning import tune_crater
from ascurve_ros.plots.figures import new_figure, save_figure
from bench_util import bench_main, ROOT, ruckig_module, ruckig_version
import numpy as np

PLOT = ROOT / 'docs' / 'img' / 'xy_stage_tips.png'
START, TARGET = (0.0, 0.0), (0.2, 0.1)
VMAX, AMAX, JMAX = 0.14, 1.4, 28.0
MODEL_HZ = (15.87, 12.5)
ZETA = 0.015
TOL = 0.1
DT = 1.0 / 333.0
#: True frequencies of the second plant, relative to the model.
SOFTER = 0.9
#: Observation after the end of the motion [s].
AFTER_S = 4.0
LIMITS = {'vmax': [VMAX, VMAX], 'amax': [AMAX, AMAX], 'jmax': [JMAX, JMAX]}


def _joint_modes(band=0.0):
    return [[(f, ZETA, band)] for f in MODEL_HZ]


class _Samples:
    """A motion of both axes as a callable ``t -> (p, v, a)`` rows, with its duration."""

    def __init__(self, label, duration, sample, shape=None, straight=True):
        self.label, self.duration, self.sample = label, duration, sample
        self.shape, self.straight = shape, straight


def _as_curve(label, move):
    return _Samples(label, move.duration, lambda t: move.sample(t)[:3],
                    shape=(move.path.beta, move.path.gamma))


def _ruckig(sync):
    rk = ruckig_module()
    otg, inp, traj = rk.Ruckig(2), rk.InputParameter(2), rk.Trajectory(2)
    inp.current_position, inp.target_position = list(START), list(TARGET)
    inp.max_velocity, inp.max_acceleration = [VMAX] * 2, [AMAX] * 2
    inp.max_jerk = [JMAX] * 2
    inp.synchronization = getattr(rk.Synchronization, sync)
    if otg.calculate(inp, traj) != rk.Result.Working:
        raise RuntimeError('ruckig calculate() failed')

    def sample(t):
        rows = [traj.at_time(min(float(x), traj.duration)) for x in np.atleast_1d(t)]
        return tuple(np.array([r[k] for r in rows]) for k in range(3))
    return _Samples('Ruckig %s sync' % sync.lower(), traj.duration, sample,
                    straight=sync == 'Phase')


def cases():
    """Return the motions of the benchmark, in table order, with the tuning time [ms]."""
    out = []
    scurve = plan_sync_move(START, TARGET, beta=0.5, gamma=1.0, **LIMITS)
    out.append((_as_curve('S-curve (0.5, 1)', scurve), 0.0))
    tau = scurve.limits.tau_m
    for axis, f in zip('XY', MODEL_HZ):
        c = tune_crater(f, 1.0, 1.0 / tau)  # the crater for the path's tau_m
        move = plan_sync_move(START, TARGET, beta=c.beta, gamma=c.gamma, **LIMITS)
        out.append((_as_curve('%s crater (%.4g Hz) on the path' % (axis, f), move), 0.0))
    for tuning, band in (('dual', 0.0), ('robust', 0.0), ('robust', 0.1)):
        t0 = time.perf_counter()
        plan = tune_sync_move(START, TARGET, joint_modes=_joint_modes(band), tuning=tuning,
                              tol=TOL, **LIMITS)
        ms = (time.perf_counter() - t0) * 1e3
        label = '%s, both beams%s' % (tuning, ', band 0.1' if band else '')
        out.append((_as_curve(label, plan.move), ms))
    out.append((_ruckig('Phase'), 0.0))
    out.append((_ruckig('Time'), 0.0))
    return out


def simulate(motion, ratio):
    """Stream a motion at 333 Hz through the XY plant; return ``(t, tips, observation)``."""
    n = int(math.ceil((motion.duration + AFTER_S) / DT))
    t = np.arange(n + 1) * DT
    p, v, a = motion.sample(t)
    plant = MultiAxisPlant([[(f * ratio, ZETA)] for f in MODEL_HZ], DT)
    tips = np.vstack([plant.place(p[0], v[0], a[0]), plant.simulate(p[1:], v[1:], a[1:])])
    stamps = np.round(t * 1e9).astype(np.int64)
    obs = observe_axes(stamps, tips, 0, int(round(motion.duration * 1e9)), TOL,
                       names=['x', 'y'], amax=[AMAX, AMAX])
    return t, tips, obs


def run(args=None):
    """Run every case on the model plant and on the softer one."""
    rows = []
    traces = {}
    for motion, ms in cases():
        row = {'name': motion.label, 'duration_s': motion.duration, 'shape': motion.shape,
               'straight': motion.straight, 'tuning_ms': ms}
        for key, ratio in (('model', 1.0), ('softer', SOFTER)):
            t, tips, obs = simulate(motion, ratio)
            if not obs.complete:
                raise RuntimeError('%s: %s' % (motion.label, obs.reason))
            row[key] = {
                'x_settled_at_s': obs.axes[0].metrics['settled_at_s'],
                'y_settled_at_s': obs.axes[1].metrics['settled_at_s'],
                'settled_at_s': max(motion.duration, obs.metrics['settled_at_s']),
                'settled': obs.metrics['settled'],
                'x_residual_peak': obs.axes[0].metrics['residual_peak'],
                'y_residual_peak': obs.axes[1].metrics['residual_peak'],
            }
            if key == 'model':
                traces[motion.label] = (t, tips, motion.duration)
        rows.append(row)
    # The exact prediction beside the sampled measurement, for the AS-curves.
    for r in rows:
        if r['shape'] is None:
            continue
        move = plan_sync_move(START, TARGET, beta=r['shape'][0], gamma=r['shape'][1],
                              **LIMITS)
        for key, ratio in (('model', 1.0), ('softer', SOFTER)):
            modes = [[(f * ratio, ZETA)] for f in MODEL_HZ]
            r[key]['exact_settled_at_s'] = [p.settled_at_s for p in predict_axes(move, modes,
                                                                                 TOL)]
    base = rows[0]
    for r in rows:
        for key in ('model', 'softer'):
            r[key]['vs_scurve'] = r[key]['settled_at_s'] / base[key]['settled_at_s']
    plot = None
    if not (args is not None and getattr(args, 'no_plot', False)):
        plot = str(_figure(traces, [r['name'] for r in rows]))
    return {'rows': rows, 'ruckig': ruckig_version(),
            'plot': plot, 'dt': DT, 'tolerance': TOL, 'model_hz': MODEL_HZ,
            'softer_ratio': SOFTER}


FIGURE_CASES = ('S-curve (0.5, 1)', 'X crater (15.87 Hz) on the path', 'robust, both beams',
                'Ruckig phase sync')


def _figure(traces, names):
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    styles = (('#aaaaaa', 2.6, '-'), ('#1f77b4', 0.9, '-'), ('#d62728', 1.1, '-'),
              ('#2ca02c', 0.8, '--'))
    for name, (color, lw, ls) in zip(FIGURE_CASES, styles):
        t, tips, duration = traces[name]
        for k, ax in enumerate(axes):
            ax.plot(t, tips[:, k], color=color, lw=lw, ls=ls, label=name)
            ax.axvline(duration, color=color, lw=0.6, ls=':')
    for k, (ax, axis, f) in enumerate(zip(axes, 'XY', MODEL_HZ)):
        ax.axhspan(-TOL, TOL, color='#dddddd', zorder=0)
        ax.set_ylabel('%s tip acc. [m/s$^2$]' % axis)
        ax.set_title('%s axis (%.4g m, beam %.4g Hz)' % (axis, TARGET[k], f), fontsize=9)
        ax.set_xlim(0.0, 3.2)
    axes[0].legend(fontsize=7, loc='upper right')
    axes[1].set_xlabel('time from the start of the move [s] (dotted: end of each motion)')
    fig.suptitle('XY diagonal 0.2 m x 0.1 m, tolerance +-%.1f m/s$^2$' % TOL, fontsize=10)
    PLOT.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, PLOT)
    return PLOT


def texts(res):
    """Return the tables as text blocks."""
    out = []
    for key, title in (('model', 'beams at the model frequencies (15.87 Hz, 12.5 Hz)'),
                       ('softer', 'beams 10 %% softer than the model (%.2f Hz, %.4g Hz)'
                        % (MODEL_HZ[0] * SOFTER, MODEL_HZ[1] * SOFTER))):
        head = ['case', 'beta, gamma', 'motion [s]', 'X settled [s]', 'Y settled [s]',
                'move settled [s]', 'vs S-curve', 'exact X, Y [s]']
        body = []
        for r in res['rows']:
            m = r[key]
            shape = 'straight' if r['straight'] else 'not straight'
            if r['shape']:
                shape = '%.3f, %.3f' % r['shape']
            body.append([r['name'], shape, '%.3f' % r['duration_s'],
                         '%.3f' % m['x_settled_at_s'], '%.3f' % m['y_settled_at_s'],
                         '%.3f' % m['settled_at_s'] + ('' if m['settled'] else ' (not)'),
                         '%.3f' % m['vs_scurve'],
                         '%.3f, %.3f' % tuple(m['exact_settled_at_s'])
                         if 'exact_settled_at_s' in m else ''])
        out.append('XY stage, %s; settling instants from the start of the move:\n\n%s'
                   % (title, markdown_table(head, body)))
    plot = res['plot']
    if plot and Path(plot).is_relative_to(ROOT):
        plot = str(Path(plot).relative_to(ROOT))
    out.append('Settled: the last 333 Hz sample outside the band (as vibration_monitor '
               'measures it); exact: core.multiaxis.predict_axes (the continuous-time instant, '
               'which also counts a ring that touches the band between two samples). Ruckig %s.'
               % res['ruckig'] + (' Figure: %s' % plot if plot else ''))
    return out


def _arguments(ap):
    ap.add_argument('--no-plot', action='store_true', help='do not write the figure')


def main(argv=None):
    """Run the XY benchmark from the command line."""
    return bench_main(argv, __doc__.strip().splitlines()[0], _arguments, run, texts)


if __name__ == '__main__':
    sys.exit(main())
