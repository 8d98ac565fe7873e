"""A Barnes-Hut octree for the softened gravity of ``gravity.py``, in plain arrays so
that numba caches it (a tree kept in a jitclass, as pytreegrav keeps its, is compiled
afresh in every process: 25 s on the development machine).

Build: the particles are sorted by their Morton key (21 bits a dimension) and the key
range is split three bits at a time; a cell whose particles all fall into one octant
is not stored (every stored internal cell has two or more children, so there are at
most 2N cells), and a cell of at most LEAF_SIZE particles is a leaf. Cells are stored
in depth-first order with ``skip`` (the cell after the subtree), so the walk needs no
stack. Each cell has its side s (of the cube its Morton key range spans), mass, centre
of mass, largest softening, and delta, the offset of its centre of mass from the centre
of its particles' bounding box.

Walk (one target i at a time, so each thread writes only its own rows): a cell is
accepted as a point mass at its centre of mass when
    d > s/theta + delta   and   d > max(eps_i, eps_max of the cell) + 0.87 s + delta
(d: distance from x_i to the centre of mass). The first is Barnes and Hut's opening
criterion in the form pytreegrav and GADGET use; the second (0.87 s bounds the half
diagonal) keeps every particle within anyone's softening in the direct sum, so an
accepted cell always acts by the plain 1/r^2 law. Leaves not accepted are summed
directly with the softened kernel. The force error falls as about theta^2 (measured
in tests/test_self_gravity.py; about 0.45 % rms of |a| at theta = 0.5 in a uniform ball).
"""

import numpy as np
from numba import njit

from toystar.physics.chunked import chunked
from toystar.physics.gravity import softened_force_factor, softened_potential

LEAF_SIZE = 8
_BITS = 21


@njit(cache=True)
def _spread_bits(v):
    """The 21 low bits of v spread to every third bit of a 63-bit integer."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@njit(cache=True)
def _morton_keys(x):
    n = x.shape[0]
    lo = np.empty(3)
    extent = 0.0
    for d in range(3):
        lo[d] = x[:, d].min()
        extent = max(extent, x[:, d].max() - lo[d])
    scale = ((1 << _BITS) - 1) / extent if extent > 0.0 else 0.0
    keys = np.empty(n, np.int64)
    top = (1 << _BITS) - 1
    for i in range(n):
        key = 0
        for d in range(3):
            c = int((x[i, d] - lo[d]) * scale)
            key |= _spread_bits(min(max(c, 0), top)) << d
        keys[i] = key
    return keys


@njit(cache=True)
def _build(keys, n):
    """Cells over the Morton-sorted keys: (start, end, skip, depth, n_cells); a cell of
    depth k is a cube of side extent / 2^k."""
    cap = 2 * n + 1
    start = np.empty(cap, np.int64)
    end = np.empty(cap, np.int64)
    parent = np.empty(cap, np.int64)
    depth = np.empty(cap, np.int64)
    # the stack of key ranges still to split: (start, end, level, parent cell)
    stack = np.empty((64 * 8 + 8, 4), np.int64)
    top = 0
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0, n, 0, -1
    top = 1
    cells = 0
    while top > 0:
        top -= 1
        s, e, level, up = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        # descend while all the particles fall into one octant (no cell for those)
        while e - s > LEAF_SIZE and level < _BITS:
            shift = 3 * (_BITS - 1 - level)
            if (keys[s] >> shift) & 7 != (keys[e - 1] >> shift) & 7:
                break
            level += 1
        c = cells
        cells += 1
        start[c], end[c], parent[c], depth[c] = s, e, up, level
        if e - s <= LEAF_SIZE or level >= _BITS:
            continue
        # the octants' ranges, pushed last first so the first is split next (depth first)
        shift = 3 * (_BITS - 1 - level)
        bounds = np.empty(9, np.int64)
        bounds[0] = s
        k = s
        for octant in range(8):
            while k < e and (keys[k] >> shift) & 7 == octant:
                k += 1
            bounds[octant + 1] = k
        for octant in range(7, -1, -1):
            if bounds[octant + 1] > bounds[octant]:
                stack[top, 0], stack[top, 1] = bounds[octant], bounds[octant + 1]
                stack[top, 2], stack[top, 3] = level + 1, c
                top += 1
    size = np.ones(cells, np.int64)
    for c in range(cells - 1, 0, -1):  # children come after their parent
        size[parent[c]] += size[c]
    skip = np.arange(cells) + size
    return start[:cells].copy(), end[:cells].copy(), skip, depth[:cells].copy(), cells


@njit(cache=True)
def _moments(xs, ms, hs, start, end, cells):
    """Mass, centre of mass, largest softening of every cell, and delta, the distance
    from its centre of mass to the centre of its particles' bounding box."""
    mass = np.zeros(cells)
    com = np.zeros((cells, 3))
    eps = np.zeros(cells)
    delta = np.zeros(cells)
    for c in range(cells):
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for j in range(start[c], end[c]):
            mass[c] += ms[j]
            for d in range(3):
                com[c, d] += ms[j] * xs[j, d]
                lo[d] = min(lo[d], xs[j, d])
                hi[d] = max(hi[d], xs[j, d])
            eps[c] = max(eps[c], hs[j])
        b2 = 0.0
        for d in range(3):
            com[c, d] = com[c, d] / mass[c] if mass[c] > 0.0 else 0.5 * (lo[d] + hi[d])
            off = com[c, d] - 0.5 * (lo[d] + hi[d])
            b2 += off * off
        delta[c] = np.sqrt(b2)
    return mass, com, eps, delta


@njit(cache=True)
def _walk_rows(lo, hi, xs, ms, hs, start, end, skip, mass, com, eps, side, delta, theta, G, a, phi):
    """a[i] (and phi[i] where phi has N entries: the walk then sums the potential too) for
    the targets lo <= i < hi, in the sorted order."""
    cells = start.shape[0]
    with_potential = phi.shape[0] == xs.shape[0]
    for i in range(lo, hi):
        xi, yi, zi, hi_ = xs[i, 0], xs[i, 1], xs[i, 2], hs[i]
        ax = ay = az = pot = 0.0
        c = 0
        while c < cells:
            dx = com[c, 0] - xi
            dy = com[c, 1] - yi
            dz = com[c, 2] - zi
            d2 = dx * dx + dy * dy + dz * dz
            reach = max(side[c] / theta, max(hi_, eps[c]) + 0.87 * side[c]) + delta[c]
            if d2 > reach * reach:  # accepted: a point mass at the centre of mass
                d = np.sqrt(d2)
                g = mass[c] / (d2 * d)
                ax += g * dx
                ay += g * dy
                az += g * dz
                if with_potential:
                    pot -= mass[c] / d
                c = skip[c]
            elif skip[c] == c + 1:  # a leaf: its particles one by one
                for j in range(start[c], end[c]):
                    if j == i:
                        continue
                    dx = xs[j, 0] - xi
                    dy = xs[j, 1] - yi
                    dz = xs[j, 2] - zi
                    r = np.sqrt(dx * dx + dy * dy + dz * dz)
                    if r == 0.0:
                        continue
                    h = max(hi_, hs[j])
                    g = ms[j] * softened_force_factor(r, h)
                    ax += g * dx
                    ay += g * dy
                    az += g * dz
                    if with_potential:
                        pot += ms[j] * softened_potential(r, h)
                c = skip[c]
            else:
                c += 1  # open the cell: its first child follows it
        a[i, 0], a[i, 1], a[i, 2] = G * ax, G * ay, G * az
        if with_potential:
            phi[i] = G * pot


_CHUNK = 64


# parallel or not is the caller's choice (tree_gravity's `parallel`), not a size's
_walk = chunked(_walk_rows, _CHUNK, 0)


@njit(cache=True)
def _sorted_inputs(x, m, h):
    order = np.argsort(_morton_keys(x), kind="mergesort")
    return order, x[order], m[order], h[order]


def tree_gravity(x, m, h, G, theta, parallel, potential=False):
    """(a, phi): the softened gravitational acceleration (N, 3) at each particle from
    all the others, by the Barnes-Hut walk with opening angle 0 < theta <= 1, and with
    `potential` the potential (N,) too (else phi is None). `parallel` shares the
    targets among the threads (the same result: each target's sum runs in the same
    order)."""
    n = x.shape[0]
    order, xs, ms, hs = _sorted_inputs(x, m, h)
    keys = _morton_keys(xs)
    start, end, skip, depth, cells = _build(keys, n)
    extent = float(np.max(xs.max(axis=0) - xs.min(axis=0))) if n else 0.0
    mass, com, eps, delta = _moments(xs, ms, hs, start, end, cells)
    side = extent * 0.5 ** depth
    a_sorted, phi_sorted = np.empty((n, 3)), np.empty(n if potential else 0)
    args = (xs, ms, hs, start, end, skip, mass, com, eps, side, delta, theta, G, a_sorted, phi_sorted)
    if parallel:
        _walk(*args)
    else:
        _walk_rows(0, n, *args)
    a = np.empty((n, 3))
    a[order] = a_sorted
    if not potential:
        return a, None
    phi = np.empty(n)
    phi[order] = phi_sorted
    return a, phi
