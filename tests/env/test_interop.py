"""What other RL stacks need of the env: infos without reserved keys (and, with ``info_format``,
of plain arrays or without the measurement), pickling at any time, render modes declared on the
classes, the step budget in the Gymnasium registration. The stacks themselves: test_stacks.py."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers import RecordEpisodeStatistics

import orca_env
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.observations import Measurement
from orca_env.env.parallel import INFO_FORMATS, OPTIONS, CheckedParallelToAEC, OrcaParallelEnv
from orca_env.env.single_agent import SingleAgentOrcaEnv
from orca_env.scenes import load_scene


def zero_actions(env: OrcaParallelEnv) -> dict[str, np.ndarray]:
    return {a: np.zeros(2, dtype=np.float32) for a in env.agents}


def test_episode_metrics_are_under_their_own_key() -> None:
    env = orca_env.parallel_env("scene1", num_robots=2, max_cycles=3)
    env.reset(seed=0)
    infos: dict = {}
    while env.agents:
        _, _, _, _, infos = env.step(zero_actions(env))
    assert EPISODE_METRICS_KEY == "episode_metrics"
    for info in infos.values():
        assert "episode" not in info  # Gymnasium's and SB3's episode statistics own that key
        assert info[EPISODE_METRICS_KEY] == env.episode_metrics()


def test_gymnasium_episode_statistics_wrap_the_single_agent_view() -> None:
    env = RecordEpisodeStatistics(SingleAgentOrcaEnv("scene1", num_robots=2, max_cycles=4))
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        done = terminated or truncated
    assert info["episode"]["l"] == 4  # the wrapper's record
    assert info[EPISODE_METRICS_KEY]["time"] == pytest.approx(
        4 * env.unwrapped.parallel.scene.time_step
    )


def test_sb3_monitor_keeps_the_env_metrics() -> None:
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    env = monitor.Monitor(SingleAgentOrcaEnv("scene1", num_robots=2, max_cycles=3))
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        done = terminated or truncated
    assert set(info["episode"]) >= {"r", "l", "t"}
    assert "collisions" in info[EPISODE_METRICS_KEY]


def test_pickles_after_render_and_renders_again() -> None:
    env = orca_env.parallel_env("scene3", render_mode="rgb_array")
    env.reset(seed=2)
    for _ in range(3):
        env.step(zero_actions(env))
    frame = env.render()
    clone = pickle.loads(pickle.dumps(env))
    twin = copy.deepcopy(env)
    for other in (clone, twin):
        assert np.array_equal(other.render(), frame)
        np.testing.assert_array_equal(other.world.positions, env.world.positions)
    env.step(zero_actions(env))
    clone.step(zero_actions(clone))
    np.testing.assert_array_equal(clone.world.positions, env.world.positions)
    assert env.render() is not None  # the original keeps its renderer


@pytest.mark.parametrize("cls", [OrcaParallelEnv, SingleAgentOrcaEnv, CheckedParallelToAEC])
def test_render_modes_are_declared_on_the_class(cls: type) -> None:
    assert set(cls.metadata["render_modes"]) == {"human", "rgb_array"}


def test_gymnasium_registration_has_the_step_budget_and_render_modes() -> None:
    for name in orca_env.list_scenes():
        env_id = f"orca_env/{name}-v{load_scene(name).version}"
        assert gymnasium.spec(env_id).max_episode_steps == load_scene(name).max_cycles
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "render_mode not in metadata" warning
        env = gymnasium.make("orca_env/scene1-v2", render_mode="rgb_array", num_robots=2)
    env.reset(seed=0)
    assert env.render().ndim == 3
    env.close()


def _run_infos(info_format: str) -> tuple[list[dict], np.ndarray]:
    """Every step's infos of robot_0 (reset included) under ``info_format``, and the trajectory."""
    env = orca_env.parallel_env("random", num_robots=3, max_cycles=6, info_format=info_format)
    _, infos = env.reset(seed=4)
    seen = [infos["robot_0"]]
    while env.agents:
        _, _, _, _, infos = env.step(zero_actions(env))
        seen.append(infos["robot_0"])
    return seen, env.trajectory


def test_array_infos_are_the_measurement_fields_with_fixed_keys_and_shapes() -> None:
    objects, trajectory = _run_infos("measurement")
    arrays, same_trajectory = _run_infos("arrays")
    np.testing.assert_array_equal(same_trajectory, trajectory)  # infos change nothing else
    assert set(objects[-1]) == {"measurement", EPISODE_METRICS_KEY}
    first = arrays[0]
    # Every field but ``entities``, which only bounded measurements (sensing_neighbors) have,
    # and ``heading``, which only robots with a heading (differential_drive) have.
    assert list(first) == [f for f in Measurement._fields if f not in ("entities", "heading")]
    expected_shapes = {"positions": (3, 2), "visible": (3,), "kinds": (3,), "radii": (3,)}
    expected_shapes |= {"command": (2,), "pref_velocity": (2,), "target": (2,)}
    for info, objects_info in zip(arrays, objects, strict=True):
        assert list(info) == list(first)  # the last step too: no episode metrics
        for name, value in info.items():
            assert isinstance(value, np.ndarray)
            assert value.shape == expected_shapes.get(name, ())
            assert value.dtype == first[name].dtype
            np.testing.assert_array_equal(value, getattr(objects_info["measurement"], name))
    assert first["visible"].dtype == bool and first["kinds"].dtype == np.int64
    assert first["time"].dtype == np.float64 and first["robot"].dtype == np.int64


def test_infos_without_measurement_keep_only_the_episode_metrics() -> None:
    infos, _ = _run_infos("none")
    assert all(info == {} for info in infos[:-1])
    assert list(infos[-1]) == [EPISODE_METRICS_KEY]


def test_single_agent_view_follows_the_info_format() -> None:
    env = SingleAgentOrcaEnv("scene1", num_robots=2, max_cycles=2, info_format="arrays")
    _, info = env.reset(seed=0)
    keys = list(info)
    for _ in range(2):
        _, _, _, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert truncated and list(info) == keys


@pytest.mark.parametrize("value", ["array", "Arrays", None, 1, ["none"]])
def test_info_format_is_checked(value: object) -> None:
    assert "info_format" in OPTIONS and INFO_FORMATS == ("measurement", "arrays", "none")
    with pytest.raises(ValueError, match="info_format must be one of"):
        orca_env.parallel_env("scene1", info_format=value)
