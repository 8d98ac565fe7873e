"""Affine toy stars, an exact nonlinear solution of the Euler equations with
p = K rho^gamma and a = -lambda x - nu v (docs/physics.md, "Affine toy stars"): the
equilibrium's particles xi mapped by a matrix, x = A(t) xi, rho = rho0(xi) / det A,
v = A' xi, with

    A'' = lambda [ (det A)^(1 - gamma) A^(-T) - A ] - nu A'.

The breathing mode (physics.breathing) is A = (R/R0) I. This module holds the ODE,
its conserved energy and angular momentum, its solver (classical RK4 on fixed steps,
numpy only) and the rotating spheroid's steady state. numpy only.
"""

from math import ceil, sqrt

import numpy as np

# The checks of an affine start's matrices, which the scene schema applies to [initial]
# deform and velocity_gradient and simulation.affine_start to [initial.rotate]'s.

def _det3(A):
    (a, b, c), (d, e, f), (g, h, i) = A
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


# how far an affine start may squeeze or stretch the star along any axis: every
# singular value of A(0) within [1/MOST_STRETCH, MOST_STRETCH]. Beyond it the star is
# flattened onto a plane or a line (a det of 1e-300, or det = 1 from 1e-100 x 1e50 x 1e50),
# its density past the float range and the affine ODE's step overflows
MOST_STRETCH = 1e3
# the largest singular value of A'(0): a velocity of 1e3 times the star's size per unit
# time, beyond any oscillation of a toy star (its periods are of order 1)
MOST_VELOCITY_GRADIENT = 1e3


def _singular_values(A):
    return np.linalg.svd(np.asarray(A, dtype=np.float64), compute_uv=False)


def invertible(A):
    """None, or why the 3x3 A cannot map a star: det A <= 0 (singular or a reflection),
    or a singular value beyond [1/MOST_STRETCH, MOST_STRETCH] (nearly singular, or
    stretched past what the run and the affine ODE can follow)."""
    det = _det3(A)
    if det <= 0.0:
        return f"must have det > 0 (a star cannot be mapped by a singular or reflecting matrix), got det = {det:.6g}"
    s = _singular_values(A)
    if not (s.min() >= 1.0 / MOST_STRETCH and s.max() <= MOST_STRETCH):
        return (f"is nearly singular or stretched too far: its singular values are {s.min():.3g} to {s.max():.3g}, "
                f"and each must lie in [{1.0 / MOST_STRETCH:g}, {MOST_STRETCH:g}] (a squeeze or stretch of at most "
                f"{MOST_STRETCH:g} along any axis)")
    return None


def bounded_gradient(A):
    """None, or why A'(0) is too large: a singular value above MOST_VELOCITY_GRADIENT."""
    s = _singular_values(A).max()
    if s > MOST_VELOCITY_GRADIENT:
        return (f"is too large: its largest singular value is {s:.3g}, more than {MOST_VELOCITY_GRADIENT:g} (the "
                f"velocity per unit distance; a toy star's motions are of order 1)")
    return None


# the generator of rotations about z: Rot_z(w t)' = w JZ Rot_z(w t)
JZ = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def cofactor(A):
    """The cofactor matrix of a 3x3 A, det(A) A^(-T): its rows are the cross products of
    A's rows (cheaper than an inverse, and defined for every A)."""
    r0, r1, r2 = A
    return np.array([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)])


def affine_acceleration(A, Adot, lam, gamma, nu=0.0):
    """A'' = lambda [(det A)^(1-gamma) A^(-T) - A] - nu A'. The pressure term is
    (det A)^(-gamma) cof(A): cof(A) = det(A) A^(-T)."""
    C = cofactor(A)
    det = float(A[0] @ C[0])
    return lam * (det ** (-gamma) * C - A) - nu * Adot


def affine_potential(A, lam, gamma):
    """U(A) = lambda [tr(A^T A)/2 + (det A)^(1-gamma)/(gamma - 1)], whose gradient
    -dU/dA is the ODE's force (d det A/dA = det(A) A^(-T)). Times M <|xi|^2>/3 it is the
    star's potential plus internal energy (docs/physics.md)."""
    det = float(np.linalg.det(A))
    return lam * (0.5 * float(np.sum(A * A)) + det ** (1.0 - gamma) / (gamma - 1.0))


def affine_energy(A, Adot, lam, gamma):
    """The ODE's energy tr(A'^T A')/2 + U(A), conserved for nu = 0; with nu > 0 it falls
    at the rate nu tr(A'^T A') = 2 nu (kinetic)."""
    return 0.5 * float(np.sum(Adot * Adot)) + affine_potential(A, lam, gamma)


def affine_angular_momentum(A, Adot):
    """Lambda = A' A^T - A A'^T, antisymmetric and conserved (for nu = 0). For an
    isotropic equilibrium (sum m xi xi^T = M s I) the star's angular momentum
    sum m x cross v is M s (Lambda[2, 1], Lambda[0, 2], Lambda[1, 0])."""
    return Adot @ A.T - A @ Adot.T


def _acceleration_flat(a, v, lam, gamma, nu):
    """affine_acceleration on A and A' as flat tuples of 9 floats (row-major): the
    solver's inner loop, in plain floats (numpy's per-call cost on 3x3 arrays is
    ten times the arithmetic)."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    c10, c11, c12 = a21 * a02 - a22 * a01, a22 * a00 - a20 * a02, a20 * a01 - a21 * a00
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    p = (a00 * c00 + a01 * c01 + a02 * c02) ** (-gamma)
    return tuple(lam * (p * c - ak) - nu * vk for c, ak, vk in
                 zip((c00, c01, c02, c10, c11, c12, c20, c21, c22), a, v))


def solve_affine(t, A0, Adot0, lam, gamma, nu=0.0, max_step=2e-3):
    """A(t) and A'(t) at the times t (increasing, t >= 0) from A(0) = A0, A'(0) = Adot0:
    classical RK4 on steps of at most max_step that land on every t. Its error falls as
    max_step^4 (tests/test_affine.py: the energy and angular momentum of the tumbling
    start are kept to about 1e-14 over t = 10 with the default step, for Table 1's
    lambda). Returns arrays of shape (len(t), 3, 3)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    a = tuple(np.asarray(A0, dtype=np.float64).ravel().tolist())
    v = tuple(np.asarray(Adot0, dtype=np.float64).ravel().tolist())
    out_A, out_V = np.empty((t.size, 9)), np.empty((t.size, 9))
    now = 0.0

    def acc(a, v):
        return _acceleration_flat(a, v, lam, gamma, nu)

    for k, target in enumerate(t.tolist()):
        steps = ceil((target - now) / max_step - 1e-9) if target > now else 0
        if steps:
            h = (target - now) / steps
            h2, h6 = 0.5 * h, h / 6.0
            for _ in range(steps):
                # k_i = (a'_i, v'_i) = (v_i, acc(a_i, v_i)) at the four RK4 stages
                w1 = acc(a, v)
                a2 = tuple(x + h2 * y for x, y in zip(a, v))
                v2 = tuple(x + h2 * y for x, y in zip(v, w1))
                w2 = acc(a2, v2)
                a3 = tuple(x + h2 * y for x, y in zip(a, v2))
                v3 = tuple(x + h2 * y for x, y in zip(v, w2))
                w3 = acc(a3, v3)
                a4 = tuple(x + h * y for x, y in zip(a, v3))
                v4 = tuple(x + h * y for x, y in zip(v, w3))
                w4 = acc(a4, v4)
                a = tuple(x + h6 * (p + 2.0 * q + 2.0 * r + s) for x, p, q, r, s in zip(a, v, v2, v3, v4))
                v = tuple(x + h6 * (p + 2.0 * q + 2.0 * r + s) for x, p, q, r, s in zip(v, w1, w2, w3, w4))
            now = target
        out_A[k], out_V[k] = a, v
    return out_A.reshape(-1, 3, 3), out_V.reshape(-1, 3, 3)


def rotation_z(angle):
    """The rotation by `angle` about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def spheroid_axis(a, gamma):
    """The polar axis c of the steady rotating spheroid diag(a, a, c): the z equation
    0 = (det A)^(1-gamma)/c - c, det A = a^2 c, gives c = a^(-2(gamma-1)/(gamma+1))
    (0.8855 for a = 1.2, gamma = 2)."""
    return a ** (-2.0 * (gamma - 1.0) / (gamma + 1.0))


def spheroid_rate(a, c, lam):
    """The rotation rate Omega that holds diag(a, a, c) steady: the x equation
    -Omega^2 a = lambda (c^2/a - a) (with (det A)^(1-gamma) = c^2), Omega^2 = lambda (1 - c^2/a^2)
    (0.9572 for a = 1.2 and Table 1). Only a > c (oblate) rotates; a < c has no steady rate."""
    if not a > c:
        raise ValueError(f"a rotating spheroid needs a > c (oblate), got a = {a:g}, c = {c:g}")
    return sqrt(lam * (1.0 - c * c / (a * a)))


def apply_affine(x, v, m, A, Adot):
    """The particles (x, v) mapped about their centre of mass X: x -> X + A (x - X),
    v -> v + A' (x - X), the ansatz's x = A xi, v = A' xi for a star at rest. Returns
    new arrays."""
    X = (m[:, None] * x).sum(axis=0) / m.sum()
    xi = x - X
    return X + xi @ np.asarray(A).T, v + xi @ np.asarray(Adot).T
