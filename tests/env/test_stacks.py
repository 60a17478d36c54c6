"""The env in other RL stacks, each through its own documented route: TorchRL's
``PettingZooWrapper``, Tianshou's ``PettingZooEnv`` and collector, Gymnasium's vector envs.

The SB3 routes (the project's VecEnv under ``VecMonitor``, SuperSuit's) are in
tests/training/test_training_vec_env.py. Episodes here are on ``random`` with 3 robots: at seed 0,
steering straight at the target, robot_2 finishes at step 13, robot_0 at 20 and robot_1 at 30.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers.vector import RecordEpisodeStatistics

import orca_env
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.single_agent import SingleAgentOrcaEnv

SCENE = "random"
ROBOTS = 3
FINISH_STEPS = {"robot_2": 13, "robot_0": 20, "robot_1": 30}
"""Steps at which each robot of seed 0 completes its task under :func:`steer`."""


def steer(observations: np.ndarray) -> np.ndarray:
    """(..., 2) commands at 0.9 m/s straight at the target (observation slots 0-1)."""
    to_target = np.asarray(observations)[..., 0:2]
    norm = np.maximum(np.linalg.norm(to_target, axis=-1, keepdims=True), 1e-9)
    return (to_target / norm * 0.9).astype(np.float32)


def test_finish_steps_of_the_episode_used_here() -> None:
    env = orca_env.parallel_env(SCENE, num_robots=ROBOTS, noise_std=0.0)
    observations, _ = env.reset(seed=0)
    finished: dict[str, int] = {}
    while env.agents:
        observations, _, terminations, _, _ = env.step(
            {a: steer(o) for a, o in observations.items()}
        )
        finished.update({a: env.num_steps for a, done in terminations.items() if done})
    assert finished == FINISH_STEPS


def test_torchrl_pettingzoo_wrapper_with_array_infos() -> None:
    pytest.importorskip("torchrl", reason="TorchRL is not installed (torchrl 0.15)")
    import torch
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    parallel = orca_env.parallel_env(
        SCENE, num_robots=ROBOTS, noise_std=0.0, max_cycles=25, info_format="arrays"
    )
    # Robots leave the episode one by one: use_mask, and done_on_any=False so that the episode
    # ends when the last robot is done (the parallel default ends it at the first).
    env = PettingZooWrapper(env=parallel, use_mask=True, done_on_any=False, seed=0)
    info_spec = env.observation_spec["robot", "info"]
    assert info_spec["positions"].shape == (ROBOTS, ROBOTS, 2)
    assert info_spec["time"].shape == (ROBOTS,)
    check_env_specs(env)

    def policy(td: Any) -> Any:
        observation = td["robot", "observation"].numpy()
        td["robot", "action"] = torch.as_tensor(steer(observation))
        return td

    first = env.reset(seed=0)  # reset's keywords reach the PettingZoo env
    rollout = env.rollout(
        30, policy=policy, auto_reset=False, tensordict=first, break_when_any_done=False
    )
    done = rollout["next", "robot", "done"][..., 0]
    # robot_2 and robot_0 finish (steps 13 and 20), robot_1 is truncated at 25; then a new
    # episode starts.
    assert done[:, 2].nonzero().flatten().tolist()[0] == 12
    assert done[:, 0].nonzero().flatten().tolist()[0] == 19
    assert rollout["next", "done"][..., 0].nonzero().flatten().tolist() == [24]
    assert not rollout["next", "robot", "mask"][15, 2]  # robot_2 is out after its end
    times = rollout["next", "robot", "info", "time"][:, 1]
    assert times[24].item() == pytest.approx(1.25) and times[25].item() == pytest.approx(0.05)


def test_torchrl_reads_no_infos_without_measurements() -> None:
    pytest.importorskip("torchrl", reason="TorchRL is not installed (torchrl 0.15)")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    parallel = orca_env.parallel_env(SCENE, num_robots=ROBOTS, max_cycles=5, info_format="none")
    env = PettingZooWrapper(env=parallel, use_mask=True, done_on_any=False, seed=0)
    assert ("robot", "info") not in env.observation_spec.keys(True)
    check_env_specs(env)
    rollout = env.rollout(8, break_when_any_done=False)  # past the truncation at step 5
    assert rollout["next", "done"][..., 0].nonzero().flatten().tolist() == [4]


def test_tianshou_collector_on_the_aec_env_ends_at_the_first_robot_that_finishes() -> None:
    pytest.importorskip("tianshou", reason="Tianshou is not installed (tianshou 2.1)")
    from tianshou.algorithm.algorithm_base import Policy
    from tianshou.algorithm.multiagent.marl import MultiAgentPolicy
    from tianshou.data import Batch, Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv, PettingZooEnv

    class Steer(Policy):
        def forward(self, batch: Any, state: Any = None, **kwargs: Any) -> Any:
            return Batch(act=steer(batch.obs))

    def make() -> PettingZooEnv:
        return PettingZooEnv(orca_env.env(SCENE, num_robots=ROBOTS, noise_std=0.0))

    env = make()
    shared = Steer(action_space=env.action_space, observation_space=env.observation_space)
    policy = MultiAgentPolicy(dict.fromkeys(env.agents, shared))
    policy.agent_idx = env.agent_idx  # what Tianshou's multi-agent algorithms set
    collector = Collector(policy, DummyVectorEnv([make]), VectorReplayBuffer(200, 1))
    collector.reset(gym_reset_kwargs={"seed": 0})
    stats = collector.collect(n_episode=1)
    # One AEC step per robot and cycle: the episode ends with the 13th cycle, where robot_2
    # finished; the others' remaining steps are not collected.
    assert stats.lens.tolist() == [ROBOTS * FINISH_STEPS["robot_2"]]
    assert stats.returns.shape == (1, ROBOTS)  # one return per robot


@pytest.mark.parametrize(
    "vector_env", [gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv]
)
def test_gymnasium_vector_envs_with_episode_statistics(vector_env: type) -> None:
    def make() -> gymnasium.Env:
        return SingleAgentOrcaEnv(SCENE, num_robots=ROBOTS, max_cycles=6)

    venv = RecordEpisodeStatistics(vector_env([make, make]))
    try:
        venv.reset(seed=[0, 1])
        ended = None
        for _ in range(7):  # past the truncation, into the next episode (next-step autoreset)
            _, _, _, truncated, info = venv.step(np.zeros((2, 2), dtype=np.float32))
            if truncated.all():
                ended = info
        assert ended is not None
        assert ended["episode"]["l"].tolist() == [6, 6]  # the wrapper's record
        assert ended["_episode_metrics"].all()
        assert ended[EPISODE_METRICS_KEY]["time"] == pytest.approx([0.3, 0.3])
    finally:
        venv.close()
