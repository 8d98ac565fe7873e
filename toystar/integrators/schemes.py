"""Time integrators, chosen by name. Each advances a State by dt under a System (the
scene's effects) and returns the index of the first particle whose position, velocity
or acceleration is no longer finite (-1 when all are): the watchdog's check, made in
the integrator's last pass over the particles rather than a pass of its own.

The system splits its acceleration into a linear part, applied here particle by
particle, and the rest:

  a = field(x) - k x - rate v

``system.spring_constant`` is k (a linear restoring force, a = -k x) and
``system.drag_rate`` the rate of a linear drag; ``system.field_acceleration(state)``
fills state.a with the rest (the pressure force) and returns False when there is none.
So every step is two fused passes over the particles around the field evaluation,
kick + drift and then the linear force + kick + the finiteness check, and a scene of
linear effects alone never leaves these passes.

The drag is never an explicit term (v += -rate v dt is unstable for rate dt > 2): a
kick solves v' = a - rate v exactly at fixed a, v <- exp(-rate t) v + a (1 -
exp(-rate t))/rate, so damping is stable for any rate dt, and a stiff drag gives the
right overdamped drift v -> a/rate. Without drag the kicks are the plain v += t a.

On entry and on exit state.a holds the acceleration at state.x, drag excluded.
"""

import math
from math import exp, expm1

import numpy as np
from numba import njit, prange

# Below PARALLEL_MIN_PARTICLES a serial loop is faster than a parallel launch; each
# element is computed by the same expression either way, so the choice never changes
# a result.
from toystar.neighbours.verlet import PARALLEL_MIN_PARTICLES
from toystar.state import State

_CHUNK = 4096
_NO_BACKUP = np.empty((0, 3))


@njit(cache=True)
def _drift_kick_rows(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved, lo, hi):
    save = x_saved.shape[0] > 0
    for i in range(lo, hi):
        for d in range(3):
            if save:
                x_saved[i, d] = x[i, d]
                v_saved[i, d] = v[i, d]
            xi = x[i, d] + drift_before * v[i, d]
            vi = decay * v[i, d] + weight * a[i, d]
            v[i, d] = vi
            x[i, d] = xi + drift_after * vi


@njit(parallel=True, cache=True)
def _drift_kick_parallel(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved):
    n = x.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _drift_kick_rows(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved,
                         c * _CHUNK, min(n, (c + 1) * _CHUNK))


def drift_kick(x, v, a, drift_before, decay, weight, drift_after, saved=None):
    """x += drift_before v; v <- decay v + weight a; x += drift_after v, in one pass.
    With `saved` (a State), x and v are first copied into saved.x and saved.v."""
    xs, vs = (_NO_BACKUP, _NO_BACKUP) if saved is None else (saved.x, saved.v)
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        _drift_kick_parallel(x, v, a, drift_before, decay, weight, drift_after, xs, vs)
    else:
        _drift_kick_rows(x, v, a, drift_before, decay, weight, drift_after, xs, vs, 0, x.shape[0])


@njit(cache=True)
def _kick_rows(x, v, a, with_field, k, decay, weight, lo, hi):
    """a <- (field or 0) - k x; v <- decay v + weight a; the first non-finite row or -1."""
    for i in range(lo, hi):
        s = 0.0
        for d in range(3):
            ai = (a[i, d] if with_field else 0.0) - k * x[i, d]
            vi = decay * v[i, d] + weight * ai
            a[i, d] = ai
            v[i, d] = vi
            s += x[i, d] * 0.0 + vi * 0.0 + ai * 0.0  # NaN and Inf survive * 0
        if s != 0.0:
            return i
    return -1


@njit(parallel=True, cache=True)
def _kick_parallel(x, v, a, with_field, k, decay, weight):
    n = x.shape[0]
    nchunks = (n + _CHUNK - 1) // _CHUNK
    bad = np.empty(nchunks, dtype=np.int64)
    for c in prange(nchunks):
        bad[c] = _kick_rows(x, v, a, with_field, k, decay, weight, c * _CHUNK, min(n, (c + 1) * _CHUNK))
    for c in range(nchunks):
        if bad[c] >= 0:
            return bad[c]
    return -1


def linear_kick(x, v, a, with_field, k, decay, weight):
    """a <- (a if with_field else 0) - k x; v <- decay v + weight a, in one pass that also
    returns the first particle with a non-finite x, v or a (-1 if none)."""
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        return _kick_parallel(x, v, a, with_field, k, decay, weight)
    return _kick_rows(x, v, a, with_field, k, decay, weight, 0, x.shape[0])


def kick_weights(t, rate):
    """(decay, weight) of the exact kick over t: v' = a - rate v at fixed a gives
    v <- exp(-rate t) v + a (1 - exp(-rate t))/rate (v + t a when rate = 0)."""
    if rate == 0.0:
        return 1.0, t
    return exp(-rate * t), -expm1(-rate * t) / rate


def accelerate(state, system, decay=1.0, weight=0.0):
    """state.a <- the system's acceleration at state.x (drag excluded), then the kick
    v <- decay v + weight a (none by default); returns the first particle with a
    non-finite x, v or a, or -1."""
    with_field = system.field_acceleration(state)
    return linear_kick(state.x, state.v, state.a, with_field, system.spring_constant, decay, weight)


def _leapfrog(state, system, dt, rate, saved=None):
    decay, weight = kick_weights(0.5 * dt, rate)
    drift_kick(state.x, state.v, state.a, 0.0, decay, weight, dt, saved)
    return accelerate(state, system, decay, weight)


def leapfrog(state, system, dt, saved=None):
    """Kick-drift-kick leapfrog, 2nd order and symplectic (conformally symplectic with
    drag), with damped kicks of dt/2 around the drift."""
    return _leapfrog(state, system, dt, system.drag_rate, saved)


def euler(state, system, dt, saved=None):
    """Explicit Euler, 1st order: x += dt v_n, then the damped kick with a(x_n)."""
    decay, weight = kick_weights(dt, system.drag_rate)
    drift_kick(state.x, state.v, state.a, dt, decay, weight, 0.0, saved)
    return accelerate(state, system)


_W1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_W0 = 1.0 - 2.0 * _W1


def yoshida4(state, system, dt, saved=None):
    """Yoshida's 4th-order symplectic composition of three leapfrog steps
    (w1, w0, w1) dt with w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1; three force passes a step.

    The middle step runs backwards in time (w0 < 0), where a drag would amplify
    (exp(+rate |w0| dt)) and blow up for a stiff drag; so the drag acts as the exact
    factor exp(-rate dt/2) before and after the composition: 4th order in the forces,
    2nd order in the drag, stable for any rate dt."""
    damp = exp(-0.5 * system.drag_rate * dt)
    drift_kick(state.x, state.v, state.a, 0.0, damp, 0.0, 0.0, saved)
    bad = -1
    for w in (_W1, _W0, _W1):
        found = _leapfrog(state, system, w * dt, 0.0)
        bad = found if bad < 0 else bad
    drift_kick(state.x, state.v, state.a, 0.0, damp, 0.0, 0.0)
    return bad


INTEGRATORS = {"leapfrog": leapfrog, "euler": euler, "yoshida4": yoshida4}


class _Oscillator:
    """x'' = -omega^2 x with a drag a = -nu v, as the integrators see a System."""

    def __init__(self, omega, nu):
        self.spring_constant = omega * omega
        self.drag_rate = nu

    def field_acceleration(self, state):
        return False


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
        accelerate(state, system)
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
