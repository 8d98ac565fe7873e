"""The O(N^2) references: the sheet's sums as plain double loops over all particles,
with the kernels' textbook (branching) forms. The fast path is tested against them,
and ``neighbours = "all_pairs"`` runs them."""

from math import sqrt

from numba import njit

from toystar.physics.kernels import kernel_dwdr, kernel_w


@njit(cache=True)
def density_all_pairs(x, m, h, kernel, rho):
    """Eq. (1): rho_i = sum_j m_j W(r_ij, h_i) over all j (i included); h (N,)."""
    n = x.shape[0]
    for i in range(n):
        rho_i = 0.0
        for j in range(n):
            r = sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            rho_i += m[j] * kernel_w(r, h[i], kernel)
        rho[i] = rho_i


@njit(cache=True)
def pressure_acceleration_all_pairs(x, m, rho, p, h, kernel, a):
    """Eq. (2) over all pairs, added to a: -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2)
    grad_i W(r_ij, h_ij) with 1/h_ij = (1/h_i + 1/h_j)/2 (the pair term's convention)."""
    n = x.shape[0]
    for i in range(n):
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            if r > 0.0:
                h_ij = 2.0 / (1.0 / h[i] + 1.0 / h[j])
                f = m[j] * (p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2) * kernel_dwdr(r, h_ij, kernel) / r
                a[i, 0] -= f * dx
                a[i, 1] -= f * dy
                a[i, 2] -= f * dz
