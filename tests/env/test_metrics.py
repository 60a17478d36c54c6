"""The episode metrics and bench-row values (``orca_env.env.metrics``): one table, its
accumulator, its row aggregation and the docs tables generated from it."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
import pytest

import orca_env
from orca_env.env.metrics import (
    DANGER_DISTANCE,
    EPISODE_METRICS,
    METRIC_TABLE,
    ROW_VALUES,
    EpisodeAccumulator,
    optimal_path_lengths,
    row_values,
)
from orca_env.env.metrics_docs import DOCS_TABLES, markdown_table, with_table
from orca_env.scenes import tasks
from orca_env.scenes.spec import TaskSpec
from orca_env.world.collisions import CONTACT_KINDS, ContactCounts

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_table_entries_are_complete_and_unique() -> None:
    names = [(m.level, m.name) for m in METRIC_TABLE]
    assert len(set(names)) == len(names)
    for metric in METRIC_TABLE:
        assert metric.unit and metric.meaning, metric
        assert bool(metric.over_episodes) == (metric.level == "row"), metric
    assert EPISODE_METRICS[0] == "collisions" and ROW_VALUES[:3] == ("scene", "policy", "fair")


def test_env_metrics_have_exactly_the_table_keys_in_order() -> None:
    env = orca_env.parallel_env("scene3", max_cycles=5)
    env.reset(seed=0)
    assert tuple(env.episode_metrics()) == EPISODE_METRICS
    while env.agents:
        _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert tuple(infos["robot_0"]["episode_metrics"]) == EPISODE_METRICS


def test_row_values_of_env_metrics_have_the_table_keys_in_order() -> None:
    env = orca_env.parallel_env("scene1", num_robots=2, max_cycles=3)
    env.reset(seed=0)
    episode = {**env.episode_metrics(), "robots": 2, "max_speed": env.scene.max_speed}
    assert tuple(row_values([episode])) == ROW_VALUES[3:]


def test_row_values_need_episodes() -> None:
    with pytest.raises(ValueError, match="no episodes"):
        row_values([])


@pytest.mark.parametrize(("page", "level"), sorted(DOCS_TABLES.items()))
def test_docs_tables_are_generated_from_the_table(
    page: str, level: Literal["episode", "row"]
) -> None:
    """Every key is documented and no documented key is missing: the page's table is the
    generated one (``python -m orca_env.env.metrics_docs`` regenerates it)."""
    text = (DOCS / page).read_text()
    assert with_table(text, level) == text, f"run python -m orca_env.env.metrics_docs ({page})"
    table = markdown_table(level)
    names = ROW_VALUES if level == "row" else EPISODE_METRICS
    assert [line.split("`")[1] for line in table.splitlines()[2:]] == list(names)


def test_with_table_needs_the_markers() -> None:
    with pytest.raises(ValueError, match="no generated episode table"):
        with_table("# A page\n", "episode")


def counts(events: list[int], deep: list[int], gaps: list[list[float]]) -> ContactCounts:
    """Contacts of 2 robots: ``events`` / ``deep`` are robot-robot, the rest none."""
    zero = np.zeros(2, dtype=np.int64)
    return ContactCounts(
        robot=np.array(events),
        static=zero,
        dynamic=zero,
        robot_1mm=np.array(deep),
        static_1mm=zero,
        dynamic_1mm=zero,
        gaps=np.array(gaps),
    )


def test_accumulator_sums_steps() -> None:
    acc = EpisodeAccumulator(2, time_step=0.5)
    inf = np.inf
    acc.update(
        counts([1, 1], [0, 0], [[-0.0005, inf, inf]] * 2),
        clearance=np.array([-0.0005, 0.3]),
        moved=np.array([0.2, 0.1]),
        on_task=np.array([True, True]),
    )
    acc.update(
        counts([0, 0], [1, 0], [[-0.002, inf, inf], [0.05, inf, inf]]),
        clearance=np.array([0.05, DANGER_DISTANCE]),
        moved=np.array([0.2, 0.1]),
        on_task=np.array([True, False]),
    )
    state = tasks.new_state(TaskSpec(kind="goto", goals=np.zeros((2, 2))), np.zeros((2, 2)))
    state.done[:] = [True, False]
    state.done_time[:] = [1.0, np.inf]
    metrics = acc.episode_metrics(state, 1.0, np.array([0.4, 1.0]))
    assert metrics["collisions"] == {"robot": 2, "static": 0, "dynamic": 0}
    assert metrics["collisions_per_robot"]["robot"] == [1, 1]
    assert metrics["collisions_1mm"]["robot"] == 1 and metrics["collided_1mm"]
    assert metrics["max_penetration"] == {"robot": 0.002, "static": 0.0, "dynamic": 0.0}
    assert metrics["completion_time"] == [1.0, None]
    assert not metrics["success"] and metrics["stuck"] == 1 and metrics["time"] == 1.0
    assert metrics["path_length"] == [0.4, 0.1]  # robot 1 was off its task in step 2
    assert metrics["optimal_path_length"] == [0.4, 1.0]
    assert metrics["min_clearance"] == -0.0005
    assert metrics["danger_time"] == [1.0, 0.0]  # clearance exactly DANGER_DISTANCE is safe
    assert set(metrics["collisions"]) == set(CONTACT_KINDS)


def test_optimal_path_lengths() -> None:
    starts = np.array([[0.0, 0.0], [1.0, 1.0]])
    goals = np.array([[3.0, 4.0], [1.0, 2.0]])
    task = TaskSpec(kind="goto", goals=goals)
    np.testing.assert_array_equal(optimal_path_lengths(task, starts, goals), [5.0, 1.0])
    waypoints = np.array([[[0.0, 1.0], [1.0, 1.0]], [[1.0, 1.0], [1.0, 1.0]]])
    task = TaskSpec(kind="waypoints", waypoints=waypoints)
    np.testing.assert_array_equal(optimal_path_lengths(task, starts, None), [2.0, 0.0])
