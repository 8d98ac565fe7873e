"""The Cullen & Dehnen (2010) switch of the artificial viscosity: every particle has its
own alpha_i, raised at once where the flow starts to converge and decaying where it
does not (docs/physics.md, "The viscosity switch"):

    A_i       = xi_i max(-d(div v)_i/dt, 0)
    alpha_loc = alpha_max H_i^2 A_i / (c_i^2 + H_i^2 A_i)
    alpha_i   = alpha_loc                                        where alpha_loc > alpha_i,
                alpha_loc + (alpha_i - alpha_loc) exp(-dt/tau_i),  tau_i = H_i / (2 l c_i), else
    xi_i      = |2 (1 - R_i)^4 div v_i|^2 / (|2 (1 - R_i)^4 div v_i|^2 + tr(S_i S_i^T))
    R_i       = (1/rho_i) sum_j sign(div v_j) m_j W(r_ij, H_i)
    Pi_ij    -> Pi_ij (alpha_i + alpha_j) / 2

with S_i the traceless symmetric part of the velocity gradient (the shear) and H_i the
kernel's support. Two choices, argued in docs/viscosity.md:

* d(div v)/dt is the change of div v since the previous step over dt (SWIFT's SPHENIX
  does so), not CD10's estimate from the gradient of the accelerations: the previous
  step's div v is one array kept per particle (the effect's state), where the
  acceleration gradient would need the accelerations in the density pass and nine
  more sums. R_i reads the neighbours' div v of the previous step for the same reason:
  this step's exists only once their rows are summed (a second pass otherwise).
* the velocity gradient is CD10's linearly exact estimate V = E T^-1,
      E_ab = sum_j m_j (v_j - v_i)_a d_b W(r_ij, H_i),
      T_ab = sum_j m_j (x_j - x_i)_a d_b W(r_ij, H_i),
  not the plain SPH sum (1/rho_i) E that Balsara's switch reads: for an affine flow
  v = B x the plain sum's error is tr(B (T/rho - 1)), which at the surface (half a
  neighbourhood missing) is of the order of the shear itself, and would trigger the
  switch in every oscillating star. The corrected V is B exactly.

The density pass sums E, T and R's sum (``VELOCITY_GRADIENT``) and its finish keeps
div v and xi; the effect updates alpha once per step (``update_alpha``, after the step:
it needs dt); the force pass reads alpha (``SWITCHED_VISCOSITY``).
"""

from math import exp

from numba import njit

from toystar.compile import SIMD_FASTMATH
from toystar.compile.pair_term import PairTerm
from toystar.physics.kernels import kernel_gradient, kernel_value
from toystar.physics.sph import R_TINY, VISCOSITY, viscosity_term

# E (v_j - v_i by grad W, row a = the velocity component) and T (symmetric: 6 sums)
_E = (("e_xx", "e_xy", "e_xz"), ("e_yx", "e_yy", "e_yz"), ("e_zx", "e_zy", "e_zz"))
_T = (("t_xx", "t_xy", "t_xz"), ("t_yy", "t_yz", "t_zz"))
# T's determinant below this fraction of (tr T / 3)^3: too few neighbours on one side to
# invert it; the plain estimate (T = its isotropic part) is taken there
_SINGULAR = 1e-3


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def velocity_gradient_term(i, j, dx, dy, dz, r, P):
    """One pair's part of E, T and of R's sum (the module docstring)."""
    f = -P.m[j] * kernel_gradient(r, P.inv_h[i], P.kernel) / max(r, R_TINY)  # m_j (-dW/dr)/r >= 0
    ux, uy, uz = P.vx[i] - P.vx[j], P.vy[i] - P.vy[j], P.vz[i] - P.vz[j]
    fx, fy, fz = f * dx, f * dy, f * dz
    # (v_j - v_i)_a d_b W = u_a f x_b and (x_j - x_i)_a d_b W = f dx_a dx_b, both signs flipped twice
    sign = 1.0 * (P.div_v_before[j] > 0.0) - 1.0 * (P.div_v_before[j] < 0.0)
    return (ux * fx, ux * fy, ux * fz, uy * fx, uy * fy, uy * fz, uz * fx, uz * fy, uz * fz,
            dx * fx, dx * fy, dx * fz, dy * fy, dy * fz, dz * fz,
            sign * P.m[j] * kernel_value(r, P.inv_h[i], P.kernel))


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def _row_times(ex, ey, ez, cxx, cxy, cxz, cyy, cyz, czz, inv):
    """(ex, ey, ez) times the symmetric C, over det."""
    return ((ex * cxx + ey * cxy + ez * cxz) * inv, (ex * cxy + ey * cyy + ez * cyz) * inv,
            (ex * cxz + ey * cyz + ez * czz) * inv)


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def shear_limiter(i, P):
    """After the row: V = E T^-1, div v = tr V, and the limiter xi_i (the module docstring)."""
    xx, xy, xz, yy, yz, zz = P.t_xx[i], P.t_xy[i], P.t_xz[i], P.t_yy[i], P.t_yz[i], P.t_zz[i]
    # T^-1 = C / det T by cofactors (T is symmetric, so C is)
    cxx, cxy, cxz = yy * zz - yz * yz, xz * yz - xy * zz, xy * yz - xz * yy
    cyy, cyz, czz = xx * zz - xz * xz, xy * xz - xx * yz, xx * yy - xy * xy
    det = xx * cxx + xy * cxy + xz * cxz
    iso = (xx + yy + zz) / 3.0
    if not det > _SINGULAR * iso * iso * iso:  # T's isotropic part (V = 0 alone: no neighbours)
        cxx, cxy, cxz, cyy, cyz, czz, det = iso * iso, 0.0, 0.0, iso * iso, 0.0, iso * iso, iso * iso * iso
    inv = 1.0 / det if det > 0.0 else 0.0
    # V = E C / det, row by row
    vxx, vxy, vxz = _row_times(P.e_xx[i], P.e_xy[i], P.e_xz[i], cxx, cxy, cxz, cyy, cyz, czz, inv)
    vyx, vyy, vyz = _row_times(P.e_yx[i], P.e_yy[i], P.e_yz[i], cxx, cxy, cxz, cyy, cyz, czz, inv)
    vzx, vzy, vzz = _row_times(P.e_zx[i], P.e_zy[i], P.e_zz[i], cxx, cxy, cxz, cyy, cyz, czz, inv)
    div = vxx + vyy + vzz
    third = div / 3.0
    # tr(S S^T) of S = (V + V^T)/2 - div/3: the diagonal, and twice each off-diagonal pair.
    # Products, never x ** n, in code compiled with SIMD_FASTMATH: numba compiles x ** n
    # into a helper that every function of the process shares, with the fastmath flags
    # of the first that needed it, so the result depended on what the process (and the
    # cache) compiled before (issue 34 (10); toystar/compile/__init__.py)
    sxx, syy, szz = vxx - third, vyy - third, vzz - third
    sxy, sxz, syz = vxy + vyx, vxz + vzx, vyz + vzy
    shear2 = sxx * sxx + syy * syy + szz * szz + 0.5 * (sxy * sxy + sxz * sxz + syz * syz)
    ratio = 1.0 - P.cd_r[i] / P.rho[i]
    ratio2 = ratio * ratio
    converging = 2.0 * ratio2 * ratio2 * div
    P.div_v[i] = div
    P.shear_limiter[i] = converging * converging / max(converging * converging + shear2, R_TINY)


@njit(cache=True)
def update_alpha(perm, div_v, xi, c, inv_h, div_before, alpha, alpha_max, decay_length, dt):
    """One step of dt of every alpha_i (the module docstring), from div v and xi of the
    last density pass (cell order, through perm) and the previous step's div v; the
    previous div v becomes this one. alpha and div_before are in the particles' order."""
    for k in range(perm.shape[0]):
        i = perm[k]
        h2 = 1.0 / (inv_h[k] * inv_h[k])
        source = h2 * xi[k] * max(div_before[i] - div_v[k], 0.0) / dt
        local = alpha_max * source / max(c[k] * c[k] + source, R_TINY)
        if local >= alpha[i]:
            alpha[i] = local
        else:
            tau = 1.0 / (inv_h[k] * 2.0 * decay_length * max(c[k], R_TINY))
            alpha[i] = local + (alpha[i] - local) * exp(-dt / tau)
        div_before[i] = div_v[k]


@njit(fastmath=SIMD_FASTMATH, cache=True, inline="always")
def switched_viscosity_term(i, j, dx, dy, dz, r, P):
    """viscosity_term (physics/sph.py, read with alpha = 1) times the pair's (alpha_i + alpha_j)/2."""
    f = 0.5 * (P.alpha_visc[i] + P.alpha_visc[j])
    ax, ay, az, _, _, _ = viscosity_term(i, j, dx, dy, dz, r, P)
    return f * ax, f * ay, f * az, f * ax, f * ay, f * az


_SUMS = _E + _T + ("cd_r",)
# summed in the density pass (j = i adds its own sign to R; its E and T parts are 0)
VELOCITY_GRADIENT = PairTerm(velocity_gradient_term, sums=_SUMS,
                             arrays=("m", "inv_h", "rho", "vx", "vy", "vz", "div_v_before", "div_v", "shear_limiter")
                             + tuple(c for s in _SUMS for c in ((s,) if isinstance(s, str) else s)),
                             constants=("kernel",), self_pair=True, finish=shear_limiter)
# read by the force pass; its constant alpha is 1 (the effect's pair_constants)
SWITCHED_VISCOSITY = PairTerm(switched_viscosity_term, sums=VISCOSITY.sums, arrays=VISCOSITY.arrays + ("alpha_visc",),
                              constants=VISCOSITY.constants)
