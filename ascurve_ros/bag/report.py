"""Output of the bag analysis: the per-move text table, CSV and the JSON summary."""

import csv
import json
import math

from ascurve_ros.cli.output import jsonable

from .analyze import compare


TABLE_COLUMNS = (
    ('move', 'move_id', '{}'), ('profile', 'profile', '{}'), ('beta', 'beta', '{:.3f}'),
    ('gamma', 'gamma', '{:.3f}'), ('target', 'target_position', '{:.4f}'),
    ('move_s', 'move_time_s', '{:.3f}'), ('settle_s', 'settling_time_s', '{:.3f}'),
    ('monitor_s', ('monitor', 'settling_time_s'), '{:.3f}'),
    ('peak', 'residual_peak', '{:.4f}'), ('monitor_peak', ('monitor', 'residual_peak'), '{:.4f}'),
    ('fn_hz', 'fn_estimate_hz', '{:.2f}'), ('status', 'status', '{}'))


def _cell(row, key, fmt):
    value = row.get(key[0], {}).get(key[1]) if isinstance(key, tuple) else row.get(key)
    if value is None or value == '' or (isinstance(value, float) and math.isnan(value)):
        return '-'
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_table(rows):
    """
    Render the per-move metrics as a fixed-width text table.

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.

    Returns
    -------
    str
        Header and one line per move.

    """
    cells = [[c[0] for c in TABLE_COLUMNS]]
    for row in rows:
        cells.append([_cell(row, key, fmt) for _, key, fmt in TABLE_COLUMNS])
    widths = [max(len(r[i]) for r in cells) for i in range(len(TABLE_COLUMNS))]
    lines = ['  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    # A move of several joints: one line per axis below the table.
    for row in rows:
        for j in (row.get('joint_names') or '').split(','):
            if j and ('%s.settled_at_s' % j) in row:
                mon = row.get('monitor', {}).get('%s.settled_at_s' % j)
                lines.append('move %s %s: settled at %s s after the start (monitor %s), peak %s, '
                             'ring %s Hz%s' % (
                                 row['move_id'], j, _cell(row, j + '.settled_at_s', '{:.3f}'),
                                 '-' if mon is None else _cell({'v': mon}, 'v', '{:.3f}'),
                                 _cell(row, j + '.residual_peak', '{:.4f}'),
                                 _cell(row, j + '.fn_estimate_hz', '{:.2f}'),
                                 '' if row.get(j + '.settled') else ', not settled'))
    # Why a move was not measured: the samples do not cover it (or the plan's refusal).
    for row in rows:
        if row.get('reason'):
            lines.append('move %s %s: %s' % (row['move_id'], row['status'], row['reason']))
    return '\n'.join(lines)


CSV_FIELDS = ('move_id', 'source', 'status', 'reason', 'profile', 'tuning', 'beta', 'gamma',
              'natural_frequency_hz', 'start_position', 'target_position', 'start_ns', 'end_ns',
              'move_time_s', 'tolerance', 'settling_time_s', 'settled_at_s', 'residual_peak',
              'settled', 'fn_estimate_hz', 'samples', 'monitor_settling_time_s',
              'monitor_settled_at_s', 'monitor_residual_peak', 'monitor_fn_estimate_hz')


def write_csv(rows, fileobj):
    """
    Write the per-move metrics as CSV (monitor values in ``monitor_*`` columns).

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.
    fileobj : file
        Text file open for writing.

    """
    writer = csv.DictWriter(fileobj, fieldnames=CSV_FIELDS, extrasaction='ignore')
    writer.writeheader()
    for row in rows:
        flat = dict(row)
        for key, value in row.get('monitor', {}).items():
            flat['monitor_' + key] = value
        writer.writerow(flat)


def summary(data, rows, path):
    """
    Return the JSON-able summary of an analysis.

    Parameters
    ----------
    data : LoopData
        Decoded bag.
    rows : list of dict
        Output of :func:`analyze`.
    path : str
        The bag path as given.

    Returns
    -------
    dict
        ``bag, storage, complete, topics, warnings, moves, max_difference``.

    """
    return {'bag': str(path), 'storage': data.raw.storage, 'complete': data.raw.complete,
            'topics': {t: {'type': data.raw.types[t], 'count': c}
                       for t, c in data.raw.counts().items()},
            'warnings': data.warnings, 'moves': rows, 'max_difference': compare(rows)}


def write_json(data, rows, path, fileobj):
    """
    Write the :func:`summary` of an analysis (same arguments) as indented JSON to ``fileobj``.

    Undefined numbers (a frequency no fit gave) are ``null``, infinite ones ``"inf"``, as in
    every ``--json`` output of the CLI: strict JSON, which has no NaN.

    Parameters
    ----------
    data, rows, path
        As for :func:`summary`.
    fileobj : file
        Text file open for writing.

    """
    json.dump(jsonable(summary(data, rows, path)), fileobj, indent=2, allow_nan=False)
    fileobj.write('\n')
