"""Residual models on the cases where scripted ORCA fails, over several training seeds.

    python -m training.study --case erratic_fast --seeds 0 1 2 --out runs/study

For a case (:data:`CASES`: a scene, its options, the base the residual sits on, the training
length), every seed is trained by :mod:`training.residual` (validation on episodes of its own
seed picks each run's checkpoint). The model of the median seed on ``--select-episodes``
validation episodes (bench seed ``--val-seed``; by collision rate, then its 1 mm rate) is the
case's model. Then every seed's model and the base are evaluated on the same ``--eval-episodes``
test episodes (bench seed ``--eval-seed``, the test seed, disjoint from training and
validation), each seed compared with the base on those episodes, paired
(:func:`orca_env.compare.compare_cells`). The chosen model is also evaluated on the scenes it
was not trained on, at the robots' own speed (:data:`GENERALISATION_SCENES`), beside its
base. Written to ``OUT/CASE/``: each seed's run folder, ``study.json`` (every row, each seed's
figures, the spread, the chosen seed, the commands, wall times, machine) and ``study.md`` (the
tables). ``--ship`` copies the chosen model
and its metadata to ``training/models/CASE_residual.*``.

The targets (docs/training.md, "Residual learning where scripted ORCA fails"): on the case's
test episodes, a rate of overlaps deeper than 1 mm below the base's (exact McNemar p below
:data:`SIGNIFICANCE`), and a mean completion time within :data:`COMPLETION_SLACK` of the
base's.
"""

from __future__ import annotations

import argparse
import json
import shlex
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from orca_env.bench import TEST_SEED, VALIDATION_SEED, bench, run_bench
from orca_env.compare import compare_cells, format_p
from orca_env.files import atomic_path, copy_atomic, write_atomic
from training.residual import machine
from training.residual import main as train

COMPLETION_SLACK = 0.10
"""The learned policy's mean completion time may exceed its base's by this fraction at most."""
SIGNIFICANCE = 0.05
"""A model beats its base when its 1 mm collision rate is lower with a McNemar p below this."""
GENERALISATION_SCENES = ("scene1", "scene3", "crossing", "random")
"""Scenes a case's model is evaluated on besides its own (at the robots' own speed)."""
MODELS = Path(__file__).resolve().parent / "models"
"""Where ``--ship`` puts the chosen models."""


@dataclass(frozen=True)
class Case:
    """One training target: where the residual learns and on what base.

    Attributes:
        scene: the scene name.
        options: its scene options (e.g. ``{"obstacle_speed": 1.41}``).
        base: the policy spec under the residual (the best fair scripted baseline there).
        timesteps: robot-steps per training run.
        why: one line for the tables.
        mixture: a mixture name (``training.mixture.MIXTURES``): trained on every world of it,
            validated and tested on every cell of ``training.residual.LEADERBOARD_CELLS``
            (``scene`` and ``options`` are then unused).
        mode: the residual's mode (``direct``: the end-to-end learner).
        extra: more flags of ``training.residual`` (e.g. ``--max-correction 1``).
    """

    scene: str
    options: dict[str, Any] = field(default_factory=dict)
    base: str = "orca_cvkf"
    timesteps: int = 12_000_000
    why: str = ""
    mixture: str | None = None
    mode: str = "output"
    extra: tuple[str, ...] = ()


CASES: dict[str, Case] = {
    "erratic_fast": Case(
        "scene3_erratic",
        {"obstacle_speed": 1.41},
        why="obstacles at 1.5x the robots' speed that turn beside them: orca_cvkf collides in "
        "84 % of episodes",
    ),
    "generalist": Case(
        "mixture",
        mixture="generalist",
        timesteps=10_000_000,
        mode="preferred",
        why="one residual for every leaderboard scene, trained on the generalist mixture "
        "(preferred mode: better than output mode on validation)",
    ),
    "generalist_bounded": Case(
        "mixture",
        mixture="generalist",
        timesteps=2_000_000,
        mode="preferred",
        extra=("--max-correction", "0.15", "--reward", "closeness=0.02", "time=0.1"),
        why="the generalist with a smaller correction (0.15 of max speed per axis), less "
        "reward for keeping away (closeness 0.02) and more for arriving (time 0.1), 2 M steps: "
        "chosen on validation among six variants",
    ),
    "generalist_no_crossing": Case(
        "mixture",
        mixture="generalist_no_crossing",
        timesteps=10_000_000,
        mode="preferred",
        why="the generalist's recipe without crossing in training (generalisation to it)",
    ),
    "end_to_end": Case(
        "mixture",
        mixture="generalist",
        timesteps=10_000_000,
        mode="direct",
        extra=("--max-correction", "1", "--reward", "correction=0"),
        why="the same PPO, observation, mixture and budget acting without a base",
    ),
    "erratic": Case(
        "scene3_erratic",
        why="obstacles that turn beside the robots, at the robots' speed: orca_cvkf 5 %",
    ),
    "circle": Case(
        "circle",
        {"noise_std": 0.0, "max_cycles": 400},
        base="orca:perturbation=0",
        timesteps=3_000_000,
        why="ORCA's symmetric deadlock: the antipodal swap without noise or perturbation "
        "(every episode the same)",
    ),
}
"""The cases (docs/training.md): name -> :class:`Case`."""


def _flags(options: dict[str, Any]) -> list[str]:
    """Scene options as the command-line flags of :mod:`training.residual`."""
    from orca_env.scenes.options import SCENE_OPTION_TABLE

    by_name = {row.name: row.flag for row in SCENE_OPTION_TABLE}
    out: list[str] = []
    for name, value in options.items():
        out += [by_name[name], str(value)]
    return out


def train_seed(case: Case, seed: int, out: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Train one seed of ``case`` into ``out`` (``training.residual``); its model.json."""
    where = ["--scene", case.scene, *_flags(case.options)]
    if case.mixture is not None:
        where = ["--mixture", case.mixture]
    argv = [
        *where,
        "--base",
        case.base,
        "--mode",
        case.mode,
        *case.extra,
        "--timesteps",
        str(args.timesteps or case.timesteps),
        "--envs",
        str(args.envs),
        "--seed",
        str(seed),
        "--eval-episodes",
        "0",
        "--eval-seed",
        str(args.eval_seed),
        "--val-episodes",
        str(args.val_episodes),
        "--val-seed",
        str(args.val_seed),
        "--val-every",
        str(args.val_every),
        "--checkpoint-every",
        str(args.val_every),
        "--eval-workers",
        str(args.workers),
        "--out",
        str(out),
        "--no-progress",
        "--progress-lines",
    ]
    train(argv)
    metadata: dict[str, Any] = json.loads((out / "model.json").read_text())
    metadata["command"] = "python -m training.residual " + " ".join(shlex.quote(a) for a in argv)
    return metadata


def seed_figures(
    row: dict[str, Any], base: dict[str, Any], paired: dict[str, Any]
) -> dict[str, Any]:
    """One model's test figures against its base's: rates, intervals, completion ratio, the
    paired comparison (``paired``, an entry of :func:`orca_env.compare.compare_cells`'s
    ``comparisons``) and whether the targets are met."""
    time_ratio = (
        row["mean_completion_time"] / base["mean_completion_time"]
        if row["mean_completion_time"] and base["mean_completion_time"]
        else None
    )
    deep = paired["collision_1mm"]
    return {
        "collision_rate": row["collision_rate"],
        "collision_rate_ci95": row["collision_rate_ci95"],
        "collision_rate_1mm": row["collision_rate_1mm"],
        "collision_rate_1mm_ci95": row["collision_rate_1mm_ci95"],
        "success_rate": row["success_rate"],
        "mean_completion_time": row["mean_completion_time"],
        "completion_ratio_to_base": time_ratio,
        "paired": paired,
        "beats_base_1mm": deep["difference"] < 0 and deep["mcnemar_p"] < SIGNIFICANCE,
        "within_completion_slack": time_ratio is not None and time_ratio <= 1 + COMPLETION_SLACK,
    }


def median_seed(figures: dict[int, dict[str, Any]]) -> int:
    """The seed whose model is the median by collision rate (then the 1 mm rate)."""
    ranked = sorted(
        figures, key=lambda s: (figures[s]["collision_rate"], figures[s]["collision_rate_1mm"])
    )
    return ranked[(len(ranked) - 1) // 2]


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _rate(row: dict[str, Any], key: str) -> str:
    low, high = row[f"{key}_ci95"]
    return f"{row[key]:.3f} [{low:.3f}, {high:.3f}]"


def format_study(study: dict[str, Any]) -> str:
    """The markdown tables of a study: every seed's model beside the base on the case's
    episodes (targets marked), then the chosen model on the other scenes beside its base."""
    base = study["base"]
    lines = [
        "| model | validation > 1 mm | collision rate [95 % CI] | > 1 mm [95 % CI] | "
        "> 1 mm vs base (points) [95 % CI], McNemar p | success | mean completion (s) "
        "| completion / base | beats the base | training wall time (s) |",
        "|---|---:|---|---|---|---:|---:|---:|---|---:|",
    ]
    for seed in study["seeds"]:
        f = study["per_seed"][str(seed)]
        ratio = f["completion_ratio_to_base"]
        verdict = "yes" if f["beats_base_1mm"] else "no"
        if f["beats_base_1mm"] and not f["within_completion_slack"]:
            verdict = "no (too slow)"
        deep = f["paired"]["collision_1mm"]
        low, high = deep["ci95"]
        chosen = " (chosen: median on validation)" if seed == study["chosen_seed"] else ""
        lines.append(
            f"| seed {seed}{chosen} | {study['selection'][str(seed)]['collision_rate_1mm']:.3f} | "
            f"{_rate(f, 'collision_rate')} | {_rate(f, 'collision_rate_1mm')} | "
            f"{100 * deep['difference']:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}], "
            f"p {format_p(deep['mcnemar_p'])} | {f['success_rate']:.3f} | "
            f"{_seconds(f['mean_completion_time'])} | {'-' if ratio is None else f'{ratio:.3f}'} | "
            f"{verdict} | {f['wall_time_s']} |"
        )
    lines.append(
        f"| base `{study['base_spec']}` | - | {_rate(base, 'collision_rate')} | "
        f"{_rate(base, 'collision_rate_1mm')} | - | {base['success_rate']:.3f} | "
        f"{_seconds(base['mean_completion_time'])} | 1.000 | - | - |"
    )
    lines += [
        "",
        "| scene | policy | collision rate [95 % CI] | > 1 mm [95 % CI] | success | "
        "mean completion (s) | stuck |",
        "|---|---|---|---|---:|---:|---:|",
    ]
    for row in study["generalisation"]:
        policy = "learned" if row["policy"].startswith("residual:") else f"`{row['policy']}`"
        lines.append(
            f"| {row['scene']} | {policy} | {_rate(row, 'collision_rate')} | "
            f"{_rate(row, 'collision_rate_1mm')} | {row['success_rate']:.3f} | "
            f"{_seconds(row['mean_completion_time'])} | {row['stuck_rate']:.3f} |"
        )
    return "\n".join(lines)


def plot_validation(runs: dict[int, dict[str, Any]], path: Path, title: str) -> None:
    """Each seed's validation collision rate against its robot-steps (the candidates its run
    ranked), one line per seed, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for seed, metadata in runs.items():
        candidates = metadata.get("validation", {}).get("candidates", {})
        points = sorted((int(steps), rate) for steps, rate in candidates.items())
        if points:
            ax.plot(
                [p[0] / 1e6 for p in points], [p[1] for p in points], "o-", label=f"seed {seed}"
            )
    ax.set_xlabel("robot-steps (millions)")
    mixture = any(m.get("mixture") for m in runs.values())
    ax.set_ylabel("validation score (lower is better)" if mixture else "validation collision rate")
    if not mixture:
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    ax.set_title(title, fontsize=8)
    with atomic_path(path) as temporary:
        fig.savefig(temporary, bbox_inches="tight", dpi=120)
    plt.close(fig)


SCRIPTED_GRID: tuple[str, ...] = (
    "orca",
    "orca:margin=0.02",
    "orca:margin=0.05",
    "orca:margin=0.1",
    "orca:margin=0.15",
    "orca:dynamic_share=1.0",
    "orca_kf",
    "orca_cvkf",
    "orca_cvkf:margin=0.02",
    "orca_cvkf:margin=0.05",
    "orca_cvkf:margin=0.1",
    "orca_cvkf:margin=0.15",
    "orca_cvkf:filter=none",
    "orca_cvkf:accel_std_dynamic=2",
    "orca_cvkf:accel_std_dynamic=8",
    "orca_cvkf:dynamic_share=0.5",
)
"""The scripted variants a learned policy is measured against in every cell (LEADERBOARD.md,
"Learned policies"): a fixed margin of 0 to 0.15 m on ``orca`` and on ``orca_cvkf`` (whose own
margin of two position standard deviations it adds to), the paper's full responsibility
against obstacles on ``orca`` and ORCA's half on ``orca_cvkf`` (``dynamic_share``), a tighter
and a looser obstacle motion model (``accel_std_dynamic`` 2 and 8 m/s², default 4), the margin
without the filter (``filter=none``), and ``orca_kf``. The base is chosen among them on the
validation seed."""

NEVER_WORSE_SLACK = 0.05
"""A generalist is not worse than its base in a cell when its mean completion time is at most
this fraction longer (and neither its > 1 mm rate higher nor its success lower at p < 0.05)."""
BETTER_P = 0.01
"""A generalist is better than its base in a cell at a paired p below this (collisions at
> 1 mm or success by McNemar, completion time by Wilcoxon) in the better direction."""


def cell_verdict(paired: dict[str, Any]) -> dict[str, Any]:
    """Against the base in one cell (an entry of ``compare_cells``'s ``comparisons``): whether
    it is worse (and how), better (and how), by the rules of :data:`NEVER_WORSE_SLACK` and
    :data:`BETTER_P`."""
    deep, success, time_ = paired["collision_1mm"], paired["success"], paired["completion_time"]
    worse, better = [], []
    if deep["difference"] > 0 and deep["mcnemar_p"] < SIGNIFICANCE:
        worse.append("collisions")
    if success["difference"] < 0 and success["mcnemar_p"] < SIGNIFICANCE:
        worse.append("success")
    relative = time_.get("relative")
    if relative is not None and relative > NEVER_WORSE_SLACK:
        worse.append("time")
    if deep["difference"] < 0 and deep["mcnemar_p"] < BETTER_P:
        better.append("collisions")
    if success["difference"] > 0 and success["mcnemar_p"] < BETTER_P:
        better.append("success")
    wilcoxon = time_.get("wilcoxon_p")
    if relative is not None and relative < 0 and wilcoxon is not None and wilcoxon < BETTER_P:
        better.append("time")
    return {"worse": worse, "better": better}


def mixture_study(
    args: argparse.Namespace, case: Case, out: Path, runs: dict[int, dict[str, Any]]
) -> dict[str, Any]:
    """A mixture case's selection and test figures: every seed's model on every cell of
    ``LEADERBOARD_CELLS``; the median seed by the validation score
    (``training.residual.selection_score``); on the test episodes, each seed against the base,
    paired, cell by cell (:func:`cell_verdict`)."""
    from training.residual import LEADERBOARD_CELLS, bench_cells, selection_score

    models = {seed: f"residual:{out / f'seed{seed}' / 'model'}" for seed in args.seeds}
    selection_results = bench_cells(
        LEADERBOARD_CELLS, list(models.values()), args.select_episodes, args.val_seed,
        args.workers, {},
    )  # fmt: skip
    rows = [row for _, result in selection_results for row in result.rows]
    selection: dict[int, dict[str, Any]] = {}
    for seed, model in models.items():
        mine = [r for r in rows if r["policy"] == model]
        selection[seed] = {
            "score": selection_score(mine),
            "cells": {
                r["cell"]: {k: r[k] for k in ("collision_rate_1mm", "success_rate")} for r in mine
            },
        }
    ranked = sorted(args.seeds, key=lambda s: selection[s]["score"])
    chosen = ranked[(len(ranked) - 1) // 2]
    per_seed: dict[str, Any] = {str(s): {"cells": {}} for s in args.seeds}
    test_rows: list[dict[str, Any]] = []
    if args.eval_episodes:
        policies = [case.base, *models.values()]
        for _, result in bench_cells(
            LEADERBOARD_CELLS, policies, args.eval_episodes, args.eval_seed, args.workers, {}
        ):
            test_rows += result.rows
            for scene in dict.fromkeys(row["scene"] for row in result.rows):
                cell = next(r["cell"] for r in result.rows if r["scene"] == scene)
                paired = compare_cells(result.cells, scene, policies, seed=args.eval_seed)
                for seed, entry in zip(args.seeds, paired["comparisons"], strict=True):
                    row = next(
                        r
                        for r in result.rows
                        if r["scene"] == scene and r["policy"] == models[seed]
                    )
                    per_seed[str(seed)]["cells"][cell] = {
                        "collision_rate_1mm": row["collision_rate_1mm"],
                        "success_rate": row["success_rate"],
                        "mean_completion_time": row["mean_completion_time"],
                        "stuck_rate": row["stuck_rate"],
                        "collision_1mm_difference": entry["collision_1mm"]["difference"],
                        "collision_1mm_p": entry["collision_1mm"]["mcnemar_p"],
                        "success_difference": entry["success"]["difference"],
                        "success_p": entry["success"]["mcnemar_p"],
                        "completion_relative": entry["completion_time"].get("relative"),
                        **cell_verdict(entry),
                    }
        for seed in args.seeds:
            cells = per_seed[str(seed)]["cells"]
            per_seed[str(seed)]["never_worse"] = not any(c["worse"] for c in cells.values())
            per_seed[str(seed)]["better_cells"] = [k for k, c in cells.items() if c["better"]]
    for seed in args.seeds:
        per_seed[str(seed)]["wall_time_s"] = runs[seed].get(
            "wall_time_with_selection_s", runs[seed].get("wall_time_s")
        )
    scores = [float(selection[s]["score"]) for s in args.seeds]
    return {
        "seeds": args.seeds,
        "selection": {str(s): selection[s] for s in args.seeds},
        "selection_rule": "median seed by the validation score: mean over the cells of the "
        "> 1 mm collision rate + (1 - success rate)",
        "spread": {"min": min(scores), "max": max(scores)},
        "chosen_seed": chosen,
        "per_seed": per_seed,
        "rows": test_rows,
        "selection_rows": rows,
    }


def format_mixture_study(study: dict[str, Any]) -> str:
    """The markdown table of a mixture study: per seed its validation score and, on the test
    episodes, the cells where it is worse or better than the base."""
    lines = [
        "| model | validation score | test: cells worse than the base | test: cells better "
        "(p < 0.01) | training wall time (s) |",
        "|---|---:|---|---|---:|",
    ]
    for seed in study["seeds"]:
        f = study["per_seed"][str(seed)]
        chosen = " (chosen: median on validation)" if seed == study["chosen_seed"] else ""
        cells = f["cells"]
        worse = ", ".join(f"{k} ({'/'.join(c['worse'])})" for k, c in cells.items() if c["worse"])
        better = ", ".join(
            f"{k} ({'/'.join(c['better'])})" for k, c in cells.items() if c["better"]
        )
        lines.append(
            f"| seed {seed}{chosen} | {study['selection'][str(seed)]['score']:.4f} | "
            f"{worse or ('none' if cells else '-')} | {better or ('none' if cells else '-')} | "
            f"{f['wall_time_s']} |"
        )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m training.study", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--case", choices=sorted(CASES), required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    parser.add_argument("--timesteps", type=int, default=0, help="robot-steps (0: the case's)")
    parser.add_argument("--envs", type=int, default=32, help="copies of the scene (default 32)")
    parser.add_argument("--eval-episodes", type=int, default=200, help="default 200")
    parser.add_argument(
        "--eval-seed", type=int, default=TEST_SEED, help="bench seed of the evaluation (test)"
    )
    parser.add_argument("--val-episodes", type=int, default=50, help="per candidate checkpoint")
    parser.add_argument(
        "--val-seed",
        type=int,
        default=VALIDATION_SEED,
        help="bench seed of the validation (checkpoints)",
    )
    parser.add_argument("--val-every", type=int, default=2_000_000, help="robot-steps")
    parser.add_argument(
        "--select-episodes",
        type=int,
        default=200,
        help="validation episodes on which the shipped seed is chosen (default 200)",
    )
    parser.add_argument("--workers", type=int, default=2, help="evaluation processes")
    parser.add_argument("--jobs", type=int, default=1, help="seeds trained at once (default 1)")
    parser.add_argument("--skip-training", action="store_true", help="evaluate existing runs")
    parser.add_argument(
        "--ship", action="store_true", help="copy the chosen model to training/models"
    )
    parser.add_argument("--out", default="runs/study", help="output folder")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    import sys

    args = build_parser().parse_args(argv)
    argv = list(sys.argv[1:] if argv is None else argv)
    case = CASES[args.case]
    out = Path(args.out) / args.case
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[int, dict[str, Any]] = {}
    if args.skip_training:
        for seed in args.seeds:
            runs[seed] = json.loads((out / f"seed{seed}" / "model.json").read_text())
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {
                seed: pool.submit(train_seed, case, seed, out / f"seed{seed}", args)
                for seed in args.seeds
            }
            runs = {seed: future.result() for seed, future in futures.items()}
    if case.mixture is not None:
        start = time.perf_counter()
        study = {
            "case": args.case,
            **asdict(case),
            "command": "python -m training.study " + " ".join(shlex.quote(a) for a in argv),
            **mixture_study(args, case, out, runs),
            "selection_seed": args.val_seed,
            "selection_episodes": args.select_episodes,
            "test_seed": args.eval_seed,
            "evaluation_wall_time_s": round(time.perf_counter() - start, 1),
            "machine": machine(),
            "training_commands": {str(s): runs[s]["command"] for s in args.seeds},
        }
        table = format_mixture_study(study)
        return _finish(args, out, runs, study, table, study["chosen_seed"], case)
    models = {seed: f"residual:{out / f'seed{seed}' / 'model'}" for seed in args.seeds}
    start = time.perf_counter()
    selection_rows = bench(
        [case.scene],
        list(models.values()),
        args.select_episodes,
        seed=args.val_seed,
        workers=args.workers,
        options=case.options,
        progress=False,
    )
    selection = {
        seed: {k: row[k] for k in ("collision_rate", "collision_rate_1mm", "success_rate")}
        for seed, row in zip(args.seeds, selection_rows, strict=True)
    }
    chosen = median_seed(selection)
    result = run_bench(
        [case.scene],
        [*models.values(), case.base],
        args.eval_episodes,
        seed=args.eval_seed,
        workers=args.workers,
        options=case.options,
        progress=False,
    )
    rows = result.rows
    base_row = rows[-1]
    paired = compare_cells(
        result.cells, case.scene, [case.base, *models.values()], seed=args.eval_seed
    )["comparisons"]
    figures = {
        seed: seed_figures(row, base_row, pair)
        for seed, row, pair in zip(args.seeds, rows, paired, strict=False)
    }
    general = bench(
        list(GENERALISATION_SCENES),
        [models[chosen], case.base],
        args.eval_episodes,
        seed=args.eval_seed,
        workers=args.workers,
        progress=False,
    )
    rates = [f["collision_rate"] for f in figures.values()]
    study = {
        "case": args.case,
        **asdict(case),
        "command": "python -m training.study " + " ".join(shlex.quote(a) for a in argv),
        "seeds": args.seeds,
        "per_seed": {
            str(s): {
                **figures[s],
                "wall_time_s": runs[s].get(
                    "wall_time_with_selection_s", runs[s].get("wall_time_s")
                ),
            }
            for s in args.seeds
        },
        "spread": {"min": min(rates), "max": max(rates)},
        "selection": {str(s): selection[s] for s in args.seeds},
        "selection_seed": args.val_seed,
        "selection_episodes": args.select_episodes,
        "chosen_seed": chosen,
        "test_seed": args.eval_seed,
        "base": base_row,
        "base_spec": case.base,
        "rows": rows,
        "generalisation": general,
        "evaluation_wall_time_s": round(time.perf_counter() - start, 1),
        "machine": machine(),
        "training_commands": {str(s): runs[s]["command"] for s in args.seeds},
    }
    print(f"chosen seed {chosen}: {json.dumps(figures[chosen])}")
    return _finish(args, out, runs, study, format_study(study), chosen, case)


def _finish(
    args: argparse.Namespace,
    out: Path,
    runs: dict[int, dict[str, Any]],
    study: dict[str, Any],
    table: str,
    chosen: int,
    case: Case,
) -> int:
    """Write ``study.json``, ``study.md`` and the validation picture; with ``--ship`` copy the
    chosen model and its metadata (with the study's figures) to ``training/models``."""
    write_atomic(out / "study.json", json.dumps(study, indent=2) + "\n")
    plot_validation(runs, out / "validation_curves.png", f"{args.case}: {case.why}")
    write_atomic(out / "study.md", table + "\n")
    print(table)
    if args.ship:
        MODELS.mkdir(exist_ok=True)
        target = MODELS / f"{args.case}_residual"
        copy_atomic(out / f"seed{chosen}" / "model.zip", target.with_suffix(".zip"))
        keys = ("case", "command", "seeds", "selection_seed", "selection", "chosen_seed",
                "test_seed", "per_seed", "spread")  # fmt: skip
        metadata = {**runs[chosen], "study": {k: study[k] for k in keys if k in study}}
        write_atomic(target.with_suffix(".json"), json.dumps(metadata, indent=2) + "\n")
        print(f"wrote {target}.zip and .json")
        if case.mixture is not None:  # every seed too, for the spread
            (MODELS / args.case).mkdir(exist_ok=True)
            for seed in args.seeds:
                for suffix in (".zip", ".json"):
                    copy_atomic(
                        out / f"seed{seed}" / f"model{suffix}",
                        MODELS / args.case / f"seed{seed}{suffix}",
                    )
            print(f"wrote every seed's model to {MODELS / args.case}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
