"""Diagnostics of a state: energies (DESIGN.md section 1), centre of mass, momentum,
radii, and the density error against the analytic polytrope."""

import numpy as np
from numba import njit, prange

from toystar.neighbours import PARALLEL_MIN_PARTICLES
from toystar.polytrope import analytic_density


@njit(cache=True)
def _first_non_finite_serial(x, v, a):
    for i in range(x.shape[0]):
        s = 0.0
        for d in range(3):
            s += x[i, d] * 0.0 + v[i, d] * 0.0 + a[i, d] * 0.0  # NaN/Inf survive * 0
        if s != 0.0:
            return i
    return -1


@njit(parallel=True, cache=True)
def _first_non_finite_parallel(x, v, a):
    n = x.shape[0]
    bad = np.full(n, False)
    for i in prange(n):
        s = 0.0
        for d in range(3):
            s += x[i, d] * 0.0 + v[i, d] * 0.0 + a[i, d] * 0.0
        bad[i] = s != 0.0
    for i in range(n):
        if bad[i]:
            return i
    return -1


def first_non_finite(x, v, a):
    """Index of the first particle with a NaN or Inf in x, v or a, or -1 if none
    (serial below PARALLEL_MIN_PARTICLES, where a parallel launch costs more than the check)."""
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        return _first_non_finite_parallel(x, v, a)
    return _first_non_finite_serial(x, v, a)


@njit(cache=True)
def _mass_moments(x, v, m):
    """One serial pass (a fixed summation order, so any thread count gives the same
    figures): centre of mass (3,), momentum (3,), kinetic energy, and a second pass
    for the largest distance from the centre of mass."""
    mass = mx = my = mz = px = py = pz = kinetic = 0.0
    for i in range(x.shape[0]):
        mass += m[i]
        mx += m[i] * x[i, 0]
        my += m[i] * x[i, 1]
        mz += m[i] * x[i, 2]
        px += m[i] * v[i, 0]
        py += m[i] * v[i, 1]
        pz += m[i] * v[i, 2]
        kinetic += 0.5 * m[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    cx, cy, cz = mx / mass, my / mass, mz / mass
    outer2 = 0.0
    for i in range(x.shape[0]):
        outer2 = max(outer2, (x[i, 0] - cx) ** 2 + (x[i, 1] - cy) ** 2 + (x[i, 2] - cz) ** 2)
    return np.array([cx, cy, cz]), np.array([px, py, pz]), kinetic, np.sqrt(outer2)


def energies(state, effects, kinetic=None):
    """{'kinetic', 'internal', 'potential', 'total'}: E = sum m v^2/2 + sum m u + sum m lambda r^2/2.
    `kinetic` may be passed in when the caller already has it (from moments)."""
    if kinetic is None:
        kinetic = _mass_moments(state.x, state.v, state.m)[2]
    e = {"kinetic": float(kinetic),
         "internal": 0.0, "potential": 0.0}
    for effect in effects:
        for key, value in effect.energies(state).items():
            e[key] += value
    e["total"] = e["kinetic"] + e["internal"] + e["potential"]
    return e


def moments(state, with_kinetic=False):
    """Centre of mass (3,), total momentum (3,), outer radius (the largest distance of a
    particle from the centre of mass), and with_kinetic the kinetic energy too."""
    com, momentum, kinetic, outer = _mass_moments(state.x, state.v, state.m)
    if with_kinetic:
        return com, momentum, float(outer), kinetic
    return com, momentum, float(outer)


def density_error(x, rho, star, lam, r_max):
    """rms and max of (rho_i - rho_analytic(r_i)) / rho_analytic(0) over particles with
    r_i < r_max (r from the origin, the centre of the linear gravity)."""
    r = np.sqrt(np.sum(x ** 2, axis=1))
    inside = r < r_max
    if not np.any(inside):
        return float("nan"), float("nan")
    args = (star["M"], star["R"], star["K"], star["n"], lam)
    rho_c = float(analytic_density(0.0, *args))
    err = (rho[inside] - analytic_density(r[inside], *args)) / rho_c
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
