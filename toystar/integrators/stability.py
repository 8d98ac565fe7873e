"""The stability limit of an integrator on the damped oscillator x'' = -omega^2 x - nu v."""

import math

import numpy as np

from toystar.integrators import integrator as integrator_named
from toystar.state import State


class _Oscillator:
    """x'' = -omega^2 x with the drag of a scene's System, as the integrators see one."""

    def __init__(self, omega, system):
        self.omega2 = omega * omega
        self.drag_rate = system.drag_rate
        self.kick_weights = system.kick_weights

    def accelerate(self, state):
        state.a[:] = -self.omega2 * state.x


def oscillator_limit(integrator, omega, system):
    """The largest dt for which the integrator (a name) keeps x'' = -omega^2 x - nu v
    bounded, nu the drag of the scene's `system`: the spectral radius of
    its one-step map stays <= 1. Found by a scan of omega dt from 1e-4 to 1e4 (the first
    instability, for stability regions need not be intervals) refined by bisection; 0
    when the integrator amplifies the oscillation at every dt (explicit Euler without
    damping), inf when it is stable over the whole scan."""
    step = integrator_named(integrator)
    system = _Oscillator(omega, system)

    def radius(dt):
        # the one-step map's columns: the images of (x, v) = (1, 0) and (0, 1)
        state = State(x=np.array([[1.0, 0, 0], [0, 0, 0]]), v=np.array([[0.0, 0, 0], [1, 0, 0]]),
                      m=np.ones(2), ids=np.arange(2))
        system.accelerate(state)
        step(state, system, dt)
        one_step = np.array([[state.x[0, 0], state.x[1, 0]], [state.v[0, 0], state.v[1, 0]]])
        if not np.all(np.isfinite(one_step)):  # omega dt so large that one step overflows
            return math.inf
        return float(np.max(np.abs(np.linalg.eigvals(one_step))))

    def stable(dt):
        return radius(dt) <= 1.0 + 1e-12

    scan = np.geomspace(1e-4, 1e4, 400) / omega
    unstable = next((k for k, dt in enumerate(scan) if not stable(dt)), None)
    if unstable is None:
        return math.inf
    if unstable == 0:
        return 0.0
    lo, hi = scan[unstable - 1], scan[unstable]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)
