"""RLlib: its env checks on the wrapped env, one training iteration of training.rllib_train
(plain and residual) on a local Ray instance, and the checkpoint as the policy ``rllib:PATH``
in ``run_episode`` and the bench. Tiny settings: 2 robots, 40-step episodes, 200 env steps."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import orca_env
from baselines.registry import make_policy, parse_policy_spec, policy_names
from baselines.rollout import run_episode
from orca_env.bench import bench
from training.residual_env import ResidualConfig, ResidualParallelEnv

# RLlib registers its env wrapper with Gymnasium again for each algorithm it builds.
pytestmark = pytest.mark.filterwarnings("ignore:.*Overriding environment rllib-multi-agent-env")

OPTIONS = {"num_robots": 2, "max_cycles": 40}
LIDAR = {"observation": "lidar", "lidar_beams": 16}
TINY = {"train_batch_size": 200, "minibatch_size": 100, "epochs": 2}


@pytest.fixture(scope="module")
def ray_local() -> Iterator[None]:
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


def _train(out: Path, residual: ResidualConfig | None, **extra: Any) -> Path:
    from training.rllib_train import train

    options = {**OPTIONS, **extra}
    return train(
        "scene3", iterations=1, out=out, options=options, residual=residual, seed=3, **TINY
    )


@pytest.fixture(scope="module")
def plain_checkpoint(ray_local: None, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train(tmp_path_factory.mktemp("rllib_plain"), None)


@pytest.fixture(scope="module")
def residual_checkpoint(ray_local: None, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train(tmp_path_factory.mktemp("rllib_residual"), ResidualConfig(base="orca_cvkf"))


ENVS: dict[str, Callable[[], Any]] = {
    "plain": lambda: orca_env.parallel_env("scene3", **OPTIONS),
    "residual": lambda: ResidualParallelEnv("scene3", **OPTIONS),
    "lidar": lambda: orca_env.parallel_env("scene3", **LIDAR, **OPTIONS),
    "residual_lidar": lambda: ResidualParallelEnv("scene3", **LIDAR, **OPTIONS),
}


@pytest.mark.parametrize("kind", list(ENVS))
def test_rllib_env_checks_pass_on_both_stacks(kind: str) -> None:
    """The new stack's check (what its MultiAgentEnvRunner runs on every env), and the old
    stack's BaseEnv adapter (which checks every step's dicts) driven to the episode's end."""
    pytest.importorskip("ray.rllib")
    from ray.rllib.env.base_env import convert_to_base_env
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    check_multiagent_environments(ParallelPettingZooEnv(ENVS[kind]()))
    wrapped = ParallelPettingZooEnv(ENVS[kind]())
    base = convert_to_base_env(wrapped)
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        observations, _, terminated, truncated, _, _ = base.poll()
        if steps and (terminated[0]["__all__"] or truncated[0]["__all__"]):
            break
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in observations[0]}
        base.send_actions({0: actions})
        steps += 1
    assert steps == OPTIONS["max_cycles"]


def test_one_iteration_trains_and_the_checkpoint_benches(plain_checkpoint: Path) -> None:
    assert plain_checkpoint.is_dir() and plain_checkpoint.name == "checkpoint"
    metadata = json.loads((plain_checkpoint.parent / "checkpoint.json").read_text())
    assert metadata["scene"] == "scene3" and metadata["options"] == OPTIONS
    assert metadata["residual"] is None
    assert metadata["iterations"] == 1 and metadata["seed"] == 3
    assert metadata["orca_env_version"] == orca_env.__version__
    results = (plain_checkpoint.parent / "result.json").read_text().splitlines()
    assert len(results) == 1 and json.loads(results[0])["training_iteration"] == 1

    spec = f"rllib:{plain_checkpoint}"
    policy = make_policy(spec)
    assert policy.name == "rllib" and not policy.needs_true_state
    env = orca_env.parallel_env("scene3", **OPTIONS)
    metrics = run_episode(env, policy, seed=0)
    assert 0 < metrics["steps"] <= OPTIONS["max_cycles"]
    observations, infos = env.reset(seed=1)
    first, again = policy.act(observations, infos), policy.act(observations, infos)
    assert set(first) == set(env.agents)
    speed = env.scene.max_speed
    for agent, command in first.items():
        np.testing.assert_array_equal(command, again[agent])  # deterministic: the mean
        assert command.shape == (2,) and np.all(np.abs(command) <= speed)

    rows = bench(["scene3"], [spec], 1, options=OPTIONS, progress=False)
    assert len(rows) == 1 and rows[0]["policy"] == spec

    with pytest.raises(ValueError, match="takes observations of"):
        make_policy(spec).act(*orca_env.parallel_env("scene3", k_nearest=2, **OPTIONS).reset())


def test_residual_iteration_trains_and_its_checkpoint_acts(residual_checkpoint: Path) -> None:
    metadata = json.loads((residual_checkpoint.parent / "checkpoint.json").read_text())
    assert ResidualConfig(**metadata["residual"]) == ResidualConfig(base="orca_cvkf")
    policy = make_policy(f"rllib:{residual_checkpoint}")
    assert policy.controller is not None and policy.controller.config.base == "orca_cvkf"
    metrics = run_episode(orca_env.parallel_env("scene3", **OPTIONS), policy, seed=0)
    assert 0 < metrics["steps"] <= OPTIONS["max_cycles"]


def test_rllib_specs_take_a_path_and_are_not_every_policy() -> None:
    assert parse_policy_spec("rllib:runs/a,b=c:d") == ("rllib", {"path": "runs/a,b=c:d"})
    assert "rllib" not in policy_names()


def test_missing_ray_names_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "ray.rllib", None)  # import ray.rllib raises ImportError
    with pytest.raises(ImportError, match=r"\[ray\] extra"):
        make_policy(f"rllib:{tmp_path}")
    from training.rllib_train import train

    with pytest.raises(ImportError, match=r"\[ray\] extra"):
        train(out=tmp_path)


def test_lidar_residual_iteration_trains_and_its_checkpoint_acts(
    ray_local: None, tmp_path: Path
) -> None:
    """One iteration of the residual on the lidar observation; the checkpoint keeps the
    observation options and acts on an env built with them."""
    checkpoint = _train(tmp_path, ResidualConfig(base="orca_kf"), **LIDAR)
    metadata = json.loads((checkpoint.parent / "checkpoint.json").read_text())
    assert metadata["options"] == {**OPTIONS, **LIDAR}
    policy = make_policy(f"rllib:{checkpoint}")
    assert policy.size == 6 + 6 + 2 + 16 + 2
    env = orca_env.parallel_env("scene3", **metadata["options"])
    metrics = run_episode(env, policy, seed=0)
    assert 0 < metrics["steps"] <= OPTIONS["max_cycles"]
