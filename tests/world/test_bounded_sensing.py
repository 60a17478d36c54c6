"""The bounded measurement (``sensing_neighbors``): the K nearest within range, found on a
grid, against a brute-force search and the dense measurement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orca_env.world.sensing import measure, measure_nearest


def _brute_nearest(positions: np.ndarray, observer: int, k: int, sensing_range: float) -> list[int]:
    """The observer's K nearest others within range (squared distance, ties by index)."""
    diff = positions - positions[observer]
    d = np.einsum("ij,ij->i", diff, diff)
    others = [j for j in range(len(positions)) if j != observer and d[j] <= sensing_range**2]
    return sorted(sorted(others, key=lambda j: (d[j], j))[:k])


@pytest.mark.parametrize("seed", range(6))
def test_the_k_nearest_within_range_are_measured(seed: int) -> None:
    rng = np.random.default_rng(seed)
    e = int(rng.integers(2, 90))
    n = int(rng.integers(1, e + 1))
    # Clustered points on a lattice: many equal distances, so the tie rule is exercised.
    positions = rng.integers(-6, 7, size=(e, 2)).astype(np.float64) * 0.5
    k = int(rng.integers(1, 12))
    sensing_range = float(rng.choice([math.inf, 1.0, 2.5]))
    measured, visible, entities = measure_nearest(positions, n, 0.0, sensing_range, k, rng)
    assert measured.shape == (n, k + 1, 2) and entities.shape == (n, k + 1)
    for i in range(n):
        expect = sorted([i, *_brute_nearest(positions, i, k, sensing_range)])
        filled = entities[i][entities[i] >= 0]
        assert filled.tolist() == expect  # sorted by index, the observer itself included
        assert (entities[i][len(expect) :] == -1).all()  # padding at the end
        assert visible[i].tolist() == [s < len(expect) for s in range(k + 1)]
        np.testing.assert_array_equal(measured[i, : len(expect)], positions[expect])
        assert (measured[i, len(expect) :] == 0.0).all()


def test_noise_is_drawn_only_for_the_measured_slots() -> None:
    rng = np.random.default_rng(1)
    positions = rng.uniform(-5.0, 5.0, size=(40, 2))
    measured, visible, entities = measure_nearest(
        positions, 30, 0.01, 2.0, 5, np.random.default_rng(7)
    )
    filled = int(visible.sum())
    assert filled < 30 * 6  # some robots see fewer than 5 within 2 m
    draws = np.random.default_rng(7).normal(0.0, 0.01, size=(filled, 2))
    np.testing.assert_array_equal(measured[visible], draws + positions[entities[visible]])
    assert (measured[~visible] == 0.0).all()


@pytest.mark.parametrize(("n", "m"), [(12, 3), (7, 0), (1, 2)])
def test_k_of_every_other_entity_and_no_range_is_the_dense_measurement(n: int, m: int) -> None:
    """With K >= E - 1 and an infinite range the slots are the entities in index order and the
    noise draws are the dense measurement's, bit for bit."""
    positions = np.random.default_rng(n).uniform(-3.0, 3.0, size=(n + m, 2))
    dense, dense_visible = measure(positions, n, 0.01, math.inf, np.random.default_rng(3))
    bounded, visible, entities = measure_nearest(
        positions, n, 0.01, math.inf, n + m + 4, np.random.default_rng(3)
    )
    e = n + m
    assert (entities[:, :e] == np.arange(e)).all() and (entities[:, e:] == -1).all()
    np.testing.assert_array_equal(bounded[:, :e], dense)
    np.testing.assert_array_equal(visible[:, :e], dense_visible)


def test_a_finite_range_measures_the_dense_measurement_s_entities() -> None:
    """In range and K >= E - 1: the same entities as the dense measurement (its noise draws
    differ: the dense one draws for every entity, in range or not)."""
    positions = np.random.default_rng(4).uniform(-4.0, 4.0, size=(30, 2))
    _, dense_visible = measure(positions, 25, 0.0, 1.5, np.random.default_rng(0))
    _, _, entities = measure_nearest(positions, 25, 0.0, 1.5, 29, np.random.default_rng(0))
    for i in range(25):
        assert entities[i][entities[i] >= 0].tolist() == np.flatnonzero(dense_visible[i]).tolist()
