"""Neighbour search: particles sorted into cells, and a Verlet list with a skin.

Cells. Particles are binned into cubic cells of side ``radius`` and sorted by cell
(a stable radix sort, so the order is a function of the positions alone). The
cells are folded onto a periodic grid of P^3 buckets, P a power of two with
P^3 >= N/2: bucket (cx mod P, cy mod P, cz mod P), numbered with x fastest. Memory
therefore never grows with the bounding box (a particle flung to |x| = 1e6 shares a
bucket with others and costs one extra distance test, not a grid of 1e7^3 cells),
and the three cells cx-1, cx, cx+1 of a row are one contiguous run of the sorted
particles, so a particle's 27 neighbouring cells are 9 runs.

Verlet list. For every particle (numbered in cell order), all others closer than
``radius`` = h + skin, as rows ``index[start[k]:end[k]]`` (uint32) in the fixed order
of the runs. The rows are written in one pass over the distances into regions of the
list that each chunk of 256 particles owns, sized from the previous build (so the rows
need ``end`` as well as ``start``); only the first build, or one where a chunk
outgrows its room, counts the neighbours first. It stays valid until some particle has
moved more than skin/2 from where it was when the list was built (``x_ref``): no pair
further apart than h + skin can then have come closer than h.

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
# The list build and the SPH sums run on one thread below this many particles (below
# 1000 there are too few chunks to share). At N = 1000 a pass takes ~0.1 ms and runs
# 1.5 times faster on 2 threads, as long as they are spinning, not asleep (see
# toystar/__init__.py): the production run takes 0.68 s so, 0.95 s on one thread. The
# choice depends on N alone, never on the number of threads.
PARALLEL_SUMS_MIN_PARTICLES = 1000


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
    which stay in cache; one counting sort over all P^3 buckets (2^21 at N = 1e6) made
    random accesses to 16 MB and took 3 times as long."""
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
def _bucket_starts(sorted_bucket, nbuckets):
    cell_start = np.empty(nbuckets + 1, dtype=np.int64)
    k = 0
    n = sorted_bucket.shape[0]
    for b in range(nbuckets + 1):
        while k < n and sorted_bucket[k] < b:
            k += 1
        cell_start[b] = k
    return cell_start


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
    perm, sorted_bucket = _radix_sort(bucket, int(nbuckets - 1).bit_length())
    return perm, _bucket_starts(sorted_bucket, nbuckets), period, sorted_bucket


@njit(cache=True)
def _gather_candidates(b, xs, cell_start, period, CX, CY, CZ, CJ):
    """Copy the particles of the 27 buckets around bucket b (those of every particle in
    b: the buckets fold the cells onto the periodic grid) from xs (N, 3), the sorted
    positions, into the contiguous buffers CX, CY, CZ (positions) and CJ (sorted
    indices); return how many, and where in them b's own particles begin. (Rows of xs
    make the 9 runs 9 streams of memory instead of 27 for separate X, Y, Z arrays: the
    build ran 16-28 % faster so on one thread.)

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
    own = 0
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
                if dz == 0 and dy == 0 and (not wraps or dx == 1):
                    own = c + cell_start[b] - lo
                for j in range(lo, hi):
                    CX[c] = xs[j, 0]
                    CY[c] = xs[j, 1]
                    CZ[c] = xs[j, 2]
                    CJ[c] = j
                    c += 1
    return c, own


@njit(cache=True)
def _mask_closer(k, xs, ncand, CX, CY, CZ, r2max, mask, self_at):
    """mask[t] = 1 for the candidates closer than sqrt(r2max), k itself (candidate
    self_at) excluded; returns how many. A loop without stores that depend on the mask,
    so it vectorises; computing the mask inside the compaction loop made the build 3
    times slower there (and testing CJ[t] != k in it 2-7 % slower)."""
    xi, yi, zi = xs[k, 0], xs[k, 1], xs[k, 2]
    found = 0
    for t in range(ncand):
        close = np.int64(((xi - CX[t]) ** 2 + (yi - CY[t]) ** 2 + (zi - CZ[t]) ** 2) < r2max)
        mask[t] = close
        found += close
    found -= mask[self_at]
    mask[self_at] = 0
    return found


# a build runs over chunks of this many sorted particles (in parallel from
# PARALLEL_SUMS_MIN_PARTICLES on); each chunk writes its rows into a region of the
# list of its own
_BUILD_CHUNK = 256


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


@njit(cache=True)
def _list_chunk(c, xs, cell_start, period, bucket, r2max, width, base, cap, index, start, end):
    """The neighbours of the sorted particles of chunk c. The candidates of a bucket are
    copied once for all its particles; then each particle's distances to them.

    With `index` empty, only count: end[k] = how many, and return the chunk's total.
    Else write row k at index[start[k]:end[k]], the rows one after another from
    base[c]; return the chunk's total, or -1 (rows left unfinished) when they would
    not fit in its cap[c] entries (one more than the rows: the compaction writes a slot
    past the row it fills)."""
    first, last = c * _BUILD_CHUNK, min(xs.shape[0], (c + 1) * _BUILD_CHUNK)
    CX = np.empty(width)
    CY = np.empty(width)
    CZ = np.empty(width)
    CJ = np.empty(width, dtype=np.int64)
    mask = np.empty(width, dtype=np.int64)
    counting = index.shape[0] == 0
    o = base[c] if not counting else 0
    stop = o + cap[c] if not counting else 0
    total = 0
    ncand = 0
    own = 0
    current = -1
    for k in range(first, last):
        if bucket[k] != current:
            current = bucket[k]
            ncand, own = _gather_candidates(current, xs, cell_start, period, CX, CY, CZ, CJ)
        found = _mask_closer(k, xs, ncand, CX, CY, CZ, r2max, mask, own + k - cell_start[current])
        total += found
        if counting:
            end[k] = found
            continue
        if o + found >= stop:  # the compaction also writes one slot past the row
            return -1
        start[k] = o
        for t in range(ncand):  # branch-free compaction: the slot advances for a neighbour
            index[o] = CJ[t]
            o += mask[t]
        end[k] = o
    return total


@njit(cache=True)
def _list_serial(chunks, xs, cell_start, period, bucket, r2max, width, base, cap, index, start, end,
                 totals):
    for q in range(chunks.shape[0]):
        c = chunks[q]
        totals[c] = _list_chunk(c, xs, cell_start, period, bucket, r2max, width, base, cap, index,
                                start, end)


@njit(parallel=True, cache=True)
def _list_parallel(chunks, xs, cell_start, period, bucket, r2max, width, base, cap, index, start, end,
                   totals):
    for q in prange(chunks.shape[0]):
        c = chunks[q]
        totals[c] = _list_chunk(c, xs, cell_start, period, bucket, r2max, width, base, cap, index,
                                start, end)


@njit(cache=True)
def _sorted_copy_rows(x, perm, xs, X, Y, Z, lo, hi):
    for k in range(lo, hi):
        for d in range(3):
            xs[k, d] = x[perm[k], d]
        X[k] = xs[k, 0]
        Y[k] = xs[k, 1]
        Z[k] = xs[k, 2]


@njit(parallel=True, cache=True)
def _sorted_copy_parallel(x, perm, xs, X, Y, Z):
    n = x.shape[0]
    chunk = 4096
    for c in prange((n + chunk - 1) // chunk):
        _sorted_copy_rows(x, perm, xs, X, Y, Z, c * chunk, min(n, (c + 1) * chunk))


def sorted_copy(x, perm):
    """(xs, X, Y, Z): the positions in cell order, xs[k] = x[perm[k]] (N, 3), for the
    list build, and X[k], Y[k], Z[k] the same as three arrays, for the SPH sums."""
    n = x.shape[0]
    xs, X, Y, Z = np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n)
    if n >= PARALLEL_MIN_PARTICLES:
        _sorted_copy_parallel(x, perm, xs, X, Y, Z)
    else:
        _sorted_copy_rows(x, perm, xs, X, Y, Z, 0, n)
    return xs, X, Y, Z


# a chunk's room in a rebuilt list: this many times its entries in the previous build,
# plus one candidate set (so that any single particle fits)
CAPACITY_MARGIN = 1.25


def build_verlet_list(x, radius, previous_totals=None, out=None):
    """All pairs closer than radius, in cell order.

    x (N, 3) positions. Returns (perm, start, end, index, totals, X, Y, Z): the sorted
    particle k is particle perm[k] of x, at (X[k], Y[k], Z[k]); its neighbours are the
    sorted particles index[start[k]:end[k]] (uint32; never k itself), in a fixed order;
    totals[c] is the number of entries of build chunk c.

    The rows are written in one pass over the distances when `previous_totals` (the
    totals of the previous build) says how much room each chunk needs (with
    CAPACITY_MARGIN), so chunks may leave gaps between them; the chunks that outgrow
    their room (a few in a collapsing star) are counted and written again after the
    others. Without `previous_totals` every chunk is counted first. The rows are the
    same either way. `out`, the previous list's index array, is reused when large
    enough.

    (Plain Python around small compiled passes: one parallel function holding the
    whole build took 6 s to compile, these take 1.)
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    perm, cell_start, period, bucket = sort_into_cells(x, radius)
    xs, X, Y, Z = sorted_copy(x, perm)
    return (perm, *_rows(xs, cell_start, period, bucket, radius, previous_totals, out), X, Y, Z)


def _rows(xs, cell_start, period, bucket, radius, previous_totals, out):
    """(start, end, index, totals) of build_verlet_list, from the sorted positions xs."""
    n = xs.shape[0]
    width = most_candidates(cell_start, period) + 1
    nchunks = (n + _BUILD_CHUNK - 1) // _BUILD_CHUNK
    start = np.empty(n, dtype=np.int64)
    end = np.empty(n, dtype=np.int64)
    totals = np.empty(nchunks, dtype=np.int64)
    passes = _list_parallel if n >= PARALLEL_SUMS_MIN_PARTICLES else _list_serial  # by N alone
    args = (xs, cell_start, period, bucket, radius * radius, width)
    every = np.arange(nchunks)
    if previous_totals is None or previous_totals.shape[0] != nchunks:
        return _counted_rows(passes, every, args, start, end, totals, 0, out)
    cap = (np.ceil(CAPACITY_MARGIN * previous_totals) + width).astype(np.int64)
    base = np.zeros(nchunks, dtype=np.int64)
    np.cumsum(cap[:-1], out=base[1:])
    size = int(base[-1] + cap[-1]) if nchunks else 0
    # room for the chunks that outgrow theirs, written again after the others
    spill = size // 8
    index = out if out is not None and out.shape[0] >= size + spill else np.empty(size + spill, np.uint32)
    passes(every, *args, base, cap, index, start, end, totals)
    over = np.flatnonzero(totals < 0)
    if over.shape[0] == 0:
        return start, end, index, totals
    return _counted_rows(passes, over, args, start, end, totals, size, index)


def _counted_rows(passes, chunks, args, start, end, totals, at, out):
    """Count the neighbours of `chunks`, then write their rows one chunk after another
    from index[at] (the index is `out` when that has room, else a new one that holds
    out[:at] too)."""
    unused = np.zeros(totals.shape[0], dtype=np.int64)
    passes(chunks, *args, unused, unused, np.empty(0, dtype=np.uint32), start, end, totals)
    cap = np.zeros(totals.shape[0], dtype=np.int64)
    cap[chunks] = totals[chunks] + 1  # + the slot the compaction writes past a row
    base = np.zeros(totals.shape[0], dtype=np.int64)
    base[chunks] = at + np.cumsum(cap[chunks]) - cap[chunks]
    size = at + int(cap.sum())
    if out is None or out.shape[0] < size:
        grown = np.empty(size, dtype=np.uint32)
        if at:
            grown[:at] = out[:at]
        out = grown
    passes(chunks, *args, base, cap, out, start, end, totals)
    return start, end, out, totals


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
def count_pairs_within(X, Y, Z, start, end, index, radius):
    """How many entries of the list (in cell order, as VerletList keeps it) are
    closer than radius: the neighbours within h, without the skin."""
    found = 0
    for k in range(X.shape[0]):
        for t in range(start[k], end[k]):
            j = index[t]
            found += (X[k] - X[j]) ** 2 + (Y[k] - Y[j]) ** 2 + (Z[k] - Z[j]) ** 2 < radius * radius
    return found


@njit(cache=True)
def _gather_rows(x, x_ref, perm, X, Y, Z, lo, hi):
    """With X, Y, Z: copy rows lo:hi of x into cell order; without (empty): read x in its
    own order. Either way, the largest squared distance a particle has moved from x_ref."""
    copy = X.shape[0] > 0
    d2max = 0.0
    for k in range(lo, hi):
        i = perm[k] if copy else k
        if copy:
            X[k] = x[i, 0]
            Y[k] = x[i, 1]
            Z[k] = x[i, 2]
        d2max = max(d2max, (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2
                    + (x[i, 2] - x_ref[i, 2]) ** 2)
    return d2max


@njit(cache=True)
def gather_sorted(x, x_ref, perm, X, Y, Z):
    """Copy the positions into cell order (X[k] = x[perm[k], 0], ...; no copy when X is
    empty) and return the largest squared distance any particle has moved from x_ref."""
    return _gather_rows(x, x_ref, perm, X, Y, Z, 0, x.shape[0])


@njit(parallel=True, cache=True)
def gather_sorted_parallel(x, x_ref, perm, X, Y, Z):
    """gather_sorted in parallel chunks (the max is exact in any order)."""
    n = x.shape[0]
    chunk = 4096
    nchunks = (n + chunk - 1) // chunk
    d2 = np.zeros(nchunks)
    for c in prange(nchunks):
        d2[c] = _gather_rows(x, x_ref, perm, X, Y, Z, c * chunk, min(n, (c + 1) * chunk))
    return d2.max() if nchunks else 0.0


_NO_COPY = np.empty(0)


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

    ``update(x, m, step)`` copies the positions into cell order (``X``, ``Y``, ``Z``;
    the masses ``m`` once per list) and rebuilds the list instead if some particle has
    moved more than skin/2 from ``x_ref``, the positions the list was built from; it
    returns True when it rebuilt. With ``skin_fraction = "auto"`` each rebuild picks the next skin
    from how fast the particles moved since the last one (:func:`adapted_skin`): a
    wide skin for a settling star, none when particles cross a fair part of h every
    step.

    Everything the next steps depend on (x_ref, the skin, the step it was built at)
    is in :meth:`state`; :meth:`restore` rebuilds the identical rows from it on resume
    (where in ``index`` they lie may differ: that depends on the earlier builds).
    """

    def __init__(self, h, skin_fraction=0.25):
        self.h = h
        self.adaptive = skin_fraction == "auto"
        self.skin = (0.25 if self.adaptive else skin_fraction) * h
        self.built_at = 0  # the step the list was built at
        self.x_ref = None
        self.perm = self.start = self.end = self.index = None
        self.totals = None  # entries per build chunk, the room the next build gives them
        self.entries = 0
        self.X = self.Y = self.Z = self.m = None
        self.builds = 0

    def build(self, x_ref, step=0):
        """Build the list of radius h + skin from the positions x_ref; X, Y, Z are then
        x_ref in cell order, and the masses are sorted at the next update."""
        self.x_ref = np.array(x_ref, dtype=np.float64)
        (self.perm, self.start, self.end, self.index, self.totals, self.X, self.Y,
         self.Z) = build_verlet_list(self.x_ref, self.h + self.skin, self.totals, self.index)
        self.entries = int(self.totals.sum())
        self.built_at = step
        self.m = None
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
        else:
            gather = gather_sorted_parallel if x.shape[0] >= PARALLEL_MIN_PARTICLES else gather_sorted
            if self.skin == 0.0:
                # any motion rebuilds a list without a skin, and the build sorts x itself:
                # measure the motion only (for the next skin), reading x in its own order
                moved2 = gather(x, self.x_ref, self.perm, _NO_COPY, _NO_COPY, _NO_COPY)
                if moved2 == 0.0:
                    gather(x, self.x_ref, self.perm, self.X, self.Y, self.Z)
            else:
                moved2 = gather(x, self.x_ref, self.perm, self.X, self.Y, self.Z)
            if moved2 > (0.5 * self.skin) ** 2:
                if self.adaptive:
                    steps = max(1, step - self.built_at)
                    self.skin = adapted_skin(sqrt(moved2) / (steps * self.h)) * self.h
                self.build(x, step)  # also sorts x into X, Y, Z
                rebuilt = True
        if self.m is None:  # the masses never change: sorted once per list
            self.m = np.ascontiguousarray(m, dtype=np.float64)[self.perm]
        return rebuilt

    @property
    def pairs(self):
        """Entries of the list (each pair twice, once in each particle's row)."""
        return self.entries

    def rows(self):
        """The list as one row per sorted particle (for tests and inspection)."""
        return [self.index[self.start[k]:self.end[k]] for k in range(self.start.shape[0])]
