"""The particle data back out of the neighbour list's cell order after the passes
(into it: the list's update, toystar/neighbours/verlet.py; the pair passes
themselves: toystar/compile/pair_passes.py)."""

from numba import njit

from toystar.compile.chunked import chunked
from toystar.parallel import PARALLEL_MIN_PARTICLES

# -- into and out of cell order ------------------------------------------------------

@njit(cache=True)
def _scatter_rows(lo, hi, perm, rho_s, p_s, c_s, ax_s, ay_s, az_s, rho, p, c, a):
    for k in range(lo, hi):
        i = perm[k]
        rho[i] = rho_s[k]
        p[i] = p_s[k]
        c[i] = c_s[k]
        a[i, 0] += ax_s[k]
        a[i, 1] += ay_s[k]
        a[i, 2] += az_s[k]


_scatter = chunked(_scatter_rows, 4096, PARALLEL_MIN_PARTICLES)


def scatter_sorted(perm, P, rho, p, c, a):
    """Back from cell order: rho[perm[k]] = P.rho[k] (and p, c), a[perm[k]] += the force
    pass's (P.ax[k], P.ay[k], P.az[k]).
    A loop of its own: random writes inside the force loop would slow it down at large
    N. In parallel chunks from PARALLEL_MIN_PARTICLES on (perm is a permutation: no two
    writes meet)."""
    _scatter(perm, P.rho, P.p, P.c, P.ax, P.ay, P.az, rho, p, c, a)
