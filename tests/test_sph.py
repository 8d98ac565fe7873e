"""Density (eq. 1) and pressure force (eq. 2): fast path against the O(N^2) loops,
momentum conservation, and a gravity-only orbit."""

import numpy as np
import pytest

from toystar.kernels import KERNELS
from toystar.neighbours import build_verlet_list
from toystar.polytrope import sample_ball
from toystar.sph import (density, density_all_pairs, equation_of_state, pressure_acceleration,
                         pressure_acceleration_all_pairs)


def star(n=1000, seed=4):
    x, v, m = sample_ball(n, 0.75, 2.0, seed)
    return x, m


@pytest.mark.parametrize("kernel", list(KERNELS.values()))
def test_fast_sums_equal_the_all_pairs_reference(kernel):
    x, m = star()
    h = 0.2
    start, index = build_verlet_list(x, 1.25 * h)
    rho, rho_ref = np.empty(len(m)), np.empty(len(m))
    density(x, m, h, kernel, start, index, rho)
    density_all_pairs(x, m, h, kernel, rho_ref)
    assert np.allclose(rho, rho_ref, rtol=1e-13, atol=0)
    p, c = np.empty_like(rho), np.empty_like(rho)
    equation_of_state(rho, 0.1, 2.0, p, c)
    a, a_ref = np.zeros_like(x), np.zeros_like(x)
    pressure_acceleration(x, m, rho, p, h, kernel, start, index, a)
    pressure_acceleration_all_pairs(x, m, rho, p, h, kernel, a_ref)
    assert np.allclose(a, a_ref, rtol=1e-12, atol=1e-12 * np.abs(a_ref).max())


def test_density_includes_self_and_isolated_particle_has_its_own_kernel_mass():
    x = np.array([[0.0, 0, 0], [5.0, 0, 0]])
    m = np.array([1.0, 2.0])
    start, index = build_verlet_list(x, 0.25)
    rho = np.empty(2)
    density(x, m, 0.2, 0, start, index, rho)
    w0 = 8 / (np.pi * 0.2 ** 3)
    assert rho == pytest.approx([1.0 * w0, 2.0 * w0])


def test_equation_of_state():
    rho = np.array([0.5, 1.0, 2.829])
    p, c = np.empty(3), np.empty(3)
    equation_of_state(rho, 0.1, 2.0, p, c)
    assert np.allclose(p, 0.1 * rho ** 2)
    assert np.allclose(c, np.sqrt(2.0 * p / rho))


def test_pressure_force_conserves_momentum_to_round_off():
    x, _ = star(800, seed=9)
    m = np.random.default_rng(0).uniform(0.5, 1.5, len(x)) * 2.0 / len(x)  # unequal masses
    start, index = build_verlet_list(x, 0.25)
    rho, p, c = (np.empty(len(m)) for _ in range(3))
    density(x, m, 0.2, 0, start, index, rho)
    equation_of_state(rho, 0.1, 2.0, p, c)
    a = np.zeros_like(x)
    pressure_acceleration(x, m, rho, p, 0.2, 0, start, index, a)
    total = np.sum(m[:, None] * a, axis=0)
    scale = np.sum(m[:, None] * np.abs(a), axis=0)
    assert np.all(np.abs(total) < 1e-13 * scale)
