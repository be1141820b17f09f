"""Output of the commands: JSON conversion, aligned key/value lines, markdown tables."""

import json
import math


def jsonable(obj):
    """
    Convert a result to plain JSON types (non-finite floats become ``'inf'`` or ``None``).

    Parameters
    ----------
    obj : object
        Dicts, lists, tuples, numpy arrays and scalars, floats, ints, strings, None.

    Returns
    -------
    object
        The same structure with only JSON-representable values.

    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if hasattr(obj, 'tolist'):  # numpy arrays and scalars
        return jsonable(obj.tolist())
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        if math.isinf(obj):
            return 'inf' if obj > 0 else '-inf'
        return obj
    raise TypeError('cannot convert %r to JSON' % (obj,))


def emit(args, data, text):
    """
    Print ``data`` as JSON when ``--json`` was given, else the human-readable ``text``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``args.json``).
    data : dict
        Machine-readable result.
    text : str
        Human-readable result.

    """
    if getattr(args, 'json', False):
        print(json.dumps(jsonable(data), indent=2, allow_nan=False))
    else:
        print(text)


def fmt(x):
    """
    Format a value for the human-readable output.

    Parameters
    ----------
    x : object
        A number, string, None or bool.

    Returns
    -------
    str
        Floats with 6 significant digits, ``-`` for None or NaN.

    """
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return '-'
    if isinstance(x, bool):
        return 'yes' if x else 'no'
    if isinstance(x, float):
        return '%.6g' % x
    return str(x)


def text_table(rows):
    """
    Format ``(key, value, unit)`` rows as aligned text lines.

    Parameters
    ----------
    rows : list of tuple
        ``(key, value)`` or ``(key, value, unit)``.

    Returns
    -------
    str
        One line per row.

    """
    width = max(len(r[0]) for r in rows)
    lines = []
    for row in rows:
        unit = (' ' + row[2]) if len(row) > 2 and row[2] else ''
        lines.append('%-*s  %s%s' % (width, row[0], fmt(row[1]), unit))
    return '\n'.join(lines)


def markdown_table(header, rows, align=None, pad=True):
    """
    Format rows as a markdown table (readable as plain text too).

    Parameters
    ----------
    header : list of str
        Column titles.
    rows : list of list
        Cells (formatted with :func:`fmt`; strings as they are).
    align : str, optional
        One of ``'l'`` / ``'r'`` per column (default: the first left, the others right).
    pad : bool
        Pad every column to its widest cell (for a terminal); False keeps the cells as they
        are (for files, where long descriptions would widen every row).

    Returns
    -------
    str
        The table, one line per row.

    Examples
    --------
    >>> print(markdown_table(['case', 'a*'], [['crater', 0.0], ['S-curve', 0.25]]))
    | case    |   a* |
    |---------|-----:|
    | crater  |    0 |
    | S-curve | 0.25 |

    """
    align = align or 'l' + 'r' * (len(header) - 1)
    cells = [[fmt(c) for c in row] for row in rows]
    if pad:
        widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    else:
        widths = [1] * len(header)

    def line(texts):
        if not pad:
            return '| ' + ' | '.join(texts) + ' |'
        return '| ' + ' | '.join(t.ljust(w) if a == 'l' else t.rjust(w)
                                 for t, w, a in zip(texts, widths, align)) + ' |'

    rule = ['-' * (w + 2) if a == 'l' else '-' * (w + 1) + ':' for w, a in zip(widths, align)]
    return '\n'.join([line(header), '|' + '|'.join(rule) + '|'] + [line(r) for r in cells])
