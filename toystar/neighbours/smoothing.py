"""Adaptive smoothing lengths: every particle's support radius H_i and density rho_i
solved together over the rows of the neighbour list (grad-h SPH; Price 2012,
J. Comput. Phys. 231, 759, section 3.2).

    rho_i = sum_j m_j W(r_ij, H_i)   and   H_i = eta (m_i / rho_i)^(1/3)

i.e. the root of f(H) = rho(H) - m_i eta^3 / H^3. H^3 f(H) = sum_j m_j norm w(r_ij/H)
- m_i eta^3 grows with H (w falls with q), so the root is unique, and it exists when
eta^3 exceeds the kernel's norm (the particle's own term alone must not already
exceed the target density): the pressure effect checks that. Each particle iterates
Newton's method from its last H, inside a bracket that bisection falls back on.
Converged (|dH| <= tolerance H), it keeps the density of the last evaluation, at the
H it was evaluated at, so rho_i and H_i agree exactly, and
Omega_i = 1 + H_i/(3 rho_i) sum_j m_j dW/dH (r_ij, H_i), the grad-h factor of the
force (physics/sph.py, pressure_term_grad_h).

A Newton step dH below 10 tolerances (of H; at most sqrt(tolerance)/10) is taken
without another evaluation. Newton's method converges quadratically, so H + dH is then
within about (dH/H)^2 H of the root, far inside the tolerance; rho is the
evaluation's continued to first order, rho + dH drho/dH, exact to the same
O((dH/H)^2); Omega is the evaluation's, off by O(dH/H) of its (Omega - 1), the order of
the tolerance. (Continuing Omega as well needs the sum of d^2W/dH^2, which made each
evaluation half as dear again: measured, it costs more than it saves.) The
extrapolated first guess of a step is most often that close (99 % of the production
scene's particles), so a solve takes one pass over the list instead of about 1.6.

The list covers the pairs within max(H_i, H_j) while no H_i grows past the particle's
`limit` (its H at the build plus what the skin leaves it: skin - d_i - the largest
distance moved, verlet.py). A
particle whose root lies beyond its limit stops with a larger guess and status
GROW; the caller rebuilds the list for the new guesses and solves again.
"""

from math import sqrt

from numba import njit

from toystar.compile import SIMD_FASTMATH
from toystar.compile.chunked import chunked
from toystar.compile.specialise import id_chain, specialise
from toystar.parallel import PARALLEL_SUMS_MIN_PARTICLES
from toystar.physics import KERNELS
from toystar.physics.eos import polytrope
from toystar.physics.sph import density_and_dh_term

TOLERANCE = 1e-4  # relative change of H at which the iteration stops (Phantom's default)
MAX_ITERATIONS = 100
CONVERGED, GROW, FAILED = 0, 1, 2
_CHUNK = 512


def _row_density(k, inv_h, X, Y, Z, m, start, end, index):
    """(rho_k, sum_j m_j dW/dH) at the trial support 1/inv_h, over row k and k itself.
    A template: KERNEL is bound per kernel (below), a constant, so that the kernel's
    branches are compiled away (as in the pair passes, compile/pair_passes.py)."""
    rho, drho = density_and_dh_term(0.0, inv_h, m[k], KERNEL)  # noqa: F821
    for t in range(start[k], end[k]):
        j = index[t]
        dx = X[k] - X[j]
        dy = Y[k] - Y[j]
        dz = Z[k] - Z[j]
        a, b = density_and_dh_term(sqrt(dx * dx + dy * dy + dz * dz), inv_h, m[j], KERNEL)  # noqa: F821
        rho += a
        drho += b
    return rho, drho


def _select_row_density(kernel, k, inv_h, X, Y, Z, m, start, end, index):
    if kernel == ID:  # noqa: F821
        return FORM(k, inv_h, X, Y, Z, m, start, end, index)  # noqa: F821
    return OTHERWISE(kernel, k, inv_h, X, Y, Z, m, start, end, index)  # noqa: F821


def _last_row_density(kernel, k, inv_h, X, Y, Z, m, start, end, index):
    return FORM(k, inv_h, X, Y, Z, m, start, end, index)  # noqa: F821


def _row_density_by_kernel():
    """_row_density(kernel, k, ...) of the kernel with that id: one compiled copy per
    kernel of the registry, behind a chain of ``if kernel == id`` (id_chain, as
    physics/kernels.py)."""
    rows = [specialise(_row_density, f"row_density_k{kernel}", fastmath=SIMD_FASTMATH, KERNEL=kernel)
            for kernel in range(len(KERNELS))]
    _ROWS.extend(rows)
    return id_chain(_select_row_density, _last_row_density, rows, "row_density_select", inline="always")


_ROWS = []  # _row_density's copy for each kernel
_ROW_DENSITY = _row_density_by_kernel()


@njit(cache=True, inline="always")
def _solve_one(k, X, Y, Z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, start, end, index, h, limit,
               eta3, tolerance, one_step, omega, status):
    """Newton's method for particle k, inside its bracket (the module docstring)."""
    hk = min(h[k], limit[k])
    lo, hi = 0.0, limit[k]  # f(lo) < 0 <= f(hi) once hi has been evaluated
    hi_known = False
    status[k] = FAILED
    for _ in range(MAX_ITERATIONS):
        rho_k, drho = _ROW_DENSITY(kernel, k, 1.0 / hk, X, Y, Z, m, start, end, index)
        target = m[k] * eta3 / (hk * hk * hk)
        f = rho_k - target
        if f < 0.0:
            lo = hk
        else:
            hi, hi_known = hk, True
        fp = drho + 3.0 * target / hk
        newton = hk - f / fp if fp > 0.0 else -1.0
        # converged: Newton's step (a root a hair past the limit too), or the bracket
        if abs(newton - hk) <= tolerance * hk or (hi_known and hi - lo <= tolerance * hk):
            new = hk  # rho and Omega are this evaluation's
        elif abs(newton - hk) <= one_step * hk and newton <= limit[k]:
            new = newton  # quadratic convergence: the root is within (dH/H)^2 H of it
            rho_k += (newton - hk) * drho  # continued to H + dH (Omega: module docstring)
        else:
            new = -1.0
        if new > 0.0:
            h[k] = new
            inv_h[k] = 1.0 / new
            om = 1.0 + new / (3.0 * rho_k) * drho
            pk, ck = polytrope(rho_k, K, gamma)
            rho[k], p[k], c[k] = rho_k, pk, ck
            omega[k] = om
            pressure_factor[k] = pk / (om * rho_k * rho_k)
            status[k] = CONVERGED
            break
        if f < 0.0 and hk >= limit[k]:  # the root lies beyond the list's reach
            h[k] = min(max(newton, 1.1 * hk), 2.0 * hk)
            status[k] = GROW
            break
        new = newton
        if not (lo < new < hi):  # Newton leaves the bracket: bisect it, or try its top
            if not hi_known:  # (the limit, not yet evaluated)
                hk = hi
                continue
            new = 0.5 * (lo + hi)
        hk = new


@njit(cache=True)
def _solve_rows(first, last, X, Y, Z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, start, end, index,
                perm, h_state, h_ref, x_ref, skin, moved, omega_state, h, limit, eta3, tolerance, omega, status):
    one_step = min(10.0 * tolerance, 0.1 * sqrt(tolerance))  # taken without another evaluation
    for k in range(first, last):
        i = perm[k]  # the particle in the caller's order
        h[k] = h_state[i]
        # how far H_k may grow on this list: d_k + (H_k - H_ref,k) + (the largest move) <=
        # skin keeps every pair of k's within reach (verlet.py)
        d = sqrt((X[k] - x_ref[i, 0]) ** 2 + (Y[k] - x_ref[i, 1]) ** 2 + (Z[k] - x_ref[i, 2]) ** 2)
        limit[k] = h_ref[i] + max(0.0, skin - moved - d)
        _solve_one(k, X, Y, Z, m, inv_h, rho, p, c, pressure_factor, kernel, K, gamma, start, end, index, h, limit,
                   eta3, tolerance, one_step, omega, status)
        h_state[i] = h[k]
        omega_state[i] = omega[k]


_solve = chunked(_solve_rows, _CHUNK, PARALLEL_SUMS_MIN_PARTICLES)


def solve_smoothing_lengths(P, nl, h_state, omega_state, eta, h, limit, omega, status, tolerance=TOLERANCE):
    """Solve H and rho of every particle: P the particles in the list's cell order
    (P.inv_h, P.rho, P.p, P.c and P.pressure_factor are written), nl the VerletList,
    h_state (N,) the starting guesses in the caller's order (the solved H on return;
    for status GROW the next guess), omega_state (N,) the caller's Omega (written).
    h, limit, omega and status (N,) are written in cell order: H, how far each H may
    grow on this list (its H at the build plus what the skin leaves it), Omega, and
    CONVERGED, GROW or FAILED. In parallel chunks from PARALLEL_SUMS_MIN_PARTICLES on
    (each chunk writes only its own particles, in either order: perm is one-to-one)."""
    # the fields the solve reads and writes, by name (Particles may carry more)
    args = (P.x, P.y, P.z, P.m, P.inv_h, P.rho, P.p, P.c, P.pressure_factor, P.kernel, P.K, P.gamma,
            nl.start, nl.end, nl.index, nl.perm, h_state, nl.h_ref, nl.x_ref, float(nl.skin), float(nl.moved),
            omega_state, h, limit,
            float(eta) ** 3, tolerance, omega, status)
    if P.kernel not in _ROWS_LOADED and P.x.shape[0]:
        # the kernel's row density (its own compiled function, not inlined) loaded before
        # the solve, in every process, as a compile of the solve loads it: the solve's
        # cached machine code carries a copy of its own, optimised otherwise (the sums in
        # another order), which a process runs when the function itself is not loaded yet
        # and a compiling process never does; an evaluation of row 0 does it
        _ROWS[P.kernel](0, 1.0, P.x, P.y, P.z, P.m, nl.start, nl.end, nl.index)
        _ROWS_LOADED.add(P.kernel)
    _solve(*args)
    return status


_ROWS_LOADED = set()


@njit(cache=True)
def extrapolate(h, h_before):
    """h becomes 2 h - h_before within [0.9 h, 1.1 h], and h_before the h it was (one
    pass: the numpy form costs more than the solve's Python around it at N = 1000)."""
    for i in range(h.shape[0]):
        now = h[i]
        h[i] = min(max(2.0 * now - h_before[i], 0.9 * now), 1.1 * now)
        h_before[i] = now


@njit(cache=True)
def take_solution(perm, rho_saved, omega_saved, rho, p, c, pressure_factor, omega, K, gamma):
    """A solution saved at the same positions and H (a snapshot's, on resume), in cell
    order, with the solve's own arithmetic: the resumed run goes on bit for bit."""
    for k in range(perm.shape[0]):
        rho_k, om = rho_saved[perm[k]], omega_saved[perm[k]]
        pk, ck = polytrope(rho_k, K, gamma)
        rho[k], p[k], c[k] = rho_k, pk, ck
        omega[k] = om
        pressure_factor[k] = pk / (om * rho_k * rho_k)
