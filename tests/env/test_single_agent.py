"""The single-agent Gymnasium view: Gymnasium's checker, episode ends, argument errors."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from orca_env import SingleAgentOrcaEnv
from orca_env.env.single_agent import orca_on_true_state

CHECK_CASES = [
    pytest.param("scene1", 0, {}, id="scene1-0"),
    pytest.param("scene3", 5, {}, id="scene3-5"),
    pytest.param("scene2", 7, {"dynamics": "unicycle"}, id="scene2-7-unicycle"),
    pytest.param("random", 3, {"num_robots": 6}, id="random-3"),
    pytest.param("crossing", 11, {"noise_std": 0.0, "k_nearest": 2}, id="crossing-11"),
]


class _CopyInfo(gymnasium.Wrapper):
    """Hands out deep copies of every info, so no returned object is shared or changed later."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        return obs, copy.deepcopy(info)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, copy.deepcopy(info)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize(("scene", "learner", "options"), CHECK_CASES)
def test_check_env(scene: str, learner: int, options: dict[str, Any]) -> None:
    """Gymnasium's own environment checker on the raw env."""
    check_env(SingleAgentOrcaEnv(scene, learner=learner, **options), skip_render_check=True)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize(("scene", "learner", "options"), CHECK_CASES)
def test_check_env_with_copied_infos(scene: str, learner: int, options: dict[str, Any]) -> None:
    """Everything else check_env checks passes once infos are deep-copied on the way out."""
    env = SingleAgentOrcaEnv(scene, learner=learner, **options)
    check_env(_CopyInfo(env), skip_render_check=True)


def test_spaces_are_the_learners() -> None:
    """The view's spaces are the parallel env's spaces of the learning robot."""
    env = SingleAgentOrcaEnv("scene3", learner=4)
    assert env.learner == "robot_4"
    assert env.observation_space is env.parallel.observation_space("robot_4")
    assert env.action_space is env.parallel.action_space("robot_4")
    obs, info = env.reset(seed=3)
    par_obs, _ = env.parallel.reset(seed=3)
    np.testing.assert_array_equal(obs, par_obs["robot_4"])
    assert info["measurement"].robot == 4


@pytest.mark.parametrize("learner", [0, 7])
def test_episode_ends_when_learner_finishes(learner: int) -> None:
    """Driven by ORCA like the others, the learner terminates on completing its task."""
    env = SingleAgentOrcaEnv("scene1", learner=learner, noise_std=0.0)
    env.reset(seed=0)
    steps = 0
    while steps < env.parallel.max_cycles:
        action = orca_on_true_state(env.parallel)[learner]
        _, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert np.isfinite(reward)
        if terminated:
            break
        assert not truncated
        assert "episode_metrics" not in info
    assert terminated, "the learner never finished"
    assert not truncated
    assert steps < env.parallel.max_cycles
    assert bool(env.parallel.world.task_state.done[learner])
    episode = info["episode_metrics"]
    assert episode["completion_time"][learner] == pytest.approx(
        steps * env.parallel.scene.time_step
    )
    assert episode["collisions"] == {"robot": 0, "static": 0, "dynamic": 0}


def test_episode_truncates_at_max_cycles() -> None:
    """A learner that never moves is truncated (not terminated) after max_cycles steps."""
    env = SingleAgentOrcaEnv("scene2", learner=3, max_cycles=12)
    env.reset(seed=0)
    for step in range(1, 13):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        assert not terminated
        assert truncated == (step == 12)
    assert info["episode_metrics"]["stuck"] >= 1
    assert info["episode_metrics"]["completion_time"][3] is None
    obs, _ = env.reset(seed=1)  # a new episode starts cleanly
    assert env.observation_space.contains(obs)


def test_other_robots_move_by_orca() -> None:
    """The other robots are driven by the environment while the learner stands still."""
    env = SingleAgentOrcaEnv("scene1", learner=0, noise_std=0.0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(2))
    traj = env.parallel.trajectory
    np.testing.assert_array_equal(traj[-1, 0], traj[0, 0])
    assert (np.linalg.norm(traj[-1, 1:] - traj[0, 1:], axis=1) > 0.1).all()


@pytest.mark.parametrize("learner", [-1, 12, 100, 1.5, "0", None])
def test_invalid_learner(learner: Any) -> None:
    """A learner that is not a robot index of the scene is a ValueError."""
    with pytest.raises(ValueError, match="learner"):
        SingleAgentOrcaEnv("scene1", learner=learner)


def test_learner_index_bounded_by_num_robots_option() -> None:
    """The valid learner indices follow the num_robots option."""
    SingleAgentOrcaEnv("scene1", learner=3, num_robots=4)
    with pytest.raises(ValueError, match="learner"):
        SingleAgentOrcaEnv("scene1", learner=4, num_robots=4)


def test_unknown_option() -> None:
    """Unknown keyword options are a TypeError listing the valid ones."""
    with pytest.raises(TypeError, match=r"valid options.*noise_std"):
        SingleAgentOrcaEnv("scene1", noise=0.1)
