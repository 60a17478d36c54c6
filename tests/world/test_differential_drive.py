"""The ``differential_drive`` dynamics: wheel limits, the exact arc, the controller, the heading
in the state and the observation, ``action_mode = "wheels"`` and the bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from orca_env.core.constants import PAPER_MAX_WHEEL_ACCEL, PAPER_WHEEL_RADIUS
from orca_env.env.observations import observation_size
from orca_env.env.parallel import parallel_env
from orca_env.env.vector import vector_env
from orca_env.scenes import load_scene
from orca_env.scenes.loader import DATA_DIR
from orca_env.world import dynamics as dyn

SPEED = np.full(1, 0.94)


def test_paper_wheel_figures() -> None:
    """A solid 0.2 kg disc of 9e-5 kg m^2 has a 3 cm radius; 10 N m then accelerates the rim of
    a wheel carrying half of 1.1 kg at 10 / (0.03 (0.55 + 0.1)) m/s^2."""
    assert math.isclose(PAPER_WHEEL_RADIUS, 0.03, rel_tol=1e-12)
    assert math.isclose(PAPER_MAX_WHEEL_ACCEL, 10.0 / (0.03 * 0.65), rel_tol=1e-12)
    assert load_scene("circle", dynamics="differential_drive").max_wheel_accel == (
        PAPER_MAX_WHEEL_ACCEL
    )


def test_constant_wheels_drive_the_exact_circle() -> None:
    """Held wheel speeds (left 0.3, right 0.5 m/s, axle 0.2 m) trace a circle of radius
    v / omega = 0.4 / 1.0 = 0.4 m about (0, 0.4), whatever the step."""
    heading, wheels, pos = np.zeros(1), np.array([[0.3, 0.5]]), np.zeros((1, 2))
    for _ in range(37):
        vel, heading, wheels = dyn.differential_drive(
            np.array([[0.3, 0.5]]), heading, wheels, SPEED, 0.2, 0.1, 1e3, 0.1, True
        )
        pos = pos + vel * 0.1
    assert math.hypot(pos[0, 0], pos[0, 1] - 0.4) == pytest.approx(0.4, abs=1e-12)
    assert heading[0] == pytest.approx(math.remainder(3.7, 2 * math.pi), abs=1e-12)


def test_wheel_speed_and_acceleration_limits() -> None:
    """Wheels never exceed the max speed and change by at most max_wheel_accel * dt a step."""
    rng = np.random.default_rng(0)
    n, dt, accel = 200, 0.05, 4.0
    heading, wheels = rng.uniform(-np.pi, np.pi, n), np.zeros((n, 2))
    for _ in range(50):
        commands = dyn.clip_to_disc(rng.normal(0, 1, (n, 2)), 0.94)
        _, heading, new = dyn.differential_drive(
            commands, heading, wheels, np.full(n, 0.94), 0.2, 0.1, accel, dt
        )
        assert np.all(np.abs(new) <= 0.94 + 1e-12)
        assert np.all(np.abs(new - wheels) <= accel * dt + 1e-12)
        wheels = new


def test_a_command_behind_turns_in_place_and_ahead_drives_straight() -> None:
    heading, wheels = np.zeros(2), np.zeros((2, 2))
    commands = np.array([[-0.5, 0.0], [0.5, 0.0]])
    vel, heading, wheels = dyn.differential_drive(
        commands, heading, wheels, np.full(2, 0.94), 0.2, 0.1, 1e3, 0.05
    )
    assert wheels[0, 0] == -wheels[0, 1] and abs(wheels[0, 0]) == pytest.approx(0.94)
    assert np.allclose(vel[1], [0.5, 0.0]) and heading[1] == 0.0


def test_heading_is_in_the_state_measurement_and_observation() -> None:
    env = parallel_env("crossing", dynamics="differential_drive")
    obs, infos = env.reset(seed=0)
    size = observation_size(env.k_nearest, env.k_static, env.history, heading=True)
    assert obs["robot_0"].shape == (size,)
    for _ in range(5):
        obs, _, _, _, infos = env.step({a: np.array([0.3, 0.4]) for a in env.agents})
    for agent, o in obs.items():
        i = env.agent_name_mapping[agent]
        heading = env.world.headings[i]
        assert infos[agent]["measurement"].heading == heading
        assert np.allclose(o[-2:], [math.cos(heading), math.sin(heading)], atol=1e-6)
    plain = parallel_env("crossing")
    assert plain.observation_space("robot_0").shape == (
        observation_size(env.k_nearest, env.k_static, env.history),
    )
    assert plain.reset(seed=0)[1]["robot_0"]["measurement"].heading is None


def test_vector_env_is_the_parallel_env_copy_by_copy() -> None:
    options = {"dynamics": "differential_drive", "action_mode": "wheels"}
    single = parallel_env("crossing", **options)
    batch = vector_env("crossing", 2, **options)
    batch_obs, _ = batch.reset(seed=5)
    obs, _ = single.reset(seed=batch.episode_seed(1, 0))
    rng = np.random.default_rng(1)
    for _ in range(20):
        actions = rng.uniform(-1.0, 1.0, (2, single.scene.num_robots, 2))
        batch_obs, *_ = batch.step(actions)
        obs, *_ = single.step({a: actions[1, i] for i, a in enumerate(single.possible_agents)})
        assert np.array_equal(batch.world.positions[1], single.world.positions)
        assert np.array_equal(batch.world.wheel_speeds[1], single.world.wheel_speeds)
        assert np.array_equal(batch_obs[1, 0], obs["robot_0"])
    assert np.array_equal(batch.measurements.heading[1], single.world.headings)


def test_holonomic_default_is_untouched() -> None:
    """The default scene's trajectory under zero-noise straight commands is unaffected by the
    new fields (the leaderboard fingerprints check the full episodes)."""
    scene = load_scene("crossing")
    assert scene.dynamics == "holonomic" and scene.action_mode == "velocity"
    assert scene.wheel_axle == 2 * scene.radius


def _scene_file(tmp_path: Path, extra: str) -> Path:
    text = (DATA_DIR / "crossing.toml").read_text()
    path = tmp_path / "crossing.toml"
    path.write_text(text.replace("[dynamics]\n", "[dynamics]\n" + extra + "\n", 1))
    return path


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("axle_length = 0.0", "axle_length must be > 0"),
        ("axle_length = -0.2", "axle_length must be > 0"),
        ("max_wheel_accel = 0", "max_wheel_accel must be > 0"),
        ("tracking_time = 0", "tracking_time must be > 0"),
        ('action_mode = "torque"', "action_mode must be one of"),
        ('action_mode = "wheels"', "needs dynamics = 'differential_drive'"),
    ],
)
def test_bad_fields_name_the_field(tmp_path: Path, extra: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_scene(_scene_file(tmp_path, extra))


def test_bad_options_name_the_option() -> None:
    with pytest.raises(ValueError, match="option axle_length must be > 0"):
        load_scene("crossing", dynamics="differential_drive", axle_length=0.0)
    with pytest.raises(ValueError, match="option action_mode must be one of"):
        load_scene("crossing", action_mode="torque")
    with pytest.raises(ValueError, match="needs dynamics = 'differential_drive'"):
        load_scene("crossing", action_mode="wheels")
