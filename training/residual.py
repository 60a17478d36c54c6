"""Train a residual on top of ORCA with Stable-Baselines3, then evaluate it with ``bench``.

    python -m training.residual --scene scene3 --algo ppo --timesteps 12000000 --seed 0

One policy for every robot (parameter sharing, :class:`training.vec_env.RobotSlotVecEnv`); the
residual and the learner's reward are in :mod:`training.residual_env`. Writes into ``--out``:
``model.zip`` + ``model.json`` (the model and how it was made), ``checkpoints/``, ``tb/``
(TensorBoard: ``tensorboard --logdir OUT/tb``), ``curve.csv`` and ``curve.png`` (the training
curve), and ``eval.json`` / ``eval.md``: the model beside every baseline a residual can sit on
(:data:`EVAL_BASELINES`) on ``--eval-episodes`` episodes of bench seed ``--eval-seed``. With
``--val-episodes``, the checkpoint with the fewest collisions on validation episodes (bench seed
``--val-seed``) becomes the model (:func:`select_checkpoint`). Training episodes have seeds of
their own stream (:func:`training_seed`), checked disjoint from the evaluation's and the
validation's.

``OUT/run.json`` records the run's command and identity; every checkpoint carries its own
metadata (``residual_N_steps.json``, loadable as ``residual:OUT/checkpoints/residual_N_steps``),
and ``--resume --out OUT`` continues an interrupted run from its last checkpoint to its total
step count (:func:`resume_arguments`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import shlex
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from orca_env.bench import (
    TEST_SEED,
    VALIDATION_SEED,
    bench,
    episode_seed,
    format_markdown,
    run_bench,
)
from orca_env.cli import (
    add_observation_options,
    add_scene_options,
    observation_options,
    scene_options,
)
from orca_env.files import atomic_path, copy_atomic, write_atomic
from training.residual_env import (
    BASES,
    MODES,
    ResidualConfig,
    ResidualParallelEnv,
    RewardWeights,
)

EVAL_BASELINES = BASES
"""Baselines evaluated beside the residual: those it can sit on (:data:`BASES`)."""


TRAINING_STREAM = 0x7472
"""Mixed into every training episode's seed: a stream of its own, apart from bench seeds'."""


def training_seed(seed: int, episode: int, component: int | None = None) -> int:
    """Seed of training episode ``episode`` of a run seeded with ``seed`` (of mixture component
    ``component``: a stream per component)."""
    entropy = [TRAINING_STREAM, seed, episode]
    if component is not None:
        entropy = [TRAINING_STREAM, seed, 1 + component, episode]
    state = np.random.SeedSequence(entropy).generate_state(1, np.uint32)
    return int(state[0])


HELD_OUT_EPISODES = 1000
"""Training never plays the first this many episodes of the test and validation bench seeds,
whatever ``--eval-episodes`` and ``--val-episodes`` say."""


def held_out_seeds() -> set[int]:
    """The episode seeds no training run plays: the first :data:`HELD_OUT_EPISODES` episodes of
    ``orca_env.bench.TEST_SEED`` and ``VALIDATION_SEED``."""
    return {
        episode_seed(bench_seed, k)
        for bench_seed in (TEST_SEED, VALIDATION_SEED)
        for k in range(HELD_OUT_EPISODES)
    }


def training_seeds(
    seed: int, exclude: set[int], component: int | None = None
) -> Callable[[int], int]:
    """Seed of the c-th training episode (of mixture component ``component``):
    :func:`training_seed` values, skipping ``exclude``."""
    drawn: list[int] = []
    cursor = [0]

    def seed_of(c: int) -> int:
        while len(drawn) <= c:
            s = training_seed(seed, cursor[0], component)
            cursor[0] += 1
            if s not in exclude:
                drawn.append(s)
        return drawn[c]

    return seed_of


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m training.residual",
        description="Train a residual correction on top of an ORCA baseline, then evaluate it.",
    )
    parser.add_argument("--scene", default="scene3", help="scene name or file (default scene3)")
    parser.add_argument(
        "--mixture",
        default=None,
        help="train on a mixture of worlds instead of one scene: a name "
        f"({', '.join(MIXTURE_NAMES)}) or a TOML file (training.mixture); --envs is then "
        "unused (each component has its copies) and validation and evaluation run on the "
        "leaderboard's cells",
    )
    parser.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="default ppo")
    parser.add_argument(
        "--timesteps", type=int, default=12_000_000, help="robot-steps to train (default 12M)"
    )
    parser.add_argument("--seed", type=int, default=0, help="training seed (model, episodes)")
    parser.add_argument(
        "--base",
        default=ResidualConfig.base,
        help=f"baseline under it: {', '.join(BASES)}, with options as NAME:key=value[,...]",
    )
    parser.add_argument("--mode", choices=MODES, default=ResidualConfig.mode, help="where c goes")
    parser.add_argument(
        "--max-correction",
        type=float,
        default=ResidualConfig.max_correction,
        help="largest correction per axis, fraction of max speed "
        f"(default {ResidualConfig.max_correction:g})",
    )
    parser.add_argument(
        "--envs", type=int, default=4, help="copies of the scene stepped together (default 4)"
    )
    parser.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        default=VEC_ENVS[0],
        help="batched (default): the batched env and base, ResidualVecEnv; per-env: "
        "RobotSlotVecEnv over one ResidualParallelEnv per copy (the same slots, slower)",
    )
    parser.add_argument("--out", default="runs/residual", help="output folder")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted run in --out from its last checkpoint to its total "
        "step count, with the arguments it was started with (only --out and the output flags "
        "--no-progress, --progress-lines, --torch-threads, --eval-workers may be given); the "
        "weights and optimizer state continue, the episodes go on with the next unplayed "
        "seeds: not bit-identical to an uninterrupted run (docs/training.md)",
    )
    parser.add_argument(
        "--checkpoint-every", type=int, default=250_000, help="robot-steps between checkpoints"
    )
    parser.add_argument(
        "--eval-episodes", type=int, default=200, help="evaluation episodes (0: skip)"
    )
    parser.add_argument(
        "--eval-seed",
        type=int,
        default=TEST_SEED,
        help=f"bench seed of the evaluation (default {TEST_SEED}, the test seed)",
    )
    parser.add_argument("--eval-workers", type=int, default=2, help="evaluation processes")
    parser.add_argument(
        "--val-episodes",
        type=int,
        default=0,
        help="validation episodes per candidate checkpoint (0: keep the final model)",
    )
    parser.add_argument(
        "--val-seed",
        type=int,
        default=VALIDATION_SEED,
        help=f"bench seed of the validation (default {VALIDATION_SEED}, the validation seed)",
    )
    parser.add_argument(
        "--val-every", type=int, default=1_000_000, help="robot-steps between candidates"
    )
    parser.add_argument(
        "--reward",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="the learner's reward weights that differ from the defaults (training.residual_env."
        "RewardWeights): progress, time, done, closeness, close_distance, correction, "
        "collision.robot, collision.static, collision.dynamic",
    )
    parser.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch threads for the network (default 1; the environment runs on one core)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument(
        "--progress-lines",
        action="store_true",
        help="print one line per tenth of the training (robot-steps, minutes, the collision "
        "rate so far) instead of a progress bar: for logs and runs side by side",
    )
    parser.add_argument("--learning-rate", type=float, default=3e-4, help="default 3e-4")
    parser.add_argument(
        "--n-steps", type=int, default=128, help="PPO rollout steps per robot slot (default 128)"
    )
    add_scene_options(parser)
    add_observation_options(parser)
    return parser


MIXTURE_NAMES = ("generalist", "generalist_no_crossing")
"""The shipped mixtures (``training.mixture.MIXTURES``), named here so ``--help`` needs no
SB3 import."""

LEADERBOARD_CELLS: tuple[tuple[str, dict[str, Any]], ...] = (
    *((scene, {}) for scene in (
        "scene1", "scene2", "scene3", "scene3_erratic", "circle", "crossing", "random"
    )),
    ("scene3_erratic", {"obstacle_speed": 1.41}),
)  # fmt: skip
"""The cells a mixture's model is validated and evaluated on: every leaderboard scene at its
defaults, and the hard case (scene3_erratic with obstacles at 1.41 m/s)."""

VEC_ENVS = ("batched", "per-env")
"""The ``--vec-env`` choices: the residual's batched VecEnv (default) or the per-env one."""


def reward_weights(pairs: Sequence[str]) -> RewardWeights:
    """The reward weights of ``--reward KEY=VALUE ...`` (the others at their defaults).

    Raises:
        SystemExit: a malformed pair or an unknown key (naming ``--reward``).
    """
    weights = asdict(RewardWeights())
    for pair in pairs:
        key, sep, text = pair.partition("=")
        kind = key.removeprefix("collision.")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not math.isfinite(value):
            raise SystemExit(f"--reward: expected KEY=NUMBER, got {pair!r}")
        if key.startswith("collision.") and kind in weights["collision"]:
            weights["collision"][kind] = value
        elif key in weights and key != "collision":
            weights[key] = value
        else:
            keys = [k for k in weights if k != "collision"]
            keys += [f"collision.{k}" for k in weights["collision"]]
            raise SystemExit(f"--reward: unknown key {key!r}; keys: {', '.join(keys)}")
    try:
        return RewardWeights(**weights)
    except ValueError as error:
        raise SystemExit(f"--reward: {error}") from None


def make_vec_env(
    args: argparse.Namespace,
    config: ResidualConfig,
    options: dict[str, Any],
    seeds: Any,
) -> Any:
    """The SB3 VecEnv of ``--vec-env``: ``--envs`` copies, one slot per robot, episode c seeded
    ``seeds(c)`` (with ``--mixture`` component i's c-th ``seeds(i, c)``), the reward of
    ``--reward`` (the two forms give the same slots)."""
    reward = reward_weights(args.reward)
    if args.mixture is not None:
        from training.mixture import MixtureVecEnv, load_mixture

        return MixtureVecEnv(load_mixture(args.mixture), config, reward, seeds, **options)
    if args.vec_env == "batched":
        from training.residual_vec_env import ResidualVecEnv

        return ResidualVecEnv(args.scene, args.envs, config, reward, episode_seeds=seeds, **options)
    from training.vec_env import RobotSlotVecEnv

    return RobotSlotVecEnv(
        [lambda: ResidualParallelEnv(args.scene, config, reward, **options)] * args.envs,
        episode_seeds=seeds,
    )


def make_model(args: argparse.Namespace, venv: Any, tb_dir: Path) -> Any:
    """The SB3 algorithm for ``args.algo`` on ``venv`` (hyper-parameters documented here)."""
    from stable_baselines3 import PPO, SAC

    net = {"net_arch": [64, 64], "log_std_init": -1.0}
    if args.algo == "ppo":
        rollout = args.n_steps * venv.num_envs
        batch = min(  # the divisor of the rollout nearest 1024
            (d for d in range(1, rollout + 1) if rollout % d == 0), key=lambda d: abs(d - 1024)
        )
        return PPO(
            "MlpPolicy",
            venv,
            learning_rate=args.learning_rate,
            n_steps=args.n_steps,
            batch_size=batch,
            n_epochs=5,
            gamma=0.99,
            gae_lambda=0.95,
            clip_range=0.2,
            policy_kwargs=net,
            tensorboard_log=str(tb_dir),
            seed=args.seed,
            device="cpu",
            verbose=0,
        )
    return SAC(
        "MlpPolicy",
        venv,
        learning_rate=args.learning_rate,
        buffer_size=300_000,
        learning_starts=5_000,
        batch_size=256,
        train_freq=1,
        gradient_steps=2,
        gamma=0.99,
        policy_kwargs={"net_arch": [64, 64]},
        tensorboard_log=str(tb_dir),
        seed=args.seed,
        device="cpu",
        verbose=0,
    )


def _curve_callback(every: int, lines: str | None = None, total: int = 0) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class CurveCallback(BaseCallback):
        """Every ``every`` robot-steps: mean robot return and episode collision rates so far;
        with ``lines`` (a label), a printed line per tenth of ``total`` robot-steps."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: list[dict[str, float]] = []
            self._returns: list[float] = []
            self._episodes: list[dict[str, Any]] = []
            self._next = every
            self._next_line = total / 10
            self._start = time.perf_counter()

        def _on_step(self) -> bool:
            ended = {}  # every slot of an environment carries its episode's metrics: once each
            for info in self.locals["infos"]:
                if "episode" in info:
                    self._returns.append(info["episode"]["r"])
                metrics = info.get("episode_metrics")
                if metrics is not None:
                    ended[id(metrics)] = metrics
            self._episodes.extend(ended.values())
            if self.num_timesteps >= self._next and self._episodes:
                self._next += every
                self._record()
            if lines is not None and self.num_timesteps >= self._next_line:
                self._next_line += total / 10
                last = self.rows[-1]["collision_rate"] if self.rows else float("nan")
                minutes = (time.perf_counter() - self._start) / 60
                print(
                    f"{lines}: {self.num_timesteps / 1e6:.1f}M of {total / 1e6:.1f}M robot-steps, "
                    f"{minutes:.1f} min, episodes with a contact lately {last:.2f}",
                    flush=True,
                )
            return True

        def skip_to(self, timesteps: int) -> None:
            """Start counting at ``timesteps`` robot-steps (a resumed run)."""
            self._next = (timesteps // every + 1) * every
            while self._next_line <= timesteps:
                self._next_line += total / 10

        def _on_training_end(self) -> None:
            if self._episodes:
                self._record()

        def _record(self) -> None:
            collided = [m["collided"] for m in self._episodes]
            dynamic = [m["collisions"]["dynamic"] > 0 for m in self._episodes]
            row = {
                "timesteps": float(self.num_timesteps),
                "mean_robot_return": float(np.mean(self._returns)) if self._returns else 0.0,
                "collision_rate": float(np.mean(collided)),
                "dynamic_collision_rate": float(np.mean(dynamic)),
                "episodes": float(len(self._episodes)),
            }
            self.rows.append(row)
            for key in ("mean_robot_return", "collision_rate", "dynamic_collision_rate"):
                self.logger.record(f"residual/{key}", row[key])
            self._returns, self._episodes = [], []

    return CurveCallback()


CURVE_WINDOW = 100
"""Environment episodes in the moving average of the training-curve picture."""


def _moving(values: list[float], weights: list[float], window: float) -> list[float]:
    """Weighted moving average of ``values`` over the last ``window`` units of ``weights``."""
    out = []
    for i in range(len(values)):
        total, acc, j = 0.0, 0.0, i
        while j >= 0 and total < window:
            total += weights[j]
            acc += values[j] * weights[j]
            j -= 1
        out.append(acc / total if total else float("nan"))
    return out


def write_curve(rows: list[dict[str, float]], out: Path, title: str) -> None:
    """``curve.csv`` (one row per record) and ``curve.png`` (moving averages) in ``out``."""
    if not rows:
        return
    with atomic_path(out / "curve.csv") as temporary, temporary.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["timesteps"] / 1e6 for r in rows]
    weights = [r["episodes"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    returns = [r["mean_robot_return"] for r in rows]
    ax1.plot(steps, returns, color="0.8", lw=0.6)
    ax1.plot(steps, _moving(returns, weights, CURVE_WINDOW), color="C0")
    ax1.set_xlabel("robot-steps (millions)")
    ax1.set_ylabel("return per robot-episode")
    for key, label, colour in (
        ("collision_rate", "any collision", "C3"),
        ("dynamic_collision_rate", "with a dynamic obstacle", "C1"),
    ):
        ax2.plot(steps, _moving([r[key] for r in rows], weights, CURVE_WINDOW), colour, label=label)
    ax2.set_xlabel("robot-steps (millions)")
    ax2.set_ylabel("episodes with a collision")
    ax2.set_ylim(0, 1.02)
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    episodes = int(sum(weights))
    window = (
        f"the last {CURVE_WINDOW} episodes"
        if episodes > CURVE_WINDOW
        else f"all {episodes} episodes so far"
    )
    fig.suptitle(f"{title}; stochastic policy, moving mean over {window}")
    fig.tight_layout()
    with atomic_path(out / "curve.png") as temporary:
        fig.savefig(temporary, dpi=110)
    plt.close(fig)


def machine() -> dict[str, Any]:
    """What ran it: platform, CPUs, Python and library versions."""
    import os

    import stable_baselines3
    import torch

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch_threads": torch.get_num_threads(),
    }


def cell_label(scene: str, options: dict[str, Any]) -> str:
    """``scene`` or ``scene@key=value,...``: a bench cell's name in tables and metadata."""
    if not options:
        return scene
    return scene + "@" + ",".join(f"{k}={v}" for k, v in options.items())


def bench_cells(
    cells: Sequence[tuple[str, dict[str, Any]]],
    policies: list[str],
    episodes: int,
    seed: int,
    workers: int,
    options: dict[str, Any],
    progress: bool = False,
) -> list[tuple[dict[str, Any], Any]]:
    """``policies`` on the same episodes of every cell (scene, options under ``options``):
    one :func:`orca_env.bench.run_bench` per distinct set of options, as ``[(options,
    BenchResult)]``; every row gets its ``cell`` (:func:`cell_label`)."""
    groups: dict[str, list[str]] = {}
    for scene, extra in cells:
        groups.setdefault(json.dumps(extra, sort_keys=True), []).append(scene)
    results = []
    for key, scenes in groups.items():
        extra = json.loads(key)
        result = run_bench(
            scenes,
            policies,
            episodes,
            seed=seed,
            workers=workers,
            options={**options, **extra},
            progress=progress,
        )
        for row in result.rows:
            row["cell"] = cell_label(row["scene"], extra)
        results.append((extra, result))
    return results


def _bench(
    args: argparse.Namespace,
    policies: list[str],
    episodes: int,
    seed: int,
    options: dict[str, Any],
) -> list[dict[str, Any]]:
    """Bench rows of ``policies`` (``--eval-workers`` processes) on ``args.scene``, or with
    ``--mixture`` on every cell of :data:`LEADERBOARD_CELLS` (each row's ``cell`` names it;
    ``options`` under each cell's own)."""
    progress = not args.no_progress
    if args.mixture is None:
        return bench(
            [args.scene], policies, episodes, seed=seed, workers=args.eval_workers,
            options=options, progress=progress,
        )  # fmt: skip
    results = bench_cells(
        LEADERBOARD_CELLS, policies, episodes, seed, args.eval_workers, options, progress
    )
    return [row for _, result in results for row in result.rows]


def selection_score(rows: Sequence[dict[str, Any]]) -> float:
    """A mixture's checkpoint score on its validation rows (one per cell; lower is better):
    the mean over the cells of the > 1 mm collision rate plus the share of episodes not
    completed in time, so a collision and a failed task weigh the same."""
    return float(np.mean([r["collision_rate_1mm"] + 1.0 - r["success_rate"] for r in rows]))


def select_checkpoint(
    args: argparse.Namespace,
    out: Path,
    metadata: dict[str, Any],
    options: dict[str, Any],
    start: float,
) -> Path:
    """Keep the candidate with the fewest validation collisions as ``OUT/model``.

    Only checkpoints this run wrote are candidates (their metadata has the run's ``run_id``):
    an earlier run's left in a reused ``OUT/checkpoints`` are not.

    Candidates: the checkpoints every ``--val-every`` robot-steps and the final model, each run
    on ``--val-episodes`` episodes of bench seed ``--val-seed`` (disjoint from the training and
    the evaluation episodes). Ranked by collision rate, then dynamic-collision rate, then
    collisions per robot-episode, then the share of robots stuck at truncation (a deadlocked
    candidate has no collision). With ``--mixture`` every candidate runs on every cell of
    :data:`LEADERBOARD_CELLS` and the lowest :func:`selection_score` wins. Writes
    ``OUT/validation.json``; returns the model's path.
    """
    from training.policy import model_paths

    saved = [
        (int(meta["timesteps"]), path) for path, meta in run_checkpoints(out, metadata["run_id"])
    ]
    every = max(1, round(args.val_every / args.checkpoint_every))
    candidates = dict(saved[every - 1 :: every])
    final = out / "model.zip"
    candidates[int(metadata["timesteps"])] = final
    policies = [f"residual:{zip_path}" for zip_path in candidates.values()]
    rows = _bench(args, policies, args.val_episodes, args.val_seed, options)
    by_policy = {p: [r for r in rows if r["policy"] == p] for p in policies}
    scores: dict[int, tuple[float, ...]]
    if args.mixture is None:
        scores = {
            steps: (
                r["collision_rate"],
                r["dynamic_collision_rate"],
                r["collisions_per_robot_episode"],
                r["stuck_rate"],
            )
            for steps, (r,) in zip(candidates, by_policy.values(), strict=True)
        }
    else:
        scores = {
            steps: (selection_score(cell_rows),)
            for steps, cell_rows in zip(candidates, by_policy.values(), strict=True)
        }
    best_steps = min(candidates, key=lambda steps: scores[steps])
    chosen = candidates[best_steps]
    print(format_markdown(rows))
    print(f"selected the model after {best_steps} robot-steps")
    if chosen != final:
        copy_atomic(final, out / "model_final.zip")
        copy_atomic(chosen, final)
    best_rows = by_policy[f"residual:{chosen}"]
    validation: dict[str, Any] = {"seed": args.val_seed, "episodes": args.val_episodes}
    if args.mixture is None:
        validation["collision_rate"] = best_rows[0]["collision_rate"]
        validation["candidates"] = {str(s): v[0] for s, v in scores.items()}
    else:
        validation["rule"] = (
            "lowest mean over the cells of the > 1 mm collision rate + (1 - success rate)"
        )
        validation["score"] = scores[best_steps][0]
        validation["cells"] = {
            r["cell"]: {
                "collision_rate_1mm": r["collision_rate_1mm"],
                "success_rate": r["success_rate"],
            }
            for r in best_rows
        }
        validation["candidates"] = {str(s): round(v[0], 6) for s, v in scores.items()}
    metadata = {
        **metadata,
        "selected_timesteps": best_steps,
        "validation": validation,
        "wall_time_with_selection_s": round(time.perf_counter() - start, 1),
    }
    write_atomic(model_paths(final)[1], json.dumps(metadata, indent=2) + "\n")
    write_atomic(out / "validation.json", json.dumps(rows, indent=2) + "\n")
    return final


RUN_FILE = "run.json"
"""``OUT/run.json``: the run's identity and command (what ``--resume`` continues)."""

RESUME_FLAGS = ("out", "resume", "no_progress", "progress_lines", "torch_threads", "eval_workers")
"""The arguments ``--resume`` takes from its own command line (the others are the run's)."""


def resume_arguments(
    parser: argparse.ArgumentParser, given: argparse.Namespace
) -> tuple[argparse.Namespace, dict[str, Any], Path, dict[str, Any]]:
    """What ``--resume --out OUT`` continues: the arguments recorded in ``OUT/run.json`` (with
    the output flags of :data:`RESUME_FLAGS` as given now), the run record, and the run's
    latest checkpoint with its metadata.

    Raises:
        SystemExit: no run in OUT, a flag given that is not an output flag, or no checkpoint of
            the run yet.
    """
    out = Path(given.out)
    try:
        run = json.loads((out / RUN_FILE).read_text())
    except FileNotFoundError:
        raise SystemExit(f"--resume: no run to resume in {out} ({RUN_FILE} not found)") from None
    defaults = parser.parse_args([])
    changed = [
        "--" + k.replace("_", "-")
        for k, v in vars(given).items()
        if k not in RESUME_FLAGS and v != getattr(defaults, k)
    ]
    if changed:
        raise SystemExit(
            f"--resume continues the run as it was started ({run['command']}): drop "
            f"{', '.join(changed)}"
        )
    args = parser.parse_args(run["argv"])
    for key in RESUME_FLAGS:
        setattr(args, key, getattr(given, key))
    found = run_checkpoints(out, run["run_id"])
    if not found:
        raise SystemExit(
            f"--resume: the run in {out} wrote no checkpoint yet: start it again without --resume"
        )
    path, metadata = found[-1]
    return args, run, path, metadata


def run_checkpoints(out: Path, run_id: str) -> list[tuple[Path, dict[str, Any]]]:
    """The checkpoints the run ``run_id`` wrote in ``OUT/checkpoints`` (their metadata says
    so), by step count: ``[(zip path, metadata)]``."""
    found = []
    for path in (out / "checkpoints").glob("residual_*_steps.zip"):
        sidecar = path.with_suffix(".json")
        try:
            metadata = json.loads(sidecar.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            continue
        if metadata.get("run_id") == run_id:
            found.append((int(path.stem.split("_")[1]), path, metadata))
    return [(path, metadata) for _, path, metadata in sorted(found, key=lambda f: f[0])]


def _checkpoint_callback(every: int, folder: Path, describe: Callable[[int], dict]) -> Any:
    """SB3's CheckpointCallback (every ``every`` calls, ``residual_N_steps.zip``) that writes
    each checkpoint with its metadata (``describe(N)``) through ``save_residual``, so that it
    loads as a residual and a run can resume from it."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    from training.policy import save_residual

    class RunCheckpoints(CheckpointCallback):
        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                path = Path(self._checkpoint_path(extension="zip"))
                save_residual(self.model, path, describe(self.num_timesteps))
            return True

    return RunCheckpoints(every, str(folder), name_prefix="residual")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    argv = list(sys.argv[1:] if argv is None else argv)
    resumed: tuple[Path, dict[str, Any]] | None = None
    if args.resume:
        args, run, checkpoint, checkpoint_metadata = resume_arguments(parser, args)
        argv = list(run["argv"])
        resumed = (checkpoint, checkpoint_metadata)
    if args.timesteps <= 0 or args.envs <= 0 or args.eval_episodes < 0:
        raise SystemExit("--timesteps and --envs must be > 0, --eval-episodes >= 0")
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    from training.policy import save_residual

    torch.set_num_threads(args.torch_threads)
    config = ResidualConfig(base=args.base, mode=args.mode, max_correction=args.max_correction)
    options: dict[str, Any] = {**scene_options(args), **observation_options(args)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m training.residual " + " ".join(shlex.quote(a) for a in argv)
    if resumed is None:
        run = {"run_id": uuid.uuid4().hex, "command": command, "argv": argv}
        write_atomic(out / RUN_FILE, json.dumps(run, indent=2) + "\n")
    eval_seeds = {episode_seed(args.eval_seed, k) for k in range(args.eval_episodes)}
    val_seeds = {episode_seed(args.val_seed, k) for k in range(args.val_episodes)}
    if eval_seeds & val_seeds:
        raise SystemExit("--val-seed and --eval-seed give overlapping episodes: pick another")
    test_seeds = held_out_seeds()
    excluded = eval_seeds | val_seeds | test_seeds
    streams: dict[int | None, Callable[[int], int]] = {}

    def stream(component: int | None) -> Callable[[int], int]:
        if component not in streams:
            streams[component] = training_seeds(args.seed, excluded, component)
        return streams[component]

    # A resumed run's episodes go on where the checkpoint's stopped (the next unplayed seeds).
    before: Any = 0 if resumed is None else resumed[1]["training_episodes"]
    if args.mixture is None:
        seeds: Any = lambda c: stream(None)(c + before)  # noqa: E731
    else:
        if resumed is not None:
            before = resumed[1]["training_episodes_per_component"]
        seeds = lambda i, c: stream(i)(c + (before[i] if before else 0))  # noqa: E731
    venv = make_vec_env(args, config, options, seeds)
    if resumed is None:
        model = make_model(args, venv, out / "tb")
        prior_wall, prior_curve = 0.0, []
    else:
        model = load_model(args, resumed[0], venv, out / "tb")
        prior_wall, prior_curve = resumed[1]["wall_time_s"], resumed[1].get("curve", [])
        print(f"resuming {run['command']} from {resumed[0]} ({model.num_timesteps} robot-steps)")
    slots = venv.num_envs
    label = f"seed {args.seed}" if args.progress_lines else None
    curve = _curve_callback(max(slots * args.n_steps, 10_000), label, args.timesteps)
    curve.rows.extend(prior_curve)
    curve.skip_to(model.num_timesteps)
    start = time.perf_counter()

    def describe(timesteps: int) -> dict[str, Any]:
        wall = prior_wall + time.perf_counter() - start
        return run_metadata(args, config, options, venv, run, timesteps, before, wall)

    checkpoints = _checkpoint_callback(
        max(args.checkpoint_every // slots, 1),
        out / "checkpoints",
        lambda steps: {**describe(steps), "curve": curve.rows},
    )
    if args.mixture is None:
        where = f"{args.scene}: {args.envs} environments x {venv.robots} robots"
    else:
        parts = len(venv.mixture.components)
        where = f"mixture {venv.mixture.name}: {parts} components"
    print(
        f"training {args.algo} on {where} = {slots} slots, {args.timesteps} robot-steps, "
        f"base {config.base}, mode {config.mode}"
    )
    try:
        model.learn(
            args.timesteps - model.num_timesteps,
            callback=CallbackList([curve, checkpoints]),
            progress_bar=not (args.no_progress or args.progress_lines),
            tb_log_name=args.algo,
            reset_num_timesteps=resumed is None,
        )
    except KeyboardInterrupt:
        kept = run_checkpoints(out, run["run_id"])
        where = f"the last checkpoint is {kept[-1][0]}" if kept else "no checkpoint yet"
        raise SystemExit(
            f"interrupted after {model.num_timesteps} robot-steps; {where}: continue with "
            f"python -m training.residual --resume --out {shlex.quote(str(out))}"
        ) from None
    metadata = describe(int(model.num_timesteps))
    if args.mixture is None:
        used = {stream(None)(c) for c in range(metadata["training_episodes"])}
    else:
        counts = metadata["training_episodes_per_component"]
        used = {stream(i)(c) for i, count in enumerate(counts) for c in range(count)}
    metadata |= {
        "disjoint_from_eval": not used & eval_seeds,
        "disjoint_from_validation": not used & val_seeds,
        "disjoint_from_test": not used & test_seeds,
        "machine": machine(),
    }
    if resumed is not None:
        metadata["resumed_from_timesteps"] = int(resumed[1]["timesteps"])
    path = save_residual(model, out / "model", metadata)
    venv.close()
    world = args.scene if args.mixture is None else f"mixture {venv.mixture.name}"
    write_curve(curve.rows, out, f"{args.algo} residual on {world} ({config.mode} mode)")
    episodes = metadata["training_episodes"]
    print(f"trained in {metadata['wall_time_s'] / 60:.1f} min ({episodes} episodes); wrote {path}")
    if args.val_episodes:
        path = select_checkpoint(args, out, metadata, options, start)
    if args.eval_episodes:
        policies = [f"residual:{path}", *EVAL_BASELINES]
        rows = _bench(args, policies, args.eval_episodes, args.eval_seed, options)
        table = format_markdown(rows)
        print(table)
        write_atomic(out / "eval.json", json.dumps(rows, indent=2) + "\n")
        write_atomic(out / "eval.md", table + "\n")
    return 0


def run_metadata(
    args: argparse.Namespace,
    config: ResidualConfig,
    options: dict[str, Any],
    venv: Any,
    run: dict[str, Any],
    timesteps: int,
    before: int | list[int],
    wall: float,
) -> dict[str, Any]:
    """What a model (or a checkpoint) of the run says of itself after ``timesteps``
    robot-steps: ``before`` training episodes (per component with ``--mixture``) were played
    before this process started (a resumed run), ``wall`` s of training so far."""
    per_component: list[int] | None = None
    if isinstance(before, int) and args.mixture is None:
        episodes = before + venv.episodes_started
    else:
        offsets = before if isinstance(before, list) else [0] * len(venv.parts)
        parts = zip(offsets, venv.parts, strict=True)
        per_component = [o + part.episodes_started for o, part in parts]
        episodes = sum(per_component)
    return {
        "algo": args.algo,
        "vec_env": args.vec_env,
        "reward": asdict(reward_weights(args.reward)),
        "envs": args.envs,
        "residual": {
            "base": config.base,
            "mode": config.mode,
            "max_correction": config.max_correction,
        },
        "scene": args.scene if args.mixture is None else f"mixture:{venv.mixture.name}",
        "options": options,
        "mixture": None if args.mixture is None else venv.mixture.as_dict(),
        "command": run["command"],
        "run_id": run["run_id"],
        "seed": args.seed,
        "timesteps": int(timesteps),
        "training_episodes": episodes,
        "training_episodes_per_component": per_component,
        "training_episode_seeds": (
            f"training_seed({args.seed}, c), c = 0 .. (eval's skipped)"
            if args.mixture is None
            else f"training_seed({args.seed}, c, i) for component i, c = 0 .. (held-out skipped)"
        ),
        "eval_seed": args.eval_seed,
        "wall_time_s": round(wall, 1),
    }


def load_model(args: argparse.Namespace, path: Path, venv: Any, tb_dir: Path) -> Any:
    """The checkpoint at ``path`` (weights, optimizer state, step count) on ``venv``."""
    from stable_baselines3 import PPO, SAC

    algo = PPO if args.algo == "ppo" else SAC
    return algo.load(path, env=venv, device="cpu", tensorboard_log=str(tb_dir))


if __name__ == "__main__":
    raise SystemExit(main())
