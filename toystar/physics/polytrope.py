"""The polytropic toy star: the linear-gravity constant, the analytic profiles (the toy
star's and the self-gravitating Lane-Emden star's), and the initial ball of particles
the course's ``mk_ini.py`` draws.

Conventions: docs/physics.md §5, §6 and §12.
"""

from functools import lru_cache
from math import gamma, pi, sqrt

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


# -- equilibrium profiles: what a relaxed star's density is compared with ------------------

@lru_cache(maxsize=16)
def lane_emden(n):
    """The Lane-Emden function theta_n(xi): theta'' + 2 theta'/xi + theta^n = 0,
    theta(0) = 1, theta'(0) = 0, up to its first zero xi_1.

    Returns (xi, theta, xi_1, -theta'(xi_1)) with xi, theta arrays for interpolation.
    n = 1 is exact (theta = sin(xi)/xi, xi_1 = pi, -theta'(xi_1) = 1/pi); other
    0 < n < 5 are integrated with RK4 (step 1e-3, from the series
    1 - xi^2/6 + n xi^4/120 at xi = 1e-3): xi_1 to about 1e-9. Beyond xi = 10 the
    step grows as 1e-4 xi (theta varies on the scale xi there): xi_1 ~ 17/(5 - n) of an n
    near 5 costs about 1e4 ln(xi_1/10) steps instead of 1e3 xi_1 (n = 4.9999: 1e5 steps,
    not 1.7e8 and 11 GB). n >= 5 has no zero.
    """
    if not 0.0 < n < 5.0:
        raise ValueError(f"the Lane-Emden function of n = {n:g} has no surface (0 < n < 5)")
    if n == 1.0:
        xi = np.linspace(0.0, pi, 4001)
        theta = np.sinc(xi / pi)
        return xi, theta, pi, 1.0 / pi

    def rhs(x, y, d):
        return d, -max(y, 0.0) ** n - 2.0 * d / x

    step = 1e-3
    x = step
    y, d = 1.0 - x * x / 6.0 + n * x ** 4 / 120.0, -x / 3.0 + n * x ** 3 / 30.0
    xs, ys = [0.0, x], [1.0, y]
    while y > 0.0:
        k1 = rhs(x, y, d)
        k2 = rhs(x + step / 2, y + step / 2 * k1[0], d + step / 2 * k1[1])
        k3 = rhs(x + step / 2, y + step / 2 * k2[0], d + step / 2 * k2[1])
        k4 = rhs(x + step, y + step * k3[0], d + step * k3[1])
        y_new = y + step / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        d_new = d + step / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if y_new <= 0.0:  # the zero inside this step, linearly
            frac = y / (y - y_new)
            xi_1 = x + frac * step
            xs.append(xi_1)
            ys.append(0.0)
            return np.array(xs), np.array(ys), xi_1, -(d + frac * (d_new - d))
        x, y, d = x + step, y_new, d_new
        xs.append(x)
        ys.append(y)
        step = max(1e-3, 1e-4 * x)  # (1e-3 up to xi = 10: every n below about 3.5 as before)
    raise AssertionError("unreachable")


def self_gravity_constant(M, R, K, n):
    """G that holds a self-gravitating polytrope of mass M and radius R in equilibrium
    (0 < n < 5): a = R/xi_1, rho_c = M/(4 pi a^3 xi_1^2 |theta'(xi_1)|),
    G = (n+1) K rho_c^(1/n - 1) / (4 pi a^2). For n = 1: G = pi K / (2 R^2)."""
    _, _, xi_1, slope = lane_emden(n)
    a = R / xi_1
    rho_c = M / (4.0 * pi * a ** 3 * xi_1 ** 2 * slope)
    return (n + 1.0) * K * rho_c ** (1.0 / n - 1.0) / (4.0 * pi * a * a)


class ToyStarProfile:
    """The toy star's equilibrium under linear gravity a = -lambda x, centred on the
    origin: rho(r) = [lambda/(2K(1+n)) (R^2 - r^2)]^n."""

    label = "analytic [λ(R² − r²)/(2K(1+n))]ⁿ"

    def __init__(self, star, lam):
        self.star, self.lam = star, lam
        self.radius = star["R"]
        self.central_density = float(self.density(0.0))
        self.note = f"λ = {lam:.6g}"

    def density(self, r):
        s = self.star
        return analytic_density(r, s["M"], s["R"], s["K"], s["n"], self.lam)

    def centre(self, x, m):
        """The centre of the equilibrium: the origin, where the linear gravity points."""
        return np.zeros(3)


class LaneEmdenProfile:
    """The self-gravitating polytrope of mass M, p = K rho^(1+1/n), gravitational
    constant G: rho(r) = rho_c theta_n(r/a)^n with a^2 = (n+1) K rho_c^(1/n-1) / (4 pi G),
    radius R = a xi_1 and M = 4 pi a^3 rho_c xi_1^2 |theta'(xi_1)|, centred on the centre
    of mass. For n = 1: rho = rho_c sin(xi)/xi, R = pi sqrt(K/(2 pi G)), rho_c = pi M/(4 R^3).
    [star] R plays no part (the radius follows from M, K, n and G) except for n = 3,
    where M does not fix rho_c and the radius is [star] R.
    """

    def __init__(self, star, G):
        n, K, M = star["n"], star["K"], star["M"]
        self.star, self.G = star, G
        self._xi, self._theta, xi_1, slope = lane_emden(n)
        if n == 3.0:  # the mass does not fix rho_c (only K and G fix M): the radius does
            self.scale = star["R"] / xi_1
            self.central_density = M / (4.0 * pi * self.scale ** 3 * xi_1 ** 2 * slope)
        else:
            c = sqrt((n + 1.0) * K / (4.0 * pi * G))  # a = c rho_c^((1-n)/(2n))
            self.central_density = (M / (4.0 * pi * xi_1 ** 2 * slope * c ** 3)) ** (2.0 * n / (3.0 - n))
            self.scale = c * self.central_density ** ((1.0 - n) / (2.0 * n))
        self.radius = self.scale * xi_1
        self.label = "Lane–Emden ρ_c sin ξ/ξ" if n == 1.0 else f"Lane–Emden ρ_c θₙ(ξ)ⁿ, n = {n:g}"
        self.note = f"G = {G:g}, R = {self.radius:.4g}"

    def density(self, r):
        xi = np.asarray(r, dtype=np.float64) / self.scale
        theta = np.interp(xi, self._xi, self._theta, right=0.0)
        return self.central_density * theta ** self.star["n"]

    def centre(self, x, m):
        """The centre of mass: a self-gravitating star has no fixed centre."""
        return (m[:, None] * x).sum(axis=0) / m.sum() if m.size else np.zeros(3)
