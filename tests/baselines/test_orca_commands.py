"""``orca_commands``: every robot's ORCA on its own estimates in one compiled call, bit for bit
what one ``solve_agent`` call per robot gives on its gathered view (robot first, parked robots at
rest, shares by kind)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.orca_common import orca_command, orca_commands
from orca_env.core import SolverInputs, prepare_obstacles, solve_agent
from orca_env.env.observations import KIND_DYNAMIC, KIND_PARKED, KIND_ROBOT
from orca_env.scenes.spec import OrcaParams

PARAMS = OrcaParams(neighbor_dist=3.0, max_neighbors=6, time_horizon=2.0, time_horizon_obst=1.0)
OBSTACLES = prepare_obstacles([[(2.0, -1.0), (3.0, -1.0), (3.0, 1.0), (2.0, 1.0)]])


def _one_view(
    robot: int,
    positions: np.ndarray,
    velocities: np.ndarray,
    visible: np.ndarray,
    radii: np.ndarray,
    kinds: np.ndarray,
    own: np.ndarray,
    pref: np.ndarray,
    max_speed: float,
    dynamic_share: float,
    hard: bool,
) -> np.ndarray:
    """One robot's command as the per-robot code computes it: its view gathered, then solved."""
    others = [e for e in range(kinds.size) if e != robot and visible[e]]
    idx = np.array([robot, *others])
    vel = velocities[idx].copy()
    vel[kinds[idx] == KIND_PARKED] = 0.0
    vel[0] = own
    prefs = vel.copy()
    prefs[0] = pref
    share = {KIND_ROBOT: 0.5, KIND_DYNAMIC: dynamic_share, KIND_PARKED: 1.0}
    inputs = SolverInputs(
        positions=positions[idx], velocities=vel, pref_velocities=prefs, radius=radii[idx],
        max_speed=np.full(idx.size, max_speed),
        share=np.array([share[int(k)] for k in kinds[idx]], dtype=np.float64), time_step=0.05,
        neighbor_dist=PARAMS.neighbor_dist, max_neighbors=PARAMS.max_neighbors,
        time_horizon=PARAMS.time_horizon, time_horizon_obst=PARAMS.time_horizon_obst,
        obstacles=OBSTACLES, hard_noncooperative=hard,
    )  # fmt: skip
    return solve_agent(inputs, 0)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(("dynamic_share", "hard"), [(0.5, False), (1.0, True)])
def test_orca_commands_equal_one_solve_per_robot(
    seed: int, dynamic_share: float, hard: bool
) -> None:
    rng = np.random.default_rng(seed)
    num_robots, entities = 5, 9
    robots = rng.permutation(num_robots)[: int(rng.integers(1, num_robots + 1))]
    views = robots.size
    positions = rng.uniform(-2.5, 2.5, (views, entities, 2))
    velocities = rng.uniform(-1, 1, (views, entities, 2))
    visible = rng.random((views, entities)) < 0.8
    radii = rng.uniform(0.1, 0.3, (views, entities))
    kinds = np.array([KIND_ROBOT] * num_robots + [KIND_DYNAMIC] * (entities - num_robots))
    kinds[rng.integers(0, num_robots)] = KIND_PARKED
    kinds = np.broadcast_to(kinds, (views, entities)).copy()
    own = rng.uniform(-1, 1, (views, 2))
    pref = rng.uniform(-1, 1, (views, 2))
    max_speeds = rng.uniform(0.5, 1.5, views)
    args = (positions, velocities, visible, radii, kinds, own, pref, max_speeds)
    out = orca_commands(
        robots, *args, dynamic_share, PARAMS, 0.05, OBSTACLES, hard_noncooperative=hard
    )
    for a, robot in enumerate(robots):
        view = (positions[a], velocities[a], visible[a], radii[a], kinds[a], own[a], pref[a])
        speed = float(max_speeds[a])
        expected = _one_view(int(robot), *view, speed, dynamic_share, hard)
        assert np.array_equal(out[a], expected)
        single = orca_command(
            int(robot), *view, speed, dynamic_share, PARAMS, 0.05, OBSTACLES, hard
        )
        assert np.array_equal(single, expected)
