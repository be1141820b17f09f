"""
Input validation of the whole core: one error type and the validators that raise it.

Every check names the parameter, the value it got and the limit it broke, so a caller (a node,
the CLI) can pass the message on as it is.  The damping ratio of a mode has one bound here,
:data:`DAMPING_MAX`, used by the core and the node parameter table alike.
"""

import math
import numbers

import numpy as np

#: Largest damping ratio the core accepts (a lightly damped mode; 1 would be critical).
DAMPING_MAX = 0.99


class AscurveValueError(ValueError):
    """
    Raise for an invalid input to the ascurve_ros core.

    The message names the parameter, the value it got and the limit it broke, e.g.
    ``'vmax must be finite and > 0, got -1.0'``.

    Examples
    --------
    >>> from ascurve_ros.core.validation import AscurveValueError, check_positive
    >>> try:
    ...     check_positive('vmax', -1.0)
    ... except AscurveValueError as exc:
    ...     print(exc)
    vmax must be finite and > 0, got -1.0

    """


def _as_float(name, x):
    """Convert a scalar to float, or raise an error naming the parameter."""
    if isinstance(x, bool) or isinstance(x, (str, bytes)):
        raise AscurveValueError('%s must be a real number, got %r' % (name, x))
    if isinstance(x, numbers.Real):
        return float(x)
    try:
        return float(x)
    except (TypeError, ValueError):
        raise AscurveValueError('%s must be a real number, got %r' % (name, x)) from None


def check_finite(name, x):
    """
    Check that ``x`` is a finite real number.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    x : float
        Value to check.

    Returns
    -------
    float
        ``float(x)``.

    Raises
    ------
    AscurveValueError
        If ``x`` is not a real number or is NaN or infinite.

    Examples
    --------
    >>> check_finite('start', 2)
    2.0

    """
    v = _as_float(name, x)
    if not math.isfinite(v):
        raise AscurveValueError('%s must be finite, got %r' % (name, v))
    return v


def check_positive(name, x):
    """
    Check that ``x`` is a finite real number strictly greater than zero.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    x : float
        Value to check.

    Returns
    -------
    float
        ``float(x)``.

    Raises
    ------
    AscurveValueError
        If ``x`` is not finite or not > 0.

    Examples
    --------
    >>> check_positive('amax', 1.4)
    1.4

    """
    v = _as_float(name, x)
    if not (math.isfinite(v) and v > 0.0):
        raise AscurveValueError('%s must be finite and > 0, got %r' % (name, v))
    return v


def check_range(name, x, lo, hi):
    """
    Check that ``x`` is a finite real number in the closed interval ``[lo, hi]``.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    x : float
        Value to check.
    lo : float
        Lower bound (inclusive).
    hi : float
        Upper bound (inclusive).

    Returns
    -------
    float
        ``float(x)``.

    Raises
    ------
    AscurveValueError
        If ``x`` is not finite or lies outside ``[lo, hi]``.

    Examples
    --------
    >>> check_range('beta', 0.5, 0.0, 1.0)
    0.5

    """
    v = _as_float(name, x)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise AscurveValueError('%s must be in [%s, %s], got %r' % (name, _fmt(lo), _fmt(hi), v))
    return v


def check_damping(name, zeta):
    """
    Check a damping ratio of a lightly damped mode: finite and in ``[0, DAMPING_MAX]``.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    zeta : float
        Damping ratio.

    Returns
    -------
    float
        ``float(zeta)``.

    Raises
    ------
    AscurveValueError
        If it is not finite or outside ``[0, DAMPING_MAX]``.

    Examples
    --------
    >>> check_damping('damping_ratio', 0.015)
    0.015

    """
    return check_range(name, check_finite(name, zeta), 0.0, DAMPING_MAX)


def check_array(name, x, lo=None, hi=None, lo_open=False, hi_open=False):
    """
    Check every element of an array against an interval and return it as float.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    x : array_like
        Values to check.
    lo, hi : float or None
        Bounds of the interval (``None``: unbounded on that side).
    lo_open, hi_open : bool
        Whether the bound itself is excluded.

    Returns
    -------
    numpy.ndarray
        ``x`` as a float array (0-d for a scalar).

    Raises
    ------
    AscurveValueError
        Naming the first offending value and the interval it broke.

    Examples
    --------
    >>> check_array('gamma', [1.0, 1.26], 0.0, None, lo_open=True)
    array([1.  , 1.26])

    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise AscurveValueError('%s must be a real number or array, got %r' % (name, x)) \
            from None
    bad = ~np.isfinite(arr)
    if lo is not None:
        bad |= (arr <= lo) if lo_open else (arr < lo)
    if hi is not None:
        bad |= (arr >= hi) if hi_open else (arr > hi)
    if np.any(bad):
        value = float(arr[bad].flat[0])
        raise AscurveValueError('%s must be %s, got %r' % (
            name, _describe(lo, hi, lo_open, hi_open), value))
    return arr


def _describe(lo, hi, lo_open, hi_open):
    """Describe an interval for an error message (``'finite and > 0'``, ``'in [0, 1)'``)."""
    if lo is None and hi is None:
        return 'finite'
    if hi is None:
        return 'finite and %s %g' % ('>' if lo_open else '>=', lo)
    if lo is None:
        return 'finite and %s %g' % ('<' if hi_open else '<=', hi)
    return 'in %s%g, %g%s' % ('(' if lo_open else '[', lo, hi, ')' if hi_open else ']')


def _fmt(b):
    """Format an interval bound compactly (``0`` rather than ``0.0``)."""
    return '%g' % b
