"""lambda, the analytic profile, and the initial ball."""

from math import pi

import numpy as np
import pytest

from toystar.physics.polytrope import analytic_density, linear_gravity_constant, sample_ball


def test_lambda_of_table_1():
    assert linear_gravity_constant(M=2.0, R=0.75, K=0.1, n=1.0) == pytest.approx(
        2.01203286081606, rel=1e-14)


@pytest.mark.parametrize("n", [0.5, 1.0, 1.5, 3.0])
def test_analytic_profile_integrates_to_the_mass(n):
    M, R, K = 2.0, 0.75, 0.1
    r = np.linspace(0, R, 200001)
    mass = np.trapezoid(4 * pi * r ** 2 * analytic_density(r, M, R, K, n), r)
    assert mass == pytest.approx(M, rel=1e-6)
    assert analytic_density(1.1 * R, M, R, K, n) == 0.0


def test_central_density_of_table_1():
    assert analytic_density(0.0, 2.0, 0.75, 0.1, 1.0) == pytest.approx(2.829, abs=1e-3)


def test_ball_is_uniform_with_equal_masses():
    x, v, m = sample_ball(20000, 0.75, 2.0, seed=3)
    r = np.linalg.norm(x, axis=1)
    assert r.max() <= 0.75 and np.all(v == 0) and np.allclose(m, 1e-4)
    # uniform in volume: the fraction inside radius s is (s/R)^3
    for s in (0.3, 0.5, 0.7):
        assert np.mean(r < s) == pytest.approx((s / 0.75) ** 3, abs=0.01)
    assert np.allclose(x.mean(axis=0), 0, atol=0.01)
    assert np.array_equal(sample_ball(10, 0.75, 2.0, 3)[0], sample_ball(10, 0.75, 2.0, 3)[0])
