"""The one-slot-per-robot VecEnv: shapes, resets, episode ends, seeding, SB3's own tools
(``VecMonitor`` and PPO's logging included); SuperSuit's route past truncations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

from orca_env.env.parallel import parallel_env
from training.residual_env import ResidualParallelEnv
from training.vec_env import EpisodeEndForSuperSuit, RobotSlotVecEnv


def _venv(envs: int = 2, max_cycles: int = 40, seeds=None, residual: bool = True):
    def make():
        if residual:
            return ResidualParallelEnv("scene3", max_cycles=max_cycles)
        return parallel_env("scene3", max_cycles=max_cycles)

    return RobotSlotVecEnv([make] * envs, episode_seeds=seeds)


def test_shapes_and_spaces() -> None:
    venv = _venv(envs=3)
    assert venv.num_envs == 3 * 12 and venv.robots == 12
    single = ResidualParallelEnv("scene3")
    check_for_correct_spaces(
        venv, single.observation_space("robot_0"), single.action_space("robot_0")
    )
    obs = venv.reset()
    assert obs.shape == (36, single.observation_space("robot_0").shape[0])
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    obs, rewards, dones, infos = venv.step(np.zeros((36, 2), dtype=np.float32))
    assert obs.shape == (36, obs.shape[1]) and rewards.shape == (36,) and dones.shape == (36,)
    assert rewards.dtype == np.float32 and dones.dtype == bool and len(infos) == 36
    with pytest.raises(ValueError, match=r"actions must have shape \(36, 2\)"):
        venv.step(np.zeros((35, 2)))


def test_slots_follow_the_robots_of_each_environment() -> None:
    venv = _venv(envs=2, seeds=lambda c: 100 + c)
    obs = venv.reset()
    for k, seed in enumerate((100, 101)):
        env = ResidualParallelEnv("scene3", max_cycles=40)
        expected, _ = env.reset(seed=seed)
        for j, agent in enumerate(env.possible_agents):
            np.testing.assert_array_equal(obs[k * 12 + j], expected[agent])


def test_truncation_ends_every_slot_with_terminal_observation_and_resets() -> None:
    venv = _venv(envs=2, max_cycles=5, seeds=lambda c: c)
    venv.reset()
    for step in range(5):
        obs, _, dones, infos = venv.step(np.zeros((24, 2), dtype=np.float32))
        if step < 4:
            assert not dones.any()
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == obs.shape[1:]
        assert info["episode"]["l"] == 5
        assert "collided" in info["episode_metrics"]
    # The new episodes started with the next seeds of the stream (2 and 3).
    assert venv.episodes_started == 4
    expected, _ = ResidualParallelEnv("scene3", max_cycles=5).reset(seed=3)
    np.testing.assert_array_equal(obs[12], expected["robot_0"])


def test_robots_that_finish_early_end_once_then_idle_until_their_environment_resets() -> None:
    # scene1 under zero corrections: robots complete the task at different steps.
    venv = RobotSlotVecEnv(
        [lambda: ResidualParallelEnv("scene1", max_cycles=1000)], episode_seeds=lambda c: c
    )
    venv.reset()
    real_ends = np.zeros(12, dtype=int)
    inactive_steps = np.zeros(12, dtype=int)
    while venv.episodes_started < 2:
        obs, rewards, dones, infos = venv.step(np.zeros((12, 2), dtype=np.float32))
        for j, info in enumerate(infos):
            if info.get("inactive"):
                assert dones[j] and rewards[j] == 0.0
                assert not info["terminal_observation"].any()
                if venv.episodes_started < 2:
                    assert not obs[j].any()
                inactive_steps[j] += 1
            elif dones[j]:
                real_ends[j] += 1
                assert info["TimeLimit.truncated"] is False  # completed, not cut off
                assert info["terminal_observation"].any()
                assert "r" in info["episode"] and info["episode"]["l"] > 0
    assert (real_ends == 1).all()
    assert inactive_steps.sum() > 0  # someone finished before the last robot


def test_inactive_slots_ignore_their_actions() -> None:
    venv_a = RobotSlotVecEnv([lambda: ResidualParallelEnv("scene1")], episode_seeds=lambda c: 7)
    venv_b = RobotSlotVecEnv([lambda: ResidualParallelEnv("scene1")], episode_seeds=lambda c: 7)
    venv_a.reset(), venv_b.reset()
    rng = np.random.default_rng(1)
    for _ in range(400):
        actions = np.zeros((12, 2), dtype=np.float32)
        noisy = actions.copy()
        noisy[~venv_b._active] = rng.uniform(-1, 1, (int((~venv_b._active).sum()), 2))
        obs_a, r_a, d_a, _ = venv_a.step(actions)
        obs_b, r_b, d_b, _ = venv_b.step(noisy)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(r_a, r_b)
        np.testing.assert_array_equal(d_a, d_b)


def test_seed_gives_identical_runs_and_different_seeds_differ() -> None:
    def run(seed: int) -> np.ndarray:
        venv = _venv(envs=2, max_cycles=30)
        venv.seed(seed)
        out = [venv.reset()]
        rng = np.random.default_rng(0)
        for _ in range(60):
            out.append(venv.step(rng.uniform(-1, 1, (24, 2)).astype(np.float32))[0])
        return np.stack(out)

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_episode_seeds_take_precedence_and_count_every_episode() -> None:
    seen = []
    venv = _venv(envs=2, max_cycles=3, seeds=lambda c: seen.append(c) or 50 + c)
    venv.seed(123)
    venv.reset()
    for _ in range(6):
        venv.step(np.zeros((24, 2), dtype=np.float32))
    assert seen == [0, 1, 2, 3, 4, 5] and venv.episodes_started == 6


def test_plain_environment_and_sb3_wrappers() -> None:
    venv = VecCheckNan(_venv(envs=1, max_cycles=20, residual=False), raise_exception=True)
    venv.reset()
    for _ in range(25):
        venv.step(np.full((12, 2), 0.5, dtype=np.float32))
    norm = VecNormalize(_venv(envs=1, max_cycles=20))
    obs = norm.reset()
    assert np.isfinite(obs).all()
    assert venv.get_attr("render_mode")[0] is None
    assert venv.env_is_wrapped(object) == [False] * 12
    assert len(venv.env_method("observation_space", "robot_0", indices=[0, 13 % 12])) == 2


@pytest.mark.parametrize("algo", [PPO, SAC])
def test_sb3_learns_on_it(algo) -> None:
    venv = _venv(envs=1, max_cycles=30, seeds=lambda c: c)
    kwargs = {"n_steps": 16, "batch_size": 64} if algo is PPO else {"learning_starts": 50}
    model = algo("MlpPolicy", venv, seed=0, device="cpu", **kwargs)
    model.learn(400)
    assert model.num_timesteps >= 400
    assert len(model.ep_info_buffer) > 0


def test_nan_action_through_the_adapter_names_the_robot() -> None:
    venv = _venv(envs=1)
    venv.reset()
    actions = np.zeros((12, 2), dtype=np.float32)
    actions[3] = np.nan
    with pytest.raises(ValueError, match="residual action of robot_3 is not finite"):
        venv.step(actions)


def _finishing_venv(max_cycles: int = 100) -> RobotSlotVecEnv:
    """3 robots of ``random`` on the residual's base: at episode seed 3 and zero corrections
    they finish at steps 47, 53 and 58, so slots go inactive before the environment ends."""
    return RobotSlotVecEnv(
        [lambda: ResidualParallelEnv("random", num_robots=3, max_cycles=max_cycles)],
        episode_seeds=lambda c: 3 + c,
    )


@pytest.mark.parametrize("monitor", [False, True], ids=["own_records", "VecMonitor"])
def test_ppo_logs_episodes_over_it(monitor: bool, capsys: pytest.CaptureFixture[str]) -> None:
    """SB3's ``dump_logs`` reads ``"r"`` of every episode record: the env's metrics, under their
    own key, never reach its buffer (``KeyError: 'r'`` when they were under ``"episode"``, which
    inactive slots carried at their environment's end)."""
    venv = _finishing_venv()
    model = PPO(
        "MlpPolicy",
        VecMonitor(venv) if monitor else venv,
        n_steps=100,  # a rollout holds an episode's end (max_cycles 100)
        batch_size=100,
        n_epochs=1,
        seed=0,
        verbose=1,
    )
    model.learn(2 * 3 * 100)
    assert "ep_rew_mean" in capsys.readouterr().out  # dump_logs ran over the records
    assert len(model.ep_info_buffer) > 0
    assert all(set(record) == {"r", "l", "t"} for record in model.ep_info_buffer)


def test_own_episode_records_are_the_robots_episodes_only() -> None:
    venv, monitored = _finishing_venv(), VecMonitor(_finishing_venv())
    venv.reset()
    monitored.reset()
    records, monitored_records = [], []
    for _ in range(60):  # past the first episode's end
        _, _, _, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
        records += [info["episode"] for info in infos if "episode" in info]
        _, _, _, infos = monitored.step(np.zeros((3, 2), dtype=np.float32))
        monitored_records += [info["episode"] for info in infos if "episode" in info]
    assert len(records) == 3 and all(record["l"] > 1 for record in records)
    # VecMonitor counts an inactive slot's every step as a one-step episode of return 0.
    assert sum(record["l"] == 1 for record in monitored_records) > 0
    assert len(monitored_records) > len(records)


def test_supersuit_route_runs_past_truncations_with_the_episode_end_wrapper() -> None:
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed ([dev] extra)")

    def route(max_cycles: int) -> Any:
        env = EpisodeEndForSuperSuit(parallel_env("random", num_robots=3, max_cycles=max_cycles))
        venv = ss.pettingzoo_env_to_vec_env_v1(ss.black_death_v3(env))
        return ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")

    # Zero commands: nobody finishes, every end is a truncation (where SuperSuit 3.11 crashed).
    venv = route(max_cycles=5)
    venv.reset()
    dones_at = [venv.step(np.zeros((3, 2), dtype=np.float32))[2].tolist() for _ in range(12)]
    assert [step for step, dones in enumerate(dones_at, 1) if any(dones)] == [5, 10]
    assert all(all(dones) for dones in dones_at[4::5])
    # Heading for the targets: robots finish one by one, black_death_v3 keeps their slots
    # (zero observation) until the environment ends, every slot with it.
    venv = route(max_cycles=25)
    obs = venv.reset()  # SuperSuit 3.11's vector env takes no seed
    ends = 0
    for _ in range(60):
        norm = np.maximum(np.linalg.norm(obs[:, 0:2], axis=1, keepdims=True), 1e-9)
        obs, _, dones, infos = venv.step(0.9 * obs[:, 0:2] / norm)
        assert dones.all() or not dones.any()
        if dones.all():
            ends += 1
            assert all("terminal_observation" in info for info in infos)
    assert ends >= 2
    # PPO through it, rollouts longer than an episode (no seed=: SuperSuit's ConcatVecEnv has
    # no seed()).
    model = PPO("MlpPolicy", route(max_cycles=10), n_steps=32, batch_size=96, n_epochs=1)
    model.learn(3 * 32 * 2)
    assert model.num_timesteps >= 192
