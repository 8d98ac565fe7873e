"""The integrators' passes over the particles: kick and drift, fused where a step
makes both, and the watchdog's finiteness check folded into the last pass of a step
(a pass of its own would read every particle once more).

Below PARALLEL_MIN_PARTICLES a serial loop is faster than a parallel launch; each
element is computed by the same expression either way, so the choice never changes a
result.
"""

import numpy as np
from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES

_CHUNK = 4096


@njit(cache=True)
def _kick_drift_rows(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved, save, lo, hi):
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
def _kick_drift_parallel(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved, save):
    n = x.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _kick_drift_rows(x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved, save,
                         c * _CHUNK, min(n, (c + 1) * _CHUNK))


def kick_drift(state, drift_before, decay, weight, drift_after, saved=None):
    """x += drift_before v; v <- decay v + weight a (the kick); x += drift_after v, in
    one pass. With `saved` (a State), x and v are first copied into saved.x, saved.v."""
    save = saved is not None
    xs, vs = (saved.x, saved.v) if save else (state.x, state.v)
    args = (state.x, state.v, state.a, drift_before, decay, weight, drift_after, xs, vs, save)
    if state.n >= PARALLEL_MIN_PARTICLES:
        _kick_drift_parallel(*args)
    else:
        _kick_drift_rows(*args, 0, state.n)


@njit(cache=True)
def _kick_rows(x, v, a, decay, weight, lo, hi):
    """v <- decay v + weight a; the first row with a non-finite x, v or a, or one whose
    x^2 or v^2 overflows (its kinetic or potential energy would), or -1."""
    for i in range(lo, hi):
        s = 0.0
        for d in range(3):
            vi = decay * v[i, d] + weight * a[i, d]
            v[i, d] = vi
            # NaN and Inf survive * 0, and so does a square past the float range: the
            # step an energy overflows is caught, not the next diagnostics row
            s += x[i, d] * x[i, d] * 0.0 + vi * vi * 0.0 + a[i, d] * 0.0
        if s != 0.0:
            return i
    return -1


@njit(parallel=True, cache=True)
def _kick_parallel(x, v, a, decay, weight):
    n = x.shape[0]
    nchunks = (n + _CHUNK - 1) // _CHUNK
    bad = np.empty(nchunks, dtype=np.int64)
    for c in prange(nchunks):
        bad[c] = _kick_rows(x, v, a, decay, weight, c * _CHUNK, min(n, (c + 1) * _CHUNK))
    for c in range(nchunks):
        if bad[c] >= 0:
            return bad[c]
    return -1


def kick(state, decay, weight):
    """v <- decay v + weight a, in one pass that also returns the first particle with a
    non-finite x, v or a, or an overflowing x^2 or v^2 (-1 if none): the watchdog's
    check."""
    if state.n >= PARALLEL_MIN_PARTICLES:
        return _kick_parallel(state.x, state.v, state.a, decay, weight)
    return _kick_rows(state.x, state.v, state.a, decay, weight, 0, state.n)
