"""
Robust, damping-aware tuning: the beta and gamma that minimise the worst-case settling instant.

The crater of the paper places a double zero on the *model* pole and ignores damping and the
ringing left from the acceleration phase. Here the whole move is taken into account: for a
given move (distance, limits, optional jerk limit) and a band of possible true frequencies
``fn (1 +- band)``, every candidate ``(beta, gamma)`` is planned, the exact residual vibration
after the end of the move is computed for all frequencies of the band at once, and the
candidate whose *worst* settling instant over the band is smallest wins.

The settling instant of a move is ``max(end of move, last time |x2''| >= tol)``: the stage has to
arrive and the tip has to be inside the band. After the end of the move the tip acceleration is a
free damped sinusoid, so it is fixed by the state there. The beam equation
``x2'' + 2 zeta wn x2' + wn^2 x2 = -x1''`` maps a step ``dJ`` of the base jerk at ``t_i`` to
``x2'' = -dJ h1(t - t_i)`` and a step ``dA`` of the base acceleration (``beta = 0``) to
``-dA h2(t - t_i)``, with ``h1 = exp(-sigma t) sin(wd t) / wd`` and
``h2 = exp(-sigma t) (cos(wd t) - sigma / wd sin(wd t))``. Summing these over the kinks of the
profile gives the residual phasor for a whole vector of frequencies in a few numpy operations,
which makes a grid search per goal cheap. The short list is then checked with the exact
settling instant of :mod:`ascurve_ros.core.beam`.

Search (deterministic): a coarse grid over ``beta in [beta_min, 1]`` (``beta_min`` from the jerk
limit) and ``gamma in [1, gamma_max]`` (``gamma >= 1`` keeps the deceleration within
``amax``), ranked by the envelope bound of the settling instant, then a fine grid around the
best coarse points, then the exact instant on a dense band for the best few. The crater is
always among the candidates, so the result is never worse than the crater on the sampled band;
when nothing beats it, the crater is returned with the reason.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .beam import Beam, settling
from .profile import plan_move
from .tuning import (a_star, free_vibration_conditions, register_tuner, tau_m, tune_crater,
                     Tuning)
from .validation import AscurveValueError, check_damping, check_positive, check_range

#: Coarse and fine grid steps of the search in beta and gamma.
COARSE_STEP = 0.05
FINE_STEP = 0.01
#: Upper end of the gamma search.
GAMMA_MAX = 2.5
#: Frequencies over the band used while searching, and for the final (exact) check.
N_BAND_SEARCH = 41
N_BAND_CHECK = 201
#: How many of the best coarse candidates are refined on the fine grid.
N_REFINE = 3


@dataclass(frozen=True)
class RobustTuning(Tuning):
    """
    A :class:`Tuning` chosen for the worst case over a frequency band.

    Attributes
    ----------
    worst_settled_at_s : float
        Worst settling instant from the move's start over the band (exact, on
        ``N_BAND_CHECK`` frequencies).
    worst_frequency_hz : float
        True frequency at which that worst case happens.
    crater_worst_settled_at_s : float
        The same figure for the paper's crater on the same move and band.
    move_duration_s : float
        Duration of the chosen move.
    band : float
        Relative half-width of the frequency band.
    fallback : str or None
        Why the crater was kept, when it was.
    candidates : int
        Number of (beta, gamma) pairs planned.

    """

    worst_settled_at_s: float = math.nan
    worst_frequency_hz: float = math.nan
    crater_worst_settled_at_s: float = math.nan
    move_duration_s: float = math.nan
    band: float = math.nan
    fallback: Optional[str] = None
    candidates: int = 0

    def as_dict(self):
        """
        Return the fields as a plain dict (for JSON and diagnostics).

        Returns
        -------
        dict
            Field name to value.

        """
        out = super().as_dict()
        out.update(worst_settled_at_s=self.worst_settled_at_s,
                   worst_frequency_hz=self.worst_frequency_hz,
                   crater_worst_settled_at_s=self.crater_worst_settled_at_s,
                   move_duration_s=self.move_duration_s, band=self.band,
                   fallback=self.fallback, candidates=self.candidates)
        return out


def _kinks(profile):
    """
    Return the instants and sizes of the jerk and acceleration steps of a planned move.

    Parameters
    ----------
    profile : MoveProfile
        The planned move.

    Returns
    -------
    (t, dj, da) : tuple of numpy.ndarray
        Times of the steps, the jerk step and the acceleration step at each.

    """
    t0 = np.asarray(profile.t0, dtype=float)
    jerk = np.asarray(profile.jerk, dtype=float)
    a0 = np.asarray(profile.a0, dtype=float)
    a_end = a0 + jerk * np.asarray(profile.durations, dtype=float)
    t = np.append(t0, profile.duration)
    dj = np.diff(np.concatenate(([0.0], jerk, [0.0])))
    # Acceleration step at each boundary: the new segment's a0 minus the previous one's end
    # (zero up to rounding unless beta = 0).
    da = np.concatenate((a0, [0.0])) - np.concatenate(([0.0], a_end))
    return t, dj, da


def residual_phasor(profile, frequencies_hz, damping_ratio):
    """
    Return the free tip-acceleration ringing after the move for many true frequencies at once.

    After the end ``T`` of the move, ``x2''(T + s) = exp(-sigma s) (A cos(wd s) + B sin(wd s))``.

    Parameters
    ----------
    profile : MoveProfile
        The planned move.
    frequencies_hz : array_like
        True natural frequencies [Hz], > 0.
    damping_ratio : float
        Damping ratio in [0, 1).

    Returns
    -------
    (a, b) : tuple of numpy.ndarray
        The coefficients ``A`` and ``B`` per frequency [m/s^2].

    """
    f = np.asarray(frequencies_hz, dtype=float)
    wn = 2.0 * np.pi * f
    sigma = damping_ratio * wn
    wd = wn * math.sqrt(1.0 - damping_ratio ** 2)
    t, dj, da = _kinks(profile)
    lag = profile.duration - t  # >= 0: how long ago each step happened, seen from the end
    decay = np.exp(-np.outer(sigma, lag))
    c = np.cos(np.outer(wd, lag))
    s = np.sin(np.outer(wd, lag))
    # h1 = e^{-sig u} sin(wd u)/wd ; its derivative gives the cosine term of the free response.
    # Free response after T of each step, written as A cos(wd s) + B sin(wd s) times e^{-sig s}.
    # A step response term e^{-sig (s+L)} [p cos(wd (s+L)) + q sin(wd (s+L))] expands to
    # e^{-sig s} e^{-sig L} [(p cL + q sL) cos(wd s) + (q cL - p sL) sin(wd s)].
    ratio = (sigma / wd)[:, None]
    p = -da[None, :] * np.ones_like(c)
    q = -dj[None, :] / wd[:, None] + da[None, :] * ratio
    a = (decay * (p * c + q * s)).sum(axis=1)
    b = (decay * (q * c - p * s)).sum(axis=1)
    return a, b


def envelope_settled_at(profile, frequencies_hz, damping_ratio, tol):
    """
    Return an upper bound of the settling instant for many true frequencies at once.

    The bound is ``T + ln(R / tol) / sigma`` (``T`` where the residual envelope ``R`` at the end
    is already below ``tol``); the exact instant is at most half a period earlier.

    Parameters
    ----------
    profile : MoveProfile
        The planned move.
    frequencies_hz : array_like
        True natural frequencies [Hz].
    damping_ratio : float
        Damping ratio in [0, 1).
    tol : float
        Tolerance on ``|x2''|`` [m/s^2].

    Returns
    -------
    numpy.ndarray
        Bound of the settling instant from the move's start [s] (``inf`` if never settled).

    """
    a, b = residual_phasor(profile, frequencies_hz, damping_ratio)
    r = np.hypot(a, b)
    sigma = damping_ratio * 2.0 * np.pi * np.asarray(frequencies_hz, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        extra = np.where(r > tol, np.log(np.maximum(r, tol) / tol) / sigma, 0.0)
    extra = np.where((r > tol) & (sigma == 0.0), np.inf, extra)
    return profile.duration + extra


def settled_at(profile, beam, tol):
    """
    Return the settling instant of a move: ``max(end of move, last |x2''| >= tol)`` (exact).

    Parameters
    ----------
    profile : MoveProfile
        The planned move.
    beam : Beam
        The true beam.
    tol : float
        Tolerance on ``|x2''|`` [m/s^2].

    Returns
    -------
    float
        Seconds from the move's start.

    """
    return max(profile.duration, settling(profile, beam, tol).settled_at_s)


def worst_case(profile, fn, band, damping_ratio, tol, n=N_BAND_CHECK):
    """
    Return the worst exact settling instant of a move over the band ``fn (1 +- band)``.

    Where the envelope bound already equals the end of the move the exact instant is the end
    too; the exact (scalar) computation is done only for the other frequencies.

    Parameters
    ----------
    profile : MoveProfile
        The planned move.
    fn : float
        Model natural frequency [Hz].
    band : float
        Relative half-width of the band.
    damping_ratio : float
        Damping ratio in [0, 1).
    tol : float
        Tolerance [m/s^2].
    n : int
        Number of frequencies, evenly spaced over the band (both ends included).

    Returns
    -------
    (float, float)
        Worst settling instant [s] and the frequency [Hz] where it happens.

    """
    freqs = fn * np.linspace(1.0 - band, 1.0 + band, n)
    values = envelope_settled_at(profile, freqs, damping_ratio, tol)
    for i in np.nonzero(values > profile.duration)[0]:
        values[i] = settled_at(profile, Beam(freqs[i], damping_ratio), tol)
    i = int(np.argmax(values))
    return float(values[i]), float(freqs[i])


def _lower_bound(bound, frequencies_hz, duration):
    """Return the smallest worst case the exact instants can have, given their bounds."""
    half_period = 0.5 / np.asarray(frequencies_hz, dtype=float)
    return max(duration, float(np.max(bound - half_period)))


def _grid(lo, hi, step):
    """Return ``lo .. hi`` in steps of ``step`` (both ends included)."""
    n = max(1, int(math.floor((hi - lo) / step + 1e-9)))
    return np.unique(np.append(lo + step * np.arange(n + 1), hi).clip(lo, hi))


def tune_robust(fn, vmax, amax, distance, band=0.1, damping_ratio=0.0, jmax=None, tol=0.1):
    """
    Choose beta and gamma minimising the worst-case settling instant over a frequency band.

    Parameters
    ----------
    fn : float
        Model natural frequency [Hz], > 0.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    distance : float
        Length of the move [m], != 0 (the sign does not matter).
    band : float
        Relative half-width of the uncertainty band of ``fn``, in [0, 0.5].
    damping_ratio : float
        Model damping ratio in [0, 1).
    jmax : float or None
        Jerk limit [m/s^3], > 0, or None for none.
    tol : float
        Settling tolerance on the tip acceleration [m/s^2], > 0.

    Returns
    -------
    RobustTuning
        The chosen shape with its worst case and the crater's on the same band.

    Raises
    ------
    AscurveValueError
        For invalid input, or a jerk limit that no beta in (0, 1] satisfies.

    """
    fn = check_positive('fn', fn)
    tm = tau_m(vmax, amax)
    vmax, amax = float(vmax), float(amax)
    d = abs(check_range('distance', distance, -math.inf, math.inf))
    if d == 0.0:
        raise AscurveValueError('distance must be non-zero, got %r' % (distance,))
    band = check_range('band', band, 0.0, 0.5)
    zeta = check_damping('damping_ratio', damping_ratio)
    tol = check_positive('tol', tol)
    beta_min = 0.0
    if jmax is not None:
        jmax = check_positive('jmax', jmax)
        beta_min = amax / (jmax * tm)
        if beta_min > 1.0:
            raise AscurveValueError(
                'jmax = %r is below the smallest jerk amax^2/vmax = %r that any beta in [0, 1] '
                'gives with these limits' % (jmax, amax / tm))

    search_f = fn * np.linspace(1.0 - band, 1.0 + band, N_BAND_SEARCH)
    cache = {}

    def score(beta, gamma):
        # Rounded only to recognise a pair met twice; the move is planned with the exact values
        # (rounding beta_min down would break the jerk limit).
        key = (round(float(beta), 9), round(float(gamma), 9))
        if key not in cache:
            prof = plan_move(0.0, d, vmax=vmax, amax=amax, beta=float(beta), gamma=float(gamma))
            bound = envelope_settled_at(prof, search_f, zeta, tol)
            cache[key] = (float(bound.max()), _lower_bound(bound, search_f, prof.duration), prof)
        return cache[key][0]

    crater = tune_crater(fn, vmax, amax)
    crater_ok = crater.beta >= beta_min - 1e-12
    b_lo = beta_min if beta_min > 0.0 else COARSE_STEP
    coarse = [(b, g) for b in _grid(b_lo, 1.0, COARSE_STEP)
              for g in _grid(1.0, GAMMA_MAX, COARSE_STEP)]
    if crater_ok:
        coarse.append((crater.beta, crater.gamma))
    ranked = sorted(coarse, key=lambda bg: (score(*bg), bg))
    for b0, g0 in ranked[:N_REFINE]:
        for b in _grid(max(b_lo, b0 - COARSE_STEP), min(1.0, b0 + COARSE_STEP), FINE_STEP):
            for g in _grid(max(1.0, g0 - COARSE_STEP), min(GAMMA_MAX, g0 + COARSE_STEP),
                           FINE_STEP):
                score(b, g)
    # Branch and bound on the exact worst case over the search band: a candidate whose lower
    # bound is not below the best exact worst case found so far cannot win.
    best, best_value = None, (math.inf, math.inf)
    for key in sorted(cache, key=lambda k: (cache[k][1], cache[k][0], k)):
        if cache[key][1] > best_value[0]:
            break
        prof = cache[key][2]
        # Ties on the worst case go to the shorter move.
        value = (worst_case(prof, fn, band, zeta, tol, n=N_BAND_SEARCH)[0], prof.duration)
        if value < best_value:
            best, best_value = key, value
    crater_prof = plan_move(0.0, d, vmax=vmax, amax=amax, beta=crater.beta, gamma=crater.gamma)
    crater_worst = worst_case(crater_prof, fn, band, zeta, tol)
    prof = cache[best][2]
    beta, gamma = prof.beta, prof.gamma
    worst, worst_f = worst_case(prof, fn, band, zeta, tol)
    fallback = None
    if crater_ok and worst >= crater_worst[0]:
        fallback = ("no (beta, gamma) found with a worst case below the crater's %.4f s"
                    % crater_worst[0])
        beta, gamma = crater.beta, crater.gamma
        prof = crater_prof
        worst, worst_f = crater_worst
    x = fn * tm
    cond = free_vibration_conditions(beta, gamma, x, tol=1e-6)
    return RobustTuning(beta=float(beta), gamma=float(gamma), mode='robust', k=cond['k'],
                        m=cond['m'], fn_tau=x, a_star=float(a_star(beta, gamma, x)),
                        worst_settled_at_s=worst, worst_frequency_hz=worst_f,
                        crater_worst_settled_at_s=crater_worst[0],
                        move_duration_s=prof.duration, band=band, fallback=fallback,
                        candidates=len(cache))


def _robust_mode(fn, vmax, amax, beta=None, gamma=None, context=None):
    """
    Adapt :func:`tune_robust` to the tuner signature of :func:`ascurve_ros.core.tuning.tune`.

    Parameters
    ----------
    fn, vmax, amax : float
        Model natural frequency [Hz] and actuator limits.
    beta, gamma : None
        Not used (the search chooses both).
    context : MoveContext
        The move (distance), band, damping, jerk limit and tolerance (required).

    Returns
    -------
    RobustTuning
        The chosen shape.

    """
    if context is None:
        raise AscurveValueError('robust tuning needs the move (distance, band, damping, '
                                'jerk limit, tolerance): pass context=MoveContext(...)')
    return tune_robust(fn, vmax, amax, context.distance, band=context.band,
                       damping_ratio=context.damping_ratio, jmax=context.jmax, tol=context.tol)


register_tuner('robust', _robust_mode)
