"""The polytropic equation of state: p = K rho^gamma, gamma = 1 + 1/n, sound speed
c = sqrt(gamma p / rho), specific internal energy u = K rho^(gamma-1) / (gamma - 1)."""

from math import sqrt

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def polytrope(rho, K, gamma):
    """p = K rho^gamma and c = sqrt(gamma p / rho)."""
    # rho * rho for the sheet's n = 1: pow() costs as much as a whole pair sum
    p = K * rho * rho if gamma == 2.0 else K * rho ** gamma
    return p, sqrt(gamma * p / rho)


@njit(parallel=True, cache=True)
def equation_of_state(rho, K, gamma, p, c):
    """p and c (N,) of the densities rho (N,)."""
    for i in prange(rho.shape[0]):
        p[i], c[i] = polytrope(rho[i], K, gamma)


def internal_energy(rho, K, gamma):
    """u = K rho^(gamma - 1) / (gamma - 1) per unit mass, of the densities rho (N,)."""
    return K * np.asarray(rho) ** (gamma - 1.0) / (gamma - 1.0)
