"""The Balsara (1995) switch of the artificial viscosity: the viscosity of a pair
scaled by f = |div v| / (|div v| + |curl v| + 1e-4 c/H), so that it acts in
compressions (f ~ 1) and not in shear flows (f ~ 0). As in SWIFT's schemes, div v and
curl v are summed in the density pass (``pi->density.div_v -= faci * dvdr``), the switch
is computed once the row is summed, and the force reads it:

    rho_i (div v)_i  = -sum_j m_j (v_i - v_j) . grad_i W(r_ij, H_i)
    rho_i (curl v)_i =  sum_j m_j (v_i - v_j) x grad_i W(r_ij, H_i)
    Pi_ij -> Pi_ij (f_i + f_j) / 2

The viscosity effect runs these terms with ``switch = "balsara"`` (effects/viscosity.py).
"""

from math import sqrt

from numba import njit

from toystar.compile import SIMD_FASTMATH
from toystar.compile.pair_term import PairTerm
from toystar.physics.kernels import kernel_gradient
from toystar.physics.sph import R_TINY, VISCOSITY, viscosity_term

_CURL = ("curl_x", "curl_y", "curl_z")


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def velocity_derivatives_term(i, j, dx, dy, dz, r, P):
    """rho_i div v_i and rho_i curl v_i, one pair's part (the module docstring)."""
    f = P.m[j] * kernel_gradient(r, P.inv_h[i], P.kernel) / max(r, R_TINY)
    dvx, dvy, dvz = P.vx[i] - P.vx[j], P.vy[i] - P.vy[j], P.vz[i] - P.vz[j]
    return -f * (dvx * dx + dvy * dy + dvz * dz), f * (dvy * dz - dvz * dy), f * (dvz * dx - dvx * dz), \
        f * (dvx * dy - dvy * dx)


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def balsara_switch(i, P):
    """After the row: div v and curl v (the sums over rho_i), and the switch f_i."""
    inv_rho = 1.0 / P.rho[i]
    P.div_v[i] *= inv_rho
    P.curl_x[i] *= inv_rho
    P.curl_y[i] *= inv_rho
    P.curl_z[i] *= inv_rho
    div = abs(P.div_v[i])
    # products, not ** 2: x ** n is a helper shared by the process (toystar/compile/__init__.py)
    curl = sqrt(P.curl_x[i] * P.curl_x[i] + P.curl_y[i] * P.curl_y[i] + P.curl_z[i] * P.curl_z[i])
    P.balsara[i] = div / (div + curl + 1e-4 * P.c[i] * P.inv_h[i])


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def switched_viscosity_term(i, j, dx, dy, dz, r, P):
    """viscosity_term (physics/sph.py) times the pair's switch (f_i + f_j)/2."""
    f = 0.5 * (P.balsara[i] + P.balsara[j])
    ax, ay, az, _, _, _ = viscosity_term(i, j, dx, dy, dz, r, P)
    return f * ax, f * ay, f * az, f * ax, f * ay, f * az


# summed in the density pass, read by the force pass
VELOCITY_DERIVATIVES = PairTerm(velocity_derivatives_term, sums=("div_v", _CURL),
                                arrays=("m", "inv_h", "rho", "c", "vx", "vy", "vz", "div_v") + _CURL + ("balsara",),
                                constants=("kernel",), finish=balsara_switch)
SWITCHED_VISCOSITY = PairTerm(switched_viscosity_term, sums=VISCOSITY.sums, arrays=VISCOSITY.arrays + ("balsara",),
                              constants=VISCOSITY.constants)
