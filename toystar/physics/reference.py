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


@njit(cache=True)
def adaptive_density_all_pairs(x, m, eta, kernel, h, rho, omega, tolerance=1e-12):
    """Adaptive smoothing lengths over all pairs: for each i, H_i with
    sum_j m_j W(r_ij, H_i) = m_i eta^3 / H_i^3, by bisection on
    g(H) = H^3 (rho(H) - m_i eta^3/H^3), which grows with H (the textbook kernels and a
    method of its own, against which the fast path's Newton iteration is tested);
    h (N,) the starting guesses, the solution on return. Also rho and
    Omega_i = 1 + H_i/(3 rho_i) sum_j m_j dW/dH."""
    n = x.shape[0]
    for i in range(n):
        lo, hi = 0.0, h[i]
        while _excess(x, m, i, hi, eta, kernel) < 0.0:  # a bracket: grow hi until g(hi) >= 0
            lo, hi = hi, 2.0 * hi
        while hi - lo > tolerance * hi:
            mid = 0.5 * (lo + hi)
            if _excess(x, m, i, mid, eta, kernel) < 0.0:
                lo = mid
            else:
                hi = mid
        H = 0.5 * (lo + hi)
        rho_i = 0.0
        drho = 0.0
        for j in range(n):
            r = sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            rho_i += m[j] * kernel_w(r, H, kernel)
            # dW/dH = -(3 W + r dW/dr) / H at fixed r
            drho -= m[j] * (3.0 * kernel_w(r, H, kernel) + r * kernel_dwdr(r, H, kernel)) / H
        h[i], rho[i] = H, rho_i
        omega[i] = 1.0 + H / (3.0 * rho_i) * drho


@njit(cache=True)
def _excess(x, m, i, H, eta, kernel):
    s = 0.0
    for j in range(x.shape[0]):
        r = sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
        s += m[j] * kernel_w(r, H, kernel)
    return H * H * H * s - m[i] * eta ** 3


@njit(cache=True)
def pressure_acceleration_grad_h_all_pairs(x, m, rho, p, omega, h, kernel, a):
    """Eq. (2) with grad-h terms over all pairs, added to a:
    -sum_j m_j [p_i/(Omega_i rho_i^2) grad W(r_ij, H_i) + p_j/(Omega_j rho_j^2) grad W(r_ij, H_j)]."""
    n = x.shape[0]
    for i in range(n):
        fi = p[i] / (omega[i] * rho[i] ** 2)
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            if r > 0.0:
                fj = p[j] / (omega[j] * rho[j] ** 2)
                f = m[j] * (fi * kernel_dwdr(r, h[i], kernel) + fj * kernel_dwdr(r, h[j], kernel)) / r
                a[i, 0] -= f * dx
                a[i, 1] -= f * dy
                a[i, 2] -= f * dz
