"""The residual's batched VecEnv against RobotSlotVecEnv over ResidualParallelEnv: slot for
slot the same observations, rewards, episode ends, terminal observations and metrics."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium import spaces as gym_spaces

from orca_env.env.metrics import EPISODE_METRICS_KEY
from training.residual_env import ResidualConfig, ResidualParallelEnv
from training.residual_vec_env import ResidualVecEnv
from training.vec_env import RobotSlotVecEnv


def _seeds(c: int) -> int:
    return 500 + 7 * c


LIDAR = {"observation": "lidar", "lidar_beams": 32}


@pytest.mark.parametrize(
    ("scene", "base", "mode", "cycles", "steps", "options"),
    [
        ("scene3", "orca_kf", "output", 25, 60, {}),
        ("scene3", "orca_cvkf:margin=0.02", "preferred", 20, 45, {}),
        ("random", "orca", "output", 160, 170, {}),
        ("scene1", "orca_cvkf", "direct", 30, 40, {}),
        ("scene3", "orca_kf", "output", 25, 60, LIDAR),
        ("scene2", "orca_cvkf", "direct", 20, 45, {**LIDAR, "dynamics": "unicycle"}),
    ],
)
def test_slots_match_the_per_environment_form(
    scene: str, base: str, mode: str, cycles: int, steps: int, options: dict[str, Any]
) -> None:
    config = ResidualConfig(base=base, mode=mode)
    copies = 3
    batched = ResidualVecEnv(
        scene, copies, config, episode_seeds=_seeds, max_cycles=cycles, **options
    )
    single = RobotSlotVecEnv(
        [lambda: ResidualParallelEnv(scene, config, max_cycles=cycles, **options)] * copies,
        episode_seeds=_seeds,
    )
    assert batched.observation_space == single.observation_space
    np.testing.assert_array_equal(batched.reset(), single.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1.5, 1.5, (batched.num_envs, 2)).astype(np.float32)
        batched.step_async(actions)
        single.step_async(actions)
        obs, rewards, dones, infos = batched.step_wait()
        ref_obs, ref_rewards, ref_dones, ref_infos = single.step_wait()
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(rewards, ref_rewards)
        np.testing.assert_array_equal(dones, ref_dones)
        for info, ref in zip(infos, ref_infos, strict=True):
            _check_info(info, ref)
        ended += sum(EPISODE_METRICS_KEY in i for i in infos)
    assert ended >= copies * batched.robots  # every copy ended an episode at least once
    assert batched.episodes_started == single.episodes_started


def _check_info(info: dict[str, Any], ref: dict[str, Any]) -> None:
    for key in ("inactive", "TimeLimit.truncated", "episode", "env_reward"):
        if key == "episode" and key in ref:
            assert info[key]["r"] == ref[key]["r"] and info[key]["l"] == ref[key]["l"]
        else:
            assert info.get(key) == ref.get(key), key
    if "terminal_observation" in ref:
        np.testing.assert_array_equal(info["terminal_observation"], ref["terminal_observation"])
    assert (EPISODE_METRICS_KEY in info) == (EPISODE_METRICS_KEY in ref)
    if EPISODE_METRICS_KEY in ref:
        np.testing.assert_equal(info[EPISODE_METRICS_KEY], ref[EPISODE_METRICS_KEY])


def test_bad_residual_actions_name_the_robot() -> None:
    env = ResidualVecEnv("scene3", 2, max_cycles=5)
    env.reset()
    actions = np.zeros((env.num_envs, 2), dtype=np.float32)
    actions[14, 1] = np.nan
    env.step_async(actions)
    with pytest.raises(ValueError, match="residual action of robot_2 of copy 1"):
        env.step_wait()
    with pytest.raises(ValueError, match=r"actions must have shape \(24, 2\)"):
        env.step_async(np.zeros((3, 2)))


def test_sb3_learns_on_it_and_checks_its_spaces() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    venv = VecCheckNan(VecMonitor(ResidualVecEnv("scene3", 2, max_cycles=30)), raise_exception=True)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=256, n_epochs=1, device="cpu", seed=0)
    model.learn(2 * 12 * 32 * 2)
    assert model.num_timesteps >= 2 * 12 * 32 * 2


def test_sb3_learns_on_the_lidar_observation() -> None:
    """A quick PPO run on the lidar observation (64 beams); its spaces pass SB3's checks and
    every observation lies in the learner's Box (the ranges bounded by the lidar's range)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    env = ResidualVecEnv("scene2", 2, max_cycles=30, observation="lidar", lidar_beams=64)
    space = env.observation_space
    assert isinstance(space, gym_spaces.Box) and space.shape == (6 + 6 + 2 + 64 + 2,)
    assert space.high[14:78].max() == np.float32(5.0) and space.low[14:78].min() == 0.0
    venv = VecCheckNan(VecMonitor(env), raise_exception=True)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=256, n_epochs=1, device="cpu", seed=0)
    model.learn(2 * 8 * 32 * 2)
    assert model.num_timesteps >= 2 * 8 * 32 * 2
    obs = env.reset()
    for _ in range(20):
        assert all(space.contains(o) for o in obs)
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, _, _ = venv.step(actions)


def test_training_scripts_take_the_observation_flags() -> None:
    from orca_env.cli import observation_options
    from training import residual, rllib_train

    for parser in (residual.build_parser(), rllib_train.build_parser()):
        args = parser.parse_args(["--observation", "lidar", "--lidar-beams", "32"])
        assert observation_options(args) == {"observation": "lidar", "lidar_beams": 32}
        assert observation_options(parser.parse_args([])) == {}
