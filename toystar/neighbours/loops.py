"""The loops over the neighbour list: they run the pair terms of
:mod:`toystar.physics.sph` for every particle, and move the particle data into and
out of the list's cell order.

A pair loop is made from its terms once, at import (``PairLoop``), as SWIFT's
neighbour loops call its ``runner_iact_*`` functions: the loop reads the rows of the
Verlet list, computes dx = x_i - x_j and r for each entry, and adds the terms'
contributions to particle i.

* A scalar loop (a density) starts from the terms at j = i (eq. 1 counts the particle
  itself), sums them over the row and hands the sum to ``finish(i, s, P)``.
* A vector loop (a force) sums the (ax, ay, az) of its terms over the row (j = i is
  left out: an antisymmetric term is 0 there) into out[i].

Up to three terms share one pass (``PairLoop(name, term_a, term_b)``), so a term such
as an artificial viscosity adds no pass of its own. Each particle's terms are added in
the fixed order of its row and each chunk of particles is written by one thread, so
the result does not depend on the number of threads. The row loops are compiled with
SIMD_FASTMATH: LLVM adds a row's terms in SIMD lanes.

How a loop is specialised to its terms: a template below names its terms as globals
(TERM_A, ...); ``PairLoop`` copies the template with those globals bound to the terms
and compiles the copy. numba caches each copy under its own name, which carries a
digest of the physics sources, so a changed term is never served from a stale cache.
The parallel loop calls the row loop, and the row loop is loaded before it, in every
process: numba's cached parallel loop carries a copy of the row loop of its own,
optimised otherwise (the sums come out in another order), which the process would run
when the row loop is not loaded yet; in the process that compiled them, the row loop
always was. Loading it first makes a cold-cache run and a resumed one agree bit for
bit (tests/test_resume.py).
"""

from math import sqrt

import numpy as np
from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES, PARALLEL_SUMS_MIN_PARTICLES
from toystar.physics import SIMD_FASTMATH
from toystar.physics.particles import Particles
from toystar.physics.specialise import specialise
from toystar.physics.sph import (
    density_term,
    pressure_from_density,
    pressure_term,
    pressure_term_equal_h,
    pressure_term_grad_h,
    viscosity_term,
)

_CHUNK = 512  # particles a parallel task sums


@njit(cache=True, inline="always")
def no_term(i, j, dx, dy, dz, r, P):
    """The empty slot of a loop with fewer than three terms (compiled away)."""
    return 0.0


@njit(cache=True, inline="always")
def no_vector_term(i, j, dx, dy, dz, r, P):
    return 0.0, 0.0, 0.0


# -- the templates: TERM_A, TERM_B, TERM_C, FINISH and ROWS are bound per loop ----------

def _scalar_rows(first, last, x, y, z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, vx, vy, vz,
                 avx, avy, avz, alpha, beta, start, end, index, out):
    # the kernel a compile-time constant: each term's kernel branch is then compiled away
    P = PARTICLES(x, y, z, m, inv_h, rho, p, c, pressure_factor, KERNEL, K, gamma,  # noqa: F821
                  vx, vy, vz, avx, avy, avz, alpha, beta)
    for i in range(first, last):
        s = TERM_A(i, i, 0.0, 0.0, 0.0, 0.0, P) + TERM_B(i, i, 0.0, 0.0, 0.0, 0.0, P) \
            + TERM_C(i, i, 0.0, 0.0, 0.0, 0.0, P)  # noqa: F821
        for t in range(start[i], end[i]):
            j = index[t]
            dx = P.x[i] - P.x[j]
            dy = P.y[i] - P.y[j]
            dz = P.z[i] - P.z[j]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            s += TERM_A(i, j, dx, dy, dz, r, P) + TERM_B(i, j, dx, dy, dz, r, P) \
                + TERM_C(i, j, dx, dy, dz, r, P)  # noqa: F821
        FINISH(i, s, P)  # noqa: F821


def _vector_rows(first, last, x, y, z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, vx, vy, vz,
                 avx, avy, avz, alpha, beta, start, end, index, out):
    # the kernel a compile-time constant: each term's kernel branch is then compiled away
    P = PARTICLES(x, y, z, m, inv_h, rho, p, c, pressure_factor, KERNEL, K, gamma,  # noqa: F821
                  vx, vy, vz, avx, avy, avz, alpha, beta)
    for i in range(first, last):
        ax = 0.0
        ay = 0.0
        az = 0.0
        for t in range(start[i], end[i]):
            j = index[t]
            dx = P.x[i] - P.x[j]
            dy = P.y[i] - P.y[j]
            dz = P.z[i] - P.z[j]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            ax_a, ay_a, az_a = TERM_A(i, j, dx, dy, dz, r, P)  # noqa: F821
            ax_b, ay_b, az_b = TERM_B(i, j, dx, dy, dz, r, P)  # noqa: F821
            ax_c, ay_c, az_c = TERM_C(i, j, dx, dy, dz, r, P)  # noqa: F821
            ax += ax_a + ax_b + ax_c
            ay += ay_a + ay_b + ay_c
            az += az_a + az_b + az_c
        out[i, 0] = ax
        out[i, 1] = ay
        out[i, 2] = az


def _parallel_rows(x, y, z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, vx, vy, vz, avx, avy, avz,
                   alpha, beta, start, end, index, out):
    n = x.shape[0]
    for q in prange((n + _CHUNK - 1) // _CHUNK):
        ROWS(q * _CHUNK, min(n, (q + 1) * _CHUNK), x, y, z, m, inv_h, rho, p, c,  # noqa: F821
             pressure_factor, kernel, K, gamma, vx, vy, vz, avx, avy, avz, alpha, beta, start, end, index, out)


class PairLoop:
    """A loop that sums pair terms over every particle's row of the Verlet list.

    ``PairLoop(name, *terms, finish=f)`` is a scalar loop (each term returns a number,
    the sum goes to ``f(i, s, P)``); without ``finish`` a vector loop (each term returns
    (ax, ay, az), the sum goes into out[i]). Calling it, ``loop(P, nl, out)`` with P the
    particles in cell order and nl the VerletList, runs it: in parallel chunks from
    PARALLEL_SUMS_MIN_PARTICLES on.
    """

    def __init__(self, name, *terms, finish=None):
        if not 1 <= len(terms) <= 3:
            raise ValueError("a pair loop runs one to three terms")
        self.name, self.terms, self.vector, self.finish = name, terms, finish is None, finish
        self._loops = {}  # kernel -> (row loop, parallel loop, row loop loaded)

    def rows_for(self, kernel):
        """The row loop (first, last, *fields, start, end, index, out) for one kernel
        (each kernel its own compiled copy, made on first use: with the kernel a
        constant the loops run 25-35 % faster than with it read from P, measured on the
        grad-h force)."""
        return self._for(kernel)[0]

    def compiled(self):
        """How many compiled signatures this loop holds, all kernels' row and parallel
        loops together (what a process has loaded or compiled)."""
        return sum(len(f.signatures) for rows, parallel, _ in self._loops.values() for f in (rows, parallel))

    def _for(self, kernel):
        if kernel not in self._loops:
            empty = no_vector_term if self.vector else no_term
            slots = dict(zip(("TERM_A", "TERM_B", "TERM_C"), self.terms + (empty,) * (3 - len(self.terms))))
            template = _vector_rows if self.vector else _scalar_rows
            rows = specialise(template, f"{self.name}_k{kernel}_rows", fastmath=SIMD_FASTMATH, **slots,
                               FINISH=self.finish, PARTICLES=Particles, KERNEL=int(kernel))
            parallel = specialise(_parallel_rows, f"{self.name}_k{kernel}_parallel", parallel=True, ROWS=rows)
            self._loops[kernel] = [rows, parallel, False]
        return self._loops[kernel]

    def __call__(self, P, nl, out):
        # the container's fields one by one: numba checks the types of plain array
        # arguments faster than those of a named tuple, and builds the tuple inside
        loop = self._for(P.kernel)
        if P.x.shape[0] >= PARALLEL_SUMS_MIN_PARTICLES:
            if not loop[2]:  # the row loop before the parallel one (module docstring)
                loop[0](0, 0, *P, nl.start, nl.end, nl.index, out)
                loop[2] = True
            loop[1](*P, nl.start, nl.end, nl.index, out)
        else:
            loop[0](0, P.x.shape[0], *P, nl.start, nl.end, nl.index, out)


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
def _scatter_rows(perm, rho_s, p_s, c_s, a_s, rho, p, c, a, lo, hi):
    for k in range(lo, hi):
        i = perm[k]
        rho[i] = rho_s[k]
        p[i] = p_s[k]
        c[i] = c_s[k]
        a[i, 0] += a_s[k, 0]
        a[i, 1] += a_s[k, 1]
        a[i, 2] += a_s[k, 2]


@njit(parallel=True, cache=True)
def _scatter_parallel(perm, rho_s, p_s, c_s, a_s, rho, p, c, a):
    n = perm.shape[0]
    chunk = 4096
    for q in prange((n + chunk - 1) // chunk):
        _scatter_rows(perm, rho_s, p_s, c_s, a_s, rho, p, c, a, q * chunk, min(n, (q + 1) * chunk))


def scatter_sorted(perm, P, a_s, rho, p, c, a):
    """Back from cell order: rho[perm[k]] = P.rho[k] (and p, c), a[perm[k]] += a_s[k].
    A loop of its own: random writes inside the force loop would slow it down at large
    N. In parallel chunks from PARALLEL_MIN_PARTICLES on (perm is a permutation: no two
    writes meet)."""
    args = (perm, P.rho, P.p, P.c, a_s, rho, p, c, a)
    if perm.shape[0] >= PARALLEL_MIN_PARTICLES:
        _scatter_parallel(*args)
    else:
        _scatter_rows(*args, 0, perm.shape[0])


# -- the registered loops: a new pair term is its function in toystar/physics and a
# line here (or one more term of an existing loop) -----------------------------------

density_pass = PairLoop("density", density_term, finish=pressure_from_density)  # eq. (1) and the EOS
pressure_force_pass = PairLoop("pressure_force", pressure_term)  # eq. (2)
# eq. (2) for lists whose particles share one support radius (VerletList.equal_h)
pressure_force_equal_h_pass = PairLoop("pressure_force_equal_h", pressure_term_equal_h)
# eq. (2) with adaptive smoothing lengths: each particle's own H and the grad-h factors
pressure_force_grad_h_pass = PairLoop("pressure_force_grad_h", pressure_term_grad_h)
# eq. (2) and the artificial viscosity (toystar/effects/viscosity.py) in one pass, with
# fixed or with adaptive smoothing lengths
pressure_viscosity_force_pass = PairLoop("pressure_viscosity_force", pressure_term, viscosity_term)
pressure_grad_h_viscosity_force_pass = PairLoop("pressure_grad_h_viscosity_force", pressure_term_grad_h,
                                                viscosity_term)
