"""The bench's honest baseline: the sheet's production run as a student who knows numba
writes it. One parallel loop over i (``prange``), an inner loop over all j, the cubic
spline and the pressure term inline; leapfrog (kick-drift-kick) with the damping
folded into the kick. No neighbour search, no outputs: O(N^2) work done competently,
which is what toystar's speed is measured against (``toystar bench``).

The physics is toystar's: eq. (1) with the particle itself, p = K rho^2 (n = 1),
eq. (2) with H = h, a = -lambda x, a = -nu v, so the run ends with the same interior
density error within the chaos band of the production run (the bench prints both).
"""

from math import exp, pi, sqrt

import numpy as np
from numba import njit, prange


@njit(parallel=True, fastmath=True, cache=True)
def _density(x, m, h, K, rho, p):
    n = x.shape[0]
    sigma = 8.0 / (pi * h * h * h)
    for i in prange(n):
        s = 0.0
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            q = sqrt(dx * dx + dy * dy + dz * dz) / h
            if q <= 0.5:
                s += m[j] * sigma * (6.0 * q * q * q - 6.0 * q * q + 1.0)
            elif q < 1.0:
                s += m[j] * 2.0 * sigma * (1.0 - q) ** 3
        rho[i] = s
        p[i] = K * s * s


@njit(parallel=True, fastmath=True, cache=True)
def _acceleration(x, m, h, rho, p, lam, a):
    n = x.shape[0]
    sigma = 8.0 / (pi * h * h * h)
    for i in prange(n):
        ax = ay = az = 0.0
        fi = p[i] / (rho[i] * rho[i])
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            r = sqrt(dx * dx + dy * dy + dz * dz)
            q = r / h
            if q <= 0.0 or q >= 1.0:
                continue
            if q <= 0.5:
                dwdr = 6.0 * sigma / h * (3.0 * q * q - 2.0 * q)
            else:
                dwdr = -6.0 * sigma / h * (1.0 - q) ** 2
            f = -m[j] * (fi + p[j] / (rho[j] * rho[j])) * dwdr / r
            ax += f * dx
            ay += f * dy
            az += f * dz
        a[i, 0] = ax - lam * x[i, 0]
        a[i, 1] = ay - lam * x[i, 1]
        a[i, 2] = az - lam * x[i, 2]


@njit(parallel=True, fastmath=True, cache=True)
def _kick(v, a, decay, weight):
    for i in prange(v.shape[0]):
        for d in range(3):
            v[i, d] = decay * v[i, d] + weight * a[i, d]


def production_run(x, v, m, h, K, lam, nu, dt, steps):
    """`steps` leapfrog steps from (x, v); returns (x, v, rho) at the end."""
    x, v = x.copy(), v.copy()
    n = x.shape[0]
    rho, p, a = np.empty(n), np.empty(n), np.empty((n, 3))
    decay = exp(-0.5 * nu * dt)  # the exact kick of v' = a - nu v over dt/2
    weight = (1.0 - decay) / nu if nu > 0 else 0.5 * dt
    _density(x, m, h, K, rho, p)
    _acceleration(x, m, h, rho, p, lam, a)
    for _ in range(steps):
        _kick(v, a, decay, weight)
        x += dt * v
        _density(x, m, h, K, rho, p)
        _acceleration(x, m, h, rho, p, lam, a)
        _kick(v, a, decay, weight)
    return x, v, rho
