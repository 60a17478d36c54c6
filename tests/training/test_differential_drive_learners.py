"""The learners on differential-drive scenes: a tiny residual training run on an NH-ORCA base
(SB3), and one RLlib iteration (plain and residual) whose checkpoint then acts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import orca_env
from baselines.registry import make_policy
from baselines.rollout import run_episode

OPTIONS = {"num_robots": 2, "max_cycles": 40, "dynamics": "differential_drive"}


def test_residual_trains_on_an_nh_base(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from training import residual

    out = tmp_path / "run"
    args = ["--scene", "crossing", "--dynamics", "differential_drive", "--num-robots", "2"]
    args += ["--base", "orca:kinematics=nh", "--timesteps", "240", "--n-steps", "10"]
    args += ["--checkpoint-every", "120", "--val-every", "120", "--val-episodes", "1"]
    args += ["--max-cycles", "12", "--eval-episodes", "0", "--eval-workers", "1"]
    assert residual.main([*args, "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["residual"]["base"] == "orca:kinematics=nh"
    env = orca_env.parallel_env("crossing", **OPTIONS)
    m = run_episode(env, make_policy(f"residual:{out / 'model.zip'}"), seed=0)
    assert m["steps"] == 40 or all(c is not None for c in m["completion_time"])


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*Overriding environment rllib-multi-agent-env")
@pytest.mark.parametrize("base", [None, "orca:kinematics=nh"])
def test_rllib_iteration_on_differential_drive(tmp_path: Path, base: str | None) -> None:
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    from training.residual_env import ResidualConfig
    from training.rllib_train import train

    ray.init(num_cpus=2, include_dashboard=False)
    try:
        checkpoint = train(
            "crossing",
            iterations=1,
            out=tmp_path,
            options=OPTIONS,
            residual=None if base is None else ResidualConfig(base=base),
            seed=3,
            train_batch_size=200,
            minibatch_size=100,
            epochs=2,
            verbose=False,
        )
    finally:
        ray.shutdown()
    env = orca_env.parallel_env("crossing", **OPTIONS)
    obs, _ = env.reset(seed=0)
    assert all(
        np.isfinite(o).all() and o.shape == (env.observation_space(a).shape[0],)
        for a, o in obs.items()
    )
    m = run_episode(env, make_policy(f"rllib:{checkpoint}"), seed=0)
    assert m["steps"] >= 1
