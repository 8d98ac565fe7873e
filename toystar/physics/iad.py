"""The pair terms of the integral approach to derivatives, IAD0 (Garcia-Senz, Cabezon &
Escartin 2012, A&A 538, A9; as SPH-EXA runs it: iad_kern.hpp, momentum_energy_kern.hpp):
gradients that are exact for a linear field, in a pressure force that stays
antisymmetric (toystar/schemes/iad.py runs them).

The matrix pass sums, for each particle i (its own support H_i),

    tau_i^ab = sum_j (m_j/rho_j) (x_j - x_i)^a (x_j - x_i)^b W(r_ij, H_i),

and its finish inverts it in place, C_i = tau_i^-1 (symmetric: six fields, c_xx ...).
The IAD gradient kernel A_ij = C_i (x_j - x_i) W(r_ij, H_i) replaces grad_i W(r_ij, H_i):
for a linear field f, sum_j (m_j/rho_j) (f_j - f_i) A_ij = C_i tau_i grad f = grad f
exactly, whatever the particles' order.

Where tau_i is ill-conditioned (a particle with its neighbours on a plane or a line, or
with too few of them) C_i is meaningless: the finish keeps the standard kernel gradient
for that particle (iad_weight = 0) when det(tau)/(tr(tau)/3)^3, which is 1 for an
isotropic neighbourhood and 0 for a flat one, falls below LEAST_ISOTROPY, or when the
determinant is not a positive finite number. Each half of the pair force uses its own
particle's gradient, so the force stays antisymmetric with the fallback too.
"""

from math import isfinite

from numba import njit

from toystar.compile import SIMD_FASTMATH
from toystar.compile.pair_term import PairTerm
from toystar.physics.kernels import kernel_gradient, kernel_value
from toystar.physics.sph import ACCELERATION, R_TINY

# det(tau)/(tr(tau)/3)^3 below which a particle keeps the standard gradient: with two
# eigenvalues equal, the third is then below 0.3 % of them (a neighbourhood flatter than
# any the affine stars reach: their eigenvalue ratios stay above 0.3)
LEAST_ISOTROPY = 1e-2
MATRIX = ("c_xx", "c_xy", "c_xz", "c_yy", "c_yz", "c_zz")


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def matrix_term(i, j, dx, dy, dz, r, P):
    """One pair's part of tau_i: (m_j/rho_j) (x_j - x_i)^a (x_j - x_i)^b W(r_ij, H_i)."""
    w = P.m[j] / P.rho[j] * kernel_value(r, P.inv_h[i], P.kernel)
    return w * dx * dx, w * dx * dy, w * dx * dz, w * dy * dy, w * dy * dz, w * dz * dz


@njit(cache=True, inline="always")
def invert_matrix(i, P):
    """After the row: C_i = tau_i^-1 in place of tau_i (the adjugate over the
    determinant), or the fallback (the module docstring); and p_i/rho_i^2, the force's
    factor without the grad-h Omega (IAD0's force is not the grad-h Lagrangian's)."""
    a, b, c = P.c_xx[i], P.c_xy[i], P.c_xz[i]
    d, e, f = P.c_yy[i], P.c_yz[i], P.c_zz[i]
    # the adjugate of [[a, b, c], [b, d, e], [c, e, f]]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    third = (a + d + f) / 3.0
    ok = isfinite(det) and det > 0.0 and third > 0.0 and det >= LEAST_ISOTROPY * third * third * third
    s = 1.0 / det if ok else 0.0
    P.c_xx[i], P.c_xy[i], P.c_xz[i] = A * s, B * s, C * s
    P.c_yy[i], P.c_yz[i], P.c_zz[i] = D * s, E * s, F * s
    P.iad_weight[i] = 1.0 if ok else 0.0
    rho = P.rho[i]
    P.pressure_factor[i] = P.p[i] / (rho * rho)


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def _gradient(k, dx, dy, dz, r, inv_h, P):
    """Particle k's gradient kernel of the pair, H_k its support, (dx, dy, dz) =
    x_i - x_j: C_k (x_j - x_i) W(r, H_k) (IAD), or grad_i W(r, H_k) where k falls back."""
    iad = P.iad_weight[k] * kernel_value(r, inv_h, P.kernel)
    std = (1.0 - P.iad_weight[k]) * kernel_gradient(r, inv_h, P.kernel) / max(r, R_TINY)
    gx = std * dx - iad * (P.c_xx[k] * dx + P.c_xy[k] * dy + P.c_xz[k] * dz)
    gy = std * dy - iad * (P.c_xy[k] * dx + P.c_yy[k] * dy + P.c_yz[k] * dz)
    gz = std * dz - iad * (P.c_xz[k] * dx + P.c_yz[k] * dy + P.c_zz[k] * dz)
    return gx, gy, gz


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_term_iad(i, j, dx, dy, dz, r, P):
    """IAD0's pressure force (Garcia-Senz et al. 2012, eq. 26 with each particle's H):

    dv_i/dt = -sum_j m_j [p_i/rho_i^2 A_ij(H_i) - p_j/rho_j^2 A_ji(H_j)],
    A_ij(H_i) = C_i (x_j - x_i) W(r_ij, H_i),

    so -A_ji(H_j) = C_j (x_j - x_i) W(r_ij, H_j) takes the place of grad_i W(r_ij, H_j):
    swapping i and j flips both halves, the pair forces are equal and opposite and
    linear momentum is conserved to round-off. P.pressure_factor = p/rho^2 (the matrix
    pass's finish writes it)."""
    gix, giy, giz = _gradient(i, dx, dy, dz, r, P.inv_h[i], P)
    gjx, gjy, gjz = _gradient(j, dx, dy, dz, r, P.inv_h[j], P)
    fi, fj, mj = P.pressure_factor[i], P.pressure_factor[j], P.m[j]
    return -mj * (fi * gix + fj * gjx), -mj * (fi * giy + fj * gjy), -mj * (fi * giz + fj * gjz)


# the matrix pass: tau_i, inverted by its finish (it reads rho and p: after the density)
MATRIX_PASS = PairTerm(matrix_term, sums=MATRIX, arrays=("m", "rho", "inv_h", "p", "pressure_factor", "iad_weight")
                       + MATRIX, constants=("kernel",), finish=invert_matrix)
PRESSURE_FORCE_IAD = PairTerm(pressure_term_iad, sums=(ACCELERATION,),
                              arrays=("m", "inv_h", "pressure_factor", "iad_weight") + MATRIX + ACCELERATION,
                              constants=("kernel",))
