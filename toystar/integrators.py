"""Time integrators, chosen by name. Each advances a State by dt under a System
(the scene's effects): ``system.accelerate(state)`` refills state.a from the
positions, and ``system.drag_rate`` is the rate of the linear drag a = -rate v.

The drag is never an explicit term (v += -rate v dt is unstable for rate dt > 2):
a kick solves v' = a - rate v exactly at fixed a, v <- exp(-rate t) v + a (1 -
exp(-rate t))/rate, so damping is stable for any rate dt, and a stiff drag gives the
right overdamped drift v -> a/rate. Without drag the kicks are the plain v += t a.

On entry and on exit state.a holds the acceleration at state.x.
"""

import math
from math import exp, expm1

import numpy as np
from numba import njit, prange

# Below PARALLEL_MIN_PARTICLES a serial loop is faster than a parallel launch; each
# element is computed by the same expression either way, so the choice never changes
# a result.
from toystar.neighbours import PARALLEL_MIN_PARTICLES
from toystar.state import State

_CHUNK = 4096


@njit(cache=True)
def _kick_rows(v, a, dt, damp_before, damp_after, lo, hi):
    for i in range(lo, hi):
        for d in range(3):
            v[i, d] = damp_after * (damp_before * v[i, d] + dt * a[i, d])


@njit(cache=True)
def _drift_rows(x, v, dt, lo, hi):
    for i in range(lo, hi):
        for d in range(3):
            x[i, d] += dt * v[i, d]


def damped_kick(v, a, t, rate):
    """v <- exp(-rate t) v + a (1 - exp(-rate t))/rate: v' = a - rate v solved over t at
    fixed a (the plain kick v + t a when rate = 0)."""
    weight = t if rate == 0.0 else -expm1(-rate * t) / rate
    kick(v, a, weight, exp(-rate * t), 1.0)
@njit(parallel=True, cache=True)
def _kick_parallel(v, a, dt, damp_before, damp_after):
    n = v.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _kick_rows(v, a, dt, damp_before, damp_after, c * _CHUNK, min(n, (c + 1) * _CHUNK))


@njit(parallel=True, cache=True)
def _drift_parallel(x, v, dt):
    n = x.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _drift_rows(x, v, dt, c * _CHUNK, min(n, (c + 1) * _CHUNK))


def kick(v, a, dt, damp_before, damp_after):
    """v <- damp_after (damp_before v + dt a)."""
    if v.shape[0] >= PARALLEL_MIN_PARTICLES:
        _kick_parallel(v, a, dt, damp_before, damp_after)
    else:
        _kick_rows(v, a, dt, damp_before, damp_after, 0, v.shape[0])


def drift(x, v, dt):
    """x <- x + dt v."""
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        _drift_parallel(x, v, dt)
    else:
        _drift_rows(x, v, dt, 0, x.shape[0])


def euler(state, system, dt):
    """Explicit Euler, 1st order: x += dt v_n, then the damped kick with a(x_n)."""
    drift(state.x, state.v, dt)
    damped_kick(state.v, state.a, dt, system.drag_rate)
    system.accelerate(state)


def _leapfrog(state, system, dt, rate):
    damped_kick(state.v, state.a, 0.5 * dt, rate)
    drift(state.x, state.v, dt)
    system.accelerate(state)
    damped_kick(state.v, state.a, 0.5 * dt, rate)


def leapfrog(state, system, dt):
    """Kick-drift-kick leapfrog, 2nd order and symplectic (conformally symplectic with
    drag), with damped kicks of dt/2 around the drift."""
    _leapfrog(state, system, dt, system.drag_rate)


_W1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_W0 = 1.0 - 2.0 * _W1


def yoshida4(state, system, dt):
    """Yoshida's 4th-order symplectic composition of three leapfrog steps
    (w1, w0, w1) dt with w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1; three force passes a step.

    The middle step runs backwards in time (w0 < 0), where a drag would amplify
    (exp(+rate |w0| dt)) and blow up for a stiff drag; so the drag acts as the exact
    factor exp(-rate dt/2) before and after the composition: 4th order in the forces,
    2nd order in the drag, stable for any rate dt."""
    damp = exp(-0.5 * system.drag_rate * dt)
    kick(state.v, state.a, 0.0, damp, 1.0)
    _leapfrog(state, system, _W1 * dt, 0.0)
    _leapfrog(state, system, _W0 * dt, 0.0)
    _leapfrog(state, system, _W1 * dt, 0.0)
    kick(state.v, state.a, 0.0, damp, 1.0)


INTEGRATORS = {"leapfrog": leapfrog, "euler": euler, "yoshida4": yoshida4}


class _Oscillator:
    """x'' = -omega^2 x with a drag a = -nu v, as the integrators see a System."""

    def __init__(self, omega, nu):
        self.omega2 = omega * omega
        self.drag_rate = nu

    def accelerate(self, state):
        np.multiply(state.x, -self.omega2, out=state.a)


def oscillator_limit(integrator, omega, nu):
    """The largest dt for which `integrator` keeps x'' = -omega^2 x - nu v bounded: the
    spectral radius of its one-step map stays <= 1. Found by a scan of omega dt from 1e-4
    to 1e4 (the first instability, for stability regions need not be intervals) refined
    by bisection; 0 when the integrator amplifies the oscillation at every dt (explicit
    Euler without damping), inf when it is stable over the whole scan."""
    def radius(dt):
        # the one-step map's columns: the images of (x, v) = (1, 0) and (0, 1)
        state = State(x=np.array([[1.0, 0, 0], [0, 0, 0]]), v=np.array([[0.0, 0, 0], [1, 0, 0]]),
                      m=np.ones(2), ids=np.arange(2))
        system = _Oscillator(omega, nu)
        system.accelerate(state)
        integrator(state, system, dt)
        one_step = np.array([[state.x[0, 0], state.x[1, 0]], [state.v[0, 0], state.v[1, 0]]])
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
