"""
Time traces of moves, like the paper's Fig. 12 and 13: base acceleration and tip vibration.

One panel, :func:`draw_panel`, draws a case: the commanded base acceleration, the tip's
relative acceleration of each run with the tolerance band, the commanded end and the settling
instants.  ``ascurve demo`` lays one panel per case out in rows (:func:`traces_figure`);
``ascurve analyze --png`` draws one figure per recorded move (:func:`plot_move`).  Figures are
Agg-canvas matplotlib figures (:func:`ascurve_ros.plots.figures.new_figure`), no pyplot.
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .figures import new_figure, save_figure

_STYLES = ('-', '--', ':', '-.')
_COLORS = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd')


@dataclass(frozen=True)
class Trace:
    """
    One measured move.

    Attributes
    ----------
    case : str
        Case label, e.g. ``'crater (0.5, 1.26)'`` (runs with the same label share a panel).
    run : str
        Run label within the case, e.g. ``'true fn 14.28 Hz'``.
    t_base, base_acc : numpy.ndarray
        Commanded base acceleration against time from the move's start [s, m/s^2].
    t_tip, tip_acc : numpy.ndarray
        Tip acceleration relative to the base against time from the start [s, m/s^2].
    duration : float
        Commanded duration of the move [s].
    settled_at : float or None
        Settling instant from the start [s] (None: not settled).
    tolerance : float
        Settling band [m/s^2].

    """

    case: str
    run: str
    t_base: np.ndarray
    base_acc: np.ndarray
    t_tip: np.ndarray
    tip_acc: np.ndarray
    duration: float
    settled_at: Optional[float]
    tolerance: float = 0.1


def draw_panel(ax_base, ax_tip, runs, t_min=0.0, t_max=None, every_base=False):
    """
    Draw one case: base acceleration on ``ax_base``, tip vibration of every run on ``ax_tip``.

    Parameters
    ----------
    ax_base, ax_tip : matplotlib.axes.Axes
        The two axes of the panel.
    runs : sequence of Trace
        Runs of one case (the base acceleration of the first is drawn).
    t_min, t_max : float, optional
        Time axis limits [s] (``t_max`` default: the longest trace).
    every_base : bool
        Draw every run's base acceleration, each in its run's colour and labelled with the
        run (the joints of a move of several), instead of the first run's alone.

    """
    if t_max is None:
        t_max = max(float(t.t_tip[-1]) if len(t.t_tip) else t.duration for t in runs)
    for i, tr in enumerate(runs):
        color, style = _COLORS[i % len(_COLORS)], _STYLES[i % len(_STYLES)]
        if every_base:
            ax_base.plot(tr.t_base, tr.base_acc, color=color, ls=style, lw=1.1,
                         label=tr.run.replace(' tip (relative)', ''))
        elif i == 0:
            ax_base.plot(tr.t_base, tr.base_acc, color='black', lw=1.2)
        ax_tip.plot(tr.t_tip, tr.tip_acc, color=color, ls=style, lw=0.9, label=tr.run)
        if tr.settled_at is not None:
            ax_tip.axvline(tr.settled_at, color=color, ls=style, lw=1.0, alpha=0.8)
            ax_tip.annotate('settled %.2f s' % tr.settled_at, (tr.settled_at, 0.0),
                            xycoords=('data', 'axes fraction'), xytext=(3, 4 + 11 * i),
                            textcoords='offset points', color=color, fontsize=8,
                            bbox={'boxstyle': 'square,pad=0.1', 'fc': 'white', 'ec': 'none',
                                  'alpha': 0.8})
    tol = runs[0].tolerance
    ax_tip.axhspan(-tol, tol, color='#bbbbbb', alpha=0.35, lw=0, label='+-%g m/s$^2$ band' % tol)
    for ax in (ax_base, ax_tip):
        ax.axvline(runs[0].duration, color='#888888', lw=0.8, ls=':')
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t_min, t_max)
    ax_tip.legend(loc='upper right', fontsize=8, framealpha=0.9)
    if every_base:
        ax_base.legend(loc='upper right', fontsize=8, framealpha=0.9)


def traces_figure(traces: Sequence[Trace], title=None, t_max=None):
    """
    Draw base acceleration (left) and tip vibration (right), one row per case.

    Parameters
    ----------
    traces : sequence of Trace
        The runs; rows follow the order in which the cases first appear.
    title : str, optional
        Figure title.
    t_max : float, optional
        Right end of the time axes [s] (default: the longest trace).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 50)
    >>> fig = traces_figure([Trace('crater', 'model', t, 0 * t, t, 0 * t, 0.5, 0.5)])
    >>> len(fig.axes)
    2

    """
    cases = list(dict.fromkeys(t.case for t in traces))
    if not cases:
        raise ValueError('traces_figure needs at least one trace')
    fig = new_figure(11.0, 2.6 * len(cases) + 0.6)
    axes = fig.subplots(len(cases), 2, squeeze=False, sharex=True)
    if t_max is None:
        t_max = max(float(t.t_tip[-1]) if len(t.t_tip) else t.duration for t in traces)
    for row, case in enumerate(cases):
        ax_b, ax_t = axes[row]
        draw_panel(ax_b, ax_t, [t for t in traces if t.case == case], t_max=t_max)
        ax_b.set_ylabel('%s\nbase acc. [m/s$^2$]' % case)
        ax_t.set_ylabel('tip acc. [m/s$^2$]')
    axes[0][0].set_title('base acceleration $\\ddot{x}_1$ (commanded)')
    axes[0][1].set_title('tip vibration $\\ddot{x}_2$ (relative to the base)')
    axes[-1][0].set_xlabel('time from move start [s]')
    axes[-1][1].set_xlabel('time from move start [s]')
    fig.suptitle((title + '\n' if title else '') + 'vertical lines: settling instants; dotted: '
                 'commanded end of the move', fontsize=10)
    return fig


def save_traces(traces, path, title=None, t_max=None):
    """
    Draw :func:`traces_figure` and write it to ``path`` (PNG, SVG, PDF by extension).

    Parameters
    ----------
    traces : sequence of Trace
        The runs.
    path : str or Path
        Output file.
    title, t_max
        As for :func:`traces_figure`.

    Returns
    -------
    pathlib.Path
        The file written.

    """
    fig = traces_figure(traces, title=title, t_max=t_max)
    save_figure(fig, path)
    return Path(path)


def _window(series, start_ns, stop_ns):
    """Return the times from ``start_ns`` [s] and the mask of a Series' samples in the window."""
    sel = series.stamp_ns >= start_ns
    if stop_ns is not None:
        sel &= series.stamp_ns < stop_ns
    return (series.stamp_ns[sel] - start_ns) / 1e9, sel


def _move_title(row):
    """Return the title of a recorded move's figure (id, profile, shape, frequencies)."""
    title = 'move %s' % row.get('move_id')
    if row.get('profile') is not None:
        title += ': %s' % row['profile']
        if row.get('tuning') not in (None, '', 'none'):
            title += '/%s' % row['tuning']
    if row.get('beta') is not None and row.get('gamma') is not None:
        title += ' (beta %.3g, gamma %.3g)' % (float(row['beta']), float(row['gamma']))
    notes = []
    if isinstance(row.get('natural_frequency_hz'), (int, float)):
        notes.append('model fn %.4g Hz' % row['natural_frequency_hz'])
    fn = row.get('fn_estimate_hz')
    if isinstance(fn, float) and math.isfinite(fn):
        notes.append('ringing at %.4g Hz' % fn)
    return title + ('\n' + ', '.join(notes) if notes else '')


def plot_move(data, row, path, lead_s=0.1):
    """
    Draw one recorded move's base acceleration and tip vibration (the demo's panel) to a file.

    The figure is :func:`move_figure`'s.

    Parameters
    ----------
    data : ascurve_ros.bag.LoopData
        Decoded bag.
    row : dict
        The move's row from :func:`ascurve_ros.bag.analyze` (needs ``start_ns``, ``end_ns``).
    path : str or Path
        Output file.
    lead_s : float
        Seconds shown before the move's start.

    Returns
    -------
    pathlib.Path
        The file written.

    """
    path = Path(path)
    save_figure(move_figure(data, row, lead_s), path, dpi=110)
    return path


def move_figure(data, row, lead_s=0.1):
    """
    Return the figure of one recorded move: base acceleration above, tip vibration below.

    A move of several joints (``joint_names`` in its row) has every joint's base acceleration
    (from its setpoints) and tip (``tip_accel``'s ``.x``, ``.y``, ``.z``) in joint order.

    Parameters
    ----------
    data : ascurve_ros.bag.LoopData
        Decoded bag.
    row : dict
        The move's row from :func:`ascurve_ros.bag.analyze`.
    lead_s : float
        Seconds shown before the move's start.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (Agg canvas).

    """
    traces, joints = _move_traces(data, row, lead_s)
    fig = new_figure(7.0, 5.0)
    ax_base, ax_tip = fig.subplots(2, 1, sharex=True)
    t_tip = traces[0].t_tip
    t_max = float(t_tip[-1]) if len(t_tip) else traces[0].duration
    draw_panel(ax_base, ax_tip, traces, t_min=-lead_s, t_max=t_max,
               every_base=len(joints) > 1)
    ax_base.axvline(0.0, color='0.5', lw=0.8, ls=':')
    ax_base.set_ylabel('base acceleration [m/s$^2$]' if len(joints) > 1 else
                       'base acceleration%s [m/s$^2$]' % (' of %s' % joints[0] if joints else ''))
    ax_tip.set_ylabel('tip acceleration [m/s$^2$]')
    ax_tip.set_xlabel("time since the move's start [s]")
    ax_base.set_title(_move_title(row), fontsize=10)
    return fig


def _move_traces(data, row, lead_s):
    """Return the :class:`Trace` of each joint of a recorded move, and the joint names."""
    start, end = row['start_ns'], row['end_ns']
    observed = row.get('observed_s')
    stop = end + int(observed * 1e9) + 1 if observed is not None else None
    lead = int(lead_s * 1e9)
    empty = np.zeros(0)
    t_base, t_tip, tip_acc = empty, empty, empty
    # A move of several joints: each joint's base acceleration (the setpoints' value of that
    # joint) and tip (.x, .y, .z of tip_accel, in the plan's joint order).
    joints = [j for j in (row.get('joint_names') or '').split(',') if j][:3]
    names = list(getattr(data, 'setpoint_joints', []) or [])
    bases = []
    if data.setpoint is not None and len(data.setpoint):
        t, sel = _window(data.setpoint, start - lead, stop)
        t_base = t - lead_s
        every = data.setpoint.fields.get('accelerations')
        for k, joint in enumerate(joints or [None]):
            column = names.index(joint) if joint in names else k
            if joint is None or every is None or column >= every.shape[1]:
                bases.append(data.setpoint['acceleration'][sel] if k == 0 else empty)
            else:
                bases.append(every[sel, column])
    traces = []
    for k, joint in enumerate(joints or [None]):
        if data.tip_accel is not None and len(data.tip_accel):
            t, sel = _window(data.tip_accel, start - lead, stop)
            t_tip, tip_acc = t - lead_s, data.tip_accel['xyz'[k]][sel]
        settled_at = row.get(joint + '.settled_at_s' if joint else 'settled_at_s')
        if settled_at is None or not math.isfinite(settled_at):
            settled_at = None
        base_acc = bases[k] if k < len(bases) else empty
        traces.append(Trace(case='move %s' % row.get('move_id'),
                            run='%s tip (relative)' % joint if joint else 'tip (relative)',
                            t_base=t_base if len(base_acc) else empty, base_acc=base_acc,
                            t_tip=t_tip, tip_acc=tip_acc,
                            duration=(end - start) / 1e9, settled_at=settled_at,
                            tolerance=row.get('tolerance', 0.1)))
    return traces, joints


def plot_moves(data, rows, out_dir):
    """
    Draw every analysed move (``move_<id>.png``) into ``out_dir``.

    Parameters
    ----------
    data : ascurve_ros.bag.LoopData
        Decoded bag.
    rows : list of dict
        Output of :func:`ascurve_ros.bag.analyze`.
    out_dir : str or Path
        Directory (created if missing).

    Returns
    -------
    list of pathlib.Path
        The files written (moves without a window, e.g. rejected ones, are skipped).

    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [plot_move(data, row, out_dir / ('move_%s.png' % row['move_id']))
            for row in rows if 'start_ns' in row]
