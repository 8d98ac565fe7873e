"""Wendland C4 (Wendland 1995; Dehnen & Aly 2012) with support H: smoother, more
neighbours per particle.

W = 495/(32 pi H^3) (1 - q)^6 (1 + 6q + 35/3 q^2), q = r/H.
"""

from math import pi

from toystar.physics.smoothing_kernels.kernel import Kernel


def w(r, h):
    q = r / h
    if q >= 1.0:
        return 0.0
    return 495.0 / (32.0 * pi * h * h * h) * (1.0 - q) ** 6 * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q)


def dw_dr(r, h):
    """-495/(32 pi h^3) 56/3 q (1 - q)^5 (1 + 5q) / h."""
    q = r / h
    if q >= 1.0:
        return 0.0
    return -495.0 / (32.0 * pi * h * h * h) * 56.0 / 3.0 * q * (1.0 - q) ** 5 * (1.0 + 5.0 * q) / h


def shape(q):
    """(1-q)+^6 (1 + 6q + 35/3 q^2)."""
    a = max(1.0 - q, 0.0)
    a2 = a * a
    return a2 * a2 * a2 * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q)


def shape_dq(q):
    """-56/3 q (1-q)+^5 (1 + 5q)."""
    a = max(1.0 - q, 0.0)
    a2 = a * a
    return -56.0 / 3.0 * q * a2 * a2 * a * (1.0 + 5.0 * q)


KERNEL = Kernel("wendland_c4", "Wendland C4, support h: smoother, more neighbours per particle",
                495.0 / (32.0 * pi), w, dw_dr, shape, shape_dq)
