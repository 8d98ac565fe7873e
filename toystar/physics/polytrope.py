"""The polytropic toy star: the linear-gravity constant, the analytic profile, and
the initial ball of particles the course's ``mk_ini.py`` draws.

Conventions: ``../shared/DESIGN.md`` section 1.
"""

from math import gamma, pi

import numpy as np


def linear_gravity_constant(M, R, K, n):
    """lambda of the linear gravity a = -lambda x that holds a polytrope in equilibrium.

    lambda = 2K(1+n) pi^(-3/(2n)) [M Gamma(5/2+n) / (R^3 Gamma(1+n))]^(1/n) / R^2

    M: total mass, R: radius, K: polytropic constant, n: polytropic index.
    For the sheet's Table 1 (M=2, R=0.75, K=0.1, n=1) this is 2.01203286081606.
    """
    return (2.0 * K * (1.0 + n) * pi ** (-3.0 / (2.0 * n))
            * (M * gamma(2.5 + n) / (R ** 3 * gamma(1.0 + n))) ** (1.0 / n) / R ** 2)


def analytic_density(r, M, R, K, n, lam=None):
    """Equilibrium density rho(r) = [lambda/(2K(1+n)) (R^2 - r^2)]^n for r < R, 0 beyond.

    r: radii, array of shape (N,) or scalar. lam defaults to the formula's lambda.
    """
    if lam is None:
        lam = linear_gravity_constant(M, R, K, n)
    r = np.asarray(r, dtype=np.float64)
    base = lam / (2.0 * K * (1.0 + n)) * (R * R - r * r)
    return np.where(base > 0.0, np.maximum(base, 0.0) ** n, 0.0)


def sample_ball(N, R, M, seed):
    """N particles uniform in a ball of radius R, each of mass M/N, at rest.

    Drawn as the course's mk_ini.py draws them: phi ~ U(0, 2pi), cos(theta) ~ U(-1, 1),
    u ~ U(0, 1), r = R u^(1/3). Returns (x, v, m) of shapes (N, 3), (N, 3), (N,).
    """
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0.0, 2.0 * pi, N)
    cos_theta = rng.uniform(-1.0, 1.0, N)
    r = R * np.cbrt(rng.uniform(0.0, 1.0, N))
    sin_theta = np.sqrt(1.0 - cos_theta ** 2)
    x = np.empty((N, 3))
    x[:, 0] = r * sin_theta * np.cos(phi)
    x[:, 1] = r * sin_theta * np.sin(phi)
    x[:, 2] = r * cos_theta
    return x, np.zeros((N, 3)), np.full(N, M / N)
