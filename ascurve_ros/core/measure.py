"""
Settling, residual and ring-frequency metrics from *sampled* tip acceleration.

These are what the vibration monitor and ``ascurve analyze`` can see: samples ``(t, tip_acc)``
of one move, its commanded start and end, and a tolerance. The settling instant is the last
sample outside the band, refined by linear interpolation to the crossing of the band edge
before the next sample (so its error is a small fraction of the sample period on a smooth
ring). The natural frequency of the free ring after the end is estimated by a least-squares
fit of a damped sinusoid (started from an interpolated FFT peak), which also gives the damping
ratio and one-sigma uncertainties.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .validation import AscurveValueError, check_finite, check_positive

#: Fewest samples after the end of a move for a frequency fit.
MIN_FIT_SAMPLES = 16


def _as_signal(t, y):
    """Validate a sampled signal: equal-length finite 1-d arrays, times strictly increasing."""
    try:
        t = np.asarray(t, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
    except (TypeError, ValueError):
        raise AscurveValueError('t and tip_acc must be real arrays') from None
    if t.shape != y.shape:
        raise AscurveValueError('t and tip_acc must have the same length, got %d and %d'
                                % (t.size, y.size))
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise AscurveValueError('t and tip_acc must be finite (got NaN or inf)')
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise AscurveValueError('t must be strictly increasing')
    return t, y


@dataclass(frozen=True)
class RingFit:
    """
    Damped-sinusoid fit of a free vibration ``exp(-sigma s) (c cos(wd s) + d sin(wd s))``.

    Attributes
    ----------
    fn_hz : float
        Undamped natural frequency ``sqrt(wd^2 + sigma^2) / (2 pi)`` [Hz] (``nan`` if no fit).
    zeta : float
        Damping ratio ``sigma / wn``.
    fn_std_hz : float
        One-sigma uncertainty of ``fn_hz`` from the fit's covariance [Hz].
    zeta_std : float
        One-sigma uncertainty of ``zeta``.
    amplitude : float
        Envelope amplitude at the first fitted sample.
    rms_residual : float
        RMS of the fit residual (same unit as the signal).
    n_samples : int
        Samples used.

    """

    fn_hz: float
    zeta: float
    fn_std_hz: float
    zeta_std: float
    amplitude: float
    rms_residual: float
    n_samples: int


_NO_FIT = RingFit(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, 0)


def _fft_peak(t, y):
    """Return the frequency of the largest spectral peak (Hann window, zero padding, parabola)."""
    dt = float(np.median(np.diff(t)))
    n = y.size
    nfft = 1 << int(math.ceil(math.log2(16 * n)))
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), nfft))
    spec[0] = 0.0
    k = int(np.argmax(spec))
    shift = 0.0
    if 0 < k < spec.size - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        den = a - 2.0 * b + c
        if den < 0.0:
            shift = 0.5 * (a - c) / den
    return (k + shift) / (nfft * dt)


def _ring(s, wd, sigma, c, d, offset):
    """Damped sinusoid model of the fit."""
    return np.exp(-sigma * s) * (c * np.cos(wd * s) + d * np.sin(wd * s)) + offset


def estimate_ring(t, y):
    """
    Estimate natural frequency and damping of a free vibration by a damped-sinusoid fit.

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing (need not be uniform).
    y : array_like
        Samples of the free vibration (e.g. tip acceleration after a move).

    Returns
    -------
    RingFit
        The estimate (all ``nan`` when there are fewer than :data:`MIN_FIT_SAMPLES`
        samples, the signal is identically zero, or the fit fails).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 1.0, 0.003)
    >>> wn, zeta = 2 * np.pi * 15.0, 0.02
    >>> ring = np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta ** 2) * t)
    >>> fit = estimate_ring(t, ring)
    >>> round(fit.fn_hz, 3), round(fit.zeta, 3)
    (15.0, 0.02)

    """
    t, y = _as_signal(t, y)
    if t.size < MIN_FIT_SAMPLES or not np.any(y != y[0]):
        return _NO_FIT
    s = t - t[0]
    f0 = _fft_peak(t, y)
    if not f0 > 0.0:
        return _NO_FIT
    half = s.size // 2
    rms1 = math.sqrt(float(np.mean(y[:half] ** 2)))
    rms2 = math.sqrt(float(np.mean(y[half:] ** 2)))
    span = 0.5 * (s[-1] - s[0])
    sigma0 = (max(0.0, math.log(rms1 / rms2) / span) if rms1 > 0.0 and rms2 > 0.0 and span > 0.0
              else 0.0)
    w0 = 2.0 * math.pi * f0
    basis = np.column_stack([np.exp(-sigma0 * s) * np.cos(w0 * s),
                             np.exp(-sigma0 * s) * np.sin(w0 * s), np.ones_like(s)])
    c0, d0, off0 = np.linalg.lstsq(basis, y, rcond=None)[0]
    from scipy.optimize import curve_fit  # on first use (see ascurve_ros.core)
    try:
        popt, pcov = curve_fit(_ring, s, y, p0=[w0, sigma0, c0, d0, off0], maxfev=2000)
    except (RuntimeError, ValueError):
        return _NO_FIT
    wd, sigma, c, d, _ = popt
    wd = abs(wd)
    wn = math.hypot(wd, sigma)
    if not (np.all(np.isfinite(popt)) and wn > 0.0):
        return _NO_FIT
    # Gradients of wn and zeta = sigma / wn with respect to (wd, sigma).
    cov = pcov[:2, :2] if np.all(np.isfinite(pcov[:2, :2])) else np.full((2, 2), np.nan)
    g_wn = np.array([wd / wn, sigma / wn])
    g_zeta = np.array([-sigma * wd / wn ** 3, wd * wd / wn ** 3])
    fn_std = math.sqrt(max(0.0, float(g_wn @ cov @ g_wn))) / (2.0 * math.pi)
    zeta_std = math.sqrt(max(0.0, float(g_zeta @ cov @ g_zeta)))
    rms = math.sqrt(float(np.mean((_ring(s, *popt) - y) ** 2)))
    return RingFit(fn_hz=wn / (2.0 * math.pi), zeta=float(sigma / wn), fn_std_hz=fn_std,
                   zeta_std=zeta_std, amplitude=math.hypot(c, d), rms_residual=rms,
                   n_samples=int(s.size))


def settling_from_samples(t, tip_acc, t_start, t_end, tol, amax=None):
    """
    Measure the settling of one move from sampled tip acceleration.

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing, on the same clock as ``t_start``/``t_end``.
    tip_acc : array_like
        Tip acceleration relative to the base at those times [m/s^2].
    t_start, t_end : float
        Commanded start and end of the move [s].
    tol : float
        Tolerance on ``|tip_acc|`` [m/s^2], > 0.
    amax : float or None
        Acceleration limit of the move; when given, ``residual_a_star = residual_peak / amax``.

    Returns
    -------
    dict
        ``settling_time_s`` (after ``t_end``, 0 if inside the band from then on),
        ``settled_at_s`` (after ``t_start``), ``residual_peak`` (max ``|tip_acc|`` after
        ``t_end``, 0 without samples there), ``residual_a_star`` (``nan`` without ``amax``),
        ``settled`` (False when the samples end outside the band, or less than one period of
        the fitted ringing after its last exit from it; the times are then lower bounds),
        ``fn_estimate_hz``, ``fn_uncertainty_hz``, ``zeta_estimate`` (from the ring after
        ``t_end``, ``nan`` when it cannot be fitted), ``tolerance``.

    Examples
    --------
    >>> import numpy as np
    >>> from ascurve_ros.core.beam import Beam, tip_response
    >>> from ascurve_ros.core.profile import plan_move
    >>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> t = np.arange(0.0, 3.0, 1 / 333)
    >>> _, tip = tip_response(move, Beam(14.28, 0.015), t)
    >>> m = settling_from_samples(t, tip, 0.0, move.duration, 0.1, amax=1.4)
    >>> round(m['settling_time_s'], 3), m['settled'], round(m['fn_estimate_hz'], 2)
    (0.452, True, 14.28)

    """
    t, y = _as_signal(t, tip_acc)
    t_start = check_finite('t_start', t_start)
    t_end = check_finite('t_end', t_end)
    if t_end < t_start:
        raise AscurveValueError('t_end must be >= t_start (%r), got %r' % (t_start, t_end))
    tol = check_positive('tol', tol)
    if amax is not None:
        amax = check_positive('amax', amax)
    window = t >= t_start
    tw, yw = t[window], y[window]
    outside = np.flatnonzero(np.abs(yw) >= tol)
    settled = True
    if outside.size == 0:
        last = t_start
    else:
        i = int(outside[-1])
        if i == tw.size - 1:
            settled = False
            last = float(tw[i])
        else:
            # Linear interpolation to the band edge on the side the signal leaves from.
            edge = math.copysign(tol, yw[i])
            frac = (yw[i] - edge) / (yw[i] - yw[i + 1])
            last = float(tw[i] + frac * (tw[i + 1] - tw[i]))
    after = t > t_end
    peak = float(np.max(np.abs(y[after]))) if np.any(after) else 0.0
    fit = estimate_ring(t[after], y[after]) if np.count_nonzero(after) >= MIN_FIT_SAMPLES \
        else _NO_FIT
    if settled and outside.size and math.isfinite(fit.fn_hz) and fit.fn_hz > 0.0:
        # A ring above the band leaves it every half period: only a full period inside the
        # band after the last exit shows it settled, not a record cut near a zero crossing.
        settled = bool(tw[-1] - last >= 1.0 / fit.fn_hz)
    return {
        'settling_time_s': max(0.0, last - t_end),
        'settled_at_s': last - t_start,
        'residual_peak': peak,
        'residual_a_star': peak / amax if amax is not None else math.nan,
        'settled': settled,
        'fn_estimate_hz': fit.fn_hz,
        'fn_uncertainty_hz': fit.fn_std_hz,
        'zeta_estimate': fit.zeta,
        'tolerance': tol,
    }


#: Ring period assumed when neither the fit nor the model gives a frequency [s].
DEFAULT_RING_PERIOD_S = 0.1


@dataclass(frozen=True)
class Observation:
    """
    What the tip samples of one move's observation window show.

    Attributes
    ----------
    samples : int
        Tip samples in the window.
    reason : str or None
        Why the samples do not cover the move (None when they do).
    metrics : dict or None
        :func:`settling_from_samples` on the window (None when incomplete), with ``settled``
        also False when less than one ring period of samples follows the settling instant.
    observed_after_end_s : float
        Last sample after the commanded end [s] (``nan`` without samples).
    max_gap_s : float
        Largest gap between consecutive samples [s] (``nan`` with fewer than two).

    """

    samples: int
    reason: Optional[str]
    metrics: Optional[dict]
    observed_after_end_s: float
    max_gap_s: float

    @property
    def complete(self):
        """Return True when the samples cover the move (``reason`` is None)."""
        return self.reason is None


def history_reason(first_ns, dropped_ns, start_ns):
    """
    Say why a monitor's buffered samples do not reach back to a move's start.

    Parameters
    ----------
    first_ns : int or None
        Stamp of the oldest buffered sample (None when nothing is buffered) [ns].
    dropped_ns : int or None
        Stamp of the newest sample the bounded history dropped (None when it dropped none)
        [ns].
    start_ns : int
        The move's start [ns].

    Returns
    -------
    str or None
        None when the history reaches the start (or is empty); "longer than the sample
        history" only when the history dropped samples of the move; otherwise the samples
        simply began after the start (the monitor started hearing them late).

    """
    if first_ns is None or first_ns <= start_ns:
        return None
    if dropped_ns is not None and dropped_ns >= start_ns:
        return 'the move is longer than the sample history (buffer_s)'
    return "tip samples start %.3f s after the move's start" % ((first_ns - start_ns) * 1e-9)


def _coverage(stamps, start_ns, end_ns, max_gap_ns, gaps_until_ns=None):
    """Return why the window's stamps do not cover the move, or None."""
    if stamps.size < 2:
        return 'no tip samples during the move'
    if max_gap_ns is not None and stamps[0] - start_ns > max_gap_ns:
        return 'first tip sample %.3f s after the move start' % ((stamps[0] - start_ns) * 1e-9)
    if stamps[-1] < end_ns:
        return 'tip samples stop %.3f s before the commanded end' % ((end_ns - stamps[-1]) * 1e-9)
    if max_gap_ns is not None:
        if gaps_until_ns is not None:
            # Up to the first sample at or after that instant (a gap across it counts).
            stamps = stamps[:int(np.searchsorted(stamps, gaps_until_ns)) + 1]
        gaps = np.diff(stamps)
        if not gaps.size:
            return None
        worst = int(np.argmax(gaps))
        if gaps[worst] > max_gap_ns:
            return 'gap of %.3f s in the tip samples at %.3f s after the start' % (
                gaps[worst] * 1e-9, (stamps[worst] - start_ns) * 1e-9)
    return None


def observe_move(stamps_ns, tip_acc, start_ns, end_ns, tol, *, stop_ns=None, amax=None,
                 max_gap_s=None, model_fn_hz=None, gaps_until_ns=None):
    """
    Measure one move over its observation window of stamped tip samples.

    The window runs from the move's start to ``stop_ns`` inclusive (the next move's start, or
    the end of the observation; all later samples when None).  The move is incomplete when the
    window has fewer than two samples, its samples stop before the commanded end, or (with
    ``max_gap_s``) the first sample comes late or two samples are further apart (up to
    ``gaps_until_ns`` when given: a gap later in a long window does not matter).  A settling
    instant counts as settled only when a ring period of samples inside the band follows it
    (the fitted period, else the model's, else :data:`DEFAULT_RING_PERIOD_S`): otherwise the
    data merely stopped while the tip still rang.

    Parameters
    ----------
    stamps_ns : array_like of int
        Sample stamps [ns], strictly increasing, on the clock of ``start_ns``/``end_ns``.
    tip_acc : array_like
        Tip acceleration at those stamps [m/s^2].
    start_ns, end_ns : int
        Commanded start and end of the move [ns].
    tol : float
        Settling band on ``|tip_acc|`` [m/s^2], > 0.
    stop_ns : int, optional
        Last stamp of the window [ns].
    amax : float, optional
        Acceleration limit of the move (for ``residual_a_star``).
    max_gap_s : float, optional
        Largest gap between samples (and from the start to the first) that still covers the
        move [s]; gaps are not checked when None.
    model_fn_hz : float, optional
        Model natural frequency, for the ring period when the ring cannot be fitted.
    gaps_until_ns : int, optional
        Last instant [ns] up to which gaps are checked (all of the window when None).

    Returns
    -------
    Observation
        Sample count, why incomplete (or None) and the settling metrics.

    Raises
    ------
    AscurveValueError
        When the samples or the tolerance are invalid (see :func:`settling_from_samples`).

    Examples
    --------
    >>> import numpy as np
    >>> stamps = np.arange(0, 2_000_000_000, 3_000_000)
    >>> quiet = observe_move(stamps, np.zeros(stamps.size), 0, 1_000_000_000, 0.1)
    >>> quiet.complete, quiet.metrics['settled'], quiet.metrics['settled_at_s']
    (True, True, 0.0)
    >>> observe_move(stamps, np.zeros(stamps.size), 0, 3_000_000_000, 0.1).reason
    'tip samples stop 1.002 s before the commanded end'

    """
    stamps = np.asarray(stamps_ns, dtype=np.int64).ravel()
    acc = np.asarray(tip_acc, dtype=float).ravel()
    keep = stamps >= start_ns
    if stop_ns is not None:
        keep &= stamps <= stop_ns
    stamps, acc = stamps[keep], acc[keep]
    observed = (stamps[-1] - end_ns) * 1e-9 if stamps.size else math.nan
    max_gap = float(np.max(np.diff(stamps))) * 1e-9 if stamps.size > 1 else math.nan
    reason = _coverage(stamps, start_ns, end_ns,
                       None if max_gap_s is None else max_gap_s * 1e9, gaps_until_ns)
    if reason is not None:
        return Observation(int(stamps.size), reason, None, observed, max_gap)
    t = (stamps - start_ns) * 1e-9
    metrics = settling_from_samples(t, acc, 0.0, (end_ns - start_ns) * 1e-9, tol, amax=amax)
    fn = metrics['fn_estimate_hz']
    if not (math.isfinite(fn) and fn > 0.0):
        fn = model_fn_hz if model_fn_hz is not None and model_fn_hz > 0.0 else None
    period = 1.0 / fn if fn else DEFAULT_RING_PERIOD_S
    if t[-1] - metrics['settled_at_s'] < period:
        metrics['settled'] = False
    return Observation(int(stamps.size), None, metrics, observed, max_gap)


@dataclass(frozen=True)
class AxesObservation:
    """
    One move of several joints observed on every joint's tip: per axis, and all together.

    Attributes
    ----------
    axes : tuple of Observation
        :func:`observe_move` of each joint's tip samples (in joint order).
    reason : str or None
        Why the samples do not cover the move: as it is when every axis has the same reason
        (the stamps are common to all, so the same coverage rule fails the same way), else
        each incomplete axis's reason, named.
    metrics : dict or None
        The move as a whole (None when incomplete): ``settled`` when every axis is,
        ``settled_at_s`` and ``settling_time_s`` the latest axis's, ``residual_peak`` the
        largest, ``axis`` the index of the axis that settles last, and ``tolerance``.

    """

    axes: tuple
    reason: Optional[str]
    metrics: Optional[dict]

    @property
    def complete(self):
        """Return True when the samples of every axis cover the move."""
        return self.reason is None


def observe_axes(stamps_ns, tip_acc, start_ns, end_ns, tol, *, names=None, **kwargs):
    """
    Measure one move of several joints: each joint's tip on its own, settled when all are.

    Parameters
    ----------
    stamps_ns : array_like of int
        Sample stamps [ns], shape ``(N,)``, common to every axis.
    tip_acc : array_like
        Tip acceleration per sample and axis [m/s^2], shape ``(N, n)`` (``(N,)`` for one).
    start_ns, end_ns : int
        Commanded start and end of the move [ns].
    tol : float
        Settling band on every axis's ``|tip_acc|`` [m/s^2], > 0.
    names : sequence of str, optional
        The joints' names, for the reason of an axis incomplete when another is not.
    **kwargs
        ``stop_ns``, ``amax``, ``max_gap_s``, ``model_fn_hz``, ``gaps_until_ns`` of
        :func:`observe_move`, each a scalar for every axis or a sequence of one per axis
        (as ``amax`` and ``model_fn_hz`` usually are).

    Returns
    -------
    AxesObservation
        The axes and the move as a whole.

    Examples
    --------
    >>> import numpy as np
    >>> stamps = np.arange(0, 2_000_000_000, 3_000_000)
    >>> tip = np.zeros((stamps.size, 2))
    >>> tip[100, 1] = 0.5  # Y is outside the band at 0.3 s
    >>> obs = observe_axes(stamps, tip, 0, 1_000_000_000, 0.1)
    >>> obs.metrics['settled'], obs.metrics['axis'], round(obs.metrics['settled_at_s'], 4)
    (True, 1, 0.3024)

    """
    acc = np.asarray(tip_acc, dtype=float)
    acc = acc[:, None] if acc.ndim == 1 else acc
    if acc.ndim != 2 or acc.shape[1] == 0:
        raise AscurveValueError('tip_acc must have one column per axis, got shape %r'
                                % (acc.shape,))
    n = acc.shape[1]
    names = list(names) if names is not None else ['axis %d' % i for i in range(n)]
    if len(names) != n:
        raise AscurveValueError('names must have %d entries (one per axis), got %d'
                                % (n, len(names)))

    def per_axis(key, i):
        value = kwargs.get(key)
        if isinstance(value, (list, tuple, np.ndarray)):
            if len(value) != n:
                raise AscurveValueError('%s must have %d entries (one per axis), got %d'
                                        % (key, n, len(value)))
            return value[i]
        return value

    axes = tuple(observe_move(stamps_ns, acc[:, i], start_ns, end_ns, tol,
                              **{k: per_axis(k, i) for k in kwargs}) for i in range(n))
    missing = [(name, obs.reason) for name, obs in zip(names, axes) if not obs.complete]
    if missing:
        if len(missing) == n and len({why for _, why in missing}) == 1:
            return AxesObservation(axes, missing[0][1], None)
        return AxesObservation(axes, '; '.join('%s: %s' % m for m in missing), None)
    k = max(range(n), key=lambda i: (axes[i].metrics['settled_at_s'], -i))
    metrics = {
        'settled': all(obs.metrics['settled'] for obs in axes),
        'settled_at_s': axes[k].metrics['settled_at_s'],
        'settling_time_s': axes[k].metrics['settling_time_s'],
        'residual_peak': max(obs.metrics['residual_peak'] for obs in axes),
        'axis': k,
        'tolerance': axes[k].metrics['tolerance'],
    }
    return AxesObservation(axes, None, metrics)
