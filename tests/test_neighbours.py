"""The cell list / Verlet list finds exactly the pairs the O(N^2) loop finds."""

import numpy as np
import pytest

from toystar.neighbours import VerletList, brute_force_pairs, build_verlet_list
from toystar.polytrope import sample_ball


def pair_set(start, index):
    return {(i, int(j)) for i in range(len(start) - 1) for j in index[start[i]:start[i + 1]]}


@pytest.mark.parametrize("radius", [0.05, 0.2, 0.5, 2.0])
def test_cell_list_finds_exactly_the_brute_force_pairs(radius):
    x, _, _ = sample_ball(1500, 0.75, 2.0, seed=1)
    fast = pair_set(*build_verlet_list(x, radius))
    assert fast == pair_set(*brute_force_pairs(x, radius))
    assert all((j, i) in fast for i, j in fast)  # symmetric


def test_far_flung_and_negative_coordinates(rng):
    x = rng.uniform(-1, 1, (400, 3))
    x[0] = [1e6, -1e6, 3e5]
    x[1] = x[0] + [0.05, 0, 0]
    fast = pair_set(*build_verlet_list(x, 0.2))
    assert fast == pair_set(*brute_force_pairs(x, 0.2))
    assert (0, 1) in fast


def test_verlet_list_rebuilds_only_after_half_the_skin(rng):
    x, _, _ = sample_ball(500, 0.75, 2.0, seed=2)
    nl = VerletList(h=0.2, skin_fraction=0.25)
    assert nl.update(x)
    moved = x.copy()
    moved[7] += [0.024, 0, 0]  # < skin/2 = 0.025
    assert not nl.update(moved)
    moved[7] += [0.002, 0, 0]
    assert nl.update(moved)
