"""RVO2's Circle and Blocks examples: our solver against RVO2 (pyrvo) over the same 8 seeds.

These crowds are chaotic (float32 against float64 alone moves a run's finishing time by a few
percent up to 2x, and Blocks runs can jam behind a block), so the runs are compared as
distributions, with the criteria given in docs/solver.md (correctness, measured).

The default suite runs smaller crowds of both examples (a 100-agent Circle with RVO2's spacing,
a 16-agent Blocks), over the same 8 seeds and with the same criteria, in seconds; the examples at
RVO2's own size take minutes and run with the slow tests (``scripts/test -m slow``).
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from orca_env.reference.rvo2_examples import (
    EXAMPLES,
    Example,
    RunResult,
    SolverName,
    blocks_example,
    circle_example,
    run_example,
)

pytest.importorskip("pyrvo")

SEEDS = range(8)


def small_circle() -> Example:
    """Circle with 100 agents on an 80 m ring: the 5.03 m of ring per agent of RVO2's 250 on
    200 m. (Smaller rings of 32 or 48 agents lock up symmetrically, in RVO2 as in ours.)"""
    return circle_example(num_agents=100, ring_radius=80.0)


def small_blocks() -> Example:
    """Blocks with the 2 x 2 agents of each group that start nearest the blocks (16 agents)."""
    full = blocks_example()
    keep = (np.abs(full.starts) <= 65.0).all(axis=1)
    return dataclasses.replace(full, starts=full.starts[keep], goals=full.goals[keep])


SIZES: dict[str, dict[str, Callable[[], Example]]] = {
    "small": {"circle": small_circle, "blocks": small_blocks},
    "full": EXAMPLES,
}

Runs = dict[tuple[str, SolverName], list[RunResult]]


def _run(job: tuple[str, str, SolverName, int]) -> RunResult:
    size, name, solver, seed = job
    return run_example(SIZES[size][name](), seed, solver)


def _run_all(size: str) -> Runs:
    """Every (example, solver) pair of ``size`` over the 8 seeds, run in two processes."""
    solvers: tuple[SolverName, ...] = ("orca_env", "pyrvo")
    jobs = [(size, name, solver, seed) for name in EXAMPLES for solver in solvers for seed in SEEDS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_run, jobs))
    out: Runs = {}
    for (_, name, solver, _), result in zip(jobs, results, strict=True):
        out.setdefault((name, solver), []).append(result)
    return out


@pytest.fixture(scope="module")
def small_runs() -> Runs:
    return _run_all("small")


@pytest.fixture(scope="module")
def full_runs() -> Runs:
    return _run_all("full")


@pytest.fixture(params=["small", pytest.param("full", marks=pytest.mark.slow)])
def runs(request: pytest.FixtureRequest) -> Runs:
    """The small examples' runs, or (slow) those of RVO2's examples at their own size."""
    return request.getfixturevalue(f"{request.param}_runs")


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_as_many_runs_finish(runs: Runs, name: str) -> None:
    ours = sum(r.finished for r in runs[name, "orca_env"])
    theirs = sum(r.finished for r in runs[name, "pyrvo"])
    total = len(runs[name, "orca_env"])
    assert ours >= theirs - 1, f"{name}: {ours} of {total} runs finished, pyrvo {theirs}"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_median_mean_arrival_time_within_15_percent(runs: Runs, name: str) -> None:
    ours = statistics.median(r.mean_arrival_time() for r in runs[name, "orca_env"])
    theirs = statistics.median(r.mean_arrival_time() for r in runs[name, "pyrvo"])
    assert abs(ours - theirs) <= 0.15 * theirs, f"{name}: {ours:.1f} s vs pyrvo {theirs:.1f} s"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_closest_approach_within_5_percent(runs: Runs, name: str) -> None:
    ours = min(r.min_separation for r in runs[name, "orca_env"])
    theirs = min(r.min_separation for r in runs[name, "pyrvo"])
    assert abs(ours - theirs) <= 0.05 * theirs, f"{name}: {ours:.4f} m vs pyrvo {theirs:.4f} m"


def test_no_deeper_into_blocks_than_rvo2(runs: Runs) -> None:
    radius = EXAMPLES["blocks"]().radius
    ours = max(r.max_obstacle_penetration for r in runs["blocks", "orca_env"])
    theirs = max(r.max_obstacle_penetration for r in runs["blocks", "pyrvo"])
    assert ours <= max(theirs, 0.0) + 0.1 * radius, f"{ours:.4f} m vs pyrvo {theirs:.4f} m"


def test_small_examples_are_smaller_crowds_of_rvo2s() -> None:
    """The small examples keep every parameter and obstacle of RVO2's; only the crowd shrinks."""
    for name, small in SIZES["small"].items():
        ex, full = small(), EXAMPLES[name]()
        assert 0 < ex.starts.shape[0] < full.starts.shape[0], name
        assert ex.goals.shape == ex.starts.shape, name
        assert ex.solver_params() == full.solver_params(), name
        assert (ex.goal_tolerance, ex.max_steps) == (full.goal_tolerance, full.max_steps), name
        assert len(ex.obstacles) == len(full.obstacles), name
        assert all(np.array_equal(p, q) for p, q in zip(ex.obstacles, full.obstacles, strict=True))
    assert small_blocks().starts.shape[0] == 16


def test_same_seed_same_run() -> None:
    """Determinism: one seed gives a bit-identical trajectory (a short Blocks run)."""
    example = EXAMPLES["blocks"]()
    a = run_example(example, 3, max_steps=150, record=True)
    b = run_example(example, 3, max_steps=150, record=True)
    assert a.trajectory is not None and b.trajectory is not None
    assert np.array_equal(a.trajectory, b.trajectory)
    c = run_example(example, 4, max_steps=150, record=True)
    assert not np.array_equal(a.trajectory, c.trajectory)
