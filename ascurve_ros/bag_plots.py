"""
Per-move figures of a recorded run, in the style of the paper's Fig. 12 and 13.

Each figure has two panels over the time since the move's start: the commanded base
acceleration (from ``setpoint``) and the beam tip's relative acceleration (from ``tip_accel``)
with the settling band, the end of the commanded move and the settling instant marked.
Matplotlib with the Agg backend (no display needed).
"""

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _window(series, start_ns, stop_ns):
    """Select a Series' samples with ``start_ns <= stamp < stop_ns``; time in s from start."""
    sel = series.stamp_ns >= start_ns
    if stop_ns is not None:
        sel &= series.stamp_ns < stop_ns
    return (series.stamp_ns[sel] - start_ns) / 1e9, sel


def plot_move(data, row, path, lead_s=0.1):
    """
    Draw one move's base acceleration and tip vibration into a PNG.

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
    plt = _pyplot()
    start, end = row['start_ns'], row['end_ns']
    observed = row.get('observed_s')
    stop = end + int(observed * 1e9) + 1 if observed is not None else None
    lead = int(lead_s * 1e9)
    fig, (ax_base, ax_tip) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.0))
    if data.setpoint is not None and len(data.setpoint):
        t, sel = _window(data.setpoint, start - lead, stop)
        ax_base.plot(t - lead_s, data.setpoint['acceleration'][sel], color='C0', lw=1.2)
    ax_base.set_ylabel('base acceleration [m/s$^2$]')
    tol = row.get('tolerance', 0.1)
    if data.tip_accel is not None and len(data.tip_accel):
        t, sel = _window(data.tip_accel, start - lead, stop)
        ax_tip.plot(t - lead_s, data.tip_accel['x'][sel], color='C1', lw=1.0,
                    label='tip (relative)')
    ax_tip.axhspan(-tol, tol, color='0.85', zorder=0, label='$\\pm$%.3g m/s$^2$' % tol)
    move_s = (end - start) / 1e9
    for ax in (ax_base, ax_tip):
        ax.axvline(0.0, color='0.5', lw=0.8, ls=':')
        ax.axvline(move_s, color='k', lw=0.8, ls='--')
        ax.grid(True, lw=0.3)
    settled_at = row.get('settled_at_s')
    settling = row.get('settling_time_s')
    if settled_at is not None and np.isfinite(settled_at):
        ax_tip.axvline(settled_at, color='C3', lw=1.2,
                       label='settled: %.3f s after the end' % settling)
    ax_tip.set_xlabel("time since the move's start [s]")
    ax_tip.set_ylabel('tip acceleration [m/s$^2$]')
    ax_tip.legend(loc='upper right', fontsize=8)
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
    if isinstance(fn, float) and np.isfinite(fn):
        notes.append('ringing at %.4g Hz' % fn)
    if notes:
        title += '\n' + ', '.join(notes)
    ax_base.set_title(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
    written = []
    for row in rows:
        if 'start_ns' not in row:
            continue
        written.append(plot_move(data, row, out_dir / ('move_%s.png' % row['move_id'])))
    return written
