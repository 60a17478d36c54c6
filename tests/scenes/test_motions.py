"""The motion registry: each motion's preview, and a motion added from outside the package."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import orca_env
from orca_env.scenes import load_scene
from orca_env.scenes.motions import MOTIONS, Motion, Position, motion_for, register_motion
from orca_env.scenes.spec import DynamicObstacleSpec
from orca_env.scenes.toml_table import Table

BUILT_IN = ["bounce", "back_and_forth", "waypoints", "random_waypoints", "pursue"]


def spec(motion: str, **fields: Any) -> DynamicObstacleSpec:
    """A spec with array fields converted; radius 0.1 m and 1 m/s unless given."""
    values: dict[str, Any] = {"radius": 0.1, "max_speed": 1.0, **fields}
    for key in ("start", "velocity", "points", "area"):
        if values.get(key) is not None:
            values[key] = np.asarray(values[key], dtype=np.float64)
    return DynamicObstacleSpec(motion=motion, **values)


EXAMPLES = {
    "bounce": spec("bounce", start=[0.0, 0.0], velocity=[0.6, -0.8], area=[-0.4, -1.0, 0.5, 1.0]),
    "back_and_forth": spec("back_and_forth", start=[0.0, 0.0], points=[[0.0, 0.0], [0.3, 0.7]]),
    "waypoints": spec("waypoints", start=[1.0, 1.0], points=[[0.0, 0.0], [0.3, 0.0], [0, 0.5]]),
    "random_waypoints": spec("random_waypoints", start=[0.0, 0.0], area=[-0.5, -0.5, 0.5, 0.5]),
    "pursue": spec("pursue", start=[0.0, 0.0], max_speed=0.7),
}


def test_the_built_in_motions_are_registered_in_order() -> None:
    """The registry lists the built-in motions first, in the order messages name them."""
    assert list(MOTIONS)[: len(BUILT_IN)] == BUILT_IN
    assert sorted(EXAMPLES) == sorted(BUILT_IN)


@pytest.mark.parametrize("name", BUILT_IN)
@pytest.mark.parametrize("seed", range(6))
def test_preview_is_the_next_step(name: str, seed: int) -> None:
    """next_velocity is bit-identical to the velocity the next step gives, at every step, and
    draws nothing: the generator's state is the same as without the previews."""
    rng = np.random.default_rng(seed)
    dt = float(rng.uniform(0.02, 0.3))
    motion, twin = motion_for(EXAMPLES[name]), motion_for(EXAMPLES[name])
    draws, twin_draws = np.random.default_rng(seed + 100), np.random.default_rng(seed + 100)
    motion.reset(draws)
    twin.reset(twin_draws)
    position: Position = tuple(EXAMPLES[name].start.tolist())  # type: ignore[assignment]
    for _ in range(300):
        robots = rng.uniform(-1.0, 1.0, (int(rng.integers(0, 4)), 2))
        preview = motion.next_velocity(position, dt, robots)
        new = motion.step(position, dt, robots, draws)
        assert new == twin.step(position, dt, robots, twin_draws)  # the preview changed nothing
        assert preview == ((new[0] - position[0]) / dt, (new[1] - position[1]) / dt)
        position = new
    assert draws.random() == twin_draws.random()


# -- a motion from outside the package ----------------------------------------------------------


class Drift(Motion):
    """Straight on at max_speed, heading ``heading_deg`` from +x: a test's own motion."""

    name = "test_drift"
    fields = ("heading_deg",)

    @classmethod
    def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
        return {"start": t.point("start"), "params": {"heading_deg": t.number("heading_deg")}}

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        heading = math.radians(self.spec.params["heading_deg"])
        reach = self.spec.max_speed * dt
        return position[0] + reach * math.cos(heading), position[1] + reach * math.sin(heading)


@pytest.fixture
def drift() -> Iterator[type[Motion]]:
    """``Drift`` registered for one test."""
    register_motion(Drift)
    try:
        yield Drift
    finally:
        del MOTIONS[Drift.name]


SCENE = """
id = "drifting"
version = 0
description = "Two robots and a drifting disc."
time_step = 0.1  # s
max_cycles = 20  # steps
[robots]
radius = 0.2  # m
max_speed = 1.0  # m/s
layout = "list"
positions = [[0.0, 0.0], [1.0, 0.0]]  # m
[task]
kind = "goto"
goals = [[0.0, 2.0], [1.0, 2.0]]  # m
goal_tolerance = 0.1  # m
[orca]
neighbor_dist = 5.0  # m
max_neighbors = 5
time_horizon = 2.0  # s
time_horizon_obst = 1.0  # s
[[dynamic_obstacles]]
motion = "{motion}"
radius = 0.2  # m
max_speed = 0.5  # m/s
start = [5.0, 5.0]  # m
{fields}
"""


def write(tmp_path: Path, motion: str = "test_drift", fields: str = "heading_deg = 90.0") -> Path:
    path = tmp_path / "drifting.toml"
    path.write_text(SCENE.format(motion=motion, fields=fields))
    return path


def test_a_registered_motion_works_in_a_scene_file(drift: type[Motion], tmp_path: Path) -> None:
    """Registered, the motion is read from a scene file, options apply, and the env moves it."""
    path = write(tmp_path)
    (ob,) = load_scene(path).dynamic_obstacles
    assert ob.motion == "test_drift" and ob.params == {"heading_deg": 90.0}
    env = orca_env.parallel_env(str(path), obstacle_speed=1.5)
    env.reset(seed=0)
    while env.agents:
        env.step({a: np.zeros(2) for a in env.agents})
    path_xy = env.dynamic_trajectory[:, 0]
    np.testing.assert_allclose(path_xy[:, 0], 5.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(path_xy[:, 1]), 1.5 * 0.1, rtol=1e-12)


def test_a_registered_motion_validates_its_fields(drift: type[Motion], tmp_path: Path) -> None:
    """Its fields are checked like every field, and are unknown to the other motions."""
    with pytest.raises(ValueError, match=r"dynamic_obstacles\[0\].heading_deg must be a number"):
        load_scene(write(tmp_path, fields='heading_deg = "north"'))
    with pytest.raises(ValueError, match=r"heading_deg is not used by motion 'pursue'"):
        load_scene(write(tmp_path, motion="pursue"))
    with pytest.raises(ValueError, match=r"must be one of bounce, .*, test_drift"):
        load_scene(write(tmp_path, motion="teleport"))


def test_unregistered_motions_are_unknown(tmp_path: Path) -> None:
    """Without registration the scene file's motion is rejected, and so is its field."""
    with pytest.raises(ValueError, match=r"unknown field 'dynamic_obstacles\[0\].heading_deg'"):
        load_scene(write(tmp_path))
    with pytest.raises(ValueError, match="unknown motion 'test_drift'"):
        motion_for(spec("test_drift", start=[0.0, 0.0]))


def test_register_motion_rejects_clashes() -> None:
    """A second class under a taken name, or a name a scene file cannot spell, is refused."""

    class Other(Motion):
        name = "bounce"

    with pytest.raises(ValueError, match="motion 'bounce' is already registered"):
        register_motion(Other)
    Other.name = "Not A Name"
    with pytest.raises(ValueError, match="motion name must match"):
        register_motion(Other)
    assert register_motion(MOTIONS["bounce"]) is MOTIONS["bounce"]  # the same class: a no-op
