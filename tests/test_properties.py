"""Property-based tests (hypothesis) of the SPH pressure effect over random particle
sets and parameters in the valid ranges: positive densities that equal the direct
sum, finite accelerations, and linear and angular momentum conserved by the pressure
force (issue 6). Small N, few examples, derandomized: fast and the same every run."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from toystar.effects import REGISTRY, build_effects
from toystar.effects.system import System
from toystar.physics.kernels import KERNELS, kernel_w
from toystar.schema import read_table
from toystar.state import State

PROPERTY_SETTINGS = settings(max_examples=60, derandomize=True, deadline=None, database=None,
                             suppress_health_check=[HealthCheck.too_slow])


@st.composite
def particle_sets(draw):
    """N in [1, 40] particles in a box of side L, some of them coincident, masses
    spanning three decades, velocities irrelevant to the forces; h, K, n, kernel and
    the neighbour search drawn over their valid ranges, and each particle's own
    smoothing length H_i = h f_i with f_i = 1 (the sheet's fixed h) or spread over [1, 3]."""
    n = draw(st.integers(1, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    box = draw(st.floats(0.05, 3.0))
    x = rng.uniform(-box / 2, box / 2, (n, 3)) + draw(st.floats(-10.0, 10.0))
    copies = draw(st.integers(0, n // 3))
    for i in range(copies):  # coincident particles, r = 0
        x[rng.integers(n)] = x[i]
    m = 10.0 ** rng.uniform(-3, 0, n)
    params = {"h": draw(st.floats(0.05, 1.0)), "kernel": draw(st.sampled_from(sorted(KERNELS))),
              "neighbours": draw(st.sampled_from(["verlet", "all_pairs"]))}
    star = {"K": draw(st.floats(1e-4, 1e4)), "n": draw(st.floats(0.5, 4.0)), "R": 0.75, "M": 2.0}
    spread = draw(st.sampled_from([1.0, 3.0]))
    h = params["h"] * rng.uniform(1.0, spread, n)
    return x, m, params, star, h


def pressure_pass(x, m, params, star, h):
    cls = REGISTRY["pressure"]
    system = System(build_effects({"pressure": read_table(params, cls.params, "[effects.pressure]", "<hypothesis>")},
                                  star))
    state = State(x=x, v=np.zeros_like(x), m=m, ids=np.arange(1, len(m) + 1), h=h)
    system.accelerate(state)
    return state.fields["density"].copy(), state.a


def direct_density(x, m, h, kernel):
    """rho_i = sum_j m_j W(r_ij, H_i), as numpy sums the kernel of the reference."""
    r = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1))
    w = np.vectorize(lambda ri, hi: kernel_w(ri, hi, kernel))(r, h[:, None])
    return w @ m


@PROPERTY_SETTINGS
@given(particle_sets())
def test_density_is_positive_and_the_direct_sum(case):
    x, m, params, star, h = case
    rho, _ = pressure_pass(x, m, params, star, h)
    w0 = np.array([kernel_w(0.0, hi, KERNELS[params["kernel"]]) for hi in h])
    assert np.all(np.isfinite(rho))
    assert np.all(rho >= m * w0 * (1 - 1e-14))  # every term is >= 0, the self term m W(0) included
    assert np.allclose(rho, direct_density(x, m, h, KERNELS[params["kernel"]]), rtol=1e-12, atol=0)


@PROPERTY_SETTINGS
@given(particle_sets())
def test_pressure_force_is_finite_and_conserves_linear_and_angular_momentum(case):
    """Pair forces are equal, opposite and along x_i - x_j, so sum m a = 0 and
    sum m x cross a = 0, up to round-off on the scale of the individual terms; with
    unequal smoothing lengths too (the pair's kernel has the harmonic mean of H_i, H_j)."""
    x, m, params, star, h = case
    _, a = pressure_pass(x, m, params, star, h)
    assert np.all(np.isfinite(a))
    force = m[:, None] * a
    scale = np.sum(np.abs(force)) + 1e-300
    assert np.all(np.abs(force.sum(axis=0)) <= 1e-12 * scale)
    centre = x.mean(axis=0)  # torques about a point inside the set: round-off of size |x - centre|
    torque = np.cross(x - centre, force)
    torque_scale = np.sum(np.linalg.norm(x - centre, axis=1) * np.linalg.norm(force, axis=1)) + 1e-300
    assert np.all(np.abs(torque.sum(axis=0)) <= 1e-11 * torque_scale)


@pytest.mark.slow
@PROPERTY_SETTINGS
@given(particle_sets(), st.floats(-100.0, 100.0))
def test_forces_do_not_depend_on_where_the_set_sits(case, shift):
    """Translating every particle changes neither density nor acceleration beyond the
    round-off of the shifted coordinates (a neighbour search tied to the origin or to
    cell boundaries would lose or gain pairs)."""
    x, m, params, star, h = case
    rho, a = pressure_pass(x, m, params, star, h)
    rho_moved, a_moved = pressure_pass(x + shift, m, params, star, h)
    r = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1))
    # a pair within round-off of a support radius may fall either side after a shift
    h_pair = 2.0 / (1.0 / h[:, None] + 1.0 / h[None, :])
    edges = np.stack([np.broadcast_to(h[:, None], r.shape), np.broadcast_to(h[None, :], r.shape), h_pair])
    near_edge = np.any(np.abs(r - edges) < 1e-9 * (1 + abs(shift) + np.abs(x).max()))
    if not near_edge:
        assert np.allclose(rho_moved, rho, rtol=1e-9, atol=0)
        assert np.allclose(a_moved, a, rtol=1e-8, atol=1e-8 * (np.abs(a).max() + 1e-300))
