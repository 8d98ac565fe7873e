"""An affine toy star measured: a run's second-moment tensor I(t) = sum m x x^T / M
(about the centre of mass) and angular momentum, from diagnostics.csv, against the
exact affine solution x = A(t) xi (physics.affine; docs/physics.md, "Affine toy
stars"), for which I(t) = A(t) I_xi A(t)^T."""

from dataclasses import dataclass

import numpy as np

from toystar.analysis.diagnostics import density_error
from toystar.physics.affine import solve_affine

# the diagnostics columns of I (per unit mass) and of L (total), in this order
MOMENT_COLUMNS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
SPIN_COLUMNS = ("Lx", "Ly", "Lz")
# two eigenvalues closer than this (relatively) have no well-defined axes of their own: an
# eigenvalue error e tilts the axes by about e / gap, so with errors of 1 % a gap of 1 %
# would show angles of tens of degrees that say nothing of the dynamics
DEGENERATE = 5e-2


def moments_history(columns):
    """(t, I (n, 3, 3), L (n, 3)) from diagnostics columns ({name: array}), or None when
    the table has no second-moment columns (a run of an older toystar)."""
    if not all(k in columns for k in MOMENT_COLUMNS + SPIN_COLUMNS):
        return None
    xx, yy, zz, xy, xz, yz = (np.asarray(columns[k], dtype=np.float64) for k in MOMENT_COLUMNS)
    I = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1), np.stack([xz, yz, zz], -1)], -2)
    L = np.stack([np.asarray(columns[k], dtype=np.float64) for k in SPIN_COLUMNS], -1)
    return np.asarray(columns["t"], dtype=np.float64), I, L


def rotation_rate(I, L, M):
    """The angular velocity w of the rigid rotation with the same angular momentum:
    L = M (tr(I) 1 - I) w, I per unit mass (n, 3, 3), L (n, 3). A measure of how fast the
    star turns that I(t) alone cannot give (a spheroid turning about its axis keeps I)."""
    inertia = M * (np.trace(I, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - I)
    return np.linalg.solve(inertia, L[..., None])[..., 0]


@dataclass
class AffineComparison:
    """A run's I(t) against the ODE's: the sorted eigenvalues of both (n, 3), their largest
    relative difference at each t (eigenvalue_error) and over the run (max_eigenvalue_error);
    the angle between corresponding principal axes (radians, NaN where the axes are
    degenerate: every pair of eigenvalues within DEGENERATE); the rigid-rotation rate
    (rotation_rate) of both, and the run's rotation angle over the ODE's, minus one, at
    the end (rotation_error, NaN where the ODE turns by less than 0.01 rad)."""

    t: np.ndarray
    eigenvalues: np.ndarray
    ode_eigenvalues: np.ndarray
    eigenvalue_error: np.ndarray
    max_eigenvalue_error: float
    axis_angle: np.ndarray
    rate: np.ndarray
    ode_rate: np.ndarray
    rotation_error: float
    A: np.ndarray  # the ODE's A(t) (n, 3, 3)


def ode_moments(t, I0, A0, Adot0, lam, gamma, nu=0.0):
    """(A, I, L/M) of the ODE at the times t from the run's own I(0) (per unit mass):
    I_xi = A0^-1 I(0) A0^-T, so I(0) is matched exactly (a lattice's or a sample's own
    anisotropy is no error of the dynamics); I = A I_xi A^T and the angular momentum per
    unit mass sum m x cross v / M is the axial vector of A I_xi A'^T - A' I_xi A^T."""
    A, V = solve_affine(t, A0, Adot0, lam, gamma, nu)
    B = np.linalg.inv(A0)
    I_xi = B @ I0 @ B.T
    I = A @ I_xi @ np.swapaxes(A, -1, -2)
    S = A @ I_xi @ np.swapaxes(V, -1, -2)  # sum m x v^T / M
    Lm = S - np.swapaxes(S, -1, -2)  # (x v^T - v x^T): L_x = [1, 2], L_y = [2, 0], L_z = [0, 1]
    return A, I, np.stack([Lm[:, 1, 2], Lm[:, 2, 0], Lm[:, 0, 1]], -1)


def _axis_angles(vectors, ode_vectors, values, ode_values):
    """The largest angle between a measured principal axis and the ODE's, over the axes
    whose eigenvalue is apart from the others (in both) by more than DEGENERATE."""
    angles = np.full(values.shape[0], np.nan)
    for k in range(3):
        others = [j for j in range(3) if j != k]
        apart = np.all([np.abs(values[:, k] - values[:, j]) > DEGENERATE * values[:, k] for j in others], axis=0)
        apart &= np.all([np.abs(ode_values[:, k] - ode_values[:, j]) > DEGENERATE * ode_values[:, k]
                         for j in others], axis=0)
        cos = np.clip(np.abs(np.einsum("ni,ni->n", vectors[:, :, k], ode_vectors[:, :, k])), 0.0, 1.0)
        angle = np.where(apart, np.arccos(cos), np.nan)
        angles = np.where(np.isnan(angles), angle, np.fmax(angles, angle))
    return angles


def compare_affine(t, I, L, M, A0, Adot0, lam, gamma, nu=0.0):
    """A run's I(t) (per unit mass, (n, 3, 3)) and L(t) (total, (n, 3)), its rows from
    t = 0 on, against the affine ODE from A(0) = A0, A'(0) = Adot0 (the ODE's I started
    from the run's I(0): ode_moments)."""
    t = np.asarray(t, dtype=np.float64)
    A, I_ode, L_ode = ode_moments(t, I[0], A0, Adot0, lam, gamma, nu)
    values, vectors = np.linalg.eigh(I)
    ode_values, ode_vectors = np.linalg.eigh(I_ode)
    error = np.max(np.abs(values - ode_values) / ode_values, axis=1)
    rate, ode_rate = rotation_rate(I, L, M), rotation_rate(I_ode, L_ode * M, M)
    # the rotation angles: the rates integrated (trapezoid) over the run
    turn = np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)[:, None], axis=0)
    ode_turn = np.sum(0.5 * (ode_rate[1:] + ode_rate[:-1]) * np.diff(t)[:, None], axis=0)
    size = float(np.linalg.norm(ode_turn))
    rotation_error = float(turn @ ode_turn / size ** 2 - 1.0) if size > 0.01 else float("nan")
    return AffineComparison(t, values, ode_values, error, float(np.max(error)),
                            _axis_angles(vectors, ode_vectors, values, ode_values), rate, ode_rate,
                            rotation_error, A)


def deformed_density_error(x, m, rho, profile, A, r_max):
    """rms and max of the density's difference from the affine solution's,
    rho0(|A^-1 (x - X)|) / det A (X the centre of mass), as a fraction of its central
    density rho0(0) / det A, over the particles with |A^-1 (x - X)| < r_max: the
    equilibrium `profile` deformed by A (physics.polytrope's density_error, on the
    particles mapped back, xi = A^-1 (x - X), with densities rho det A)."""
    xi, scale = undeformed(x, m, rho, A)
    return density_error(xi, m, scale, profile, r_max)


def undeformed(x, m, rho, A):
    """(xi, rho det A): the particles mapped back by A about their centre of mass, and
    their densities as the undeformed star's (the radial plot of a deformed star)."""
    X = (m[:, None] * x).sum(axis=0) / m.sum()
    return (x - X) @ np.linalg.inv(A).T, rho * float(np.linalg.det(A))
