"""The integrators' passes over the particles: kick and drift, fused where a step
makes both, and the watchdog's finiteness check folded into the last pass of a step
(a pass of its own would read every particle once more).

Below PARALLEL_MIN_PARTICLES a serial loop is faster than a parallel launch; each
element is computed by the same expression either way, so the choice never changes a
result.
"""

from numba import njit

from toystar.compile.chunked import chunked
from toystar.parallel import PARALLEL_MIN_PARTICLES


@njit(cache=True)
def _kick_drift_rows(lo, hi, x, v, a, drift_before, decay, weight, drift_after, x_saved, v_saved, save):
    for i in range(lo, hi):
        for d in range(3):
            if save:
                x_saved[i, d] = x[i, d]
                v_saved[i, d] = v[i, d]
            xi = x[i, d] + drift_before * v[i, d]
            vi = decay * v[i, d] + weight * a[i, d]
            v[i, d] = vi
            x[i, d] = xi + drift_after * vi


_kick_drift = chunked(_kick_drift_rows, 4096, PARALLEL_MIN_PARTICLES)


def kick_drift(state, drift_before, decay, weight, drift_after, saved=None):
    """x += drift_before v; v <- decay v + weight a (the kick); x += drift_after v, in
    one pass. With `saved` (a State), x and v are first copied into saved.x, saved.v."""
    save = saved is not None
    xs, vs = (saved.x, saved.v) if save else (state.x, state.v)
    _kick_drift(state.x, state.v, state.a, drift_before, decay, weight, drift_after, xs, vs, save)


@njit(cache=True)
def _kick_rows(lo, hi, x, v, a, decay, weight):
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


_kick = chunked(_kick_rows, 4096, PARALLEL_MIN_PARTICLES, first_found=True)


def kick(state, decay, weight):
    """v <- decay v + weight a, in one pass that also returns the first particle with a
    non-finite x, v or a, or an overflowing x^2 or v^2 (-1 if none): the watchdog's
    check."""
    return _kick(state.x, state.v, state.a, decay, weight)
