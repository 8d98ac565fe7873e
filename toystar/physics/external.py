"""External forces that act on each particle alone, as compiled passes."""

from numba import njit

from toystar.compile.chunked import chunked
from toystar.parallel import PARALLEL_MIN_PARTICLES


@njit(cache=True)
def _linear_rows(lo, hi, a, x, k):
    for i in range(lo, hi):
        for d in range(3):
            a[i, d] -= k * x[i, d]


_linear = chunked(_linear_rows, 4096, PARALLEL_MIN_PARTICLES)


def add_linear_force(a, x, k):
    """a += -k x (N, 3): a linear restoring force toward the origin, one pass (in
    parallel chunks from PARALLEL_MIN_PARTICLES on). No warning when it overflows: a
    blow-up is the watchdog's to report."""
    _linear(a, x, k)
