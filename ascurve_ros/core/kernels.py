"""
Compiled kernels of the exact ringing: the same closed forms as :mod:`ringing`, fused per move.

:mod:`ascurve_ros.core.ringing` states the formulas with numpy on whole grids; a robust tuning
calls them a few hundred times on grids of a few thousand (shape, frequency) pairs, where
numpy's temporaries and per-call overhead cost far more than the arithmetic. These kernels
(numba, compiled on first use and cached on disk) evaluate one move at a time, frequency by
frequency, without temporaries: the move's timing, the end-of-move phasor (by recurrence along
an evenly spaced sweep, as :func:`ringing.band_phasor`), the last exit from the band
(:func:`ringing.settle_after`), the tangencies between neighbouring frequencies
(:func:`ringing.tangent_peaks`) and the branch and bound over a band
(:func:`ringing.band_worst`). The tests hold them to the numpy forms, which they hold to the
segment-by-segment beam of :mod:`ascurve_ros.core.beam`.
"""

import math

import numba
import numpy as np

_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}
_BIG = np.finfo(np.float64).max
INV_PI = 1.0 / np.pi
#: A Newton step of the crossing solve below this [rad] ends it (the next would be ~1e-24).
NEWTON_DONE = 1e-12
#: Steps of beta along a grid row that :func:`grid_screen` catches up on by products; a
#: longer gap takes the exponentials directly.
GRID_CATCH_UP = 4


@numba.njit(**_JIT)
def timing(d, vmax, amax, beta, gamma):
    """Return ``(tj, t1, tv, peak, duration)`` of one move (as ``ringing.move_timing``)."""
    tau = vmax / amax
    scale = tau * vmax
    d_l = (1.0 + beta) * (1.0 + gamma) * scale / 2.0
    if d >= d_l:
        tj = beta * tau
        ta = (1.0 - beta) * tau
        tv = (d - d_l) / vmax
        peak = amax
    else:
        d_a = (1.0 + gamma) * beta * beta * scale
        tv = 0.0
        if d >= d_a:
            c = 2.0 * (d / scale) / (1.0 + gamma)
            x = 2.0 * c / (beta + math.sqrt(beta * beta + 4.0 * c))
            x = min(max(x, beta), 1.0)
            tj = beta * tau
            ta = max(x * tau - tj, 0.0)
            peak = amax
        else:
            r = np.cbrt(d / (d_a if d_a > 0.0 else 1.0))
            tj = beta * tau * r
            ta = 0.0
            peak = amax * r
    t1 = tj + ta
    return tj, t1, tv, peak, (2.0 * tj + ta) * (1.0 + gamma) + tv


@numba.njit(**_JIT)
def timing_arrays(d, vmax, amax, beta, gamma):
    """Return the timing of many moves as five arrays (``beta``, ``gamma`` 1-D, equal size)."""
    n = beta.size
    out = np.empty((5, n))
    for k in range(n):
        t = timing(d, vmax, amax, beta[k], gamma[k])
        for i in range(5):
            out[i, k] = t[i]
    return out


@numba.njit(**_JIT)
def _combine(p, tj, peak, g, e_t, e_tj, e_t1, e_gtj, e_gt1):
    """Return the phasor from the exponentials of the move's instants (``ringing._combine``)."""
    wd = abs(p.imag)
    if tj * math.sqrt(p.real * p.real + p.imag * p.imag) < 1e-7:
        acc0 = e_t * (1.0 - p * tj / 2.0) * (1.0 - e_t1)
        dec0 = e_gtj * (1.0 - p * g * tj / 2.0) * (e_gt1 - 1.0) / g
        w = p * (acc0 - dec0) * peak
    else:
        acc = e_t * (1.0 - e_tj) * (1.0 - e_t1)
        dec = (e_gtj - 1.0) * (e_gt1 - 1.0)
        q = peak / tj
        r = q / (g * g)
        w = complex(acc.real * q - dec.real * r, acc.imag * q - dec.imag * r)
    iw = 1.0 / wd
    return complex(-w.imag * iw, w.real * iw)  # w i / wd


@numba.njit(**_JIT)
def _phasor(pu, f, tj, t1, dur, peak, g):
    """Return the end-of-move phasor of one move at one frequency (direct exponentials)."""
    p = pu * f
    return _combine(p, tj, peak, g, *_steps(p, tj, t1, dur, g))


@numba.njit(**_JIT)
def _steps(pd, tj, t1, dur, g):
    """Return ``exp(pd x)`` for the five instants ``x`` of the phasor (``pd``: ``p`` or a step)."""
    return (np.exp(pd * dur), np.exp(pd * -tj), np.exp(pd * -t1), np.exp(pd * (g * tj)),
            np.exp(pd * (g * t1)))


@numba.njit(**_JIT)
def _sweep(out, pu, f0, df, n, tj, t1, dur, peak, g, sx):
    """Fill ``out[:n]`` with the phasors on ``f0 + j df`` by recurrence (``sx``: ``_steps``)."""
    e0, e1, e2, e3, e4 = _steps(pu * f0, tj, t1, dur, g)
    s0, s1, s2, s3, s4 = sx
    # |p| = 2 pi f: below this frequency the jerk time counts as none (``_combine``).
    f_small = 1e-7 / (2.0 * np.pi * tj) if tj > 0.0 else np.inf
    q = peak / tj
    r = q / (g * g)
    wu = abs(pu.imag)
    for j in range(n):
        if j > 0:
            e0, e1, e2, e3, e4 = e0 * s0, e1 * s1, e2 * s2, e3 * s3, e4 * s4
        f = f0 + j * df
        if f < f_small:
            out[j] = _combine(pu * f, tj, peak, g, e0, e1, e2, e3, e4)
            continue
        # _combine's general case, with the move's constants taken out of the loop.
        acc = e0 * (1.0 - e1) * (1.0 - e2)
        dec = (e3 - 1.0) * (e4 - 1.0)
        iw = 1.0 / (wu * f)
        out[j] = complex(-(acc.imag * q - dec.imag * r) * iw, (acc.real * q - dec.real * r) * iw)


@numba.njit(**_JIT)
def _pieces(w, iwd, inv_kappa, psi, log_cos_psi, log_cos_tol, tol):
    """
    Return ``(lo, hi, h, frac, n_hi, from_peak, out, phi, ln(tol / |w|))`` of one phasor.

    ``iwd`` is ``1 / wd``, ``inv_kappa`` ``1 / kappa``, ``log_cos_tol`` ``ln(cos(psi) / tol)``.
    ``lo`` and ``hi`` bracket the instant after the end (``_largest_after``), ``h`` and
    ``frac`` are the tangency pieces, ``out`` whether the ringing is outside the band after
    the end at all (see ``ringing.settle_after``); the last two are for :func:`_cross`.
    """
    r = math.sqrt(w.real * w.real + w.imag * w.imag)
    phi = -math.atan2(w.imag, w.real)
    log_peak = np.log(r) + log_cos_tol
    g_phase = (log_peak * inv_kappa + psi - phi) * INV_PI
    n_hi = math.floor(g_phase) if np.isfinite(g_phase) else 0.0
    t_peak = n_hi * np.pi - psi + phi
    from_peak = t_peak >= 0.0
    out = from_peak or abs(w.real) >= tol
    if not out:
        lo, hi = 0.0, 0.0
    elif from_peak:
        lo, hi = t_peak * iwd, (t_peak + psi + np.pi / 2.0) * iwd
    else:
        n0 = math.floor(0.5 - phi * INV_PI)
        lo, hi = 0.0, (np.pi / 2.0 + n0 * np.pi + phi) * iwd
    h = log_peak * inv_kappa * iwd
    frac = g_phase - math.floor(g_phase) if np.isfinite(g_phase) else np.nan
    return lo, hi, h, frac, n_hi, from_peak, out, phi, log_cos_psi - log_peak


@numba.njit(**_JIT)
def _cross(phi, log_tr, re, wd, kappa, psi, tol, n_hi, from_peak, iterations):
    """
    Return the instant after the end at which ``|x2''|`` last leaves the band (exact).

    From the phasor's phase ``phi = -arg w``, ``ln(tol / |w|)`` and ``Re w`` (``_pieces``):

    ``ln cos(u) - kappa u = ln(c)`` by Newton's method from the right of the root, where it
    approaches it monotonically (``ringing.settle_after``).
    """
    if from_peak:
        n, u_lo = n_hi, -psi
    else:
        if abs(re) < tol:
            return 0.0
        n = math.floor(0.5 - phi / np.pi)
        u_lo = -phi - n * np.pi
    log_c = log_tr + kappa * (n * np.pi + phi)
    u = math.acos(min(max(np.exp(log_c - kappa * psi), 0.0), 1.0))
    u = max(u, u_lo)
    for _ in range(iterations):
        cu, su = math.cos(u), math.sin(u)
        step = (np.log(cu) - kappa * u - log_c) / (-su / cu - kappa)
        if np.isfinite(step):
            u = max(u - step, u_lo)
            # Newton converges quadratically here: the remaining steps change nothing.
            if abs(step) < NEWTON_DONE:
                break
    return max((u + n * np.pi + phi) / wd, 0.0)


@numba.njit(**_JIT)
def _tangent(h0, h1, fr0, fr1):
    """Return ``(value, t)`` of the tangency between two samples, ``-inf`` if none."""
    d = fr1 - fr0
    if not abs(d) > 0.5:
        return -np.inf, 0.0
    du = d - 1.0 if d > 0.0 else d + 1.0
    t = (1.0 - fr0) / du if du > 0.0 else -fr0 / du
    t = min(max(t, 0.0), 1.0)
    value = h0 + t * (h1 - h0)
    if np.isfinite(value) and h0 >= 0.0 and h1 >= 0.0:
        return value, t
    return -np.inf, 0.0


@numba.njit(**_JIT)
def _group_damped(w, ja, jb, starts, i0, i1, freqs, wds, iwds, kappa, tol, tangents, stop,
                  iterations, env, lo, hi, hh, fr, nh, fp, ot, ph, ltr, done, best, best_f):
    """
    Return the largest instant after the end over the phasors ``w[ja:jb]`` and where it lies.

    ``best`` (at ``best_f``) is the largest instant so far, on other windows: the result is
    the larger of it and the windows' own, and it prunes them as their own maxima do.

    The envelope ``ln(|w| / tol) / sigma`` bounds each instant from above (the ringing is
    inside the band after it) and costs a logarithm; the exact instant (``_pieces``,
    ``_cross``) is computed at the largest envelope first, then only where the envelope
    exceeds the largest instant so far, so the result is the exact maximum. A
    tangency between two neighbours of one window (windows ``i0`` to ``i1``) is at most the
    larger of their envelopes. Once an instant, or a lower end of one, exceeds ``stop`` the
    evaluation ends with that lower bound.
    """
    psi = math.atan(kappa)
    inv_kappa = 1.0 / kappa
    log_cos = np.log(math.cos(psi))
    log_tol = np.log(tol)
    log_cos_tol = log_cos - log_tol
    for j in range(ja, jb):
        r2 = w[j].real * w[j].real + w[j].imag * w[j].imag
        env[j] = (0.5 * np.log(r2) - log_tol) * inv_kappa * iwds[j]
        done[j] = False
    jm = ja
    for j in range(ja + 1, jb):
        if env[j] > env[jm]:
            jm = j
    for n in range(ja - 1, jb):
        # The largest envelope first (n = ja - 1), then the others in order.
        j = jm if n < ja else n
        if (n >= ja and j == jm) or not max(env[j], 0.0) > best:
            continue
        (lo[j], hi[j], hh[j], fr[j], nh[j], fp[j], ot[j], ph[j],
         ltr[j]) = _pieces(w[j], iwds[j], inv_kappa, psi, log_cos, log_cos_tol, tol)
        done[j] = True
        if lo[j] > stop:
            # Above the limit: a lower bound is enough.
            return max(best, lo[j]), freqs[j]
        v = lo[j]
        if ot[j] and hi[j] > best:
            v = _cross(ph[j], ltr[j], w[j].real, wds[j], kappa, psi, tol, nh[j], fp[j],
                       iterations)
        if v > best:
            best, best_f = v, freqs[j]
    if not tangents or best > stop:
        return best, best_f
    for i in range(i0, i1):
        for j in range(starts[i], starts[i + 1] - 1):
            if not max(env[j], env[j + 1]) > best:
                continue
            for m in (j, j + 1):
                if not done[m]:
                    (lo[m], hi[m], hh[m], fr[m], nh[m], fp[m], ot[m], ph[m],
                     ltr[m]) = _pieces(w[m], iwds[m], inv_kappa, psi, log_cos, log_cos_tol,
                                       tol)
                    done[m] = True
            v, t = _tangent(hh[j], hh[j + 1], fr[j], fr[j + 1])
            if v > best:
                best, best_f = v, freqs[j] + t * (freqs[j + 1] - freqs[j])
    return best, best_f


@numba.njit(**_JIT)
def windows_worst(d, vmax, amax, beta, gamma, freqs, starts, f0s, dfs, groups, zetas, tols,
                  tangents, limit, iterations, even_step):
    """
    Return each move's worst instant from its start over frequency windows, and where.

    ``freqs`` holds the windows one after the other, window ``i`` from ``starts[i]`` to
    ``starts[i + 1]``; the windows of group ``q`` (``groups[q]`` to ``groups[q + 1]``) belong
    to one mode (damping ``zetas[q]``, tolerance ``tols[q]``). A window with ``dfs[i] > 0`` is
    the sweep ``f0s[i] + j dfs[i]`` (exponentials by recurrence in exactly that step, as
    ``ringing.band_phasor``); any other evenly spaced window (steps equal within a fraction
    ``even_step`` of its frequencies) takes its exponentials by recurrence from its first
    frequency, the rest directly. With ``tangents`` the tangencies between neighbours of the
    same window count too.

    Per move, the groups are evaluated in order and the evaluation stops once the worst so
    far exceeds ``limit[k]``: then the result is a lower bound above ``limit[k]`` (within a
    group too: the crossings are not solved when the largest lower end already exceeds it);
    below ``limit[k]`` it is exact. Group 0 may so serve as a screen.
    """
    nf = freqs.size
    nk = beta.size
    worst = np.empty(nk)
    where = np.empty(nk)
    w = np.empty(nf, dtype=np.complex128)
    # Per frequency: the pieces of _pieces, its wd and 1 / wd, the envelope, three flags.
    real = np.empty((10, nf))
    lo, hi, hh, fr, nh = real[0], real[1], real[2], real[3], real[4]
    ph, ltr, wds, iwds, env = real[5], real[6], real[7], real[8], real[9]
    flags = np.empty((3, nf), dtype=np.bool_)
    fp, ot, done = flags[0], flags[1], flags[2]
    nw = starts.size - 1
    ng = groups.size - 1
    steps = dfs.copy()
    f0s = f0s.copy()
    # Per window the run of distinct frequencies (a window clipped at a band's end repeats
    # the end frequency, whose phasor is copied) and whether it is evenly spaced.
    run_a = starts[:-1].copy()
    run_b = starts[1:].copy()
    for i in range(nw):
        if steps[i] > 0.0:
            continue
        a, b = starts[i], starts[i + 1]
        while a + 1 < b and freqs[a + 1] == freqs[a]:
            a += 1
        while b - 2 > a and freqs[b - 2] == freqs[b - 1]:
            b -= 1
        run_a[i], run_b[i], f0s[i] = a, b, freqs[a]
        if b - a > 2 and freqs[a + 1] > freqs[a]:
            d0 = freqs[a + 1] - freqs[a]
            steps[i] = d0
            for j in range(a + 1, b - 1):
                if abs(freqs[j + 1] - freqs[j] - d0) > even_step * freqs[b - 1]:
                    steps[i] = 0.0
                    break
    for q in range(ng):
        c = math.sqrt(1.0 - zetas[q] * zetas[q])
        for j in range(starts[groups[q]], starts[groups[q + 1]]):
            wds[j] = 2.0 * np.pi * c * freqs[j]
            iwds[j] = 1.0 / wds[j]
    for k in range(nk):
        g = gamma[k]
        tj, t1, _, peak, dur = timing(d, vmax, amax, beta[k], g)
        total, total_f = -np.inf, freqs[0]
        for q in range(ng):
            if total > limit[k]:
                break
            zeta, tol = zetas[q], tols[q]
            c = math.sqrt(1.0 - zeta * zeta)
            kappa = zeta / c
            pu = 2.0 * np.pi * complex(-zeta, c)
            ja, jb = starts[groups[q]], starts[groups[q + 1]]
            last = 0.0
            for i in range(groups[q], groups[q + 1]):
                a, b = run_a[i], run_b[i]
                if steps[i] > 0.0:
                    if steps[i] != last:
                        # Windows with the same step share its exponentials.
                        last = steps[i]
                        sx = _steps(pu * last, tj, t1, dur, g)
                    _sweep(w[a:b], pu, f0s[i], last, b - a, tj, t1, dur, peak, g, sx)
                else:
                    for j in range(a, b):
                        w[j] = _phasor(pu, freqs[j], tj, t1, dur, peak, g)
                for j in range(starts[i], a):
                    w[j] = w[a]
                for j in range(b, starts[i + 1]):
                    w[j] = w[b - 1]
            best, best_f = total - dur, total_f
            if kappa == 0.0:
                for j in range(ja, jb):
                    if abs(w[j]) >= tol:
                        best, best_f = np.inf, freqs[j]
                        break
                    if best < 0.0:
                        best, best_f = 0.0, freqs[j]
            else:
                # The worst so far on the other groups prunes this one (the same instants
                # after the end of the same move, whatever the mode).
                best, best_f = _group_damped(w, ja, jb, starts, groups[q], groups[q + 1],
                                             freqs, wds, iwds, kappa, tol, tangents,
                                             limit[k] - dur, iterations, env, lo, hi, hh, fr,
                                             nh, fp, ot, ph, ltr, done, best, best_f)
            if dur + best > total:
                total, total_f = dur + best, best_f
        worst[k], where[k] = total, total_f
    return worst, where


@numba.njit(**_JIT)
def sweep_pieces(d, vmax, amax, beta, gamma, f0, df, m, zeta, tol, iterations):
    """
    Return one move's instants after the end on the sweep ``f0 + j df`` and their pieces.

    ``(after, h, frac, value, position)``: ``ringing.settle_after`` with ``tangency`` (the
    instant after the end, ``h`` and ``frac``) per frequency and ``ringing.tangent_peaks``
    between neighbours (``m - 1``), from the phasors by recurrence.
    """
    tj, t1, _, peak, dur = timing(d, vmax, amax, beta, gamma)
    c = math.sqrt(1.0 - zeta * zeta)
    kappa = zeta / c
    pu = 2.0 * np.pi * complex(-zeta, c)
    w = np.empty(m, dtype=np.complex128)
    _sweep(w, pu, f0, df, m, tj, t1, dur, peak, gamma, _steps(pu * df, tj, t1, dur, gamma))
    psi = math.atan(kappa)
    inv_kappa = 1.0 / kappa if kappa > 0.0 else np.inf
    log_cos = np.log(math.cos(psi))
    log_cos_tol = log_cos - np.log(tol)
    after, h, frac = np.empty(m), np.empty(m), np.empty(m)
    for j in range(m):
        wd = 2.0 * np.pi * c * (f0 + j * df)
        _, _, h[j], frac[j], n_hi, from_peak, out, phi, log_tr = _pieces(
            w[j], 1.0 / wd, inv_kappa, psi, log_cos, log_cos_tol, tol)
        if kappa == 0.0:
            after[j] = np.inf if abs(w[j]) >= tol else 0.0
        elif out:
            after[j] = _cross(phi, log_tr, w[j].real, wd, kappa, psi, tol, n_hi, from_peak,
                              iterations)
        else:
            after[j] = 0.0
    value, position = np.empty(max(m - 1, 0)), np.empty(max(m - 1, 0))
    for j in range(m - 1):
        value[j], position[j] = _tangent(h[j], h[j + 1], frac[j], frac[j + 1])
    return after, h, frac, value, position


@numba.njit(**_JIT)
def grid_screen(d, vmax, amax, b0, db, nb, g0, dg, ng, freqs, zetas, tols, limit):
    """
    Return which points of the grid ``(b0 + i db, g0 + k dg)`` can be below ``limit``.

    The mask is in the order of ``np.meshgrid(betas, gammas)`` raveled (rows of gamma). A
    point is out when its move alone lasts ``limit`` or longer, or when at one of ``freqs``
    (each with its damping ratio and tolerance, taken in order, the first the likeliest to
    decide) the last extremum of the ringing at or above the tolerance comes after
    ``limit``: that instant (``_pieces``' lower end, closed form) is a lower bound of the
    settling instant there, so no point that is out can beat ``limit``. The frequency that
    put the last point out is tried first on the next (neighbours are out for the same
    reason). Along a row of constant gamma, where the move reaches vmax, the move's instants
    are linear in beta, so the exponentials of the phasor follow from those of an earlier
    point by products (at most :data:`GRID_CATCH_UP` steps, else three ``exp``); elsewhere
    they are computed directly.
    """
    nf = freqs.size
    keep = np.zeros(nb * ng, dtype=np.bool_)
    tau = vmax / amax
    units, pus = np.empty(nf, dtype=np.complex128), np.empty(nf, dtype=np.complex128)
    kappas, psis, inv_kappas, log_coss, log_cos_tols = (np.empty(nf), np.empty(nf),
                                                        np.empty(nf), np.empty(nf),
                                                        np.empty(nf))
    wds = np.empty(nf)
    at = np.empty(nf, dtype=np.int64)
    first = 0
    for j in range(nf):
        c = math.sqrt(1.0 - zetas[j] * zetas[j])
        units[j] = 2.0 * np.pi * complex(-zetas[j], c)
        pus[j] = units[j] * freqs[j]
        kappas[j] = zetas[j] / c
        psis[j] = math.atan(kappas[j])
        inv_kappas[j] = 1.0 / kappas[j] if kappas[j] > 0.0 else np.inf
        log_coss[j] = np.log(math.cos(psis[j]))
        log_cos_tols[j] = log_coss[j] - np.log(tols[j])
        wds[j] = 2.0 * np.pi * c * freqs[j]
    e0, e1, e3 = (np.empty(nf, dtype=np.complex128), np.empty(nf, dtype=np.complex128),
                  np.empty(nf, dtype=np.complex128))
    s0, s1, s3, e2, e4 = (np.empty(nf, dtype=np.complex128), np.empty(nf, dtype=np.complex128),
                          np.empty(nf, dtype=np.complex128), np.empty(nf, dtype=np.complex128),
                          np.empty(nf, dtype=np.complex128))
    for k in range(ng):
        g = g0 + k * dg
        # The instants of a move that reaches vmax: tj = beta tau, t1 = tau and the duration
        # (1 + beta)(1 + gamma) tau / 2 + d / vmax, each linear in beta.
        for j in range(nf):
            p = pus[j]
            e2[j] = np.exp(p * -tau)
            e4[j] = np.exp(p * (g * tau))
            s0[j] = np.exp(p * ((1.0 + g) * tau * db / 2.0))
            s1[j] = np.exp(p * -(tau * db))
            s3[j] = np.exp(p * (g * tau * db))
            at[j] = -GRID_CATCH_UP - 1
        for i in range(nb):
            b = b0 + i * db
            tj, t1, _, peak, dur = timing(d, vmax, amax, b, g)
            if dur >= limit:
                continue
            cruise = d >= (1.0 + b) * (1.0 + g) * tau * vmax / 2.0
            out = False
            for n in range(nf):
                j = (first + n) % nf
                if cruise:
                    if i - at[j] > GRID_CATCH_UP:
                        p = pus[j]
                        e0[j] = np.exp(p * ((1.0 + b) * (1.0 + g) * tau / 2.0 + d / vmax))
                        e1[j] = np.exp(p * -(b * tau))
                        e3[j] = np.exp(p * (g * b * tau))
                    else:
                        for _ in range(i - at[j]):
                            e0[j] *= s0[j]
                            e1[j] *= s1[j]
                            e3[j] *= s3[j]
                    at[j] = i
                    w = _combine(pus[j], b * tau, amax, g, e0[j], e1[j], e2[j], e3[j], e4[j])
                else:
                    w = _phasor(units[j], freqs[j], tj, t1, dur, peak, g)
                if kappas[j] == 0.0:
                    out = abs(w) >= tols[j]
                else:
                    lo = _pieces(w, 1.0 / wds[j], inv_kappas[j], psis[j], log_coss[j],
                                 log_cos_tols[j], tols[j])[0]
                    out = dur + lo >= limit
                if out:
                    first = j
                    break
            keep[k * nb + i] = not out
    return keep


@numba.njit(**_JIT)
def _first_better(v, count, per, below):
    """
    Return the first of ``count`` blocks of ``per`` values with one below ``below``.

    ``(k, j)``: the block and the index of its first least value; ``(count, -1)`` when no
    block has one (the pick of one step after another of a batch of steps).
    """
    for k in range(count):
        j, best = -1, below
        for i in range(k * per, (k + 1) * per):
            if v[i] < best:
                j, best = i, v[i]
        if j >= 0:
            return k, j
    return count, -1


@numba.njit(**_JIT)
def pattern_search(d, vmax, amax, cb, cg, lo_b, hi_b, lo_g, hi_g, estimate, sb, sg, offsets,
                   steps, batch, batch_after, freqs, starts, f0s, dfs, groups, zetas, tols,
                   iterations, even_step):
    """
    Return ``(beta, gamma, worst, evaluated)`` of a pattern search on windows from one shape.

    From ``(cb, cg)`` whose worst instant on the windows is ``estimate``, each of ``steps``
    steps tries ``offsets`` (per axis in units of the step ``(sb, sg)``, clipped to the box
    ``[lo_b, hi_b] x [lo_g, hi_g]``);
    the first least value below the centre's moves the centre there, else the step halves.
    The next steps are evaluated as one batch, each at half the step of the one before
    (``batch``, ``batch_after`` after a move; the values are those of one step at a time,
    those after a move are not used), the windows' group 0 screening the shapes and the
    centre's value their limit (``robust._polish``).
    """
    no = offsets.shape[0]
    left, depth, evaluated = steps, batch, 0
    while left > 0:
        depth = min(left, depth)
        n = depth * no
        bb, gg = np.empty(n), np.empty(n)
        for k in range(depth):
            scale = 0.5 ** k
            for j in range(no):
                bb[k * no + j] = min(max(cb + offsets[j, 0] * sb * scale, lo_b), hi_b)
                gg[k * no + j] = min(max(cg + offsets[j, 1] * sg * scale, lo_g), hi_g)
        v, _ = windows_worst(d, vmax, amax, bb, gg, freqs, starts, f0s, dfs, groups, zetas,
                             tols, True, np.full(n, estimate), iterations, even_step)
        evaluated += n
        # Each step that found nothing better halved the step (exactly, a power of two).
        k, j = _first_better(v, depth, no, estimate)
        left -= min(k + 1, depth)
        sb, sg = sb * 0.5 ** k, sg * 0.5 ** k
        if j >= 0:
            cb, cg, estimate = bb[j], gg[j], v[j]
            depth = batch_after
        else:
            depth = batch
    return cb, cg, estimate, evaluated


@numba.njit(**_JIT)
def walk_search(d, vmax, amax, cb, cg, lo_b, hi_b, lo_g, hi_g, estimate, dirs, lengths, shrink,
                least, steps, batch, batch_after, freqs, starts, f0s, dfs, groups, zetas, tols,
                iterations, even_step):
    """
    Return ``(beta, gamma, worst, evaluated)`` of a walk in many directions on windows.

    Each step tries the directions ``dirs`` (per axis, clipped to the box) at the radius
    ``r`` times each of ``lengths``; the first least value below the centre's moves the
    centre there and the next radius is twice the length that found it, else ``r`` shrinks by
    ``shrink`` (times the last length) until it is below ``least``. Batches of radii as in
    :func:`pattern_search` (``robust._valley_walk``).
    """
    nd, nl = dirs.shape[0], lengths.size
    per = nd * nl
    radii = np.empty(max(batch, batch_after, 1))
    r, left, depth, evaluated = 1.0, steps, batch, 0
    while left > 0:
        count = 1
        radii[0] = r
        while count < min(depth, left):
            nxt = radii[count - 1] * lengths[nl - 1] / shrink
            if nxt < least:
                break
            radii[count] = nxt
            count += 1
        n = count * per
        bb, gg = np.empty(n), np.empty(n)
        for k in range(count):
            for m in range(nl):
                for j in range(nd):
                    i = (k * nl + m) * nd + j
                    s = radii[k] * lengths[m]
                    bb[i] = min(max(cb + s * dirs[j, 0], lo_b), hi_b)
                    gg[i] = min(max(cg + s * dirs[j, 1], lo_g), hi_g)
        v, _ = windows_worst(d, vmax, amax, bb, gg, freqs, starts, f0s, dfs, groups, zetas,
                             tols, True, np.full(n, estimate), iterations, even_step)
        evaluated += n
        k, j = _first_better(v, count, per, estimate)
        left -= min(k + 1, count)
        if j >= 0:
            cb, cg, estimate = bb[j], gg[j], v[j]
            r = radii[k] * 2.0 * lengths[(j - k * per) // nd]
            depth = batch_after
            continue
        r = radii[count - 1] * lengths[nl - 1] / shrink
        if r < least:
            break
        depth = batch
    return cb, cg, estimate, evaluated


@numba.njit(**_JIT)
def _second(x, i, n):
    """Return an eighth of ``|x''|`` at point ``i`` of ``x[:n]`` (an end takes its neighbour's)."""
    i = min(max(i, 1), n - 2)
    return abs(x[i - 1] - 2.0 * x[i] + x[i + 1]) / 8.0


@numba.njit(**_JIT)
def _bulge(x, j, n):
    """Return how far a smooth curve through ``x[:n]`` may rise inside interval ``j``."""
    if n <= 2:
        return 0.0
    return max(_second(x, j, n), _second(x, j + 1, n))


@numba.njit(**_JIT)
def _finite(x, nan, posinf, neginf):
    """Return ``x`` with NaN and infinities replaced (``numpy.nan_to_num``)."""
    if np.isnan(x):
        return nan
    if np.isinf(x):
        return posinf if x > 0.0 else neginf
    return x


@numba.njit(**_JIT)
def _potentials(pot, dur, s, h, frac, wd, rate, width, n, damped, r, tol, max_step):
    """
    Fill ``pot[:n - 1]``: what the instant may reach inside each interval of a sweep.

    ``ringing.band_worst`` explains the bound: a jump to ``T + h`` where the phase of the last
    extremum reaching the band wraps, may wrap, or may turn too fast to tell (``rate``), else
    the larger end of the smooth quantity plus the bulge its second differences allow; an
    undamped mode reaches ``inf`` where its amplitude ``r`` (plus bulge) reaches ``tol``.
    """
    z = np.empty(n)
    hf = np.empty(n)
    ff = np.empty(n)
    for j in range(n):
        if damped:
            after = s[j] - dur
            zz = after if after > 0.0 else h[j] - frac[j] * np.pi / wd[j]
            z[j] = _finite(zz, 0.0, np.inf, -1e300)
            hf[j] = _finite(h[j], 0.0, _BIG, -1e300)
            ff[j] = _finite(frac[j], 0.5, _BIG, -_BIG)
    for j in range(n - 1):
        if not damped:
            reach = max(r[j], r[j + 1]) + _bulge(r, j, n)
            pot[j] = np.inf if reach >= tol else dur
            continue
        fl, fu = frac[j], frac[j + 1]
        dd = fu - fl
        du = dd - 1.0 if dd > 0.5 else (dd + 1.0 if dd < -0.5 else dd)
        reach = abs(du) + _bulge(ff, j, n)
        margin = min(min(fl, 1.0 - fl), min(fu, 1.0 - fu))
        unresolved = max(rate[j], rate[j + 1]) * width > max_step
        wrap = abs(dd) > 0.5 or not margin > reach or unresolved
        smooth = max(z[j], z[j + 1]) + _bulge(z, j, n)
        if wrap:
            smooth = max(max(hf[j], hf[j + 1]) + _bulge(hf, j, n), smooth)
        pot[j] = dur + max(smooth, 0.0)


@numba.njit(**_JIT)
def _rate(w, w_next, eps, kappa, margin):
    """Return how fast the phase of the last extremum reaching the band turns (``_phase_rate``)."""
    if kappa == 0.0:
        return 0.0
    dl = (w_next - w) / (eps * w)
    rate = abs(dl.real / kappa + dl.imag) * (margin / np.pi)
    return np.inf if np.isnan(rate) else rate


@numba.njit(**_JIT)
def _evaluate(f0, width, n, pu, tj, t1, dur, peak, g, zeta, tol, eps, with_rate, sx, pts, w,
              w2, s, h, frac, wd, rate, iterations, margin):
    """
    Evaluate one move on the sweep ``f0 + j width`` (``j < n``, ``sx`` its step exponentials).

    Fills the frequencies, phasors, instants from the start, tangency pieces and, with
    ``with_rate``, the phase rates (from the phasors ``eps`` higher).
    """
    c = math.sqrt(1.0 - zeta * zeta)
    kappa = zeta / c
    psi = math.atan(kappa)
    log_cos = np.log(math.cos(psi))
    log_cos_tol = log_cos - np.log(tol)
    _sweep(w, pu, f0, width, n, tj, t1, dur, peak, g, sx)
    if with_rate:
        _sweep(w2, pu, f0 + eps, width, n, tj, t1, dur, peak, g, sx)
    for j in range(n):
        f = f0 + width * j
        pts[j] = f
        wd[j] = 2.0 * np.pi * f * c
        if kappa == 0.0:
            # Undamped: it rings on for ever above the band, or never leaves it.
            after, h[j], frac[j] = (np.inf if abs(w[j]) >= tol else 0.0), np.nan, np.nan
        else:
            _, _, h[j], frac[j], n_hi, from_peak, out, phi, log_tr = _pieces(
                w[j], 1.0 / wd[j], 1.0 / kappa, psi, log_cos, log_cos_tol, tol)
            after = 0.0
            if out:
                after = _cross(phi, log_tr, w[j].real, wd[j], kappa, psi, tol, n_hi, from_peak,
                               iterations)
        s[j] = dur + after
        if with_rate:
            rate[j] = _rate(w[j], w2[j], eps, kappa, margin)


@numba.njit(**_JIT)
def band_worst(d, vmax, amax, beta, gamma, f0, df, m, zeta, tol, subdivisions, levels,
               budget, iterations, max_step, margin):
    """
    Return each move's worst instant over one mode's continuous band, and where.

    The branch and bound of ``ringing.band_worst``, move by move: a sweep of ``m`` exact
    instants, then every interval whose bound exceeds the worst found so far is swept again
    ``subdivisions`` times finer, ``levels`` times, at most ``budget`` intervals per level
    (the highest bounds first), the finest ones with their tangencies located.
    """
    nk = beta.size
    worst = np.empty(nk)
    where = np.empty(nk)
    c = math.sqrt(1.0 - zeta * zeta)
    kappa = zeta / c
    damped = kappa > 0.0
    pu = 2.0 * np.pi * complex(-zeta, c)
    eps = 1e-7 * f0
    q = subdivisions + 1
    cap = max(m, budget * q)
    w = np.empty(cap, dtype=np.complex128)
    w2 = np.empty(cap, dtype=np.complex128)
    s = np.empty(cap)
    h = np.empty(cap)
    frac = np.empty(cap)
    wd = np.empty(cap)
    rate = np.empty(cap)
    r = np.empty(cap)
    pot = np.empty(cap)
    pts = np.empty(cap)
    cand_lo = np.empty(cap)
    cand_pot = np.empty(cap)
    for k in range(nk):
        g = gamma[k]
        tj, t1, _, peak, dur = timing(d, vmax, amax, beta[k], g)
        _evaluate(f0, df, m, pu, tj, t1, dur, peak, g, zeta, tol, eps, True,
                  _steps(pu * df, tj, t1, dur, g), pts, w, w2, s, h, frac, wd, rate,
                  iterations, margin)
        best, best_f = -np.inf, f0
        for j in range(m):
            r[j] = abs(w[j])
            if s[j] > best:
                best, best_f = s[j], pts[j]
        # The live groups of points: one sweep of m points, then ng sweeps of q points.
        ng, size = 1, m
        width = df
        for level in range(levels):
            if m < 2:
                break
            nc = 0
            for gi in range(ng):
                a = gi * size
                _potentials(pot, dur, s[a:a + size], h[a:a + size], frac[a:a + size],
                            wd[a:a + size], rate[a:a + size], width, size, damped,
                            r[a:a + size], tol, max_step)
                for j in range(size - 1):
                    if pot[j] > best * (1.0 + 1e-9):
                        cand_lo[nc], cand_pot[nc] = pts[a + j], -pot[j]
                        nc += 1
            if nc == 0:
                break
            if nc > budget:
                keep = np.argsort(cand_pot[:nc], kind='mergesort')[:budget]
                chosen = cand_lo[keep]
                nc = budget
                cand_lo[:nc] = chosen
            width = width / subdivisions
            last = level == levels - 1
            ng, size = nc, q
            sx = _steps(pu * width, tj, t1, dur, g)
            for gi in range(ng):
                a = gi * q
                _evaluate(cand_lo[gi], width, q, pu, tj, t1, dur, peak, g, zeta, tol, eps,
                          not last, sx, pts[a:], w[a:], w2[a:], s[a:], h[a:], frac[a:], wd[a:],
                          rate[a:], iterations, margin)
                for j in range(q):
                    r[a + j] = abs(w[a + j])
                    if s[a + j] > best:
                        best, best_f = s[a + j], pts[a + j]
                if last and damped:
                    for j in range(q - 1):
                        v, t = _tangent(h[a + j], h[a + j + 1], frac[a + j], frac[a + j + 1])
                        if dur + v > best:
                            best, best_f = dur + v, pts[a + j] + t * width
        worst[k], where[k] = best, best_f
    return worst, where


@numba.njit(**_JIT)
def zeros(d, vmax, amax, beta, gamma, f, zeta, iterations, lo, step_max, gamma_max, tiny):
    """
    Return Newton's method on ``(Re w, Im w)`` from each shape, at its own frequency.

    The iteration of ``robust._zeros``, one start at a time: forward differences of
    ``1e-7`` for the Jacobian, steps limited to ``step_max`` (both axes), ``beta`` kept in
    ``[lo - 0.1, 1.1]`` and ``gamma`` in ``[0.9, gamma_max + 0.1]``; a start stops once
    ``|w| < tiny`` (converged), once a step is not finite, or once it left those bounds.
    Returns the final ``beta``, ``gamma`` and whether each converged.
    """
    eps = 1e-7
    pu = 2.0 * np.pi * complex(-zeta, math.sqrt(1.0 - zeta * zeta))
    n = beta.size
    b_out, g_out = beta.copy(), gamma.copy()
    done = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        b, g, fk = beta[k], gamma[k], f[k]
        for _ in range(iterations):
            tj, t1, _, peak, dur = timing(d, vmax, amax, b, g)
            w0 = _phasor(pu, fk, tj, t1, dur, peak, g)
            if abs(w0) < tiny:
                done[k] = True
                break
            tj, t1, _, peak, dur = timing(d, vmax, amax, b + eps, g)
            wb = (_phasor(pu, fk, tj, t1, dur, peak, g) - w0) / eps
            tj, t1, _, peak, dur = timing(d, vmax, amax, b, g + eps)
            wg = (_phasor(pu, fk, tj, t1, dur, peak, g + eps) - w0) / eps
            det = wb.real * wg.imag - wg.real * wb.imag
            db = -(wg.imag * w0.real - wg.real * w0.imag) / det
            dg = -(wb.real * w0.imag - wb.imag * w0.real) / det
            scale = min(1.0, step_max / max(abs(db), abs(dg)))
            if not (np.isfinite(db) and np.isfinite(dg) and np.isfinite(scale)):
                break
            b = min(max(b + scale * db, lo - 0.1), 1.1)
            g = min(max(g + scale * dg, 0.9), gamma_max + 0.1)
            if not (b > lo - 0.1 and b < 1.1 and g > 0.9):
                break
        b_out[k], g_out[k] = b, g
    return b_out, g_out, done


@numba.njit(**_JIT)
def diverse(points, scores, count, spacing):
    """
    Return indices of up to ``count`` best points at least ``spacing`` apart (greedy).

    In the order of ``scores`` (stable), a point is taken unless an earlier taken one lies
    within that one's spacing in the max norm (``robust._diverse``).
    """
    order = np.argsort(scores, kind='mergesort')
    n = order.size
    alive = np.ones(n, dtype=np.bool_)
    chosen = np.empty(min(count, n), dtype=np.int64)
    taken = 0
    for a in range(n):
        if taken == count:
            break
        if not alive[a]:
            continue
        i = order[a]
        chosen[taken] = i
        taken += 1
        for c in range(a + 1, n):
            if alive[c]:
                j = order[c]
                far = max(abs((points[j, 0] - points[i, 0]) / spacing[i, 0]),
                          abs((points[j, 1] - points[i, 1]) / spacing[i, 1]))
                if not far >= 1.0:
                    alive[c] = False
    return chosen[:taken]


@numba.njit(**_JIT)
def comb_fixed_point(d, vmax, amax, beta, gamma, tau, beta_min, beta_hi, gamma_hi, rounds):
    """
    Return comb shapes moved so that their teeth fall where they were meant to on a short move.

    The fixed point of ``gamma t1 = gamma0 tau`` and ``gamma tj = gamma0 beta0 tau`` with
    ``t1``, ``tj`` from each move's own timing (``robust._comb_candidates``), ``beta`` kept in
    ``[beta_min, beta_hi]`` and ``gamma`` in ``[1, gamma_hi]`` (a NaN to their lower ends), at
    most ``rounds`` rounds, until every shape moves by less than ``1e-9 + 1e-6 |x|``.
    """
    n = beta.size
    g_t1 = gamma * tau
    g_tj = gamma * beta * tau
    b, g = beta.copy(), gamma.copy()
    nb, ng = np.empty(n), np.empty(n)
    for _ in range(rounds):
        close = True
        for i in range(n):
            tj, t1, _, _, _ = timing(d, vmax, amax, b[i], g[i])
            g_new = g_t1[i] / t1
            b_new = b[i] * (g_tj[i] / g_new) / tj
            b_new = beta_min if np.isnan(b_new) else min(max(b_new, beta_min), beta_hi)
            g_new = 1.0 if np.isnan(g_new) else min(max(g_new, 1.0), gamma_hi)
            nb[i], ng[i] = b_new, g_new
            if (abs(b_new - b[i]) > 1e-9 + 1e-6 * abs(b[i])
                    or abs(g_new - g[i]) > 1e-9 + 1e-6 * abs(g[i])):
                close = False
        if close:
            break
        b[:], g[:] = nb, ng
    return b, g
