"""Input validation shared by the whole core: one error type, three validators."""

import math
import numbers


class AscurveValueError(ValueError):
    """
    Raise for an invalid input to the ascurve_ros core.

    The message names the parameter, the value it got and the limit it broke, e.g.
    ``'vmax must be finite and > 0, got -1.0'``.
    """


def _as_float(name, x):
    """
    Convert a scalar to float, or raise an error naming the parameter.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    x : object
        Value to convert.

    Returns
    -------
    float
        The value as a Python float.

    """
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

    """
    v = _as_float(name, x)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise AscurveValueError('%s must be in [%s, %s], got %r' % (name, _fmt(lo), _fmt(hi), v))
    return v


def _fmt(b):
    """
    Format an interval bound compactly (``0`` rather than ``0.0``).

    Parameters
    ----------
    b : float
        The bound.

    Returns
    -------
    str
        Its shortest readable form.

    """
    return '%g' % b
