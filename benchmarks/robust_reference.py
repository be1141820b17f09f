"""
Exact brute-force reference for robust tuning, and the seeded random plants it is run on.

The reference minimises, over ``beta in [beta_min, 1]`` and ``1 <= gamma <= GAMMA_LIMIT``, the
worst settling instant over the continuous frequency band(s), by exhaustion: first a fine grid
over the box ``gamma <= GAMMA_MAX`` in which a better shape can lie (``gamma`` and ``beta`` are
bounded because the move's duration grows with both and the settling instant is never before
the end of the move), each grid point ranked by an exact lower bound (its worst over 129
sampled frequencies) and checked with :func:`ascurve_ros.core.ringing.band_worst` in that order
until no unchecked point can win, then the same on finer grids around the best forty, ten and
five and on the exact zeros of the ringing at nine band frequencies (Newton from a 30 x 90
grid; with no band the best shapes are islands around them, smaller than any grid), then a
pattern search in sixteen directions on that continuous worst case itself from the best ten
shapes at least two grid steps apart, down to steps of 1e-7, and last a walk in 64 directions
from the best along valleys narrower than the grids and oblique to both axes; then the same
stages beyond ``GAMMA_MAX`` (:func:`beyond`: a long gentle deceleration can settle sooner),
with gamma on a grid of ratio steps, up to ``GAMMA_LIMIT`` or, if less, where the move alone
outlasts the best. Every
settling instant is exact (the last exit of ``|x2''|`` from the band, in closed form, which the
tests check against :mod:`ascurve_ros.core.beam`). It takes seconds to minutes per plant.
Run::

    .venv/bin/python benchmarks/robust_reference.py [--plants 40] [--seed 13] [--json]
    .venv/bin/python benchmarks/robust_reference.py --beyond FILE   # the last stage only

The stored references of the benchmark are
``robust_reference.py --plants 60 --seed 13 --json > benchmarks/robust_reference_seed13.json``
and the same with ``--plants 40 --seed 29``, ``--plants 60 --seed 31``, ``--plants 60 --seed
37`` and ``--plants 60 --seed 41`` (:data:`STORED`), each then extended beyond gamma = 4 with
``--beyond`` (the last stage, :func:`beyond`; a fresh run gives the same).
It is not proven optimal: an optimum thinner than its grids that its walks do not reach would
show as a tuning below it (ratio below 1 in docs/BENCHMARKS.md).
"""

import argparse
import contextlib
from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys
import time

from ascurve_ros.core import ringing, robust
from ascurve_ros.core.ringing import Mode
from ascurve_ros.core.robust import tune_robust
import numpy as np

HERE = Path(__file__).resolve().parent

#: The search box: beta in [beta_min, 1], gamma in [1, GAMMA_MAX] (the tuner's main box),
#: then beyond it up to GAMMA_LIMIT (:func:`beyond`: the tuner's search beyond), on a grid of
#: gammas in steps of the ratio ``1 + STEP``.
GAMMA_MAX = 4.0
GAMMA_LIMIT = 64.0
#: Beyond GAMMA_MAX, the comb teeth (:func:`_teeth`) are tried up to this gamma.
TEETH_MAX = 16.0

#: Grid step of the exhaustive stage, and of the two local stages after it (relative).
STEP = 0.005
LOCAL = ((40, 3.0, 12), (10, 0.5, 8), (5, 0.1, 8))
#: Frequencies per mode of the lower bound used to order and prune the grid.
N_BOUND = 129
#: Starts of the pattern search on the exact worst case.
PATTERN_STARTS = 10
#: The last stage's walk (:func:`_walk`): directions, their length per axis in grid steps
#: (beta, gamma), and the least radius.
WALK_DIRECTIONS = 64
WALK_REACH = (0.5, 2.0)
WALK_LEAST = 1e-5
#: Exact zeros of the ringing: band frequencies, grid of Newton starts (beta, gamma).
ZERO_FREQUENCIES = 9
ZERO_GRID = (30, 90)
#: The stored references (``robust_reference_seed<seed>.json``): seed and random plants after
#: the paper's. Seed 13 is the development set of the tuner; 29 and 31 were held out, then
#: looked at while later parts of the tuner were chosen; 37 and 41 (:data:`NEW_SEEDS`) were
#: drawn after every choice of the search inside ``gamma <= GAMMA_MAX``, nothing of it chosen
#: on them. The search beyond (:func:`beyond`, and the tuner's) came after all five.
STORED = ((13, 60), (29, 40), (31, 60), (37, 60), (41, 60))
DEVELOPMENT_SEED = 13
NEW_SEEDS = (37, 41)


@dataclass(frozen=True)
class Plant:
    """A robust tuning problem: the move, the limits, the modes and the tolerance."""

    distance: float
    vmax: float
    amax: float
    modes: tuple
    tol: float
    jmax: float = None

    @property
    def beta_min(self):
        """Return the smallest beta the jerk limit allows (0 without one)."""
        if self.jmax is None:
            return 0.0
        return self.amax * self.amax / (self.jmax * self.vmax)

    def as_dict(self):
        """Return the plant as plain values (for JSON)."""
        return {'distance': self.distance, 'vmax': self.vmax, 'amax': self.amax,
                'modes': [[m.frequency_hz, m.damping_ratio, m.band] for m in self.modes],
                'tol': self.tol, 'jmax': self.jmax}

    @classmethod
    def from_dict(cls, values):
        """Return the plant of the plain values of :meth:`as_dict`."""
        return cls(values['distance'], values['vmax'], values['amax'],
                   tuple(Mode(*m) for m in values['modes']), values['tol'], values['jmax'])

    def tune(self, search='fast'):
        """Return the tuner's result on this plant (``tune_robust`` with ``search``)."""
        mode = self.modes[0]
        return tune_robust(mode.frequency_hz, self.vmax, self.amax, self.distance,
                           jmax=self.jmax, tol=self.tol, modes=self.modes, search=search)


PAPER_PLANT = Plant(0.27, 0.14, 1.4, (Mode(15.87, 0.015, 0.1),), 0.1, 28.0)
#: The three plants of the issue that set the targets of the robust tuning: the paper's, a
#: slower one (12.3 Hz, +-15 %) and a faster one (22 Hz, +-8 %, tolerance 0.2).
ISSUE_PLANTS = (PAPER_PLANT,
                Plant(0.5, 0.2, 1.0, (Mode(12.3, 0.02, 0.15),), 0.1, 12.5),
                Plant(0.12, 0.3, 3.0, (Mode(22.0, 0.01, 0.08),), 0.2, 100.0))


@contextlib.contextmanager
def boxed():
    """Keep the tuner inside ``gamma <= GAMMA_MAX`` (as it was before its search beyond)."""
    limit = robust.GAMMA_LIMIT
    robust.GAMMA_LIMIT = robust.GAMMA_MAX
    robust.clear_cache()
    try:
        yield
    finally:
        robust.GAMMA_LIMIT = limit
        robust.clear_cache()


def random_plant(rng):
    """Draw one plant from the wide ranges of the issue (one mode)."""
    fn = 10 ** rng.uniform(math.log10(3.0), math.log10(50.0))
    fn_tau = 10 ** rng.uniform(math.log10(0.3), math.log10(5.0))
    tau = fn_tau / fn
    amax = 10 ** rng.uniform(math.log10(0.5), math.log10(20.0))
    vmax = amax * tau
    distance = vmax * tau * 10 ** rng.uniform(-1.0, 1.5)  # short (< 1) and long moves
    zeta = 10 ** rng.uniform(math.log10(0.002), math.log10(0.05))
    band = 0.0 if rng.random() < 0.1 else rng.uniform(0.0, 0.25)
    tol = amax * 10 ** rng.uniform(-2.5, -0.7)
    jmax = None
    if rng.random() < 0.6:
        jmax = amax / (rng.uniform(0.05, 1.0) * tau)
    return Plant(float(distance), float(vmax), float(amax),
                 (Mode(float(fn), float(zeta), float(band)),), float(tol),
                 None if jmax is None else float(jmax))


def random_plants(count, seed):
    """Return ``count`` seeded random plants."""
    rng = np.random.default_rng(seed)
    return [random_plant(rng) for _ in range(count)]


def stored_path(seed):
    """Return the file of the stored reference of a seed (:data:`STORED`)."""
    return HERE / ('robust_reference_seed%d.json' % seed)


def stored_plants(count=None):
    """Return the random plants of the stored references (:data:`STORED`), the first ``count``."""
    plants = [p for seed, n in STORED for p in random_plants(n, seed)]
    return plants if count is None else plants[:count]


def _dense(plant, beta, gamma):
    """Return the continuous-band worst case of shapes (exact, dense sweep)."""
    return ringing.band_worst(plant.distance, plant.vmax, plant.amax, beta, gamma, plant.modes,
                              plant.tol)


def _bound(plant, beta, gamma):
    """Return an exact lower bound of the worst case of shapes."""
    return ringing.sampled_worst(plant.distance, plant.vmax, plant.amax, beta, gamma,
                                 plant.modes, plant.tol, N_BOUND)[0]


def _chunked(func, plant, beta, gamma, size=4096):
    """Evaluate ``func`` on many shapes in chunks (bounded memory)."""
    out = [func(plant, beta[i:i + size], gamma[i:i + size]) for i in range(0, beta.size, size)]
    if isinstance(out[0], tuple):
        return tuple(np.concatenate(parts) for parts in zip(*out))
    return np.concatenate(out)


def _duration(plant, beta, gamma):
    """Return the move's duration for shapes."""
    return ringing.move_timing(plant.distance, plant.vmax, plant.amax, beta, gamma)['duration']


def _largest(plant, func, limit, lo, hi):
    """Return the largest x in [lo, hi] with func(x) <= limit (func increasing), by bisection."""
    if func(hi) <= limit:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if func(mid) <= limit else (lo, mid)
    return hi


def _search(plant, beta, gamma, best):
    """Check shapes in the order of their lower bound; return the improved ``best``."""
    bound = _chunked(_bound, plant, beta, gamma)
    order = np.argsort(bound, kind='stable')
    checked = []
    i = 0
    while i < order.size and bound[order[i]] < best[0]:
        idx = order[i:i + 256]
        idx = idx[bound[idx] < best[0]]
        w, f = _dense(plant, beta[idx], gamma[idx])
        for j, wj, fj in zip(idx, w, f):
            checked.append((float(wj), float(beta[j]), float(gamma[j]), float(fj)))
        k = int(np.argmin(w))
        if w[k] < best[0]:
            best = (float(w[k]), float(beta[idx[k]]), float(gamma[idx[k]]), float(f[k]))
        i += 256
    return best, sorted(checked)


def _zeros(plant, b_max, g_max, g_min=1.0):
    """
    Return the shapes where the ringing vanishes exactly at a band frequency of the first mode.

    Newton's method on the real and imaginary part of the residual phasor at each of
    ``ZERO_FREQUENCIES`` frequencies, from every point of a ``ZERO_GRID`` grid over the box.
    """
    mode = plant.modes[0]
    lo, hi = mode.limits
    freqs = np.linspace(lo, hi, ZERO_FREQUENCIES) if hi > lo else np.array([lo])
    # In the main box the starts span [1, g_max] and zeros up to GAMMA_MAX are kept; beyond
    # it the starts are spaced by a ratio and only zeros inside [g_min, g_max] are kept.
    spaced = np.linspace if g_min == 1.0 else np.geomspace
    clip, keep = (((0.9, GAMMA_MAX + 0.1), (1.0, GAMMA_MAX)) if g_min == 1.0
                  else ((0.9 * g_min, 1.025 * g_max), (g_min, g_max)))
    bb, gg = np.meshgrid(np.linspace(plant.beta_min, b_max, ZERO_GRID[0]),
                         spaced(g_min, g_max, ZERO_GRID[1]))
    out_b, out_g = [], []
    for f in freqs:
        b, g = bb.ravel().copy(), gg.ravel().copy()

        def phasor(b, g):
            tm = ringing.move_timing(plant.distance, plant.vmax, plant.amax, b, g)
            return ringing.end_phasor(tm, g, np.array([f]), mode.damping_ratio)[0]

        for _ in range(30):
            w0 = phasor(b, g)
            wb, wg = (phasor(b + 1e-7, g) - w0) / 1e-7, (phasor(b, g + 1e-7) - w0) / 1e-7
            det = wb.real * wg.imag - wg.real * wb.imag
            with np.errstate(divide='ignore', invalid='ignore'):
                db = -(wg.imag * w0.real - wg.real * w0.imag) / det
                dg = -(wb.real * w0.imag - wb.imag * w0.real) / det
                scale = np.nan_to_num(np.minimum(1.0, 0.05 / np.maximum(np.abs(db),
                                                                        np.abs(dg))))
            b = np.clip(b + scale * np.nan_to_num(db), plant.beta_min - 0.1, 1.1)
            g = np.clip(g + scale * np.nan_to_num(dg), *clip)
        ok = ((np.abs(phasor(b, g)) < 1e-9 * plant.amax) & (b >= plant.beta_min) & (b <= 1.0)
              & (g >= keep[0]) & (g <= keep[1]))
        out_b.append(b[ok])
        out_g.append(g[ok])
    pts = np.unique(np.round(np.column_stack((np.concatenate(out_b), np.concatenate(out_g))),
                             10), axis=0)
    return pts[:, 0], pts[:, 1]


def brute_force(plant, step=STEP, walk=True):
    """
    Return the exact optimum of robust tuning for a plant (seconds to minutes).

    Parameters
    ----------
    plant : Plant
        The problem.
    step : float
        Grid step of the exhaustive stage.
    walk : bool
        End with the walk (:func:`_walk`) and the search beyond the box (:func:`beyond`);
        without them, the start that :func:`refine` takes.

    Returns
    -------
    dict
        ``worst_settled_at_s``, ``beta``, ``gamma``, ``worst_frequency_hz``, ``checked`` (shapes
        given the dense check), ``seconds``.

    """
    t_start = time.perf_counter()
    b_min = plant.beta_min
    # A first incumbent from a coarse grid over a generous box.
    bc, gc = np.meshgrid(np.linspace(b_min, 1.0, 21), np.linspace(1.0, GAMMA_MAX, 61))
    best, _ = _search(plant, bc.ravel(), gc.ravel(), (math.inf, None, None, None))
    # Nothing better can lie where the move alone lasts longer than the incumbent.
    g_max = _largest(plant, lambda g: _duration(plant, b_min, g)[()], best[0], 1.0, GAMMA_MAX)
    b_max = _largest(plant, lambda b: _duration(plant, b, 1.0)[()], best[0], b_min, 1.0)
    nb = max(2, int(math.ceil((b_max - b_min) / step)) + 1)
    ng = max(2, int(math.ceil((g_max - 1.0) / step)) + 1)
    bf, gf = np.meshgrid(np.linspace(b_min, b_max, nb), np.linspace(1.0, g_max, ng))
    best, checked = _search(plant, bf.ravel(), gf.ravel(), best)
    best, finer = _local(plant, best, checked, step, 1.0, GAMMA_MAX)
    everything = checked + finer
    n_checked = len(everything)
    # The exact zeros of the ringing at frequencies across the band: with no band (or a
    # narrow one) the best shapes are islands around them, smaller than any grid.
    zb, zg = _zeros(plant, b_max, g_max)
    if zb.size:
        best, checked = _search(plant, zb, zg, best)
        n_checked += len(checked)
        everything += checked
    # Then a pattern search on the continuous-band worst case itself from the best few, in
    # sixteen directions (the neighbours and the knight's moves: valleys run obliquely).
    best, patterned = _pattern(plant, best, everything, GAMMA_MAX)
    best, walked = _walk(plant, best) if walk else (best, 0)
    ref = {'worst_settled_at_s': best[0], 'beta': best[1], 'gamma': best[2],
           'worst_frequency_hz': best[3], 'checked': n_checked + patterned + walked,
           'box': [b_max, g_max], 'seconds': time.perf_counter() - t_start}
    return beyond(plant, ref) if walk else ref


def _local(plant, best, checked, step, g_lo, g_hi, relative=False):
    """
    Return ``(best, checked)`` after the finer grids of :data:`LOCAL` around the best shapes.

    Each stage grids around the best ``count`` shapes of the stage before (of ``checked``
    first), ``reach`` times that stage's step to each side in ``sub`` steps, gamma kept in
    ``[g_lo, g_hi]`` (and its offsets relative to each centre's with ``relative``); the first
    stage's step is ``step``. Returns the best and every shape the stages checked.
    """
    found = []
    for count, reach, sub in LOCAL:
        centres = [(c[1], c[2]) for c in checked[:count]] or [(best[1], best[2])]
        h = step * reach
        bs, gs = [], []
        for b0, g0 in centres:
            db = np.linspace(-h, h, 2 * sub + 1)
            g = g0 * (1.0 + db) if relative else g0 + db
            bb, gg = np.meshgrid(np.clip(b0 + db, plant.beta_min, 1.0), np.clip(g, g_lo, g_hi))
            bs.append(bb.ravel())
            gs.append(gg.ravel())
        best, checked = _search(plant, np.concatenate(bs), np.concatenate(gs), best)
        found += checked
        step = h / sub
    return best, found


def _pattern(plant, best, everything, g_hi, relative=False):
    """
    Return ``(best, checked)`` after pattern searches from the best shapes of ``everything``.

    From the best and the next best at least two grid steps apart (:data:`PATTERN_STARTS`
    starts), each in sixteen directions (the neighbours and the knight's moves: valleys run
    obliquely) on the continuous-band worst case, with ``gamma <= g_hi``, down to steps of
    1e-7 (in gamma relative to it with ``relative``).
    """
    b_lo = np.array([plant.beta_min, 1.0])
    b_hi = np.array([1.0, g_hi])
    offsets = np.array([(i, j) for i in (-2, -1, 0, 1, 2) for j in (-2, -1, 0, 1, 2)
                        if max(abs(i), abs(j)) == 1 or abs(i) + abs(j) == 3], dtype=float)
    starts = [(best[1], best[2])]
    for c in sorted(everything):
        if len(starts) == PATTERN_STARTS:
            break
        if all(max(abs(c[1] - b), abs(c[2] - g) / (g if relative else 1.0)) > 2.0 * STEP
               for b, g in starts):
            starts.append((c[1], c[2]))
    checked = 0
    for b0, g0 in starts:
        centre = np.array([b0, g0])
        value = float(_dense(plant, centre[:1], centre[1:])[0][0])
        scale = np.array([1.0, g0 if relative else 1.0])
        h = STEP / 2.0
        while h > 1e-7:
            pts = np.clip(centre + offsets * (h * scale), b_lo, b_hi)
            w, f = _dense(plant, pts[:, 0], pts[:, 1])
            j = int(np.argmin(w))
            if w[j] < value:
                centre, value = pts[j], float(w[j])
                if value < best[0]:
                    best = (value, float(centre[0]), float(centre[1]), float(f[j]))
            else:
                h /= 2.0
            checked += len(pts)
    return best, checked


def _teeth(plant, b_max, g_max):
    """Return the tuner's comb teeth with ``GAMMA_MAX < gamma <= g_max`` (``_comb_candidates``)."""
    problem = robust._Problem(plant.distance, plant.vmax, plant.amax, plant.modes, plant.tol,
                              plant.beta_min)
    pts, _ = robust._comb_candidates(problem, plant.vmax / plant.amax, b_max, g_max)
    return pts[pts[:, 1] > GAMMA_MAX]


def beyond(plant, ref):
    """
    Return a reference (:func:`brute_force`'s dict) improved by shapes with ``gamma > GAMMA_MAX``.

    Where the move at ``GAMMA_MAX`` alone ends before ``ref``'s worst case, a shape with a
    longer, gentler deceleration can settle sooner. The same stages as the main box, up to
    the gamma where the move alone outlasts the best (at most :data:`GAMMA_LIMIT`): a grid of
    steps :data:`STEP` in beta and the ratio ``1 + STEP`` in gamma pruned by the exact lower
    bound, finer grids around the best forty, ten and five (in gamma relative to it), the
    exact zeros of the ringing there and the comb teeth up to :data:`TEETH_MAX`, pattern
    searches and the walk. The last stage of
    :func:`brute_force`; applied to a stored row it gives what running it again would.
    """
    t_start = time.perf_counter()
    b_min = plant.beta_min
    best = (ref['worst_settled_at_s'], ref['beta'], ref['gamma'], ref['worst_frequency_hz'])
    if _duration(plant, b_min, GAMMA_MAX)[()] >= best[0]:
        return dict(ref, beyond=[GAMMA_MAX, 0])
    g_max = _largest(plant, lambda g: _duration(plant, b_min, g)[()], best[0], GAMMA_MAX,
                     GAMMA_LIMIT)
    b_max = _largest(plant, lambda b: _duration(plant, b, GAMMA_MAX)[()], best[0], b_min, 1.0)
    nb = max(2, int(math.ceil((b_max - b_min) / STEP)) + 1)
    ng = max(2, int(math.ceil(math.log(g_max / GAMMA_MAX) / math.log1p(STEP))) + 1)
    bf, gf = np.meshgrid(np.linspace(b_min, b_max, nb), np.geomspace(GAMMA_MAX, g_max, ng))
    best, checked = _search(plant, bf.ravel(), gf.ravel(), best)
    best, finer = _local(plant, best, checked, STEP, GAMMA_MAX, GAMMA_LIMIT, relative=True)
    everything = checked + finer
    n_checked = len(everything)
    zb, zg = _zeros(plant, b_max, g_max, GAMMA_MAX)
    teeth = _teeth(plant, b_max, min(g_max, TEETH_MAX))
    for b, g in ((zb, zg), (teeth[:, 0], teeth[:, 1])):
        if b.size:
            best, checked = _search(plant, b, g, best)
            n_checked += len(checked)
            everything += checked
    best, patterned = _pattern(plant, best, everything, GAMMA_LIMIT, relative=True)
    best, walked = _walk(plant, best, GAMMA_LIMIT)
    return dict(ref, worst_settled_at_s=best[0], beta=best[1], gamma=best[2],
                worst_frequency_hz=best[3], checked=ref['checked'] + n_checked + patterned
                + walked, beyond=[g_max, n_checked + patterned + walked],
                seconds=ref['seconds'] + time.perf_counter() - t_start)


def _walk(plant, best, g_hi=GAMMA_MAX):
    """
    Return ``(best, checked)`` after a walk in many directions from the best shape.

    The worst case can be least along a valley narrower than every grid above and oblique to
    both axes (where, across the band, one more extremum of the ringing stays inside the
    tolerance), which a pattern search in a few directions only reaches the tip of. Each
    step tries :data:`WALK_DIRECTIONS` directions all around, per axis :data:`WALK_REACH`
    grid steps long times a radius; the least continuous-band worst case below the best
    moves there and doubles the radius (at most 1), else the radius halves, down to
    :data:`WALK_LEAST`.
    """
    ang = np.arange(WALK_DIRECTIONS) * (2.0 * np.pi / WALK_DIRECTIONS)
    dirs = np.column_stack((np.cos(ang) * WALK_REACH[0], np.sin(ang) * WALK_REACH[1])) * STEP
    lo, hi = np.array([plant.beta_min, 1.0]), np.array([1.0, g_hi])
    centre, radius, checked = np.array(best[1:3], dtype=float), 1.0, 0
    while radius >= WALK_LEAST:
        pts = np.clip(centre + radius * dirs, lo, hi)
        w, f = _dense(plant, pts[:, 0], pts[:, 1])
        checked += len(pts)
        j = int(np.argmin(w))
        if w[j] < best[0]:
            centre = pts[j]
            best = (float(w[j]), float(centre[0]), float(centre[1]), float(f[j]))
            radius = min(2.0 * radius, 1.0)
        else:
            radius /= 2.0
    return best, checked


def refine(row):
    """
    Return a row of ``brute_force(plant, walk=False)`` with its last two stages applied.

    The walk in the box (:func:`_walk`) and the search beyond it (:func:`beyond`) are the last
    stages of :func:`brute_force` and start from the best of the stages before them, which
    such a row holds: so this gives what running the brute force again would, in seconds
    instead of minutes. (A stored row has had them already: :func:`beyond` alone is what
    ``--beyond`` applies to rows stored before it existed.)
    """
    plant = Plant.from_dict(row['plant'])
    ref = dict(row['reference'])
    t0 = time.perf_counter()
    best, walked = _walk(plant, (ref['worst_settled_at_s'], ref['beta'], ref['gamma'],
                                 ref['worst_frequency_hz']))
    ref.update(worst_settled_at_s=best[0], beta=best[1], gamma=best[2],
               worst_frequency_hz=best[3], checked=ref['checked'] + walked,
               seconds=ref['seconds'] + time.perf_counter() - t0)
    return {'plant': row['plant'], 'reference': beyond(plant, ref)}


def main(argv=None):
    """Run the reference on seeded random plants and print it (or JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--plants', type=int, default=40)
    ap.add_argument('--seed', type=int, default=13)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--refine', metavar='FILE',
                    help='apply the last two stages (the walk, the search beyond gamma = %g) '
                    'to FILE, rows of brute_force(walk=False), and print it as JSON'
                    % GAMMA_MAX)
    ap.add_argument('--beyond', metavar='FILE',
                    help='apply the last stage (the search beyond gamma = %g) to FILE, rows '
                    'stored before it existed, and print it as JSON (what a fresh run of '
                    'the same plants gives)' % GAMMA_MAX)
    args = ap.parse_args(argv)
    if args.refine or args.beyond:
        rows = json.loads(Path(args.refine or args.beyond).read_text())
        step = refine if args.refine else (
            lambda row: {'plant': row['plant'],
                         'reference': beyond(Plant.from_dict(row['plant']), row['reference'])})
        json.dump([step(row) for row in rows], sys.stdout)
        return 0
    rows = []
    for i, plant in enumerate([PAPER_PLANT] + random_plants(args.plants, args.seed)):
        ref = brute_force(plant)
        rows.append({'plant': plant.as_dict(), 'reference': ref})
        if not args.json:
            print('%3d %.6f s  beta %.5f gamma %.5f  (%d checked, %.1f s)' % (
                i, ref['worst_settled_at_s'], ref['beta'], ref['gamma'], ref['checked'],
                ref['seconds']), flush=True)
    if args.json:
        json.dump(rows, sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
