"""Wendland C2 (Wendland 1995; Dehnen & Aly 2012) with support H: free of the pairing
instability.

W = 21/(2 pi H^3) (1 - q)^4 (1 + 4q), q = r/H.
"""

from math import pi

from toystar.physics.smoothing_kernels.kernel import Kernel


def w(r, h):
    q = r / h
    if q >= 1.0:
        return 0.0
    return 21.0 / (2.0 * pi * h * h * h) * (1.0 - q) ** 4 * (1.0 + 4.0 * q)


def dw_dr(r, h):
    """-21/(2 pi h^3) 20 q (1 - q)^3 / h."""
    q = r / h
    if q >= 1.0:
        return 0.0
    return -21.0 / (2.0 * pi * h * h * h) * 20.0 * q * (1.0 - q) ** 3 / h


def shape(q):
    """(1-q)+^4 (1 + 4q)."""
    a = max(1.0 - q, 0.0)
    a2 = a * a
    return a2 * a2 * (1.0 + 4.0 * q)


def shape_dq(q):
    """-20 q (1-q)+^3."""
    a = max(1.0 - q, 0.0)
    a2 = a * a
    return -20.0 * q * a2 * a


KERNEL = Kernel("wendland_c2", "Wendland C2, support h: free of the pairing instability", 21.0 / (2.0 * pi),
                w, dw_dr, shape, shape_dq)
