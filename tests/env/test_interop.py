"""What other RL stacks need of the env: infos without reserved keys, pickling at any time,
render modes declared on the classes, the step budget in the Gymnasium registration."""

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
from orca_env.env.parallel import CheckedParallelToAEC, OrcaParallelEnv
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
        env = gymnasium.make("orca_env/scene1-v1", render_mode="rgb_array", num_robots=2)
    env.reset(seed=0)
    assert env.render().ndim == 3
    env.close()
