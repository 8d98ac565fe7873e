"""A Barnes-Hut octree for the softened gravity of ``gravity.py``, in plain arrays so
that numba caches it (a tree kept in a jitclass, as pytreegrav keeps its, is compiled
afresh in every process: 25 s on the development machine).

Build: the particles are sorted by their Morton key (21 bits a dimension) and the key
range is split three bits at a time; a cell whose particles all fall into one octant
is not stored (every stored internal cell has two or more children, so there are at
most 2N cells), and a cell of at most LEAF_SIZE particles is a leaf. Cells are stored
in depth-first order with ``skip`` (the cell after the subtree), so the walk needs no
stack. Each cell has its mass, centre of mass, traceless quadrupole moment about it,
largest softening, and reach (its particles' largest distance from the centre of mass).

Walk, grouped as in GADGET and pytreegrav: the targets are cut into groups of at most
GROUP_SIZE consecutive particles in Morton order (whole small cells), and one walk a
group, with the group's bounding sphere (centre c, radius r_g), builds its interaction
lists. A cell is accepted (monopole and quadrupole at its centre of mass) when
    d > reach/theta + r_g   and   d > max(eps_group, eps_cell) + reach + r_g
(d: distance from c to the centre of mass): Barnes and Hut's criterion for every target
of the group, and no pair within anyone's softening, so an accepted cell acts by the
plain law. Leaves not accepted are summed pair by pair, softened. The lists are then
summed over the group's targets, the targets the inner loop (SIMD lanes; each thread
writes only its own groups, and each target's sum has the same order on any thread
count). The potential, for the energy diagnostics, is summed from the same lists in the
same way, with or without the forces. The force error falls as about theta^3
(tests/test_self_gravity.py: 0.099 % rms of |a| at theta = 0.5 in a uniform ball,
0.45 % with monopoles only).
"""

import numpy as np
from numba import njit

from toystar.compile.chunked import chunked

LEAF_SIZE = 8
GROUP_SIZE = 16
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
    """Mass, centre of mass, traceless quadrupole Q_ab = sum m (3 r_a r_b - r^2 delta_ab)
    about it (columns xx, yy, zz, xy, xz, yz), largest softening and reach (the largest
    distance of a particle from the centre of mass) of every cell."""
    mass = np.zeros(cells)
    com = np.zeros((cells, 3))
    quad = np.zeros((cells, 6))
    eps = np.zeros(cells)
    reach = np.zeros(cells)
    for c in range(cells):
        for j in range(start[c], end[c]):
            mass[c] += ms[j]
            for d in range(3):
                com[c, d] += ms[j] * xs[j, d]
            eps[c] = max(eps[c], hs[j])
        for d in range(3):  # massless particles: their mean position
            com[c, d] = com[c, d] / mass[c] if mass[c] > 0.0 else xs[start[c]:end[c], d].mean()
        for j in range(start[c], end[c]):
            rx, ry, rz = xs[j, 0] - com[c, 0], xs[j, 1] - com[c, 1], xs[j, 2] - com[c, 2]
            r2 = rx * rx + ry * ry + rz * rz
            reach[c] = max(reach[c], np.sqrt(r2))
            quad[c, 0] += ms[j] * (3.0 * rx * rx - r2)
            quad[c, 1] += ms[j] * (3.0 * ry * ry - r2)
            quad[c, 2] += ms[j] * (3.0 * rz * rz - r2)
            quad[c, 3] += ms[j] * 3.0 * rx * ry
            quad[c, 4] += ms[j] * 3.0 * rx * rz
            quad[c, 5] += ms[j] * 3.0 * ry * rz
    return mass, com, quad, eps, reach


@njit(cache=True)
def _groups(start, end, skip, cells):
    """The target groups, as (first, end) particle of each: runs of
    consecutive cells of at most GROUP_SIZE particles each (the largest such cells, in
    sorted order, so they tile the particles), joined while a run holds at most
    GROUP_SIZE."""
    first = np.empty(cells + 1, np.int64)
    k = 0
    c = 0
    while c < cells:
        if end[c] - start[c] <= GROUP_SIZE or skip[c] == c + 1:
            if k == 0 or end[c] - first[k - 1] > GROUP_SIZE:
                first[k] = start[c]
                k += 1
            c = skip[c]
        else:
            c += 1
    first[k] = end[0]
    return first[:k].copy(), first[1:k + 1].copy()


@njit(cache=True)
def _sphere(lo, hi, X, Y, Z, hs):
    """Centre, radius and largest softening of the targets lo <= i < hi."""
    x0, x1, y0, y1, z0, z1 = X[lo], X[lo], Y[lo], Y[lo], Z[lo], Z[lo]
    eps = 0.0
    for i in range(lo, hi):
        x0, x1 = min(x0, X[i]), max(x1, X[i])
        y0, y1 = min(y0, Y[i]), max(y1, Y[i])
        z0, z1 = min(z0, Z[i]), max(z1, Z[i])
        eps = max(eps, hs[i])
    cx, cy, cz = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)
    r2 = 0.0
    for i in range(lo, hi):
        r2 = max(r2, (X[i] - cx) ** 2 + (Y[i] - cy) ** 2 + (Z[i] - cz) ** 2)
    return cx, cy, cz, np.sqrt(r2), eps


@njit(cache=True, error_model="numpy")
def _interaction_list(lo, hi, X, Y, Z, hs, skip, com, reach, eps, theta, cell_list, far, near):
    """One walk for the targets lo <= i < hi: into cell_list the cells accepted for all
    of them (the criterion on the group's bounding sphere), into far the leaves beyond
    everyone's softening (plain 1/r^2 pairs), into near the others (softened pairs).
    Returns the three lengths (the buffers hold every cell, so they never fill)."""
    cx, cy, cz, radius, eps_g = _sphere(lo, hi, X, Y, Z, hs)
    nc = nf = nn = 0
    cells = skip.shape[0]
    c = 0
    while c < cells:
        d2 = (com[c, 0] - cx) ** 2 + (com[c, 1] - cy) ** 2 + (com[c, 2] - cz) ** 2
        soft = max(eps_g, eps[c]) + reach[c] + radius  # beyond it, no pair within softening
        if d2 > soft * soft and d2 > (reach[c] / theta + radius) ** 2:
            cell_list[nc] = c
            nc += 1
            c = skip[c]
        elif skip[c] == c + 1:
            if d2 > soft * soft:
                far[nf] = c
                nf += 1
            else:
                near[nn] = c
                nn += 1
            c = skip[c]
        else:
            c += 1
    return nc, nf, nn


@njit(cache=True, error_model="numpy")
def _cells_on_targets(X, Y, Z, cell_list, nc, mass, com, quad, AX, AY, AZ):
    """The accepted cells' monopole and quadrupole on the targets X, Y, Z (a group's
    views), in list order. The targets are the inner loop, which LLVM runs in SIMD lanes
    (each lane one target: every target's sum keeps its order)."""
    for k in range(nc):
        c = cell_list[k]
        mc, cx, cy, cz = mass[c], com[c, 0], com[c, 1], com[c, 2]
        qxx, qyy, qzz, qxy, qxz, qyz = quad[c, 0], quad[c, 1], quad[c, 2], quad[c, 3], quad[c, 4], quad[c, 5]
        for i in range(X.shape[0]):
            dx, dy, dz = cx - X[i], cy - Y[i], cz - Z[i]
            inv = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
            inv2 = inv * inv
            inv5 = inv2 * inv2 * inv
            qx = qxx * dx + qxy * dy + qxz * dz
            qy = qxy * dx + qyy * dy + qyz * dz
            qz = qxz * dx + qyz * dy + qzz * dz
            g = mc * inv2 * inv + 2.5 * (qx * dx + qy * dy + qz * dz) * inv5 * inv2
            AX[i] += g * dx - qx * inv5
            AY[i] += g * dy - qy * inv5
            AZ[i] += g * dz - qz * inv5


@njit(cache=True, error_model="numpy")
def _pairs_on_targets(X, Y, Z, K, xs, ys, zs, ms, ks, start, end, leaves, nl, AX, AY, AZ):
    """The particles of the listed leaves on the targets X, Y, Z (a group's views), in
    list order, by gravity.softened_force_factor's law with h = max(h_i, h_j), written
    with one division and without branches so that the targets run in SIMD lanes (K,
    ks: the inverse softenings 1/h; 1/max = min of the inverses). A particle on the
    target (r = 0, the target itself) adds nothing."""
    for k in range(nl):
        for j in range(start[leaves[k]], end[leaves[k]]):
            xj, yj, zj, mj, kj = xs[j], ys[j], zs[j], ms[j], ks[j]
            for i in range(X.shape[0]):
                dx, dy, dz = xj - X[i], yj - Y[i], zj - Z[i]
                r2 = dx * dx + dy * dy + dz * dz
                r = np.sqrt(r2)
                inv_r = 1.0 / r
                inv_r3 = inv_r * inv_r * inv_r
                inv_h = min(K[i], kj)
                q = r * inv_h
                inv_h3 = inv_h * inv_h * inv_h
                inner = (32.0 / 3.0 + q * q * (-38.4 + 32.0 * q)) * inv_h3
                outer = (64.0 / 3.0 - 48.0 * q + 38.4 * q * q - 32.0 / 3.0 * q * q * q) * inv_h3 - inv_r3 / 15.0
                g = inv_r3 if q >= 1.0 else (inner if q <= 0.5 else outer)
                g = mj * g if r2 > 0.0 else 0.0
                AX[i] += g * dx
                AY[i] += g * dy
                AZ[i] += g * dz


@njit(cache=True, error_model="numpy")
def _far_pairs_on_targets(X, Y, Z, xs, ys, zs, ms, start, end, leaves, nl, AX, AY, AZ):
    """The particles of the listed leaves, all beyond the targets' softening, on the
    targets by the plain 1/r^2 law, in list order."""
    for k in range(nl):
        for j in range(start[leaves[k]], end[leaves[k]]):
            xj, yj, zj, mj = xs[j], ys[j], zs[j], ms[j]
            for i in range(X.shape[0]):
                dx, dy, dz = xj - X[i], yj - Y[i], zj - Z[i]
                inv = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
                g = mj * inv * inv * inv
                AX[i] += g * dx
                AY[i] += g * dy
                AZ[i] += g * dz


@njit(cache=True, error_model="numpy")
def _cell_potentials_on_targets(X, Y, Z, cell_list, nc, mass, com, quad, P):
    """phi (without G) of the accepted cells' monopole and quadrupole on the targets, in
    list order, the targets in SIMD lanes as in _cells_on_targets."""
    for k in range(nc):
        c = cell_list[k]
        mc, cx, cy, cz = mass[c], com[c, 0], com[c, 1], com[c, 2]
        qxx, qyy, qzz, qxy, qxz, qyz = quad[c, 0], quad[c, 1], quad[c, 2], quad[c, 3], quad[c, 4], quad[c, 5]
        for i in range(X.shape[0]):
            dx, dy, dz = cx - X[i], cy - Y[i], cz - Z[i]
            inv = 1.0 / np.sqrt(dx * dx + dy * dy + dz * dz)
            inv2 = inv * inv
            rqr = (qxx * dx * dx + qyy * dy * dy + qzz * dz * dz
                   + 2.0 * (qxy * dx * dy + qxz * dx * dz + qyz * dy * dz))
            P[i] -= mc * inv + 0.5 * rqr * inv2 * inv2 * inv


@njit(cache=True, error_model="numpy")
def _pair_potentials_on_targets(X, Y, Z, K, xs, ys, zs, ms, ks, start, end, leaves, nl, softened, P):
    """phi (without G) of the particles of the listed leaves on the targets, in list
    order: by gravity.softened_potential's law with h = max(h_i, h_j) where `softened`
    (the near leaves), by -m/r beyond every softening (the far ones); branch-free, the
    targets in SIMD lanes. The target itself (r = 0) adds nothing."""
    for k in range(nl):
        for j in range(start[leaves[k]], end[leaves[k]]):
            xj, yj, zj, mj, kj = xs[j], ys[j], zs[j], ms[j], ks[j]
            for i in range(X.shape[0]):
                dx, dy, dz = xj - X[i], yj - Y[i], zj - Z[i]
                r2 = dx * dx + dy * dy + dz * dz
                r = np.sqrt(r2)
                inv_r = 1.0 / r
                f = -inv_r
                if softened:
                    inv_h = min(K[i], kj)
                    q = r * inv_h
                    q2 = q * q
                    inner = (-2.8 + q2 * (16.0 / 3.0 + q2 * (6.4 * q - 9.6))) * inv_h
                    outer = (-3.2 + q2 * (32.0 / 3.0 + q * (-16.0 + q * (9.6 - 32.0 / 15.0 * q)))) * inv_h \
                        + inv_r / 15.0
                    f = f if q >= 1.0 else (inner if q <= 0.5 else outer)
                P[i] += mj * f if r2 > 0.0 else 0.0


@njit(cache=True)
def _walk_groups(g0, g1, group_start, group_end, X, Y, Z, ms, hs, inv_h, start, end, skip, mass, com, quad, eps,
                 reach, theta, AX, AY, AZ, P):
    """The accelerations where AX, AY, AZ have N entries, and the potentials where P has
    N entries (both without G), of the targets of groups g0 <= g < g1: one walk a group,
    then its lists on its targets (cells, far pairs, near pairs: each target's sum in the
    same order on any thread)."""
    cells = skip.shape[0]
    cell_list, far, near = np.empty(cells, np.int64), np.empty(cells, np.int64), np.empty(cells, np.int64)
    for g in range(g0, g1):
        lo, hi = group_start[g], group_end[g]
        nc, nf, nn = _interaction_list(lo, hi, X, Y, Z, hs, skip, com, reach, eps, theta, cell_list, far, near)
        x, y, z = X[lo:hi], Y[lo:hi], Z[lo:hi]
        if AX.shape[0] == X.shape[0]:
            ax, ay, az = AX[lo:hi], AY[lo:hi], AZ[lo:hi]
            ax[:] = 0.0
            ay[:] = 0.0
            az[:] = 0.0
            _cells_on_targets(x, y, z, cell_list, nc, mass, com, quad, ax, ay, az)
            _far_pairs_on_targets(x, y, z, X, Y, Z, ms, start, end, far, nf, ax, ay, az)
            _pairs_on_targets(x, y, z, inv_h[lo:hi], X, Y, Z, ms, inv_h, start, end, near, nn, ax, ay, az)
        if P.shape[0] == X.shape[0]:
            p = P[lo:hi]
            p[:] = 0.0
            _cell_potentials_on_targets(x, y, z, cell_list, nc, mass, com, quad, p)
            _pair_potentials_on_targets(x, y, z, inv_h[lo:hi], X, Y, Z, ms, inv_h, start, end, far, nf, False, p)
            _pair_potentials_on_targets(x, y, z, inv_h[lo:hi], X, Y, Z, ms, inv_h, start, end, near, nn, True, p)


# a chunk of groups a task; parallel or not is the caller's choice (tree_gravity's `parallel`)
_CHUNK = 16
_walk = chunked(_walk_groups, _CHUNK, 0)


@njit(cache=True)
def _count_interactions(group_start, group_end, X, Y, Z, hs, start, end, skip, com, reach, eps, theta):
    """(cells, far pairs, near pairs) summed over all targets."""
    cells = skip.shape[0]
    cell_list, far, near = np.empty(cells, np.int64), np.empty(cells, np.int64), np.empty(cells, np.int64)
    counts = np.zeros(3, np.int64)
    for g in range(group_start.shape[0]):
        lo, hi = group_start[g], group_end[g]
        nc, nf, nn = _interaction_list(lo, hi, X, Y, Z, hs, skip, com, reach, eps, theta, cell_list, far, near)
        counts[0] += nc * (hi - lo)
        for k in range(nf):
            counts[1] += (end[far[k]] - start[far[k]]) * (hi - lo)
        for k in range(nn):
            counts[2] += (end[near[k]] - start[near[k]]) * (hi - lo)
    return counts


@njit(cache=True)
def _sorted_inputs(x, m, h):
    order = np.argsort(_morton_keys(x), kind="mergesort")
    return order, x[order], m[order], h[order]


def _tree(x, m, h):
    """The sorted particles and the tree over them, as _walk_groups takes them."""
    n = x.shape[0]
    order, xs, ms, hs = _sorted_inputs(x, m, h)
    start, end, skip, _, cells = _build(_morton_keys(xs), n)
    mass, com, quad, eps, reach = _moments(xs, ms, hs, start, end, cells)
    X, Y, Z = (np.ascontiguousarray(xs[:, d]) for d in range(3))
    with np.errstate(divide="ignore"):  # softening 0: point masses, 1/h = inf
        inv_h = 1.0 / hs
    return order, (*_groups(start, end, skip, cells), X, Y, Z, ms, hs, inv_h, start, end, skip, mass, com, quad, eps,
                   reach)


def tree_gravity(x, m, h, G, theta, parallel, potential=False, forces=True):
    """(a, phi): the softened gravitational acceleration (N, 3) at each particle from
    all the others, by the grouped Barnes-Hut walk with opening angle 0 < theta <= 1,
    and with `potential` the potential (N,) too; a is None without `forces`, phi None
    without `potential`. `parallel` shares the groups among the threads (the same
    result: each target's sum runs in the same order)."""
    n = x.shape[0]
    if n == 0:
        return (np.empty((0, 3)) if forces else None), (np.empty(0) if potential else None)
    order, tree = _tree(x, m, h)
    A = np.empty((3, n if forces else 0))
    P = np.empty(n if potential else 0)
    args = (*tree, theta, A[0], A[1], A[2], P)
    if parallel:
        _walk(*args)
    else:
        _walk_groups(0, tree[0].shape[0], *args)
    a = phi = None
    if forces:
        a = np.empty((n, 3))
        a[order] = G * A.T
    if potential:
        phi = np.empty(n)
        phi[order] = G * P
    return a, phi


def interactions(x, m, h, theta):
    """Per target, the mean number of (cells, plain pairs, softened pairs) the walk sums."""
    n = x.shape[0]
    order, tree = _tree(x, m, h)
    g0, g1, X, Y, Z, _, hs, _, start, end, skip, _, com, _, eps, reach = tree
    counts = _count_interactions(g0, g1, X, Y, Z, hs, start, end, skip, com, reach, eps, theta)
    return tuple(float(c) / n for c in counts)
