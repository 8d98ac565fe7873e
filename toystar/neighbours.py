"""Neighbour search: particles sorted into cells, and a Verlet list with a skin.

Cells. Particles are binned into cubic cells of side ``radius`` and sorted by cell
(a counting sort, stable, so the order is a function of the positions alone). The
cells are folded onto a periodic grid of P^3 buckets, P a power of two with
P^3 >= N/2: bucket (cx mod P, cy mod P, cz mod P), numbered with x fastest. Memory
therefore never grows with the bounding box (a particle flung to |x| = 1e6 shares a
bucket with others and costs one extra distance test, not a grid of 1e7^3 cells),
and the three cells cx-1, cx, cx+1 of a row are one contiguous run of the sorted
particles, so a particle's 27 neighbouring cells are 9 runs.

Verlet list. For every particle (numbered in cell order), all others closer than
``radius`` = h + skin, in CSR form: ``index[start[k]:start[k+1]]``, uint32, in the
fixed order of the runs. It stays valid until some particle has moved more than
skin/2 from where it was when the list was built (``x_ref``): no pair further apart
than h + skin can then have come closer than h.

Sorting by cell puts particles that are neighbours in space next to each other in
memory, which is what keeps the cost per particle flat up to N = 10^6 (the SPH loops
read the sorted copies ``X``, ``Y``, ``Z``, ``m`` of the positions and masses).

Everything here is a deterministic function of ``x_ref``: a run resumed from a
snapshot that stores ``x_ref`` rebuilds exactly the same order and list and
reproduces the uninterrupted run bit for bit. Parallel loops write only their own
particles' entries.
"""

from math import floor

import numpy as np
from numba import njit, prange

# elementwise loops (gather, displacement) run serially below this many particles:
# there a parallel launch (~6 us on 2 threads) costs more than the loop itself
PARALLEL_MIN_PARTICLES = 20000


@njit(cache=True)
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
def sort_into_cells(x, cell_size):
    """Counting sort of the particles by bucket.

    Returns (perm, cell_start, P): the sorted particle k is particle perm[k] of x;
    the particles of bucket b are the sorted ones cell_start[b]:cell_start[b+1]
    (in increasing original index); P is the grid period.
    """
    n = x.shape[0]
    period = grid_period(n)
    mask = period - 1
    inv = 1.0 / cell_size
    bucket = np.empty(n, dtype=np.int64)
    cell_start = np.zeros(period * period * period + 1, dtype=np.int64)
    for i in range(n):
        b = (((_cell(x[i, 2], inv) & mask) * period + (_cell(x[i, 1], inv) & mask)) * period
             + (_cell(x[i, 0], inv) & mask))
        bucket[i] = b
        cell_start[b + 1] += 1
    for b in range(cell_start.shape[0] - 1):
        cell_start[b + 1] += cell_start[b]
    fill = cell_start[:-1].copy()
    perm = np.empty(n, dtype=np.int64)
    for i in range(n):
        perm[fill[bucket[i]]] = i
        fill[bucket[i]] += 1
    return perm, cell_start, period


@njit(cache=True)
def _runs(xi, yi, zi, inv, cell_start, period, lo, hi):
    """The runs of sorted particles in the 27 cells around a point: fills lo/hi
    (at least 27 slots) and returns how many runs there are (9, or more where a row
    wraps around the periodic grid)."""
    mask = period - 1
    cx = _cell(xi, inv)
    bx = cx & mask
    cy = _cell(yi, inv)
    cz = _cell(zi, inv)
    nruns = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            row = (((cz + dz) & mask) * period + ((cy + dy) & mask)) * period
            if 0 < bx < mask:  # the row's three cells are adjacent buckets
                lo[nruns] = cell_start[row + bx - 1]
                hi[nruns] = cell_start[row + bx + 2]
                nruns += 1
            else:
                for dx in range(-1, 2):
                    b = row + ((cx + dx) & mask)
                    lo[nruns] = cell_start[b]
                    hi[nruns] = cell_start[b + 1]
                    nruns += 1
    return nruns


@njit(parallel=True, cache=True)
def build_verlet_list(x, radius):
    """All pairs closer than radius, in cell order.

    x (N, 3) positions. Returns (perm, start, index): the sorted particle k is
    particle perm[k] of x; its neighbours are the sorted particles
    index[start[k]:start[k+1]] (uint32; never k itself).
    """
    n = x.shape[0]
    perm, cell_start, period = sort_into_cells(x, radius)
    inv = 1.0 / radius
    r2max = radius * radius
    X = np.empty(n)
    Y = np.empty(n)
    Z = np.empty(n)
    for k in range(n):
        X[k] = x[perm[k], 0]
        Y[k] = x[perm[k], 1]
        Z[k] = x[perm[k], 2]
    # pass 1: count each particle's neighbours (and its candidates, to size pass 2's rows)
    chunk = 256
    nchunks = (n + chunk - 1) // chunk
    counts = np.empty(n, dtype=np.int64)
    candidates = np.empty(n, dtype=np.int64)
    for c in prange(nchunks):
        lo = np.empty(27, dtype=np.int64)
        hi = np.empty(27, dtype=np.int64)
        for k in range(c * chunk, min(n, (c + 1) * chunk)):
            xi, yi, zi = X[k], Y[k], Z[k]
            nruns = _runs(xi, yi, zi, inv, cell_start, period, lo, hi)
            found = 0
            seen = 0
            for r in range(nruns):
                seen += hi[r] - lo[r]
                for j in range(lo[r], hi[r]):
                    found += ((xi - X[j]) ** 2 + (yi - Y[j]) ** 2 + (zi - Z[j]) ** 2) < r2max
            counts[k] = found - 1  # k itself was counted (distance 0)
            candidates[k] = seen
    start = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        start[k + 1] = start[k] + counts[k]
    index = np.empty(start[n], dtype=np.uint32)
    # pass 2: write them, branch-free into a scratch row (every candidate is stored,
    # the slot advances only for a neighbour), then copy the row into the list
    width = (candidates.max() if n else 0) + 1
    for c in prange(nchunks):
        lo = np.empty(27, dtype=np.int64)
        hi = np.empty(27, dtype=np.int64)
        row = np.empty(width, dtype=np.uint32)
        for k in range(c * chunk, min(n, (c + 1) * chunk)):
            xi, yi, zi = X[k], Y[k], Z[k]
            nruns = _runs(xi, yi, zi, inv, cell_start, period, lo, hi)
            o = 0
            for r in range(nruns):
                for j in range(lo[r], hi[r]):
                    row[o] = j
                    o += (((xi - X[j]) ** 2 + (yi - Y[j]) ** 2 + (zi - Z[j]) ** 2) < r2max) & (j != k)
            for t in range(o):
                index[start[k] + t] = row[t]
    return perm, start, index


@njit(cache=True)
def brute_force_pairs(x, radius):
    """The O(N^2) reference: all pairs closer than radius, as a CSR list
    (start (N+1,), index) in the original particle numbering."""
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


@njit(cache=True)
def _gather_rows(x, m, x_ref, perm, X, Y, Z, ms, lo, hi):
    d2max = 0.0
    for k in range(lo, hi):
        i = perm[k]
        X[k] = x[i, 0]
        Y[k] = x[i, 1]
        Z[k] = x[i, 2]
        ms[k] = m[i]
        d2max = max(d2max, (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2
                    + (x[i, 2] - x_ref[i, 2]) ** 2)
    return d2max


@njit(cache=True)
def gather_sorted(x, m, x_ref, perm, X, Y, Z, ms):
    """Copy positions and masses into cell order (X[k] = x[perm[k], 0], ...) and
    return the largest squared distance any particle has moved from x_ref."""
    return _gather_rows(x, m, x_ref, perm, X, Y, Z, ms, 0, x.shape[0])


@njit(parallel=True, cache=True)
def gather_sorted_parallel(x, m, x_ref, perm, X, Y, Z, ms):
    """gather_sorted in parallel chunks (the max is exact in any order)."""
    n = x.shape[0]
    chunk = 4096
    nchunks = (n + chunk - 1) // chunk
    d2 = np.zeros(nchunks)
    for c in prange(nchunks):
        d2[c] = _gather_rows(x, m, x_ref, perm, X, Y, Z, ms, c * chunk, min(n, (c + 1) * chunk))
    return d2.max() if nchunks else 0.0


class VerletList:
    """A neighbour list of radius h + skin, in cell order, that rebuilds itself only
    when needed.

    ``update(x, m)`` copies the positions and masses into cell order (``X``, ``Y``,
    ``Z``, ``m``) and rebuilds the list first if some particle has moved more than
    skin/2 from ``x_ref``, the positions the list was built from; it returns True when
    it rebuilt. ``restore(x_ref)`` rebuilds the identical list on resume.
    """

    def __init__(self, h, skin_fraction=0.25):
        self.h = h
        self.skin = skin_fraction * h
        self.x_ref = None
        self.perm = self.start = self.index = None
        self.X = self.Y = self.Z = self.m = None
        self.builds = 0

    def restore(self, x_ref):
        self.x_ref = np.array(x_ref, dtype=np.float64)
        self.perm, self.start, self.index = build_verlet_list(self.x_ref, self.h + self.skin)
        n = self.x_ref.shape[0]
        if self.X is None or self.X.shape[0] != n:
            self.X, self.Y, self.Z, self.m = (np.empty(n) for _ in range(4))
        self.builds += 1

    def update(self, x, m):
        rebuilt = False
        if self.x_ref is None or self.x_ref.shape != x.shape:
            self.restore(x)
            rebuilt = True
        gather = gather_sorted_parallel if x.shape[0] >= PARALLEL_MIN_PARTICLES else gather_sorted
        if gather(x, m, self.x_ref, self.perm, self.X, self.Y, self.Z, self.m) > (0.5 * self.skin) ** 2:
            self.restore(x)
            gather(x, m, self.x_ref, self.perm, self.X, self.Y, self.Z, self.m)
            rebuilt = True
        return rebuilt

    @property
    def pairs(self):
        return 0 if self.index is None else self.index.shape[0]
