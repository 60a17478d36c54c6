"""The scene builders: each reads one part of a scene file (a validated :class:`Table`) into
the pieces of a :class:`~orca_env.scenes.spec.Scene`, plus the checks across parts.

:func:`orca_env.scenes.loader.load_scene` calls them; the schema they enforce is in
docs/scenes.md. Defaults that a :class:`Scene` field also has are read from the dataclass
(:func:`scene_default`), so each is written once.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from orca_env.core.constants import MAX_COORDINATE, MAX_RADIUS, MAX_SPEED, TIME_RANGE
from orca_env.core.geometry import polygon_signed_distance
from orca_env.core.obstacles import validate_polygon
from orca_env.core.proximity import polygons_clearance
from orca_env.scenes import layouts, maps
from orca_env.scenes.motions import MOTIONS
from orca_env.scenes.options import MAX_NOISE, MAX_ROBOTS
from orca_env.scenes.spec import (
    ActionMode,
    DynamicObstacleSpec,
    DynamicsKind,
    FreeRegion,
    OrcaParams,
    Scene,
    TaskKind,
    TaskSpec,
)
from orca_env.scenes.toml_table import Table

ROBOT_FIELDS = ("radius", "max_speed", "layout")
LAYOUT_FIELDS: dict[str, tuple[str, ...]] = {
    "circle": ("count", "circle_radius", "center", "start_angle_deg"),
    "list": ("positions",),
    "grid": ("rows", "cols", "spacing", "center", "goal_shift"),
    "groups": ("count", "groups"),
    "random": ("count", "area", "min_gap", "seed", "line_of_sight"),
}
MAP_FIELDS = ("file", "tolerance", "unknown", "resolution", "origin")
MOVINGAI_ONLY = ("resolution", "origin")
"""The ``[map]`` fields only a Moving AI ``.map`` takes (a ROS YAML has its own)."""
RESIZABLE_LAYOUTS = ("circle", "groups", "random")
LAYOUT_CENTER = (0.0, 0.0)
"""m, the default ``center`` of the ``circle`` and ``grid`` layouts."""
GROUP_FIELDS = ("start", "goal", "spacing", "row_length")
TASK_FIELDS: dict[str, tuple[str, ...]] = {
    "approach_orbit_return": (
        "center", "orbit_radius", "orbit_ring", "orbit_speed", "orbit_turns", "goal_tolerance",
    ),
    "goto": ("goals", "goal_tolerance"),
    "waypoints": ("waypoints", "goal_tolerance"),
}  # fmt: skip
ORCA_FIELDS = ("neighbor_dist", "max_neighbors", "time_horizon", "time_horizon_obst")
SENSING_FIELDS = ("noise_std", "range", "neighbors")
DYNAMICS_FIELDS = (
    "model", "max_accel", "max_angular_speed", "axle_length", "max_wheel_accel", "tracking_time",
    "action_mode",
)  # fmt: skip
OBSTACLE_FIELDS = ("vertices",)
DYNAMIC_FIELDS = ("motion", "radius", "max_speed", "start")
"""The fields of every dynamic obstacle; each motion adds its own (``Motion.fields``)."""
OVERLAP_TOLERANCE = 1e-9
"""m; touching discs (distance equal to the sum of radii) are allowed."""


def scene_default(name: str) -> Any:
    """The default of the :class:`Scene` field ``name``: the scene file's default too."""
    field = next(f for f in dataclasses.fields(Scene) if f.name == name)
    if field.default is dataclasses.MISSING:
        raise KeyError(f"Scene.{name} has no default")
    return field.default


def frozen(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only float64 copy."""
    out = np.array(arr, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Robots:
    """What ``[robots]`` gives: the layout's starts (N, 2) m, radius m, max speed m/s, the goals
    (N, 2) m the layout implies (None: none), and for ``random`` the area (4,) m and gap m."""

    layout: str
    starts: NDArray[np.float64]
    radius: float
    max_speed: float
    goals: NDArray[np.float64] | None  # what the layout implies, if anything
    random_area: NDArray[np.float64] | None = None
    random_min_gap: float | None = None
    random_region: FreeRegion | None = None
    random_line_of_sight: bool = False


@dataclass(frozen=True, eq=False)
class MapInput:
    """What ``[map]`` gives: the grid, its polygons (m), what its unknown cells are, the file."""

    grid: maps.OccupancyGrid
    obstacles: tuple[NDArray[np.float64], ...]
    unknown: str
    source: str


def read_map(t: Table, folder: Path) -> MapInput:
    """``[map]``: the map file (relative to ``folder``, the scene file's) turned into polygons."""
    t.reject_unknown(MAP_FIELDS)
    name = t.string("file")
    path = folder / name
    movingai = path.suffix == ".map"
    if not movingai:
        for key in MOVINGAI_ONLY:
            if t.has(key):
                raise t.error(key, "is only for a Moving AI .map (a ROS map's YAML gives it)")
    unknown = t.string("unknown", "blocked", choices=maps.UNKNOWN_CELLS)
    try:
        if movingai:
            origin = t.point("origin", (0.0, 0.0))
            grid = maps.load_map(
                path, t.number("resolution", gt=0.0), (float(origin[0]), float(origin[1]))
            )
        else:
            grid = maps.load_map(path)
    except FileNotFoundError:
        raise t.error(
            "file", f"{name!r}: no such file (paths are relative to the scene file)"
        ) from None
    except ValueError as exc:
        raise ValueError(f"{t.label}: {t.name('file')}: {exc}") from None
    tolerance = t.number("tolerance", grid.resolution / 2.0, ge=0.0)
    obstacles = maps.load_map_obstacles(grid, tolerance, unknown, f"{t.label}: map {name}")
    return MapInput(grid, obstacles, unknown, str(path.resolve()))


class NeighborCountWarning(UserWarning):
    """A scene's ``orca.max_neighbors`` is below the number of other entities it can have."""


def warn_few_neighbors(label: str, orca: OrcaParams, num_robots: int, num_dynamic: int) -> None:
    """Warn when ORCA may ignore a close entity: ``max_neighbors`` below N - 1 + M.

    ORCA then builds half-planes for the ``max_neighbors`` nearest only, and a robot can run
    into the next one (measured on the scene versions that had 10: the true-state oracle's
    residual contacts in ``crossing`` went from 10 % of episodes to 0 % with 20).
    """
    others = num_robots - 1 + num_dynamic
    if orca.max_neighbors < others:
        warnings.warn(
            f"{label}: orca.max_neighbors = {orca.max_neighbors} is below the {others} other "
            f"entities a robot can meet ({num_robots - 1} robots, {num_dynamic} dynamic "
            "obstacles): ORCA ignores all but the nearest max_neighbors",
            NeighborCountWarning,
            stacklevel=4,
        )


DENSE_SENSING_LIMIT = 1000
"""Robots plus dynamic obstacles above which a scene that measures every entity (no
``sensing_neighbors``) warns: the dense measurement is N x (N + M). Measured with ``random``
on 2 cores: 1,000 robots 0.11 s and 230 MB a step, 2,000 robots 0.35 s and 380 MB, 10,000
robots 11 s and 5 GB."""


class DenseSensingWarning(UserWarning):
    """A scene of many robots measures every entity: ``sensing_neighbors`` bounds it."""


def warn_dense_sensing(
    label: str, num_robots: int, num_dynamic: int, sensing_neighbors: int | None
) -> None:
    """Warn when more than :data:`DENSE_SENSING_LIMIT` entities are measured densely."""
    entities = num_robots + num_dynamic
    if sensing_neighbors is None and entities > DENSE_SENSING_LIMIT:
        warnings.warn(
            f"{label}: each of {num_robots} robots measures all {entities} entities (the dense "
            "measurement grows with the square of the count: 10,000 robots take 11 s and 5 GB "
            "a step); the option sensing_neighbors=K (e.g. 16) measures the K nearest instead",
            DenseSensingWarning,
            stacklevel=4,
        )


def read_robots(
    t: Table,
    num_robots: int | None,
    obstacles: tuple[NDArray[np.float64], ...],
    grid_map: MapInput | None = None,
    clearance: float | None = None,
    movers: tuple[DynamicObstacleSpec, ...] = (),
) -> Robots:
    """``[robots]`` and its layout; ``num_robots`` and ``clearance`` are the options (None: the
    file's count and ``min_gap``). On a map (``grid_map``) a ``random`` layout draws in the
    map's reachable free cells, its ``area`` defaults to the map's bounds and is not scaled by
    ``num_robots``; the drawn starts keep clear of the dynamic obstacles' (``movers``) starts
    and the goals of their lanes (:func:`~orca_env.scenes.layouts.goals_keep_off`)."""
    every = {f for fields in LAYOUT_FIELDS.values() for f in fields}
    t.reject_unknown((*ROBOT_FIELDS, *sorted(every)))
    layout = t.string("layout", choices=LAYOUT_FIELDS)
    t.reject_unused((*ROBOT_FIELDS, *LAYOUT_FIELDS[layout]), f"layout {layout!r}")
    radius = t.number("radius", gt=0.0, le=MAX_RADIUS)
    max_speed = t.number("max_speed", gt=0.0, le=MAX_SPEED)

    def count() -> int:
        file_count = t.integer("count", ge=1, le=MAX_ROBOTS)
        return file_count if num_robots is None else num_robots

    goals: NDArray[np.float64] | None = None
    if layout == "circle":
        center = t.point("center", LAYOUT_CENTER)
        starts = layouts.ring(
            count(),
            t.number("circle_radius", gt=0.0),
            center,
            math.radians(t.number("start_angle_deg", 0.0)),
        )
        goals = layouts.antipodes(starts, center)
    elif layout == "list":
        starts = t.points("positions")
        if starts.shape[0] > MAX_ROBOTS:
            raise t.error(
                "positions", f"has {starts.shape[0]:,} robots, more than the maximum {MAX_ROBOTS:,}"
            )
    elif layout == "grid":
        rows, cols = t.integer("rows", ge=1), t.integer("cols", ge=1)
        if rows * cols > MAX_ROBOTS:
            raise t.error(
                "rows",
                f"x robots.cols = {rows} x {cols} = {rows * cols:,} robots, more than the "
                f"maximum {MAX_ROBOTS:,}",
            )
        spacing = t.point("spacing")
        if not (spacing > 0.0).all():
            raise t.error("spacing", f"must be > 0 in both axes, got {spacing.tolist()}")
        starts = layouts.grid(rows, cols, spacing, t.point("center", LAYOUT_CENTER))
        if t.has("goal_shift"):
            goals = starts + t.point("goal_shift")
    elif layout == "groups":
        n = count()
        specs = []
        group_tables = t.tables("groups")
        if not group_tables:
            raise t.error("groups", "is required: at least one [[robots.groups]] table")
        for g in group_tables:
            g.reject_unknown(GROUP_FIELDS)
            start, goal = g.point("start"), g.point("goal")
            if np.array_equal(start, goal):
                raise g.error("goal", f"must differ from start, both are {start.tolist()}")
            specs.append(
                layouts.Group(
                    start=(float(start[0]), float(start[1])),
                    goal=(float(goal[0]), float(goal[1])),
                    spacing=g.number("spacing", gt=0.0),
                    row_length=g.integer("row_length", ge=1),
                )
            )
        starts, goals = layouts.groups(n, specs)
    else:  # random
        file_count = t.integer("count", ge=1, le=MAX_ROBOTS)
        n = file_count if num_robots is None else num_robots
        region = None
        if grid_map is None:
            area = t.area("area")
            if n != file_count:
                area = layouts.scale_area(area, math.sqrt(n / file_count))
        else:
            area = t.area("area", grid_map.grid.bounds)
            region = maps.free_region(grid_map.grid, radius, grid_map.unknown)
        min_gap = t.number("min_gap", scene_default("random_min_gap"), ge=0.0)
        if clearance is not None:
            min_gap = clearance
        seed = t.integer("seed", 0, ge=0)
        sight = t.boolean("line_of_sight", scene_default("random_line_of_sight"))
        try:
            starts, goals = layouts.random_starts_goals(
                np.random.default_rng(seed),
                n,
                area,
                radius,
                min_gap,
                obstacles,
                region=region,
                keep_clear=layouts.starts_keep_off(movers),
                goals_keep_off=layouts.goals_keep_off(movers),
                line_of_sight=sight,
            )
        except ValueError as exc:
            raise ValueError(f"{t.label}: robots: {exc}") from None
        return Robots(layout, starts, radius, max_speed, goals, area, min_gap, region, sight)

    if clearance is not None:
        raise ValueError(
            f"{t.label}: option clearance applies to drawn layouts (robots.layout = 'random'), "
            f"not to robots.layout = {layout!r}"
        )

    if num_robots is not None and layout not in RESIZABLE_LAYOUTS and num_robots != len(starts):
        raise ValueError(
            f"{t.label}: the scene has a fixed robot count ({len(starts)} robots, "
            f"robots.layout = {layout!r}); option num_robots = {num_robots} cannot change it "
            f"(layouts {', '.join(RESIZABLE_LAYOUTS)} can be resized)"
        )
    for what, points in (("start", starts), ("goal", goals)):
        if points is not None and np.abs(points).max() > MAX_COORDINATE:
            raise ValueError(
                f"{t.label}: robots: the layout puts a {what} at {np.abs(points).max():g} m, "
                f"outside the solver's coordinate range (+-{MAX_COORDINATE:g} m)"
            )
    return Robots(layout, starts, radius, max_speed, goals)


def read_task(t: Table, robots: Robots) -> TaskSpec:
    """``[task]`` and its kind's fields, checked against the robots (goal counts, speed)."""
    every = {f for fields in TASK_FIELDS.values() for f in fields}
    t.reject_unknown(("kind", *sorted(every)))
    kind: TaskKind = t.string("kind", choices=get_args(TaskKind))  # type: ignore[assignment]
    t.reject_unused(("kind", *TASK_FIELDS[kind]), f"task kind {kind!r}")
    n = robots.starts.shape[0]
    tolerance = t.number("goal_tolerance", gt=0.0)
    if kind == "approach_orbit_return":
        orbit_radius = t.number("orbit_radius", gt=0.0)
        return TaskSpec(
            kind=kind,
            center=frozen(t.point("center")),
            orbit_radius=orbit_radius,
            orbit_ring=t.number("orbit_ring", gt=0.0, lt=orbit_radius),
            orbit_speed=t.number("orbit_speed", gt=0.0, le=robots.max_speed),
            orbit_turns=t.number("orbit_turns", gt=0.0),
            goal_tolerance=tolerance,
        )
    if kind == "goto":
        raw = t.raw("goals")
        if isinstance(raw, str):
            if raw != "layout":
                raise t.error("goals", f'must be "layout" or [[x, y], ...], got {raw!r}')
            if robots.goals is None:
                raise t.error(
                    "goals",
                    f'= "layout", but robots.layout {robots.layout!r} implies no goals; '
                    "give them as [[x, y], ...]",
                )
            goals = robots.goals
        else:
            goals = t.points("goals")
            if goals.shape[0] != n:
                raise t.error("goals", f"has {goals.shape[0]} goals but there are {n} robots")
        return TaskSpec(kind=kind, goals=frozen(goals), goal_tolerance=tolerance)
    arr = t.array("waypoints", what="[[x, y], ...] or one such list per robot")
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 1:
        arr = np.broadcast_to(arr, (n, *arr.shape)).copy()
    elif not (arr.ndim == 3 and arr.shape[2] == 2 and arr.shape[1] >= 1):
        raise t.error(
            "waypoints", f"must be [[x, y], ...] or one such list per robot, got shape {arr.shape}"
        )
    if arr.shape[0] != n:
        raise t.error("waypoints", f"has {arr.shape[0]} lists but there are {n} robots")
    return TaskSpec(kind=kind, waypoints=frozen(arr), goal_tolerance=tolerance)


def read_orca(t: Table) -> OrcaParams:
    """``[orca]``: every field is required."""
    t.reject_unknown(ORCA_FIELDS)
    return OrcaParams(
        neighbor_dist=t.number("neighbor_dist", gt=0.0),
        max_neighbors=t.integer("max_neighbors", ge=1),
        time_horizon=t.number("time_horizon", gt=0.0, le=TIME_RANGE[1]),
        time_horizon_obst=t.number("time_horizon_obst", ge=TIME_RANGE[0], le=TIME_RANGE[1]),
    )


def read_sensing(t: Table) -> dict[str, Any]:
    """``[sensing]``: the :class:`Scene` fields ``noise_std``, ``sensing_range`` and
    ``sensing_neighbors`` (key ``neighbors``, absent: every entity in range)."""
    t.reject_unknown(SENSING_FIELDS)
    return {
        "noise_std": t.number("noise_std", scene_default("noise_std"), ge=0.0, le=MAX_NOISE),
        "sensing_range": t.number("range", scene_default("sensing_range"), gt=0.0, allow_inf=True),
        "sensing_neighbors": t.integer("neighbors", ge=1) if "neighbors" in t.data else None,
    }


def read_dynamics(t: Table) -> dict[str, Any]:
    """``[dynamics]``: the :class:`Scene` fields ``dynamics``, ``max_accel``,
    ``max_angular_speed``, ``axle_length`` (absent: the robot's diameter), ``max_wheel_accel``,
    ``tracking_time`` and ``action_mode``."""
    t.reject_unknown(DYNAMICS_FIELDS)
    return {
        "dynamics": t.string("model", scene_default("dynamics"), choices=get_args(DynamicsKind)),
        "max_accel": t.number("max_accel", scene_default("max_accel"), gt=0.0),
        "max_angular_speed": t.number(
            "max_angular_speed", scene_default("max_angular_speed"), gt=0.0
        ),
        "axle_length": (
            t.number("axle_length", gt=0.0, le=MAX_RADIUS) if "axle_length" in t.data else None
        ),
        "max_wheel_accel": t.number("max_wheel_accel", scene_default("max_wheel_accel"), gt=0.0),
        "tracking_time": t.number(
            "tracking_time", scene_default("tracking_time"), gt=0.0, le=TIME_RANGE[1]
        ),
        "action_mode": t.string(
            "action_mode", scene_default("action_mode"), choices=get_args(ActionMode)
        ),
    }


def read_obstacle(t: Table) -> NDArray[np.float64]:
    """One ``[[obstacles]]`` table: its (K, 2) vertices, m, validated (counter-clockwise)."""
    t.reject_unknown(OBSTACLE_FIELDS)
    vertices = t.points("vertices")
    return validate_polygon(vertices, name=f"{t.label}: {t.name('vertices')}")


def read_dynamic_obstacle(t: Table, obstacle_speed: float | None) -> DynamicObstacleSpec:
    """One ``[[dynamic_obstacles]]`` table; its motion (:data:`~orca_env.scenes.motions.MOTIONS`)
    reads and validates its own fields. ``obstacle_speed`` (m/s) is the option, if given."""
    every = {f for motion in MOTIONS.values() for f in motion.fields}
    t.reject_unknown((*DYNAMIC_FIELDS, *sorted(every)))
    name = t.string("motion", choices=MOTIONS)
    motion = MOTIONS[name]
    t.reject_unused((*DYNAMIC_FIELDS, *motion.fields), f"motion {name!r}")
    radius = t.number("radius", gt=0.0, le=MAX_RADIUS)
    max_speed = t.number("max_speed", gt=0.0, le=MAX_SPEED)
    values = motion.read(t, radius, max_speed)
    if obstacle_speed is not None:
        values = motion.with_max_speed(values, obstacle_speed)
        max_speed = obstacle_speed
    fields: dict[str, Any] = {
        k: frozen(v) if isinstance(v, np.ndarray) else v for k, v in values.items()
    }
    return DynamicObstacleSpec(motion=name, radius=radius, max_speed=max_speed, **fields)


def check_clearances(
    label: str,
    robots: Robots,
    task: TaskSpec,
    obstacles: tuple[NDArray[np.float64], ...],
    movers: tuple[DynamicObstacleSpec, ...],
) -> None:
    """Nothing overlaps at start; goals and waypoints leave room for a robot."""
    r = robots.radius
    pair = _closest_overlap(robots.starts, 2.0 * r)
    if pair is not None:
        i, j, d = pair
        raise ValueError(
            f"{label}: robots: robots {i} and {j} overlap at start ({d:.4g} m apart, closer "
            f"than 2 x radius = {2 * r:g} m); space them out or use fewer robots"
        )
    targets: list[tuple[str, NDArray[np.float64]]] = [("robots: the start of robot", robots.starts)]
    if task.goals is not None:
        targets.append(("task.goals: the goal of robot", task.goals))
    if task.waypoints is not None:
        targets.append(("task.waypoints: a waypoint of robot", task.waypoints.reshape(-1, 2)))
    limit = r - OVERLAP_TOLERANCE
    all_clear = all((polygons_clearance(pts, obstacles) >= limit).all() for _, pts in targets)
    for k, poly in enumerate(() if all_clear else obstacles):  # which one, for the message
        for what, pts in targets:
            clearance = polygon_signed_distance(pts, poly)
            bad = np.flatnonzero(clearance < r - OVERLAP_TOLERANCE)
            if bad.size:
                i = int(bad[0])
                who = i if pts is not task.waypoints else i // task.waypoints.shape[1]
                raise ValueError(
                    f"{label}: {what} {who} at {pts[i].tolist()} overlaps obstacles[{k}] "
                    f"(clearance {clearance[i]:.4g} m < robot radius {r:g} m)"
                )
    for m, mover in enumerate(movers):
        name = f"dynamic_obstacles[{m}].start"
        d = np.hypot(*(robots.starts - mover.start).T)
        bad = np.flatnonzero(d < r + mover.radius - OVERLAP_TOLERANCE)
        if bad.size:
            raise ValueError(
                f"{label}: {name} {mover.start.tolist()} overlaps robot {int(bad[0])} at start "
                f"({d[bad[0]]:.4g} m apart < {r + mover.radius:g} m)"
            )
        clear = (
            polygons_clearance(mover.start[None, :], obstacles)[0]
            >= mover.radius - OVERLAP_TOLERANCE
        )
        for k, poly in enumerate(() if clear else obstacles):
            gap = float(polygon_signed_distance(mover.start[None, :], poly)[0])
            if gap < mover.radius - OVERLAP_TOLERANCE:
                raise ValueError(
                    f"{label}: {name} {mover.start.tolist()} overlaps obstacles[{k}] "
                    f"(clearance {gap:.4g} m < radius {mover.radius:g} m)"
                )
        for o in range(m):
            other = movers[o]
            gap = float(np.hypot(*(mover.start - other.start)))
            if gap < mover.radius + other.radius - OVERLAP_TOLERANCE:
                raise ValueError(
                    f"{label}: {name} overlaps dynamic_obstacles[{o}] at start ({gap:.4g} m apart)"
                )


def _closest_overlap(points: NDArray[np.float64], min_dist: float) -> tuple[int, int, float] | None:
    """The first pair (i < j) closer than ``min_dist``, with its distance, or None."""
    n = points.shape[0]
    limit = (min_dist - OVERLAP_TOLERANCE) ** 2
    chunk = 512
    for s in range(0, n, chunk):
        block = points[s : s + chunk]
        diff = block[:, None, :] - points[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        rows = np.arange(block.shape[0])
        d2[rows[:, None] + s >= np.arange(n)[None, :]] = np.inf  # keep j > i only
        hit = np.argwhere(d2 < limit)
        if hit.size:
            i, j = (int(v) for v in hit[0])
            return s + i, j, math.sqrt(float(d2[i, j]))
    return None
