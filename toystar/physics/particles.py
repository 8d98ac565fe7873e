"""The particle data the pair terms read: one container of arrays, in the neighbour
list's cell order (numba sees a named tuple, so a term reads ``P.m[j]``).

x, y, z        positions (N,)
m              masses (N,)
inv_h          1/H of each particle's support radius H (N,)
rho, p, c      density, pressure, sound speed (N,): written by the density loop
pressure_factor  p / rho^2 (N,): the factor of eq. (2), written by the density loop
kernel         the kernel's id (toystar.physics.KERNELS)
K, gamma       the equation of state p = K rho^gamma
vx, vy, vz     velocities (N,; empty (0,) unless the scene has viscosity)
avx, avy, avz  the viscous part of the acceleration (N,; empty unless viscosity):
               written by the viscosity term, for its energy budget
alpha, beta    the artificial viscosity's parameters (0 without viscosity)

A new pair term that needs another per-particle quantity adds a field here.
"""

from collections import namedtuple

import numpy as np

Particles = namedtuple("Particles", "x y z m inv_h rho p c pressure_factor kernel K gamma "
                       "vx vy vz avx avy avz alpha beta")


def empty_particles(n, kernel, K, gamma, alpha=0.0, beta=0.0, viscous=False):
    """A container of N particles with every array allocated (float64); the viscosity's
    arrays only when `viscous` (a scene without it carries six empty arrays)."""
    arrays = [np.empty(n) for _ in range(9)]
    velocities = [np.empty(n if viscous else 0) for _ in range(6)]
    return Particles(*arrays, np.int64(kernel), float(K), float(gamma), *velocities, float(alpha), float(beta))
