"""``solve_agent``: one agent's velocity, bit-identical to the full solve's row."""

from __future__ import annotations

import numpy as np
import pytest

from orca_env.core import solve, solve_agent, validate_inputs


@pytest.mark.parametrize("seed", range(20))
def test_solve_agent_equals_full_solve(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 80))
    inputs = validate_inputs(
        rng.uniform(-8, 8, (n, 2)), rng.uniform(-1, 1, (n, 2)), rng.uniform(-1.5, 1.5, (n, 2)),
        radius=rng.uniform(0.1, 0.4, n), max_speed=1.0, time_step=0.1, neighbor_dist=4.0,
        max_neighbors=10, time_horizon=2.0, time_horizon_obst=2.0,
        obstacles=[[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], [(-3.0, 2.0), (-1.0, 3.0)]],
        cooperative=rng.random(n) < 0.7,
    )  # fmt: skip
    full = solve(inputs)
    for agent in range(n):
        assert np.array_equal(solve_agent(inputs, agent), full[agent])


def test_solve_agent_rejects_a_bad_index() -> None:
    inputs = validate_inputs(
        np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((2, 2)), np.zeros((2, 2)),
        radius=0.1, max_speed=1.0, time_step=0.1, neighbor_dist=2.0, max_neighbors=5,
        time_horizon=1.0, time_horizon_obst=1.0,
    )  # fmt: skip
    with pytest.raises(ValueError, match="agent must be in"):
        solve_agent(inputs, 2)
