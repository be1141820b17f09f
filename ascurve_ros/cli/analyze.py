"""
``ascurve analyze``: settling and residual vibration of the moves in a recorded bag.

Reads the bag with :mod:`ascurve_ros.bag`, prints its topics and one line per move beside the
vibration monitor's report (or JSON with ``--json``), and writes a CSV table and per-move
figures on request.  :func:`run` returns 0, or 2 when the path holds no readable bag or an
option is out of range (the reason in one line on ``err``).
"""

import math
import sys

from ascurve_ros.bag import (analyze, BagError, compare, format_table, load_loop, write_csv,
                             write_json)
from ascurve_ros.bag.analyze import DEFAULT_MAX_GAP_S


def add_arguments(parser):
    """Add the ``ascurve analyze`` arguments to an argparse parser."""
    parser.add_argument('bag', metavar='BAG',
                        help='rosbag2 bag directory (mcap or sqlite3), or one .mcap/.db3 file')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--csv', metavar='FILE', help='also write the per-move table as CSV')
    parser.add_argument('--png', metavar='DIR',
                        help='write one figure per move (base acceleration, tip vibration, '
                             'tolerance band, settling instant) into DIR')
    parser.add_argument('--tolerance', type=float, default=None,
                        help="settling band [m/s^2] (default: the recorded report's, else 0.1)")
    parser.add_argument('--window', type=float, default=None, metavar='S',
                        help="observe at most S seconds after each move's end "
                             '(default: until the next move)')
    parser.add_argument('--max-gap', type=float, default=DEFAULT_MAX_GAP_S, metavar='S',
                        help='a move whose tip samples have a longer gap (or start later '
                             'after its start) is incomplete (default: %(default)g s, the '
                             "monitor's max_sample_gap_s; inf: gaps are not checked)")


def run(args, out=None, err=None):
    """Run ``ascurve analyze`` on parsed arguments."""
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    if args.tolerance is not None and not (math.isfinite(args.tolerance) and args.tolerance > 0):
        print('ascurve analyze: error: --tolerance must be finite and > 0, got %r'
              % args.tolerance, file=err)
        return 2
    if args.window is not None and not (math.isfinite(args.window) and args.window > 0):
        print('ascurve analyze: error: --window must be finite and > 0, got %r' % args.window,
              file=err)
        return 2
    if not args.max_gap > 0:  # inf: no gap check (NaN fails this too)
        print('ascurve analyze: error: --max-gap must be > 0 (inf: no gap check), got %r'
              % args.max_gap, file=err)
        return 2
    try:
        data = load_loop(args.bag)
    except BagError as exc:
        print('ascurve analyze: error: %s' % exc, file=err)
        return 2
    rows = analyze(data, tolerance=args.tolerance, window_s=args.window,
                   max_gap_s=args.max_gap if math.isfinite(args.max_gap) else None)
    for warning in data.warnings:
        print('ascurve analyze: warning: %s' % warning, file=err)
    try:
        if args.png:
            from ascurve_ros.plots.traces import plot_moves
            written = plot_moves(data, rows, args.png)
            if not args.json:
                for p in written:
                    print('wrote %s' % p, file=err)
        if args.csv:
            with open(args.csv, 'w', newline='') as f:
                write_csv(rows, f)
    except OSError as exc:
        print('ascurve analyze: error: cannot write %s: %s' % (exc.filename, exc.strerror),
              file=err)
        return 1
    if args.json:
        write_json(data, rows, args.bag, out)
        return 0
    counts = data.raw.counts()
    print('bag %s (%s%s): %d messages on %d topics' % (
        args.bag, data.raw.storage, '' if data.raw.complete else ', incomplete',
        data.raw.message_count, len(counts)), file=out)
    for topic, count in sorted(counts.items()):
        print('  %-22s %-40s %d' % (topic, data.raw.types[topic], count), file=out)
    if not rows:
        print('no moves found', file=out)
        return 0
    print(format_table(rows), file=out)
    diffs = compare(rows)
    if diffs:
        print('largest |bag - monitor| difference: ' + ', '.join(
            '%s %.4g' % kv for kv in diffs.items()), file=out)
    return 0
