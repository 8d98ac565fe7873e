"""Time integrators, chosen by name. Each advances a State by dt under a System
(the scene's effects): ``system.accelerate(state)`` refills state.a from the
positions, and ``system.drag_rate`` is the rate of the linear drag a = -rate v,
applied as the exact factor exp(-rate dt) so that damping is stable for any dt.

On entry and on exit state.a holds the acceleration at state.x.
"""

from math import exp

from numba import njit, prange

# Below PARALLEL_MIN_PARTICLES a serial loop is faster than a parallel launch; each
# element is computed by the same expression either way, so the choice never changes
# a result.
from toystar.neighbours import PARALLEL_MIN_PARTICLES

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
    """Explicit Euler, 1st order: x += dt v_n, v = exp(-rate dt) (v_n + dt a(x_n))."""
    drift(state.x, state.v, dt)
    kick(state.v, state.a, dt, 1.0, exp(-system.drag_rate * dt))
    system.accelerate(state)


def leapfrog(state, system, dt):
    """Kick-drift-kick leapfrog, 2nd order and symplectic, with the drag split
    symmetrically around it: D(dt/2) K(dt/2) X(dt) K(dt/2) D(dt/2)."""
    damp = exp(-system.drag_rate * 0.5 * dt)
    kick(state.v, state.a, 0.5 * dt, damp, 1.0)
    drift(state.x, state.v, dt)
    system.accelerate(state)
    kick(state.v, state.a, 0.5 * dt, 1.0, damp)


_W1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_W0 = 1.0 - 2.0 * _W1


def yoshida4(state, system, dt):
    """Yoshida's 4th-order symplectic composition of three leapfrog steps
    (w1, w0, w1) dt with w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1; three force passes a step."""
    leapfrog(state, system, _W1 * dt)
    leapfrog(state, system, _W0 * dt)
    leapfrog(state, system, _W1 * dt)


INTEGRATORS = {"leapfrog": leapfrog, "euler": euler, "yoshida4": yoshida4}
FORCE_PASSES = {"leapfrog": 1, "euler": 1, "yoshida4": 3}
ORDER = {"leapfrog": 2, "euler": 1, "yoshida4": 4}
