"""External forces that act on each particle alone, as compiled passes."""

from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES

_CHUNK = 4096


@njit(cache=True)
def _linear_rows(a, x, k, lo, hi):
    for i in range(lo, hi):
        for d in range(3):
            a[i, d] -= k * x[i, d]


@njit(parallel=True, cache=True)
def _linear_parallel(a, x, k):
    n = x.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        _linear_rows(a, x, k, c * _CHUNK, min(n, (c + 1) * _CHUNK))


def add_linear_force(a, x, k):
    """a += -k x (N, 3): a linear restoring force toward the origin, one pass (in
    parallel chunks from PARALLEL_MIN_PARTICLES on). No warning when it overflows: a
    blow-up is the watchdog's to report."""
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        _linear_parallel(a, x, k)
    else:
        _linear_rows(a, x, k, 0, x.shape[0])
