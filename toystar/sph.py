"""The SPH sums of the exercise sheet: density (eq. 1), equation of state, and the
pressure acceleration (eq. 2).

Each sum loops over a particle's neighbour list (CSR arrays ``start``, ``index`` from
:mod:`toystar.neighbours`); every thread writes only the particles it owns, and
each particle's terms are added in the fixed order of its list, so the result does
not depend on the number of threads. The ``*_all_pairs`` functions are the plain
O(N^2) double loops that the fast path is tested and benchmarked against.
"""

from math import sqrt

import numpy as np
from numba import njit, prange

from toystar.kernels import kernel_dwdr, kernel_w


@njit(parallel=True, cache=True)
def density(x, m, h, kernel, start, index, rho):
    """Eq. (1): rho_i = sum_j m_j W_ij, the particle itself (W(0)) included.

    x (N, 3) positions, m (N,) masses, h support radius, kernel id,
    start/index the neighbour list; writes rho (N,).
    """
    w0 = kernel_w(0.0, h, kernel)
    for i in prange(x.shape[0]):
        rho_i = m[i] * w0
        for k in range(start[i], start[i + 1]):
            j = index[k]
            r = sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            if r < h:
                rho_i += m[j] * kernel_w(r, h, kernel)
        rho[i] = rho_i


@njit(parallel=True, cache=True)
def equation_of_state(rho, K, gamma, p, c):
    """Polytropic pressure p = K rho^gamma and sound speed c = sqrt(gamma p / rho)."""
    for i in prange(rho.shape[0]):
        p[i] = K * rho[i] ** gamma
        c[i] = sqrt(gamma * p[i] / rho[i])


@njit(parallel=True, cache=True)
def pressure_acceleration(x, m, rho, p, h, kernel, start, index, a):
    """Eq. (2): dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij, added to a.

    The symmetric form makes the pair forces equal and opposite, so total momentum
    is conserved to round-off. grad_i W_ij = dW/dr (x_i - x_j)/r, taken as 0 at r = 0.
    """
    n = x.shape[0]
    p_over_rho2 = np.empty(n)
    for i in prange(n):
        p_over_rho2[i] = p[i] / (rho[i] * rho[i])
    for i in prange(n):
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(start[i], start[i + 1]):
            j = index[k]
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            if 0.0 < r < h:
                f = m[j] * (p_over_rho2[i] + p_over_rho2[j]) * kernel_dwdr(r, h, kernel) / r
                ax -= f * dx
                ay -= f * dy
                az -= f * dz
        a[i, 0] += ax
        a[i, 1] += ay
        a[i, 2] += az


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
