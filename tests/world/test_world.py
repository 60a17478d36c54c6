"""The world's solver inputs for ORCA on the true state."""

from __future__ import annotations

import numpy as np
import pytest

from orca_env.core.constants import COOPERATIVE_SHARE
from orca_env.scenes import load_scene
from orca_env.world import World


def _world_mid_episode() -> World:
    world = World(load_scene("scene3"))
    rng = np.random.default_rng(0)
    world.reset(rng)
    for _ in range(5):
        world.step(rng.normal(0.0, 0.5, (world.num_robots, 2)), rng)
    world.task_state.done[[1, 4]] = True  # two parked robots
    return world


@pytest.mark.parametrize("share", [COOPERATIVE_SHARE, 1.0])
def test_orca_inputs_are_robots_then_obstacles(share: float) -> None:
    """Positions, velocities and preferences: the robots', then the obstacles' (whose velocity
    is also their preference); parked robots and obstacles at ``dynamic_share``."""
    world = _world_mid_episode()
    n, m = world.num_robots, len(world.dynamic)
    pref = np.random.default_rng(1).normal(size=(n, 2))
    upcoming = np.full((m, 2), 0.25)
    for dyn_vel in (None, upcoming):
        inputs = world.orca_inputs(pref, dynamic_share=share, dynamic_velocities=dyn_vel)
        obstacle_vel = world.dynamic.velocities if dyn_vel is None else dyn_vel
        np.testing.assert_array_equal(
            inputs.positions, np.concatenate([world.positions, world.dynamic.positions])
        )
        np.testing.assert_array_equal(
            inputs.velocities, np.concatenate([world.velocities, obstacle_vel])
        )
        np.testing.assert_array_equal(inputs.pref_velocities, np.concatenate([pref, obstacle_vel]))
        want_share = np.full(n + m, share)
        want_share[:n] = COOPERATIVE_SHARE
        want_share[[1, 4]] = share
        np.testing.assert_array_equal(inputs.share, want_share)


def test_orca_inputs_refuse_wrong_shapes() -> None:
    world = _world_mid_episode()
    n, m = world.num_robots, len(world.dynamic)
    with pytest.raises(ValueError, match="pref_velocities"):
        world.orca_inputs(np.zeros((n + 1, 2)))
    with pytest.raises(ValueError, match="dynamic_velocities"):
        world.orca_inputs(np.zeros((n, 2)), dynamic_velocities=np.zeros((m, 3)))
