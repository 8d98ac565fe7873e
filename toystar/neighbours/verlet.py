"""The Verlet list: every particle's neighbours within its search radius H + skin, in
cell order (built by toystar/neighbours/verlet_build.py), and the rule for when it must
be built again, with the pass that checks it.

The list stays valid while 2 d + g <= skin, with d the largest distance a particle has
moved since the build (``x_ref``) and g the growth of the H since then (``h_ref``):
max_i (d_i + (H_i - H_ref,i)+) - d, at most the largest growth of any H_i
(_growth): a pair further apart than max(H_i, H_j) + skin at the build can
then not have come within max(H_i, H_j) of each other. The check rides along the
update's copy of the positions into cell order (gather_sorted).

Everything here is a deterministic function of ``x_ref`` and ``h_ref``: a run resumed
from a snapshot that stores them rebuilds exactly the same order and list and
reproduces the uninterrupted run bit for bit.
"""

from math import sqrt

import numpy as np
from numba import njit, prange

from toystar.neighbours.verlet_build import brute_force_pairs, build_verlet_list, count_pairs_within  # noqa: F401
from toystar.parallel import PARALLEL_MIN_PARTICLES


@njit(cache=True)
def _gather_rows(x, x_ref, perm, X, Y, Z, copy, lo, hi):
    """With copy: rows lo:hi of x into cell order; else read x in its own order. Either
    way, the largest squared distance a particle has moved from x_ref."""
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


@njit(parallel=True, cache=True)
def _gather_parallel(x, x_ref, perm, X, Y, Z, copy):
    n = x.shape[0]
    chunk = 4096
    nchunks = (n + chunk - 1) // chunk
    d2 = np.zeros(nchunks)
    for c in prange(nchunks):
        d2[c] = _gather_rows(x, x_ref, perm, X, Y, Z, copy, c * chunk, min(n, (c + 1) * chunk))
    return d2.max() if nchunks else 0.0


@njit(cache=True)
def _growth(x, x_ref, h, h_ref, moved):
    """The growth the list must allow for, max_i (d_i + (h_i - h_ref_i)+) - moved (d_i
    the distance particle i moved, `moved` the largest), and whether any h differs
    from its h_ref (one pass in the particles' own order).

    A pair (i, j) the list left out stays out of reach while d_i + d_j +
    max(g_i, g_j)+ <= skin, which max_k d_k + max_k (d_k + g_k+) bounds: with this
    growth g, the list's test 2 moved + g <= skin. It is at most the largest g_i: a
    particle whose H grows need not be the one that moves."""
    reach = moved
    changed = False
    for i in range(h.shape[0]):
        g = h[i] - h_ref[i]
        changed = changed or g != 0.0
        if g > 0.0:
            d = sqrt((x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2)
            reach = max(reach, d + g)
    return reach - moved, changed


@njit(cache=True)
def _inverse_sorted(h, perm, inv_h):
    for k in range(perm.shape[0]):
        inv_h[k] = 1.0 / h[perm[k]]


def gather_sorted(x, x_ref, h, h_ref, perm, X, Y, Z, inv_h):
    """Copy the positions and 1/h into cell order (X[k] = x[perm[k], 0], ...,
    inv_h[k] = 1/h[perm[k]]; no copy when X is None) and return (the largest squared
    distance any particle has moved from x_ref, the growth of the H the list must
    allow for, at most the largest h - h_ref: _growth). The maxima are
    exact in any order. inv_h is left alone while every h equals its h_ref (the build
    wrote 1/h_ref); h None says the radii never change, and they are not read."""
    copy = X is not None
    args = (x, x_ref, perm, X, Y, Z, copy) if copy else (x, x_ref, perm, x[:0, 0], x[:0, 0], x[:0, 0], False)
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        moved2 = _gather_parallel(*args)
    else:
        moved2 = _gather_rows(*args, 0, x.shape[0])
    if h is None:  # the support radii never change (VerletList's fixed_h)
        return moved2, 0.0
    grown, changed = _growth(x, x_ref, h, h_ref, sqrt(moved2))
    if copy and changed:
        _inverse_sorted(h, perm, inv_h)
    return moved2, grown


def adapted_skin(rate, build_cost=2.0, largest=0.5):
    """The skin (as a fraction of H) that makes a step cheapest when the fastest
    particle moves `rate` H per step.

    A list of skin s holds (1+s)^3 times the pairs within H, and lasts s/(2 rate)
    steps; a step costs the two passes over it, plus a rebuild (`build_cost` times the
    passes) every s/(2 rate) steps:  cost(s) = (1+s)^3 (1 + c/s), c = 2 build_cost rate.
    Its minimum solves 3 s^2 + 2 c s - c = 0; when even that costs more than
    rebuilding a list of skin 0 every step (1 + build_cost), the skin is 0.
    build_cost = 2 is what a build measured against the two passes (docs/performance.md).
    """
    if not rate < 1e100:  # a blow-up (inf, NaN, absurd speeds): rebuild every step
        return 0.0
    if rate <= 0.0:
        return largest
    c = 2.0 * build_cost * rate
    s = (sqrt(c * c + 3.0 * c) - c) / 3.0
    if s <= 0.0 or (1.0 + s) ** 3 * (1.0 + c / s) >= 1.0 + build_cost:  # s = 0: c beyond round-off
        return 0.0
    return min(s, largest)


class VerletList:
    """A neighbour list of radius H + skin, in cell order, that rebuilds itself only
    when needed.

    ``update(x, h, m, step)`` puts the positions, 1/H and (once per list) the masses
    in cell order (``X``, ``Y``, ``Z``, ``inv_h``, ``m``), and rebuilds the list
    instead when it is no longer valid (module docstring); it returns True when it
    rebuilt. The skin is a fraction of the largest H; with ``skin_fraction = "auto"``
    each rebuild picks the next fraction from how fast the particles moved since the
    last one (:func:`adapted_skin`): a wide skin for a settling star, none when
    particles cross a fair part of H every step.

    Everything the next steps depend on (x_ref, h_ref, the skin, the step it was
    built at) is in :meth:`state`; :meth:`restore` rebuilds the identical rows from it
    on resume (where in ``index`` they lie may differ: that depends on the earlier
    builds).
    """

    def __init__(self, skin_fraction=0.25, fixed_h=False):
        """fixed_h: the support radii never change after the first build (the pressure
        effect's fixed h), so updates need not compare them with h_ref."""
        self.fixed_h = fixed_h
        self.adaptive = skin_fraction == "auto"
        self.skin_fraction = 0.25 if self.adaptive else skin_fraction
        self.skin = None  # absolute; set by the first build from the largest H
        self.built_at = 0  # the step the list was built at
        self.x_ref = self.h_ref = None
        self.perm = self.start = self.end = self.index = None
        self.totals = None  # entries per build chunk, the room the next build gives them
        self.entries = 0  # entries of the list (each pair twice, once in each particle's row)
        self.X = self.Y = self.Z = self.m = self.inv_h = None
        self.equal_h = False
        self.builds = 0
        self.moved = 0.0  # the largest distance a particle has moved since the build

    def build(self, x_ref, h_ref, step=0):
        """Build the list of radius H + skin from the positions x_ref and the support
        radii h_ref; X, Y, Z and inv_h are then theirs in cell order, and the masses are
        sorted at the next update."""
        self.x_ref = np.array(x_ref, dtype=np.float64)
        kept = self.fixed_h and self.h_ref is not None and self.h_ref.shape[0] == self.x_ref.shape[0]
        if not kept:  # with fixed_h the radii of the first build serve every later one
            self.h_ref = np.array(h_ref, dtype=np.float64)
            self._h_min, self.h_max = ((float(self.h_ref.min()), float(self.h_ref.max()))
                                       if self.h_ref.size else (1.0, 1.0))
        equal = self._h_min == self.h_max
        if self.skin is None:
            self.skin = self.skin_fraction * self.h_max
        # one radius for all when every H is equal (fixed h): the build reads no radii
        radius = self.h_max + self.skin if equal else self.h_ref + self.skin
        (self.perm, self.start, self.end, self.index, self.totals, self.X, self.Y,
         self.Z) = build_verlet_list(self.x_ref, radius, self.totals, self.index)
        if not (kept and equal):  # equal radii: 1/H in cell order is 1/H in any order
            self.inv_h = np.full(self.h_ref.shape[0], 1.0 / self.h_max) if equal else 1.0 / self.h_ref[self.perm]
        # every particle has the same H, and keeps it while the list lives
        self.equal_h = equal and self.fixed_h
        self.entries = int(self.totals.sum())
        self.built_at = step
        self.m = None
        self.builds += 1
        self.moved = 0.0

    def state(self):
        """The arrays that determine the list and its next rebuilds."""
        state = {"reference_positions": self.x_ref, "skin": np.array([self.skin]),
                 "built_at": np.array([self.built_at])}
        if not self.fixed_h:  # else they are the snapshot's smoothing lengths
            state["reference_smoothing_lengths"] = self.h_ref
        return state

    def restore(self, state, h):
        """Rebuild the list saved by state() (a snapshot's copy of it); h, the current
        support radii, stands in for a file written before h_ref was saved."""
        if "skin" in state:
            self.skin = float(np.asarray(state["skin"]).reshape(-1)[0])
        built_at = int(np.asarray(state["built_at"]).reshape(-1)[0]) if "built_at" in state else 0
        self.build(state["reference_positions"], state.get("reference_smoothing_lengths", h), built_at)

    def update(self, x, h, m, step=0):
        if self.x_ref is None or self.x_ref.shape != x.shape:
            self.build(x, h, step)
            rebuilt = True
        else:
            h = None if self.fixed_h else h
            if self.skin == 0.0:
                # any motion rebuilds a list without a skin, and the build sorts x itself:
                # measure the motion only (for the next skin), reading x in its own order
                moved2, grown = gather_sorted(x, self.x_ref, h, self.h_ref, self.perm, None, None, None, None)
                if moved2 == 0.0 and grown <= 0.0:
                    gather_sorted(x, self.x_ref, h, self.h_ref, self.perm, self.X, self.Y, self.Z, self.inv_h)
            else:
                moved2, grown = gather_sorted(x, self.x_ref, h, self.h_ref, self.perm, self.X, self.Y, self.Z,
                                              self.inv_h)
            rebuilt = grown > self.skin or moved2 > (0.5 * (self.skin - grown)) ** 2
            self.moved = sqrt(moved2)
            if rebuilt:
                if self.adaptive:
                    steps = max(1, step - self.built_at)
                    self.skin = adapted_skin(sqrt(moved2) / (steps * self.h_max)) * self.h_max
                self.build(x, self.h_ref if h is None else h, step)  # also sorts x into X, Y, Z
        if self.m is None:  # the masses never change: sorted once per list
            self.m = np.ascontiguousarray(m, dtype=np.float64)[self.perm]
        return rebuilt

    def rows(self):
        """The list as one row per sorted particle (for tests and inspection)."""
        return [self.index[self.start[k]:self.end[k]] for k in range(self.start.shape[0])]
