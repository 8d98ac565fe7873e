"""The build of the Verlet list: every particle's neighbours within its search radius,
for particles that each have their own support radius H (the list and the rule for
when it must be built again: toystar/neighbours/verlet.py).

For every particle i (numbered in cell order, :mod:`toystar.neighbours.cells`), all
others j closer than max(H_i, H_j) + skin, as rows ``index[start[k]:end[k]]`` (uint32)
in the fixed order of the cell runs: the pairs every SPH sum needs, whether it
gathers (W(r, H_i)) or is symmetric in i and j (W(r, H_j) too). The cells' side is the
largest H + skin. With every H equal (fixed h, the sheet's case) this is the list of
radius h + skin.

The rows are written in one pass over the distances into regions of the list that
each chunk of 256 particles owns, sized from the previous build (so the rows need
``end`` as well as ``start``); only the first build, or one where a chunk outgrows its
room, counts the neighbours first. Everything here is a deterministic function of the
positions and radii; parallel loops write only their own particles' entries.
"""

from functools import partial

import numpy as np
from numba import njit

from toystar.compile.chunked import chunked
from toystar.neighbours.cells import most_candidates, sort_into_cells
from toystar.neighbours.simd import compress8
from toystar.parallel import PARALLEL_MIN_PARTICLES, PARALLEL_SUMS_MIN_PARTICLES


@njit(cache=True)
def _gather_candidates(b, xs, rs, cell_start, period, CX, CY, CZ, CR, CJ, uniform):
    """Copy the particles of the 27 buckets around bucket b (those of every particle in
    b: the buckets fold the cells onto the periodic grid) from xs (N, 3), the sorted
    positions, and rs (N,), their squared search radii, into the contiguous buffers CX,
    CY, CZ, CR and CJ (sorted indices; CR only where the radii differ: `uniform` is
    False); return how many, and where in them b's own particles begin. (Rows of xs
    make the 9 runs 9 streams of memory instead of 27 for separate X, Y, Z arrays.)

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
                    if not uniform:
                        CR[c] = rs[j]
                    CJ[c] = j
                    c += 1
    return c, own


@njit(cache=True)
def _keep_near_bucket(b, xs, rs, cell_start, ncand, own, CX, CY, CZ, CR, CJ, keep):
    """Drop the candidates that no particle of bucket b can reach: those farther from the
    box around b's particles than max(b's largest search radius, their own). The rest
    keep their order, so every row is what it would be without the cut; returns how
    many are kept, and where b's own particles (all kept) now begin.

    For unequal radii (adaptive H), whose cells are as wide as the largest radius,
    which a star's rim sets: most of the 27 cells around a bucket then lie beyond its
    particles' own, smaller radii, and each of them tests only the candidates this
    one pass keeps (a build of the production star's adaptive list: 14 % faster)."""
    lo, hi = cell_start[b], cell_start[b + 1]
    x0, y0, z0 = xs[lo, 0], xs[lo, 1], xs[lo, 2]
    x1, y1, z1 = x0, y0, z0
    r2b = rs[lo]
    for k in range(lo, hi):
        x0, x1 = min(x0, xs[k, 0]), max(x1, xs[k, 0])
        y0, y1 = min(y0, xs[k, 1]), max(y1, xs[k, 1])
        z0, z1 = min(z0, xs[k, 2]), max(z1, xs[k, 2])
        r2b = max(r2b, rs[k])
    for t in range(ncand):
        # rounding is monotonic: no particle of the box is nearer than this, in floats too
        dx = max(x0 - CX[t], 0.0, CX[t] - x1)
        dy = max(y0 - CY[t], 0.0, CY[t] - y1)
        dz = max(z0 - CZ[t], 0.0, CZ[t] - z1)
        keep[t] = np.int64(dx * dx + dy * dy + dz * dz < max(r2b, CR[t]))
    kept = 0
    own_kept = 0
    for t in range(ncand):  # stable, branch-free compaction
        if t == own:
            own_kept = kept
        CX[kept] = CX[t]
        CY[kept] = CY[t]
        CZ[kept] = CZ[t]
        CR[kept] = CR[t]
        CJ[kept] = CJ[t]
        kept += keep[t]
    return kept, own_kept


@njit(cache=True)
def _mask_closer(k, xs, r2max, ncand, CX, CY, CZ, mask, self_at):
    """mask[t] = 1 for the candidates t closer than sqrt(r2max), k itself (candidate
    self_at) excluded; returns how many. A loop without stores that depend on the mask,
    so it vectorises (computing the mask inside the compaction loop does not)."""
    xi, yi, zi = xs[k, 0], xs[k, 1], xs[k, 2]
    found = 0
    for t in range(ncand):
        close = np.int64(((xi - CX[t]) ** 2 + (yi - CY[t]) ** 2 + (zi - CZ[t]) ** 2) < r2max)
        mask[t] = close
        found += close
    found -= mask[self_at]
    mask[self_at] = 0
    return found


@njit(cache=True)
def _mask_closer_pairwise(k, xs, rs, ncand, CX, CY, CZ, CR, mask, self_at):
    """_mask_closer for unequal radii: closer than the pair's max(R_k, R_t) (rs[k] and
    CR hold the squared radii)."""
    xi, yi, zi, r2i = xs[k, 0], xs[k, 1], xs[k, 2], rs[k]
    found = 0
    for t in range(ncand):
        close = np.int64(((xi - CX[t]) ** 2 + (yi - CY[t]) ** 2 + (zi - CZ[t]) ** 2) < max(r2i, CR[t]))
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
def _list_chunk(c, xs, rs, cell_start, period, bucket, width, uniform, counting, base, cap, index, start, end):
    """The neighbours of the sorted particles of chunk c. The candidates of a bucket are
    copied once for all its particles; then each particle's distances to them.

    Counting, only count: end[k] = how many, and return the chunk's total. Else write
    row k at index[start[k]:end[k]], the rows one after another from base[c]; return
    the chunk's total, or -1 (rows left unfinished) when they would not fit in its
    cap[c] entries. The rows are kept 8 candidates at a time by compress8
    (neighbours/simd.py): a build at N = 10^5 20 % faster than the scalar compaction."""
    first, last = c * _BUILD_CHUNK, min(xs.shape[0], (c + 1) * _BUILD_CHUNK)
    CX = np.empty(width)
    CY = np.empty(width)
    CZ = np.empty(width)
    CR = np.empty(width)
    CJ = np.empty(width + 7, dtype=np.int64)  # (+ 7: compress8 reads 8 from any t < width)
    mask = np.empty(width + 7, dtype=np.int8)
    o = base[c] if not counting else 0
    stop = o + cap[c] if not counting else 0
    total = 0
    ncand = 0
    own = 0
    current = -1
    for k in range(first, last):
        if bucket[k] != current:
            current = bucket[k]
            ncand, own = _gather_candidates(current, xs, rs, cell_start, period, CX, CY, CZ, CR, CJ, uniform)
            if not uniform:  # (equal radii: each as wide as the cells, little to drop)
                ncand, own = _keep_near_bucket(current, xs, rs, cell_start, ncand, own, CX, CY, CZ, CR, CJ, mask)
        self_at = own + k - cell_start[current]
        if uniform:  # every radius equal (fixed h): the candidates' radii are not read
            found = _mask_closer(k, xs, rs[0], ncand, CX, CY, CZ, mask, self_at)
        else:
            found = _mask_closer_pairwise(k, xs, rs, ncand, CX, CY, CZ, CR, mask, self_at)
        total += found
        if counting:
            end[k] = found
            continue
        if o + found > stop:
            return -1
        start[k] = o
        for t in range(ncand, ncand + 7):  # the last group of 8 keeps nothing past ncand
            mask[t] = 0
        for t in range(0, ncand, 8):  # the neighbours in order, 8 candidates at a time
            o += compress8(index, o, CJ, mask, t)
        end[k] = o
    return total


@njit(cache=True)
def _list_rows(lo, hi, chunks, xs, rs, cell_start, period, bucket, width, uniform, counting, base, cap, index,
               start, end, totals):
    for q in range(lo, hi):
        c = chunks[q]
        totals[c] = _list_chunk(c, xs, rs, cell_start, period, bucket, width, uniform, counting, base, cap, index,
                                start, end)


# one task per chunk of the build (each is _BUILD_CHUNK particles already)
_list = chunked(_list_rows, 1, PARALLEL_SUMS_MIN_PARTICLES)


@njit(cache=True)
def _sorted_copy_rows(lo, hi, x, radius, perm, xs, rs, X, Y, Z, each):
    for k in range(lo, hi):
        i = perm[k]
        for d in range(3):
            xs[k, d] = x[i, d]
        if each:
            rs[k] = radius[i] * radius[i]
        X[k] = xs[k, 0]
        Y[k] = xs[k, 1]
        Z[k] = xs[k, 2]


_sorted_copy = chunked(_sorted_copy_rows, 4096, PARALLEL_MIN_PARTICLES)


def sorted_copy(x, radius, perm):
    """(xs, rs, X, Y, Z) in cell order: xs[k] = x[perm[k]] (N, 3) and rs[k] =
    radius[perm[k]]^2 for the list build (radius (N,); with one float radius for all,
    rs is [radius^2]), and X[k], Y[k], Z[k] the positions as three arrays, for the pair
    loops."""
    n = x.shape[0]
    each = not isinstance(radius, float)
    xs, X, Y, Z = np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n)
    rs = np.empty(n) if each else np.array([radius * radius])
    _sorted_copy(x, radius if each else rs, perm, xs, rs, X, Y, Z, each)
    return xs, rs, X, Y, Z


# a chunk's room in a rebuilt list: this many times its entries in the previous build,
# plus one candidate set (so that any single particle fits)
CAPACITY_MARGIN = 1.25


def build_verlet_list(x, radius, previous_totals=None, out=None):
    """All pairs (i, j) closer than max(radius_i, radius_j), in cell order.

    x (N, 3) positions, radius (N,) each particle's search radius (H + skin), or one
    float for all (then the candidates' radii are never read). Returns
    (perm, start, end, index, totals, X, Y, Z): the sorted particle k is particle
    perm[k] of x, at (X[k], Y[k], Z[k]); its neighbours are the sorted particles
    index[start[k]:end[k]] (uint32; never k itself), in a fixed order; totals[c] is the
    number of entries of build chunk c.

    The rows are written in one pass over the distances when `previous_totals` (the
    totals of the previous build) says how much room each chunk needs (with
    CAPACITY_MARGIN), so chunks may leave gaps between them; the chunks that outgrow
    their room (a few in a collapsing star) are counted and written again after the
    others. Without `previous_totals` every chunk is counted first. The rows are the
    same either way. `out`, the previous list's index array, is reused when large
    enough.

    (Plain Python around small compiled passes: one parallel function holding the
    whole build compiles several times slower.)
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    if isinstance(radius, float):
        uniform, cell = True, radius
    else:
        radius = np.ascontiguousarray(radius, dtype=np.float64)
        uniform, cell = False, float(radius.max()) if radius.size else 1.0
    perm, cell_start, period, bucket = sort_into_cells(x, cell)
    xs, rs, X, Y, Z = sorted_copy(x, radius, perm)
    return (perm, *_rows(xs, rs, cell_start, period, bucket, uniform, previous_totals, out), X, Y, Z)


def _rows(xs, rs, cell_start, period, bucket, uniform, previous_totals, out):
    """(start, end, index, totals) of build_verlet_list, from the sorted xs and rs."""
    n = xs.shape[0]
    width = most_candidates(bucket) + 1
    nchunks = (n + _BUILD_CHUNK - 1) // _BUILD_CHUNK
    start = np.empty(n, dtype=np.int64)
    end = np.empty(n, dtype=np.int64)
    totals = np.empty(nchunks, dtype=np.int64)
    passes = partial(_list.run, n)  # serial or parallel by N alone
    args = (xs, rs, cell_start, period, bucket, width, uniform)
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
    passes(every, *args, False, base, cap, index, start, end, totals)
    over = np.flatnonzero(totals < 0)
    if over.shape[0] == 0:
        return start, end, index, totals
    return _counted_rows(passes, over, args, start, end, totals, size, index)


def _counted_rows(passes, chunks, args, start, end, totals, at, out):
    """Count the neighbours of `chunks`, then write their rows one chunk after another
    from index[at] (the index is `out` when that has room, else a new one that holds
    out[:at] too)."""
    unused = np.zeros(totals.shape[0], dtype=np.int64)
    passes(chunks, *args, True, unused, unused, np.empty(0, dtype=np.uint32), start, end, totals)
    cap = np.zeros(totals.shape[0], dtype=np.int64)
    cap[chunks] = totals[chunks]
    base = np.zeros(totals.shape[0], dtype=np.int64)
    base[chunks] = at + np.cumsum(cap[chunks]) - cap[chunks]
    size = at + int(cap.sum())
    if out is None or out.shape[0] < size:
        grown = np.empty(size, dtype=np.uint32)
        if at:
            grown[:at] = out[:at]
        out = grown
    passes(chunks, *args, False, base, cap, out, start, end, totals)
    return start, end, out, totals


@njit(cache=True)
def brute_force_pairs(x, radius):
    """The O(N^2) reference: all pairs closer than max(radius_i, radius_j), as a CSR list
    (start (N+1,), index) in the original particle numbering."""
    n = x.shape[0]
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for j in range(n):
            if j != i and ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                           + (x[i, 2] - x[j, 2]) ** 2) < max(radius[i], radius[j]) ** 2:
                counts[i + 1] += 1
    for i in range(n):
        counts[i + 1] += counts[i]
    index = np.empty(counts[n], dtype=np.int32)
    k = 0
    for i in range(n):
        for j in range(n):
            if j != i and ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                           + (x[i, 2] - x[j, 2]) ** 2) < max(radius[i], radius[j]) ** 2:
                index[k] = j
                k += 1
    return counts, index


@njit(cache=True)
def count_pairs_within(X, Y, Z, inv_h, start, end, index):
    """How many entries of the list (in cell order, as VerletList keeps it) are
    closer than the particle's own support radius H_k: the neighbours within H."""
    found = 0
    for k in range(X.shape[0]):
        h2 = 1.0 / (inv_h[k] * inv_h[k])
        for t in range(start[k], end[k]):
            j = index[t]
            found += (X[k] - X[j]) ** 2 + (Y[k] - Y[j]) ** 2 + (Z[k] - Z[j]) ** 2 < h2
    return found
