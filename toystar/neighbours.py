"""Neighbour search: a hashed cell list feeding a Verlet neighbour list.

Particles are binned into cubic cells of the list radius; cells are found through a
hash table of about 2N slots, so the memory never grows with the bounding box (a
particle flung to |x| = 1e6 costs one slot, not a grid of 1e7^3 cells). The Verlet
list holds, for every particle, all others closer than ``radius`` = h + skin, in
CSR form (``start[i]:start[i+1]`` into ``index``). It stays valid until some
particle has moved more than skin/2 from where it was when the list was built.

The order of a particle's neighbours depends only on the positions the list was
built from, so a run resumed from a snapshot that stores those positions rebuilds
exactly the same list and reproduces the uninterrupted run bit for bit.
"""

from math import floor

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _cell_hash(cx, cy, cz, mask):
    return ((cx * 73856093) ^ (cy * 19349663) ^ (cz * 83492791)) & mask


@njit(cache=True)
def build_cells(x, cell_size):
    """Bin particles into hashed cells of side cell_size.

    Returns (cells, bucket_start, order, mask): each particle's integer cell
    coordinates (N, 3); for every hash bucket b the particles order[bucket_start[b]:
    bucket_start[b+1]], in increasing index.
    """
    n = x.shape[0]
    table = 16
    while table < 2 * n:
        table *= 2
    mask = table - 1
    cells = np.empty((n, 3), dtype=np.int64)
    bucket = np.empty(n, dtype=np.int64)
    counts = np.zeros(table + 1, dtype=np.int64)
    for i in range(n):
        for d in range(3):
            cells[i, d] = np.int64(floor(x[i, d] / cell_size))
        b = _cell_hash(cells[i, 0], cells[i, 1], cells[i, 2], mask)
        bucket[i] = b
        counts[b + 1] += 1
    for b in range(table):
        counts[b + 1] += counts[b]
    fill = counts[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[bucket[i]]] = i
        fill[bucket[i]] += 1
    return cells, counts, order, mask


@njit(cache=True)
def _scan_neighbours(i, x, radius, cells, bucket_start, order, mask, out):
    """Visit the 27 cells around particle i; write neighbours j != i with r < radius
    into out (when out has room) and return how many there are."""
    seen = np.empty(27, dtype=np.int64)
    nseen = 0
    found = 0
    r2max = radius * radius
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                b = _cell_hash(cells[i, 0] + dx, cells[i, 1] + dy, cells[i, 2] + dz, mask)
                # two neighbouring cells may share a hash bucket: visit each bucket once
                dup = False
                for s in range(nseen):
                    if seen[s] == b:
                        dup = True
                        break
                if dup:
                    continue
                seen[nseen] = b
                nseen += 1
                for k in range(bucket_start[b], bucket_start[b + 1]):
                    j = order[k]
                    if j == i:
                        continue
                    r2 = ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                          + (x[i, 2] - x[j, 2]) ** 2)
                    if r2 < r2max:
                        if found < out.shape[0]:
                            out[found] = j
                        found += 1
    return found


@njit(parallel=True, cache=True)
def build_verlet_list(x, radius):
    """All pairs closer than radius, as a CSR list (start (N+1,), index (pairs,) int32)."""
    n = x.shape[0]
    cells, bucket_start, order, mask = build_cells(x, radius)
    counts = np.empty(n, dtype=np.int64)
    empty = np.empty(0, dtype=np.int32)
    for i in prange(n):
        counts[i] = _scan_neighbours(i, x, radius, cells, bucket_start, order, mask, empty)
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        start[i + 1] = start[i] + counts[i]
    index = np.empty(start[n], dtype=np.int32)
    for i in prange(n):
        _scan_neighbours(i, x, radius, cells, bucket_start, order, mask,
                         index[start[i]:start[i + 1]])
    return start, index


@njit(cache=True)
def brute_force_pairs(x, radius):
    """The O(N^2) reference: all pairs closer than radius, in the CSR form above."""
    n = x.shape[0]
    r2max = radius * radius
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for j in range(n):
            if j != i and ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                           + (x[i, 2] - x[j, 2]) ** 2) < r2max:
                counts[i + 1] += 1
    for i in range(n):
        counts[i + 1] += counts[i]
    index = np.empty(counts[n], dtype=np.int32)
    k = 0
    for i in range(n):
        for j in range(n):
            if j != i and ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                           + (x[i, 2] - x[j, 2]) ** 2) < r2max:
                index[k] = j
                k += 1
    return counts, index


@njit(parallel=True, cache=True)
def max_displacement2(x, x_ref):
    """Largest squared distance any particle has moved from x_ref."""
    n = x.shape[0]
    d2 = np.empty(n)
    for i in prange(n):
        d2[i] = (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2
    return d2.max() if n else 0.0


class VerletList:
    """A neighbour list of radius h + skin that rebuilds itself only when needed.

    ``update(x)`` returns True when it rebuilt. ``x_ref`` is the set of positions the
    list was built from; ``restore(x_ref)`` rebuilds the identical list on resume.
    """

    def __init__(self, h, skin_fraction=0.25):
        self.h = h
        self.skin = skin_fraction * h
        self.x_ref = None
        self.start = None
        self.index = None
        self.builds = 0

    def restore(self, x_ref):
        self.x_ref = np.array(x_ref, dtype=np.float64)
        self.start, self.index = build_verlet_list(self.x_ref, self.h + self.skin)
        self.builds += 1

    def update(self, x):
        if self.x_ref is not None and max_displacement2(x, self.x_ref) <= (0.5 * self.skin) ** 2:
            return False
        self.restore(x)
        return True

    @property
    def pairs(self):
        return 0 if self.index is None else self.index.shape[0]
