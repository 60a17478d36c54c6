"""What a robot measures: positions with Gaussian noise, within an optional range.

Every robot measures its own position, the other robots' and the dynamic obstacles' each step,
each coordinate with independent zero-mean Gaussian noise of standard deviation ``noise_std``
(the paper: variance 1 cm², so 0.01 m), drawn from the episode's generator. Entities farther
than ``sensing_range`` (true centre distance) are not measured. The static map is known
exactly; a robot's own velocity is known only as its last command (odometry).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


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
        # noise + position, one pass: the same draws and sums as position + noise.
        measured = rng.normal(0.0, noise_std, size=(num_observers, e, 2))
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
