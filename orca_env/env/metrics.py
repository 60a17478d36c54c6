"""Episode metrics and bench-row values: one table of what they are, and their computation.

:data:`METRIC_TABLE` describes every episode metric (``OrcaParallelEnv.episode_metrics()``,
``infos[agent]["episode_metrics"]``) and every value of a bench row
(``orca_env.bench.summarize``):
name, unit, meaning and, for row values, how the episodes combine into it. The tables of
docs/environment.md and docs/benchmark.md are generated from it
(:mod:`orca_env.env.metrics_docs`).

:class:`EpisodeAccumulator` turns the steps of an episode into its metrics; :func:`row_values`
turns the metrics of a scene x policy pair's episodes into a row. Adding a metric is one entry
in :data:`METRIC_TABLE` and its computation here (``update`` / ``episode_metrics`` for an
episode metric, ``row_values`` for a row value), then ``python -m orca_env.env.metrics_docs``
to regenerate the docs tables (tests/env/test_metrics.py checks both).

A row reads, beside the episode metrics, the keys ``orca_env.bench.run_episode`` adds to each
episode: ``robots`` (N) and ``max_speed`` (m/s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_leaf
from orca_env.scenes.spec import TaskSpec
from orca_env.scenes.tasks import TaskState
from orca_env.world.collisions import CONTACT_KINDS, DEEP_CONTACT_DEPTH, ContactCounts

EPISODE_METRICS_KEY = "episode_metrics"
"""The infos key of the episode metrics, set for every agent of the step that ends the episode.
Not ``"episode"``: Gymnasium's ``RecordEpisodeStatistics`` and Stable-Baselines3's ``Monitor``
reserve that key for their own return / length records."""

DANGER_DISTANCE = 0.1
"""m: clearance below which time counts as 'in danger' in the episode metrics."""

_KINDS = " / ".join(CONTACT_KINDS)
_DEEP = f"deeper than {1000 * DEEP_CONTACT_DEPTH:g} mm"


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> list[float]:
    """Wilson score 95 % interval [low, high] of a binomial proportion."""
    if trials == 0:
        return [0.0, 1.0]
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    # The interval contains p; clamp the rounding at p = 0 and p = 1 (e.g. 0.9999999999999999).
    return [max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))]


@dataclass(frozen=True)
class Metric:
    """One episode metric or bench-row value.

    Attributes:
        name: its key in the metrics dict or the row.
        level: ``"episode"`` (a key of the episode metrics) or ``"row"`` (a key of a bench row).
        unit: its unit or type, e.g. ``m per robot``.
        meaning: what it measures.
        over_episodes: row values: how the episodes' metrics combine into it.
    """

    name: str
    level: Literal["episode", "row"]
    unit: str
    meaning: str
    over_episodes: str = ""


def _episode(name: str, unit: str, meaning: str) -> Metric:
    return Metric(name, "episode", unit, meaning)


def _row(name: str, unit: str, meaning: str, over_episodes: str) -> Metric:
    return Metric(name, "row", unit, meaning, over_episodes)


METRIC_TABLE: tuple[Metric, ...] = (
    _episode(
        "collisions",
        "count by kind",
        f"contact events ({_KINDS}); a robot-robot event counted once per pair",
    ),
    _episode("collided", "bool", "any contact event"),
    _episode(
        "collisions_per_robot",
        "count by kind, per robot",
        "each robot's contact events, (N,) lists (a robot-robot event in both robots' lists)",
    ),
    _episode(
        "collisions_1mm",
        "count by kind",
        f"events of overlaps {_DEEP}; a robot-robot event counted once per pair",
    ),
    _episode("collided_1mm", "bool", f"any event of an overlap {_DEEP}"),
    _episode("max_penetration", "m by kind", "the deepest overlap of the episode, 0.0 if none"),
    _episode("completion_time", "s per robot", "when the robot completed its task; null if not"),
    _episode("success", "bool", "every robot completed its task in time, contacts or not"),
    _episode(
        "safe_success",
        "bool",
        f"success in an episode without an overlap {_DEEP} (the field's success: reached in "
        "time without a collision)",
    ),
    _episode("stuck", "count", "robots that did not complete their task"),
    _episode("time", "s", "simulated time of the episode"),
    _episode("path_length", "m per robot", "distance travelled until the task was done"),
    _episode(
        "optimal_path_length",
        "m per robot",
        "straight lines through the task's points (approach / orbit / return: in, the ring's "
        "turns, out)",
    ),
    _episode(
        "min_clearance",
        "m",
        "smallest gap between a robot and anything (negative: overlap; inf, null in JSON, when "
        "there is nothing to be near)",
    ),
    _episode("danger_time", "s per robot", f"time with a clearance below {DANGER_DISTANCE:g} m"),
    _row("scene", "name", "the scene", "the pair"),
    _row("policy", "spec", "the policy, by its full spec", "the pair"),
    _row("fair", "bool", "False for a policy that reads the true state (the oracle)", "the pair"),
    _row("episodes", "count", "episodes run", "count"),
    _row(
        "collision_rate",
        "fraction",
        "episodes with at least one contact event of any kind",
        "share of episodes",
    ),
    _row("collision_rate_ci95", "[low, high]", "Wilson 95 % interval of collision_rate", "-"),
    _row(
        "collision_rate_1mm", "fraction", f"episodes with an overlap {_DEEP}", "share of episodes"
    ),
    _row("collision_rate_1mm_ci95", "[low, high]", "Wilson 95 % interval", "-"),
    _row("max_penetration", "m", "the deepest overlap, >= 0", "max over episodes and kinds"),
    _row(
        "collisions_per_robot_episode",
        "count",
        "contact events (robot-robot once per pair) per robot and episode",
        "events summed / robots summed",
    ),
    _row(
        "collision_kinds",
        "by kind",
        f"{_KINDS}: contact events (robot-robot once per pair); "
        + ", ".join(f"{k}_1mm" for k in CONTACT_KINDS)
        + f": events {_DEEP}; "
        + ", ".join(f"{k}_max_penetration" for k in CONTACT_KINDS)
        + " (m): the deepest overlap",
        "counts summed, depths max",
    ),
    _row(
        "dynamic_collision_rate",
        "fraction",
        "episodes with a contact with a dynamic obstacle",
        "share of episodes",
    ),
    _row("dynamic_collision_rate_ci95", "[low, high]", "Wilson 95 % interval", "-"),
    _row(
        "dynamic_collision_rate_1mm",
        "fraction",
        f"episodes with a dynamic obstacle overlap {_DEEP}",
        "share of episodes",
    ),
    _row("dynamic_collision_rate_1mm_ci95", "[low, high]", "Wilson 95 % interval", "-"),
    _row(
        "success_rate",
        "fraction",
        "episodes in which every robot completed in time, contacts or not",
        "share of episodes",
    ),
    _row("success_rate_ci95", "[low, high]", "Wilson 95 % interval", "-"),
    _row(
        "safe_success_rate",
        "fraction",
        f"episodes in which every robot completed in time and no overlap went {_DEEP}",
        "share of episodes",
    ),
    _row("safe_success_rate_ci95", "[low, high]", "Wilson 95 % interval", "-"),
    _row(
        "mean_completion_time",
        "s",
        "completion time; null when no robot completed",
        "mean over completed robots",
    ),
    _row(
        "extra_time",
        "s",
        "completion time beyond the straight-line optimum at max speed; null when none completed",
        "mean over completed robots",
    ),
    _row(
        "path_length_ratio",
        "ratio",
        "path length / straight-line optimum (1 for an optimum of 0); null when none completed",
        "mean over completed robots",
    ),
    _row(
        "min_separation",
        "m",
        "smallest clearance between a robot and anything; negative is overlap; null when no "
        "episode has one (a lone robot in an empty scene)",
        "min over episodes with a finite clearance",
    ),
    _row(
        "mean_min_separation",
        "m",
        "an episode's min_clearance; null when none is finite",
        "mean over episodes with a finite clearance",
    ),
    _row(
        "danger_time",
        "s",
        f"time within {DANGER_DISTANCE:g} m of anything",
        "per robot-episode: summed / robots summed",
    ),
    _row(
        "stuck_rate",
        "fraction",
        "robot-episodes not done at truncation",
        "stuck summed / robots summed",
    ),
)
"""Every episode metric and bench-row value, in the order of their dicts."""

EPISODE_METRICS: tuple[str, ...] = tuple(m.name for m in METRIC_TABLE if m.level == "episode")
"""The keys of the episode metrics, in order."""
ROW_VALUES: tuple[str, ...] = tuple(m.name for m in METRIC_TABLE if m.level == "row")
"""The keys of a bench row, in order (``scene``, ``policy``, ``fair``, then :func:`row_values`)."""


class EpisodeAccumulator:
    """The running per-robot sums of an episode, from each step's true-state outcome.

    Args:
        num_robots: N.
        time_step: s, the duration of one step.
    """

    def __init__(self, num_robots: int, time_step: float) -> None:
        n = num_robots
        self.time_step = time_step
        # (N, 3) sums, columns in CONTACT_KINDS order; the per-kind dicts hold column views.
        self._events = np.zeros((n, len(CONTACT_KINDS)), dtype=np.int64)
        self._deep_events = np.zeros_like(self._events)
        self._penetration = np.zeros((n, len(CONTACT_KINDS)))
        self.collisions = {k: self._events[:, c] for c, k in enumerate(CONTACT_KINDS)}
        self.collisions_1mm = {k: self._deep_events[:, c] for c, k in enumerate(CONTACT_KINDS)}
        self.max_penetration = {k: self._penetration[:, c] for c, k in enumerate(CONTACT_KINDS)}
        self.path_length = np.zeros(n)
        self.min_clearance = np.full(n, np.inf)
        self.danger_time = np.zeros(n)

    def rows(self, start: int, stop: int) -> EpisodeAccumulator:
        """The accumulator of robots ``start:stop`` only, sharing these sums (views): the
        episode of one copy when the rows stack the robots of several (the batched env)."""
        view = object.__new__(EpisodeAccumulator)
        view.time_step = self.time_step
        view._events = self._events[start:stop]
        view._deep_events = self._deep_events[start:stop]
        view._penetration = self._penetration[start:stop]
        view.collisions = {k: view._events[:, c] for c, k in enumerate(CONTACT_KINDS)}
        view.collisions_1mm = {k: view._deep_events[:, c] for c, k in enumerate(CONTACT_KINDS)}
        view.max_penetration = {k: view._penetration[:, c] for c, k in enumerate(CONTACT_KINDS)}
        view.path_length = self.path_length[start:stop]
        view.min_clearance = self.min_clearance[start:stop]
        view.danger_time = self.danger_time[start:stop]
        return view

    def clear(self) -> None:
        """Back to the sums of an episode with no step yet (in place: views see it)."""
        for sums in (self._events, self._deep_events, self._penetration):
            sums[...] = 0
        self.path_length[...] = 0.0
        self.min_clearance[...] = np.inf
        self.danger_time[...] = 0.0

    def update(
        self,
        contacts: ContactCounts,
        clearance: NDArray[np.float64],
        moved: NDArray[np.float64],
        on_task: NDArray[np.bool_],
    ) -> None:
        """Add one step: its contact events and depths, the (N,) clearances after it (m), the
        (N,) distances moved (m) and which robots were on their task during it."""
        events, deep = contacts.event_table()
        _accumulate_step(
            events,
            deep,
            contacts.gaps,
            clearance,
            moved,
            on_task,
            float(self.time_step),
            DANGER_DISTANCE,
            self._events,
            self._deep_events,
            self._penetration,
            self.path_length,
            self.min_clearance,
            self.danger_time,
        )

    def episode_metrics(
        self, task_state: TaskState, time: float, optimal_path_length: NDArray[np.float64]
    ) -> dict[str, Any]:
        """The metrics of the episode so far (keys and meanings: :data:`METRIC_TABLE`), given
        the task's state, the time (s) and the (N,) optimal path lengths (m)."""
        done_time = [None if not math.isfinite(t) else float(t) for t in task_state.done_time]
        collisions = _pair_events(self.collisions)
        collisions_1mm = _pair_events(self.collisions_1mm)
        return {
            "collisions": collisions,
            "collided": sum(collisions.values()) > 0,
            "collisions_per_robot": {k: v.tolist() for k, v in self.collisions.items()},
            "collisions_1mm": collisions_1mm,
            "collided_1mm": sum(collisions_1mm.values()) > 0,
            "max_penetration": {
                k: float(v.max(initial=0.0)) for k, v in self.max_penetration.items()
            },
            "completion_time": done_time,
            "success": bool(task_state.done.all()),
            "safe_success": bool(task_state.done.all()) and sum(collisions_1mm.values()) == 0,
            "stuck": int((~task_state.done).sum()),
            "time": float(time),
            "path_length": self.path_length.tolist(),
            "optimal_path_length": optimal_path_length.tolist(),
            "min_clearance": float(self.min_clearance.min()),
            "danger_time": self.danger_time.tolist(),
        }


def _pair_events(per_robot: dict[str, NDArray[np.int64]]) -> dict[str, int]:
    """Contact events by kind from the (N,) per-robot counts: a robot-robot event is in both
    robots' counts (the trackers flag both orders of a pair), so their sum is twice the
    number of pair events; static and dynamic events involve one robot each."""
    events = {k: int(v.sum()) for k, v in per_robot.items()}
    assert events["robot"] % 2 == 0, "robot-robot contacts are counted for both robots"
    events["robot"] //= 2
    return events


@compiled_leaf
def _accumulate_step(
    events: np.ndarray,
    deep: np.ndarray,
    gaps: np.ndarray,
    clearance: np.ndarray,
    moved: np.ndarray,
    on_task: np.ndarray,
    time_step: float,
    danger_distance: float,
    event_sums: np.ndarray,
    deep_sums: np.ndarray,
    penetration: np.ndarray,
    path_length: np.ndarray,
    min_clearance: np.ndarray,
    danger_time: np.ndarray,
) -> None:
    """One step into the sums, in place: (R, 3) event and deep-event counts added, (R, 3)
    deepest overlaps max(0, -gap) kept, the (R,) distance moved added where on task, the
    smallest (R,) clearance kept, ``time_step`` s added where the clearance is below
    ``danger_distance`` m. One pass instead of seven numpy operations (each a microsecond at
    12 robots), with numpy's values bit for bit but one: an overlap of a gap of exactly 0.0
    is 0.0, where numpy's ``maximum(0.0, -0.0)`` gives -0.0."""
    for i in range(events.shape[0]):
        for c in range(events.shape[1]):
            event_sums[i, c] += events[i, c]
            deep_sums[i, c] += deep[i, c]
            depth = -gaps[i, c]
            if not depth > 0.0:
                depth = 0.0
            if depth > penetration[i, c]:
                penetration[i, c] = depth
        path_length[i] += moved[i] * (1.0 if on_task[i] else 0.0)
        if not min_clearance[i] < clearance[i]:  # numpy's minimum: the second on a tie
            min_clearance[i] = clearance[i]
        danger_time[i] += time_step * (1.0 if clearance[i] < danger_distance else 0.0)


def optimal_path_lengths(
    task: TaskSpec, starts: NDArray[np.float64], goals: NDArray[np.float64] | None
) -> NDArray[np.float64]:
    """(N,) m, straight lines from each start through the task's points; approach / orbit /
    return: in to the ring, its turns, and out again."""
    if task.kind == "goto":
        return np.linalg.norm(goals - starts, axis=1)  # type: ignore[operator]
    if task.kind == "waypoints":
        pts = np.concatenate([starts[:, None], np.asarray(task.waypoints)], axis=1)
        return np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    inward = np.maximum(np.linalg.norm(starts - task.center, axis=1) - task.orbit_ring, 0.0)
    return 2 * inward + 2 * np.pi * task.orbit_ring * task.orbit_turns


def safe_success(episode: Mapping[str, Any]) -> bool:
    """An episode's ``safe_success`` from its metrics or record: ``success`` without an
    overlap deeper than 1 mm (derived where the episode predates the key)."""
    if "safe_success" in episode:
        return bool(episode["safe_success"])
    return bool(episode["success"]) and not episode["collided_1mm"]


def row_values(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The values of a bench row from its episodes' metrics (keys: :data:`ROW_VALUES` after
    ``scene``, ``policy``, ``fair``; meanings: :data:`METRIC_TABLE`). Every value is finite or
    None, so rows are strict JSON.

    Raises:
        ValueError: no episodes.
    """
    n_episodes = len(episodes)
    if not n_episodes:
        raise ValueError("no episodes to summarize")
    clearances = [float(e["min_clearance"]) for e in episodes]
    finite = [c for c in clearances if math.isfinite(c)]
    robots = sum(e["robots"] for e in episodes)
    collided = sum(e["collided"] for e in episodes)
    collided_1mm = sum(e["collided_1mm"] for e in episodes)
    succeeded = sum(e["success"] for e in episodes)
    safe = sum(safe_success(e) for e in episodes)
    dynamic_hit = sum(e["collisions"]["dynamic"] > 0 for e in episodes)
    dynamic_hit_1mm = sum(e["collisions_1mm"]["dynamic"] > 0 for e in episodes)
    kinds: dict[str, Any] = {
        k: int(sum(e["collisions"][k] for e in episodes)) for k in CONTACT_KINDS
    }
    events = sum(kinds.values())
    depth = {
        k: max((float(e["max_penetration"][k]) for e in episodes), default=0.0)
        for k in CONTACT_KINDS
    }
    kinds.update(
        {f"{k}_1mm": int(sum(e["collisions_1mm"][k] for e in episodes)) for k in CONTACT_KINDS}
    )
    kinds.update({f"{k}_max_penetration": depth[k] for k in CONTACT_KINDS})
    times, extra, ratio = [], [], []
    for e in episodes:
        speed = e.get("max_speed", 1.0)
        for t, length, optimal in zip(
            e["completion_time"], e["path_length"], e["optimal_path_length"], strict=True
        ):
            if t is not None:
                times.append(t)
                extra.append(t - optimal / speed)
                ratio.append(length / optimal if optimal > 0 else 1.0)
    return {
        "episodes": n_episodes,
        "collision_rate": collided / n_episodes,
        "collision_rate_ci95": wilson_interval(collided, n_episodes),
        "collision_rate_1mm": collided_1mm / n_episodes,
        "collision_rate_1mm_ci95": wilson_interval(collided_1mm, n_episodes),
        "max_penetration": max(0.0, *depth.values()),
        "collisions_per_robot_episode": events / robots if robots else 0.0,
        "collision_kinds": kinds,
        "dynamic_collision_rate": dynamic_hit / n_episodes,
        "dynamic_collision_rate_ci95": wilson_interval(dynamic_hit, n_episodes),
        "dynamic_collision_rate_1mm": dynamic_hit_1mm / n_episodes,
        "dynamic_collision_rate_1mm_ci95": wilson_interval(dynamic_hit_1mm, n_episodes),
        "success_rate": succeeded / n_episodes,
        "success_rate_ci95": wilson_interval(succeeded, n_episodes),
        "safe_success_rate": safe / n_episodes,
        "safe_success_rate_ci95": wilson_interval(safe, n_episodes),
        "mean_completion_time": float(np.mean(times)) if times else None,
        "extra_time": float(np.mean(extra)) if extra else None,
        "path_length_ratio": float(np.mean(ratio)) if ratio else None,
        "min_separation": min(finite) if finite else None,
        "mean_min_separation": float(np.mean(finite)) if finite else None,
        "danger_time": float(sum(sum(e["danger_time"]) for e in episodes) / robots),
        "stuck_rate": sum(e["stuck"] for e in episodes) / robots if robots else 0.0,
    }
