"""The Balsara switch (toystar/physics/balsara.py, viscosity switch = "balsara"): div v
and curl v summed in the density pass, the switch read by the viscosity."""

import numpy as np
import pytest
from scenes import scene

from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.neighbours.velocities import gather_velocities
from toystar.neighbours.verlet import VerletList
from toystar.physics import KERNELS
from toystar.physics.balsara import SWITCHED_VISCOSITY, VELOCITY_DERIVATIVES
from toystar.physics.polytrope import sample_ball
from toystar.physics.sph import DENSITY, PRESSURE_FORCE
from toystar.simulation.driver import run_scene


def derivatives(v_of_x):
    """(div v, |curl v|, f) of the inner particles of a ball (r < 0.4: full
    neighbourhoods) with velocity field v_of_x, in the particles' own order."""
    x, _, m = sample_ball(2000, 0.75, 2.0, 5)
    h = np.full(len(m), 0.2)
    nl = VerletList(0.0)
    nl.update(x, h, m)
    terms = (DENSITY, VELOCITY_DERIVATIVES, PRESSURE_FORCE, SWITCHED_VISCOSITY)
    P = empty_particles(terms, len(m), {"kernel": KERNELS["cubic_spline"], "K": 0.1, "gamma": 2.0,
                                        "alpha": 1.0, "beta": 2.0})
    P = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
    gather_velocities(nl.perm, v_of_x(x), P.vx, P.vy, P.vz, P.avx, P.avy, P.avz)
    pair_pass((DENSITY, VELOCITY_DERIVATIVES), P)(P, nl)
    order = np.argsort(nl.perm)
    inner = np.linalg.norm(x, axis=1) < 0.4
    curl = np.sqrt(P.curl_x ** 2 + P.curl_y ** 2 + P.curl_z ** 2)
    return tuple(a[order][inner] for a in (P.div_v, curl, P.balsara))


@pytest.mark.slow
def test_div_and_curl_of_a_compression_and_of_a_shear():
    """v = -x: div v = -3, curl v = 0, the switch on (f ~ 1); v = (y, 0, 0): div v = 0,
    |curl v| = 1, the switch off (f ~ 0). SPH's estimates of a random (unrelaxed) ball
    are off by tens of % (-2.4 for the -3: the first-order error of the 1/rho_i form),
    the ratio of div to curl, which the switch reads, far less."""
    div, curl, f = derivatives(lambda x: -x)
    assert np.median(div) < -2.0 and np.median(curl) < 0.1 * abs(np.median(div))
    assert np.median(f) > 0.9
    div, curl, f = derivatives(lambda x: np.stack([x[:, 1], 0 * x[:, 0], 0 * x[:, 0]], axis=1))
    assert 0.6 < np.median(curl) < 1.4 and np.median(np.abs(div)) < 0.2 * np.median(curl)
    assert np.median(f) < 0.2


@pytest.mark.slow
def test_a_run_with_the_switch_books_its_losses(in_tmp):
    """The production scene with a switched viscosity: it runs, and the energy the
    viscosity removes (E_lost_viscous) is booked."""
    effects = dict(scene()["effects"], viscosity={"switch": "balsara"})
    result = run_scene(scene(time={"t_end": 0.2}, output={"snapshot_interval": 0.0}, effects=effects))
    assert np.all(np.isfinite(result.state.v))
    assert result.summary["viscous_energy_lost"] > 0.0
