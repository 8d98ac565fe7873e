"""Particles sorted into cells.

Particles are binned into cubic cells of a given side (the largest search radius)
and sorted by cell with a stable radix sort, so the order is a function of the
positions alone. The cells are folded onto a periodic grid of P^3 buckets, P a power
of two with P^3 >= N/2: bucket (cx mod P, cy mod P, cz mod P), numbered with x
fastest. Memory therefore never grows with the bounding box (a particle flung to
|x| = 1e6 shares a bucket with others and costs one extra distance test, not a grid of
1e7^3 cells), and the three cells cx-1, cx, cx+1 of a row are one contiguous run of the
sorted particles, so a particle's 27 neighbouring cells are 9 runs.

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
def _bucket_rows(x, inv, period, bucket, lo, hi):
    mask = period - 1
    for i in range(lo, hi):
        bucket[i] = (((_cell(x[i, 2], inv) & mask) * period + (_cell(x[i, 1], inv) & mask)) * period
                     + (_cell(x[i, 0], inv) & mask))


@njit(parallel=True, cache=True)
def _bucket_parallel(x, inv, period, bucket):
    n = x.shape[0]
    chunk = 4096
    for c in prange((n + chunk - 1) // chunk):
        _bucket_rows(x, inv, period, bucket, c * chunk, min(n, (c + 1) * chunk))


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
    (cx, cy, cz) with b = ((cz mod P) P + (cy mod P)) P + (cx mod P).
    """
    n = x.shape[0]
    period = grid_period(n)
    bucket = np.empty(n, dtype=np.int64)
    if n >= PARALLEL_MIN_PARTICLES:
        _bucket_parallel(x, 1.0 / cell_size, period, bucket)
    else:
        _bucket_rows(x, 1.0 / cell_size, period, bucket, 0, n)
    nbuckets = period * period * period
    perm, cell_start, sorted_bucket = _sort_buckets(bucket, int(nbuckets - 1).bit_length(), nbuckets)
    return perm, cell_start, period, sorted_bucket


@njit(cache=True)
def _most_candidates_rows(cell_start, period, lo, hi):
    mask = period - 1
    most = 0
    for b in range(lo, hi):
        if cell_start[b + 1] == cell_start[b]:
            continue
        bx = b & mask
        by = (b // period) & mask
        bz = b // (period * period)
        c = 0
        for dz in range(-1, 2):
            for dy in range(-1, 2):
                row = (((bz + dz) & mask) * period + ((by + dy) & mask)) * period
                for dx in range(-1, 2):
                    bb = row + ((bx + dx) & mask)
                    c += cell_start[bb + 1] - cell_start[bb]
        most = max(most, c)
    return most


@njit(parallel=True, cache=True)
def _most_candidates_parallel(cell_start, period):
    nb = cell_start.shape[0] - 1
    chunk = 1 << 14
    most = np.zeros((nb + chunk - 1) // chunk, dtype=np.int64)
    for c in prange(most.shape[0]):
        most[c] = _most_candidates_rows(cell_start, period, c * chunk, min(nb, (c + 1) * chunk))
    return most.max()


def most_candidates(cell_start, period):
    """The largest number of particles in the 27 buckets around any bucket (the max
    is exact in any order)."""
    nb = cell_start.shape[0] - 1
    if nb >= 2 * PARALLEL_MIN_PARTICLES:
        return _most_candidates_parallel(cell_start, period)
    return _most_candidates_rows(cell_start, period, 0, nb)
