"""Particles sorted into cells.

Particles are binned into cubic cells of a given side (the largest search radius)
and sorted by cell with a stable radix sort, so the order is a function of the
positions alone. The cells are folded onto a periodic grid of P^3 buckets, P a power
of two with P^3 >= N/2: bucket (cx mod P, cy mod P, cz mod P), numbered with x
fastest. Memory therefore never grows with the bounding box (a particle flung to
|x| = 1e6 shares a bucket with others and costs one extra distance test, not a grid of
1e7^3 cells), and the three cells cx-1, cx, cx+1 of a row are one contiguous run of the
sorted particles, so a particle's 27 neighbouring cells are 9 runs. The cells are
counted from the particles' lowest corner (cx = 1 there), so a star narrower than P - 2
cells has no row that wraps around the grid: a wrapped row is three runs, and a star
centred on x = 0 had them through its densest cells.

Sorting by cell puts particles that are neighbours in space next to each other in
memory, which keeps the cost per particle flat up to N = 10^6.
"""

from math import floor

import numpy as np
from numba import njit, prange

from toystar.parallel import PARALLEL_MIN_PARTICLES


def grid_period(n):
    """P, a power of two >= 4 with P^3 >= n/2: the periodic bucket grid is P^3."""
    p = 4
    while 2 * p * p * p < n:
        p *= 2
    return p


@njit(cache=True)
def _cell(x, inv_size):
    return np.int64(floor(x * inv_size))


@njit(cache=True)
def _first_cells(x, inv):
    """The cell of the particles' lowest corner, less one, on each axis (0 where the
    corner is not finite or beyond 2^52 cells: the cells are then counted from x = 0)."""
    first = np.zeros(3, dtype=np.int64)
    if x.shape[0] == 0:
        return first
    lx, ly, lz = x[0, 0], x[0, 1], x[0, 2]
    for i in range(1, x.shape[0]):  # one pass over the rows of x
        lx = min(lx, x[i, 0])
        ly = min(ly, x[i, 1])
        lz = min(lz, x[i, 2])
    for d, low in enumerate((lx, ly, lz)):
        if abs(low * inv) < 2.0 ** 52:
            first[d] = _cell(low, inv) - 1
    return first


@njit(cache=True)
def _bucket_rows(x, inv, first, period, bucket, lo, hi):
    mask = period - 1
    fx, fy, fz = first[0], first[1], first[2]
    for i in range(lo, hi):
        bucket[i] = ((((_cell(x[i, 2], inv) - fz) & mask) * period + ((_cell(x[i, 1], inv) - fy) & mask)) * period
                     + ((_cell(x[i, 0], inv) - fx) & mask))


@njit(parallel=True, cache=True)
def _bucket_parallel(x, inv, first, period, bucket):
    n = x.shape[0]
    chunk = 4096
    for c in prange((n + chunk - 1) // chunk):
        _bucket_rows(x, inv, first, period, bucket, c * chunk, min(n, (c + 1) * chunk))


_RADIX_BITS = 11


@njit(cache=True)
def _radix_sort(keys, nbits):
    """(perm, sorted keys): a stable LSD radix sort of non-negative keys < 2^nbits, in
    passes of _RADIX_BITS bits. Each pass counts into and scatters to 2048 places,
    which stay in cache, where one counting sort over all P^3 buckets would make
    random accesses over the whole count array."""
    n = keys.shape[0]
    perm = np.arange(n)
    keys = keys.copy()
    perm_next = np.empty(n, dtype=np.int64)
    keys_next = np.empty(n, dtype=np.int64)
    radix = 1 << _RADIX_BITS
    shift = 0
    while shift < nbits:
        place = np.zeros(radix + 1, dtype=np.int64)
        for k in range(n):
            place[((keys[k] >> shift) & (radix - 1)) + 1] += 1
        for d in range(radix):
            place[d + 1] += place[d]
        for k in range(n):
            d = (keys[k] >> shift) & (radix - 1)
            perm_next[place[d]] = perm[k]
            keys_next[place[d]] = keys[k]
            place[d] += 1
        perm, perm_next = perm_next, perm
        keys, keys_next = keys_next, keys
        shift += _RADIX_BITS
    return perm, keys


@njit(cache=True)
def _sort_buckets(bucket, nbits, nbuckets):
    """(perm, cell_start, sorted buckets) of the particles' buckets (one compiled call:
    each entry point a process loads from the cache costs milliseconds)."""
    perm, sorted_bucket = _radix_sort(bucket, nbits)
    cell_start = np.empty(nbuckets + 1, dtype=np.int64)
    k = 0
    n = sorted_bucket.shape[0]
    for b in range(nbuckets + 1):
        while k < n and sorted_bucket[k] < b:
            k += 1
        cell_start[b] = k
    return perm, cell_start, sorted_bucket


def sort_into_cells(x, cell_size):
    """Stable sort of the particles by bucket.

    Returns (perm, cell_start, P, bucket): the sorted particle k is particle perm[k]
    of x and lies in bucket[k];
    the particles of bucket b are the sorted ones cell_start[b]:cell_start[b+1]
    (in increasing original index); P is the grid period. Bucket b holds the cells
    (cx, cy, cz) with b = ((cz mod P) P + (cy mod P)) P + (cx mod P), the cells
    counted from the particles' lowest corner (_first_cells).
    """
    n = x.shape[0]
    period = grid_period(n)
    bucket = np.empty(n, dtype=np.int64)
    first = _first_cells(x, 1.0 / cell_size)
    if n >= PARALLEL_MIN_PARTICLES:
        _bucket_parallel(x, 1.0 / cell_size, first, period, bucket)
    else:
        _bucket_rows(x, 1.0 / cell_size, first, period, bucket, 0, n)
    nbuckets = period * period * period
    perm, cell_start, sorted_bucket = _sort_buckets(bucket, int(nbuckets - 1).bit_length(), nbuckets)
    return perm, cell_start, period, sorted_bucket


@njit(cache=True)
def most_candidates(bucket):
    """A bound on the particles in the 27 buckets around any bucket: 27 times the most
    in one (`bucket` the sorted particles' buckets, so one pass over their runs). The
    exact largest sum over all P^3 buckets' neighbourhoods cost 1 ms a build at
    N = 10^5; the bound only sizes the build's buffers."""
    most = 0
    run = 0
    for k in range(bucket.shape[0]):
        run = run + 1 if k and bucket[k] == bucket[k - 1] else 1
        most = max(most, run)
    return 27 * most
