"""The tables the ``orca-env`` commands print, as markdown, formatted from their rows.

Every function here takes what a command computed (bench or sweep rows, timings, example runs)
and returns text; none runs anything. A table printed while its rows are computed has a header
constant and a function per row; the others have one function for the whole table.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from orca_env.reference.rvo2_examples import Example, RunResult, SolverName
from orca_env.world.collisions import CONTACT_KINDS


def _header(columns: Sequence[tuple[str, str]]) -> str:
    """The two header lines of a markdown table: ``(title, align)`` per column, align ``"<"``
    (left) or ``">"`` (right)."""
    titles = "| " + " | ".join(title for title, _ in columns) + " |"
    rule = "|" + "|".join("---:" if align == ">" else "---" for _, align in columns) + "|"
    return f"{titles}\n{rule}"


def _row(cells: Sequence[Any]) -> str:
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def _or_dash(value: float | None, spec: str) -> str:
    """``value`` formatted with ``spec``, or ``-`` where there is none (None or -inf)."""
    return "-" if value is None or value == -math.inf else format(value, spec)


UNFAIR_NOTE = "\\* reads the true state: an upper bound, not a fair entry."
"""The note under a bench table with a policy that reads the true state (marked ``*``)."""


def _interval(key: str) -> Callable[[dict[str, Any]], str]:
    """A rate with its 95 % interval, ``0.123 [0.100, 0.150]``, of row field ``key``."""

    def cell(r: dict[str, Any]) -> str:
        low, high = r[f"{key}_ci95"]
        return f"{r[key]:.3f} [{low:.3f}, {high:.3f}]"

    return cell


def _rate(key: str) -> Callable[[dict[str, Any]], str]:
    return lambda r: f"{r[key]:.3f}"


BenchColumn = tuple[str, str, Callable[[dict[str, Any]], Any]]
"""A bench table's column: title, alignment (``<`` or ``>``), the cell of a row."""

_POLICY: BenchColumn = ("policy", "<", lambda r: r["policy"] + ("" if r["fair"] else " *"))

WIDE_COLUMNS: tuple[BenchColumn, ...] = (
    ("scene", "<", lambda r: r["scene"]),
    _POLICY,
    ("episodes", ">", lambda r: r["episodes"]),
    ("collision rate [95 % CI]", "<", _interval("collision_rate")),
    ("collision rate > 1 mm [95 % CI]", "<", _interval("collision_rate_1mm")),
    ("dynamic collisions", ">", _rate("dynamic_collision_rate")),
    ("collisions / robot-episode", ">", _rate("collisions_per_robot_episode")),
    ("robot / static / dynamic", "<",
     lambda r: " / ".join(str(r["collision_kinds"][kind]) for kind in CONTACT_KINDS)),
    ("success", ">", _rate("success_rate")),
    ("safe success [95 % CI]", "<", _interval("safe_success_rate")),
    ("mean completion (s)", ">", lambda r: _or_dash(r["mean_completion_time"], ".2f")),
    ("min separation (m)", ">", lambda r: _or_dash(r["min_separation"], ".3f")),
    ("max depth (mm)", ">", lambda r: f"{1000 * r['max_penetration']:.1f}"),
    ("stuck", ">", _rate("stuck_rate")),
)  # fmt: skip
"""The whole bench table (:func:`format_markdown`)."""

COMPACT_COLUMNS: tuple[BenchColumn, ...] = (
    ("scene", "<", lambda r: r["scene"]),
    _POLICY,
    ("n", ">", lambda r: r["episodes"]),
    ("> 1 mm [95 % CI]", "<", _interval("collision_rate_1mm")),
    ("contact", ">", _rate("collision_rate")),
    ("success", ">", _rate("success_rate")),
    ("safe", ">", _rate("safe_success_rate")),
    ("time (s)", ">", lambda r: _or_dash(r["mean_completion_time"], ".2f")),
    ("stuck", ">", _rate("stuck_rate")),
)
"""The terminal's bench table (:func:`format_compact`)."""


def _bench_table(columns: Sequence[BenchColumn], rows: list[dict[str, Any]]) -> str:
    """A markdown table of bench rows in ``columns``, one line per row; entries that read the
    true state are marked with an asterisk and a note."""
    lines = [_header([(title, align) for title, align, _ in columns])]
    lines.extend(_row([cell(r) for _, _, cell in columns]) for r in rows)
    if any(not r["fair"] for r in rows):
        lines.append("\n" + UNFAIR_NOTE)
    return "\n".join(lines)


def format_markdown(rows: list[dict[str, Any]]) -> str:
    """A markdown table of bench rows (:func:`orca_env.bench.bench`), one line per row;
    entries that read the true state are marked with an asterisk and a note."""
    return _bench_table(WIDE_COLUMNS, rows)


def _success_word(metrics: dict[str, Any]) -> str:
    if not metrics["success"]:
        return "no"
    return "yes" if metrics["safe_success"] else "yes, not safe (an overlap deeper than 1 mm)"


def episode_summary(scene: str, policy: str, seed: int, metrics: dict[str, Any]) -> str:
    """What ``orca-env run`` prints of one episode's metrics (its ``--json`` has them all)."""
    done = [t for t in metrics["completion_time"] if t is not None]
    kinds = metrics["collisions"]
    deepest = 1000 * max(metrics["max_penetration"].values())
    clearance = metrics["min_clearance"]
    mean = f", mean completion {sum(done) / len(done):.2f} s" if done else ""
    return "\n".join(
        [
            f"{scene}, {policy}, seed {seed}: {metrics['time']:.2f} s",
            f"success: {_success_word(metrics)} ({len(done)} of "
            f"{len(metrics['completion_time'])} robots done in time{mean}; "
            f"{metrics['stuck']} stuck)",
            "contacts: "
            + " / ".join(f"{kinds[k]} {k}" for k in CONTACT_KINDS)
            + f"; deepest {deepest:.1f} mm"
            + (" (deeper than 1 mm)" if metrics["collided_1mm"] else ""),
            "closest clearance: "
            + ("-" if clearance is None or not math.isfinite(clearance) else f"{clearance:.3f} m"),
        ]
    )


def format_compact(rows: list[dict[str, Any]]) -> str:
    """The terminal's table of bench rows: the leaderboard's measures in nine columns (at
    most 120 characters for the longest built-in policy specs); :func:`format_markdown` is the
    whole table (``--wide``, and every markdown file)."""
    return _bench_table(COMPACT_COLUMNS, rows)


def format_sweep(rows: list[dict[str, Any]], parameter: str) -> str:
    """A markdown table of sweep rows (:func:`orca_env.bench.sweep`) over ``parameter``."""
    lines = [
        _header(
            [
                (parameter, ">"),
                ("policy", "<"),
                ("episodes", ">"),
                ("collision rate [95 % CI]", "<"),
                ("> 1 mm [95 % CI]", "<"),
                ("dynamic collision rate", ">"),
                ("success", ">"),
                ("safe success", ">"),
            ]
        )
    ]
    for r in rows:
        low, high = r["collision_rate_ci95"]
        deep_low, deep_high = r["collision_rate_1mm_ci95"]
        lines.append(
            _row(
                [
                    f"{r['value']:g}",
                    r["policy"],
                    r["episodes"],
                    f"{r['collision_rate']:.3f} [{low:.3f}, {high:.3f}]",
                    f"{r['collision_rate_1mm']:.3f} [{deep_low:.3f}, {deep_high:.3f}]",
                    f"{r['dynamic_collision_rate']:.3f}",
                    f"{r['success_rate']:.3f}",
                    _or_dash(r.get("safe_success_rate"), ".3f"),
                ]
            )
        )
    return "\n".join(lines)


def format_perf(rows: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table of solver timings: rows as :func:`orca_env.perf.rows_as_dicts` gives
    them (``n``, ``layout``, ``obstacles``, ``ours_ms``, ``pyrvo_ms``, ``ratio``; ms per step)."""
    lines = [
        _header(
            [
                ("N", ">"),
                ("layout", "<"),
                ("obstacles", ">"),
                ("orca_env ms/step", ">"),
                ("pyrvo ms/step", ">"),
                ("ratio ours/pyrvo", ">"),
            ]
        )
    ]
    for r in rows:
        theirs = "n/a" if r["pyrvo_ms"] is None else f"{r['pyrvo_ms']:.3f}"
        ratio = "n/a" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(
            _row([r["n"], r["layout"], r["obstacles"], f"{r['ours_ms']:.3f}", theirs, ratio])
        )
    return "\n".join(lines)


_SIZES = (12, 100, 1000, 5000, 10000)
"""Agent counts a timing case may be asked for (with obstacles, its N is a little smaller)."""


def _size_class(n: int) -> int:
    """The requested size a case belongs to (obstacle cases drop the agents standing on them)."""
    for size in _SIZES:
        if n <= size and n >= 0.8 * size:
            return size
    return n


def perf_growth(
    rows: Sequence[Mapping[str, Any]], small: int = 1000, large: int = 5000
) -> list[str]:
    """Lines saying how the solvers' times grow from ``small`` to ``large`` agents, per layout
    and with or without obstacles (rows as in :func:`format_perf`)."""
    out = []
    by_key = {(r["layout"], r["obstacles"] > 0, _size_class(r["n"])): r for r in rows}
    for (layout, obst, size), row in sorted(by_key.items()):
        if size != small:
            continue
        big = by_key.get((layout, obst, large))
        if big is not None:
            theirs = (
                f", pyrvo x{big['pyrvo_ms'] / row['pyrvo_ms']:.1f}"
                if row["pyrvo_ms"] and big["pyrvo_ms"] is not None
                else ""
            )
            out.append(
                f"{layout}{' + obstacles' if obst else ''}: N {small} -> {large}: "
                f"ours x{big['ours_ms'] / row['ours_ms']:.1f}{theirs}"
            )
    return out


def format_perf_env(
    scene: str,
    figures: Mapping[str, float],
    pyrvo_loop: float | None,
    extra: Sequence[tuple[str, float]] = (),
) -> str:
    """A markdown table of environment throughput: ``figures`` as
    :func:`orca_env.perf.env_steps_per_second` gives them, ``extra`` further (label,
    robot-steps/s) rows, ``pyrvo_loop`` the agent-steps per second of a bare loop around pyrvo
    (R; None: pyrvo is not installed), and each figure's ratio to R."""
    robots = figures["robots"]
    rows = [
        (f"{scene} parallel env, {robots} robots, ORCA for every robot", figures["with_orca"]),
        (f"{scene} parallel env alone (zero commands)", figures["env_only"]),
        *extra,
    ]

    def ratio(value: float) -> str:
        return "-" if pyrvo_loop is None else f"{value / pyrvo_loop:.2f}"

    lines = [_header([("what", "<"), ("robot-steps per second", ">"), ("x R", ">")])]
    lines += [f"| {label} | {value:,.0f} | {ratio(value)} |" for label, value in rows]
    lines.append(
        "| R: bare Python loop around pyrvo | pyrvo not installed | - |"
        if pyrvo_loop is None
        else f"| R: bare Python loop around pyrvo, {robots} agents | {pyrvo_loop:,.0f} | 1.00 |"
    )
    return "\n".join(lines)


EXAMPLE_RUNS_HEADER = _header(
    [
        ("example", "<"),
        ("solver", "<"),
        ("seed", ">"),
        ("agents", ">"),
        ("finished", "<"),
        ("finish time (s)", ">"),
        ("mean arrival (s)", ">"),
        ("min separation (m)", ">"),
        ("deepest in obstacle (m)", ">"),
        ("wall (s)", ">"),
        ("ms/step", ">"),
    ]
)
"""The header of the table of RVO2 example runs (a line per run: :func:`example_run_row`)."""


def example_run_row(example: Example, result: RunResult) -> str:
    """The line of one run of an RVO2 example (under :data:`EXAMPLE_RUNS_HEADER`)."""
    return _row(
        [
            example.name,
            result.solver,
            result.seed,
            example.starts.shape[0],
            result.finished,
            _or_dash(result.finish_time, ".2f"),
            f"{result.mean_arrival_time():.1f}",
            f"{result.min_separation:.3f}",
            _or_dash(result.max_obstacle_penetration, ".3f"),
            f"{result.wall_time:.2f}",
            f"{1e3 * result.wall_time / max(result.steps, 1):.3f}",
        ]
    )


def format_example_summary(results: Mapping[SolverName, Sequence[RunResult]]) -> str:
    """A markdown table of an example's runs per solver: how many finished, the median of
    their mean arrival times (s), the closest approach and the deepest obstacle overlap (m)."""
    lines = [
        _header(
            [
                ("solver", "<"),
                ("runs finished", ">"),
                ("median of mean arrival (s)", ">"),
                ("closest approach (m)", ">"),
                ("deepest in obstacle (m)", ">"),
            ]
        )
    ]
    for solver, runs in results.items():
        lines.append(
            _row(
                [
                    solver,
                    f"{sum(r.finished for r in runs)} of {len(runs)}",
                    f"{statistics.median(r.mean_arrival_time() for r in runs):.1f}",
                    f"{min(r.min_separation for r in runs):.4f}",
                    _or_dash(max(r.max_obstacle_penetration for r in runs), ".4f"),
                ]
            )
        )
    return "\n".join(lines)


SCENES_HEADER = _header(
    [
        ("scene", "<"),
        ("id", "<"),
        ("robots", ">"),
        ("static", ">"),
        ("dynamic", ">"),
        ("steps", ">"),
        ("picture", "<"),
    ]
)
"""The header of the table of built-in scenes (a line per scene: :func:`scene_row`)."""


def scene_row(
    name: str, env_id: str, robots: int, static: int, dynamic: int, steps: int, picture: str
) -> str:
    """The line of one scene: its name, environment id, robot and obstacle counts (static,
    dynamic), step budget and the path of its picture (``-``: none drawn)."""
    return _row([name, env_id, robots, static, dynamic, steps, picture])
