"""
Tuning of the AS-curve: residual amplitude (eq. 12), free-vibration conditions, crater/chasm.

The AS-curve's deceleration phase places two sets of zeros on the imaginary axis, at multiples
of ``1/(beta gamma tau_m)`` (condition C1) and of ``1/(gamma tau_m)`` (condition C2). A *chasm*
puts one of them on the beam's vibratory pole, a *crater* puts both there (a double zero),
which keeps the residual vibration small over a wider band of modelling error.

Tuning modes are looked up in one explicit table (:data:`TUNERS`: crater, chasm, manual,
robust, dual); a new mode is one function with the signature
``f(fn, vmax, amax, beta=None, gamma=None, context=None) -> Tuning``, added to the table or with
:func:`register_tuner`.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, Optional

import numpy as np

from .validation import AscurveValueError, check_array, check_positive, check_range


#: Asymmetries a move may be given by hand (the server's ``gamma``, ``ascurve plan --gamma``):
#: from 1, below which the deceleration would peak at ``amax / gamma``, above the actuator's
#: ``amax``, to 64, a deceleration 64 times as long as the acceleration (the most robust
#: tuning chooses, so that any tuned shape can also be given by hand).
MOVE_GAMMA = (1.0, 64.0)


def check_move_gamma(gamma, name='gamma'):
    """
    Check an asymmetry given by hand for a move: finite and in :data:`MOVE_GAMMA`.

    Parameters
    ----------
    gamma : float
        Asymmetry.
    name : str
        Its name in the error message.

    Returns
    -------
    float
        ``float(gamma)``.

    Raises
    ------
    AscurveValueError
        Outside the range; below 1 the message gives the deceleration's peak as a multiple of
        ``amax``.

    Examples
    --------
    >>> check_move_gamma(0.5)
    Traceback (most recent call last):
    ...
    ascurve_ros.core.validation.AscurveValueError: gamma must be in [1, 64], got 0.5: below 1 \
the deceleration peaks at amax / gamma = 2 amax, above the acceleration limit

    """
    try:
        return check_range(name, gamma, *MOVE_GAMMA)
    except AscurveValueError as e:
        if isinstance(gamma, (int, float)) and 0.0 < gamma < MOVE_GAMMA[0]:
            raise AscurveValueError('%s: below 1 the deceleration peaks at amax / gamma = %.3g '
                                    'amax, above the acceleration limit' % (e, 1.0 / gamma)) \
                from None
        raise


def tau_m(vmax, amax):
    """
    Return the time the actuator needs to reach ``vmax`` at ``amax`` (eq. 2).

    Parameters
    ----------
    vmax : float
        Maximum velocity [m/s], finite and > 0.
    amax : float
        Maximum acceleration [m/s^2], finite and > 0.

    Returns
    -------
    float
        ``tau_m = vmax / amax`` [s].

    Examples
    --------
    >>> round(tau_m(0.14, 1.4), 12)
    0.1

    """
    return check_positive('vmax', vmax) / check_positive('amax', amax)


def a_star(beta, gamma, fn_tau):
    """
    Return the dimensionless residual vibration amplitude of eq. (12).

    ``a* = 2 / (pi beta gamma^2 fn_tau) |sin(pi beta gamma fn_tau) sin(pi gamma fn_tau)|``,
    written as ``2 / gamma |sinc(beta gamma fn_tau) sin(pi gamma fn_tau)|`` so that the
    ``beta -> 0`` limit (trapezoid, ``2 |sin(pi gamma fn_tau)| / gamma``) needs no special case.
    Arguments broadcast against each other (numpy rules).

    Parameters
    ----------
    beta : array_like
        Smoothness in [0, 1].
    gamma : array_like
        Asymmetry, > 0.
    fn_tau : array_like
        Natural frequency times ``tau_m`` (dimensionless), > 0.

    Returns
    -------
    float or numpy.ndarray
        Residual amplitude divided by ``amax`` (deceleration phase only, undamped beam);
        a float for scalar inputs.

    Examples
    --------
    >>> a_star(0.5, 1.26, 1.587) < 1e-3  # the paper's crater: a double zero on the pole
    True
    >>> round(a_star(0.5, 1.0, 1.587), 3)  # the S-curve
    0.467

    """
    b = check_array('beta', beta, 0.0, 1.0)
    g = check_array('gamma', gamma, 0.0, None, lo_open=True)
    x = check_array('fn_tau', fn_tau, 0.0, None, lo_open=True)
    out = a_star_unchecked(b, g, x)
    return float(out) if np.ndim(out) == 0 else out


def a_star_unchecked(beta, gamma, fn_tau):
    """Evaluate eq. (12) on validated float arrays (inner loops of the analysis)."""
    return 2.0 / gamma * np.abs(np.sinc(beta * gamma * fn_tau) * np.sin(np.pi * gamma * fn_tau))


def _near_integer(x, tol):
    """Return the integer >= 1 within ``tol`` (relative, absolute below 1) of ``x``, or None."""
    if not math.isfinite(x):
        return None
    n = int(round(x))
    if n >= 1 and abs(x - n) <= tol * max(1.0, abs(x)):
        return n
    return None


def free_vibration_conditions(beta, gamma, fn_tau, tol=1e-9):
    """
    Check the free-vibration conditions C1 and C2 of the paper.

    C1: ``beta gamma fn_tau = k``; C2: ``gamma fn_tau = m``, with ``k, m`` positive integers.

    Parameters
    ----------
    beta : float
        Smoothness in [0, 1] (C1 never holds for ``beta = 0``).
    gamma : float
        Asymmetry, > 0.
    fn_tau : float
        Natural frequency times ``tau_m``, > 0.
    tol : float
        Relative tolerance of the integer test.

    Returns
    -------
    dict
        ``c1``, ``c2`` (bool) and ``k``, ``m`` (the integers, or ``None`` when not met).

    Examples
    --------
    >>> free_vibration_conditions(0.5, 1.26, 1.587, tol=1e-3)
    {'c1': True, 'c2': True, 'k': 1, 'm': 2}

    """
    b = check_range('beta', beta, 0.0, 1.0)
    g = _check_gamma(gamma)
    x = check_positive('fn_tau', fn_tau)
    check_positive('tol', tol)
    k = _near_integer(b * g * x, tol)
    m = _near_integer(g * x, tol)
    return {'c1': k is not None, 'c2': m is not None, 'k': k, 'm': m}


def _check_gamma(gamma):
    """Validate the asymmetry (finite and > 0)."""
    return check_positive('gamma', gamma)


@dataclass(frozen=True)
class Tuning:
    """
    Result of a tuning: the profile shape and what it achieves on the model.

    Attributes
    ----------
    beta : float
        Smoothness in [0, 1].
    gamma : float
        Asymmetry (> 0).
    mode : str
        Tuning mode that produced it (``'crater'``, ``'chasm'``, ``'manual'``, ...).
    k : int or None
        C1 integer ``beta gamma fn tau_m`` when C1 holds.
    m : int or None
        C2 integer ``gamma fn tau_m`` when C2 holds.
    fn_tau : float
        Model natural frequency times ``tau_m``.
    a_star : float
        Eq. (12) at the model frequency.

    """

    beta: float
    gamma: float
    mode: str
    k: Optional[int]
    m: Optional[int]
    fn_tau: float
    a_star: float

    def as_dict(self):
        """Return the fields as a plain dict (for JSON and diagnostics)."""
        return {'beta': self.beta, 'gamma': self.gamma, 'mode': self.mode, 'k': self.k,
                'm': self.m, 'fn_tau': self.fn_tau, 'a_star': self.a_star}


def _make_tuning(mode, beta, gamma, fn_tau):
    """Build a :class:`Tuning` of validated values, with its C1/C2 integers and eq. (12)."""
    cond = free_vibration_conditions(beta, gamma, fn_tau)
    return Tuning(beta=float(beta), gamma=float(gamma), mode=mode, k=cond['k'], m=cond['m'],
                  fn_tau=float(fn_tau), a_star=a_star(beta, gamma, fn_tau))


def _fn_tau(fn, vmax, amax):
    """Validate a tuner's inputs and return ``fn * tau_m``."""
    x = check_positive('fn', fn) * tau_m(vmax, amax)
    if not math.isfinite(x) or x == 0.0:
        raise AscurveValueError('fn * tau_m must be finite and > 0, got %r (fn=%r, vmax=%r, '
                                'amax=%r)' % (x, fn, vmax, amax))
    return x


def _smallest_m(fn_tau):
    """Return the smallest integer ``m >= fn_tau``, at least 1 (step S2: ``gamma >= 1``)."""
    return max(1, int(math.ceil(fn_tau * (1.0 - 1e-12))))


def tune_crater(fn, vmax, amax, beta=None, gamma=None, context=None):
    """
    Tune the AS-curve to a crater (both C1 and C2), by the paper's algorithm S1-S3.

    S1 ``tau_m = vmax / amax``; S2 the smallest integer ``m >= fn tau_m`` and
    ``gamma = m / (fn tau_m)``; S3 ``beta = 1 / m`` (C1 with ``k = 1``).

    Parameters
    ----------
    fn : float
        Model natural frequency [Hz], > 0.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    beta, gamma : None
        Not used (the crater fixes both); accepted for a uniform tuner signature.
    context : MoveContext or None
        Not used (the crater depends on the model frequency and limits only).

    Returns
    -------
    Tuning
        ``mode = 'crater'``, ``k = 1``.

    Examples
    --------
    >>> t = tune_crater(15.87, 0.14, 1.4)  # the paper's example, fn tau_m = 1.587
    >>> t.beta, round(t.gamma, 2), t.k, t.m
    (0.5, 1.26, 1, 2)

    """
    x = _fn_tau(fn, vmax, amax)
    m = _smallest_m(x)
    return _make_tuning('crater', 1.0 / m, m / x, x)


def tune_chasm(fn, vmax, amax, beta=0.75, gamma=None, context=None):
    """
    Tune the AS-curve to a chasm: gamma by step S2 (C2), beta as given.

    Parameters
    ----------
    fn : float
        Model natural frequency [Hz], > 0.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    beta : float or None
        Smoothness in [0, 1]; ``None`` means the paper's 0.75.
    gamma : None
        Not used (S2 fixes it).
    context : MoveContext or None
        Not used.

    Returns
    -------
    Tuning
        ``mode = 'chasm'``.

    Examples
    --------
    >>> t = tune_chasm(15.87, 0.14, 1.4)
    >>> t.beta, round(t.gamma, 2), t.m
    (0.75, 1.26, 2)

    """
    x = _fn_tau(fn, vmax, amax)
    b = check_range('beta', 0.75 if beta is None else beta, 0.0, 1.0)
    m = _smallest_m(x)
    return _make_tuning('chasm', b, m / x, x)


def tune_manual(fn, vmax, amax, beta=None, gamma=None, context=None):
    """
    Use the given beta and gamma, reporting which conditions they meet on the model.

    Parameters
    ----------
    fn : float
        Model natural frequency [Hz], > 0.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    beta : float
        Smoothness in [0, 1] (required).
    gamma : float
        Asymmetry in :data:`MOVE_GAMMA` (required).
    context : MoveContext or None
        Not used.

    Returns
    -------
    Tuning
        ``mode = 'manual'``.

    Examples
    --------
    >>> t = tune_manual(15.87, 0.14, 1.4, beta=0.5, gamma=1.0)  # the S-curve
    >>> t.k, t.m, round(t.a_star, 3)
    (None, None, 0.467)

    """
    x = _fn_tau(fn, vmax, amax)
    if beta is None or gamma is None:
        missing = [n for n, v in (('beta', beta), ('gamma', gamma)) if v is None]
        raise AscurveValueError('manual tuning needs beta and gamma, but %s %s not given'
                                % (' and '.join(missing), 'is' if len(missing) == 1 else 'are'))
    b = check_range('beta', beta, 0.0, 1.0)
    g = check_move_gamma(gamma)
    return _make_tuning('manual', b, g, x)


#: The searches of ``robust`` tuning (:func:`ascurve_ros.core.robust.tune_robust`).
SEARCHES = ('fast', 'thorough')
#: The values of a profile server's ``robust_search``: a search, or ``auto``
#: (:func:`ascurve_ros.core.planning.search_of`).
SEARCH_POLICIES = SEARCHES + ('auto',)


@dataclass(frozen=True)
class MoveContext:
    """
    What a move-aware tuning mode needs besides the model frequency and the limits.

    Attributes
    ----------
    distance : float
        Length of the move [m] (its sign does not matter).
    band : float
        Relative half-width of the uncertainty band of the model frequency (0.1 = +-10 %).
    damping_ratio : float
        Model damping ratio.
    jmax : float or None
        Jerk limit [m/s^3], or None for none.
    tol : float
        Settling tolerance on the tip acceleration [m/s^2].
    modes : tuple or None
        Several modes ``(frequency_hz, damping_ratio, band)`` instead of the model frequency,
        ``band`` and ``damping_ratio`` (``robust`` minimises the worst over all; ``dual``
        needs two).
    search : str
        The search of ``robust`` tuning: ``'fast'`` or ``'thorough'``
        (:func:`ascurve_ros.core.robust.tune_robust`).

    """

    distance: float
    band: float = 0.1
    damping_ratio: float = 0.0
    jmax: Optional[float] = None
    tol: float = 0.1
    modes: Optional[tuple] = None
    search: str = 'fast'


def _tune_robust(fn, vmax, amax, beta=None, gamma=None, context=None):
    """Run ``robust`` tuning (:mod:`.robust` builds on this module, so it is imported on use)."""
    from .robust import _robust_mode
    return _robust_mode(fn, vmax, amax, beta=beta, gamma=gamma, context=context)


def _tune_dual(fn, vmax, amax, beta=None, gamma=None, context=None):
    """Run ``dual`` tuning (in :mod:`.robust`, imported on use like ``robust``)."""
    from .robust import _dual_mode
    return _dual_mode(fn, vmax, amax, beta=beta, gamma=gamma, context=context)


#: Registry of tuning modes: name ->
#: ``f(fn, vmax, amax, beta=None, gamma=None, context=None) -> Tuning``.
TUNERS: Dict[str, Callable[..., Tuning]] = {
    'crater': tune_crater,
    'chasm': tune_chasm,
    'manual': tune_manual,
    'robust': _tune_robust,
    'dual': _tune_dual,
}


def register_tuner(name, func):
    """
    Add a tuning mode to :data:`TUNERS` (used by modes built outside this module).

    Parameters
    ----------
    name : str
        Mode name, as passed to :func:`tune`.
    func : callable
        ``func(fn, vmax, amax, beta=None, gamma=None, context=None) -> Tuning``.

    Raises
    ------
    AscurveValueError
        If the name is already taken or ``func`` is not callable.

    Examples
    --------
    >>> register_tuner('crater', tune_crater)
    Traceback (most recent call last):
    ...
    ascurve_ros.core.validation.AscurveValueError: tuning mode 'crater' is already registered

    """
    if not isinstance(name, str) or not name:
        raise AscurveValueError('tuning mode name must be a non-empty string, got %r' % (name,))
    if name in TUNERS:
        raise AscurveValueError('tuning mode %r is already registered' % name)
    if not callable(func):
        raise AscurveValueError('tuner for %r must be callable, got %r' % (name, func))
    TUNERS[name] = func


def tune(mode, fn, vmax, amax, *, beta=None, gamma=None, context=None):
    """
    Tune a move for the model frequency ``fn`` with the named mode.

    Parameters
    ----------
    mode : str
        One of :data:`TUNERS` (``'crater'``, ``'chasm'``, ``'manual'``, ...).
    fn : float
        Model natural frequency [Hz], > 0.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    beta, gamma : float or None
        Mode-specific: ``chasm`` takes ``beta``; ``manual`` needs both.
    context : MoveContext or None
        The move and its uncertainty, for move-aware modes (``robust`` needs it).

    Returns
    -------
    Tuning
        The tuned shape.

    Raises
    ------
    AscurveValueError
        For an unknown mode or an invalid input.

    Examples
    --------
    >>> round(tune('crater', 15.87, 0.14, 1.4).gamma, 2)
    1.26
    >>> tune('chasm', 15.87, 0.14, 1.4, beta=0.6).beta
    0.6
    >>> r = tune('robust', 15.87, 0.14, 1.4, context=MoveContext(
    ...     distance=0.27, band=0.1, damping_ratio=0.015, jmax=28.0))
    >>> r.worst_settled_at_s < r.crater_worst_settled_at_s
    True

    """
    try:
        tuner = TUNERS[mode]
    except (KeyError, TypeError):
        raise AscurveValueError('tuning mode must be one of %s, got %r'
                                % (', '.join(sorted(TUNERS)), mode)) from None
    return tuner(fn, vmax, amax, beta=beta, gamma=gamma, context=context)
