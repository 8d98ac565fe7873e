"""Diagnostics of a state: energies (docs/physics.md §8), centre of mass, momentum,
radii, the second-moment tensor and angular momentum, and the density error against an
analytic equilibrium."""

import numpy as np
from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES

# in parallel (from PARALLEL_MIN_PARTICLES on) the sums run over fixed chunks of
# particles whose partial sums are added in chunk order: the same figures on any
# number of threads
SUM_CHUNK = 4096


@njit(cache=True)
def _moment_rows(x, v, m, lo, hi, out):
    for i in range(lo, hi):
        out[0] += m[i]
        out[1] += m[i] * x[i, 0]
        out[2] += m[i] * x[i, 1]
        out[3] += m[i] * x[i, 2]
        out[4] += m[i] * v[i, 0]
        out[5] += m[i] * v[i, 1]
        out[6] += m[i] * v[i, 2]
        out[7] += 0.5 * m[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])


@njit(cache=True)
def _radii_rows(x, m, cx, cy, cz, lo, hi):
    """The largest squared distance from (cx, cy, cz), and sum m d^2."""
    outer2 = 0.0
    md2 = 0.0
    for i in range(lo, hi):
        d2 = (x[i, 0] - cx) ** 2 + (x[i, 1] - cy) ** 2 + (x[i, 2] - cz) ** 2
        outer2 = max(outer2, d2)
        md2 += m[i] * d2
    return outer2, md2


@njit(cache=True)
def _chunk(c, n):
    return c * SUM_CHUNK, min(n, (c + 1) * SUM_CHUNK)


@njit(cache=True)
def _mass_moments_serial(x, v, m):
    n = x.shape[0]
    total = np.zeros(8)
    _moment_rows(x, v, m, 0, n, total)
    com = total[1:4] / total[0]
    outer2, md2 = _radii_rows(x, m, com[0], com[1], com[2], 0, n)
    return com, total[4:7].copy(), total[7], np.sqrt(outer2), np.sqrt(md2 / total[0])


@njit(parallel=True, cache=True)
def _mass_moments_parallel(x, v, m):
    n = x.shape[0]
    nchunks = (n + SUM_CHUNK - 1) // SUM_CHUNK
    partial = np.zeros((nchunks, 8))
    for c in prange(nchunks):
        _moment_rows(x, v, m, *_chunk(c, n), partial[c])
    total = _ordered_sum(partial)
    cx, cy, cz = total[1] / total[0], total[2] / total[0], total[3] / total[0]
    outer2 = np.zeros(nchunks)
    md2 = np.zeros(nchunks)
    for c in prange(nchunks):
        outer2[c], md2[c] = _radii_rows(x, m, cx, cy, cz, *_chunk(c, n))
    md2_total = 0.0
    for c in range(nchunks):  # in chunk order: the same figure on any number of threads
        md2_total += md2[c]
    return np.array([cx, cy, cz]), total[4:7].copy(), total[7], np.sqrt(outer2.max()), np.sqrt(md2_total / total[0])


@njit(cache=True)
def _ordered_sum(partial):
    total = np.zeros(partial.shape[1])
    for c in range(partial.shape[0]):
        total += partial[c]
    return total


def _mass_moments(x, v, m):
    """Centre of mass (3,), momentum (3,), kinetic energy, and (a second pass) the largest
    and the mass-weighted rms distance from the centre of mass."""
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        return _mass_moments_parallel(x, v, m)
    return _mass_moments_serial(x, v, m)


def energies(state, effects, kinetic=None):
    """{'kinetic', the effects' terms..., 'total'}: the kinetic energy sum m v^2/2, then
    every term the scene's effects report (internal sum m u from pressure, potential
    sum m lambda r^2/2 from linear gravity, ...: an open set), and their sum. `kinetic`
    may be passed in when the caller already has it (from moments)."""
    if kinetic is None:
        kinetic = _mass_moments(state.x, state.v, state.m)[2]
    e = {"kinetic": float(kinetic)}
    for effect in effects:
        for key, value in effect.energies(state).items():
            e[key] = e.get(key, 0.0) + value
    e["total"] = sum(e.values())
    return e


def moments(state, with_kinetic=False):
    """Centre of mass (3,), total momentum (3,), outer radius (the largest distance of a
    particle from the centre of mass), and with_kinetic the kinetic energy and the rms
    radius (as rms_radius) too."""
    com, momentum, kinetic, outer, rms = _mass_moments(state.x, state.v, state.m)
    if with_kinetic:
        return com, momentum, float(outer), kinetic, float(rms)
    return com, momentum, float(outer)


def rms_radius(x, m, centre):
    """The mass-weighted rms distance sqrt(sum m |x - centre|^2 / sum m) of the particles
    from `centre` (3,): the size of the star that the breathing mode's R(t) scales
    (docs/physics.md), one figure of all particles, unlike the outer radius of one."""
    with np.errstate(over="ignore", invalid="ignore"):  # a run blowing up records inf or nan, as for the others
        d = x - centre
        # numpy's pairwise sum in a fixed order: the same figure on any number of threads
        return float(np.sqrt(np.sum(m * np.einsum("ij,ij->i", d, d)) / np.sum(m)))


@njit(cache=True)
def _second_moment_rows(x, v, m, centre, drift):
    """sum m d d^T (xx, yy, zz, xy, xz, yz) and sum m d x u, with d = x - centre and
    u = v - drift: one serial pass (the same figures on any number of threads)."""
    out = np.zeros(9)
    for i in range(x.shape[0]):
        dx, dy, dz = x[i, 0] - centre[0], x[i, 1] - centre[1], x[i, 2] - centre[2]
        ux, uy, uz = v[i, 0] - drift[0], v[i, 1] - drift[1], v[i, 2] - drift[2]
        mi = m[i]
        out[0] += mi * dx * dx
        out[1] += mi * dy * dy
        out[2] += mi * dz * dz
        out[3] += mi * dx * dy
        out[4] += mi * dx * dz
        out[5] += mi * dy * dz
        out[6] += mi * (dy * uz - dz * uy)
        out[7] += mi * (dz * ux - dx * uz)
        out[8] += mi * (dx * uy - dy * ux)
    return out


def second_moments(x, v, m, com=None, momentum=None):
    """{Ixx, Iyy, Izz, Ixy, Ixz, Iyz, Lx, Ly, Lz}: the second-moment tensor
    I = sum m d d^T / M per unit mass and the angular momentum L = sum m d x (v - V),
    both about the centre of mass (d = x - X, V the centre-of-mass velocity). An affine
    star has I = A I_xi A^T (analysis.affine); L is conserved under linear gravity."""
    if com is None or momentum is None:  # (the caller's, where it has them: a pass less)
        com, momentum = _mass_moments(x, v, m)[:2]
    M = float(np.sum(m))
    s = _second_moment_rows(x, v, m, com, momentum / M)
    names = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
    return {**{k: float(s[j]) / M for j, k in enumerate(names)}, "Lx": float(s[6]), "Ly": float(s[7]),
            "Lz": float(s[8])}


def density_residuals(x, m, rho, profile, r_max):
    """(rho_i - rho_analytic(r_i)) / rho_analytic(0) of the particles with r_i < r_max,
    against an equilibrium `profile` (physics.polytrope: the toy star's, the Lane-Emden
    star's), r from the profile's centre (the origin of a linear gravity, the centre of
    mass of a self-gravitating star)."""
    r = np.sqrt(np.sum((x - profile.centre(x, m)) ** 2, axis=1))
    inside = r < r_max
    return (rho[inside] - profile.density(r[inside])) / profile.central_density


def density_error(x, m, rho, profile, r_max):
    """rms and max of |density_residuals| (NaN where no particle is inside r_max)."""
    err = density_residuals(x, m, rho, profile, r_max)
    if err.size == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
