"""
Robustness analysis of a tuning: sensitivity curve (Fig. 9), insensitivity, a* map (Fig. 5).

All of it is eq. (12) evaluated on arrays. The frequency ratio ``r`` is the true natural
frequency over the model one, so a profile tuned for ``fn_tau`` meets the plant at
``r * fn_tau``.
"""

from dataclasses import dataclass
import math

import numpy as np

from .tuning import a_star, a_star_unchecked
from .validation import check_array, check_positive, check_range

#: Default ratios of the sensitivity curve (the span of the paper's Fig. 9 and more).
DEFAULT_RATIOS = np.linspace(0.5, 1.5, 1001)


def sensitivity_curve(beta, gamma, fn_tau, ratios=None):
    """
    Return eq. (12) against the true/model natural frequency ratio (the paper's Fig. 9).

    Parameters
    ----------
    beta : float
        Smoothness in [0, 1].
    gamma : float
        Asymmetry, > 0.
    fn_tau : float
        Model natural frequency times ``tau_m``, > 0.
    ratios : array_like or None
        True/model frequency ratios (> 0); default :data:`DEFAULT_RATIOS`.

    Returns
    -------
    ratios : numpy.ndarray
        The ratios used.
    a_star : numpy.ndarray
        ``a*(beta, gamma, ratio * fn_tau)``.

    Examples
    --------
    >>> ratios, a = sensitivity_curve(0.5, 1.26, 1.587, ratios=[0.9, 1.0, 1.1])
    >>> a.round(3)
    array([0.102, 0.   , 0.083])

    """
    b = check_range('beta', beta, 0.0, 1.0)
    g = check_positive('gamma', gamma)
    x = check_positive('fn_tau', fn_tau)
    r = DEFAULT_RATIOS.copy() if ratios is None else np.atleast_1d(
        check_array('ratios', ratios, 0.0, None, lo_open=True))
    return r, np.asarray(a_star(b, g, r * x), dtype=float)


@dataclass(frozen=True)
class Insensitivity:
    """
    Band of frequency ratios around 1 where eq. (12) stays below a tolerance.

    Attributes
    ----------
    width : float
        ``high - low`` (0 when ``a*`` at the model frequency already reaches the tolerance;
        ``inf`` when the band has no upper end).
    low : float
        Lower edge of the band (ratio); ``nan`` for an empty band, 0 if it reaches down to 0.
    high : float
        Upper edge of the band (ratio); ``nan`` for an empty band, ``inf`` if unbounded.
    tol : float
        The tolerance on ``a*``.

    """

    width: float
    low: float
    high: float
    tol: float = 0.05


#: fn tau_m over which the insensitivity band is searched (a stage's 1-1000 Hz mode times a
#: tau_m of 1 ms to 1 s); outside it the grid walk would need too many points.
FN_TAU_RANGE = (1e-3, 1e3)


def _edge(f, start, step, stop, chunk=2048):
    """Find where ``f`` first becomes >= 0 walking from ``start`` (f < 0) towards ``stop``."""
    # The walk evaluates ``f`` on a grid of spacing ``|step|`` (vectorised, chunk by chunk); the
    # first grid interval with a sign change is refined with Brent's method.
    from scipy.optimize import brentq  # on first use (see ascurve_ros.core)
    x0 = start
    while (stop - x0) * step > 0:
        n = int(min(chunk, math.ceil((stop - x0) / step)))
        xs = x0 + step * np.arange(1, n + 1)
        xs[-1] = xs[-1] if (stop - xs[-1]) * step > 0 else stop
        vals = f(xs)
        hit = np.flatnonzero(vals >= 0.0)
        if hit.size:
            i = hit[0]
            lo = x0 if i == 0 else xs[i - 1]
            hi = xs[i]
            if vals[i] == 0.0:
                return float(hi)
            return float(brentq(lambda u: float(f(np.array([u]))[0]), lo, hi,
                                xtol=1e-14, rtol=1e-13))
        x0 = xs[-1]
    return None


def insensitivity(beta, gamma, fn_tau, tol=0.05):
    """
    Return the contiguous band of ratios around 1 in which ``a* < tol`` (the paper's measure).

    The edges are bracketed on a grid much finer than the oscillation of eq. (12) in the ratio
    (at most 1/200 of its shortest period, and 1e-3) and refined with Brent's method to about
    1e-13. Above the ratio where the envelope ``2 / (pi beta gamma^2 r fn_tau)`` falls below
    ``tol`` the band cannot end, so it is reported unbounded.

    Parameters
    ----------
    beta : float
        Smoothness in [0, 1].
    gamma : float
        Asymmetry, > 0.
    fn_tau : float
        Model natural frequency times ``tau_m``, > 0.
    tol : float
        Tolerance on ``a*``, > 0 (paper: 0.05).

    Returns
    -------
    Insensitivity
        Width and edges of the band.

    Examples
    --------
    >>> round(insensitivity(0.5, 1.26, 1.587).width, 3)
    0.145

    """
    b = check_range('beta', beta, 0.0, 1.0)
    g = check_positive('gamma', gamma)
    x = check_range('fn_tau', fn_tau, *FN_TAU_RANGE)
    tol = check_positive('tol', tol)
    nan = float('nan')

    def f(r):
        return a_star_unchecked(b, g, r * x) - tol

    if f(np.array([1.0]))[0] >= 0.0:
        return Insensitivity(0.0, nan, nan, tol)
    if 2.0 / g < tol:
        # a* <= 2 / gamma everywhere (|sinc| <= 1): no ratio reaches the tolerance.
        return Insensitivity(math.inf, 0.0, math.inf, tol)
    step = min(1e-3, 2.0 / (g * x) / 200.0)
    low = _edge(f, 1.0, -step, 0.0)
    low = 0.0 if low is None else low
    # a* <= 2 / (pi beta gamma^2 r x): beyond r_env the band cannot end.
    r_env = 2.0 / (math.pi * b * g * g * x * tol) if b > 0 else math.inf
    # Without the envelope (beta = 0) a* reaches 2 / gamma >= tol once per period 2 / (g x).
    r_stop = max(2.0, r_env) if math.isfinite(r_env) else 2.0 + 4.0 / (g * x)
    high = _edge(f, 1.0, step, r_stop)
    high = math.inf if high is None else high
    return Insensitivity(high - low, low, high, tol)


def contour_map(fn_tau, betas, gammas):
    """
    Return eq. (12) over the gamma-beta plane (the paper's Fig. 5).

    Parameters
    ----------
    fn_tau : float
        Natural frequency times ``tau_m``, > 0.
    betas : array_like
        Smoothness values in [0, 1] (the columns).
    gammas : array_like
        Asymmetry values, > 0 (the rows).

    Returns
    -------
    numpy.ndarray
        ``a*`` with shape ``(len(gammas), len(betas))``.

    Examples
    --------
    >>> contour_map(1.587, [0.5, 1.0], [1.0, 1.26]).round(3)
    array([[0.467, 0.372],
           [0.   , 0.   ]])

    """
    x = check_positive('fn_tau', fn_tau)
    b = np.atleast_1d(check_array('betas', betas, 0.0, 1.0)).ravel()
    g = np.atleast_1d(check_array('gammas', gammas, 0.0, None, lo_open=True)).ravel()
    return np.asarray(a_star(b[np.newaxis, :], g[:, np.newaxis], x), dtype=float)
