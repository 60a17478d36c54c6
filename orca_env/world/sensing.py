"""What a robot measures: positions with Gaussian noise, within an optional range.

Every robot measures its own position, the other robots' and the dynamic obstacles' each step,
each coordinate with independent zero-mean Gaussian noise of standard deviation ``noise_std``
(the paper: variance 1 cm², so 0.01 m), drawn from the episode's generator. Entities farther
than ``sensing_range`` (true centre distance) are not measured. The static map is known
exactly; a robot's own velocity is known only as its last command (odometry).

Bounded measurement (the scene's ``sensing_neighbors`` = K, :func:`measure_nearest`): each
robot measures itself and at most K other entities, the K nearest within ``sensing_range``
(true centre distance, ties by entity index), found on a uniform grid; noise is drawn only for
what is measured, so a step costs about N (K + 1) instead of N x E. Its S = K + 1 slots hold
the measured entities sorted by index (padded with -1), so with K >= E - 1 every robot measures
what the dense measurement gives it, the same noise draws included (bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orca_env.core.proximity import nearest_entities, slot_positions


def measure(
    true_positions: NDArray[np.float64],
    num_observers: int,
    noise_std: float,
    sensing_range: float,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Each observer's measurement of every entity.

    Args:
        true_positions: (E, 2) m, the robots first (observer i is entity i), then obstacles.
        num_observers: N, the number of robots.
        noise_std: m, per-axis standard deviation (0 for exact measurements).
        sensing_range: m (inf for no limit).
        rng: the episode's generator.

    Returns:
        positions (N, E, 2) measured, and visible (N, E) bool (an observer always sees itself).
        Positions of invisible entities are zeros; ``visible`` says which ones they are.
    """
    e = true_positions.shape[0]
    if noise_std > 0.0:
        # rng.normal(0.0, std) returns 0.0 + std x a standard normal draw: the same numbers
        # (an exact zero draw aside, whose sign 0.0 + would drop), filled as the batched env
        # fills its copies' rows. Then noise + position, the same sums as position + noise.
        measured = rng.standard_normal(size=(num_observers, e, 2))
        measured *= noise_std
        measured += true_positions
    else:
        measured = np.broadcast_to(true_positions, (num_observers, e, 2)).copy()
    if math.isfinite(sensing_range):
        diff = true_positions[None, :, :] - true_positions[:num_observers, None, :]
        visible = np.einsum("ijk,ijk->ij", diff, diff) <= sensing_range**2
        measured[~visible] = 0.0
    else:
        visible = np.empty((num_observers, e), dtype=bool)
        visible.fill(True)
    return measured, visible


def measure_nearest(
    true_positions: NDArray[np.float64],
    num_observers: int,
    noise_std: float,
    sensing_range: float,
    max_others: int,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64]]:
    """Each observer's measurement of itself and its ``max_others`` = K nearest entities.

    Args: as :func:`measure`, and ``max_others`` K >= 1, the most other entities measured.

    Returns:
        positions (N, S, 2) measured (S = K + 1 slots; zeros in empty slots), visible (N, S)
        bool (the slot holds a measurement), entities (N, S) int64, the measured entity of
        each slot (the observer itself included), sorted by index, -1 for an empty slot.
        Noise is drawn for the measured slots only, in row order (observer, then slot).
    """
    range_sq = sensing_range**2 if math.isfinite(sensing_range) else math.inf
    entities = nearest_entities(true_positions, num_observers, int(max_others), range_sq)
    visible = entities >= 0
    filled = int(np.count_nonzero(visible))
    noise = rng.normal(0.0, noise_std, size=(filled, 2)) if noise_std > 0.0 else np.zeros((0, 2))
    # noise + position, as measure() sums them
    measured = slot_positions(np.ascontiguousarray(true_positions), entities, noise)
    return measured, visible, entities
