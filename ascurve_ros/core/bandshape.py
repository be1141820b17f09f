"""
Band-robust jerk-limited moves: the shortest move that leaves less than ``tol`` ringing.

A finite-jerk shape beside the AS-curve. The stage's acceleration is piecewise linear on a
grid of step ``h`` in an acceleration window ``[0, La]`` and a deceleration window ``[T - Ld,
T]``, with a cruise at ``vmax`` between them; jerk ``|a'| <= jmax``, ``0 <= a <= amax`` in the
first window and ``-amax <= a <= 0`` in the second (so the speed rises and falls
monotonically and stays in ``[0, vmax]`` exactly). Each phase's acceleration and
deceleration are shaped separately, free of the AS-curve's one ``(beta, gamma)`` pair.

The ringing the move leaves on a mode of frequency ``f`` and damping ``zeta`` is linear in the
grid's accelerations: with ``lambda = -zeta w + i w sqrt(1 - zeta^2)`` (``w = 2 pi f``) the
tip acceleration after the end has the envelope amplitude ``R = w^2 / w_d |int exp(lambda (T -
s)) a(s) ds|``, integrated exactly over each linear piece. For a given duration ``T`` a linear
programme finds accelerations whose ``R`` is below ``eps`` at every sampled frequency of the
band with the least ``eps`` (``|z| <= eps`` by cutting planes: a hexagon on a few
frequencies, then the tangent at the phase of each frequency still above ``eps``, until none
is more than 0.1 % above); the duration is searched (bisection and false position) for the
shortest ``T`` with ``eps <= (1 - margin) tol``. Once ``R < tol`` after the end, the tip is
inside the tolerance from the end on, so the settling instant on that frequency is the move's
end: the worst case over the band is the duration itself. The result is checked with the
project's exact settling evaluator (:func:`ascurve_ros.core.robust.settled_at`) on a dense
grid of the band.

On the paper's plant (0.27 m, 0.14 m/s, 1.4 m/s^2, jerk <= 28, 15.87 Hz +- 10 %, zeta 0.015,
tol 0.1 m/s^2) this settles 2.0846 s after the start on every frequency of the band
(``benchmarks/band_shape.py``), against 2.092 s for ZVD on a trapezoid (infinite jerk) and
3.70 s for Ruckig's time-optimal move (it ends at 2.0786 s but rings).
"""

from dataclasses import dataclass
import math

import numpy as np

from .beam import Beam
from .robust import settled_at
from .shapers import SegmentedMotion
from .validation import (AscurveValueError, check_damping, check_finite, check_positive,
                         check_range)

#: Directions of the first cutting planes of ``|z| <= eps`` on each of their frequencies.
POLYGON = 6
#: Largest rotation [rad] of the acceleration phase's ringing relative to the deceleration's
#: between two sampled frequencies of the band (sets how many are sampled).
PHASE_STEP = 0.3
#: Cutting planes: every CUT_STRIDE-th frequency in the first round, at most CUT_ADD cuts
#: added per round, CUT_ROUNDS rounds, relative slack of a frequency that needs no cut.
CUT_STRIDE = 16
CUT_ADD = 40
CUT_ROUNDS = 40
CUT_TOL = 1e-3
#: Duration resolution of the search for the shortest duration [s], and its largest number
#: of linear programmes.
T_RESOLUTION = 1e-4
MAX_SOLVES = 16
#: Relative margin of the programme's jerk and acceleration bounds under the limits (its
#: solution is exact to about 1e-9, and is rescaled to land exactly).
SLACK = 1e-6
#: Frequencies per band of the final check with the exact settling evaluator.
N_CHECK = 401


@dataclass(frozen=True)
class BandShape:
    """
    A band-robust jerk-limited move and its exact worst case.

    Attributes
    ----------
    motion : SegmentedMotion
        The move (piecewise constant jerk), from ``start`` to ``start + distance``.
    duration_s : float
        Duration of the move [s].
    time_optimal_s : float
        Duration of the time-optimal jerk-limited move with the same limits [s].
    residual_bound : float
        Largest ringing amplitude after the end at the sampled band frequencies, from the
        linear programme [m/s^2] (below ``(1 - margin) tol``).
    worst_settled_at_s : float
        Worst settling instant over the ``N_CHECK`` frequencies of the final check, from
        :func:`ascurve_ros.core.robust.settled_at` (equal to the duration when every one
        settles at the end).
    worst_frequency_hz : float
        Frequency of that worst case [Hz].
    frequencies : int
        Band frequencies the linear programme constrained.
    step_s : float
        Grid step of the acceleration [s].

    """

    motion: SegmentedMotion
    duration_s: float
    time_optimal_s: float
    residual_bound: float
    worst_settled_at_s: float
    worst_frequency_hz: float
    frequencies: int
    step_s: float


def phase_time(vmax, amax, jmax):
    """
    Return the time-optimal jerk-limited time from rest to ``vmax`` [s].

    Parameters
    ----------
    vmax, amax, jmax : float
        Limits, > 0.

    Returns
    -------
    float
        ``vmax/amax + amax/jmax`` when ``amax`` is reached, else ``2 sqrt(vmax/jmax)``.

    Examples
    --------
    >>> round(phase_time(0.14, 1.4, 28.0), 6)
    0.15

    """
    if vmax >= amax * amax / jmax:
        return vmax / amax + amax / jmax
    return 2.0 * math.sqrt(vmax / jmax)


def _phase_distance(vmax, amax, jmax):
    """Return the distance of a time-optimal jerk-limited ramp from rest to ``vmax`` [m]."""
    return vmax * phase_time(vmax, amax, jmax) / 2.0


def _weights(nodes, end, lam):
    """
    Return ``int exp(lam (end - s)) a(s) ds`` per node of a piecewise-linear ``a`` (exact).

    ``nodes`` are the node times of one window (``a`` linear between them, zero outside),
    ``lam`` an array of complex rates; the result has shape ``(lam.size, nodes.size)``.
    """
    lam = lam[:, None]
    h = np.diff(nodes)[None, :]
    e0 = np.exp(lam * (end - nodes[None, :-1]))
    e1 = np.exp(lam * (end - nodes[None, 1:]))
    w1 = -e1 / lam + (e0 - e1) / (lam * lam * h)
    w0 = (e0 - e1) / lam - w1
    out = np.zeros((lam.shape[0], nodes.size), dtype=complex)
    out[:, :-1] += w0
    out[:, 1:] += w1
    return out


class _Programme:
    """The linear programme of one problem: node grids, band frequencies, fixed constraints."""

    def __init__(self, d, vmax, amax, jmax, freqs, zeta, h, windows):
        self.d, self.vmax, self.amax, self.jmax = d, vmax, amax, jmax
        self.freqs = freqs
        w = 2.0 * math.pi * freqs
        wd = w * math.sqrt(1.0 - zeta * zeta)
        self.lam = -zeta * w + 1j * wd
        self.scale = w * w / wd
        la, ld = windows
        self.na, self.nd = max(2, math.ceil(la / h)), max(2, math.ceil(ld / h))
        self.la, self.ld = la, ld
        self.ta = np.linspace(0.0, la, self.na + 1)
        self.td_rel = np.linspace(-ld, 0.0, self.nd + 1)
        # The deceleration window's weights do not depend on T (it ends at T).
        self.wd_dec = _weights(self.td_rel, 0.0, self.lam) * self.scale[:, None]
        self.wa0 = _weights(self.ta, la, self.lam) * self.scale[:, None]
        self._fixed()

    def _window_rows(self, off, n, hh, nv):
        """Jerk rows, speed rows and the distance row of one window."""
        jerk = np.zeros((n, nv))
        jerk[np.arange(n), off + np.arange(n)] = -1.0
        jerk[np.arange(n), off + 1 + np.arange(n)] = 1.0
        speed = np.zeros((n + 1, nv))
        dist = np.zeros(nv)
        for k in range(1, n + 1):
            speed[k] = speed[k - 1]
            speed[k, off + k - 1] += hh / 2.0
            speed[k, off + k] += hh / 2.0
        for k in range(n):
            dist += hh * speed[k]
            dist[off + k] += hh * hh / 3.0
            dist[off + k + 1] += hh * hh / 6.0
        return jerk, speed, dist

    def _fixed(self):
        """Build the constraints that do not depend on the duration."""
        na, nd = self.na, self.nd
        n = na + nd + 2
        nv = n + 1
        self.n, self.nv = n, nv
        ha, hd = self.la / na, self.ld / nd
        ja, va, pa = self._window_rows(0, na, ha, nv)
        jd, vd, pd = self._window_rows(na + 1, nd, hd, nv)
        self.ub = np.vstack((ja, -ja, jd, -jd))
        jmax, amax = self.jmax * (1.0 - SLACK), self.amax * (1.0 - SLACK)
        self.bub = np.concatenate((np.full(2 * na, jmax * ha), np.full(2 * nd, jmax * hd)))
        eq = np.zeros((6, nv))
        for r, idx in enumerate((0, na, na + 1, na + 1 + nd)):
            eq[r, idx] = 1.0
        eq[4] = va[-1]
        eq[5] = vd[-1]
        self.eq, self.beq = eq, np.array([0.0, 0.0, 0.0, 0.0, self.vmax, -self.vmax])
        self.dist_row = pa + pd
        self.bounds = [(0.0, amax)] * (na + 1) + [(-amax, 0.0)] * (nd + 1) + [(0.0, None)]
        theta = 2.0 * math.pi * np.arange(POLYGON) / POLYGON
        self.rot = np.exp(-1j * theta)
        self.active = None

    def solve(self, duration):
        """Return ``(eps, accelerations)`` of the least-ringing move of this duration."""
        from scipy.optimize import linprog  # on first use (see ascurve_ros.core)
        cruise = duration - self.la - self.ld
        if cruise < 0.0:
            return math.inf, None
        # The acceleration window's ringing travels on for T - La before the end.
        wa = self.wa0 * np.exp(self.lam * (duration - self.la))[:, None]
        z = np.concatenate((wa, self.wd_dec), axis=1)
        eq = np.vstack((self.eq, self.dist_row))
        beq = np.concatenate((self.beq, [self.d - self.vmax * cruise - self.vmax * self.ld]))
        c = np.zeros(self.nv)
        c[-1] = 1.0
        # Cutting planes for |z a| <= eps: a few fixed directions on a coarse subset of the
        # frequencies, then, while some frequency rings above eps, the tangent at its phase.
        first = np.arange(0, z.shape[0], CUT_STRIDE)
        cuts = (self.rot[:, None, None] * z[None, first, :]).reshape(-1, self.n)
        cut = np.zeros(z.shape[0], dtype=bool)
        if self.active is not None:
            # The frequencies cut in the last solve, at the phases its solution has at this
            # duration (a warm start: the same frequencies bound a nearby duration).
            idx, a_prev = self.active
            za = z[idx] @ a_prev
            cuts = np.vstack((cuts, np.exp(-1j * np.angle(za))[:, None] * z[idx]))
            cut[idx] = True
        x = None
        for _ in range(CUT_ROUNDS):
            ring = np.hstack((cuts.real, -np.ones((cuts.shape[0], 1))))
            r = linprog(c, A_ub=np.vstack((self.ub, ring)),
                        b_ub=np.concatenate((self.bub, np.zeros(ring.shape[0]))), A_eq=eq,
                        b_eq=beq, bounds=self.bounds, method='highs')
            if r.status != 0:
                return math.inf, None
            x = r.x
            za = z @ x[:-1]
            amp = np.abs(za)
            over = np.nonzero(amp > x[-1] * (1.0 + CUT_TOL) + 1e-12)[0]
            if over.size == 0:
                break
            # The worst few, at most one per stretch of CUT_STRIDE frequencies.
            over = over[np.argsort(-amp[over])][:CUT_ADD]
            tangent = np.exp(-1j * np.angle(za[over]))[:, None] * z[over]
            cuts = np.vstack((cuts, tangent))
            cut[over] = True
        amp = np.abs(z @ x[:-1])
        self.active = (np.nonzero(cut)[0], x[:-1])
        return float(np.max(amp)), x[:-1]

    def motion(self, a, duration, start, sign):
        """Build the exact piecewise-constant-jerk motion from the node accelerations."""
        na = self.na
        ha, hd = self.la / na, self.ld / self.nd
        aa = np.clip(a[:na + 1], 0.0, self.amax)
        ad = np.clip(a[na + 1:], -self.amax, 0.0)
        aa[0] = aa[-1] = ad[0] = ad[-1] = 0.0
        # Each window's speed change made exactly vmax (a relative correction at the level of
        # the programme's tolerances, inside the limits' SLACK).
        aa *= self.vmax / np.sum(ha * (aa[:-1] + aa[1:]) / 2.0)
        ad *= self.vmax / -np.sum(hd * (ad[:-1] + ad[1:]) / 2.0)
        ja, jd = np.diff(aa) / ha, np.diff(ad) / hd
        if max(np.max(np.abs(ja)), np.max(np.abs(jd))) > self.jmax or max(
                np.max(aa), -np.min(ad)) > self.amax:
            raise AscurveValueError('the linear programme broke a limit (jerk %r, acceleration '
                                    '%r); try another step'
                                    % (max(np.max(np.abs(ja)), np.max(np.abs(jd))),
                                       max(np.max(aa), -np.min(ad))))
        va = np.concatenate(([0.0], np.cumsum(ha * (aa[:-1] + aa[1:]) / 2.0)))
        vd = self.vmax + np.concatenate(([0.0], np.cumsum(hd * (ad[:-1] + ad[1:]) / 2.0)))
        # The windows' own distances set the cruise so that the move lands exactly.
        pa_end = np.sum(ha * va[:-1] + ha * ha * (aa[:-1] / 2.0 + ja * ha / 6.0))
        pd_len = np.sum(hd * vd[:-1] + hd * hd * (ad[:-1] / 2.0 + jd * hd / 6.0))
        cruise = max(0.0, (self.d - pa_end - pd_len) / self.vmax)
        dur = np.concatenate((np.full(na, ha), [cruise], np.full(self.nd, hd)))
        jerk = np.concatenate((ja, [0.0], jd))
        acc = np.concatenate((aa[:-1], [0.0], ad[:-1]))
        vel = np.concatenate((va[:-1], [self.vmax], vd[:-1]))
        dur, acc, vel, jerk = _merge(dur, acc, vel, jerk, self.jmax)
        steps = dur * (vel + dur * (acc / 2.0 + dur * jerk / 6.0))
        pos = np.concatenate(([0.0], np.cumsum(steps)))[:-1]
        return SegmentedMotion.from_segments(
            start, dur, start + sign * pos, sign * vel, sign * acc, sign * jerk, self.vmax,
            self.amax, 'band-robust')


def _merge(dur, acc, vel, jerk, jmax):
    """Join neighbouring segments of the same jerk (the polynomial continues exactly)."""
    keep = [0]
    for k in range(1, dur.size):
        if abs(jerk[k] - jerk[keep[-1]]) <= 1e-12 * jmax:
            continue
        keep.append(k)
    keep = np.array(keep)
    ends = np.concatenate((keep[1:], [dur.size]))
    joined = np.array([dur[i:j].sum() for i, j in zip(keep, ends)])
    return joined, acc[keep], vel[keep], jerk[keep]


def _check(motion, freqs, zeta, tol):
    """Return the worst exact settling instant over ``freqs`` and where it happens."""
    values = np.array([settled_at(motion, Beam(f, zeta), tol) for f in freqs])
    i = int(np.argmax(values))
    return float(values[i]), float(freqs[i])


def plan_band_shape(distance, vmax, amax, jmax, fn, *, band=0.1, damping_ratio=0.0, tol=0.1,
                    start=0.0, margin=0.1, step=None):
    """
    Plan the shortest jerk-limited move that leaves less than ``tol`` ringing over a band.

    Parameters
    ----------
    distance : float
        Signed length of the move [m], != 0; long enough to reach ``vmax`` with the shape's
        windows (the error says how long).
    vmax, amax, jmax : float
        Speed, acceleration and jerk limits [m/s, m/s^2, m/s^3], > 0.
    fn : float
        Model natural frequency [Hz], > 0.
    band : float
        Relative half-width of the band of true frequencies, in [0, 0.5].
    damping_ratio : float
        Damping ratio of the mode in [0, 0.99].
    tol : float
        Settling tolerance on the tip acceleration [m/s^2], > 0.
    start : float
        Start position [m].
    margin : float
        Fraction of ``tol`` kept free at the sampled frequencies, in (0, 0.5] (covers the
        frequencies between them).
    step : float or None
        Grid step of the acceleration [s], > 0; default a 12th of the shorter of the
        time-optimal ramp to ``vmax`` and the band's shortest period.

    Returns
    -------
    BandShape
        The move, its duration and its worst settling instant over the band.

    Raises
    ------
    AscurveValueError
        For a value outside the ranges above, a move too short for the windows, or when no
        duration up to twice the time-optimal one meets the tolerance.

    Examples
    --------
    The paper's move for the model frequency alone (``band=0``, quick; the +-10 % band of
    ``benchmarks/band_shape.py`` takes about 2 s to plan):

    >>> s = plan_band_shape(0.27, 0.14, 1.4, 28.0, 15.87, band=0.0, damping_ratio=0.015)
    >>> round(s.duration_s, 4), s.worst_settled_at_s == s.duration_s
    (2.0797, True)
    >>> s.motion.peak_jerk <= 28.0, round(s.motion.target, 12)
    (True, 0.27)

    """
    d = check_finite('distance', distance)
    if d == 0.0:
        raise AscurveValueError('distance must be non-zero, got %r' % (distance,))
    vmax = check_positive('vmax', vmax)
    amax = check_positive('amax', amax)
    jmax = check_positive('jmax', jmax)
    fn = check_positive('fn', fn)
    band = check_range('band', band, 0.0, 0.5)
    zeta = check_damping('damping_ratio', damping_ratio)
    tol = check_positive('tol', tol)
    start = check_finite('start', start)
    margin = check_range('margin', margin, 0.0, 0.5)
    if margin == 0.0:
        raise AscurveValueError('margin must be in (0, 0.5], got 0.0')
    lo_f, hi_f = fn * (1.0 - band), fn * (1.0 + band)
    ramp = phase_time(vmax, amax, jmax)
    period = 1.0 / hi_f
    h = min(ramp, period) / 12.0 if step is None else check_positive('step', step)
    if h > min(ramp, period) / 4.0:
        raise AscurveValueError('step must be at most %r s (a quarter of the shorter of the '
                                'ramp to vmax and the shortest period), got %r'
                                % (min(ramp, period) / 4.0, h))
    # Each window: the time-optimal ramp and two periods of the band's lowest frequency.
    window = ramp + 2.0 / lo_f
    need = vmax * window + _phase_distance(vmax, amax, jmax)
    if abs(d) < need:
        raise AscurveValueError('distance must be at least %r m for this shape (a cruise at '
                                'vmax between its %.4g s windows), got %r' % (need, window, d))
    optimal = abs(d) / vmax + ramp
    span = max(hi_f - lo_f, 1e-6 * fn)
    n_f = 1 if band == 0.0 else max(3, math.ceil(2.0 * math.pi * span * optimal / PHASE_STEP)
                                    + 1)
    freqs = np.linspace(lo_f, hi_f, n_f)
    prog = _Programme(abs(d), vmax, amax, jmax, freqs, zeta, h, (window, window))
    target = (1.0 - margin) * tol
    lo, hi, best, eps_lo = optimal, None, None, math.inf
    t = optimal + 0.25 / hi_f
    while t <= 2.0 * optimal:
        eps, a = prog.solve(t)
        if eps <= target:
            hi, best = t, (eps, a)
            break
        lo, eps_lo, t = t, eps, t + 0.25 / hi_f
    if best is None:
        raise AscurveValueError('no duration up to %r s leaves ringing below (1 - margin) * '
                                'tol = %r m/s^2 over the band' % (2.0 * optimal, target))
    # The shortest feasible duration: bisection steps alternating with false-position steps
    # on log(eps) (which is close to linear in the duration near the answer).
    e_lo, e_hi = eps_lo, best[0]
    for n in range(MAX_SOLVES):
        if hi - lo <= T_RESOLUTION:
            break
        mid = 0.5 * (lo + hi)
        if n % 2 == 0 and math.isfinite(e_lo) and e_lo > 0.0 and e_hi > 0.0:
            u = math.log(e_lo / target) / math.log(e_lo / e_hi)
            mid = lo + min(max(u, 0.1), 0.9) * (hi - lo)
        eps, a = prog.solve(mid)
        if eps <= target:
            hi, best, e_hi = mid, (eps, a), eps
        else:
            lo, e_lo = mid, eps
    motion = prog.motion(best[1], hi, start, 1.0 if d > 0 else -1.0)
    check = np.linspace(lo_f, hi_f, N_CHECK if band > 0.0 else 1)
    worst, where = _check(motion, check, zeta, tol)
    return BandShape(motion=motion, duration_s=float(motion.duration), time_optimal_s=optimal,
                     residual_bound=best[0], worst_settled_at_s=worst,
                     worst_frequency_hz=where, frequencies=n_f, step_s=h)
