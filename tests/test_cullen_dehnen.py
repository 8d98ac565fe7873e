"""The Cullen & Dehnen (2010) switch's parts (toystar/physics/cullen_dehnen.py, viscosity
switch = "cullen-dehnen"): the velocity gradient it reads, and the law of alpha_i."""

from math import exp

import numpy as np
import pytest

from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.neighbours.velocities import gather_velocities
from toystar.neighbours.verlet import VerletList
from toystar.physics import KERNELS
from toystar.physics.balsara import VELOCITY_DERIVATIVES
from toystar.physics.cullen_dehnen import SWITCHED_VISCOSITY, VELOCITY_GRADIENT, update_alpha
from toystar.physics.polytrope import sample_ball
from toystar.physics.sph import DENSITY, PRESSURE_FORCE


def ball_moving_with(B, terms):
    """A random ball (N = 2000, H = 0.25; its surface is a quarter of it) moving with the
    affine velocity v = B x, its density pass with `terms` run: (P, |x|) in the list's
    cell order."""
    x, _, m = sample_ball(2000, 0.75, 2.0, 5)
    nl = VerletList(0.0)
    nl.update(x, np.full(len(m), 0.25), m)
    every = (DENSITY, VELOCITY_GRADIENT, VELOCITY_DERIVATIVES, PRESSURE_FORCE, SWITCHED_VISCOSITY)
    P = empty_particles(every, len(m),
                        {"kernel": KERNELS["cubic_spline"], "K": 0.1, "gamma": 2.0, "alpha": 1.0, "beta": 2.0})
    P = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
    gather_velocities(nl.perm, x @ B.T, P.vx, P.vy, P.vz, P.avx, P.avy, P.avz)
    P.div_v_before[:] = 0.0
    pair_pass((DENSITY,) + terms, P)(P, nl)
    return P, np.linalg.norm(x[nl.perm], axis=1)


QUADRUPOLE = np.diag([0.2, -0.1, -0.1])  # an incompressible shear, as the quadrupole mode's


@pytest.mark.slow
def test_the_gradient_of_an_affine_flow_is_exact_to_the_surface():
    """v = B x: the corrected estimate E T^-1 gives div v = tr B at every particle, the
    surface's too, to round-off; so the quadrupole's shear (B traceless) has xi = 0
    and a compression (B = -1) xi = 1."""
    P, _ = ball_moving_with(QUADRUPOLE, (VELOCITY_GRADIENT,))
    assert np.max(np.abs(P.div_v)) < 1e-12 and np.max(P.shear_limiter) < 1e-12
    P, _ = ball_moving_with(-np.eye(3), (VELOCITY_GRADIENT,))
    assert np.max(np.abs(P.div_v + 3.0)) < 1e-12 and np.min(P.shear_limiter) > 1.0 - 1e-12


@pytest.mark.slow
def test_the_plain_estimate_is_off_at_the_surface():
    """The contrast, why the switch takes the corrected estimate: the plain SPH div v that
    the Balsara switch reads, of the same traceless shear, is of the order of the shear
    itself at the surface (its first-order error tr(B (T/rho - 1)), half a
    neighbourhood missing)."""
    P, r = ball_moving_with(QUADRUPOLE, (VELOCITY_DERIVATIVES,))
    assert np.median(np.abs(P.div_v[r > 0.6])) > 0.1 * 0.2


def test_alpha_rises_at_once_and_decays_on_its_time_scale():
    """A particle whose div v falls by d over dt takes alpha_loc = alpha_max S/(S + c^2),
    S = H^2 xi d/dt, at once; with div v steady it decays towards 0 as
    exp(-t/tau), tau = H/(2 l c), and a diverging flow (div v rising) raises nothing."""
    perm, c, inv_h, xi = np.array([0]), np.array([0.5]), np.array([1.0 / 0.2]), np.array([1.0])
    alpha, before = np.zeros(1), np.array([0.0])
    dt, drop, l = 0.01, 0.05, 0.05
    update_alpha(perm, np.array([-drop]), xi, c, inv_h, before, alpha, 1.5, l, dt)
    S = 0.2 ** 2 * drop / dt
    assert alpha[0] == pytest.approx(1.5 * S / (S + 0.25), rel=1e-14) and before[0] == -drop
    start = alpha[0]
    for _ in range(100):  # steady div v: 1 time unit of decay
        update_alpha(perm, np.array([-drop]), xi, c, inv_h, before, alpha, 1.5, l, dt)
    tau = 0.2 / (2 * l * 0.5)
    assert alpha[0] == pytest.approx(start * exp(-1.0 / tau), rel=1e-12)
    update_alpha(perm, np.array([1.0]), xi, c, inv_h, before, alpha, 1.5, l, dt)
    assert alpha[0] < start * exp(-1.0 / tau)
