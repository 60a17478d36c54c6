"""The view's neighbour scan (``nearest_agents_unless_tied``) against the grid search
(``agent_neighbors``): the same neighbours in the same order, or -1 exactly where two of the
nearest are equally far."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orca_env.core.neighbors import agent_neighbors, nearest_agents_unless_tied


def scan(positions: np.ndarray, i: int, neighbor_dist: float, k: int) -> tuple[int, list[int]]:
    """The scan's count for agent i (-1: tied) and its neighbours, nearest first."""
    nbr, dist = np.empty(k + 1, dtype=np.int64), np.empty(k + 1)
    found = nearest_agents_unless_tied(i, positions, len(positions), neighbor_dist, k, nbr, dist)
    return int(found), nbr[: max(found, 0)].tolist()


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 40),
    k=st.integers(1, 12),
    lattice=st.booleans(),
    neighbor_dist=st.sampled_from([0.5, 1.0, 2.5, 10.0]),
)
def test_scan_is_the_grid_search_or_says_tied(
    seed: int, n: int, k: int, lattice: bool, neighbor_dist: float
) -> None:
    rng = np.random.default_rng(seed)
    if lattice:  # exact equal distances everywhere
        positions = 0.5 * rng.integers(0, 6, (n, 2)).astype(float)
    else:
        positions = rng.uniform(0.0, 4.0, (n, 2))
    k = min(k, max(n - 1, 1))
    idx, count = agent_neighbors(positions, neighbor_dist, k)
    for i in range(n):
        found, neighbors = scan(positions, i, neighbor_dist, k)
        diff = positions - positions[i]
        d = np.delete(diff[:, 0] ** 2 + diff[:, 1] ** 2, i)
        nearest = np.sort(d[d < neighbor_dist**2])[: k + 1]
        tied = bool((nearest[1:] == nearest[:-1]).any())
        assert (found < 0) == tied
        if found >= 0:
            assert found == count[i]
            assert neighbors == idx[i, :found].tolist()


@pytest.mark.parametrize("k", [1, 3])
def test_a_tie_beyond_the_nearest_k_plus_one_does_not_matter(k: int) -> None:
    """Neighbours at 1, 2, ..., k + 1 m, then two at k + 2 m: nothing tied that matters."""
    near = [(float(r), 0.0) for r in range(1, k + 2)]
    positions = np.array([(0.0, 0.0), *near, (0.0, k + 2.0), (0.0, -(k + 2.0))])
    assert scan(positions, 0, 100.0, k) == (k, list(range(1, k + 1)))
