"""The moves of the particle data into and out of the neighbour list's cell order
(the pair passes themselves: toystar/neighbours/pair_passes.py)."""

from math import sqrt

import numpy as np
from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES


# -- into and out of cell order ------------------------------------------------------

@njit(cache=True)
def _gather_rows(x, x_ref, perm, X, Y, Z, copy, lo, hi):
    """With copy: rows lo:hi of x into cell order; else read x in its own order. Either
    way, the largest squared distance a particle has moved from x_ref."""
    d2max = 0.0
    for k in range(lo, hi):
        i = perm[k] if copy else k
        if copy:
            X[k] = x[i, 0]
            Y[k] = x[i, 1]
            Z[k] = x[i, 2]
        d2max = max(d2max, (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2
                    + (x[i, 2] - x_ref[i, 2]) ** 2)
    return d2max


@njit(parallel=True, cache=True)
def _gather_parallel(x, x_ref, perm, X, Y, Z, copy):
    n = x.shape[0]
    chunk = 4096
    nchunks = (n + chunk - 1) // chunk
    d2 = np.zeros(nchunks)
    for c in prange(nchunks):
        d2[c] = _gather_rows(x, x_ref, perm, X, Y, Z, copy, c * chunk, min(n, (c + 1) * chunk))
    return d2.max() if nchunks else 0.0


@njit(cache=True)
def _growth(x, x_ref, h, h_ref, moved):
    """The growth the list must allow for, max_i (d_i + (h_i - h_ref_i)+) - moved (d_i
    the distance particle i moved, `moved` the largest), and whether any h differs
    from its h_ref (one pass in the particles' own order).

    A pair (i, j) the list left out stays out of reach while d_i + d_j +
    max(g_i, g_j)+ <= skin, which max_k d_k + max_k (d_k + g_k+) bounds: with this
    growth g, the list's test 2 moved + g <= skin. It is at most the largest g_i: a
    particle whose H grows need not be the one that moves."""
    reach = moved
    changed = False
    for i in range(h.shape[0]):
        g = h[i] - h_ref[i]
        changed = changed or g != 0.0
        if g > 0.0:
            d = sqrt((x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2)
            reach = max(reach, d + g)
    return reach - moved, changed


@njit(cache=True)
def _inverse_sorted(h, perm, inv_h):
    for k in range(perm.shape[0]):
        inv_h[k] = 1.0 / h[perm[k]]


def gather_sorted(x, x_ref, h, h_ref, perm, X, Y, Z, inv_h):
    """Copy the positions and 1/h into cell order (X[k] = x[perm[k], 0], ...,
    inv_h[k] = 1/h[perm[k]]; no copy when X is None) and return (the largest squared
    distance any particle has moved from x_ref, the growth of the H the list must
    allow for, at most the largest h - h_ref: _growth). The maxima are
    exact in any order. inv_h is left alone while every h equals its h_ref (the build
    wrote 1/h_ref); h None says the radii never change, and they are not read."""
    copy = X is not None
    args = (x, x_ref, perm, X, Y, Z, copy) if copy else (x, x_ref, perm, x[:0, 0], x[:0, 0], x[:0, 0], False)
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        moved2 = _gather_parallel(*args)
    else:
        moved2 = _gather_rows(*args, 0, x.shape[0])
    if h is None:  # the support radii never change (VerletList's fixed_h)
        return moved2, 0.0
    grown, changed = _growth(x, x_ref, h, h_ref, sqrt(moved2))
    if copy and changed:
        _inverse_sorted(h, perm, inv_h)
    return moved2, grown


@njit(cache=True)
def _scatter_rows(perm, rho_s, p_s, c_s, ax_s, ay_s, az_s, rho, p, c, a, lo, hi):
    for k in range(lo, hi):
        i = perm[k]
        rho[i] = rho_s[k]
        p[i] = p_s[k]
        c[i] = c_s[k]
        a[i, 0] += ax_s[k]
        a[i, 1] += ay_s[k]
        a[i, 2] += az_s[k]


@njit(parallel=True, cache=True)
def _scatter_parallel(perm, rho_s, p_s, c_s, ax_s, ay_s, az_s, rho, p, c, a):
    n = perm.shape[0]
    chunk = 4096
    for q in prange((n + chunk - 1) // chunk):
        _scatter_rows(perm, rho_s, p_s, c_s, ax_s, ay_s, az_s, rho, p, c, a, q * chunk, min(n, (q + 1) * chunk))


def scatter_sorted(perm, P, rho, p, c, a):
    """Back from cell order: rho[perm[k]] = P.rho[k] (and p, c), a[perm[k]] += the force
    pass's (P.ax[k], P.ay[k], P.az[k]).
    A loop of its own: random writes inside the force loop would slow it down at large
    N. In parallel chunks from PARALLEL_MIN_PARTICLES on (perm is a permutation: no two
    writes meet)."""
    args = (perm, P.rho, P.p, P.c, P.ax, P.ay, P.az, rho, p, c, a)
    if perm.shape[0] >= PARALLEL_MIN_PARTICLES:
        _scatter_parallel(*args)
    else:
        _scatter_rows(*args, 0, perm.shape[0])
