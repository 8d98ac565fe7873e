"""SPH smoothing kernels W(r, h) and their radial derivatives dW/dr, in 3D.

Every kernel here has compact support radius h (W = 0 for r >= h; the course's
convention, docs/physics.md §1) and is normalised to 1 over that support.
Kernels are chosen by an integer id so that one compiled loop serves them all.
"""

from math import pi

from numba import njit

from toystar.physics import CUBIC_SPLINE, KERNEL_HELP, KERNELS, WENDLAND_C2, WENDLAND_C4  # noqa: F401


@njit(cache=True)
def kernel_w(r, h, kernel):
    """W(r, h).

    cubic spline, sigma = 8/(pi h^3), q = r/h:
        sigma (6q^3 - 6q^2 + 1) for q <= 1/2, 2 sigma (1 - q)^3 for 1/2 < q <= 1.
    Wendland C2: 21/(2 pi h^3) (1 - q)^4 (1 + 4q).
    Wendland C4: 495/(32 pi h^3) (1 - q)^6 (1 + 6q + 35/3 q^2).
    """
    q = r / h
    if q >= 1.0:
        return 0.0
    if kernel == CUBIC_SPLINE:
        sigma = 8.0 / (pi * h * h * h)
        if q <= 0.5:
            return sigma * (6.0 * q * q * q - 6.0 * q * q + 1.0)
        return 2.0 * sigma * (1.0 - q) ** 3
    if kernel == WENDLAND_C2:
        return 21.0 / (2.0 * pi * h * h * h) * (1.0 - q) ** 4 * (1.0 + 4.0 * q)
    return 495.0 / (32.0 * pi * h * h * h) * (1.0 - q) ** 6 * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q)


@njit(cache=True)
def kernel_dwdr(r, h, kernel):
    """dW/dr (r, h); the gradient is grad_i W_ij = dW/dr (x_i - x_j) / r.

    cubic spline: (6 sigma/h)(3q^2 - 2q) for q <= 1/2, -(6 sigma/h)(1 - q)^2 beyond.
    Wendland C2: -21/(2 pi h^3) 20 q (1 - q)^3 / h.
    Wendland C4: -495/(32 pi h^3) 56/3 q (1 - q)^5 (1 + 5q) / h.
    """
    q = r / h
    if q >= 1.0:
        return 0.0
    if kernel == CUBIC_SPLINE:
        sigma = 8.0 / (pi * h * h * h)
        if q <= 0.5:
            return 6.0 * sigma / h * (3.0 * q * q - 2.0 * q)
        return -6.0 * sigma / h * (1.0 - q) ** 2
    if kernel == WENDLAND_C2:
        return -21.0 / (2.0 * pi * h * h * h) * 20.0 * q * (1.0 - q) ** 3 / h
    return -495.0 / (32.0 * pi * h * h * h) * 56.0 / 3.0 * q * (1.0 - q) ** 5 * (1.0 + 5.0 * q) / h


# -- the same kernels without branches, for the pair terms ---------------------------
# W(r, h) = KERNEL_NORM[kernel] / h^3 * kernel_shape(q) and
# dW/dr = KERNEL_NORM[kernel] / h^4 * kernel_shape_dq(q), with q = r/h. They use
# (1 - q)+ = max(1 - q, 0), so they vanish for q >= 1 without an `if`: a loop over a
# neighbour list that also holds particles beyond h then has no unpredictable branch
# and vectorises. The pair terms call kernel_value and kernel_gradient, which take 1/h
# (a multiplication per pair instead of a division). tests/test_kernels.py checks them
# against kernel_w / kernel_dwdr for every kernel in KERNELS: a new kernel needs a
# shape here too.

KERNEL_NORM = (8.0 / pi, 21.0 / (2.0 * pi), 495.0 / (32.0 * pi))


@njit(cache=True, inline="always")
def kernel_shape(q, kernel):
    """W h^3 / norm as a function of q = r/h.

    cubic spline: 2 (1-q)+^3 - 8 (1/2-q)+^3 (= 6q^3 - 6q^2 + 1 for q <= 1/2);
    Wendland C2: (1-q)+^4 (1 + 4q); Wendland C4: (1-q)+^6 (1 + 6q + 35/3 q^2).
    """
    a = max(1.0 - q, 0.0)
    if kernel == CUBIC_SPLINE:
        b = max(0.5 - q, 0.0)
        return 2.0 * a * a * a - 8.0 * b * b * b
    a2 = a * a
    if kernel == WENDLAND_C2:
        return a2 * a2 * (1.0 + 4.0 * q)
    return a2 * a2 * a2 * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q)


@njit(cache=True, inline="always")
def kernel_shape_dq(q, kernel):
    """d kernel_shape / dq.

    cubic spline: -6 (1-q)+^2 + 24 (1/2-q)+^2 (= 18q^2 - 12q for q <= 1/2);
    Wendland C2: -20 q (1-q)+^3; Wendland C4: -56/3 q (1-q)+^5 (1 + 5q).
    """
    a = max(1.0 - q, 0.0)
    if kernel == CUBIC_SPLINE:
        b = max(0.5 - q, 0.0)
        return 24.0 * b * b - 6.0 * a * a
    a2 = a * a
    if kernel == WENDLAND_C2:
        return -20.0 * q * a2 * a
    return -56.0 / 3.0 * q * a2 * a2 * a * (1.0 + 5.0 * q)


@njit(cache=True, inline="always")
def kernel_value(r, inv_h, kernel):
    """W(r, h), branch-free, from 1/h."""
    return KERNEL_NORM[kernel] * inv_h * inv_h * inv_h * kernel_shape(r * inv_h, kernel)


@njit(cache=True, inline="always")
def kernel_gradient(r, inv_h, kernel):
    """dW/dr (r, h), branch-free, from 1/h; grad_i W_ij = dW/dr (x_i - x_j)/r."""
    inv_h2 = inv_h * inv_h
    return KERNEL_NORM[kernel] * inv_h2 * inv_h2 * kernel_shape_dq(r * inv_h, kernel)
