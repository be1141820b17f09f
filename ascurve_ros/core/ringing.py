"""
Exact residual ringing and settling instants of AS-curve moves, for grids of shapes at once.

A move's base acceleration changes slope at eight instants (four per phase), so the free
tip acceleration after the move is a closed form in a few complex exponentials. With
``p = -sigma + i wd``, ``E(z) = (1 - exp(-z)) / z``, the peak acceleration ``A``, the jerk
time ``tj`` and ``t1 = tj + ta`` (jerk plus constant-acceleration time) of the acceleration
phase, ``t_a = t1 + tj`` and the duration ``T``, the tip acceleration ``s`` after the end is
``Re(w exp(p s))`` with

``w = i A p / wd * (exp(p T) E(p tj) (1 - exp(-p t1))
- exp(p gamma t_a) E(p gamma tj) (1 - exp(-p gamma t1)) / gamma)``.

``E`` makes ``beta = 0`` (acceleration steps) the same formula. The last exit of ``|x2''|``
from the band is then solved in closed form per period (Newton's method on a concave
function, started on the side where it converges monotonically), which gives the exact
settling instant of every ``(beta, gamma, frequency)`` of a grid in a few numpy operations.
:mod:`ascurve_ros.core.beam` computes the same instant segment by segment; the tests compare
the two.
"""

from dataclasses import dataclass
import functools
import math

import numpy as np

#: Newton iterations of the last-exit solve: enough for 1e-12 s away from a tangency.
NEWTON_ITERATIONS = 6
#: Largest change of the ringing's phase between neighbouring frequencies (in half periods)
#: for an interval of a band sweep to count as resolved, and the safety factor on the rate.
MAX_PHASE_STEP = 0.125
PHASE_RATE_MARGIN = 1.5
#: Windows of :func:`window_worst` are evaluated by recurrence along frequency when they are
#: evenly spaced (steps equal within this fraction of the frequency).
EVEN_STEP = 64 * np.finfo(float).eps
#: The arrays of :func:`move_timing`, in the order the compiled kernel gives them.
TIMING_KEYS = ('tj', 't1', 'tv', 'peak', 'duration')


def move_timing(distance, vmax, amax, beta, gamma):
    """
    Return the phase timing of AS-curve moves, exactly as :func:`plan_move` plans them.

    Parameters
    ----------
    distance : float
        Length of the move [m], > 0.
    vmax, amax : float
        Limits [m/s, m/s^2], > 0 (validated by the caller).
    beta, gamma : array_like
        Shapes (broadcast against each other).

    Returns
    -------
    dict
        ``tj`` (jerk time of the acceleration phase), ``t1`` (``tj + ta``), ``tv`` (cruise),
        ``peak`` (peak acceleration) and ``duration`` arrays [s, m/s^2].

    Examples
    --------
    >>> t = move_timing(0.27, 0.14, 1.4, 0.5, 1.26)
    >>> round(float(t['duration']), 6)
    2.098071

    """
    beta, gamma = np.broadcast_arrays(np.asarray(beta, dtype=float),
                                      np.asarray(gamma, dtype=float))
    t = kernels().timing_arrays(float(distance), float(vmax), float(amax),
                                as_kernel_array(beta.ravel()), as_kernel_array(gamma.ravel()))
    return {key: t[i].reshape(beta.shape) for i, key in enumerate(TIMING_KEYS)}


def _unit_pole(zeta):
    """Return ``p / fn`` for a damping ratio: ``2 pi (-zeta + i sqrt(1 - zeta^2))``."""
    return 2.0 * np.pi * complex(-zeta, math.sqrt(1.0 - zeta * zeta))


def _exp_grid(pu, f0, df, n, x):
    """Return ``exp(pu f_j x)`` for ``f_j = f0 + j df``, shape ``(n, K)``, by recurrence."""
    x = np.atleast_1d(x)
    if n < 8:
        return np.exp(pu * np.outer(f0 + df * np.arange(n), x))
    out = np.empty((n, x.size), dtype=complex)
    out[0] = np.exp(pu * f0 * x)
    out[1:] = np.exp(pu * df * x)
    if x.size >= 256:
        for j in range(1, n):
            np.multiply(out[j - 1], out[j], out=out[j])
        return out
    return np.cumprod(out, axis=0, out=out)


def _combine(pu, f, timing, gamma, e_t, e_tj, e_t1, e_gtj, e_gt1):
    """Return the phasor ``w`` from the exponentials of the move's instants (see module)."""
    # With q = 1 / (p tj): E(p tj) = (1 - e_tj) q and E(p gamma tj) e_gtj = (e_gtj - 1) q /
    # gamma, and the factor i A p / wd times 1 / p is i A / wd: per column A / tj, per row
    # i / wd. Columns with (nearly) no jerk time take the limit E -> 1 - p tj / 2.
    tj = np.atleast_1d(timing['tj'])
    peak = np.atleast_1d(timing['peak'])
    p = pu * f
    wd = np.abs(p.imag)
    small = tj * np.max(np.abs(p)) < 1e-7
    acc = e_t * (1.0 - e_tj) * (1.0 - e_t1)
    dec = (e_gtj - 1.0) * (e_gt1 - 1.0)
    with np.errstate(divide='ignore', invalid='ignore'):
        w = (acc - dec / gamma ** 2) * (peak / tj)
    if small.any():
        ps = p * np.ones_like(tj)
        acc0 = e_t * (1.0 - ps * tj / 2.0) * (1.0 - e_t1)
        dec0 = e_gtj * (1.0 - ps * gamma * tj / 2.0) * (e_gt1 - 1.0) / gamma
        w = np.where(small, ps * (acc0 - dec0) * peak, w)
    return w * (1j / wd)


def band_phasor(timing, gamma, f0, df, n, zeta):
    """
    Return the end-of-move phasors on the frequency grid ``f0 + j df`` (``j < n``).

    Parameters
    ----------
    timing : dict
        Output of :func:`move_timing` for ``K`` moves.
    gamma : numpy.ndarray
        Their asymmetries (``K``).
    f0, df : float
        First frequency and step [Hz].
    n : int
        Number of frequencies.
    zeta : float
        Damping ratio in [0, 1).

    Returns
    -------
    numpy.ndarray
        Complex ``(n, K)``: after the end, ``x2''(T + s) = Re(w exp((-sigma + i wd) s))``.

    """
    pu = _unit_pole(zeta)
    gamma = np.atleast_1d(np.asarray(gamma, dtype=float))
    tj, t1 = np.atleast_1d(timing['tj']), np.atleast_1d(timing['t1'])
    grids = [_exp_grid(pu, f0, df, n, x) for x in
             (timing['duration'], -tj, -t1, gamma * tj, gamma * t1)]
    f = (f0 + df * np.arange(n))[:, None]
    return _combine(pu, f, timing, gamma, *grids)


def end_phasor(timing, gamma, frequencies_hz, zeta):
    """
    Return the end-of-move phasors at arbitrary frequencies.

    Parameters
    ----------
    timing : dict
        Output of :func:`move_timing` for ``K`` moves.
    gamma : numpy.ndarray
        Their asymmetries (``K``).
    frequencies_hz : numpy.ndarray
        Frequencies [Hz], shape ``(F,)`` (the same for every move) or ``(F, K)``.
    zeta : float
        Damping ratio in [0, 1).

    Returns
    -------
    numpy.ndarray
        Complex ``(F, K)``, as :func:`band_phasor`.

    """
    pu = _unit_pole(zeta)
    gamma = np.atleast_1d(np.asarray(gamma, dtype=float))
    f = np.asarray(frequencies_hz, dtype=float)
    f = f[:, None] if f.ndim == 1 else f
    tj, t1 = np.atleast_1d(timing['tj']), np.atleast_1d(timing['t1'])
    grids = [np.exp(pu * f * x) for x in
             (np.atleast_1d(timing['duration']), -tj, -t1, gamma * tj, gamma * t1)]
    return _combine(pu, f, timing, gamma, *grids)


def _crossing(w, r, phi, n_hi, from_peak, wd, kappa, tol, iterations):
    """
    Return :func:`settle_after` from the pieces it derives first (same shapes, any).

    ``r = |w|``, ``phi = -arg(w)``, ``n_hi`` the index of the last extremum at or above
    ``tol``, ``from_peak`` whether that extremum is after the end, ``wd`` the damped angular
    frequencies; the crossing is solved only where the ringing is outside the band after the
    end (called with floating-point errors ignored).
    """
    psi = math.atan(kappa)
    # Otherwise the half period the end falls in, its phase u0 in [-pi/2, pi/2): the
    # ringing leaves the band in it when it is outside at the end (then past its extremum).
    n0 = np.floor(0.5 - phi / np.pi)
    u0 = -phi - n0 * np.pi
    at_end = (~from_peak) & (np.abs(w.real) >= tol)
    n = np.where(from_peak, n_hi, n0)
    u_lo = np.where(from_peak, -psi, u0)
    log_c = np.log(tol / r) + kappa * (n * np.pi + phi)
    # Start right of the root: there cos(u) <= c exp(kappa psi) <= c exp(-kappa u).
    u = np.arccos(np.clip(np.exp(log_c - kappa * psi), 0.0, 1.0))
    u = np.maximum(u, u_lo)
    for _ in range(iterations):
        step = (np.log(np.cos(u)) - kappa * u - log_c) / (-np.tan(u) - kappa)
        u = np.where(np.isfinite(step), np.maximum(u - step, u_lo), u)
    s = (u + n * np.pi + phi) / wd
    return np.where(from_peak | at_end, np.maximum(s, 0.0), 0.0)


def settle_after(w, frequencies_hz, zeta, tol, iterations=NEWTON_ITERATIONS, tangency=False):
    """
    Return how long after the end of a move ``|x2''|`` last reaches ``tol`` (exact).

    The ringing ``R exp(-sigma s) cos(wd s - phi)`` has extrema at ``wd s - phi = n pi - psi``
    (``tan psi = sigma / wd``) of size ``R cos(psi) exp(-sigma s)``; the last one at or above
    ``tol`` is found in closed form, and the crossing after it solves
    ``ln cos(u) - kappa u = ln(c)`` (``kappa = sigma / wd``), which is concave in ``u``: Newton's
    method started at the bound ``arccos(c exp(-kappa psi))`` right of the root approaches it
    monotonically from above, so the result never lies before the true instant.

    Parameters
    ----------
    w : numpy.ndarray
        Complex phasors from :func:`band_phasor` or :func:`end_phasor`, ``(F, K)``.
    frequencies_hz : array_like
        Frequencies [Hz], ``(F,)`` or ``(F, K)``.
    zeta : float
        Damping ratio in [0, 1).
    tol : float
        Tolerance on ``|x2''|`` [m/s^2], > 0.
    iterations : int
        Newton iterations.
    tangency : bool
        Also return ``(h, frac)``: ``h`` the latest instant after the end at which an
        extremum can still reach ``tol`` (``ln(R cos(psi) / tol) / sigma``), and ``frac`` how
        far past the last extremum at or above ``tol`` that instant lies, in half periods
        (in [0, 1), also where that extremum is before the end). Where ``frac``
        wraps between two frequencies an extremum touches the band in between, and there
        the settling instant is ``T + h``: the edge of a jump (see :func:`tangent_peaks`).
        A fourth array, ``ln(R / tol) / sigma``, bounds the instant from above.

    Returns
    -------
    numpy.ndarray
        Seconds after the end of the move (0 where the ringing stays inside the band, ``inf``
        where an undamped beam never settles); with ``tangency``, ``(that, h, frac, bound)``.

    """
    f = np.asarray(frequencies_hz, dtype=float)
    f = f[:, None] if f.ndim == 1 and w.ndim == 2 else f
    zeta = float(zeta)
    wd = 2.0 * np.pi * f * math.sqrt(1.0 - zeta * zeta)
    kappa = zeta / math.sqrt(1.0 - zeta * zeta)
    psi = math.atan(kappa)
    r = np.abs(w)
    phi = -np.angle(w)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        log_peak = np.log(r * np.cos(psi) / tol)
        # Last extremum at or above tol (n_hi) and the one at or just before the end (n0).
        n_hi = np.floor((log_peak / kappa + psi - phi) / np.pi)
        n_hi = np.where(np.isfinite(n_hi), n_hi, 0.0)
        from_peak = n_hi * np.pi - psi + phi >= 0.0
        out = _crossing(w, r, phi, n_hi, from_peak, wd, kappa, tol, iterations)
    if kappa == 0.0:
        out = np.where(r >= tol, np.inf, 0.0)
    if not tangency:
        return out
    with np.errstate(divide='ignore', invalid='ignore'):
        h = log_peak / (kappa * wd)
        g_phase = (log_peak / kappa + psi - phi) / np.pi
        frac = g_phase - np.floor(g_phase)
        bound = np.log(r / tol) / (kappa * wd)
    return out, h, frac, bound


def tangent_peaks(h, frac):
    """
    Return the settling instants, after the end, at the tangencies between sampled frequencies.

    Between two neighbouring frequencies (along axis 0) where ``frac`` from
    :func:`settle_after` wraps (changes by more than half a half period), the last extremum
    reaching the band changes: at the frequency between them where it just touches the band the
    settling instant is ``h`` there, higher than at either sample. ``h`` is interpolated
    linearly at the wrap (``frac`` unwrapped).

    Parameters
    ----------
    h, frac : numpy.ndarray
        From :func:`settle_after` with ``tangency=True``, shape ``(F, K)``.

    Returns
    -------
    (value, position) : tuple of numpy.ndarray
        ``(F - 1, K)``: the instant after the end at the tangency between samples ``j`` and
        ``j + 1`` (``-inf`` where there is none) and where it lies, as a fraction of the step.

    """
    d = frac[1:] - frac[:-1]
    wrap = np.abs(d) > 0.5
    with np.errstate(invalid='ignore', divide='ignore'):
        du = np.where(d > 0.0, d - 1.0, d + 1.0)  # the unwrapped change, |du| < 0.5
        t = np.where(du > 0.0, (1.0 - frac[:-1]) / du, -frac[:-1] / du)
        t = np.clip(t, 0.0, 1.0)
        value = h[:-1] + t * (h[1:] - h[:-1])
    ok = wrap & np.isfinite(value) & (h[:-1] >= 0.0) & (h[1:] >= 0.0)
    return np.where(ok, value, -np.inf), np.where(ok, t, 0.0)


@dataclass(frozen=True)
class Mode:
    """
    One vibratory mode of the plant and the uncertainty of its frequency.

    Attributes
    ----------
    frequency_hz : float
        Model natural frequency [Hz], > 0.
    damping_ratio : float
        Damping ratio: the formulas hold in [0, 1); tuners accept [0, 0.99]
        (:data:`ascurve_ros.core.validation.DAMPING_MAX`, checked by
        :func:`ascurve_ros.core.robust.check_modes`).
    band : float
        Relative half-width of the band the true frequency lies in, in [0, 1)
        (``0.1``: ``frequency_hz (1 +- 0.1)``).
    gain : float
        How strongly the move excites the mode, finite and > 0: its ringing is ``gain`` times
        that of the move's own acceleration, so it is measured against ``tol / gain``
        (:meth:`tolerance`). An axis carrying ``d_i`` of a normalized path has ``gain = |d_i|``.

    """

    frequency_hz: float
    damping_ratio: float = 0.0
    band: float = 0.0
    gain: float = 1.0

    def tolerance(self, tol):
        """Return the band ``tol / gain`` on the ringing of the move's own acceleration."""
        return tol / self.gain

    def grid(self, n):
        """Return ``(f0, df, n)``: ``n`` evenly spaced frequencies over the band."""
        lo, hi = self.frequency_hz * (1.0 - self.band), self.frequency_hz * (1.0 + self.band)
        if n < 2 or hi <= lo:
            return self.frequency_hz, 0.0, 1
        return lo, (hi - lo) / (n - 1), n

    @property
    def limits(self):
        """Return the band's ends [Hz]."""
        return self.frequency_hz * (1.0 - self.band), self.frequency_hz * (1.0 + self.band)


def sampled_worst(distance, vmax, amax, beta, gamma, modes, tol, n,
                  iterations=NEWTON_ITERATIONS, timing=None, tangents=False):
    """
    Return the worst settling instant of each move over ``n`` frequencies of each mode's band.

    Without ``tangents`` this is a lower bound of the worst case over the continuous bands (a
    maximum over a subset of them; each sampled instant is exact); with it, the tangencies
    between the samples (:func:`tangent_peaks`) count too, which is closer to the continuous
    worst case but no longer a bound.

    Parameters
    ----------
    distance, vmax, amax : float
        The move and the limits (validated).
    beta, gamma : numpy.ndarray
        ``K`` shapes.
    modes : sequence of Mode
        The plant's modes.
    tol : float
        Tolerance on ``|x2''|`` [m/s^2].
    n : int
        Frequencies per mode (evenly spaced, ends included).
    iterations : int
        Newton iterations of :func:`settle_after`.
    timing : dict or None
        :func:`move_timing` of the shapes, if already computed.
    tangents : bool
        Include the interpolated tangencies between samples.

    Returns
    -------
    (worst, frequency, samples) : tuple
        Worst instant per move from its start [s] (``K``), the frequency of it [Hz] and the
        list of ``(frequencies, instants (n, K))`` per mode (without ``tangents`` only the
        instants that can be the largest of their move are solved exactly, the others are
        lower bounds of theirs).

    """
    beta = np.atleast_1d(np.asarray(beta, dtype=float))
    gamma = np.atleast_1d(np.asarray(gamma, dtype=float))
    tm = move_timing(distance, vmax, amax, beta, gamma) if timing is None else timing
    worst = np.full(beta.shape, -np.inf)
    where = np.zeros(beta.shape)
    samples = []
    for mode in modes:
        f0, df, m = mode.grid(n)
        w = band_phasor(tm, gamma, f0, df, m, mode.damping_ratio)
        f = f0 + df * np.arange(m)
        if tangents:
            after, h, frac, _ = settle_after(w, f, mode.damping_ratio, mode.tolerance(tol),
                                             iterations, True)
        else:
            after = _largest_after(w, f, mode.damping_ratio, mode.tolerance(tol), iterations)
        s = tm['duration'] + after
        j = np.argmax(s, axis=0)
        value = s[j, np.arange(s.shape[1])]
        fj = f[j]
        if tangents and m > 1:
            tv, tt = tangent_peaks(h, frac)
            jt = np.argmax(tv, axis=0)
            cols = np.arange(s.shape[1])
            vt = tm['duration'] + tv[jt, cols]
            use = vt > value
            value = np.where(use, vt, value)
            fj = np.where(use, f[jt] + tt[jt, cols] * df, fj)
        better = value > worst
        worst = np.where(better, value, worst)
        where = np.where(better, fj, where)
        samples.append((f, s))
    return worst, where, samples


def _largest_after(w, f, zeta, tol, iterations, tangency=False, above=None):
    """
    Return :func:`settle_after` where it can be the largest of its column, else a lower bound.

    The instant after the end lies between the last extremum at or above ``tol`` (or the end,
    when the ringing leaves the band in the half period the end falls in) and a quarter
    period plus ``psi / wd`` after it; only the frequencies whose upper end reaches the
    column's largest lower end are solved exactly, so each column's maximum is exact. With
    ``tangency``, also ``(h, frac)`` as :func:`settle_after` gives them (for every frequency).
    A column whose largest lower end already exceeds ``above`` (an array, one per column) is
    not solved: its maximum is then a lower bound, above ``above`` as the exact one is.
    """
    kappa = zeta / math.sqrt(1.0 - zeta * zeta)
    if kappa == 0.0 or w.ndim != 2:
        out = settle_after(w, f, zeta, tol, iterations, tangency)
        return out[:3] if tangency else out
    ff = np.broadcast_to(f[:, None] if f.ndim == 1 else f, w.shape)
    wd = 2.0 * np.pi * math.sqrt(1.0 - zeta * zeta) * ff
    psi = math.atan(kappa)
    r = np.abs(w)
    phi = -np.angle(w)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        log_peak = np.log(r * math.cos(psi) / tol)
        g_phase = (log_peak / kappa + psi - phi) / np.pi
        n_hi = np.floor(g_phase)
        n_hi = np.where(np.isfinite(n_hi), n_hi, 0.0)
        t_peak = n_hi * np.pi - psi + phi
        from_peak = t_peak >= 0.0
        out = from_peak | (np.abs(w.real) >= tol)
        n0 = np.floor(0.5 - phi / np.pi)
        lo = np.where(from_peak, t_peak / wd, 0.0)
        hi = np.where(from_peak, (t_peak + psi + np.pi / 2.0) / wd,
                      (np.pi / 2.0 + n0 * np.pi + phi) / wd)
    lo = np.where(out, lo, 0.0)
    hi = np.where(out, hi, 0.0)
    top = lo.max(axis=0)
    need = hi >= top
    if above is not None:
        need &= ~(top > above)
    # The crossings where needed, from the pieces above (as settle_after derives them).
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        lo[need] = _crossing(w[need], r[need], phi[need], n_hi[need], from_peak[need],
                             2.0 * np.pi * ff[need] * math.sqrt(1.0 - zeta * zeta), kappa,
                             tol, iterations)
    if not tangency:
        return lo
    with np.errstate(divide='ignore', invalid='ignore'):
        h = log_peak / (kappa * wd)
        frac = g_phase - np.floor(g_phase)
    return lo, h, frac


def band_worst(distance, vmax, amax, beta, gamma, modes, tol, n=129, subdivisions=8,
               levels=4, budget=256):
    """
    Return the worst settling instant of each move over the continuous frequency bands.

    A branch and bound over frequency. A sweep of ``n`` exact instants per mode; between two
    neighbouring frequencies the instant either stays on one branch (the same last extremum
    of the ringing leaves the band last), where it is smooth and at most its larger end plus
    the bulge its second differences allow, or it jumps where an extremum just touches the
    band, and there it reaches ``T + h`` (:func:`settle_after`). Which of the two holds is
    read from the ringing's phase, which must not turn by more than :data:`MAX_PHASE_STEP`
    within the interval; its rate comes from the phasor's derivative along frequency
    (``|Re(w'/w) / kappa + Im(w'/w)| / pi`` half periods per Hz, a forward difference, times
    :data:`PHASE_RATE_MARGIN`), which no sampling aliases, and an interval where it may turn
    further is bounded as a jump. Every interval whose bound
    exceeds the worst instant found so far is swept again ``subdivisions`` times finer,
    ``levels`` times; on the finest intervals the touching extremum is located by the wrap of
    the ringing's phase (:func:`tangent_peaks`). The result is the largest exact instant found
    (with the located tangencies): a dense check, not a bound, so it can lie a hair below the
    sup; the tests find it within 1e-6 relative of exact sweeps of 100001 and 200001
    frequencies. Computed move by move by the compiled kernels
    (:func:`ascurve_ros.core.kernels.band_worst`).

    Parameters
    ----------
    distance, vmax, amax : float
        The move and the limits (validated).
    beta, gamma : array_like
        ``K`` shapes.
    modes : sequence of Mode
        The plant's modes.
    tol : float
        Tolerance on ``|x2''|`` [m/s^2].
    n, subdivisions, levels : int
        Resolution of the sweep and of its refinement.
    budget : int
        Most intervals refined per level and move (the highest bounds first).

    Returns
    -------
    (worst, frequency) : tuple of numpy.ndarray
        Worst instant per move from its start [s] and the frequency where it happens [Hz].

    Examples
    --------
    >>> w, f = band_worst(0.27, 0.14, 1.4, 0.5, 1.26, [Mode(15.87, 0.015, 0.1)], 0.1)
    >>> round(float(w[0]), 4), round(float(f[0]), 3)
    (2.5491, 14.283)

    """
    beta, gamma = shapes(beta, gamma)
    worst = np.full(beta.shape, -np.inf)
    where = np.zeros(beta.shape)
    for mode in modes:
        f0, df, m = mode.grid(n)
        value, fv = kernels().band_worst(
            float(distance), float(vmax), float(amax), beta, gamma, f0, df, m,
            float(mode.damping_ratio), mode.tolerance(tol), subdivisions, levels, budget,
            NEWTON_ITERATIONS, MAX_PHASE_STEP, PHASE_RATE_MARGIN)
        better = value > worst
        worst = np.where(better, value, worst)
        where = np.where(better, fv, where)
    return worst, where


def window_worst(distance, vmax, amax, beta, gamma, windows, tol, above=None):
    """
    Return the worst settling instant of moves over several frequency windows of fine sweeps.

    Each window is ``(mode, frequencies)``, an increasing array of frequencies of that mode
    (the same for every move); the instants are exact, and within each window the tangencies
    between neighbouring frequencies count (:func:`tangent_peaks`), which is reliable when the
    window is fine. This is how a search follows the few frequencies where a shape's worst case
    lies (the exchange of a minimax search), far cheaper than a whole band.

    Parameters
    ----------
    distance, vmax, amax : float
        The move and the limits (validated).
    beta, gamma : numpy.ndarray
        ``K`` shapes.
    windows : sequence of (Mode, numpy.ndarray)
        Frequencies [Hz] to evaluate, per mode.
    tol : float
        Tolerance [m/s^2].
    above : numpy.ndarray or None
        Per move, a value beyond which only the fact matters: where a lower bound of the
        worst instant already exceeds it, the crossings are not solved and the result is that
        lower bound (still above ``above``; the others are exact).

    Returns
    -------
    numpy.ndarray
        Worst instant per move [s] (``K``).

    """
    return packed_worst(distance, vmax, amax, beta, gamma, pack_windows(windows, tol), above)[0]


def pack_windows(windows, tol, first=None, grids=None):
    """
    Return windows in the form the compiled kernel takes them (for :func:`packed_worst`).

    The windows are grouped by mode (in the order the modes first appear), each group
    evaluated as one sweep; with ``first``, the window of that index forms a group of its own
    ahead of the others, which then screens the moves (see :func:`packed_worst`); with a
    sequence of indices, each of those windows is such a group, in that order. ``grids``
    gives, per window, ``(f0, df)`` when the window is exactly the sweep ``f0 + j df``.
    """
    items = list(windows)
    order = list(range(len(items)))
    groups = []
    for i in ([] if first is None else np.atleast_1d(first).tolist()):
        order.remove(i)
        groups.append([i])
    by_mode = {}
    for i in order:
        by_mode.setdefault(items[i][0], []).append(i)
    groups.extend(by_mode.values())
    flat = [i for grp in groups for i in grp]
    parts = [np.atleast_1d(np.asarray(items[i][1], dtype=float)) for i in flat]
    starts = np.zeros(len(parts) + 1, dtype=np.int64)
    np.cumsum([p.size for p in parts], out=starts[1:])
    bounds = np.zeros(len(groups) + 1, dtype=np.int64)
    np.cumsum([len(grp) for grp in groups], out=bounds[1:])
    f0s, dfs = np.zeros(len(flat)), np.zeros(len(flat))
    if grids is not None:
        for n, i in enumerate(flat):
            f0s[n], dfs[n] = grids[i]
    modes = [items[grp[0]][0] for grp in groups]
    return (np.concatenate(parts), starts, f0s, dfs, bounds,
            np.array([float(m.damping_ratio) for m in modes]),
            np.array([m.tolerance(tol) for m in modes]))


def packed_worst(distance, vmax, amax, beta, gamma, pack, limit=None, tangents=True,
                 iterations=NEWTON_ITERATIONS):
    """
    Return the worst instant over packed windows (:func:`pack_windows`) and where it lies.

    Below ``limit`` (per move, or None for none) the worst instant is exact; a move whose
    worst so far exceeds it (on a window group, or already on a lower bound within one) is
    not evaluated further and gets that lower bound, above ``limit``.

    Returns
    -------
    (worst, frequency) : tuple of numpy.ndarray
        Per move, from its start [s], and where [Hz].

    """
    beta, gamma = shapes(beta, gamma)
    cap = (np.full(beta.shape, np.inf) if limit is None
           else as_kernel_array(np.broadcast_to(np.asarray(limit, dtype=float), beta.shape)))
    return kernels().windows_worst(float(distance), float(vmax), float(amax), beta, gamma,
                                   *pack, tangents, cap, iterations, EVEN_STEP)


def sampled_bound(distance, vmax, amax, beta, gamma, modes, tol, n,
                  iterations=NEWTON_ITERATIONS, pack=None):
    """
    Return :func:`sampled_worst`'s worst instant and its frequency, without the samples.

    The maximum over ``n`` evenly spaced frequencies of each mode's band (ends included) of
    the exact instants: a lower bound of the worst case over the continuous bands, computed
    move by move by the compiled kernels (:mod:`ascurve_ros.core.kernels`). ``pack``, when
    given, is :func:`sweeps_pack` of the same ``modes, tol, n``, kept by a caller that
    evaluates them many times.

    Returns
    -------
    (worst, frequency) : tuple of numpy.ndarray
        Per move, from its start [s], and where [Hz].

    """
    return packed_worst(distance, vmax, amax, beta, gamma,
                        sweeps_pack(modes, tol, n) if pack is None else pack, tangents=False,
                        iterations=iterations)


def sweeps_pack(modes, tol, n):
    """Return ``n`` evenly spaced frequencies of each mode's band packed as sweeps."""
    sweeps, grids = [], []
    for mode in modes:
        f0, df, m = mode.grid(n)
        sweeps.append((mode, f0 + df * np.arange(m)))
        grids.append((f0, df))
    return pack_windows(sweeps, tol, grids=grids)


@functools.lru_cache(maxsize=None)
def kernels():
    """Return :mod:`ascurve_ros.core.kernels` (imported on first use: numba loads slowly)."""
    from . import kernels
    return kernels


def shapes(beta, gamma):
    """Return ``beta`` and ``gamma`` as 1-D float arrays of one size."""
    beta, gamma = np.broadcast_arrays(np.atleast_1d(np.asarray(beta, dtype=float)),
                                      np.atleast_1d(np.asarray(gamma, dtype=float)))
    return as_kernel_array(beta.ravel()), as_kernel_array(gamma.ravel())


def as_kernel_array(x):
    """
    Return ``x`` as a C-contiguous, writable float array (a copy only where needed).

    The kernels are compiled per type of their arguments, and a read-only view (such as a
    broadcast) is another type: it would compile them again (seconds) on the goal that first
    passed one.
    """
    if type(x) is np.ndarray and x.dtype == np.float64:
        flags = x.flags
        if flags.c_contiguous and flags.writeable:
            return x
    return np.require(x, dtype=float, requirements=('C', 'W'))


def sweep_pieces(distance, vmax, amax, beta, gamma, mode, tol, n):
    """
    Return one move's settling after its end on an even sweep of a mode's band, and pieces.

    The compiled form (:func:`ascurve_ros.core.kernels.sweep_pieces`) of :func:`band_phasor`,
    :func:`settle_after` with ``tangency`` and :func:`tangent_peaks` on ``n`` frequencies.

    Returns
    -------
    (frequencies, after, h, frac, value, position) : tuple of numpy.ndarray
        The sweep [Hz], the instants after the end [s], the tangency pieces of
        :func:`settle_after` and the tangencies between neighbours (``value`` [s] after the
        end, ``-inf`` where none; ``position`` a fraction of the step), of :func:`tangent_peaks`.

    """
    f0, df, m = mode.grid(n)
    out = kernels().sweep_pieces(float(distance), float(vmax), float(amax), float(beta),
                                 float(gamma), f0, df, m, float(mode.damping_ratio),
                                 mode.tolerance(tol), NEWTON_ITERATIONS)
    return (f0 + df * np.arange(m),) + out


def peak_frequencies(distance, vmax, amax, beta, gamma, mode, tol, count=4, n=1025):
    """
    Return the frequencies of the highest local maxima of one move's settling instant.

    Parameters
    ----------
    distance, vmax, amax : float
        The move and the limits (validated).
    beta, gamma : float
        The shape.
    mode : Mode
        The mode whose band is swept.
    tol : float
        Tolerance [m/s^2].
    count : int
        How many maxima.
    n : int
        Frequencies of the sweep.

    Returns
    -------
    (frequencies, step) : tuple
        Up to ``count`` frequencies [Hz], highest first, and the sweep's step [Hz].

    """
    f, s, _, _, tv, tt = sweep_pieces(distance, vmax, amax, beta, gamma, mode, tol, n)
    df = mode.grid(n)[1]
    if f.size > 1:
        use = tv > np.maximum(s[:-1], s[1:])
        s = np.concatenate((s, tv[use]))
        f = np.concatenate((f, f[:-1][use] + tt[use] * df))
    order = np.argsort(-s, kind='stable')
    out = []
    for i in order:
        if all(abs(f[i] - x) > 2.0 * df for x in out):
            out.append(float(f[i]))
            if len(out) == count:
                break
    return np.array(out), df
