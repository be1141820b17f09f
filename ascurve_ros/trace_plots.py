"""
Trace figure of the demo: base acceleration and tip vibration per case (like the paper's Fig. 13).

:func:`traces_figure` takes one :class:`Trace` per (case, true frequency) run and draws, per
case, the commanded base acceleration and the tip's relative acceleration with the tolerance
band and the settling instant of each run marked.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from ascurve_ros.plots import new_figure, save_figure
import numpy as np

_STYLES = ('-', '--', ':', '-.')
_COLORS = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd')


@dataclass(frozen=True)
class Trace:
    """
    One measured move.

    Attributes
    ----------
    case : str
        Case label, e.g. ``'crater (0.5, 1.26)'`` (runs with the same label share a row).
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
        runs = [t for t in traces if t.case == case]
        for i, tr in enumerate(runs):
            color, style = _COLORS[i % len(_COLORS)], _STYLES[i % len(_STYLES)]
            if i == 0:
                ax_b.plot(tr.t_base, tr.base_acc, color='black', lw=1.2)
            ax_t.plot(tr.t_tip, tr.tip_acc, color=color, ls=style, lw=0.9, label=tr.run)
            if tr.settled_at is not None:
                ax_t.axvline(tr.settled_at, color=color, ls=style, lw=1.0, alpha=0.8)
                ax_t.annotate('settled %.2f s' % tr.settled_at, (tr.settled_at, 0.0),
                              xycoords=('data', 'axes fraction'), xytext=(3, 4 + 11 * i),
                              textcoords='offset points', color=color, fontsize=8,
                              bbox={'boxstyle': 'square,pad=0.1', 'fc': 'white', 'ec': 'none',
                                    'alpha': 0.8})
        tol = runs[0].tolerance
        ax_t.axhspan(-tol, tol, color='#bbbbbb', alpha=0.35, lw=0,
                     label='+-%g m/s$^2$ band' % tol)
        for ax in (ax_b, ax_t):
            ax.axvline(runs[0].duration, color='#888888', lw=0.8, ls=':')
            ax.grid(True, alpha=0.3)
            ax.set_xlim(0.0, t_max)
        ax_b.set_ylabel('%s\nbase acc. [m/s$^2$]' % case)
        ax_t.set_ylabel('tip acc. [m/s$^2$]')
        ax_t.legend(loc='upper right', fontsize=8, framealpha=0.9)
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
