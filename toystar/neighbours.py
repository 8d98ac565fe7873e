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

from math import floor, sqrt

import numpy as np
from numba import njit, prange

# Elementwise loops (gather, scatter, kick, drift) run serially below this many
# particles: there a parallel launch costs more than the loop itself.
PARALLEL_MIN_PARTICLES = 20000
# The list build and the SPH sums run on one thread below this many particles: a pass
# then takes ~0.1 ms, and waking numba's second OpenMP thread for it costs about as
# much (measured: the production run took 1.4 s on 2 threads, 1.0 s on one). The
# choice depends on N alone, never on the number of threads.
PARALLEL_SUMS_MIN_PARTICLES = 4000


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

    Returns (perm, cell_start, P, bucket): the sorted particle k is particle perm[k]
    of x and lies in bucket[k];
    the particles of bucket b are the sorted ones cell_start[b]:cell_start[b+1]
    (in increasing original index); P is the grid period. Bucket b holds the cells
    (cx, cy, cz) with b = ((cz mod P) P + (cy mod P)) P + (cx mod P).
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
    sorted_bucket = np.empty(n, dtype=np.int64)
    for i in range(n):
        perm[fill[bucket[i]]] = i
        sorted_bucket[fill[bucket[i]]] = bucket[i]
        fill[bucket[i]] += 1
    return perm, cell_start, period, sorted_bucket


@njit(cache=True)
def _gather_candidates(b, X, Y, Z, cell_start, period, CX, CY, CZ, CJ):
    """Copy the particles of the 27 buckets around bucket b (those of every particle in
    b: the buckets fold the cells onto the periodic grid) into the contiguous
    buffers CX, CY, CZ (positions) and CJ (sorted indices); return how many.

    Row by row (dz, dy), each row's three buckets cx-1, cx, cx+1 are one run of the
    sorted particles unless the row wraps around the grid. Every bucket is visited
    once: the 27 are distinct because P >= 4.
    """
    mask = period - 1
    bx = b & mask
    by = (b // period) & mask
    bz = b // (period * period)
    wraps = bx == 0 or bx == mask
    c = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            row = (((bz + dz) & mask) * period + ((by + dy) & mask)) * period
            for dx in range(3 if wraps else 1):
                if wraps:  # three separate runs, bx-1, bx, bx+1 folded onto the grid
                    lo = cell_start[row + ((bx + dx - 1) & mask)]
                    hi = cell_start[row + ((bx + dx - 1) & mask) + 1]
                else:
                    lo = cell_start[row + bx - 1]
                    hi = cell_start[row + bx + 2]
                for j in range(lo, hi):
                    CX[c] = X[j]
                    CY[c] = Y[j]
                    CZ[c] = Z[j]
                    CJ[c] = j
                    c += 1
    return c


@njit(cache=True)
def _distances(k, X, Y, Z, ncand, CX, CY, CZ, d2):
    """d2[t] = |x_k - x_t|^2 for the candidates: one contiguous loop, vectorised."""
    xi, yi, zi = X[k], Y[k], Z[k]
    for t in range(ncand):
        d2[t] = (xi - CX[t]) ** 2 + (yi - CY[t]) ** 2 + (zi - CZ[t]) ** 2


@njit(cache=True)
def _count_closer(ncand, d2, r2max):
    found = 0
    for t in range(ncand):
        found += d2[t] < r2max
    return found - 1  # the particle itself is a candidate, at distance 0


@njit(cache=True)
def _write_closer(k, ncand, d2, CJ, r2max, row):
    """Write the candidates closer than sqrt(r2max), k excluded, into row (room for
    ncand + 1); return how many. Branch-free: every candidate is stored, and the slot
    advances only for a neighbour."""
    o = 0
    for t in range(ncand):
        row[o] = CJ[t]
        o += (d2[t] < r2max) & (CJ[t] != k)
    return o


# a build writes each particle's neighbours in one pass into rows of fixed width when
# those rows take at most this many entries (64 MiB); beyond, it counts them first
SINGLE_PASS_MAX_ENTRIES = 1 << 24
_BUILD_CHUNK = 256


@njit(cache=True)
def _most_candidates(cell_start, period):
    """The largest number of particles in the 27 buckets around any bucket."""
    mask = period - 1
    most = 0
    nb = cell_start.shape[0] - 1
    for b in range(nb):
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


@njit(cache=True)
def _list_chunk(first, last, X, Y, Z, cell_start, period, bucket, r2max, width, out, start, counts,
                rows):
    """The neighbours of the sorted particles first:last. The candidates of a bucket
    are copied once for all its particles; then each particle's distances to them.
    With `start` empty, count them into `counts` (and with `rows`, write them there
    too); else write them at index[start[k]:] (`out` is the list)."""
    CX = np.empty(width)
    CY = np.empty(width)
    CZ = np.empty(width)
    CJ = np.empty(width, dtype=np.int64)
    d2 = np.empty(width)
    row = np.empty(width, dtype=np.uint32)
    ncand = 0
    current = -1
    for k in range(first, last):
        if bucket[k] != current:
            current = bucket[k]
            ncand = _gather_candidates(current, X, Y, Z, cell_start, period, CX, CY, CZ, CJ)
        _distances(k, X, Y, Z, ncand, CX, CY, CZ, d2)
        if start.shape[0] == 0 and rows.shape[0] == 0:
            counts[k] = _count_closer(ncand, d2, r2max)
        elif start.shape[0] == 0:
            counts[k] = _write_closer(k, ncand, d2, CJ, r2max, rows[k])
        else:
            for t in range(_write_closer(k, ncand, d2, CJ, r2max, row)):
                out[start[k] + t] = row[t]


@njit(cache=True)
def _pack_rows(first, last, rows, counts, start, out):
    for k in range(first, last):
        for t in range(counts[k]):
            out[start[k] + t] = rows[k, t]


@njit(cache=True)
def _sorted_copy(x, perm):
    n = x.shape[0]
    X = np.empty(n)
    Y = np.empty(n)
    Z = np.empty(n)
    for k in range(n):
        X[k] = x[perm[k], 0]
        Y[k] = x[perm[k], 1]
        Z[k] = x[perm[k], 2]
    return X, Y, Z


@njit(parallel=True, cache=True)
def _list_pass(X, Y, Z, cell_start, period, bucket, r2max, width, out, start, counts, rows):
    """_list_chunk over all particles, in parallel chunks (each writes its own rows)."""
    n = X.shape[0]
    for c in prange((n + _BUILD_CHUNK - 1) // _BUILD_CHUNK):
        _list_chunk(c * _BUILD_CHUNK, min(n, (c + 1) * _BUILD_CHUNK), X, Y, Z, cell_start, period,
                    bucket, r2max, width, out, start, counts, rows)


@njit(parallel=True, cache=True)
def _pack_pass(rows, counts, start, out):
    n = counts.shape[0]
    for c in prange((n + _BUILD_CHUNK - 1) // _BUILD_CHUNK):
        _pack_rows(c * _BUILD_CHUNK, min(n, (c + 1) * _BUILD_CHUNK), rows, counts, start, out)


def build_verlet_list(x, radius, single_pass_max=SINGLE_PASS_MAX_ENTRIES):
    """All pairs closer than radius, in cell order.

    x (N, 3) positions. Returns (perm, start, index): the sorted particle k is
    particle perm[k] of x; its neighbours are the sorted particles
    index[start[k]:start[k+1]] (uint32; never k itself). The list is the same
    whichever way it is built (single_pass_max only chooses the way).

    (Plain Python around small compiled passes: one parallel function holding the
    whole build took 6 s to compile, these take 1.)
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.shape[0]
    perm, cell_start, period, bucket = sort_into_cells(x, radius)
    X, Y, Z = _sorted_copy(x, perm)
    r2max = radius * radius
    width = _most_candidates(cell_start, period) + 1
    counts = np.empty(n, dtype=np.int64)
    no_start = np.empty(0, dtype=np.int64)
    # small N: one pass over the distances writes each particle's neighbours into a
    # row of its own, then the rows are packed; large N: count first, write second,
    # so that no more than the list itself is ever allocated
    single_pass = n * width <= single_pass_max
    rows = np.empty((n if single_pass else 0, width), dtype=np.uint32)
    parallel = n >= PARALLEL_SUMS_MIN_PARTICLES  # by N alone: the list is the same either way
    args = (X, Y, Z, cell_start, period, bucket, r2max, width)
    if parallel:
        _list_pass(*args, np.empty(0, dtype=np.uint32), no_start, counts, rows)
    else:
        _list_chunk(0, n, *args, np.empty(0, dtype=np.uint32), no_start, counts, rows)
    start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    index = np.empty(start[n], dtype=np.uint32)
    if single_pass and parallel:
        _pack_pass(rows, counts, start, index)
    elif single_pass:
        _pack_rows(0, n, rows, counts, start, index)
    elif parallel:
        _list_pass(*args, index, start, counts, rows)
    else:
        _list_chunk(0, n, *args, index, start, counts, rows)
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
def count_pairs_within(X, Y, Z, start, index, radius):
    """How many entries of the list (in cell order, as VerletList keeps it) are
    closer than radius: the neighbours within h, without the skin."""
    found = 0
    for k in range(X.shape[0]):
        for t in range(start[k], start[k + 1]):
            j = index[t]
            found += (X[k] - X[j]) ** 2 + (Y[k] - Y[j]) ** 2 + (Z[k] - Z[j]) ** 2 < radius * radius
    return found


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


@njit(cache=True)
def _scatter_rows(perm, rho_s, p_s, c_s, a_s, rho, p, c, a, lo, hi):
    for k in range(lo, hi):
        i = perm[k]
        rho[i] = rho_s[k]
        p[i] = p_s[k]
        c[i] = c_s[k]
        a[i, 0] += a_s[k, 0]
        a[i, 1] += a_s[k, 1]
        a[i, 2] += a_s[k, 2]


@njit(cache=True)
def scatter_sorted(perm, rho_s, p_s, c_s, a_s, rho, p, c, a):
    """The inverse of gather_sorted for the SPH results: rho[perm[k]] = rho_s[k] (and
    p, c), a[perm[k]] += a_s[k]. A loop of its own: at N = 1e6 these random writes,
    done inside the force loop, made it 2.6 times slower."""
    _scatter_rows(perm, rho_s, p_s, c_s, a_s, rho, p, c, a, 0, perm.shape[0])


@njit(parallel=True, cache=True)
def scatter_sorted_parallel(perm, rho_s, p_s, c_s, a_s, rho, p, c, a):
    """scatter_sorted in parallel chunks (perm is a permutation: no two writes meet)."""
    n = perm.shape[0]
    chunk = 4096
    for q in prange((n + chunk - 1) // chunk):
        _scatter_rows(perm, rho_s, p_s, c_s, a_s, rho, p, c, a, q * chunk, min(n, (q + 1) * chunk))


def adapted_skin(rate, build_cost=2.0, largest=0.5):
    """The skin (as a fraction of h) that makes a step cheapest when the fastest
    particle moves `rate` h per step.

    A list of skin s holds (1+s)^3 times the pairs within h, and lasts s/(2 rate)
    steps; a step costs the two passes over it, plus a rebuild (`build_cost` times the
    passes) every s/(2 rate) steps:  cost(s) = (1+s)^3 (1 + c/s), c = 2 build_cost rate.
    Its minimum solves 3 s^2 + 2 c s - c = 0; when even that costs more than
    rebuilding a list of skin 0 every step (1 + build_cost), the skin is 0.
    build_cost = 2 is what a build costs against the two passes on the development
    machine (1.5 at N = 1e3, 2 at N = 1e5).
    """
    if rate <= 0.0:
        return largest
    c = 2.0 * build_cost * rate
    s = (sqrt(c * c + 3.0 * c) - c) / 3.0
    if (1.0 + s) ** 3 * (1.0 + c / s) >= 1.0 + build_cost:
        return 0.0
    return min(s, largest)


class VerletList:
    """A neighbour list of radius h + skin, in cell order, that rebuilds itself only
    when needed.

    ``update(x, m, step)`` copies the positions and masses into cell order (``X``,
    ``Y``, ``Z``, ``m``) and rebuilds the list first if some particle has moved more
    than skin/2 from ``x_ref``, the positions the list was built from; it returns True
    when it rebuilt. With ``skin_fraction = "auto"`` each rebuild picks the next skin
    from how fast the particles moved since the last one (:func:`adapted_skin`): a
    wide skin for a settling star, none when particles cross a fair part of h every
    step.

    Everything the next steps depend on (x_ref, the skin, the step it was built at)
    is in :meth:`state`; :meth:`restore` rebuilds the identical list from it on resume.
    """

    def __init__(self, h, skin_fraction=0.25):
        self.h = h
        self.adaptive = skin_fraction == "auto"
        self.skin = (0.25 if self.adaptive else skin_fraction) * h
        self.built_at = 0  # the step the list was built at
        self.x_ref = None
        self.perm = self.start = self.index = None
        self.X = self.Y = self.Z = self.m = None
        self.builds = 0

    def build(self, x_ref, step=0):
        """Build the list of radius h + skin from the positions x_ref."""
        self.x_ref = np.array(x_ref, dtype=np.float64)
        self.perm, self.start, self.index = build_verlet_list(self.x_ref, self.h + self.skin)
        self.built_at = step
        n = self.x_ref.shape[0]
        if self.X is None or self.X.shape[0] != n:
            self.X, self.Y, self.Z, self.m = (np.empty(n) for _ in range(4))
        self.builds += 1

    def state(self):
        """The arrays that determine the list and its next rebuilds."""
        return {"reference_positions": self.x_ref, "skin": np.array([self.skin]),
                "built_at": np.array([self.built_at])}

    def restore(self, state):
        """Rebuild the list saved by state() (a snapshot's copy of it)."""
        if "skin" in state:
            self.skin = float(np.asarray(state["skin"]).reshape(-1)[0])
        built_at = int(np.asarray(state["built_at"]).reshape(-1)[0]) if "built_at" in state else 0
        self.build(state["reference_positions"], built_at)

    def update(self, x, m, step=0):
        rebuilt = False
        if self.x_ref is None or self.x_ref.shape != x.shape:
            self.build(x, step)
            rebuilt = True
        gather = gather_sorted_parallel if x.shape[0] >= PARALLEL_MIN_PARTICLES else gather_sorted
        moved2 = gather(x, m, self.x_ref, self.perm, self.X, self.Y, self.Z, self.m)
        if moved2 > (0.5 * self.skin) ** 2:
            if self.adaptive:
                steps = max(1, step - self.built_at)
                self.skin = adapted_skin(sqrt(moved2) / (steps * self.h)) * self.h
            self.build(x, step)
            gather(x, m, self.x_ref, self.perm, self.X, self.Y, self.Z, self.m)
            rebuilt = True
        return rebuilt

    @property
    def pairs(self):
        return 0 if self.index is None else self.index.shape[0]
