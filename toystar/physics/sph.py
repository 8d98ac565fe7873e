"""The SPH sums of the exercise sheet: density (eq. 1), equation of state, and the
pressure acceleration (eq. 2).

:func:`density_sum` and :func:`pressure_sum` are eq. (1) and eq. (2) for one
particle over its neighbour list (row k is ``index[start[k]:end[k]]``, from
:mod:`toystar.neighbours.verlet`, into the particles in cell order ``X``, ``Y``, ``Z``,
``m``). :func:`density_pass` and :func:`force_pass` run them for every particle in
parallel; each thread writes only the particles it owns, and each particle's terms
are added in the fixed order of its list, so the result does not depend on the
number of threads (and small N runs on one). The ``*_all_pairs`` functions are the plain O(N^2) double loops
that the fast path is tested and benchmarked against.

The sums run over the Verlet list, which also holds particles between h and h + skin;
the kernels' branch-free forms (:func:`toystar.physics.kernels.kernel_shape`) are zero there,
so those terms add exactly 0 and the loops have no data-dependent branch. They are
compiled with SIMD_FASTMATH, which lets LLVM add a particle's terms in SIMD lanes
(a fixed, different order: results change at round-off, ~1e-16 relative) and fuse
multiply-adds. It leaves NaN and Inf semantics alone, so a NaN still propagates to
the driver's watchdog.
"""

from math import sqrt

from numba import njit, prange

from toystar.neighbours.verlet import PARALLEL_SUMS_MIN_PARTICLES
from toystar.physics.kernels import KERNEL_NORM, kernel_dwdr, kernel_shape, kernel_shape_dq, kernel_w

# never 'nnan', 'ninf' or 'fast': they would let the compiler assume NaN/Inf away
SIMD_FASTMATH = {"reassoc", "contract", "nsz"}

# guards 1/r at r = 0 (coincident particles): every kernel's dW/dq is 0 there, so the
# term is 0, as grad W is defined to be
_R_TINY = 1e-300


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def density_sum(k, X, Y, Z, m, inv_h, kernel, start, end, index):
    """Eq. (1) for particle k, in units of the kernel's norm/h^3:
    sum_j m_j kernel_shape(r_kj / h), the particle itself (q = 0) included."""
    s = m[k] * kernel_shape(0.0, kernel)
    for t in range(start[k], end[k]):
        j = index[t]
        dx = X[k] - X[j]
        dy = Y[k] - Y[j]
        dz = Z[k] - Z[j]
        s += m[j] * kernel_shape(sqrt(dx * dx + dy * dy + dz * dz) * inv_h, kernel)
    return s


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_sum(k, X, Y, Z, m, p_over_rho2, inv_h, kernel, start, end, index):
    """Eq. (2) for particle k, in units of -norm/h^4:
    sum_j m_j (p_k/rho_k^2 + p_j/rho_j^2) kernel_shape_dq(q) (x_k - x_j)/r_kj."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    for t in range(start[k], end[k]):
        j = index[t]
        dx = X[k] - X[j]
        dy = Y[k] - Y[j]
        dz = Z[k] - Z[j]
        r = sqrt(dx * dx + dy * dy + dz * dz)
        f = m[j] * (p_over_rho2[k] + p_over_rho2[j]) * kernel_shape_dq(r * inv_h, kernel) / max(r, _R_TINY)
        ax += f * dx
        ay += f * dy
        az += f * dz
    return ax, ay, az


@njit(cache=True, inline="always")
def polytrope(rho, K, gamma):
    """p = K rho^gamma and c = sqrt(gamma p / rho)."""
    # rho * rho for the sheet's n = 1: pow() would cost as much as the pressure sum
    p = K * rho * rho if gamma == 2.0 else K * rho ** gamma
    return p, sqrt(gamma * p / rho)


@njit(fastmath=SIMD_FASTMATH, cache=True)
def _density_rows(first, last, X, Y, Z, m, h, kernel, start, end, index, K, gamma, rho, p, c,
                  p_over_rho2):
    norm = KERNEL_NORM[kernel] / (h * h * h)
    inv_h = 1.0 / h
    for k in range(first, last):
        rho_k = norm * density_sum(k, X, Y, Z, m, inv_h, kernel, start, end, index)
        p_k, c_k = polytrope(rho_k, K, gamma)
        rho[k] = rho_k
        p[k] = p_k
        c[k] = c_k
        p_over_rho2[k] = p_k / (rho_k * rho_k)


@njit(fastmath=SIMD_FASTMATH, cache=True)
def _force_rows(first, last, X, Y, Z, m, p_over_rho2, h, kernel, start, end, index, a):
    scale = -KERNEL_NORM[kernel] / (h * h * h * h)
    inv_h = 1.0 / h
    for k in range(first, last):
        ax, ay, az = pressure_sum(k, X, Y, Z, m, p_over_rho2, inv_h, kernel, start, end, index)
        a[k, 0] = scale * ax
        a[k, 1] = scale * ay
        a[k, 2] = scale * az


_CHUNK = 512


@njit(parallel=True, cache=True)
def _density_parallel(X, Y, Z, m, h, kernel, start, end, index, K, gamma, rho, p, c, p_over_rho2):
    n = X.shape[0]
    for q in prange((n + _CHUNK - 1) // _CHUNK):
        _density_rows(q * _CHUNK, min(n, (q + 1) * _CHUNK), X, Y, Z, m, h, kernel, start, end, index,
                      K, gamma, rho, p, c, p_over_rho2)


@njit(parallel=True, cache=True)
def _force_parallel(X, Y, Z, m, p_over_rho2, h, kernel, start, end, index, a):
    n = X.shape[0]
    for q in prange((n + _CHUNK - 1) // _CHUNK):
        _force_rows(q * _CHUNK, min(n, (q + 1) * _CHUNK), X, Y, Z, m, p_over_rho2, h, kernel,
                    start, end, index, a)


def density_pass(X, Y, Z, m, h, kernel, start, end, index, K, gamma, rho, p, c, p_over_rho2):
    """Eq. (1) and the equation of state for every particle, in cell order.

    X, Y, Z, m (N,) positions and masses in cell order, h the support radius,
    kernel id, start/index the neighbour list, K and gamma of p = K rho^gamma.
    Writes rho, p, c and p_over_rho2 = p/rho^2 (N,), in cell order. In parallel
    chunks from PARALLEL_SUMS_MIN_PARTICLES on (the choice depends on N alone, never
    on the number of threads).
    """
    if X.shape[0] >= PARALLEL_SUMS_MIN_PARTICLES:
        _density_parallel(X, Y, Z, m, h, kernel, start, end, index, K, gamma, rho, p, c, p_over_rho2)
    else:
        _density_rows(0, X.shape[0], X, Y, Z, m, h, kernel, start, end, index, K, gamma, rho, p, c,
                      p_over_rho2)


def force_pass(X, Y, Z, m, p_over_rho2, h, kernel, start, end, index, a):
    """Eq. (2), dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij, into
    a (N, 3), in cell order; the other arguments as for density_pass.

    The symmetric form makes the pair forces equal and opposite, so total momentum
    is conserved to round-off. grad_i W_ij = dW/dr (x_i - x_j)/r, taken as 0 at r = 0.
    """
    if X.shape[0] >= PARALLEL_SUMS_MIN_PARTICLES:
        _force_parallel(X, Y, Z, m, p_over_rho2, h, kernel, start, end, index, a)
    else:
        _force_rows(0, X.shape[0], X, Y, Z, m, p_over_rho2, h, kernel, start, end, index, a)


@njit(parallel=True, cache=True)
def equation_of_state(rho, K, gamma, p, c):
    """Polytropic pressure p = K rho^gamma and sound speed c = sqrt(gamma p / rho)."""
    for i in prange(rho.shape[0]):
        p[i], c[i] = polytrope(rho[i], K, gamma)


@njit(cache=True)
def density_all_pairs(x, m, h, kernel, rho):
    """Eq. (1) as the O(N^2) double loop over all particles (the reference)."""
    n = x.shape[0]
    for i in range(n):
        rho_i = 0.0
        for j in range(n):
            r = sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            rho_i += m[j] * kernel_w(r, h, kernel)
        rho[i] = rho_i


@njit(cache=True)
def pressure_acceleration_all_pairs(x, m, rho, p, h, kernel, a):
    """Eq. (2) as the O(N^2) double loop over all particles (the reference), added to a."""
    n = x.shape[0]
    for i in range(n):
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            if r > 0.0:
                f = m[j] * (p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2) * kernel_dwdr(r, h, kernel) / r
                a[i, 0] -= f * dx
                a[i, 1] -= f * dy
                a[i, 2] -= f * dz
