"""
Design figures: the a* map (the paper's Fig. 5) and the sensitivity curves (Fig. 9).

Plain matplotlib :class:`~matplotlib.figure.Figure` objects rendered with the Agg canvas, so no
display and no pyplot state are involved.  Each function takes arrays or small record objects
and returns the figure; :func:`save_figure` writes it.  The time traces of moves (Fig. 12/13)
are in :mod:`ascurve_ros.plots.traces`, built the same way.
"""

from dataclasses import dataclass
from typing import Optional, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
import numpy as np


@dataclass(frozen=True)
class MapPoint:
    """
    A (beta, gamma) point to mark on the a* map.

    Attributes
    ----------
    label : str or None
        Legend text (None: not in the legend).
    beta, gamma : float
        Coordinates.
    kind : str
        ``'crater'``, ``'chasm'`` or ``'other'`` (a further crater): sets the marker.

    """

    label: Optional[str]
    beta: float
    gamma: float
    kind: str = 'other'


@dataclass(frozen=True)
class SensitivityCurve:
    """
    One sensitivity curve: a* against the true/model natural-frequency ratio.

    Attributes
    ----------
    label : str
        Legend text.
    ratios, a_star : numpy.ndarray
        The curve.
    low, high : float or None
        Edges of the insensitivity band (NaN or None: no band).

    """

    label: str
    ratios: np.ndarray
    a_star: np.ndarray
    low: Optional[float] = None
    high: Optional[float] = None


_MARKERS = {
    'crater': {'marker': '*', 's': 260, 'c': '#e8302a', 'edgecolors': 'white', 'zorder': 5},
    'chasm': {'marker': 'o', 's': 110, 'c': '#2a7de8', 'edgecolors': 'white', 'zorder': 5},
    'other': {'marker': '*', 's': 90, 'c': '#f5b041', 'edgecolors': 'black',
              'linewidths': 0.5, 'zorder': 4},
}
_COLORS = ('#d62728', '#1f77b4', '#2ca02c', '#7f7f7f', '#9467bd', '#8c564b', '#e377c2')


def new_figure(width=8.0, height=5.0):
    """
    Return an empty figure attached to an Agg canvas.

    Parameters
    ----------
    width, height : float
        Size [inch].

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig = Figure(figsize=(width, height), layout='constrained')
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, dpi=150):
    """
    Write a figure to a file (the format follows the extension, PNG usually).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        Output file.
    dpi : int
        Resolution.

    """
    fig.savefig(path, dpi=dpi)


def contour_map_figure(betas, gammas, a_star, fn_tau, points: Sequence[MapPoint] = (),
                       conditions=True, levels=(0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6),
                       title=None):
    """
    Draw a* over the gamma-beta plane (the paper's Fig. 5): darker is less residual vibration.

    Parameters
    ----------
    betas : numpy.ndarray, shape (nb,)
        Smoothness grid (vertical axis).
    gammas : numpy.ndarray, shape (ng,)
        Asymmetry grid (horizontal axis).
    a_star : numpy.ndarray, shape (ng, nb)
        The map, as ``core.analysis.contour_map`` returns it.
    fn_tau : float
        Natural frequency times ``tau_m`` (for the condition curves and the title).
    points : sequence of MapPoint
        Points to mark.
    conditions : bool
        Draw the free-vibration conditions: C1 curves ``beta gamma fn_tau = k`` and C2 lines
        ``gamma fn_tau = m``.
    levels : sequence of float
        Contour levels of a*.
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    betas = np.asarray(betas, dtype=float)
    gammas = np.asarray(gammas, dtype=float)
    z = np.asarray(a_star, dtype=float).T  # rows: beta, columns: gamma
    fig = new_figure(8.5, 5.5)
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(gammas, betas, z, cmap='gray', shading='auto',
                         norm=Normalize(0.0, max(float(np.nanmax(z)), 1e-12)),
                         rasterized=True)
    cs = ax.contour(gammas, betas, z, levels=sorted(levels), colors='#4fc3f7',
                    linewidths=0.6, alpha=0.8)
    labelled = [lv for lv in cs.levels if lv in (0.05, 0.2, 0.8)] or list(cs.levels)
    ax.clabel(cs, levels=labelled, fontsize=7, fmt='%g')
    fig.colorbar(mesh, ax=ax, label='a* (residual amplitude / Amax)')
    g_lo, g_hi = gammas.min(), gammas.max()
    b_lo, b_hi = betas.min(), betas.max()
    if conditions:
        g = np.linspace(g_lo, g_hi, 400)
        k_max = int(np.floor(b_hi * g_hi * fn_tau))
        for k in range(1, k_max + 1):
            ax.plot(g, k / (g * fn_tau), color='#66bb6a', lw=1.0, ls='--',
                    label='C1: beta gamma fn tau_m = k' if k == 1 else None)
        for m in range(int(np.ceil(g_lo * fn_tau)), int(np.floor(g_hi * fn_tau)) + 1):
            if m >= 1:
                ax.axvline(m / fn_tau, color='#ffa726', lw=1.0, ls=':',
                           label='C2: gamma fn tau_m = m' if m == int(np.ceil(g_lo * fn_tau))
                           or (m == 1 and g_lo * fn_tau < 1) else None)
    other_labelled = False
    for p in points:
        style = dict(_MARKERS.get(p.kind, _MARKERS['other']))
        label = p.label
        if p.kind == 'other' and label is None and not other_labelled:
            label, other_labelled = 'other craters', True
        ax.scatter([p.gamma], [p.beta], label=label, **style)
    ax.set_xlim(g_lo, g_hi)
    ax.set_ylim(b_lo, b_hi)
    ax.set_xlabel('asymmetry gamma')
    ax.set_ylabel('smoothness beta')
    ax.set_title(title or 'a* over the gamma-beta plane, fn tau_m = %g' % fn_tau)
    ax.legend(loc='upper right', fontsize=8, framealpha=0.85)
    return fig


def sensitivity_figure(curves: Sequence[SensitivityCurve], tol=0.05, ymax=None, title=None):
    """
    Draw sensitivity curves (the paper's Fig. 9) with the tolerance and insensitivity bands.

    Two panels share the curves: linear a* (clipped at ``ymax``) as in the paper, and
    logarithmic a*, where the zeros on the pole show as notches (double for a crater).

    Parameters
    ----------
    curves : sequence of SensitivityCurve
        The curves; each band ``[low, high]`` is shaded in the curve's colour.
    tol : float
        The a* tolerance (dashed line).
    ymax : float, optional
        Top of the linear panel (default ``max(6 tol, 0.3)``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    """
    fig = new_figure(12.0, 5.6)
    lin, log = fig.subplots(1, 2)
    ymax = max(6.0 * tol, 0.3) if ymax is None else ymax
    floor = 1e-4
    for i, c in enumerate(curves):
        color = _COLORS[i % len(_COLORS)]
        r = np.asarray(c.ratios, dtype=float)
        a = np.asarray(c.a_star, dtype=float)
        has_band = (c.low is not None and c.high is not None and np.isfinite(c.low)
                    and c.high > c.low)
        label = c.label + (', insensitivity %.3f' % (c.high - c.low) if has_band
                           else ', insensitivity 0')
        for ax in (lin, log):
            ax.plot(r, np.maximum(a, floor) if ax is log else a, color=color, lw=1.6,
                    label=label if ax is lin else None)
            if has_band:
                hi = min(c.high, r.max())
                ax.axvspan(max(c.low, r.min()), hi, color=color, alpha=0.12, lw=0)
    for ax in (lin, log):
        ax.axhline(tol, color='black', ls='--', lw=1.0,
                   label='tolerance a* = %g' % tol if ax is lin else None)
        ax.axvline(1.0, color='black', lw=0.6, alpha=0.5)
        ax.set_xlabel('normalised natural frequency (true / model)')
        ax.grid(alpha=0.3)
        if len(curves):
            r_all = np.concatenate([np.asarray(c.ratios, dtype=float) for c in curves])
            ax.set_xlim(r_all.min(), r_all.max())
    lin.set_ylim(0.0, ymax)
    lin.set_ylabel('a* (residual amplitude / Amax)')
    lin.set_title('linear')
    log.set_yscale('log')
    log.set_ylim(floor, 3.0)
    log.set_title('logarithmic (zeros on the pole show as notches)')
    fig.legend(loc='outside lower center', ncols=min(3, len(curves) + 1), fontsize=8,
               frameon=False)
    if title:
        fig.suptitle(title)
    return fig
