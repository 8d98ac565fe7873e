"""The one chunked dispatch of a loop over the particles: a prange over chunks of
`chunk` particles, each chunk a serial run of the loop's row function, so that each
thread writes only its own particles and every element is computed by the same
expression as in the serial loop (the result never depends on the number of threads);
serial below a size threshold (toystar/parallel.py).

``chunked(rows, chunk, min_particles)`` takes a compiled ``rows(lo, hi, *args)`` (the
loop over particles lo..hi-1) and returns the dispatch, called with ``*args``. The
parallel loop is a specialised copy (toystar/compile/specialise.py) of one template
with `rows` and `chunk` bound, named by `rows`'s qualified name and the digest of its
source file, so numba's on-disk cache serves it to a second process without a compile
and never serves a stale one (tests/test_compile_cache.py).

Here, not in toystar/parallel.py, because it needs specialise (this package).
"""

import hashlib
from pathlib import Path

import numpy as np
from numba import prange

from toystar.compile.specialise import specialise

ROWS = CHUNK = None  # bound in each copy of the templates


def _all_chunks(*args):
    n = args[0].shape[0]
    for c in prange((n + CHUNK - 1) // CHUNK):
        ROWS(c * CHUNK, min(n, (c + 1) * CHUNK), *args)


def _first_found(*args):
    """The first chunk's non-negative result (a row found), or -1."""
    n = args[0].shape[0]
    nchunks = (n + CHUNK - 1) // CHUNK
    found = np.empty(nchunks, dtype=np.int64)
    for c in prange(nchunks):
        found[c] = ROWS(c * CHUNK, min(n, (c + 1) * CHUNK), *args)
    for c in range(nchunks):
        if found[c] >= 0:
            return found[c]
    return -1


def _name(rows, chunk):
    f = rows.py_func
    digest = hashlib.sha256(f"{f.__module__}.{f.__qualname__}".encode())
    digest.update(Path(f.__code__.co_filename).read_bytes())
    return f"chunked_{f.__name__}_{chunk}_{digest.hexdigest()[:12]}"


class Chunked:
    """``loop(*args)``: rows(0, n, *args) below min_particles (n = len(args[0])), else
    the parallel chunks; ``loop.run(n, *args)`` chooses by a given n. With
    first_found, rows returns a row index or -1 and so does the loop (the first found)."""

    def __init__(self, rows, chunk, min_particles, first_found=False):
        self.rows, self.chunk, self.min_particles = rows, chunk, min_particles
        template = _first_found if first_found else _all_chunks
        self.parallel = specialise(template, _name(rows, chunk), parallel=True, ROWS=rows, CHUNK=chunk)
        self.rows_loaded = False

    def __call__(self, *args):
        n = args[0].shape[0]
        if n < self.min_particles:  # (run's tests, not a call of run: a frame less per loop)
            return self.rows(0, n, *args)
        if self.rows_loaded:
            return self.parallel(*args)
        return self.run(n, *args)

    def run(self, n, *args):
        if n < self.min_particles:
            return self.rows(0, args[0].shape[0], *args)
        if not self.rows_loaded:
            # the row loop before the parallel one, in every process: numba's cached
            # parallel loop carries its own copy of the row loop, optimised otherwise
            # (sums in another order), which it runs when the row loop is not loaded
            # yet; in the process that compiled them the row loop always was
            self.rows(0, 0, *args)
            self.rows_loaded = True
        return self.parallel(*args)


def chunked(rows, chunk, min_particles, first_found=False):
    """The chunked dispatch of `rows` (Chunked)."""
    return Chunked(rows, chunk, min_particles, first_found)
