"""Episodes of scenes under policies, and their aggregation into benchmark rows.

Episode seeds derive from the bench seed S and the episode index k only (``SeedSequence([S,
k])``), so every policy meets the same episodes (a paired comparison) and the rows do not depend
on how many worker processes ran them: results are put back in submission order.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.registry import make_policy, reads_true_state, with_policy_options
from baselines.rollout import run_episode as rollout
from orca_env.env.metrics import row_values
from orca_env.env.metrics import wilson_interval as wilson_interval  # re-exported
from orca_env.env.parallel import parallel_env
from orca_env.reporting import format_markdown as format_markdown  # re-exported
from orca_env.scenes import load_scene
from orca_env.scenes.options import SCENE_OPTIONS  # the environment options a bench may set


def episode_seed(seed: int, episode: int) -> int:
    """The seed of episode ``episode`` of a bench seeded with ``seed``."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run: scene, policy and options by name, so it pickles to a worker.

    ``policy`` is a policy spec: ``NAME`` or ``NAME:key=value[,key=value...]`` (see
    :mod:`baselines.registry`), e.g. ``orca:margin=0.05``.
    """

    scene: str
    policy: str
    seed: int
    options: dict[str, Any] = field(default_factory=dict)


def run_episode(job: EpisodeJob, record: bool = False) -> dict[str, Any]:
    """Run one episode to its end; returns the env's episode metrics plus ``seed``, ``robots``.

    The policy is built from the job's spec (its options go to the constructor). With
    ``record`` the result also holds the env (key ``"env"``) for plots and recordings.
    """
    env = parallel_env(job.scene, **job.options)
    metrics = rollout(env, make_policy(job.policy), seed=job.seed)
    metrics["seed"] = job.seed
    metrics["robots"] = env.scene.num_robots
    metrics["max_speed"] = env.scene.max_speed
    if record:
        metrics["env"] = env
    else:
        env.close()
    return metrics


def summarize(scene: str, policy: str, episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """One benchmark row from a scene x policy pair's episode metrics.

    Keys: ``scene``, ``policy``, ``fair`` (False for policies that read the true state), then
    the row values of :func:`orca_env.env.metrics.row_values`: every key of the row, in order,
    is in ``orca_env.env.metrics.ROW_VALUES``, and its unit, meaning and aggregation over the
    episodes in ``METRIC_TABLE`` (docs/benchmark.md, the JSON rows). Every value is finite or
    None, so rows are strict JSON.

    Raises:
        ValueError: no episodes.
    """
    if not episodes:
        raise ValueError(f"summarize {scene!r} x {policy!r}: no episodes to summarize")
    return {
        "scene": scene,
        "policy": policy,
        "fair": not reads_true_state(policy),  # the class flag; nothing is built
        **row_values(episodes),
    }


def bench(
    scenes: Sequence[str],
    policies: Sequence[str],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    options: dict[str, Any] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every scene x policy pair over ``episodes`` episodes; one row per pair (see summarize).

    ``policies`` are specs (``NAME`` or ``NAME:key=value[,...]``); a row's ``policy`` is the
    whole spec, so two variants of one policy are two rows.

    Raises:
        ValueError: ``episodes`` or ``workers`` below 1, a negative ``seed``, an unknown scene
            or policy, a malformed spec or an option the policy does not take, before any
            episode runs.
    """
    check_counts(episodes=episodes, workers=workers, seed=seed)
    opts = dict(options or {})
    for spec in policies:
        make_policy(spec)  # unknown names and bad options fail here, before any work
    for name in scenes:
        load_scene(name, **{k: v for k, v in opts.items() if k in SCENE_OPTIONS})
    jobs = [
        EpisodeJob(s, p, episode_seed(seed, k), opts)
        for s in scenes
        for p in policies
        for k in range(episodes)
    ]
    results = _run_all(jobs, workers, progress)
    rows, i = [], 0
    for s in scenes:
        for p in policies:
            rows.append(summarize(s, p, results[i : i + episodes]))
            i += episodes
    return rows


def check_counts(**counts: int) -> None:
    """ValueError naming the first bad one: ``seed`` must be an integer >= 0, any other
    count (``episodes``, ``workers``) an integer >= 1."""
    for name, value in counts.items():
        low = 0 if name == "seed" else 1
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def to_json(value: Any) -> str:
    """Strict JSON text (RFC 8259, indented, newline-terminated) of bench rows, sweep rows or
    episode metrics: an infinite float (a clearance with nothing to be near) is written as
    ``null``; NaN raises ValueError."""
    return json.dumps(_no_infinities(value), indent=2, allow_nan=False) + "\n"


def _no_infinities(value: Any) -> Any:
    if isinstance(value, (float, np.floating)) and math.isinf(value):
        return None
    if isinstance(value, dict):
        return {k: _no_infinities(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_no_infinities(v) for v in value]
    return value


def _run_all(jobs: list[EpisodeJob], workers: int, progress: bool) -> list[dict[str, Any]]:
    from tqdm import tqdm

    workers = min(workers, len(jobs))  # no idle processes
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", disable=not progress, leave=False)
    try:
        if workers <= 1:
            results = []
            for job in jobs:
                results.append(run_episode(job))
                bar.update()
            return results
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = []
            for result in pool.map(run_episode, jobs, chunksize=4):
                results.append(result)
                bar.update()
            return results
    finally:
        bar.close()


SWEEP_PARAMETERS = {
    "obstacle_speed_ratio": "dynamic obstacles' max speed / robots' max speed",
    "noise_std": "position noise standard deviation per axis (m)",
    "margin": "safety margin added to each robot's own radius by the policy (m)",
}
"""Parameters :func:`sweep` can vary, with their axis labels."""


def sweep(
    scene: str,
    policies: Sequence[str],
    parameter: str,
    values: Sequence[float],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    options: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Bench rows of ``scene`` for every value of ``parameter`` (each row gains ``parameter``
    and ``value``). ``obstacle_speed_ratio`` is the dynamic obstacles' speed in units of the
    robots' max speed; ``noise_std`` is in metres; ``margin`` (m) is set (or replaced) in
    every policy spec's options (``orca`` runs as ``orca:margin=VALUE``), and the rows keep
    the spec as given, one line per policy in :func:`plot_sweep`. ``options`` are environment
    options for every run (the swept one wins).

    Raises:
        ValueError: an unknown parameter, scene or policy, a bad count (see :func:`bench`), a
            value the parameter cannot take (e.g. a negative noise), or (``margin``) a policy
            that takes no ``margin`` option, before any episode runs.
    """
    if parameter not in SWEEP_PARAMETERS:
        raise ValueError(f"parameter must be one of {sorted(SWEEP_PARAMETERS)}, got {parameter!r}")
    check_counts(episodes=episodes, workers=workers, seed=seed)
    if not values:
        raise ValueError(f"sweep over {parameter}: no values")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"sweep over {parameter}: values must be numbers, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"sweep over {parameter}: values must be finite, got {value!r}")
    opts = dict(options or {})
    given = list(policies)
    if parameter == "margin":
        variants = [[with_policy_options(p, margin=float(v)) for p in given] for v in values]
        for spec in dict.fromkeys(s for specs in variants for s in specs):
            make_policy(spec)  # a bad margin value fails here, before any work
    else:
        variants = [given for _ in values]
    scene_options = {k: v for k, v in opts.items() if k in SCENE_OPTIONS}
    robot_speed = load_scene(scene, **scene_options).max_speed
    runs = []
    for value in values:
        run_options = dict(opts)
        if parameter == "obstacle_speed_ratio":
            run_options["obstacle_speed"] = float(value) * robot_speed
        elif parameter == "noise_std":
            run_options["noise_std"] = float(value)
        try:  # every value is checked before the first runs
            load_scene(scene, **{k: v for k, v in run_options.items() if k in SCENE_OPTIONS})
        except ValueError as err:
            raise ValueError(f"sweep over {parameter}, value {value:g}: {err}") from None
        runs.append(run_options)
    rows = []
    for value, specs, run_options in zip(values, variants, runs, strict=True):
        found = bench([scene], specs, episodes, seed, workers, run_options, progress)
        for spec, row in zip(given, found, strict=True):
            rows.append({**row, "policy": spec, "parameter": parameter, "value": float(value)})
    return rows


SWEEP_METRICS = {
    "collision_rate": "collision rate (episodes with any collision)",
    "dynamic_collision_rate": "episodes with a collision with a dynamic obstacle",
    "collision_rate_1mm": "collision rate, overlaps deeper than 1 mm",
    "dynamic_collision_rate_1mm": "episodes with a dynamic obstacle overlap deeper than 1 mm",
}
"""Rates :func:`plot_sweep` can draw (each has a ``_ci95`` interval in the rows)."""


def plot_sweep(
    rows: list[dict[str, Any]], path: str, title: str = "", metric: str = "collision_rate"
) -> str:
    """``metric`` (with its Wilson 95 % interval) against the swept value, one line per
    policy; writes ``path`` and returns it."""
    if metric not in SWEEP_METRICS:
        raise ValueError(f"metric must be one of {sorted(SWEEP_METRICS)}, got {metric!r}")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), dpi=120)
    ax = fig.subplots()
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = sorted((r for r in rows if r["policy"] == policy), key=lambda r: r["value"])
        x = [r["value"] for r in mine]
        y = [r[metric] for r in mine]
        low = [r[metric] - r[f"{metric}_ci95"][0] for r in mine]
        high = [r[f"{metric}_ci95"][1] - r[metric] for r in mine]
        label = policy + ("" if mine[0]["fair"] else " (true state)")
        ax.errorbar(x, y, yerr=[low, high], marker="o", capsize=3, label=label)
    ax.set_xlabel(SWEEP_PARAMETERS[rows[0]["parameter"]])
    ax.set_ylabel(SWEEP_METRICS[metric])
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.savefig(path, bbox_inches="tight")
    return path
