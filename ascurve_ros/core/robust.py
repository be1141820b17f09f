"""
Robust tuning: the beta and gamma whose worst settling instant over the frequency bands is least.

The settling instant of a move on a true plant is ``max(end of move, last time |x2''| >=
tol)``; after the end the tip rings freely, so it is fixed by the ringing there, which
:mod:`ascurve_ros.core.ringing` gives in closed form for whole grids of shapes and
frequencies. For a move (distance, limits, optional jerk limit), one or several modes, each
with a band of possible true frequencies, the tuner minimises over ``beta in [beta_min, 1]``
(``beta_min`` from the jerk limit) and ``gamma in [1, GAMMA_LIMIT]`` the worst instant
over every band.

Search: the box (``gamma <= GAMMA_MAX``) shrinks to where the move alone ends before the best
seed settles (the duration grows with beta and gamma). Candidates: a grid over it, the shapes
whose C1 and C2 zero combs put a tooth on band frequencies (:func:`_comb_candidates`), the
exact zeros of the ringing at band frequencies (:func:`_zero_candidates`) and a grid beyond
the box, up to ``GAMMA_LIMIT`` where a long gentle deceleration can settle sooner
(:func:`_beyond`), ranked by an exact lower bound
(the worst over a sampled subset of frequencies); the best few, kept apart, are refined by
local steps on that bound, the best of them checked over the continuous bands
(:func:`ascurve_ros.core.ringing.band_worst`), and the winner is polished by a pattern search
on fine windows around its worst frequencies, with any worse frequency the continuous check
then finds exchanged in (:func:`_polish`). Two kinds of optimum stop a pattern search short:
when the winner ends settled (its worst case is the move's duration) the best shape lies on
the edge of the settled region, often where it meets the jerk limit, and rays slide along
that edge from the winner and from the box's lower edges (:func:`_settled_edge`); when the
pattern search gained more than :data:`VALLEY_GAIN`, it may have stopped part of the way
down a narrow valley, which a walk with steps in many directions follows
(:func:`_valley_walk`). Last, a fine grid's lines on the edges of the box (``gamma = 1``
and the rows just above it, ``beta = beta_min``, ``beta = 1``: the optimum often lies on or
next to one of them, in a basin the coarse grid can miss; ``gamma = GAMMA_MAX``, next to
pockets just beyond it), and the line ``beta = 1`` beyond the box (under a jerk limit,
``beta = beta_min`` too), are scanned with exact lower bounds (:func:`_scan` with
``edges``), and, unless the result ends settled, a walk in :data:`FAST_DIRECTIONS`
directions whose every step is checked over the bands follows valleys thinner than that
grid (:func:`_checked_walk`: the optimum is often such a needle). The reported worst case
is the final continuous check. The crater is a seed, so the result is never worse than the
crater on the same check; when nothing beats it, the crater is returned with the reason.
``search='thorough'`` goes on from the fast search's result (so it is never worse): it
scans that fine grid over the whole box (and those lines beyond it), for the pockets
narrower than the coarse grids (:func:`_scan`), and walks again in
:data:`CHECKED_DIRECTIONS` directions.
"""

from dataclasses import dataclass
import functools
import math
import time
from typing import Optional

import numpy as np

from . import ringing
from .beam import settling
from .ringing import Mode
from .tuning import (a_star, free_vibration_conditions, MOVE_GAMMA, SEARCHES, tau_m,
                     tune_crater, Tuning)
from .validation import AscurveValueError, check_damping, check_positive, check_range

#: Problems whose tuning is kept (the same plant, limits and distance are tuned once).
CACHE_SIZE = 256
#: Upper end of gamma of the box: its grids, comb teeth, zeros, edge scans and the thorough
#: search's scan (a deceleration four times as long as the acceleration); beyond it, a coarser
#: grid, comb teeth up to BEYOND_COMB and the scans' lines ``beta = 1`` and ``beta_min``.
GAMMA_MAX = 4.0
#: Upper end of gamma of every shape (a deceleration at most 64 times as long as the
#: acceleration; :data:`ascurve_ros.core.tuning.MOVE_GAMMA`, what a move may be given by hand).
GAMMA_LIMIT = MOVE_GAMMA[1]
#: Beyond the box (:func:`_beyond`): a grid of :data:`BEYOND_BETAS` betas by gammas spaced by
#: the ratio :data:`BEYOND_RATIO`, and comb teeth up to ``gamma = BEYOND_COMB`` at
#: :data:`BEYOND_TEETH` positions per band (its ends, widened by :data:`COMB_MARGIN`), the best
#: :data:`KEEP_BEYOND` of each, at least a step of that grid apart, joining the refined
#: candidates; and the best :data:`KEEP_WIDE` of those teeth once more, refined from the
#: spacing of the teeth (a pocket between them is reached from afar).
BEYOND_BETAS = 21
BEYOND_RATIO = 1.05
BEYOND_COMB = 6.0
BEYOND_TEETH = 2
KEEP_BEYOND = 3
KEEP_WIDE = 1
#: Points per side of the first grid, points kept per level and levels of refinement.
GRID = 16
KEEP = 10
KEEP_ZEROS = 6
LEVELS = 4
#: Frequencies per mode while searching (exact instants; a lower bound of the worst case).
N_SEARCH = 48
#: Candidates given the continuous-band check at the end.
N_CHECK = 5
#: Frequencies per mode of the first screening, teeth positions per band and margin.
N_SCREEN = 10
COMB = 5
COMB_MARGIN = 0.25
#: The final pattern search: rounds, steps per round, how much smaller each round's first
#: step is than the one before, frequencies per window of a maximum and of the sweep over
#: each band beside those windows.
POLISH_ROUNDS = 4
POLISH_STEPS = 8
POLISH_SHRINK = 2.0
#: Steps of the pattern search evaluated as one batch (the step and its halvings), and after
#: a step that found a better shape (another success is then as likely as a halving).
POLISH_BATCH = 4
POLISH_BATCH_AFTER_MOVE = 2
WINDOW = 11
N_WINDOWS = 24
#: A shape ends settled when its worst case is its duration (to this relative tolerance);
#: then the edge search of the settled region: points per scan of the box's lower edges,
#: directions of each step along the edge, steps, the least step (in grid steps) and the
#: rounds of exchange.
SETTLED_RTOL = 1e-12
EDGE_SCAN = 256
EDGE_DIRECTIONS = 31
EDGE_STEPS = 12
EDGE_LEAST = 1e-4
EDGE_ROUNDS = 1
#: Lengths tried at once by each step of those walks, each this much shorter than the last.
WALK_LENGTHS = 1
WALK_SHRINK = 4.0
#: After a pattern search that gained more than this (relative), it may have stopped part
#: of the way down a valley: the walk down it and its directions.
VALLEY_GAIN = 1e-3
VALLEY_DIRECTIONS = 32
#: Steps of the valley and edge walks evaluated as one batch, and after a step that moved.
VALLEY_BATCH = 4
VALLEY_BATCH_AFTER_MOVE = 2
#: Its directions: the eight neighbours and the eight knight's moves between them, so that
#: it can follow a narrow valley that runs obliquely.
POLISH_OFFSETS = np.array([(i, j) for i in (-2, -1, 0, 1, 2) for j in (-2, -1, 0, 1, 2)
                           if max(abs(i), abs(j)) == 1 or abs(i) + abs(j) == 3], dtype=float)
#: The thorough search's scan (:func:`_scan`): its grid steps in beta and gamma, and how many
#: of the shapes it finds below the fast search's worst case get the continuous-band check.
SCAN_STEP = (0.005, 0.02)
SCAN_CHECK = 10
#: Rows of that grid from ``gamma = 1`` up that the fast search's scan of the edges takes
#: (several optima lie in pockets just off the symmetric move, gamma 1.01-1.04).
SCAN_SYMMETRIC_ROWS = 3
#: Both scans also screen the lines ``beta = 1`` and (under a jerk limit) ``beta_min``
#: beyond the box (:func:`_beyond_edges`), one even grid per octave of gamma at a step of 1 %
#: of the octave's start.
SCAN_BEYOND = 1.01
#: The last walk (:func:`_checked_walk`): its directions in the thorough search and in the
#: fast one (16: 6 of the 33 misses of the fast search on the 285 stored plants fixed, for
#: about 17 % more time; 32 fixed 8 for 25 %), their length per axis (beta, gamma) at radius
#: 1 (in gamma, for a start at gamma <= CHECKED_REACH_GAMMA), the candidates of a step checked
#: over the bands, the most steps and the least radius.
CHECKED_DIRECTIONS = 32
FAST_DIRECTIONS = 16
CHECKED_REACH = (0.0005, 0.002)
#: Above this gamma the walk's reach in gamma grows in proportion to gamma (the reach chosen
#: near it, kept as a ratio): on the 285 stored plants, 3 of the fast search's 22 misses fixed
#: (at gamma 4-28), none new, in the same time (interleaved A/B).
CHECKED_REACH_GAMMA = 2.0
CHECKED_CANDIDATES = 3
CHECKED_STEPS = 40
CHECKED_LEAST = 1e-3
#: Exact zeros of the ringing: grid of starts per side, Newton iterations from them and in
#: the continuation across the band, largest step, frequencies per band.
ZERO_GRID = 10
ZERO_ITERATIONS = 10
ZERO_CONTINUE = 4
ZERO_STEP = 0.05
ZERO_FREQUENCIES = 5


@dataclass(frozen=True)
class RobustTuning(Tuning):
    """
    A :class:`Tuning` chosen for the worst case over frequency bands.

    Attributes
    ----------
    worst_settled_at_s : float
        Worst settling instant from the move's start over the continuous bands, from a dense
        final check of the chosen shape (:func:`ascurve_ros.core.ringing.band_worst`, a branch
        and bound over frequency), not a bound: the largest instant it finds, which the tests
        compare with exact sweeps of 100001 frequencies per band (agreement within 1e-6
        relative).
    worst_frequency_hz : float
        True frequency at which that worst case happens (an exact sweep of +-1e-4 around it
        reaches the worst case within 1e-6).
    crater_worst_settled_at_s : float
        The same figure for the paper's crater on the first mode, on the same move and bands.
    crater_exceeds_jerk : bool
        Whether that crater breaks the jerk limit (its beta is below ``beta_min``): then it was
        not a candidate, and its worst case may be below the tuned one.
    move_duration_s : float
        Duration of the chosen move.
    band : float
        Relative half-width of the first mode's band.
    fallback : str or None
        Why the crater was kept, when it was.
    candidates : int
        Number of (beta, gamma) pairs evaluated.
    search : str or None
        The search of a ``robust`` tuning (``'fast'`` or ``'thorough'``); None for ``dual``.

    """

    worst_settled_at_s: float = math.nan
    worst_frequency_hz: float = math.nan
    crater_worst_settled_at_s: float = math.nan
    crater_exceeds_jerk: bool = False
    move_duration_s: float = math.nan
    band: float = math.nan
    fallback: Optional[str] = None
    candidates: int = 0
    search: Optional[str] = None

    def as_dict(self):
        """Return the fields as a plain dict (for JSON and diagnostics)."""
        out = super().as_dict()
        out.update(worst_settled_at_s=self.worst_settled_at_s,
                   worst_frequency_hz=self.worst_frequency_hz,
                   crater_worst_settled_at_s=self.crater_worst_settled_at_s,
                   crater_exceeds_jerk=self.crater_exceeds_jerk,
                   move_duration_s=self.move_duration_s, band=self.band,
                   fallback=self.fallback, candidates=self.candidates, search=self.search)
        return out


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

    Examples
    --------
    >>> from ascurve_ros.core.beam import Beam
    >>> from ascurve_ros.core.profile import plan_move
    >>> prof = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> round(settled_at(prof, Beam(15.87, 0.015), 0.1), 4)
    2.0981

    """
    return max(profile.duration, settling(profile, beam, tol).settled_at_s)


def worst_case(profile, fn, band, damping_ratio, tol, modes=None):
    """
    Return the worst settling instant of a planned move over the continuous band(s).

    Parameters
    ----------
    profile : MoveProfile
        The planned move.
    fn : float
        Model natural frequency [Hz] (ignored when ``modes`` is given).
    band : float
        Relative half-width of the band.
    damping_ratio : float
        Damping ratio in [0, 0.99] (:data:`ascurve_ros.core.validation.DAMPING_MAX`).
    tol : float
        Tolerance [m/s^2].
    modes : sequence of Mode or None
        Several modes instead of ``fn, band, damping_ratio``.

    Returns
    -------
    (float, float)
        Worst settling instant [s] and the frequency [Hz] where it happens.

    Examples
    --------
    >>> from ascurve_ros.core.profile import plan_move
    >>> prof = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=0.5, gamma=1.26)
    >>> worst, f = worst_case(prof, 15.87, 0.1, 0.015, 0.1)
    >>> round(worst, 4), round(f, 3)
    (2.5491, 14.283)

    """
    if modes is None:
        modes = (Mode(check_positive('fn', fn), check_damping('damping_ratio', damping_ratio),
                      check_range('band', band, 0.0, 0.99)),)
    tol = check_positive('tol', tol)
    if profile.case == 'zero':
        return 0.0, float(modes[0].frequency_hz)
    w, f = ringing.band_worst(abs(profile.distance), profile.vmax, profile.amax,
                              profile.beta, profile.gamma, modes, tol)
    return float(w[0]), float(f[0])


def check_modes(modes):
    """
    Validate a list of modes and return it as a tuple of :class:`Mode`.

    Parameters
    ----------
    modes : sequence of Mode or of (frequency_hz, damping_ratio, band[, gain])
        At least one mode.

    Returns
    -------
    tuple of Mode
        The validated modes.

    Raises
    ------
    AscurveValueError
        For an empty list, a frequency that is not finite and > 0, a damping ratio outside
        [0, 0.99], a band outside [0, 1) or a gain that is not finite and > 0.

    """
    try:
        items = list(modes)
    except TypeError:
        raise AscurveValueError('modes must be a list of modes, got %r' % (modes,)) from None
    if not items:
        raise AscurveValueError('modes must name at least one mode, got an empty list')
    out = []
    for i, m in enumerate(items):
        if not isinstance(m, Mode):
            try:
                m = Mode(*m)
            except TypeError:
                raise AscurveValueError('mode %d must be (frequency_hz, damping_ratio, band'
                                        '[, gain]), got %r' % (i + 1, m)) from None
        f = check_positive('mode %d frequency_hz' % (i + 1), m.frequency_hz)
        z = check_damping('mode %d damping_ratio' % (i + 1), m.damping_ratio)
        b = check_range('mode %d band' % (i + 1), m.band, 0.0, 1.0)
        if b >= 1.0:
            raise AscurveValueError('mode %d band must be in [0, 1), got %r' % (i + 1, b))
        g = check_positive('mode %d gain' % (i + 1), m.gain)
        out.append(Mode(f, z, b, g))
    return tuple(out)


class _Problem:
    """A validated robust-tuning problem and its evaluation counters."""

    def __init__(self, distance, vmax, amax, modes, tol, beta_min):
        self.distance, self.vmax, self.amax = distance, vmax, amax
        self.modes, self.tol, self.beta_min = modes, tol, beta_min
        self.evaluated = 0
        self.packs = {}
        self.sweep_packs = {}

    def timing(self, beta, gamma):
        """Return the phase timing of moves of the given shapes."""
        return ringing.move_timing(self.distance, self.vmax, self.amax, beta, gamma)

    def duration(self, beta, gamma):
        """Return the duration of moves of the given shapes."""
        return self.timing(beta, gamma)['duration']

    def bound(self, beta, gamma, n=None):
        """
        Return an exact lower bound of the worst case (``n`` frequencies per mode).

        :func:`ringing.sampled_bound`, with the packed sweeps kept per ``n``.
        """
        self.evaluated += np.size(beta)
        n = n or N_SEARCH
        if n not in self.sweep_packs:
            self.sweep_packs[n] = ringing.sweeps_pack(self.modes, self.tol, n)
        return ringing.sampled_bound(self.distance, self.vmax, self.amax, beta, gamma,
                                     self.modes, self.tol, n, iterations=3,
                                     pack=self.sweep_packs[n])[0]

    def pack(self, windows, first=None):
        """
        Return windows packed for the kernels (:func:`ringing.pack_windows`).

        With ``first``, that window forms the group that screens the shapes. The tuning
        evaluates the same windows many times: the packs are kept, keyed by the identity of
        the window arrays, which the entry keeps alive.
        """
        key = (tuple(id(f) for _, f in windows), first)
        if key not in self.packs:
            self.packs[key] = (ringing.pack_windows(windows, self.tol, first), list(windows))
        return self.packs[key][0]

    def on_windows(self, pts, windows, first=None, limit=None):
        """
        Return the worst case of shapes over windows (:func:`ringing.packed_worst`).

        With ``first``, that window screens the shapes; above ``limit`` only a lower bound.
        """
        return ringing.packed_worst(self.distance, self.vmax, self.amax, pts[:, 0], pts[:, 1],
                                    self.pack(windows, first), limit)[0]

    def search(self, name, start, estimate, windows, where, *args):
        """
        Run the compiled local search ``name`` from ``start`` on the windows; return its result.

        ``estimate`` is the start's worst case on the windows; the window holding the
        frequency ``where`` screens the shapes (:func:`_screen`); the shapes stay in
        ``gamma <= GAMMA_LIMIT``. Returns the best shape and its worst case on the windows.
        """
        pack = self.pack(windows, _screen(windows, where))
        b, g, value, count = getattr(ringing.kernels(), name)(
            self.distance, self.vmax, self.amax, float(start[0]), float(start[1]),
            self.beta_min, 1.0, 1.0, GAMMA_LIMIT, float(estimate), *args, *pack,
            ringing.NEWTON_ITERATIONS, ringing.EVEN_STEP)
        self.evaluated += count
        return np.array([b, g]), float(value)

    def worst(self, beta, gamma):
        """Return the continuous-band worst case and its frequency."""
        return ringing.band_worst(self.distance, self.vmax, self.amax, beta, gamma, self.modes,
                                  self.tol)


def _comb_candidates(problem, tm, b_hi, g_hi, teeth=None):
    """
    Return shapes whose C1 and C2 zero combs put a tooth at chosen band frequencies.

    The deceleration phase has zeros at multiples of ``1 / (beta gamma tau_m)`` (C1) and of
    ``1 / (gamma tau_m)`` (C2): the k-th C1 tooth at ``u1`` and the m-th C2 tooth at ``u2``
    mean ``gamma = m / (u2 tau_m)`` and ``beta = k u2 / (m u1)``. Good robust shapes are
    small islands in (beta, gamma) but lie on such teeth, so the teeth positions are gridded
    over each mode's band (a little beyond it), for every ``(k, m)`` in the box.
    """
    teeth = COMB if teeth is None else teeth
    out, steps = [], []
    bands = [m.limits for m in problem.modes]
    for lo1, hi1 in bands:
        for lo2, hi2 in bands:
            w1, w2 = max(hi1 - lo1, 1e-3 * hi1), max(hi2 - lo2, 1e-3 * hi2)
            u1 = np.linspace(lo1 - COMB_MARGIN * w1, hi1 + COMB_MARGIN * w1, teeth)
            u2 = np.linspace(lo2 - COMB_MARGIN * w2, hi2 + COMB_MARGIN * w2, teeth)
            rel = np.array([(u1[1] - u1[0]) / u1.mean(), (u2[1] - u2[0]) / u2.mean()])
            u1, u2 = u1[u1 > 0.0], u2[u2 > 0.0]
            if u1.size == 0 or u2.size == 0:
                continue
            m_lo = max(1, math.ceil(u2.min() * tm))
            m_hi = int(math.floor(u2.max() * tm * g_hi))
            if m_hi < m_lo:
                continue
            # Every (m, k, u1, u2) at once, in that order; the box keeps the feasible ones.
            m = np.arange(m_lo, m_hi + 1, dtype=float)[:, None, None, None]
            k = np.arange(1, math.ceil(b_hi * m_hi * u1.max() / u2.min()) + 1,
                          dtype=float)[None, :, None, None]
            g = m / (u2[None, None, None, :] * tm)
            bb = k * u2[None, None, None, :] / (m * u1[None, None, :, None])
            gg = np.broadcast_to(g, bb.shape)
            ok = (gg >= 1.0) & (gg <= g_hi) & (bb >= problem.beta_min) & (bb <= b_hi)
            if ok.any():
                out.append(np.column_stack((bb[ok], gg[ok])))
                steps.append(np.broadcast_to(rel, (int(ok.sum()), 2)))
    if not out:
        return np.empty((0, 2)), np.empty((0, 2))
    pts, steps = np.concatenate(out), np.concatenate(steps)
    # On a short move the phases are shorter than tau_m: move the shapes so that the teeth
    # fall where they were meant to (fixed point of gamma t1 = gamma0 tau_m and gamma tj =
    # gamma0 beta0 tau_m, with t1 and tj from the move's own timing).
    b, g = ringing.kernels().comb_fixed_point(
        problem.distance, problem.vmax, problem.amax, ringing.as_kernel_array(pts[:, 0]),
        ringing.as_kernel_array(pts[:, 1]), tm, problem.beta_min, b_hi, g_hi, 8)
    return np.column_stack((b, g)), steps


def _zeros(problem, pts, freqs, zeta, iterations):
    """
    Return the shapes near ``pts`` where the ringing at ``freqs`` vanishes exactly (Newton).

    With damping, a short move or the acceleration phase's ringing, the free-vibration
    conditions no longer give exact zeros; the residual phasor ``w(beta, gamma)`` at one
    frequency still has isolated exact zeros near them (two real equations, two unknowns).
    Newton's method on ``(Re w, Im w)`` from each start (its own frequency), steps limited to
    :data:`ZERO_STEP`, compiled (:func:`ascurve_ros.core.kernels.zeros`). Returns the
    converged, feasible shapes and their frequencies.
    """
    b, g = ringing.shapes(pts[:, 0], pts[:, 1])
    f = ringing.as_kernel_array(np.broadcast_to(np.asarray(freqs, dtype=float), b.shape))
    lo = problem.beta_min
    b, g, done = ringing.kernels().zeros(problem.distance, problem.vmax, problem.amax, b, g, f,
                                         float(zeta), iterations, lo, ZERO_STEP, GAMMA_MAX,
                                         1e-10 * problem.amax)
    ok = done & (b >= lo) & (b <= 1.0) & (g >= 1.0) & (g <= GAMMA_MAX)
    return np.column_stack((b[ok], g[ok])), f[ok]


def _zero_candidates(problem, b_hi, g_hi):
    """
    Return exact zeros of the ringing at frequencies spread over each mode's band.

    Newton from a coarse grid over the box at the model frequency, then continued from those
    zeros to :data:`ZERO_FREQUENCIES` frequencies across the band (a few steps each, the zero
    moves little with the frequency).
    """
    b_lo = problem.beta_min
    bb, gg = np.meshgrid(np.linspace(b_lo, b_hi, ZERO_GRID), np.linspace(1.0, g_hi, ZERO_GRID))
    starts = np.column_stack((bb.ravel(), gg.ravel()))
    out = []
    for mode in problem.modes:
        fn, zeta = mode.frequency_hz, mode.damping_ratio
        z, _ = _zeros(problem, starts, np.full(len(starts), fn), zeta, ZERO_ITERATIONS)
        if len(z) == 0:
            continue
        z = np.unique(np.round(z, 9), axis=0)
        out.append(z)
        lo, hi = mode.limits
        if hi > lo:
            others = np.linspace(lo, hi, ZERO_FREQUENCIES)
            zs = np.tile(z, (others.size, 1))
            zc, _ = _zeros(problem, zs, np.repeat(others, len(z)), zeta, ZERO_CONTINUE)
            out.append(zc)
    if not out:
        return np.empty((0, 2))
    return np.concatenate(out)


def _box(problem, incumbent):
    """Return ``(beta_max, gamma_max)``: beyond them the move alone outlasts ``incumbent``."""
    gs = np.linspace(1.0, GAMMA_MAX, 513)
    ok = problem.duration(problem.beta_min, gs) <= incumbent
    g_max = gs[np.nonzero(ok)[0][-1]] if ok.any() else 1.0
    g_max = min(GAMMA_MAX, g_max + gs[1] - gs[0])
    bs = np.linspace(problem.beta_min, 1.0, 513)
    ok = problem.duration(bs, 1.0) <= incumbent
    b_max = bs[np.nonzero(ok)[0][-1]] if ok.any() else problem.beta_min
    b_max = min(1.0, b_max + bs[1] - bs[0])
    return b_max, g_max


def _diverse(points, scores, count, spacing):
    """Return indices of up to ``count`` best points at least ``spacing`` apart (greedy)."""
    return ringing.kernels().diverse(ringing.as_kernel_array(points),
                                     ringing.as_kernel_array(scores), int(count),
                                     ringing.as_kernel_array(spacing))


def _search(problem, seeds, tm, best_seed, search='fast'):
    """
    Return the best shape found, its continuous-band worst case and the frequency of it.

    The fast search ends with the scan of a fine grid's lines on the edges of the box
    (:func:`_scan` with ``edges``) and, unless the result ends settled, a walk down thin
    valleys (:func:`_checked_walk` in :data:`FAST_DIRECTIONS` directions);
    ``search='thorough'`` then scans the whole grid and walks again, in
    :data:`CHECKED_DIRECTIONS` directions.
    """
    seeds = np.array(seeds, dtype=float).reshape(-1, 2)
    b_lo = problem.beta_min
    b_hi, g_hi = _box(problem, best_seed)
    # A plain grid over the box and the comb teeth, screened with few frequencies.
    h = np.array([max((b_hi - b_lo) / (GRID - 1), 1e-6), max((g_hi - 1.0) / (GRID - 1), 1e-6)])
    h0 = h
    bb, gg = np.meshgrid(b_lo + h[0] * np.arange(GRID), 1.0 + h[1] * np.arange(GRID))
    grid = np.column_stack((np.clip(bb.ravel(), b_lo, 1.0), gg.ravel()))
    comb, rel = _comb_candidates(problem, tm, b_hi, g_hi)
    zeros = _zero_candidates(problem, b_hi, g_hi)
    pts = np.concatenate((seeds, grid, comb))
    step = np.concatenate((np.broadcast_to(h / 3.0, (len(seeds), 2)),
                           np.broadcast_to(h, (len(grid), 2)), rel * comb))
    lb = problem.bound(pts[:, 0], pts[:, 1], N_SCREEN)
    pick = _diverse(pts, lb, KEEP, step)
    centres, h = pts[pick], step[pick] / 2.0
    centres, h = _join(problem, centres, h, zeros, np.broadcast_to(h0 / 10.0, zeros.shape),
                       KEEP_ZEROS)
    out, o_step = _beyond(problem, best_seed)
    centres, h = _join(problem, centres, h, out, o_step, KEEP_BEYOND)
    if len(out) and BEYOND_COMB > GAMMA_MAX:
        oc, rel = _comb_candidates(problem, tm, 1.0, min(out[-1, 1], BEYOND_COMB),
                                   BEYOND_TEETH)
        beyond = oc[:, 1] > GAMMA_MAX
        oc, rel = oc[beyond], rel[beyond]
        # Twice: at the grid's steps (several teeth, each searched nearby) and at the teeth's
        # own spacing (the best one, searched as widely as the teeth are apart).
        centres, h = _join(problem, centres, h, oc, _beyond_steps(problem, oc), KEEP_BEYOND)
        centres, h = _join(problem, centres, h, oc, rel * oc, KEEP_WIDE)
    c_lb = problem.bound(centres[:, 0], centres[:, 1])
    pool_pts, pool_lb = [centres], [c_lb]
    offsets = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0)],
                       dtype=float)
    lo, hi = np.array([b_lo, 1.0]), np.array([1.0, GAMMA_LIMIT])
    rows = np.arange(len(centres))
    for _ in range(LEVELS):
        new = np.clip(centres[:, None, :] + offsets[None, :, :] * h[:, None, :], lo, hi)
        lb = problem.bound(new[..., 0].ravel(), new[..., 1].ravel()).reshape(new.shape[:2])
        pool_pts.append(new.reshape(-1, 2))
        pool_lb.append(lb.ravel())
        j = np.argmin(lb, axis=1)
        better = lb[rows, j] < c_lb
        centres = np.where(better[:, None], new[rows, j], centres)
        c_lb = np.where(better, lb[rows, j], c_lb)
        h = np.where(better[:, None], h, h / 2.5)
    allp = np.concatenate(pool_pts)
    i, worst, where = _least_worst(problem, allp, np.concatenate(pool_lb))
    h = np.maximum(step[pick].min(axis=0), 1e-4) / 2.0
    before = worst
    point, worst, where, windows = _polish(problem, allp[i], h, worst, where)
    if _ends_settled(problem, point, worst):
        point, worst, where = _settled_edge(problem, point, worst, where, h0)
    elif worst < before * (1.0 - VALLEY_GAIN):
        point, worst, where = _valley_walk(problem, point, worst, where, windows,
                                           np.full(2, h.min()))
    # The fast search's end; the thorough one goes on from it, so it is never worse.
    point, worst, where = _scan(problem, point, worst, where, edges=True)
    if not _ends_settled(problem, point, worst):
        point, worst, where = _checked_walk(problem, point, worst, where, FAST_DIRECTIONS)
    if search == 'thorough':
        point, worst, where = _scan(problem, point, worst, where)
        if not _ends_settled(problem, point, worst):
            point, worst, where = _checked_walk(problem, point, worst, where)
    return point, worst, where


def _join(problem, centres, h, pts, steps, keep):
    """Return ``centres`` and their half steps with the best ``keep`` of ``pts``, kept apart."""
    if not len(pts):
        return centres, h
    pick = _diverse(pts, problem.bound(pts[:, 0], pts[:, 1], N_SCREEN), keep, steps)
    return np.concatenate((centres, pts[pick])), np.concatenate((h, steps[pick] / 2.0))


def _beyond(problem, limit):
    """
    Return the grid of shapes with ``GAMMA_MAX < gamma <= GAMMA_LIMIT`` and their steps.

    A long, gentle deceleration excites the beam little: where the ringing outlasts the move,
    a shape with a larger gamma (the ringing of the acceleration cancelled by beta, the
    deceleration at ``amax / gamma``) can settle sooner although it ends later. The duration
    grows with gamma, so the grid stops where the move alone (at ``beta_min``) outlasts
    ``limit``, the best seed's worst case; it is empty when that is at GAMMA_MAX already.
    Each point's step is the grid's (in gamma, relative to it).
    """
    g_hi = _beyond_top(problem, limit)
    if g_hi is None:
        return np.empty((0, 2)), np.empty((0, 2))
    n = max(2, int(math.ceil(math.log(g_hi / GAMMA_MAX) / math.log(BEYOND_RATIO))) + 1)
    bb, gg = np.meshgrid(np.linspace(problem.beta_min, 1.0, BEYOND_BETAS),
                         np.geomspace(GAMMA_MAX, g_hi, n)[1:])
    pts = np.column_stack((bb.ravel(), gg.ravel()))
    return pts, _beyond_steps(problem, pts)


def _beyond_top(problem, limit):
    """
    Return the gamma beyond the box up to which a shape can beat ``limit``, or None.

    None when the move alone (at ``beta_min``, its shortest) outlasts ``limit`` at GAMMA_MAX
    already, or when there is nothing beyond the box; else the first gamma of a geometric grid
    of 257 where it does, or GAMMA_LIMIT.
    """
    if GAMMA_LIMIT <= GAMMA_MAX:
        return None
    gs = np.geomspace(GAMMA_MAX, GAMMA_LIMIT, 257)
    ok = problem.duration(problem.beta_min, gs) < limit
    if not ok.any():
        return None
    return float(gs[min(np.nonzero(ok)[0][-1] + 1, gs.size - 1)])


def _beyond_steps(problem, pts):
    """Return the steps of the grid beyond the box at shapes (in gamma, relative to it)."""
    return np.column_stack((np.full(len(pts), max(1.0 - problem.beta_min, 1e-6)
                                    / (BEYOND_BETAS - 1)), pts[:, 1] * (BEYOND_RATIO - 1.0)))


def _ends_settled(problem, point, worst):
    """Return whether a shape's worst case is its move's duration: it ends settled."""
    return worst <= problem.duration(point[0], point[1]) * (1.0 + SETTLED_RTOL)


def _checked_walk(problem, point, worst, where, directions=CHECKED_DIRECTIONS):
    """
    Return a better shape along a valley thinner than the scan's grid, its worst case, frequency.

    Where, across the band, one more extremum of the ringing stays inside the tolerance, the
    worst case can be least along a valley a few 1e-4 wide in beta and oblique to both axes;
    the pattern search stops at its tip and :func:`_valley_walk` walks on windows that stop
    being the worst frequencies part of the way down. Here every step tries ``directions``
    directions all around (:data:`CHECKED_DIRECTIONS` in the thorough search,
    :data:`FAST_DIRECTIONS` in the fast one; per axis :data:`CHECKED_REACH` times a
    radius, in gamma also times the start's gamma over :data:`CHECKED_REACH_GAMMA` above it)
    on the windows of the start (:func:`_windows`), screened by the window holding the
    current worst frequency; the best :data:`CHECKED_CANDIDATES` below the current worst case
    are checked over the continuous bands in that order, and the first that is better there
    becomes the shape and doubles the radius (at most 1). A candidate the bands judge worse
    adds a window at the frequency they found; a step with none better halves the radius.
    It ends below :data:`CHECKED_LEAST` or after :data:`CHECKED_STEPS` steps. Every shape it
    returns was checked over the bands, so it never ends worse than it began.
    """
    windows = list(_windows(problem, point))
    ang = np.arange(directions) * (2.0 * np.pi / directions)
    # A step in gamma moves the profile's zeros by its ratio to gamma: the reach in gamma
    # keeps its ratio above CHECKED_REACH_GAMMA.
    reach = np.asarray(CHECKED_REACH) * (1.0, max(1.0, float(point[1]) / CHECKED_REACH_GAMMA))
    dirs = np.column_stack((np.cos(ang), np.sin(ang))) * reach
    lo, hi = np.array([problem.beta_min, 1.0]), np.array([1.0, GAMMA_LIMIT])
    best = (float(worst), np.asarray(point, dtype=float), float(where))
    radius = 1.0
    for _ in range(CHECKED_STEPS):
        pts = np.clip(best[1] + radius * dirs, lo, hi)
        problem.evaluated += len(pts)
        value = problem.on_windows(pts, windows, _screen(windows, best[2]),
                                   np.full(len(pts), best[0]))
        moved = False
        for j in np.argsort(value, kind='stable')[:CHECKED_CANDIDATES]:
            if not value[j] < best[0] * (1.0 - SETTLED_RTOL):
                break
            w, f = problem.worst(pts[j, :1], pts[j, 1:])
            w, f = float(w[0]), float(f[0])
            if w < best[0]:
                best, moved = (w, pts[j], f), True
                break
            windows.append(_window_at(problem, _mode_at(problem, f), f))
        radius = min(2.0 * radius, 1.0) if moved else radius / 2.0
        if radius < CHECKED_LEAST:
            break
    return best[1], best[0], best[2]


def _windows(problem, point):
    """Return fine frequency windows around the highest maxima of a shape's settling."""
    windows = []
    for mode, sweep in _sweeps(problem):
        windows.append((mode, sweep))
        if sweep.size < 2:
            continue
        peaks, step = ringing.peak_frequencies(problem.distance, problem.vmax, problem.amax,
                                               point[0], point[1], mode, problem.tol)
        lo, hi = mode.limits
        for fp in peaks:
            windows.append((mode, np.clip(fp + step * np.linspace(-3.0, 3.0, WINDOW),
                                          lo, hi)))
    return windows


def _mode_at(problem, frequency):
    """Return the mode whose model frequency is nearest (relative) to ``frequency``."""
    return min(problem.modes, key=lambda m: abs(m.frequency_hz - frequency) / m.frequency_hz)


def _window_at(problem, mode, frequency):
    """Return a fine window of the band of ``mode`` around ``frequency``."""
    f0, df, m = mode.grid(1025)
    lo, hi = mode.limits
    return mode, np.clip(frequency + df * np.linspace(-3.0, 3.0, WINDOW), lo, hi)


def _confirm(problem, centre, estimate, best, windows):
    """
    Check a local search's winner on the continuous band.

    Returns the best (worst case, point, frequency) so far and whether the band agreed with
    the windowed estimate; if not, a window at the band's worst frequency is added for the
    next round.
    """
    w, f = problem.worst(centre[0], centre[1])
    w, f = float(w[0]), float(f[0])
    if w < best[0]:
        best = (w, centre, f)
    if w <= estimate * (1.0 + 1e-9):
        return best, True
    windows.append(_window_at(problem, _mode_at(problem, f), f))
    return best, False


def _polish(problem, start, h, worst, where):
    """
    Return a pattern search's best shape near ``start``, its exact worst case and frequency.

    The pattern search (:func:`ascurve_ros.core.kernels.pattern_search`: the directions
    :data:`POLISH_OFFSETS`, :data:`POLISH_STEPS` steps, batches of :data:`POLISH_BATCH` and
    :data:`POLISH_BATCH_AFTER_MOVE`) runs on fine windows around the maxima of the start's
    settling instant (cheap, exact instants); its result is checked over the continuous
    bands. Where that finds a worse frequency than the windows saw, a window goes there and
    the search runs again from the best shape so far (the exchange of a minimax search), at
    most :data:`POLISH_ROUNDS` times, each round's first step :data:`POLISH_SHRINK` times
    shorter than the last's.
    """
    windows = _windows(problem, start)
    best = (worst, np.asarray(start, dtype=float), where)

    def arguments(n):
        step = h / POLISH_SHRINK ** n
        return (float(step[0]), float(step[1]), POLISH_OFFSETS, POLISH_STEPS, POLISH_BATCH,
                POLISH_BATCH_AFTER_MOVE)
    best = _exchange(problem, 'pattern_search', best, windows, POLISH_ROUNDS, arguments)
    return best[1], best[0], best[2], windows


def _exchange(problem, name, best, windows, rounds, arguments):
    """
    Return the best ``(worst, shape, frequency)`` of rounds of a compiled local search.

    Each round runs ``name`` (:meth:`_Problem.search`, with ``arguments(round)``) from the
    best shape so far on the windows and checks its result over the continuous bands
    (:func:`_confirm`); the rounds end when the search stays put, when the bands agree with
    the windows, or after ``rounds`` (a worse frequency the bands found is in the windows).
    """
    for n in range(rounds):
        estimate = _start_value(problem, best[1], windows)
        centre, estimate = problem.search(name, best[1], estimate, windows, best[2],
                                          *arguments(n))
        if np.allclose(centre, best[1]):
            break
        best, confirmed = _confirm(problem, centre, estimate, best, windows)
        if confirmed:
            break
    return best


def _start_value(problem, point, windows):
    """Return the worst case of one shape on the windows (exact, all of them)."""
    problem.evaluated += 1
    return float(problem.on_windows(np.asarray(point, dtype=float)[None], windows)[0])


def _screen(windows, where):
    """
    Return the index of the window that screens a local search's shapes, or None.

    The window holding the frequency ``where`` (the worst of the shape the search is at; the
    first fine window when none holds it) is evaluated first: the worst over a subset of the
    windows is a lower bound of the worst over all of them, so a shape whose screen value is
    not below the centre's is not evaluated further, and the search makes the same moves as
    with the full values.
    """
    if len(windows) < 2:
        return None
    k = [i for i in range(1, len(windows)) if windows[i][1][0] <= where <= windows[i][1][-1]]
    return k[-1] if k else 1


def _settled(problem, pts, windows):
    """
    Return the durations of shapes and whether they end settled on every window.

    The first window (the sweep over the first band) screens them; only the shapes settled
    there are evaluated on the other windows.
    """
    dur = problem.duration(pts[:, 0], pts[:, 1])
    problem.evaluated += len(pts)
    # Shapes known not to end settled need no exact value (the limit).
    cap = dur * (1.0 + SETTLED_RTOL)
    return dur, problem.on_windows(pts, windows, 0, cap) <= cap


def _sweeps(problem):
    """Return the coarse sweep of each mode's band, as windows."""
    out = []
    for mode in problem.modes:
        f0, df, m = mode.grid(N_WINDOWS)
        out.append((mode, f0 + df * np.arange(m)))
    return out


def _valley_walk(problem, start, worst, where, windows, reach):
    """
    Return a better shape down a narrow valley from ``start``, its worst case and frequency.

    The pattern search moves a bounded number of steps of shrinking length; where the best
    shapes lie along a narrow oblique valley it stops part of the way down. Here each step
    tries :data:`VALLEY_DIRECTIONS` directions all around at :data:`WALK_LENGTHS` lengths
    (per axis in units of ``reach``) on the windows; the best shape, if better, becomes the
    start and the next step is twice the length that found it, else all lengths shrink. The
    result is checked over the continuous bands and a worse frequency exchanged into the
    windows, at most :data:`EDGE_ROUNDS` times.
    """
    ang = np.arange(VALLEY_DIRECTIONS) * (2.0 * np.pi / VALLEY_DIRECTIONS)
    dirs = np.column_stack((np.cos(ang), np.sin(ang))) * np.asarray(reach, dtype=float)
    lengths = WALK_SHRINK ** -np.arange(WALK_LENGTHS)
    args = (dirs, lengths, WALK_SHRINK, EDGE_LEAST, EDGE_STEPS, VALLEY_BATCH,
            VALLEY_BATCH_AFTER_MOVE)
    best = _exchange(problem, 'walk_search', (worst, np.asarray(start, dtype=float), where),
                     list(windows), EDGE_ROUNDS, lambda n: args)
    return best[1], best[0], best[2]


def _margin_windows(problem, point, count=4, n=1025):
    """
    Return fine windows around the frequencies where a settled shape is closest to ringing on.

    For a move that ends settled, the last extremum of the ringing at or above the band lies
    before the end, by ``-(h - frac pi / wd)`` (:func:`ascurve_ros.core.ringing.settle_after`);
    where that margin is least, a small change of the shape lets the ringing out first.
    """
    out = []
    for mode in problem.modes:
        f0, df, m = mode.grid(n)
        if m < 2:
            continue
        f, _, h, frac, _, _ = ringing.sweep_pieces(problem.distance, problem.vmax, problem.amax,
                                                   point[0], point[1], mode, problem.tol, n)
        zeta = mode.damping_ratio
        wd = 2.0 * np.pi * math.sqrt(1.0 - zeta * zeta) * f
        with np.errstate(invalid='ignore'):
            z = np.nan_to_num(h - frac * np.pi / wd, nan=-np.inf)
        lo, hi = mode.limits
        # Its local maxima over the band (ends included), the least margins first.
        zp = np.concatenate(([-np.inf], z, [-np.inf]))
        peak = np.flatnonzero((zp[1:-1] >= zp[:-2]) & (zp[1:-1] >= zp[2:]) & np.isfinite(z))
        for i in peak[np.argsort(-z[peak], kind='stable')][:count]:
            out.append((mode, np.clip(f[i] + df * np.linspace(-3.0, 3.0, WINDOW), lo, hi)))
    return out


def _edge_starts(problem, duration, windows):
    """
    Return the settled shapes of least duration on the box's lower edges, below ``duration``.

    ``beta = beta_min`` (the jerk limit, up to ``gamma = GAMMA_MAX``) and ``gamma = 1`` are
    each scanned at :data:`EDGE_SCAN` points up to where the move alone lasts ``duration`` (the
    duration grows along both); a narrow settled valley that ends on the edge is found there.
    """
    out = []
    for axis in (0, 1):
        if axis == 0:
            ends = np.linspace(1.0, GAMMA_MAX, EDGE_SCAN)
            d = problem.duration(problem.beta_min, ends)
        else:
            ends = np.linspace(problem.beta_min, 1.0, EDGE_SCAN)
            d = problem.duration(ends, 1.0)
        n = int(np.searchsorted(d, duration))  # durations increase along the edge
        if n < 2:
            continue
        x = np.linspace(ends[0], ends[n - 1] if n < ends.size else ends[-1], EDGE_SCAN)
        pts = (np.column_stack((np.full(x.size, problem.beta_min), x)) if axis == 0
               else np.column_stack((x, np.ones(x.size))))
        dur, ok = _settled(problem, pts, windows)
        ok &= dur < duration
        if ok.any():
            out.append(pts[np.flatnonzero(ok)[np.argmin(dur[ok])]])
    return out


def _edge_walk(problem, starts, windows, reach):
    """
    Return the settled shape of least duration reached by a fan of steps, and that duration.

    A compass search stalls on the edge of the settled region: every step that shortens the
    move leaves it unless it runs along the edge, within a cone that narrows towards the
    optimum. Each step here tries :data:`EDGE_DIRECTIONS` directions spread over the half plane
    in which the move gets shorter (around minus the gradient of the duration, per axis in
    units of ``reach``) at :data:`WALK_LENGTHS` lengths; the shortest move still settled on
    the windows becomes the start and the next step is twice the length that found it, else
    all lengths shrink. The walks from all ``starts`` run side by side, one evaluation per
    batch of steps (:data:`VALLEY_BATCH` after a step that found nothing,
    :data:`VALLEY_BATCH_AFTER_MOVE` after a move).
    """
    lo, hi = np.array([problem.beta_min, 1.0]), np.array([1.0, GAMMA_LIMIT])
    point, reach = np.array(starts, dtype=float).reshape(-1, 2), np.asarray(reach, dtype=float)
    duration = problem.duration(point[:, 0], point[:, 1])
    fan = np.linspace(-0.5 * np.pi, 0.5 * np.pi, EDGE_DIRECTIONS + 2)[1:-1]
    r = np.ones(len(point))
    eps = 1e-6 * reach
    left = np.full(len(point), EDGE_STEPS)
    depth = np.full(len(point), VALLEY_BATCH)
    per = WALK_LENGTHS * fan.size
    fail = WALK_SHRINK ** -WALK_LENGTHS
    while True:
        live = np.flatnonzero((r >= EDGE_LEAST) & (left > 0))
        if live.size == 0:
            break
        # Each walk's next steps as one batch: after a step that finds nothing all lengths
        # shrink around the same point, so those steps are evaluated with it (the same shapes
        # and values as one by one; those after a success are not used).
        radii = []
        for k in live:
            rk = [r[k]]
            while len(rk) < min(depth[k], left[k]) and rk[-1] * fail >= EDGE_LEAST:
                rk.append(rk[-1] * fail)
            radii.append(np.asarray(rk))
        count = np.array([x.size for x in radii])
        walk = np.repeat(np.arange(live.size), count)  # one row per (walk, radius)
        p0 = point[live]
        gb = problem.duration(p0[:, 0] + eps[0], p0[:, 1]) - duration[live]
        gg = problem.duration(p0[:, 0], p0[:, 1] + eps[1]) - duration[live]
        base = np.arctan2(-gg, -gb)[:, None] + fan[None, :]
        unit = np.stack((np.cos(base), np.sin(base)), axis=-1) * reach  # (live, fan, 2)
        lengths = np.concatenate(radii)[:, None] * WALK_SHRINK ** -np.arange(WALK_LENGTHS)
        pts = (p0[walk][:, None, None, :]
               + lengths[:, :, None, None] * unit[walk][:, None, :, :])
        pts = np.clip(pts, lo, hi).reshape(-1, 2)
        owner = np.repeat(np.arange(walk.size), per)  # the (walk, radius) row of each point
        cand = np.flatnonzero(problem.duration(pts[:, 0], pts[:, 1])
                              < duration[live][walk][owner] * (1.0 - SETTLED_RTOL))
        dur = np.full(len(pts), np.inf)
        if cand.size:
            d, ok = _settled(problem, pts[cand], windows)
            dur[cand] = np.where(ok, d, np.inf)
        row = 0
        for k in range(live.size):
            q = live[k]
            moved = False
            for i in range(count[k]):
                block = dur[(row + i) * per:(row + i + 1) * per]
                left[q] -= 1
                j = int(np.argmin(block))
                if np.isfinite(block[j]):
                    point[q], duration[q] = pts[(row + i) * per + j], block[j]
                    r[q] = radii[k][i] * 2.0 * WALK_SHRINK ** -(j // fan.size)
                    moved = True
                    break
            if moved:
                depth[q] = VALLEY_BATCH_AFTER_MOVE
            else:
                r[q] = radii[k][-1] * fail
                depth[q] = VALLEY_BATCH
            row += count[k]
    k = int(np.argmin(duration))
    return point[k], float(duration[k])


def _settled_edge(problem, point, worst, where, reach):
    """
    Return a shorter move than ``point`` that still ends settled over the bands, if one is found.

    When the best shape ends settled (its worst case is its duration), the problem is to
    shorten the move while the ringing stays inside the band at the end: the optimum lies on
    the edge of the settled region, often where it meets the jerk limit or ``gamma = 1``.
    From the shape and the best settled shapes on those edges (:func:`_edge_starts`), rays
    slide along the edge (:func:`_edge_walk`, settled judged on a sweep of each band and on
    windows where the shape is closest to ringing on, :func:`_margin_windows`); the result is
    checked over the continuous bands, and a frequency where it does not end settled is
    exchanged into the windows for another round (at most :data:`EDGE_ROUNDS`).
    """
    best = (worst, np.asarray(point, dtype=float), where)
    windows = _sweeps(problem) + _margin_windows(problem, best[1])
    starts = [best[1]] + _edge_starts(problem, best[0], windows)
    for _ in range(EDGE_ROUNDS):
        centre, estimate = _edge_walk(problem, starts, windows, reach)
        if estimate >= best[0] * (1.0 - SETTLED_RTOL):
            break
        w, f = problem.worst(centre[0], centre[1])
        w, f = float(w[0]), float(f[0])
        if w < best[0]:
            best = (w, centre, f)
        if w <= estimate * (1.0 + SETTLED_RTOL):
            break
        windows.append(_window_at(problem, _mode_at(problem, f), f))
        starts = [best[1]]
    return best[1], best[0], best[2]


def _least_worst(problem, points, bound, batches=1):
    """
    Return ``(index, worst, frequency)`` of the point with the least continuous worst case.

    Points are checked over the continuous bands in the order of their lower bound, a batch of
    ``N_CHECK`` at a time, until no unchecked point's bound is below the best worst case (or
    ``batches`` batches); ties go to the shorter move.
    """
    order = np.argsort(bound, kind='stable')
    best = (math.inf, math.inf, 0, math.nan)
    for start in range(0, N_CHECK * batches, N_CHECK):
        idx = order[start:start + N_CHECK]
        idx = idx[bound[idx] <= best[0]]
        if idx.size == 0:
            break
        w, f = problem.worst(points[idx, 0], points[idx, 1])
        dur = problem.duration(points[idx, 0], points[idx, 1])
        for k in range(idx.size):
            if (w[k], dur[k]) < best[:2]:
                best = (float(w[k]), float(dur[k]), int(idx[k]), float(f[k]))
    return best[2], best[0], best[3]


def _scan(problem, point, worst, where, edges=False):
    """
    Return a better shape than ``point`` from a scan of a fine grid, its worst case, frequency.

    Every point of a grid of steps :data:`SCAN_STEP` over the box (``gamma <= GAMMA_MAX``) in
    which a shape can beat
    ``worst`` (:func:`_box`) is screened by a compiled sweep of the grid
    (:func:`ascurve_ros.core.kernels.grid_screen`): out when its move alone lasts ``worst`` or
    longer, or when the last extremum of its ringing at or above the tolerance comes later
    at one of ``where``, the centres of the windows of ``point`` (:func:`_windows`) and the
    coarse sweep of each band. Those that get through are evaluated on those windows, each
    stopped once a lower bound of its worst case reaches ``worst``. A point below ``worst``
    on the windows is ranked by the larger of that and its worst over :data:`N_SEARCH`
    frequencies of each band; the best :data:`SCAN_CHECK` get the continuous-band check
    (:func:`_least_worst`) and the best of them, if below ``worst``, a pattern search
    (:func:`_polish`). Every screen is an exact lower bound, so every grid point that beats
    ``worst`` over the bands is among those that get through; what the scan can miss is an
    optimum narrower than its grid. A few ms per tuning here (docs/BENCHMARKS.md, section 5).

    With ``edges`` (the fast search) only the grid's lines on the edges of the box are
    scanned (:func:`_edge_lines`): ``gamma = 1`` (a symmetric move) with the rows just above
    it, ``beta = beta_min`` (the jerk limit) and, when the box reaches them, ``beta = 1`` (no
    constant-acceleration phase) and ``gamma = GAMMA_MAX`` (where a pocket just beyond the box
    is reached from). The best shape often lies on one of them (in the brute-force
    references of docs/BENCHMARKS.md, 93 of the 163 of seeds 13, 29 and 31 when they stopped
    at ``GAMMA_MAX``; 34 with the search beyond it), where a search that starts inside can
    stall short of it or in another basin; the lines are at most about a thousand points
    instead of the grid's tens of thousands.

    Beyond ``GAMMA_MAX`` both scans screen lines of constant beta only, at a step of
    ``SCAN_BEYOND - 1`` of each octave's start (:func:`_beyond_edges`): ``beta = 1`` when the
    box reaches both ends (96 of the 154 references beyond the box lie on it, 75 of them at
    GAMMA_LIMIT, and the search beyond the box, refining a coarse grid from inside, stalled
    short of it on several) and, under a jerk limit, ``beta = beta_min`` when the box reaches
    ``GAMMA_MAX`` (6 of those 154).
    """
    b_lo = problem.beta_min
    b_hi, g_hi = _box(problem, worst)
    # One beta when the jerk limit leaves no other (beta_min = 1): no line twice.
    nb = 1 if b_hi <= b_lo else max(2, int(math.ceil((b_hi - b_lo) / SCAN_STEP[0])) + 1)
    ng = max(2, int(math.ceil((g_hi - 1.0) / SCAN_STEP[1])) + 1)
    betas, gammas = np.linspace(b_lo, b_hi, nb), np.linspace(1.0, g_hi, ng)
    windows = _windows(problem, point)
    singles = list(dict.fromkeys([float(where)] + [float(f[len(f) // 2]) for _, f in windows]))
    staged = [(_mode_at(problem, f), np.array([f])) for f in singles] + windows
    screen = staged[:len(singles)] + [(m, np.array([f])) for m, fs in _sweeps(problem)
                                      for f in fs]
    lines = _edge_lines(betas, gammas, b_hi, g_hi) if edges else [(betas, gammas)]
    if g_hi >= GAMMA_MAX:
        lines += _beyond_edges(problem, worst, b_hi)
    pts = []
    for bs, gs in lines:
        keep = _grid_screen(problem, bs, gs, screen, worst)
        problem.evaluated += int(keep.size)
        bb, gg = np.meshgrid(bs, gs)
        pts.append(np.column_stack((bb.ravel()[keep], gg.ravel()[keep])))
    pts = np.concatenate(pts)
    if not len(pts):
        return point, worst, where
    value = problem.on_windows(pts, staged, tuple(range(len(singles))), worst)
    below = np.nonzero(value < worst * (1.0 - SETTLED_RTOL))[0]
    if not len(below):
        return point, worst, where
    # The windows are around the maxima of ``point``, not of these shapes: ranked by the
    # larger of that bound and one over the whole bands (both exact lower bounds).
    pts = pts[below]
    value = np.maximum(value[below], problem.bound(pts[:, 0], pts[:, 1]))
    i, w, f = _least_worst(problem, pts, value, -(-SCAN_CHECK // N_CHECK))
    if not w < worst:
        return point, worst, where
    start = pts[i]
    found, w, f, _ = _polish(problem, start, np.array(SCAN_STEP) / 2.0, w, f)
    return (found, w, f) if w < worst else (point, worst, where)


def _edge_lines(betas, gammas, b_hi, g_hi):
    """
    Return the lines of the grid ``betas`` x ``gammas`` on the box's edges, as (betas, gammas).

    ``gamma = 1`` and the grid's rows next to it (:data:`SCAN_SYMMETRIC_ROWS` in all: pockets
    just off the symmetric move), ``beta = beta_min``, ``beta = 1`` when the box reaches it,
    last the top edge ``gamma = GAMMA_MAX`` when the box reaches it (a pocket just beyond the
    box is reached from there); each point once, so a line can be empty (a grid two betas
    wide under a tight jerk limit): those are left out.
    """
    k = SCAN_SYMMETRIC_ROWS
    right = b_hi >= 1.0 and betas.size > 1
    lines = [(betas, gammas[:k]), (betas[:1], gammas[k:])]
    if right:
        lines.append((betas[-1:], gammas[k:]))
    if g_hi >= GAMMA_MAX:
        lines.append((betas[1:-1] if right else betas[1:], gammas[-1:]))
    return [(bs, gs) for bs, gs in lines if bs.size and gs.size]


def _beyond_edges(problem, limit, b_hi):
    """
    Return the lines beyond the box that the scans screen, as (betas, gammas).

    ``beta = 1`` when the box reaches it, then, under a jerk limit that leaves beta another
    value, ``beta = beta_min``, each out to where the move alone outlasts ``limit``
    (:func:`_beyond_lines`).
    """
    betas = [1.0] if b_hi >= 1.0 else []
    if 0.0 < problem.beta_min < 1.0:
        betas.append(problem.beta_min)
    return [(np.full(1, b), gs) for b in betas for gs in _beyond_lines(problem, limit)]


def _beyond_lines(problem, limit):
    """
    Return even gamma grids beyond the box, up to where the move alone outlasts ``limit``.

    One grid per octave of gamma, each at the step :data:`SCAN_BEYOND` - 1 relative to the
    octave's start (:func:`_grid_screen` takes even grids; a relative step keeps the lines a
    few hundred points long out to GAMMA_LIMIT).
    """
    top = _beyond_top(problem, limit)
    out, lo = [], GAMMA_MAX
    while top is not None and lo < top:
        hi = min(2.0 * lo, top)
        n = max(2, int(math.ceil((hi - lo) / (lo * (SCAN_BEYOND - 1.0)))) + 1)
        out.append(np.linspace(lo, hi, n)[1:])
        lo = hi
    return out


def _grid_screen(problem, betas, gammas, screen, limit):
    """Return :func:`ascurve_ros.core.kernels.grid_screen` of an even grid (its mask)."""
    freqs = np.array([f[0] for _, f in screen], dtype=float)
    zetas = np.array([float(m.damping_ratio) for m, _ in screen])
    tols = np.array([m.tolerance(problem.tol) for m, _ in screen])
    step = [float(x[1] - x[0]) if x.size > 1 else 0.0 for x in (betas, gammas)]
    return ringing.kernels().grid_screen(
        problem.distance, problem.vmax, problem.amax, float(betas[0]), step[0], int(betas.size),
        float(gammas[0]), step[1], int(gammas.size), freqs, zetas, tols, float(limit))


def _problem(modes, vmax, amax, distance, jmax, tol):
    """Validate a tuning problem; return it and ``tau_m``."""
    tm = tau_m(vmax, amax)
    d = abs(check_range('distance', distance, -math.inf, math.inf))
    if d == 0.0:
        raise AscurveValueError('distance must be non-zero, got %r' % (distance,))
    tol = check_positive('tol', tol)
    beta_min = 0.0
    if jmax is not None:
        jmax = check_positive('jmax', jmax)
        beta_min = float(amax) / (jmax * tm)
        if beta_min > 1.0 + 1e-12:
            raise AscurveValueError(
                'jmax = %r is below the smallest jerk amax^2/vmax = %r that any beta in [0, 1] '
                'gives with these limits' % (jmax, float(amax) / tm))
        # That smallest jerk itself can come out a rounding above 1.
        beta_min = min(beta_min, 1.0)
    return _Problem(d, float(vmax), float(amax), modes, tol, beta_min), tm


def _crater_worst(problem, modes, vmax, amax):
    """Return the worst case of the paper's crater on the first mode and if it breaks jerk."""
    crater = tune_crater(modes[0].frequency_hz, vmax, amax)
    return (float(problem.worst(crater.beta, crater.gamma)[0][0]),
            bool(crater.beta < problem.beta_min - 1e-12))


def tune_robust(fn, vmax, amax, distance, *, band=0.1, damping_ratio=0.0, jmax=None, tol=0.1,
                modes=None, search='fast'):
    """
    Choose beta and gamma minimising the worst-case settling instant over frequency bands.

    Parameters
    ----------
    fn : float
        Model natural frequency [Hz], > 0 (the first mode when ``modes`` is given).
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    distance : float
        Length of the move [m], != 0 (the sign does not matter).
    band : float
        Relative half-width of the uncertainty band of ``fn``, in [0, 1).
    damping_ratio : float
        Model damping ratio in [0, 0.99] (:data:`ascurve_ros.core.validation.DAMPING_MAX`).
    jmax : float or None
        Jerk limit [m/s^3], > 0, or None for none.
    tol : float
        Settling tolerance on the tip acceleration [m/s^2], > 0.
    modes : sequence of Mode or None
        Several modes (frequency, damping, band each) instead of ``fn, band,
        damping_ratio``; each mode rings on its own and the worst over all is minimised.
    search : str
        ``'fast'`` (the search the module describes; a p99 of 53 ms per tuning in the last
        run here, on a slow machine: docs/BENCHMARKS.md, section 5) or ``'thorough'``, which
        goes on from the fast search's result: it scans the fine grid over the whole box
        ``gamma <= 4`` and the lines ``beta = 1`` and ``beta_min`` beyond it (:func:`_scan`),
        then walks down thin valleys in more directions (:func:`_checked_walk`): nearer the
        optimum on plants where it is a narrow pocket or valley, never worse, at about 1.6
        times the time (docs/BENCHMARKS.md, section 5).

    Returns
    -------
    RobustTuning
        The chosen shape with its worst case and the crater's on the same bands.

    Raises
    ------
    AscurveValueError
        For invalid input, or a jerk limit that no beta in (0, 1] satisfies.

    Examples
    --------
    >>> r = tune_robust(15.87, 0.14, 1.4, 0.27, band=0.1, damping_ratio=0.015, jmax=28.0)
    >>> r.worst_settled_at_s < 2.1 < r.crater_worst_settled_at_s
    True

    """
    if modes is None:
        modes = [(check_positive('fn', fn), damping_ratio, band)]
    modes = check_modes(modes)
    problem, _ = _problem(modes, vmax, amax, distance, jmax, tol)
    return _tune_robust_cached(modes, problem.vmax, problem.amax, problem.distance,
                               problem.beta_min, problem.tol, check_search(search))


def check_search(search):
    """Return ``search`` if it names a search of :data:`SEARCHES`; else raise."""
    if search not in SEARCHES:
        raise AscurveValueError('search must be one of %s, got %r'
                                % (', '.join(SEARCHES), search))
    return search


@functools.lru_cache(maxsize=CACHE_SIZE)
def _tune_robust_cached(modes, vmax, amax, distance, beta_min, tol, search='fast'):
    """Tune a validated problem (cached: a plant's repeated moves are tuned once)."""
    problem = _Problem(distance, vmax, amax, modes, tol, beta_min)
    fn, tm = modes[0].frequency_hz, vmax / amax
    crater = tune_crater(fn, vmax, amax)
    crater_ok = crater.beta >= beta_min - 1e-12
    # The crater (for its figure, and as a seed when the jerk limit allows it) and the
    # S-curve of the least beta: the better one bounds the box the search looks in.
    seeds = [(crater.beta, crater.gamma), (beta_min, 1.0)]
    seed_w, seed_f = problem.worst([b for b, _ in seeds], [g for _, g in seeds])
    crater_worst = (float(seed_w[0]), float(seed_f[0]))
    if not crater_ok:
        seeds, seed_w = seeds[1:], seed_w[1:]
    (beta, gamma), worst, worst_f = _search(problem, seeds, tm, float(np.min(seed_w)), search)
    fallback = None
    if crater_ok and worst >= crater_worst[0]:
        fallback = ("no (beta, gamma) found with a worst case below the crater's %.4f s"
                    % crater_worst[0])
        beta, gamma = crater.beta, crater.gamma
        worst, worst_f = crater_worst
    x = fn * tm
    cond = free_vibration_conditions(beta, gamma, x, tol=1e-6)
    return RobustTuning(beta=float(beta), gamma=float(gamma), mode='robust', k=cond['k'],
                        m=cond['m'], fn_tau=x, a_star=float(a_star(beta, gamma, x)),
                        worst_settled_at_s=worst, worst_frequency_hz=worst_f,
                        crater_worst_settled_at_s=crater_worst[0],
                        crater_exceeds_jerk=not crater_ok,
                        move_duration_s=float(problem.duration(beta, gamma)),
                        band=modes[0].band, fallback=fallback,
                        candidates=problem.evaluated, search=search)


def prepare():
    """
    Load the compiled kernels of the tuners, compiling them on their first use on this machine.

    The kernels (:mod:`ascurve_ros.core.kernels`) are compiled the first time they run and
    kept in numba's on-disk cache; a later process only loads them (about a second with numba
    itself). A node calls this at start so that its first robust tuning does not wait for
    them: it tunes a small problem and runs the kernel that problem does not need, without
    keeping the result.

    Returns
    -------
    float
        Seconds it took.

    """
    t0 = time.perf_counter()
    mode = Mode(10.0, 0.01, 0.1)
    _tune_robust_cached.__wrapped__((mode,), 0.1, 1.0, 0.05, 0.0, 0.05)
    # The valley walk, which that problem does not need.
    problem, _ = _problem((mode,), 0.1, 1.0, 0.05, None, 0.05)
    start, windows = np.array([0.5, 1.2]), _sweeps(problem)
    problem.search('walk_search', start, _start_value(problem, start, windows), windows,
                   mode.frequency_hz, np.eye(2), np.ones(1), WALK_SHRINK, EDGE_LEAST, 1, 1, 1)
    ringing.window_worst(0.05, 0.1, 1.0, 0.5, 1.2, [(mode, np.linspace(9.0, 11.0, 5))], 0.05)
    # And the thorough search's screen of a grid.
    _grid_screen(problem, np.linspace(0.4, 0.6, 3), np.linspace(1.0, 1.2, 3),
                 [(mode, np.array([10.0]))], 1.0)
    ringing.move_timing(0.05, 0.1, 1.0, 0.5, 1.2)
    return time.perf_counter() - t0


def clear_cache():
    """Forget the cached tunings (:data:`CACHE_SIZE` problems are kept)."""
    _tune_robust_cached.cache_clear()


def _dual_placements(modes, tm, beta_min):
    """Yield ``(beta, gamma, c2_mode, c1_mode, k, m)`` of every feasible dual placement."""
    for a, b in ((0, 1), (1, 0)):
        f2, f1 = modes[a].frequency_hz, modes[b].frequency_hz
        x2 = f2 * tm
        for m in range(max(1, math.ceil(x2 * (1.0 - 1e-12))), int(x2 * GAMMA_MAX) + 1):
            gamma = m / x2
            for k in range(1, int(gamma * f1 * tm) + 1):
                beta = k * f2 / (m * f1)
                if beta_min - 1e-12 <= beta <= 1.0:
                    yield max(beta, beta_min), gamma, a, b, k, m


def _no_dual_reason(modes, tm, beta_min):
    """Explain why no dual placement exists: the least beta any (k, m) would need."""
    need = []
    for a, b in ((0, 1), (1, 0)):
        x = modes[a].frequency_hz * tm
        m_hi = int(x * GAMMA_MAX)
        if m_hi >= max(1, math.ceil(x * (1.0 - 1e-12))):
            need.append((modes[a].frequency_hz / (m_hi * modes[b].frequency_hz), m_hi, a, b))
    if not need:
        return ('dual placement needs gamma in [1, %g], but no integer m fits with fn tau_m = '
                '%.6g and %.6g' % (GAMMA_MAX, modes[0].frequency_hz * tm,
                                   modes[1].frequency_hz * tm))
    beta, m, a, b = min(need)
    if beta > 1.0:
        return ('dual placement needs beta = %.6g > 1 (k = 1, m = %d, C2 on %g Hz, C1 on %g Hz; '
                'gamma <= %g)' % (beta, m, modes[a].frequency_hz, modes[b].frequency_hz,
                                  GAMMA_MAX))
    return ('dual placement needs beta >= %.6g (the jerk limit), but every k, m gives beta '
            'outside [%.6g, 1]' % (beta_min, beta_min))


def tune_dual(modes, vmax, amax, distance, *, jmax=None, tol=0.1):
    """
    Cancel two modes at once: C2 on one mode's model frequency, C1 on the other's.

    The paper's free-vibration conditions applied to two poles: ``gamma = m / (f_a tau_m)``
    puts the m-th C2 zero on mode ``a`` and ``beta = k f_a / (m f_b)`` the k-th C1 zero on mode
    ``b``, for integers ``k, m >= 1`` with ``1 <= gamma <= GAMMA_MAX`` and ``beta_min <= beta <=
    1`` (``beta_min`` from the jerk limit). Both assignments of the conditions to the modes and
    every such ``(k, m)`` are tried; the one with the least worst settling instant over the
    modes' bands wins (each mode's ringing against ``tol``), ties going to the shorter move.

    Parameters
    ----------
    modes : sequence of Mode or of (frequency_hz, damping_ratio, band)
        Exactly two modes with different frequencies.
    vmax, amax : float
        Actuator limits [m/s, m/s^2], > 0.
    distance : float
        Length of the move [m], != 0.
    jmax : float or None
        Jerk limit [m/s^3], or None.
    tol : float
        Settling tolerance on the tip acceleration [m/s^2], > 0.

    Returns
    -------
    RobustTuning
        ``mode = 'dual'``; ``k``, ``m`` are the integers of the chosen placement, ``fn_tau``
        and ``a_star`` refer to the mode that takes C2.

    Raises
    ------
    AscurveValueError
        For a mode list that is not two distinct modes, or when no placement keeps beta in
        [beta_min, 1] and gamma in [1, GAMMA_MAX] (the message names the beta needed).

    Examples
    --------
    >>> r = tune_dual([(15.87, 0.015, 0.0), (12.5, 0.01, 0.0)], 0.14, 1.4, 0.27, jmax=28.0)
    >>> r.mode, r.k, r.m
    ('dual', 2, 2)
    >>> round(r.gamma * 12.5 * 0.1, 9), round(r.beta * r.gamma * 15.87 * 0.1, 9)  # C2, C1
    (2.0, 2.0)

    """
    modes = check_modes(modes)
    if len(modes) != 2:
        raise AscurveValueError('dual tuning needs exactly two modes, got %d' % len(modes))
    if modes[0].frequency_hz == modes[1].frequency_hz:
        raise AscurveValueError('dual tuning needs two different mode frequencies, got %r Hz '
                                'twice' % modes[0].frequency_hz)
    problem, tm = _problem(modes, vmax, amax, distance, jmax, tol)
    found = list(_dual_placements(modes, tm, problem.beta_min))
    if not found:
        raise AscurveValueError(_no_dual_reason(modes, tm, problem.beta_min))
    arr = np.array([(b, g) for b, g, *_ in found])
    (i, worst, where) = _least_worst(problem, arr, problem.bound(arr[:, 0], arr[:, 1]))
    beta, gamma, a, _, k, m = found[i]
    x = modes[a].frequency_hz * tm
    crater_worst, crater_exceeds_jerk = _crater_worst(problem, modes, vmax, amax)
    return RobustTuning(beta=float(beta), gamma=float(gamma), mode='dual', k=k, m=m, fn_tau=x,
                        a_star=float(a_star(beta, gamma, x)),
                        worst_settled_at_s=worst, worst_frequency_hz=where,
                        crater_worst_settled_at_s=crater_worst,
                        crater_exceeds_jerk=crater_exceeds_jerk,
                        move_duration_s=float(problem.duration(beta, gamma)),
                        band=modes[0].band, fallback=None, candidates=len(found))


def _robust_mode(fn, vmax, amax, beta=None, gamma=None, context=None):
    """Adapt :func:`tune_robust` to the tuner signature of :func:`ascurve_ros.core.tuning.tune`."""
    if context is None:
        raise AscurveValueError('robust tuning needs the move (distance, band, damping, '
                                'jerk limit, tolerance): pass context=MoveContext(...)')
    return tune_robust(fn, vmax, amax, context.distance, band=context.band,
                       damping_ratio=context.damping_ratio, jmax=context.jmax, tol=context.tol,
                       modes=context.modes, search=context.search)


def _dual_mode(fn, vmax, amax, beta=None, gamma=None, context=None):
    """Adapt :func:`tune_dual` to the tuner signature (the modes come from the context)."""
    if context is None or context.modes is None or len(context.modes) != 2:
        raise AscurveValueError('dual tuning needs the move and two modes: pass '
                                'context=MoveContext(..., modes=[mode1, mode2])')
    return tune_dual(context.modes, vmax, amax, context.distance, jmax=context.jmax,
                     tol=context.tol)
