"""The cell-sorted Verlet list finds exactly the pairs the O(N^2) loop finds, and is
a deterministic function of the positions it was built from."""

import numpy as np
import pytest

from toystar.neighbours.cells import grid_period
from toystar.neighbours.verlet import VerletList, adapted_skin, brute_force_pairs, build_verlet_list
from toystar.physics.polytrope import sample_ball


def build(x, radius, *args):
    """build_verlet_list with a radius for every particle (a number: all equal)."""
    return build_verlet_list(x, np.broadcast_to(np.asarray(radius, float), (len(x),)), *args)


def pair_set(perm, start, end, index, *_):
    """The list's pairs in the original particle numbering."""
    return {(int(perm[k]), int(perm[j])) for k in range(len(start)) for j in index[start[k]:end[k]]}


def rows(perm, start, end, index, *_):
    return [index[start[k]:end[k]].tolist() for k in range(len(start))]


def reference_pairs(x, radius):
    start, index = brute_force_pairs(x, np.broadcast_to(np.asarray(radius, float), (len(x),)).copy())
    return {(i, int(j)) for i in range(len(x)) for j in index[start[i]:start[i + 1]]}


@pytest.mark.parametrize("radius", [0.03, 0.2, 0.5, 2.0])
def test_cell_list_finds_exactly_the_brute_force_pairs(radius):
    # 0.03: the ball spans 50 cells, far more than the grid period of 8, so cells alias
    # onto shared buckets; 2.0: every pair is a neighbour
    x, _, _ = sample_ball(1500 if radius < 1 else 400, 0.75, 2.0, seed=1)
    built = build(x, radius)
    perm, start, end, index, totals = built[:5]
    # written in one pass into the room a previous build's totals give each chunk, or
    # (too little room: half the totals) counted again: the same rows
    for previous in (totals, totals // 2):
        again = build(x, radius, previous)
        assert np.array_equal(again[0], perm) and rows(*again) == rows(*built)
    fast = pair_set(*built)
    assert fast == reference_pairs(x, radius)
    assert len(fast) == totals.sum() == np.sum(end - start)  # no pair twice
    assert all((j, i) in fast for i, j in fast)  # symmetric
    assert sorted(perm) == list(range(len(x)))


def test_far_flung_and_negative_coordinates(rng):
    x = rng.uniform(-1, 1, (400, 3))
    x[0] = [1e6, -1e6, 3e5]
    x[1] = x[0] + [0.05, 0, 0]
    fast = pair_set(*build(x, 0.2))
    assert fast == reference_pairs(x, 0.2)
    assert (0, 1) in fast


def test_cell_order_puts_close_particles_close_in_memory():
    """Neighbours in space sit near each other in the sorted order, which is what keeps
    the memory traffic per particle flat at large N."""
    x, _, _ = sample_ball(20000, 0.75, 2.0, seed=5)
    _, start, end, index = build(x, 0.05)[:4]
    k = np.repeat(np.arange(len(x)), end - start)
    j = np.concatenate([index[start[q]:end[q]] for q in range(len(x))]).astype(np.int64)
    sorted_gap = np.median(np.abs(j - k))
    random_gap = len(x) / 3  # median |i - j| of two random indices
    assert grid_period(len(x)) ** 3 * 2 >= len(x)
    assert sorted_gap < random_gap / 20


@pytest.mark.parametrize("spread", [1.0, 4.0])
def test_lists_of_unequal_smoothing_lengths_hold_the_pairs_within_either(spread):
    """Each particle its own radius (up to `spread` times another's): the list holds
    exactly the pairs closer than max(R_i, R_j), as the O(N^2) search finds them, in
    either particle's row, whether written in one pass or counted first."""
    x, _, _ = sample_ball(1500, 0.75, 2.0, seed=9)
    radius = np.random.default_rng(2).uniform(0.05, 0.05 * spread, len(x))
    radius[0] = 0.4  # one particle reaching far beyond the others
    built = build_verlet_list(x, radius)
    start, index = brute_force_pairs(x, radius)
    expected = {(i, int(j)) for i in range(len(x)) for j in index[start[i]:start[i + 1]]}
    assert pair_set(*built) == expected
    assert all((j, i) in expected for i, j in expected)
    again = build_verlet_list(x, radius, built[4] // 2)
    assert rows(*again) == rows(*built)


def test_list_stays_valid_while_smoothing_lengths_grow_within_the_skin():
    """(largest move) + max_i (d_i + growth of H_i) <= skin keeps the list, and the kept
    list still holds every pair within max(H_i, H_j); past it, it rebuilds, and the
    rebuilt list holds the pairs of the grown radii."""
    x, _, m = sample_ball(500, 0.75, 2.0, seed=4)
    H = np.full(len(m), 0.2)
    nl = VerletList(skin_fraction=0.25)  # skin 0.05
    nl.update(x, H, m)
    moved = x.copy()
    moved[3] += [0.01, 0, 0]
    grown = H.copy()
    grown[5] += 0.039  # 0.01 + (0 + 0.039) < 0.05: the grower is not the mover
    assert not nl.update(moved, grown, m)
    assert pair_set(nl.perm, nl.start, nl.end, nl.index) >= reference_pairs(moved, grown)
    moved[5] += [0.0, 0.005, 0]  # 0.01 + (0.005 + 0.039) > 0.05
    assert nl.update(moved, grown, m)
    assert pair_set(nl.perm, nl.start, nl.end, nl.index) >= reference_pairs(moved, grown)
    again = moved.copy()
    again[7] += [0.0, 0.0, 0.01]
    longer = grown.copy()
    longer[7] += 0.029  # 0.01 + (0.01 + 0.029) < 0.05: one particle moves and grows
    assert not nl.update(again, longer, m)
    assert pair_set(nl.perm, nl.start, nl.end, nl.index) >= reference_pairs(again, longer)
    longer[7] += 0.002
    assert nl.update(again, longer, m)


def test_list_is_a_function_of_the_positions_alone(rng):
    x, _, _ = sample_ball(800, 0.75, 2.0, seed=3)
    a = build(x, 0.25)
    b = build(x.copy(), 0.25)
    assert np.array_equal(a[0], b[0]) and rows(*a) == rows(*b)


def test_verlet_list_rebuilds_only_after_half_the_skin():
    x, _, m = sample_ball(500, 0.75, 2.0, seed=2)
    H = np.full(len(m), 0.2)
    nl = VerletList(skin_fraction=0.25)
    assert nl.update(x, H, m)
    moved = x.copy()
    moved[7] += [0.024, 0, 0]  # < skin/2 = 0.025
    assert not nl.update(moved, H, m)
    k = int(np.flatnonzero(nl.perm == 7)[0])
    assert nl.X[k] == moved[7, 0] and nl.m[k] == m[7]  # the sorted copies follow x
    moved[7] += [0.002, 0, 0]
    assert nl.update(moved, H, m)
    assert nl.builds == 2


def test_list_without_a_skin_rebuilds_on_any_motion():
    """skin 0: the update measures the motion without copying x into cell order (the
    rebuild sorts it); the list is then exactly the pairs within h, and a state that
    did not move keeps its list and its sorted copies."""
    x, _, m = sample_ball(500, 0.75, 2.0, seed=3)
    H = np.full(len(m), 0.2)
    nl = VerletList(skin_fraction=0.0)
    assert nl.update(x, H, m)
    assert not nl.update(x.copy(), H, m)
    moved = x.copy()
    moved[11] += [1e-9, 0, 0]
    assert nl.update(moved, H, m) and nl.builds == 2
    assert np.array_equal(nl.X, moved[nl.perm, 0]) and np.array_equal(nl.Z, moved[nl.perm, 2])
    assert pair_set(nl.perm, nl.start, nl.end, nl.index) == reference_pairs(moved, 0.2)


def test_restored_list_equals_the_original():
    x, _, m = sample_ball(600, 0.75, 2.0, seed=6)
    H = np.full(len(m), 0.2)
    nl = VerletList(skin_fraction="auto")
    nl.update(x, H, m)
    rng = np.random.default_rng(0)
    for step in range(1, 4):  # move on, so that the skin has adapted
        x = x + rng.normal(0.0, 0.01, x.shape)
        nl.update(x, H, m, step)
    saved = {k: np.array(v) for k, v in nl.state().items()}
    again = VerletList(skin_fraction="auto")
    again.restore(saved, H)
    for name in ("perm", "skin", "built_at"):
        assert np.array_equal(getattr(nl, name), getattr(again, name)), name
    assert [r.tolist() for r in nl.rows()] == [r.tolist() for r in again.rows()]
    assert nl.skin != 0.25 * 0.2


def test_adapted_skin_minimises_the_cost_model():
    """adapted_skin(rate) against a brute-force minimum of
    cost(s) = (1+s)^3 (1 + 2 b rate / s) over s in (0, 0.5], or 0 (rebuild each step,
    cost 1 + b) where that is cheaper."""
    b = 2.0
    s = np.linspace(1e-4, 0.5, 200001)
    for rate in (1e-4, 1e-3, 0.01, 0.022, 0.03, 0.05, 0.2):
        cost = (1 + s) ** 3 * (1 + 2 * b * rate / s)
        best = 0.0 if cost.min() >= 1 + b else s[np.argmin(cost)]
        assert adapted_skin(rate, b) == pytest.approx(best, abs=1e-3)
    assert adapted_skin(0.2) == 0.0 and 0.1 < adapted_skin(0.022) < 0.2
    # a blow-up's motion (a fixed dt far past the stability limit) asks for no skin,
    # never a ZeroDivisionError: the watchdog is the one to stop the run
    for rate in (1e15, 1e300, float("inf"), float("nan")):
        assert adapted_skin(rate) == 0.0
