"""The breathing mode of the toy star, an exact nonlinear solution of the Euler equations
with p = K rho^gamma and a = -lambda x - nu v (docs/physics.md §15): rho = A(t) (1 - r^2/R(t)^2)^n, v = (R'/R) x, with

    R'' = lambda R0 (R0/R)^(1 + 3/n) - lambda R - nu R'

(R0 the equilibrium radius). In x = R/R0: x'' = lambda (x^-(1+3/n) - x) - nu x'.
numpy only.
"""

from math import ceil, pi, sqrt

import numpy as np


def breathing_rhs(x, v, lam, n, nu):
    """(x', v') of the breathing ODE in x = R/R0, v = x'."""
    return v, lam * (x ** (-1.0 - 3.0 / n) - x) - nu * v


def breathing_period(lam, n):
    """Period 2 pi/omega of small oscillations, omega^2 = lambda (3 gamma - 1) = lambda (2 + 3/n):
    1.981 for Table 1."""
    return 2.0 * pi / sqrt(lam * (2.0 + 3.0 / n))


def breathing_energy(x, v, lam, n):
    """The ODE's conserved energy (nu = 0) in x = R/R0: v^2/2 + V(x),
    V = lambda (x^2/2 + (n/3) x^(-3/n)), whose minimum is at x = 1."""
    return 0.5 * v * v + lam * (0.5 * x * x + n / 3.0 * x ** (-3.0 / n))


def breathing_radius(t, x0, lam, n, nu=0.0, v0=0.0, max_step=1e-3):
    """R(t)/R0 of the breathing mode at the times t (array, increasing, t >= 0), from
    R(0)/R0 = x0 and R'(0)/R0 = v0: classical RK4 with steps of at most max_step that
    land on every t. Its error falls as max_step^4: about 1e-12 of x over four
    periods of Table 1's mode with the default (tests/test_breathing.py).
    Returns (x, v) arrays of the shape of t."""
    t = np.asarray(t, dtype=np.float64)
    x, v, now = float(x0), float(v0), 0.0
    xs, vs = np.empty(t.shape), np.empty(t.shape)
    for k, target in enumerate(t.ravel()):
        steps = ceil((target - now) / max_step - 1e-9) if target > now else 0
        if steps:
            dt = (target - now) / steps
            for _ in range(steps):
                k1 = breathing_rhs(x, v, lam, n, nu)
                k2 = breathing_rhs(x + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1], lam, n, nu)
                k3 = breathing_rhs(x + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1], lam, n, nu)
                k4 = breathing_rhs(x + dt * k3[0], v + dt * k3[1], lam, n, nu)
                x += dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                v += dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            now = target
        xs.flat[k], vs.flat[k] = x, v
    return xs, vs


def rms_radius_of_profile(R, n):
    """The mass-weighted rms radius sqrt(<r^2>_m) of rho ~ (1 - r^2/R^2)^n:
    <r^2>_m = R^2 B(5/2, n+1)/B(3/2, n+1) = 3 R^2/(2n + 5) (3R^2/7 for n = 1)."""
    return R * sqrt(3.0 / (2.0 * n + 5.0))
