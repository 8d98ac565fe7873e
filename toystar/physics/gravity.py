"""Newtonian gravity of particles softened by the SPH kernel: the O(N^2) direct sum.

This is the reference the Barnes-Hut tree (pytreegrav, ``effects/self_gravity.py``) is
measured against, and the ``method = "direct"`` of the self-gravity effect.

Each particle's mass is spread as the cubic-spline kernel of support radius h (the
SPH kernel, ``kernels.kernel_w``), the convention pytreegrav and GADGET use; a pair
uses h = max(h_i, h_j), so the force is antisymmetric and the gradient of the pair
potential: momentum and energy are conserved. With q = r/h, the mass fraction inside
r is 4 pi integral_0^r W r'^2 dr', and
    a_i = -G sum_j m_j g(r_ij, h) (x_i - x_j),   g = M(<r)/(m r^3) (1/r^3 for r >= h)
    phi_i = G sum_{j != i} m_j f(r_ij, h),        f = -1/r for r >= h.
"""

import numpy as np
from numba import njit, prange


@njit(cache=True)
def softened_force_factor(r, h):
    """g(r, h) = (fraction of a kernel's mass within r) / r^3."""
    if r >= h:
        return 1.0 / (r * r * r)
    q = r / h
    h3 = h * h * h
    if q <= 0.5:
        return (32.0 / 3.0 + q * q * (-38.4 + 32.0 * q)) / h3
    return (64.0 / 3.0 - 48.0 * q + 38.4 * q * q - 32.0 / 3.0 * q * q * q - 1.0 / (15.0 * q * q * q)) / h3


@njit(cache=True)
def softened_potential(r, h):
    """f(r, h): the potential of a unit kernel mass at distance r (-1/r beyond h)."""
    if r >= h:
        return -1.0 / r
    q = r / h
    if q <= 0.5:
        return (-2.8 + q * q * (16.0 / 3.0 + q * q * (6.4 * q - 9.6))) / h
    return (-3.2 + 1.0 / (15.0 * q) + q * q * (32.0 / 3.0 + q * (-16.0 + q * (9.6 - 32.0 / 15.0 * q)))) / h


@njit(cache=True)
def _separation(x, i, j):
    """x_i - x_j and its length."""
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    dz = x[i, 2] - x[j, 2]
    return dx, dy, dz, (dx * dx + dy * dy + dz * dz) ** 0.5


@njit(parallel=True, cache=True)
def acceleration_direct(x, m, h, G, a):
    """a[i] += the softened gravity of all other particles, summed over j in order (each
    thread writes only its own rows)."""
    n = x.shape[0]
    for i in prange(n):
        ax = ay = az = 0.0
        for j in range(n):
            dx, dy, dz, r = _separation(x, i, j)
            if r == 0.0:  # the particle itself (or one on top of it): no force, no potential
                continue
            g = m[j] * softened_force_factor(r, max(h[i], h[j]))
            ax -= g * dx
            ay -= g * dy
            az -= g * dz
        a[i, 0] += G * ax
        a[i, 1] += G * ay
        a[i, 2] += G * az


@njit(parallel=True, cache=True)
def potential_direct(x, m, h, G):
    """phi_i, the softened potential at each particle of all the others (N,)."""
    n = x.shape[0]
    phi = np.zeros(n)
    for i in prange(n):
        total = 0.0
        for j in range(n):
            dx, dy, dz, r = _separation(x, i, j)
            if r == 0.0:  # the particle itself (or one on top of it): no force, no potential
                continue
            total += m[j] * softened_potential(r, max(h[i], h[j]))
        phi[i] = G * total
    return phi
