"""The smoothing kernels: normalisation, derivative, continuity, support."""

from math import pi

import numpy as np
import pytest

from toystar.physics.kernels import (
    CUBIC_SPLINE,
    KERNEL_NORM,
    KERNELS,
    kernel_dwdr,
    kernel_shape,
    kernel_shape_dq,
    kernel_w,
)

H = 0.2


def w(r, kernel):
    return np.array([kernel_w(ri, H, kernel) for ri in np.atleast_1d(r)])


def dwdr(r, kernel):
    return np.array([kernel_dwdr(ri, H, kernel) for ri in np.atleast_1d(r)])


@pytest.mark.parametrize("name", KERNELS)
def test_kernel_integrates_to_one(name):
    # integral of W over its support, 4 pi r^2 W(r) dr, by Gauss-Legendre on the pieces
    nodes, weights = np.polynomial.legendre.leggauss(40)
    total = 0.0
    for a, b in ((0.0, 0.5 * H), (0.5 * H, H)):
        r = 0.5 * (b - a) * nodes + 0.5 * (a + b)
        total += 0.5 * (b - a) * np.sum(weights * 4 * pi * r ** 2 * w(r, KERNELS[name]))
    assert total == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("name", KERNELS)
def test_derivative_matches_finite_difference(name):
    r = np.linspace(0.003, 0.997, 157) * H
    eps = 1e-7
    fd = (w(r + eps, KERNELS[name]) - w(r - eps, KERNELS[name])) / (2 * eps)
    scale = np.max(np.abs(dwdr(r, KERNELS[name])))
    assert np.max(np.abs(fd - dwdr(r, KERNELS[name]))) < 1e-6 * scale


@pytest.mark.parametrize("name", KERNELS)
def test_continuous_at_half_and_at_support(name):
    k = KERNELS[name]
    e = 1e-12
    for q in (0.5, 1.0):
        assert w(q * H - e, k)[0] == pytest.approx(w(q * H + e, k)[0], abs=1e-8)
        assert dwdr(q * H - e, k)[0] == pytest.approx(dwdr(q * H + e, k)[0], abs=1e-6)
    assert w(H, k)[0] == 0.0 and dwdr(H, k)[0] == 0.0
    assert w(1.5 * H, k)[0] == 0.0


def test_cubic_spline_matches_the_design_formula():
    sigma = 8 / (pi * H ** 3)
    q = np.array([0.0, 0.25, 0.5, 0.75, 0.99])
    expected = np.where(q <= 0.5, sigma * (6 * q ** 3 - 6 * q ** 2 + 1), 2 * sigma * (1 - q) ** 3)
    assert np.allclose(w(q * H, CUBIC_SPLINE), expected, rtol=1e-14)
    assert w(0.0, CUBIC_SPLINE)[0] == pytest.approx(8 / (pi * H ** 3))


@pytest.mark.parametrize("name", KERNELS)
def test_branch_free_shapes_are_the_kernels(name):
    """The compiled SPH loops use kernel_shape/kernel_shape_dq: they must be W and
    dW/dr, including exactly 0 at and beyond the support (the Verlet list holds
    particles out to h + skin)."""
    k = KERNELS[name]
    q = np.concatenate([np.linspace(0.0, 1.0, 401), [1.0 + 1e-12, 1.25, 3.0]])
    norm = KERNEL_NORM[k]
    shape = np.array([kernel_shape(s, k) for s in q]) * norm / H ** 3
    shape_dq = np.array([kernel_shape_dq(s, k) for s in q]) * norm / H ** 4
    assert np.allclose(shape, w(q * H, k), rtol=1e-13, atol=1e-13 * w(0.0, k)[0])
    scale = np.max(np.abs(dwdr(q * H, k)))
    assert np.allclose(shape_dq, dwdr(q * H, k), rtol=1e-13, atol=1e-13 * scale)
    assert np.all(shape[q >= 1.0] == 0.0) and np.all(shape_dq[q >= 1.0] == 0.0)


# SWIFT's kernel_gamma (src/kernel_hydro.h): H / h, h = 2 sigma, for each kernel it has
SWIFT_KERNEL_GAMMA = {"cubic_spline": 1.825742, "quartic_spline": 2.018932, "quintic_spline": 2.195775,
                      "wendland_c2": 1.936492, "wendland_c4": 2.207940, "wendland_c6": 2.449490}


@pytest.mark.parametrize("name", KERNELS)
def test_kernel_gamma_is_swifts_for_its_kernel(name):
    """Kernel.gamma is computed from the kernel's own second moment; it matches SWIFT's
    table for every registered kernel SWIFT also has (issue 34: Wendland C4 carried the
    quartic spline's 2.018932), and the snapshots write that value."""
    from toystar.io.snapshot_layout import KERNEL_GAMMA
    from toystar.physics.smoothing_kernels import BY_NAME

    assert name in SWIFT_KERNEL_GAMMA, f"{name}: no SWIFT counterpart in the table; add SWIFT's value or mark it"
    assert BY_NAME[name].gamma == SWIFT_KERNEL_GAMMA[name]
    assert KERNEL_GAMMA[name] == SWIFT_KERNEL_GAMMA[name]


def test_kernel_gamma_of_a_kernel_not_registered_follows_its_shape():
    """The definition itself on a kernel SWIFT has and toystar does not: Wendland C6,
    (1 - q)^8 (1 + 8q + 25q^2 + 32q^3), gives SWIFT's 2.449490 = sqrt(6)."""
    from toystar.physics.smoothing_kernels.kernel import Kernel

    c6 = Kernel("c6", "", 1365.0 / (64.0 * pi), None, None,
                lambda q: max(1 - q, 0) ** 8 * (1 + 8 * q + 25 * q * q + 32 * q ** 3), None)
    assert c6.gamma == SWIFT_KERNEL_GAMMA["wendland_c6"]
