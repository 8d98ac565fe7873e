"""The pair terms of the sheet's SPH sums: each is one small compiled function of a
particle i and one neighbour j, as SWIFT's ``runner_iact_*`` or PySPH's
``Equation.loop``, and its declaration (``PairTerm``: what it reads and what it sums,
toystar/compile/pair_term.py), from which the passes over the neighbour list are
composed (:mod:`toystar.compile.pair_passes`). The particle data they read is the
container ``P`` (a named tuple, in the list's cell order), whose fields the
declarations name.

A term takes (i, j, dx, dy, dz, r, P) with (dx, dy, dz) = x_i - x_j and r = |x_i - x_j|,
and returns its contribution to particle i's sum: a number for a scalar sum, (ax, ay,
az) for a vector sum. Every particle has its own support radius H_i (P.inv_h = 1/H).

The terms use the branch-free kernels, which are exactly 0 beyond the support: the
neighbour list also holds particles between H and H + skin, and they add nothing.
"""

from numba import njit

from toystar.compile import SIMD_FASTMATH
from toystar.compile.pair_term import PairTerm
from toystar.physics.eos import polytrope
from toystar.physics.kernels import KERNEL_NORM, kernel_gradient, kernel_shape, kernel_shape_dq, kernel_value

# guards 1/r at r = 0 (coincident particles): every kernel's dW/dq is 0 there, so the
# term is 0, as grad W is defined to be
R_TINY = 1e-300


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def density_term(i, j, dx, dy, dz, r, P):
    """Eq. (1): rho_i = sum_j m_j W(r_ij, H_i), the particle itself (j = i) included."""
    return P.m[j] * kernel_value(r, P.inv_h[i], P.kernel)


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_from_density(i, P):
    """After eq. (1): p_i = K rho_i^gamma, c_i = sqrt(gamma p_i / rho_i), and the
    factor p_i / rho_i^2 of eq. (2)."""
    rho = P.rho[i]
    p, c = polytrope(rho, P.K, P.gamma)
    P.p[i] = p
    P.c[i] = c
    P.pressure_factor[i] = p / (rho * rho)


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_term(i, j, dx, dy, dz, r, P):
    """Eq. (2): dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W(r_ij, H_ij).

    H_ij is the pair's support, 1/H_ij = (1/H_i + 1/H_j)/2: with every H equal this is
    the sheet's eq. (2) exactly, and for unequal H the term stays antisymmetric in i
    and j, so the pair forces are equal and opposite and momentum is conserved to
    round-off. grad_i W_ij = dW/dr (x_i - x_j)/r, 0 at r = 0."""
    inv_h = 0.5 * (P.inv_h[i] + P.inv_h[j])
    f = -P.m[j] * (P.pressure_factor[i] + P.pressure_factor[j]) * kernel_gradient(r, inv_h, P.kernel) / max(r, R_TINY)
    return f * dx, f * dy, f * dz


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_term_equal_h(i, j, dx, dy, dz, r, P):
    """Eq. (2) when every particle has the same support H (fixed h): pressure_term with
    H_ij = H_i, which is what the pair's mean gives then, bit for bit
    (0.5 (a + a) = a), without reading H_j (the loop's sums may still differ from
    pressure_term's at round-off: the two loops vectorise differently)."""
    f = -P.m[j] * (P.pressure_factor[i] + P.pressure_factor[j]) * kernel_gradient(r, P.inv_h[i], P.kernel) \
        / max(r, R_TINY)
    return f * dx, f * dy, f * dz


# -- adaptive smoothing lengths (grad-h SPH: Springel & Hernquist 2002, Price 2012) ----

@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def density_and_dh_term(r, inv_h, m_j, kernel):
    """m_j W(r, H) and m_j dW/dH (r, H) of one pair at a trial support H (1/H given):
    W = norm/H^3 w(q), so dW/dH = -norm/H^4 (3 w(q) + q w'(q)), q = r/H."""
    q = r * inv_h
    w = kernel_shape(q, kernel)
    norm = KERNEL_NORM[kernel] * inv_h * inv_h * inv_h
    return m_j * norm * w, -m_j * norm * inv_h * (3.0 * w + q * kernel_shape_dq(q, kernel))


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def pressure_term_grad_h(i, j, dx, dy, dz, r, P):
    """Eq. (2) with each particle's own support and the grad-h correction:
    dv_i/dt = -sum_j m_j [p_i/(Omega_i rho_i^2) grad_i W(r_ij, H_i)
                          + p_j/(Omega_j rho_j^2) grad_i W(r_ij, H_j)],
    with P.pressure_factor = p/(Omega rho^2) (the adaptive density solve writes it).
    Antisymmetric in i and j, so momentum is conserved to round-off; with every H equal
    and Omega = 1 it is the sheet's eq. (2)."""
    f = -P.m[j] * (P.pressure_factor[i] * kernel_gradient(r, P.inv_h[i], P.kernel)
                   + P.pressure_factor[j] * kernel_gradient(r, P.inv_h[j], P.kernel)) / max(r, R_TINY)
    return f * dx, f * dy, f * dz


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def viscosity_term(i, j, dx, dy, dz, r, P):
    """Monaghan's (1997) signal-velocity artificial viscosity, for approaching pairs:

    dv_i/dt = -sum_j m_j Pi_ij grad_i W(r_ij, H_ij),
    Pi_ij = -(alpha/2) v_sig w_ij / rho_ij,  w_ij = v_ij . r_ij / |r_ij| < 0,
    v_sig = c_i + c_j - beta w_ij,  rho_ij = (rho_i + rho_j)/2,

    Pi_ij = 0 for receding pairs (w_ij >= 0). Pi_ij is symmetric and grad W (the
    pressure term's, with H_ij) antisymmetric: the pair forces are equal and opposite.
    It returns its acceleration twice: for the pass's acceleration and for the viscous
    acceleration apart (P.avx, ...), from which the energy it dissipates is booked."""
    w = min((P.vx[i] - P.vx[j]) * dx + (P.vy[i] - P.vy[j]) * dy + (P.vz[i] - P.vz[j]) * dz, 0.0) / max(r, R_TINY)
    pi_ij = -P.alpha * (P.c[i] + P.c[j] - P.beta * w) * w / (P.rho[i] + P.rho[j])
    inv_h = 0.5 * (P.inv_h[i] + P.inv_h[j])
    f = -P.m[j] * pi_ij * kernel_gradient(r, inv_h, P.kernel) / max(r, R_TINY)
    ax, ay, az = f * dx, f * dy, f * dz
    return ax, ay, az, ax, ay, az


# -- the declarations ----------------------------------------------------------------

ACCELERATION = ("ax", "ay", "az")  # the force pass's sum, added to the state's a
_EOS = ("rho", "p", "c", "pressure_factor")
# eq. (1) and the EOS
DENSITY = PairTerm(density_term, sums=("rho",), arrays=("m", "inv_h") + _EOS, constants=("kernel", "K", "gamma"),
                   self_pair=True, finish=pressure_from_density)
# eq. (2); for lists whose particles share one support radius (VerletList.equal_h); with
# adaptive smoothing lengths (each particle's own H and the grad-h factors)
PRESSURE_FORCE, PRESSURE_FORCE_EQUAL_H, PRESSURE_FORCE_GRAD_H = (
    PairTerm(term, sums=(ACCELERATION,), arrays=("m", "inv_h", "pressure_factor") + ACCELERATION,
             constants=("kernel",)) for term in (pressure_term, pressure_term_equal_h, pressure_term_grad_h))
# the artificial viscosity (toystar/effects/viscosity.py), in the force pass
VISCOSITY = PairTerm(viscosity_term, sums=(ACCELERATION, ("avx", "avy", "avz")),
                     arrays=("m", "inv_h", "rho", "c", "vx", "vy", "vz") + ACCELERATION + ("avx", "avy", "avz"),
                     constants=("kernel", "alpha", "beta"))
