"""Shared by the core's tests: template obstacles, seeded random states, a solve on a state."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

import orca_env

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
TRIANGLE = np.array([[0.0, 0.0], [1.2, 0.2], [0.4, 1.0]])
DENT = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.5], [0.0, 2.0]])
"""Concave at its fourth vertex."""
SEGMENT = np.array([[0.0, 0.0], [1.5, 0.5]])
TEMPLATES = (SQUARE, TRIANGLE, DENT, SEGMENT)
"""Counter-clockwise obstacles in metres, every edge at least 1 m long (scaled by s, at least
s m: the fuzz test scales them just above ``MIN_EDGE_LENGTH``)."""


def random_state(seed: int, n: int, with_obstacles: bool = True) -> dict[str, Any]:
    """The solver's keyword arguments for n agents of random floats (no exact distance ties)
    spread over a 10 m square, with the four templates scaled and placed at random."""
    rng = np.random.default_rng(seed)
    obstacles = []
    if with_obstacles:
        obstacles = [t * rng.uniform(0.5, 2.0) + rng.uniform(-5, 5, 2) for t in TEMPLATES]
    return {
        "positions": rng.uniform(-5, 5, (n, 2)),
        "velocities": rng.uniform(-1.5, 1.5, (n, 2)),
        "pref_velocities": rng.uniform(-2, 2, (n, 2)),
        "radius": rng.uniform(0.1, 0.6, n),
        "max_speed": rng.uniform(0.5, 2.0, n),
        "time_step": 0.1,
        "neighbor_dist": float(rng.uniform(1, 10)),
        "max_neighbors": int(rng.integers(0, 12)),
        "time_horizon": float(rng.uniform(0.5, 5)),
        "time_horizon_obst": float(rng.uniform(0.5, 5)),
        "obstacles": obstacles,
        "cooperative": rng.random(n) < 0.7,
    }


def solve(state: dict[str, Any]) -> NDArray[np.float64]:
    """``orca_velocities`` on a state of its keyword arguments."""
    s = dict(state)
    return orca_env.orca_velocities(
        s.pop("positions"), s.pop("velocities"), s.pop("pref_velocities"), **s
    )
