"""``solve_agent``: one agent's velocity, bit-identical to the full solve's row; ``solve_views``:
many agents' own views in one call, bit-identical to ``solve_agent`` on each."""

from __future__ import annotations

import numpy as np
import pytest

from orca_env.core import SolverInputs, prepare_obstacles, solve, solve_agent, validate_inputs
from orca_env.core.solver import solve_views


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


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("hard", [False, True])
def test_solve_views_equals_solve_agent_on_each_view(seed: int, hard: bool) -> None:
    """Each view's row is solve_agent's on its gathered inputs (own entity first), bit for bit."""
    rng = np.random.default_rng(seed)
    views, entities = int(rng.integers(1, 8)), int(rng.integers(1, 40))
    agents = rng.integers(0, entities, views)
    positions = rng.uniform(-6, 6, (views, entities, 2))
    velocities = rng.uniform(-1, 1, (views, entities, 2))
    prefs = rng.uniform(-1.5, 1.5, (views, 2))
    radius = rng.uniform(0.1, 0.4, (views, entities))
    max_speed = rng.uniform(0.5, 1.5, views)
    share = np.where(rng.random((views, entities)) < 0.7, 0.5, 1.0)
    visible = rng.random((views, entities)) < 0.8
    max_neighbors = int(rng.integers(0, 12))
    obstacles = prepare_obstacles(
        [[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], [(-3.0, 2.0), (-1.0, 3.0)]]
    )
    out = solve_views(
        agents, positions, velocities, prefs, radius, max_speed, share, visible, time_step=0.1,
        neighbor_dist=4.0, max_neighbors=max_neighbors, time_horizon=2.0, time_horizon_obst=2.0,
        obstacles=obstacles, hard_noncooperative=hard,
    )  # fmt: skip
    for a, own in enumerate(agents):
        others = [e for e in range(entities) if e != own and visible[a, e]]
        idx = np.array([own, *others])
        pref = velocities[a, idx].copy()
        pref[0] = prefs[a]
        inputs = SolverInputs(
            positions=positions[a, idx], velocities=velocities[a, idx], pref_velocities=pref,
            radius=radius[a, idx], max_speed=np.full(idx.size, max_speed[a]),
            share=share[a, idx], time_step=0.1, neighbor_dist=4.0, max_neighbors=max_neighbors,
            time_horizon=2.0, time_horizon_obst=2.0, obstacles=obstacles, hard_noncooperative=hard,
        )  # fmt: skip
        assert np.array_equal(out[a], solve_agent(inputs, 0))


@pytest.mark.parametrize("seed", range(5))
def test_solve_views_on_a_lattice_reuse_nothing_between_views(seed: int) -> None:
    """Views share the kernel's buffers: a large view, then small ones, then large again, on
    lattice positions (neighbours at exactly equal distances, whose order the grid decides),
    each still bit for bit solve_agent on its own inputs."""
    rng = np.random.default_rng(seed)
    entities = 30
    grid = np.stack(np.meshgrid(np.arange(6.0), np.arange(5.0)), axis=-1).reshape(-1, 2)
    views = 9
    agents = rng.integers(0, entities, views)
    positions = np.broadcast_to(0.8 * grid, (views, entities, 2)).copy()
    velocities = rng.choice([-0.5, 0.0, 0.5], (views, entities, 2))
    prefs = rng.uniform(-1.0, 1.0, (views, 2))
    radius = np.full((views, entities), 0.3)
    max_speed = np.full(views, 1.0)
    share = np.full((views, entities), 0.5)
    fraction = np.array([1.0, 0.0, 0.1, 1.0, 0.3, 0.0, 1.0, 0.5, 1.0])
    visible = rng.random((views, entities)) < fraction[:, None]
    kw = dict(
        time_step=0.1, neighbor_dist=2.5, max_neighbors=6, time_horizon=2.0,
        time_horizon_obst=1.0, obstacles=prepare_obstacles([[(1.3, 1.3), (2.1, 1.3)]]),
    )  # fmt: skip
    out = solve_views(agents, positions, velocities, prefs, radius, max_speed, share, visible, **kw)
    for a, own in enumerate(agents):
        idx = np.array([own, *(e for e in range(entities) if e != own and visible[a, e])])
        pref = velocities[a, idx].copy()
        pref[0] = prefs[a]
        inputs = SolverInputs(
            positions=positions[a, idx], velocities=velocities[a, idx], pref_velocities=pref,
            radius=radius[a, idx], max_speed=np.full(idx.size, 1.0), share=share[a, idx], **kw,
        )  # fmt: skip
        assert np.array_equal(out[a], solve_agent(inputs, 0))
