"""Density (eq. 1) and pressure force (eq. 2): the fast path against the O(N^2)
loops, momentum conservation, and the equation of state."""

import numpy as np
import pytest
from scenes import TABLE_1

from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.effects import build_effects
from toystar.effects.system import System
from toystar.neighbours import loops
from toystar.neighbours.verlet import VerletList
from toystar.physics import KERNELS
from toystar.physics.eos import equation_of_state
from toystar.physics.polytrope import sample_ball
from toystar.physics.reference import density_all_pairs, pressure_acceleration_all_pairs
from toystar.physics.sph import DENSITY, PRESSURE_FORCE
from toystar.state import State


def star(n=1000, seed=4):
    x, _, m = sample_ball(n, 0.75, 2.0, seed)
    return x, m


def fast_sums(x, m, h, kernel, skin=0.25, K=0.1, gamma=2.0):
    """rho, p, c, a from the registered pair loops over a Verlet list, in the original
    particle order; h a number (every H equal) or one per particle."""
    h = np.broadcast_to(np.asarray(h, float), (len(m),)).copy()
    nl = VerletList(skin)
    nl.update(x, h, m)
    n = len(m)
    P = empty_particles((DENSITY, PRESSURE_FORCE), n, {"kernel": kernel, "K": K, "gamma": gamma})
    P = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
    pair_pass((DENSITY,), P)(P, nl)
    pair_pass((PRESSURE_FORCE,), P)(P, nl)
    rho, p, c, a = np.empty(n), np.empty(n), np.empty(n), np.zeros_like(x)
    loops.scatter_sorted(nl.perm, P, rho, p, c, a)
    return rho, p, c, a


def reference_sums(x, m, h, kernel, K=0.1, gamma=2.0):
    h = np.broadcast_to(np.asarray(h, float), (len(m),)).copy()
    rho, p, c = (np.empty(len(m)) for _ in range(3))
    density_all_pairs(x, m, h, kernel, rho)
    equation_of_state(rho, K, gamma, p, c)
    a = np.zeros_like(x)
    pressure_acceleration_all_pairs(x, m, rho, p, h, kernel, a)
    return rho, p, c, a


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("skin", [0.0, 0.25, 1.0])
def test_fast_sums_equal_the_all_pairs_reference(kernel, skin):
    """Same densities and accelerations to round-off, whatever the skin (the terms
    between h and h + skin must add exactly nothing)."""
    x, _ = star()
    m = np.random.default_rng(1).uniform(0.5, 1.5, len(x)) * 2.0 / len(x)  # unequal masses
    h, k = 0.2, KERNELS[kernel]
    rho, p, c, a = fast_sums(x, m, h, k, skin)
    rho_ref, p_ref, c_ref, a_ref = reference_sums(x, m, h, k)
    assert np.allclose(rho, rho_ref, rtol=1e-13, atol=0)
    assert np.allclose(p, p_ref, rtol=1e-13, atol=0) and np.allclose(c, c_ref, rtol=1e-13, atol=0)
    assert np.allclose(a, a_ref, rtol=1e-12, atol=1e-12 * np.abs(a_ref).max())


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_unequal_smoothing_lengths_equal_the_all_pairs_reference(kernel):
    """Every particle its own H (over a factor 3): the pair loops over the list of
    max(H_i, H_j) + skin give the O(N^2) sums, rho_i with W(r, H_i) and eq. (2) with the
    pair's harmonic-mean H, and the forces still cancel in pairs."""
    x, _ = star(800, seed=5)
    m = np.random.default_rng(3).uniform(0.5, 1.5, len(x)) * 2.0 / len(x)
    h = np.random.default_rng(4).uniform(0.12, 0.36, len(x))
    k = KERNELS[kernel]
    rho, p, c, a = fast_sums(x, m, h, k, 0.25)
    rho_ref, p_ref, c_ref, a_ref = reference_sums(x, m, h, k)
    assert np.allclose(rho, rho_ref, rtol=1e-13, atol=0)
    assert np.allclose(a, a_ref, rtol=1e-12, atol=1e-12 * np.abs(a_ref).max())
    force = m[:, None] * a
    assert np.all(np.abs(force.sum(axis=0)) < 1e-13 * np.abs(force).sum(axis=0))


def test_pressure_effect_equals_its_all_pairs_reference():
    """The effect as a scene builds it, with neighbours = 'verlet' and 'all_pairs'."""
    x, m = star(700, seed=8)
    star_params = TABLE_1["star"]
    out = {}
    for mode in ("verlet", "all_pairs"):
        system = System(build_effects({"pressure": {"h": 0.2, "kernel": "cubic_spline", "neighbours": mode,
                                                    "skin": 0.25}}, star_params))
        state = State(x=x, v=np.zeros_like(x), m=m, ids=np.arange(len(m)))
        system.accelerate(state)
        out[mode] = state
    fast, ref = out["verlet"], out["all_pairs"]
    for name in ("density", "pressure", "sound_speed"):
        assert np.allclose(fast.fields[name], ref.fields[name], rtol=1e-13, atol=0)
    assert np.allclose(fast.a, ref.a, rtol=1e-12, atol=1e-12 * np.abs(ref.a).max())


def test_density_includes_self_and_isolated_particle_has_its_own_kernel_mass():
    x = np.array([[0.0, 0, 0], [5.0, 0, 0]])
    m = np.array([1.0, 2.0])
    rho, _, _, a = fast_sums(x, m, 0.2, KERNELS["cubic_spline"])
    w0 = 8 / (np.pi * 0.2 ** 3)
    assert rho == pytest.approx([1.0 * w0, 2.0 * w0])
    assert np.all(a == 0.0)


def test_coincident_particles_feel_no_force_from_each_other():
    """grad W is defined as 0 at r = 0: two particles on the same spot, a third apart."""
    x = np.array([[0.0, 0, 0], [0.0, 0, 0], [0.1, 0, 0]])
    m = np.ones(3)
    rho, _, _, a = fast_sums(x, m, 0.2, KERNELS["cubic_spline"])
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(rho))
    assert a[0] == pytest.approx(a[1], abs=0) and a[0, 0] < 0 < a[2, 0]


def test_equation_of_state():
    rho = np.array([0.5, 1.0, 2.829])
    for gamma in (2.0, 5.0 / 3.0):
        p, c = np.empty(3), np.empty(3)
        equation_of_state(rho, 0.1, gamma, p, c)
        assert np.allclose(p, 0.1 * rho ** gamma, rtol=1e-15)
        assert np.allclose(c, np.sqrt(gamma * p / rho), rtol=1e-15)


def test_pressure_force_conserves_momentum_to_round_off():
    x, _ = star(800, seed=9)
    m = np.random.default_rng(0).uniform(0.5, 1.5, len(x)) * 2.0 / len(x)  # unequal masses
    _, _, _, a = fast_sums(x, m, 0.2, KERNELS["cubic_spline"])
    total = np.sum(m[:, None] * a, axis=0)
    scale = np.sum(m[:, None] * np.abs(a), axis=0)
    assert np.all(np.abs(total) < 1e-13 * scale)


def test_every_pair_term_declares_what_its_source_reads():
    """The declarations of the shipped terms (arrays, constants) are exactly what their
    functions, finishes and the terms they call read or sum."""
    from toystar.compile.pair_passes import LIST_FIELDS
    from toystar.compile.pair_term import PairTerm, check_declaration
    from toystar.physics import balsara, cullen_dehnen, sph

    terms = {v for mod in (sph, balsara, cullen_dehnen) for v in vars(mod).values() if isinstance(v, PairTerm)}
    assert len(terms) == 9
    for term in terms:
        check_declaration(term, LIST_FIELDS)


def test_a_declaration_that_leaves_out_an_array_is_refused_naming_it():
    """The viscosity's term declared without the velocities' vz and with an array it
    never reads: the check names the term and both."""
    from dataclasses import replace

    from toystar.compile.pair_passes import LIST_FIELDS
    from toystar.compile.pair_term import check_declaration
    from toystar.physics.sph import VISCOSITY

    bad = replace(VISCOSITY, arrays=tuple(a for a in VISCOSITY.arrays if a != "vz") + ("omega",))
    with pytest.raises(ValueError) as caught:
        check_declaration(bad, LIST_FIELDS)
    assert str(caught.value) == ("pair term viscosity_term: reads arrays it does not declare: vz; declares arrays "
                                 "it neither reads nor sums: omega (compile/pair_term.py)")
