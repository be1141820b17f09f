"""
Find the moves of a recorded run and recompute their settling from the raw tip samples.

:func:`find_moves` takes the moves from ``move_plan``, or from the ``setpoint`` stream when the
plans were not recorded; :func:`analyze` observes each move as the vibration monitor does
(:func:`ascurve_ros.core.measure.observe_move`) and puts the monitor's ``vibration_report``
beside it; :func:`compare` gives the largest difference of each metric.  A move of several
joints (``joint_names`` in its plan) is observed on each joint's tip (``tip_accel``'s
``linear_acceleration.x, .y, .z`` in ``joint_names`` order) with
:func:`ascurve_ros.core.measure.observe_axes`: the row is the move as a whole, settled when
every axis is, and ``<joint>.<metric>`` keys give each axis (the monitor's too).
"""

import math

from ascurve_ros.core.measure import observe_axes, observe_move
from ascurve_ros.messages import AXIS_REPORT_KEYS, MovePlan, names_of, REPORT_METRICS
from ascurve_ros.params import defaults
import numpy as np

#: Settling band used when neither the caller nor a recorded report gives one [m/s^2].
DEFAULT_TOLERANCE = 0.1
#: Longest gap between tip samples (and from the move's start to the first) that still covers a
#: move [s]: the vibration monitor's default ``max_sample_gap_s``, so that a move the bag holds
#: only part of (a recording started late, samples lost) is incomplete, as the monitor says.
DEFAULT_MAX_GAP_S = defaults('vibration_monitor')['max_sample_gap_s']
#: Gaps are checked up to this long after a move's end [s]: the monitor's default
#: ``observation_window_s``, the longest it looks (a gap later, the stage idle, is no matter).
GAP_WINDOW_S = defaults('vibration_monitor')['observation_window_s']
#: The Imu axes that carry the joints of a move of several, in order.
TIP_AXES = ('x', 'y', 'z')


def _plan_window(plan):
    """Return the ``(start_ns, end_ns)`` of an accepted plan, None when it has no usable one."""
    try:
        parsed = MovePlan.from_values(plan['values'])
    except ValueError:
        return None
    return parsed.start_stamp_ns, parsed.end_stamp_ns


def _moves_from_setpoints(sp, tol=1e-12):
    """Find moves as runs of setpoint samples that are not a hold at rest."""
    if sp is None or len(sp) < 2:
        return []
    p, v, a = sp['position'], sp['velocity'], sp['acceleration']
    v = np.nan_to_num(v)
    a = np.nan_to_num(a)
    moving = np.zeros(len(sp), dtype=bool)
    moving[1:] = (np.abs(np.diff(p)) > tol) | (np.abs(v[1:]) > tol) | (np.abs(a[1:]) > tol)
    moving[0] = (abs(v[0]) > tol) or (abs(a[0]) > tol)
    moves = []
    idx = np.flatnonzero(moving)
    if not len(idx):
        return moves
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    for n, run in enumerate(runs, start=1):
        first, last = int(run[0]), int(run[-1])
        start = first - 1 if first > 0 else first
        moves.append({'move_id': n, 'source': 'setpoint',
                      'start_ns': int(sp.stamp_ns[start]), 'end_ns': int(sp.stamp_ns[last]),
                      'start_position': float(p[start]), 'target_position': float(p[last]),
                      'truncated': last == len(sp) - 1 or (first == 0 and moving[0]),
                      'plan': None})
    return moves


def find_moves(data):
    """
    List the moves of a recorded run.

    From the accepted ``move_plan`` statuses (start/end stamps on the sample clock), or, when no
    plan was recorded, from the ``setpoint`` stream (a move is a run of samples that differ from
    a hold at rest; start and end are then known to one sample period).

    Parameters
    ----------
    data : LoopData
        Decoded bag.

    Returns
    -------
    list of dict
        ``move_id, source, start_ns, end_ns, start_position, target_position, plan``; rejected
        plans come with ``rejected=True`` and no window.

    """
    moves = []
    for plan in data.move_plan:
        values = plan['values']
        move = {'move_id': values.get('move_id', len(moves) + 1), 'source': 'move_plan',
                'start_position': values.get('start_position'),
                'target_position': values.get('target_position'), 'plan': plan,
                'rejected': plan['level'] >= 2, 'truncated': False}
        window = _plan_window(plan)
        if window is None:
            move['rejected'] = True
        else:
            move['start_ns'], move['end_ns'] = window
        moves.append(move)
    if not moves:
        moves = _moves_from_setpoints(data.setpoint)
    return moves


def _reports_by_id(data):
    out = {}
    for rep in data.vibration_report:
        key = rep['values'].get('move_id')
        if key is not None:
            out[str(key)] = rep
    return out


def analyze(data, tolerance=None, window_s=None, max_gap_s=DEFAULT_MAX_GAP_S):
    """
    Recompute every move's settling metrics from the raw tip acceleration.

    Each accepted move is observed from its start to the next move's start (or the end of the
    recorded ``tip_accel``), cut to ``window_s`` after its end when given, with the monitor's
    observation logic, :func:`ascurve_ros.core.measure.observe_move`, on the samples' own
    stamps.

    Parameters
    ----------
    data : LoopData
        Decoded bag.
    tolerance : float, optional
        Settling band [m/s^2]; default: the one in the recorded report, else 0.1.
    window_s : float, optional
        Seconds after each move's end to observe at most.
    max_gap_s : float or None
        Longest gap between tip samples, and from the move's start to the first, that still
        covers a move [s] (:data:`DEFAULT_MAX_GAP_S`), checked up to :data:`GAP_WINDOW_S`
        after its end; None checks only that the samples reach the move's end.

    Returns
    -------
    list of dict
        One row per move: the plan's parameters, the recomputed metrics, and the monitor's
        values under ``monitor`` (empty when no report was recorded for it); an
        ``incomplete`` row says why under ``reason``: its samples do not cover the move, the
        recording cuts it off, or it is not settled within the samples observed (up to the
        next move's start, or ``window_s``).

    """
    moves = find_moves(data)
    reports = _reports_by_id(data)
    tip = data.tip_accel
    rows = []
    accepted = [m for m in moves if not m.get('rejected')]
    for move in moves:
        plan_values = move['plan']['values'] if move['plan'] else {}
        row = {'move_id': move['move_id'], 'source': move['source'],
               'status': 'rejected' if move.get('rejected') else 'ok'}
        for key in ('profile', 'tuning', 'beta', 'gamma', 'natural_frequency_hz', 'amax',
                    'duration_s'):
            if key in plan_values:
                row[key] = plan_values[key]
        names = names_of(plan_values.get('joint_names'))
        row['start_position'] = move.get('start_position')
        row['target_position'] = move.get('target_position')
        if names:
            row['joint_names'] = ','.join(names)
            for key in ('start_position', 'target_position'):
                row[key] = ','.join('%.6g' % plan_values.get('%s.%s' % (j, key), math.nan)
                                    for j in names)
        report = reports.get(str(move['move_id']))
        row['monitor'] = ({k: report['values'].get(k) for k in REPORT_METRICS + ('tolerance',)}
                          if report else {})
        if report and names:
            row['monitor'].update({'%s.%s' % (j, k): report['values'].get('%s.%s' % (j, k))
                                   for j in names for k in AXIS_REPORT_KEYS})
        if report:
            row['monitor']['level'] = report['level']
        if move.get('rejected'):
            plan = move['plan']
            if plan and plan['level'] >= 2:
                row['reason'] = plan['message']
            else:  # accepted, but its values give no window on the sample clock
                row['reason'] = 'its move_plan has no usable start_stamp_ns / end_stamp_ns'
            rows.append(row)
            continue
        tol = tolerance
        if tol is None:
            tol = float(report['values'].get('tolerance', DEFAULT_TOLERANCE)) if report else \
                DEFAULT_TOLERANCE
        row['tolerance'] = tol
        start, end = move['start_ns'], move['end_ns']
        later = [m['start_ns'] for m in accepted if m['start_ns'] > start]
        # Up to the next move's start, not including it (as the monitor, which reports the
        # move when that sample arrives).
        stop = min(later) - 1 if later else None
        by_next = stop is not None
        if window_s is not None:
            cut = end + int(round(window_s * 1e9))
            by_next = by_next and stop <= cut
            stop = cut if stop is None else min(stop, cut)
        row['start_ns'], row['end_ns'] = start, end
        # The monitor's coverage rule, for both kinds of move.
        coverage = {'max_gap_s': max_gap_s,
                    'gaps_until_ns': end + int(round(GAP_WINDOW_S * 1e9))}
        row['move_time_s'] = (end - start) / 1e9
        if tip is None or not len(tip):
            row['status'] = 'no tip_accel'
            rows.append(row)
            continue
        if names:
            _observe_axes(row, tip, names, plan_values, start, end, tol, stop, move, coverage,
                          by_next)
            rows.append(row)
            continue
        amax = plan_values.get('amax')
        amax = float(amax) if isinstance(amax, (int, float)) and amax > 0 else None
        fn = plan_values.get('natural_frequency_hz')
        seen = observe_move(tip.stamp_ns, tip['x'], start, end, tol, stop_ns=stop, amax=amax,
                            **coverage, model_fn_hz=fn if isinstance(fn, (int, float)) else None)
        row['samples'] = seen.samples
        if not seen.complete:
            row['status'], row['reason'] = 'incomplete', seen.reason
            rows.append(row)
            continue
        row.update({k: plain(v) for k, v in seen.metrics.items()})
        row['samples'] = seen.samples
        row['observed_s'] = seen.observed_after_end_s
        _unfinished(row, move, by_next)
        rows.append(row)
    return rows


def _number(value):
    return float(value) if isinstance(value, (int, float)) and value > 0 else None


def _observe_axes(row, tip, names, plan_values, start, end, tol, stop, move, coverage,
                  by_next=False):
    """Fill ``row`` with the per-axis observation of a move of several joints."""
    if len(names) > len(TIP_AXES):
        row['status'] = 'more joints (%d) than tip_accel axes' % len(names)
        return
    columns = np.column_stack([tip[a] for a in TIP_AXES[:len(names)]])
    seen = observe_axes(tip.stamp_ns, columns, start, end, tol, names=names, stop_ns=stop,
                        **coverage,
                        amax=[_number(plan_values.get(j + '.amax')) for j in names],
                        model_fn_hz=[_number(plan_values.get(j + '.natural_frequency_hz'))
                                     for j in names])
    row['samples'] = seen.axes[0].samples
    if not seen.complete:
        row['status'] = 'incomplete'
        row['reason'] = seen.reason
        return
    last = seen.axes[seen.metrics['axis']]
    row.update({k: plain(v) for k, v in seen.metrics.items() if k != 'axis'})
    row['fn_estimate_hz'] = plain(last.metrics['fn_estimate_hz'])
    row['observed_s'] = last.observed_after_end_s
    for j, obs in zip(names, seen.axes):
        for k in AXIS_REPORT_KEYS:
            row['%s.%s' % (j, k)] = plain(obs.metrics[k])
    _unfinished(row, move, by_next)


def _unfinished(row, move, by_next=False):
    """
    Mark a measured move incomplete, with the reason, when it is cut off or not settled.

    ``by_next``: its samples end where the next move starts (else at the window's end).
    """
    if move.get('truncated'):
        row['status'] = 'incomplete'
        row['reason'] = ('the recording cuts the move off (its setpoints run to the start or '
                         'the end of the bag)')
    elif not row['settled']:
        row['status'] = 'incomplete'
        row['reason'] = ('not settled within the samples observed (%.3f s after its end%s)'
                         % (row['observed_s'], ', when the next move began' if by_next else ''))


def plain(value):
    """Return numpy scalars as Python numbers (for JSON); other values as they are."""
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def compare(rows):
    """
    Return the largest |bag - monitor| difference of each compared metric.

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.

    Returns
    -------
    dict
        Metric -> max absolute difference over the moves that have both values.

    """
    out = {}
    for key in REPORT_METRICS:
        diffs = []
        for row in rows:
            mine, theirs = row.get(key), row.get('monitor', {}).get(key)
            if isinstance(mine, (int, float)) and isinstance(theirs, (int, float)) \
                    and math.isfinite(mine) and math.isfinite(theirs):
                diffs.append(abs(mine - theirs))
        if diffs:
            out[key] = max(diffs)
    return out
