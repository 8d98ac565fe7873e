"""Particles placed on an analytic equilibrium profile (the toy star's
rho_c (1 - r^2/R^2)^n, the Lane-Emden star's; physics.polytrope) instead of the mk_ini
ball: a random sample of it, or a stretch-mapped lattice (Herant 1994; Rosswog 2009,
New Astron. Rev. 53, 78), so that a run can start in equilibrium, or, stretched by a
factor, in the breathing mode (docs/physics.md, "The breathing mode").

Both map a uniform distribution in a ball radially so that each particle's enclosed
mass fraction is kept: a particle at mass fraction u of the uniform ball (u = s^3 at
radius sR) goes to the radius r = R F^{-1}(u), where F(s) is the profile's enclosed
mass fraction inside sR. The masses are equal, M/N.
"""

from math import pi

import numpy as np

# the mass fraction F(s) is tabulated on this many radii and inverted by interpolation:
# its error (trapezoid rule on rho(sR) s^2, smooth for the toy star with n >= 1) is
# below 1e-9, far below the 1/N of one particle's mass
_TABLE = 200001


def mass_fraction_table(profile):
    """(s, F(s)) on [0, 1]: F(s) = int_0^s rho(tR) t^2 dt / int_0^1 (same), the mass
    fraction inside r = sR of `profile` (.density(r), .radius R). Arrays of shape (_TABLE,)."""
    s = np.linspace(0.0, 1.0, _TABLE)
    f = profile.density(s * profile.radius) * s * s
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(s))))
    return s, cum / cum[-1]


def profile_radius(u, profile):
    """The radius inside which `profile` holds the mass fraction u (array in [0, 1]):
    the inverse of F, by interpolation of its table."""
    s, F = mass_fraction_table(profile)
    return profile.radius * np.interp(u, F, s)


def _isotropic(r, cos_theta, phi):
    x = np.empty((len(r), 3))
    sin_theta = np.sqrt(1.0 - cos_theta ** 2)
    x[:, 0] = r * sin_theta * np.cos(phi)
    x[:, 1] = r * sin_theta * np.sin(phi)
    x[:, 2] = r * cos_theta
    return x


def sample_profile(N, profile, M, seed):
    """N particles drawn at random from `profile` (.density(r), .radius R), each of mass
    M/N, at rest, centred on the origin: the draws of the mk_ini ball (phi, cos(theta),
    u from the same generator in the same order), with r = R F^{-1}(u) in place of
    R u^(1/3). Returns (x, v, m) of shapes (N, 3), (N, 3), (N,)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0.0, 2.0 * pi, N)
    cos_theta = rng.uniform(-1.0, 1.0, N)
    u = rng.uniform(0.0, 1.0, N)
    return _isotropic(profile_radius(u, profile), cos_theta, phi), np.zeros((N, 3)), np.full(N, M / N)


def fcc_ball(N):
    """The N points of a face-centred cubic lattice (integer points with an even
    coordinate sum) nearest the origin, the origin included, with their radii; the
    lattice constant is 2 in these units. Every shell (points of equal radius) is
    taken whole except the outermost, of which a fixed pseudo-random subset is taken
    (a subset in lattice order would be one side of the shell, and shift the centre of
    mass), so the result is deterministic."""
    # an fcc point fills a volume of 2 (4 per cube of side 2): a ball of N of them has
    # radius (3N/(2 pi))^(1/3); take a margin of 2 lattice spacings
    reach = int(np.ceil((3.0 * N / (2.0 * pi)) ** (1.0 / 3.0))) + 3
    g = np.arange(-reach, reach + 1)
    i, j, k = np.meshgrid(g, g, g, indexing="ij")
    even = (i + j + k) % 2 == 0
    p = np.stack([i[even], j[even], k[even]], axis=1).astype(np.float64)
    r2 = np.sum(p * p, axis=1).astype(np.int64)  # exact integers: ties are exact
    shuffle = np.random.default_rng(0).permutation(len(r2))
    order = np.lexsort((shuffle, r2))[:N]
    return p[order], np.sqrt(r2[order].astype(np.float64))


def lattice_profile(N, profile, M):
    """N particles on a stretch-mapped fcc lattice: the N lattice points nearest the
    origin, each moved along its radius to where `profile` (.density(r), .radius R,
    centred on the origin) encloses the mass fraction u = (r/r_N)^3 that the uniform lattice holds inside the
    point's radius r (r_N: the radius of the ball of N lattice cells), each of mass M/N,
    at rest. The few outermost points beyond r_N (the lattice ball's rim is not round)
    are pulled in to u = 1 - (what is left of one particle's mass)/2.

    The continuous fraction (r/r_N)^3, not a particle count, is what keeps the centre
    right: a count gives the first shell of 12 points a mass fraction of 7/N where the
    lattice's own volume holds 5.9, and pushes it out, 12 % below the profile's central
    density at N = 1000. Deterministic. Returns (x, v, m) of shapes (N, 3), (N, 3), (N,)."""
    p, r = fcc_ball(N)
    r_N = (3.0 * N / (2.0 * pi)) ** (1.0 / 3.0)  # an fcc point fills a volume of 2
    u = np.minimum((r / r_N) ** 3, 1.0 - 0.5 / N)
    scale = np.divide(profile_radius(u, profile), r, out=np.zeros(N), where=r > 0.0)
    return p * scale[:, None], np.zeros((N, 3)), np.full(N, M / N)
