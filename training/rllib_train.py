"""Train a policy on orca-env with RLlib: multi-agent PPO, one policy shared by every robot.

    python -m training.rllib_train --scene scene3 --iterations 20 [--env-runners 2]
    python -m training.rllib_train --residual --base orca_kf --iterations 20
    python -m training.rllib_train --observation lidar --lidar-beams 64 --iterations 20
    python -m training.rllib_train --address auto ...   # on a running Ray cluster

RLlib's new API stack on ``ParallelPettingZooEnv`` over :func:`orca_env.parallel_env` (plain
velocity commands, m/s) or, with ``--residual``, over
:class:`training.residual_env.ResidualParallelEnv` (a correction on top of the base policy's
ORCA velocity, the learner's reward). Every robot maps to the one RLModule :data:`MODULE_ID`.
Each iteration prints a line and appends RLlib's result dict to ``OUT/result.json`` (one JSON
object per line); the end saves the algorithm's checkpoint in ``OUT/checkpoint`` and what it
was trained on in ``OUT/checkpoint.json`` (:func:`write_metadata`), which
:class:`training.rllib_policy.RLlibPolicy` reads back: ``orca-env bench --policies
rllib:OUT/checkpoint``. Hyper-parameters: :func:`build_config`; docs/training.md, "RLlib".
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

import orca_env
from orca_env.cli import (
    add_observation_options,
    add_scene_options,
    observation_options,
    scene_options,
)
from training.residual_env import MODES, ResidualConfig, ResidualParallelEnv

ENV_NAME = "orca_env_rllib"
"""The name the script registers its env creator under (``ray.tune.registry.register_env``)."""
MODULE_ID = "shared"
"""The id of the one RLModule (policy) every robot maps to."""
CHECKPOINT_NAME = "checkpoint"
"""The checkpoint's folder in OUT; its metadata is ``OUT/checkpoint.json``."""
RESULT_LOG = "result.json"
"""The per-iteration results in OUT, one JSON object per line."""


def _require_ray() -> None:
    """ImportError naming the ``[ray]`` extra when RLlib or torch is missing."""
    try:
        import ray.rllib  # noqa: F401
        import torch  # noqa: F401
    except ImportError as err:
        raise ImportError(
            f"RLlib training needs the [ray] extra (pip install -e '.[ray]'): {err}"
        ) from err


def make_env(env_config: dict[str, Any]) -> Any:
    """The RLlib env of ``env_config`` (:func:`env_config`): a ``ParallelPettingZooEnv`` over
    the plain parallel env or, when ``residual`` is set, over the residual wrapper."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    scene, options = env_config["scene"], dict(env_config["options"])
    residual = env_config.get("residual")
    if residual is None:
        return ParallelPettingZooEnv(orca_env.parallel_env(scene, **options))
    return ParallelPettingZooEnv(
        ResidualParallelEnv(scene, config=ResidualConfig(**residual), **options)
    )


def env_config(
    scene: str, options: dict[str, Any], residual: ResidualConfig | None
) -> dict[str, Any]:
    """What :func:`make_env` builds: the scene, the env's options and the residual (a
    :class:`ResidualConfig` as a dict, or None for plain velocity commands)."""
    return {
        "scene": scene,
        "options": dict(options),
        "residual": None if residual is None else asdict(residual),
    }


def _shared_module(agent_id: Any, episode: Any, **kwargs: Any) -> str:
    """RLlib's policy mapping: every robot to :data:`MODULE_ID`."""
    return MODULE_ID


def build_config(
    config: dict[str, Any],
    *,
    env_runners: int = 0,
    seed: int = 0,
    train_batch_size: int = 4000,
    minibatch_size: int = 1024,
    epochs: int = 5,
    learning_rate: float = 3e-4,
) -> Any:
    """The ``PPOConfig`` on the env of ``config`` (:func:`env_config`).

    Args:
        env_runners: remote env runners (0: sampling in the driver).
        seed: RLlib's seed (model, env runners' env seeds).
        train_batch_size: env steps per iteration (every robot's step counts once per env step).
        minibatch_size: samples per SGD minibatch.
        epochs: SGD passes over each iteration's batch.
        learning_rate: Adam's step size.

    The rest as the project's SB3 PPO (training.residual): a 64x64 tanh MLP, separate value
    net, gamma 0.99, GAE lambda 0.95, clip 0.2; RLlib's defaults otherwise (actions in
    [-1, 1] scaled onto the action space's box).
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    model = DefaultModelConfig(fcnet_hiddens=[64, 64], vf_share_layers=False)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=config)
        .framework("torch")
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1)
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=_shared_module)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={MODULE_ID: RLModuleSpec(model_config=model)}
            )
        )
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=min(minibatch_size, train_batch_size),
            num_epochs=epochs,
            lr=learning_rate,
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.2,
        )
        .debugging(seed=seed)
    )


def _progress(result: dict[str, Any]) -> tuple[int, float]:
    """(env steps sampled so far, mean episode return of the iteration summed over robots;
    NaN before the first finished episode) of an RLlib result."""
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
    )

    runners = result.get(ENV_RUNNER_RESULTS, {})
    steps = runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME))
    return int(steps or 0), float(runners.get(EPISODE_RETURN_MEAN, np.nan))


def _json_default(value: Any) -> Any:
    """JSON for what RLlib's results hold besides plain types (numpy scalars, arrays)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def write_metadata(path: Path, metadata: dict[str, Any]) -> None:
    """``metadata`` as ``PATH.json`` next to the checkpoint folder ``path``."""
    path.with_name(path.name + ".json").write_text(
        json.dumps(metadata, indent=2) + "\n", encoding="utf-8"
    )


def train(
    scene: str = "scene3",
    *,
    iterations: int = 1,
    out: str | Path = "runs/rllib",
    options: dict[str, Any] | None = None,
    residual: ResidualConfig | None = None,
    env_runners: int = 0,
    address: str | None = None,
    seed: int = 0,
    train_batch_size: int = 4000,
    minibatch_size: int = 1024,
    epochs: int = 5,
    learning_rate: float = 3e-4,
    verbose: bool = True,
) -> Path:
    """Train ``iterations`` PPO iterations and return the checkpoint folder (``OUT/checkpoint``,
    its metadata in ``OUT/checkpoint.json``).

    Connects to Ray at ``address`` (``auto``: the running cluster) unless Ray is already
    initialised; without an address it starts a local instance (shut down at the end). The
    hyper-parameters are :func:`build_config`'s.

    Raises:
        ImportError: without the ``[ray]`` extra.
        ValueError: ``iterations`` < 1.
    """
    _require_ray()
    import ray

    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    options = dict(options or {})
    config = env_config(scene, options, residual)
    started = not ray.is_initialized()
    if started:
        ray.init(address=address)
    try:
        algo = build_config(
            config,
            env_runners=env_runners,
            seed=seed,
            train_batch_size=train_batch_size,
            minibatch_size=minibatch_size,
            epochs=epochs,
            learning_rate=learning_rate,
        ).build_algo()
        log = out / RESULT_LOG
        log.write_text("", encoding="utf-8")
        for _ in range(iterations):
            begun = time.perf_counter()
            result = algo.train()
            with log.open("a", encoding="utf-8") as f:
                f.write(json.dumps(result, default=_json_default) + "\n")
            steps, mean_return = _progress(result)
            if verbose:
                print(
                    f"iteration {result['training_iteration']}: env steps {steps}, "
                    f"mean return {mean_return:.3f} (sum over robots), "
                    f"{time.perf_counter() - begun:.1f} s",
                    flush=True,
                )
        checkpoint = (out / CHECKPOINT_NAME).resolve()
        algo.save_to_path(str(checkpoint))
        actions = {
            "normalize_actions": bool(algo.config.normalize_actions),
            "clip_actions": bool(algo.config.clip_actions),
        }
        algo.stop()
    finally:
        if started:
            ray.shutdown()
    write_metadata(
        checkpoint,
        {
            "algo": "rllib_ppo",
            "module_id": MODULE_ID,
            **actions,
            **config,
            "iterations": iterations,
            "seed": seed,
            "orca_env_version": orca_env.__version__,
        },
    )
    return checkpoint


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m training.rllib_train",
        description="Train a shared policy for every robot with RLlib's multi-agent PPO.",
    )
    parser.add_argument("--scene", default="scene3", help="scene name or file (default scene3)")
    parser.add_argument("--iterations", type=int, default=10, help="PPO iterations (default 10)")
    parser.add_argument(
        "--env-runners", type=int, default=0, help="remote env runners (default 0: the driver)"
    )
    parser.add_argument(
        "--address", default=None, help="Ray cluster to join (auto: the running one; "
        "default: a local instance)"
    )  # fmt: skip
    parser.add_argument("--out", default="runs/rllib", help="output folder (default runs/rllib)")
    parser.add_argument("--seed", type=int, default=0, help="RLlib's seed (default 0)")
    parser.add_argument(
        "--residual", action="store_true", help="learn a residual on --base (training.residual)"
    )
    parser.add_argument(
        "--base", default=ResidualConfig.base, help="the residual's base policy spec "
        f"(default {ResidualConfig.base})"
    )  # fmt: skip
    parser.add_argument("--mode", choices=MODES, default=ResidualConfig.mode, help="where c goes")
    parser.add_argument(
        "--max-correction", type=float, default=ResidualConfig.max_correction,
        help="the residual's largest correction per axis, fraction of max speed",
    )  # fmt: skip
    parser.add_argument(
        "--train-batch-size", type=int, default=4000, help="env steps per iteration (default 4000)"
    )
    parser.add_argument("--minibatch-size", type=int, default=1024, help="default 1024")
    parser.add_argument("--epochs", type=int, default=5, help="SGD epochs per iteration")
    parser.add_argument("--learning-rate", type=float, default=3e-4, help="default 3e-4")
    add_scene_options(parser)
    add_observation_options(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    options = {**scene_options(args), **observation_options(args)}
    residual = (
        ResidualConfig(base=args.base, mode=args.mode, max_correction=args.max_correction)
        if args.residual
        else None
    )
    checkpoint = train(
        args.scene,
        iterations=args.iterations,
        out=args.out,
        options=options,
        residual=residual,
        env_runners=args.env_runners,
        address=args.address,
        seed=args.seed,
        train_batch_size=args.train_batch_size,
        minibatch_size=args.minibatch_size,
        epochs=args.epochs,
        learning_rate=args.learning_rate,
    )
    print(f"checkpoint: {checkpoint} (bench it as rllib:{checkpoint})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
