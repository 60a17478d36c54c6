"""RVO2's Circle and Blocks examples: our solver against RVO2 (pyrvo) over the same 8 seeds.

These crowds are chaotic (float32 against float64 alone moves a run's finishing time by a few
percent up to 2x, and Blocks runs can jam behind a block), so the runs are compared as
distributions, with the criteria given in docs/solver.md (correctness, measured).
"""

from __future__ import annotations

import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from orca_env.reference.rvo2_examples import EXAMPLES, RunResult, run_example

pytest.importorskip("pyrvo")

SEEDS = range(8)


def _run(job: tuple[str, str, int]) -> RunResult:
    name, solver, seed = job
    return run_example(EXAMPLES[name](), seed, solver)


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], list[RunResult]]:
    """Every (example, solver) pair over the 8 seeds, run in two processes."""
    jobs = [
        (name, solver, seed)
        for name in EXAMPLES
        for solver in ("orca_env", "pyrvo")
        for seed in SEEDS
    ]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_run, jobs))
    out: dict[tuple[str, str], list[RunResult]] = {}
    for (name, solver, _), result in zip(jobs, results, strict=True):
        out.setdefault((name, solver), []).append(result)
    return out


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_as_many_runs_finish(runs: dict, name: str) -> None:
    ours = sum(r.finished for r in runs[name, "orca_env"])
    theirs = sum(r.finished for r in runs[name, "pyrvo"])
    assert ours >= theirs - 1, f"{name}: {ours} of 8 runs finished, pyrvo {theirs}"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_median_mean_arrival_time_within_15_percent(runs: dict, name: str) -> None:
    ours = statistics.median(r.mean_arrival_time() for r in runs[name, "orca_env"])
    theirs = statistics.median(r.mean_arrival_time() for r in runs[name, "pyrvo"])
    assert abs(ours - theirs) <= 0.15 * theirs, f"{name}: {ours:.1f} s vs pyrvo {theirs:.1f} s"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_closest_approach_within_5_percent(runs: dict, name: str) -> None:
    ours = min(r.min_separation for r in runs[name, "orca_env"])
    theirs = min(r.min_separation for r in runs[name, "pyrvo"])
    assert abs(ours - theirs) <= 0.05 * theirs, f"{name}: {ours:.4f} m vs pyrvo {theirs:.4f} m"


def test_no_deeper_into_blocks_than_rvo2(runs: dict) -> None:
    radius = EXAMPLES["blocks"]().radius
    ours = max(r.max_obstacle_penetration for r in runs["blocks", "orca_env"])
    theirs = max(r.max_obstacle_penetration for r in runs["blocks", "pyrvo"])
    assert ours <= max(theirs, 0.0) + 0.1 * radius, f"{ours:.4f} m vs pyrvo {theirs:.4f} m"


def test_same_seed_same_run() -> None:
    """Determinism: one seed gives a bit-identical trajectory (a short Blocks run)."""
    example = EXAMPLES["blocks"]()
    a = run_example(example, 3, max_steps=150, record=True)
    b = run_example(example, 3, max_steps=150, record=True)
    assert a.trajectory is not None and b.trajectory is not None
    assert np.array_equal(a.trajectory, b.trajectory)
    c = run_example(example, 4, max_steps=150, record=True)
    assert not np.array_equal(a.trajectory, c.trajectory)
