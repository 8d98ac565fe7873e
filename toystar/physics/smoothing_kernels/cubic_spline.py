"""The cubic B-spline (Monaghan & Lattanzio 1985) with support H: the sheet's kernel.

sigma = 8/(pi H^3), q = r/H: W = sigma (6q^3 - 6q^2 + 1) for q <= 1/2,
2 sigma (1 - q)^3 for 1/2 < q <= 1.
"""

from math import pi

from toystar.physics.smoothing_kernels.kernel import Kernel


def w(r, h):
    q = r / h
    if q >= 1.0:
        return 0.0
    sigma = 8.0 / (pi * h * h * h)
    if q <= 0.5:
        return sigma * (6.0 * q * q * q - 6.0 * q * q + 1.0)
    return 2.0 * sigma * (1.0 - q) ** 3


def dw_dr(r, h):
    """(6 sigma/h)(3q^2 - 2q) for q <= 1/2, -(6 sigma/h)(1 - q)^2 beyond."""
    q = r / h
    if q >= 1.0:
        return 0.0
    sigma = 8.0 / (pi * h * h * h)
    if q <= 0.5:
        return 6.0 * sigma / h * (3.0 * q * q - 2.0 * q)
    return -6.0 * sigma / h * (1.0 - q) ** 2


def shape(q):
    """2 (1-q)+^3 - 8 (1/2-q)+^3 (= 6q^3 - 6q^2 + 1 for q <= 1/2)."""
    a = max(1.0 - q, 0.0)
    b = max(0.5 - q, 0.0)
    return 2.0 * a * a * a - 8.0 * b * b * b


def shape_dq(q):
    """-6 (1-q)+^2 + 24 (1/2-q)+^2 (= 18q^2 - 12q for q <= 1/2)."""
    a = max(1.0 - q, 0.0)
    b = max(0.5 - q, 0.0)
    return 24.0 * b * b - 6.0 * a * a


KERNEL = Kernel("cubic_spline", "cubic B-spline, support h (the sheet's kernel)", 8.0 / pi,
                w, dw_dr, shape, shape_dq)
