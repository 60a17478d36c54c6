"""Scenes from TOML files: :func:`load_scene` reads, validates and applies options.

A scene is a built-in name (a file in ``orca_env/scenes/data/``, see :func:`list_scenes`) or the
path of a user's file in the same format, validated the same way. Every error is a
``ValueError`` whose message starts with the file and names the dotted field, e.g.
``scene1.toml: robots.radius must be > 0, got -0.1``; unknown fields are rejected with a
close-match suggestion (``unknown field 'robots.radus' (did you mean 'radius'?)``), and so are
fields the chosen layout, task kind or motion does not use.

Schema (units in brackets; "req." = required, otherwise the default is given):

Top level

| field | type | unit | default | meaning |
|---|---|---|---|---|
| `id` | string | - | req. | scene name, `[a-z][a-z0-9_]*`; a built-in's id is its file name |
| `version` | int >= 0 | - | req. | bumped when the scene changes what it measures |
| `description` | string | - | req. | one paragraph |
| `time_step` | float > 0 | s | req. | simulation step |
| `max_cycles` | int > 0 | steps | req. | steps before truncation |

`[robots]` (req.): `radius` (float > 0, m, req.), `max_speed` (float > 0, m/s, req.),
`layout` (req.), and the layout's fields:

| layout | field | type | unit | default | meaning |
|---|---|---|---|---|---|
| `circle` | `count` | int > 0 | - | req. | robots, evenly spaced counter-clockwise |
| | `circle_radius` | float > 0 | m | req. | circle radius |
| | `center` | [x, y] | m | [0, 0] | circle centre; goto goals `"layout"` = antipodes |
| | `start_angle_deg` | float | deg | 0 | angle of robot 0 from +x |
| `list` | `positions` | [[x, y], ...] | m | req. | fixed starts (fixed count) |
| `grid` | `rows`, `cols` | int > 0 | - | req. | rows along y, columns along x (fixed count) |
| | `spacing` | [dx, dy] > 0 | m | req. | column and row spacing |
| | `center` | [x, y] | m | [0, 0] | grid centre |
| | `goal_shift` | [dx, dy] | m | none | goals `"layout"` = starts + goal_shift |
| `groups` | `count` | int > 0 | - | req. | robots, split evenly, first groups take the rest |
| | `[[robots.groups]]` | tables | - | req. | one per group, with the 4 fields below |
| | `groups[k].start` | [x, y] | m | req. | centre of the front row |
| | `groups[k].goal` | [x, y] | m | req. | centre of the goal block's near row |
| | `groups[k].spacing` | float > 0 | m | req. | between neighbours and between rows |
| | `groups[k].row_length` | int > 0 | - | req. | robots per row, across the heading |
| `random` | `count` | int > 0 | - | req. | robots; starts and goals drawn at every reset |
| | `area` | [x0, y0, x1, y1] | m | req. | drawing area for `count` robots |
| | `min_gap` | float >= 0 | m | 0 | free space between drawn discs |
| | `seed` | int >= 0 | - | 0 | seed of the layout stored in the `Scene` |

Layouts `circle`, `groups` and `random` are generated: the `num_robots` option replaces
`count` (for `random` the area is scaled about its centre to keep the density, robots/m²);
`list` and `grid` have a fixed robot count.

Limits: a scene has at most `MAX_ROBOTS` (10,000) robots (`count`, `rows` x `cols`, the
`positions`, the `num_robots` option) and at most `MAX_CYCLES` (10,000,000) steps
(`max_cycles`, the option, and the count a `time_step` option rescales it to); beyond them the
error names the file and the field or option.

`[task]` (req.): `kind` and its fields.

| kind | field | type | unit | meaning (all req.) |
|---|---|---|---|---|
| `approach_orbit_return` | `center` | [x, y] | m | point to orbit |
| | `orbit_radius` | float > 0 | m | orbiting starts closer than this to the centre |
| | `orbit_ring` | 0 < float < orbit_radius | m | radius the orbit is steered to |
| | `orbit_speed` | 0 < float <= robots.max_speed | m/s | tangential speed, counter-clockwise |
| | `orbit_turns` | float > 0 | rev | revolutions before returning to the start |
| | `goal_tolerance` | float > 0 | m | the start counts as reached within this |
| `goto` | `goals` | `"layout"` or [[x, y], ...] | m | one goal per robot |
| | `goal_tolerance` | float > 0 | m | a goal counts as reached within this |
| `waypoints` | `waypoints` | [[x, y], ...] or [[[x, y], ...], ...] | m | shared, or per robot |
| | `goal_tolerance` | float > 0 | m | a waypoint counts as reached within this |

`[orca]` (req., all fields req.): `neighbor_dist` (float > 0, m), `max_neighbors` (int > 0),
`time_horizon` (float > 0, s), `time_horizon_obst` (float > 0, s). Keep `neighbor_dist` at least
`2 * max_speed * time_horizon` (docs/design.md, pitfalls: shorter lets agents overlap); the
built-in scenes do, except `blocks`, which keeps RVO2's numbers.

`[sensing]`: `noise_std` (float >= 0, m, per axis, default 0.01), `range` (float > 0 or `inf`, m,
default `inf`).

`[dynamics]`: `model` (`holonomic` | `holonomic_accel` | `unicycle`, default `holonomic`),
`max_accel` (float > 0, m/s², default 2.0), `max_angular_speed` (float > 0, rad/s, default 4.0).

`[[obstacles]]`: `vertices` ([[x, y], ...], m, req.), counter-clockwise, >= 2 vertices (2 = a
segment), not self-intersecting.

`[[dynamic_obstacles]]`: `motion`, `radius` (float > 0, m), `max_speed` (float > 0, m/s) (all
req.), `start` ([x, y], m; req. except for `back_and_forth` and `waypoints`, where it defaults to
`points[0]`) and per motion:

| motion | field | type | unit | meaning (req.) |
|---|---|---|---|---|
| `bounce` | `velocity` | [vx, vy], 0 < speed <= max_speed | m/s | initial velocity |
| | `area` | [x0, y0, x1, y1] | m | walls; the disc starts inside |
| `back_and_forth` | `points` | 2 x [x, y] | m | the two ends |
| `waypoints` | `points` | >= 2 x [x, y] | m | loop |
| `random_waypoints` | `area` | [x0, y0, x1, y1] | m | targets are drawn inside |
| `pursue` | - | - | - | heads for the nearest robot |

On load, robots must not overlap each other, static obstacles or dynamic obstacles at start, goto
goals and waypoints must leave room for a robot outside static obstacles, and goal counts must
match the robots.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import sys
import warnings
from collections.abc import Collection, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from orca_env.core.geometry import polygon_signed_distance
from orca_env.core.obstacles import validate_polygon
from orca_env.scenes import layouts
from orca_env.scenes.spec import (
    DynamicObstacleSpec,
    DynamicsKind,
    FinishedKind,
    MotionKind,
    OrcaParams,
    Scene,
    TaskKind,
    TaskSpec,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 needs the tomli backport
    import tomli as tomllib

DATA_DIR = Path(__file__).parent / "data"
"""Folder of the built-in scene files."""

_ID_PATTERN = re.compile(r"[a-z][a-z0-9_]*")
_MISSING: Any = object()

_TOP_FIELDS = (
    "id", "version", "description", "time_step", "max_cycles", "robots", "task", "orca",
    "sensing", "dynamics", "obstacles", "dynamic_obstacles",
)  # fmt: skip
_ROBOT_FIELDS = ("radius", "max_speed", "layout")
_LAYOUT_FIELDS: dict[str, tuple[str, ...]] = {
    "circle": ("count", "circle_radius", "center", "start_angle_deg"),
    "list": ("positions",),
    "grid": ("rows", "cols", "spacing", "center", "goal_shift"),
    "groups": ("count", "groups"),
    "random": ("count", "area", "min_gap", "seed"),
}
_RESIZABLE_LAYOUTS = ("circle", "groups", "random")
_GROUP_FIELDS = ("start", "goal", "spacing", "row_length")
_TASK_FIELDS: dict[str, tuple[str, ...]] = {
    "approach_orbit_return": (
        "center", "orbit_radius", "orbit_ring", "orbit_speed", "orbit_turns", "goal_tolerance",
    ),
    "goto": ("goals", "goal_tolerance"),
    "waypoints": ("waypoints", "goal_tolerance"),
}  # fmt: skip
_ORCA_FIELDS = ("neighbor_dist", "max_neighbors", "time_horizon", "time_horizon_obst")
_SENSING_FIELDS = ("noise_std", "range")
_DYNAMICS_FIELDS = ("model", "max_accel", "max_angular_speed")
_OBSTACLE_FIELDS = ("vertices",)
_DYNAMIC_FIELDS = ("motion", "radius", "max_speed", "start")
_MOTION_FIELDS: dict[str, tuple[str, ...]] = {
    "bounce": ("velocity", "area"),
    "back_and_forth": ("points",),
    "waypoints": ("points",),
    "random_waypoints": ("area",),
    "pursue": (),
}
_OVERLAP_TOLERANCE = 1e-9
"""m; touching discs (distance equal to the sum of radii) are allowed."""


MAX_ROBOTS = 10_000
"""The most robots a scene may have (file fields and the ``num_robots`` option)."""
MAX_CYCLES = 10_000_000
"""The most steps an episode may last (``max_cycles``, given or rescaled by ``time_step``)."""


def list_scenes() -> list[str]:
    """Names of the built-in scenes, sorted."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


SCENE_OPTIONS = (
    "num_robots",
    "noise_std",
    "sensing_range",
    "dynamics",
    "obstacle_speed",
    "time_step",
    "max_cycles",
    "finished_robots",
)
"""The options :func:`load_scene` applies to a scene (its keyword arguments)."""


def load_scene(
    scene: str | os.PathLike[str],
    *,
    num_robots: int | None = None,
    noise_std: float | None = None,
    sensing_range: float | None = None,
    dynamics: str | None = None,
    obstacle_speed: float | None = None,
    time_step: float | None = None,
    max_cycles: int | None = None,
    finished_robots: str | None = None,
) -> Scene:
    """Read, validate and return a scene, with options applied.

    Args:
        scene: a built-in name (see :func:`list_scenes`) or the path of a TOML file.
        num_robots: robot count for generated layouts (``circle``, ``groups``, ``random``);
            a fixed layout (``list``, ``grid``) accepts only its own count.
        noise_std: m, position measurement noise per axis (>= 0).
        sensing_range: m, measurement range (> 0, ``inf`` for everything).
        dynamics: ``holonomic``, ``holonomic_accel`` or ``unicycle``.
        obstacle_speed: m/s, the max speed of every dynamic obstacle (> 0); a ``bounce``
            obstacle's initial velocity is rescaled to this speed.
        time_step: s (> 0); unless ``max_cycles`` is given too, the step budget is rescaled
            so that the episode keeps its duration in seconds.
        max_cycles: steps before truncation (> 0).
        finished_robots: what a robot does once its task is done (see
            :class:`~orca_env.scenes.spec.Scene`): ``parked`` (default), ``cooperative`` or
            ``rvo2``.

    Raises:
        ValueError: an unknown name, invalid TOML, or a field or option that fails validation;
            the message names the file and the field.
        FileNotFoundError: a path that does not exist.
        IsADirectoryError: a path that is a folder.
    """
    path, label, builtin_id = _resolve(scene)
    options = _Options.check(
        label,
        num_robots=num_robots,
        noise_std=noise_std,
        sensing_range=sensing_range,
        dynamics=dynamics,
        obstacle_speed=obstacle_speed,
        time_step=time_step,
        max_cycles=max_cycles,
        finished_robots=finished_robots,
    )
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{label}: invalid TOML: {exc}") from None
    return _build(_Table(label, data, ""), str(path.resolve()), builtin_id, options)


def _resolve(scene: str | os.PathLike[str]) -> tuple[Path, str, str | None]:
    """(path, label for messages, built-in id or None)."""
    if isinstance(scene, str) and not scene.endswith(".toml") and not re.search(r"[/\\]", scene):
        path = DATA_DIR / f"{scene}.toml"
        if not path.is_file():
            names = list_scenes()
            close = difflib.get_close_matches(scene, names, n=1)
            maybe = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"unknown scene {scene!r}{maybe}; built-in scenes: {', '.join(names)}; "
                "or give the path of a .toml file"
            )
        return path, path.name, scene
    path = Path(scene)
    if path.is_dir():
        raise IsADirectoryError(f"scene file {str(path)!r} is a directory, not a TOML file")
    if not path.is_file():
        builtin = path.parent == Path() and path.stem in list_scenes()
        hint = f" (for the built-in scene, pass {path.stem!r})" if builtin else ""
        raise FileNotFoundError(f"scene file {str(path)!r} does not exist{hint}")
    return path, str(path), None


@dataclass(frozen=True)
class _Options:
    """The keyword options of :func:`load_scene`, validated."""

    num_robots: int | None
    noise_std: float | None
    sensing_range: float | None
    dynamics: DynamicsKind | None
    obstacle_speed: float | None
    time_step: float | None
    max_cycles: int | None
    finished_robots: FinishedKind | None

    @classmethod
    def check(cls, label: str, **values: Any) -> _Options:
        def fail(name: str, what: str) -> ValueError:
            return ValueError(f"{label}: option {name} {what}, got {values[name]!r}")

        for name, most in (("num_robots", MAX_ROBOTS), ("max_cycles", MAX_CYCLES)):
            v = values[name]
            if v is not None and (_is_bool(v) or not isinstance(v, (int, np.integer)) or v <= 0):
                raise fail(name, "must be a positive integer")
            if v is not None and v > most:
                raise fail(name, f"must be <= {most:,} (the maximum)")
        for name, lower, inclusive in (
            ("noise_std", 0.0, True),
            ("sensing_range", 0.0, False),
            ("obstacle_speed", 0.0, False),
            ("time_step", 0.0, False),
        ):
            v = values[name]
            if v is None:
                continue
            if _is_bool(v) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise fail(name, "must be a number")
            allow_inf = name == "sensing_range"
            if math.isnan(v) or (math.isinf(v) and not allow_inf):
                raise fail(name, "must be finite")
            if (v < lower) if inclusive else (v <= lower):
                raise fail(name, f"must be {'>=' if inclusive else '>'} {lower:g}")
        kinds = get_args(DynamicsKind)
        if values["dynamics"] is not None and values["dynamics"] not in kinds:
            raise fail("dynamics", f"must be one of {', '.join(kinds)}")
        finished = get_args(FinishedKind)
        if values["finished_robots"] is not None and values["finished_robots"] not in finished:
            raise fail("finished_robots", f"must be one of {', '.join(finished)}")

        def as_float(k: str) -> float | None:
            return None if values[k] is None else float(values[k])

        def as_int(k: str) -> int | None:
            return None if values[k] is None else int(values[k])

        return cls(
            dynamics=values["dynamics"],
            finished_robots=values["finished_robots"],
            noise_std=as_float("noise_std"),
            sensing_range=as_float("sensing_range"),
            obstacle_speed=as_float("obstacle_speed"),
            time_step=as_float("time_step"),
            num_robots=as_int("num_robots"),
            max_cycles=as_int("max_cycles"),
        )


class _Table:
    """One TOML table with typed, validated accessors; errors name ``label`` and the field."""

    def __init__(self, label: str, data: Any, path: str) -> None:
        self.label = label
        self.path = path
        if not isinstance(data, dict):
            raise ValueError(f"{label}: {path} must be a table, got {_type_name(data)}")
        self.data: dict[str, Any] = data

    def name(self, key: str) -> str:
        """The dotted field name of ``key``."""
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, what: str) -> ValueError:
        """``<file>: <field> <what>``."""
        return ValueError(f"{self.label}: {self.name(key)} {what}")

    def reject_unknown(self, allowed: Collection[str]) -> None:
        """Fail on the first key outside ``allowed``, suggesting the closest allowed one."""
        for key in self.data:
            if key not in allowed:
                hint = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
                tail = (
                    f"did you mean {hint[0]!r}?" if hint else f"known: {', '.join(sorted(allowed))}"
                )
                raise ValueError(f"{self.label}: unknown field {self.name(key)!r} ({tail})")

    def reject_unused(self, allowed: Collection[str], by: str) -> None:
        """Fail on a known key that ``by`` (e.g. ``layout 'grid'``) does not use."""
        for key in self.data:
            if key not in allowed:
                raise self.error(key, f"is not used by {by} (its fields: {', '.join(allowed)})")

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise ValueError(f"{self.label}: {self.name(key)} is required")
        return default

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        allow_inf: bool = False,
    ) -> float:
        """A float (TOML int or float, not a boolean), finite unless ``allow_inf``."""
        value = self._get(key, default)
        if key not in self.data:
            return float(value)
        if _is_bool(value) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {_describe(value)}")
        v = float(value)
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise self.error(key, f"must be finite, got {value!r}")
        for bound, ok, sign in (
            (gt, lambda b: v > b, ">"),
            (ge, lambda b: v >= b, ">="),
            (lt, lambda b: v < b, "<"),
            (le, lambda b: v <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                raise self.error(key, f"must be {sign} {bound:g}, got {value!r}")
        return v

    def integer(
        self, key: str, default: Any = _MISSING, *, ge: int | None = None, le: int | None = None
    ) -> int:
        """An integer (not a boolean, not a float), ``ge <= value <= le`` when given."""
        value = self._get(key, default)
        if key not in self.data:
            return int(value)
        if _is_bool(value) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {_describe(value)}")
        if ge is not None and value < ge:
            raise self.error(key, f"must be >= {ge}, got {value!r}")
        if le is not None and value > le:
            raise self.error(key, f"must be <= {le:,} (the maximum), got {value!r}")
        return value

    def string(
        self, key: str, default: Any = _MISSING, *, choices: Iterable[str] | None = None
    ) -> str:
        """A string, one of ``choices`` when given."""
        value = self._get(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {_describe(value)}")
        if choices is not None:
            options = list(choices)
            if value not in options:
                hint = difflib.get_close_matches(value, options, n=1)
                maybe = f" (did you mean {hint[0]!r}?)" if hint else ""
                raise self.error(key, f"must be one of {', '.join(options)}, got {value!r}{maybe}")
        return value

    def array(self, key: str, default: Any = _MISSING, *, what: str) -> NDArray[np.float64]:
        """A rectangular nested array of numbers (``what`` describes the expected shape)."""
        value = self._get(key, default)
        if key not in self.data:
            return np.asarray(value, dtype=np.float64)
        if not isinstance(value, list) or not _all_numbers(value):
            raise self.error(key, f"must be {what} (numbers), got {_describe(value)}")
        try:
            arr = np.array(value, dtype=np.float64)
        except ValueError:
            raise self.error(key, f"must be {what}; its rows have different lengths") from None
        if not np.isfinite(arr).all():
            raise self.error(key, "must contain finite numbers only")
        return arr

    def point(self, key: str, default: Any = _MISSING) -> NDArray[np.float64]:
        """A (2,) array from ``[x, y]``."""
        arr = self.array(key, default, what="[x, y]")
        if arr.shape != (2,):
            raise self.error(key, f"must be [x, y] (2 numbers), got shape {arr.shape}")
        return arr

    def points(self, key: str, default: Any = _MISSING, *, min_count: int = 1) -> NDArray:
        """A (K, 2) array from ``[[x, y], ...]`` with K >= ``min_count``."""
        arr = self.array(key, default, what="a list of [x, y] points")
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise self.error(key, f"must be a list of [x, y] points, got shape {arr.shape}")
        if arr.shape[0] < min_count:
            raise self.error(key, f"needs at least {min_count} points, got {arr.shape[0]}")
        return arr

    def area(self, key: str, default: Any = _MISSING) -> NDArray[np.float64]:
        """A (4,) array ``[x_min, y_min, x_max, y_max]`` with positive width and height."""
        arr = self.array(key, default, what="[x_min, y_min, x_max, y_max]")
        if arr.shape != (4,):
            raise self.error(key, f"must be [x_min, y_min, x_max, y_max], got shape {arr.shape}")
        if not (arr[0] < arr[2] and arr[1] < arr[3]):
            raise self.error(key, f"needs x_min < x_max and y_min < y_max, got {arr.tolist()}")
        return arr

    def table(self, key: str) -> _Table:
        """A required sub-table (``[key]``)."""
        if key not in self.data:
            raise ValueError(f"{self.label}: {self.name(key)} is required (a [{key}] table)")
        return _Table(self.label, self.data[key], self.name(key))

    def optional_table(self, key: str) -> _Table:
        """A sub-table (``[key]``); an empty one when absent, so every default applies."""
        return _Table(self.label, self.data.get(key, {}), self.name(key))

    def tables(self, key: str) -> list[_Table]:
        """An array of tables (``[[key]]``), empty when absent."""
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, f"must be an array of tables ([[{key}]]), got {_describe(value)}")
        return [_Table(self.label, v, f"{self.name(key)}[{k}]") for k, v in enumerate(value)]


@dataclass(frozen=True)
class _Robots:
    layout: str
    starts: NDArray[np.float64]
    radius: float
    max_speed: float
    goals: NDArray[np.float64] | None  # what the layout implies, if anything
    random_area: NDArray[np.float64] | None = None
    random_min_gap: float = 0.0


def _build(top: _Table, source: str, builtin_id: str | None, options: _Options) -> Scene:
    top.reject_unknown(_TOP_FIELDS)
    scene_id = top.string("id")
    if not _ID_PATTERN.fullmatch(scene_id):
        raise top.error("id", f"must match [a-z][a-z0-9_]*, got {scene_id!r}")
    if builtin_id is not None and scene_id != builtin_id:
        raise top.error("id", f"must be the file's name {builtin_id!r}, got {scene_id!r}")
    version = top.integer("version", ge=0)
    description = top.string("description")
    file_dt = top.number("time_step", gt=0.0)
    file_cycles = top.integer("max_cycles", ge=1, le=MAX_CYCLES)

    obstacles = tuple(_obstacle(t) for t in top.tables("obstacles"))
    robots = _robots(top.table("robots"), options.num_robots, obstacles)
    task = _task(top.table("task"), robots)
    orca = _orca(top.table("orca"))

    sensing = top.optional_table("sensing")
    sensing.reject_unknown(_SENSING_FIELDS)
    noise = sensing.number("noise_std", 0.01, ge=0.0)
    sensing_range = sensing.number("range", math.inf, gt=0.0, allow_inf=True)

    dyn = top.optional_table("dynamics")
    dyn.reject_unknown(_DYNAMICS_FIELDS)
    model = dyn.string("model", "holonomic", choices=get_args(DynamicsKind))
    max_accel = dyn.number("max_accel", 2.0, gt=0.0)
    max_angular_speed = dyn.number("max_angular_speed", 4.0, gt=0.0)

    movers = tuple(
        _dynamic_obstacle(t, options.obstacle_speed) for t in top.tables("dynamic_obstacles")
    )

    time_step = file_dt if options.time_step is None else options.time_step
    if options.max_cycles is not None:
        max_cycles = options.max_cycles
    elif options.time_step is not None:
        max_cycles = max(1, math.ceil(file_cycles * file_dt / time_step - 1e-9))
        if max_cycles > MAX_CYCLES:
            raise ValueError(
                f"{top.label}: option time_step = {time_step:g} s rescales max_cycles "
                f"({file_cycles} steps of {file_dt:g} s) to {max_cycles:,} steps, more than the "
                f"maximum {MAX_CYCLES:,}; give the max_cycles option too"
            )
    else:
        max_cycles = file_cycles

    _check_clearances(top.label, robots, task, obstacles, movers)
    _warn_few_neighbors(top.label, orca, robots.starts.shape[0], len(movers))
    return Scene(
        id=scene_id,
        version=version,
        description=" ".join(description.split()),
        source=source,
        time_step=time_step,
        max_cycles=max_cycles,
        starts=_frozen(robots.starts),
        radius=robots.radius,
        max_speed=robots.max_speed,
        task=task,
        obstacles=obstacles,
        dynamic_obstacles=movers,
        orca=orca,
        noise_std=noise if options.noise_std is None else options.noise_std,
        sensing_range=sensing_range if options.sensing_range is None else options.sensing_range,
        dynamics=options.dynamics or model,  # type: ignore[arg-type]
        max_accel=max_accel,
        max_angular_speed=max_angular_speed,
        random_layout=robots.layout == "random",
        random_area=None if robots.random_area is None else _frozen(robots.random_area),
        random_min_gap=robots.random_min_gap,
        finished_robots=options.finished_robots or "parked",
    )


class NeighborCountWarning(UserWarning):
    """A scene's ``orca.max_neighbors`` is below the number of other entities it can have."""


def _warn_few_neighbors(label: str, orca: OrcaParams, num_robots: int, num_dynamic: int) -> None:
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


def _robots(
    t: _Table, num_robots: int | None, obstacles: tuple[NDArray[np.float64], ...]
) -> _Robots:
    every = {f for fields in _LAYOUT_FIELDS.values() for f in fields}
    t.reject_unknown((*_ROBOT_FIELDS, *sorted(every)))
    layout = t.string("layout", choices=_LAYOUT_FIELDS)
    t.reject_unused((*_ROBOT_FIELDS, *_LAYOUT_FIELDS[layout]), f"layout {layout!r}")
    radius = t.number("radius", gt=0.0)
    max_speed = t.number("max_speed", gt=0.0)

    def count() -> int:
        file_count = t.integer("count", ge=1, le=MAX_ROBOTS)
        return file_count if num_robots is None else num_robots

    goals: NDArray[np.float64] | None = None
    if layout == "circle":
        center = t.point("center", [0.0, 0.0])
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
        starts = layouts.grid(rows, cols, spacing, t.point("center", [0.0, 0.0]))
        if t.has("goal_shift"):
            goals = starts + t.point("goal_shift")
    elif layout == "groups":
        n = count()
        specs = []
        group_tables = t.tables("groups")
        if not group_tables:
            raise t.error("groups", "is required: at least one [[robots.groups]] table")
        for g in group_tables:
            g.reject_unknown(_GROUP_FIELDS)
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
        area = t.area("area")
        if n != file_count:
            area = layouts.scale_area(area, math.sqrt(n / file_count))
        min_gap = t.number("min_gap", 0.0, ge=0.0)
        seed = t.integer("seed", 0, ge=0)
        try:
            starts, goals = layouts.random_starts_goals(
                np.random.default_rng(seed), n, area, radius, min_gap, obstacles
            )
        except ValueError as exc:
            raise ValueError(f"{t.label}: robots: {exc}") from None
        return _Robots(layout, starts, radius, max_speed, goals, area, min_gap)

    if num_robots is not None and layout not in _RESIZABLE_LAYOUTS and num_robots != len(starts):
        raise ValueError(
            f"{t.label}: the scene has a fixed robot count ({len(starts)} robots, "
            f"robots.layout = {layout!r}); option num_robots = {num_robots} cannot change it "
            f"(layouts {', '.join(_RESIZABLE_LAYOUTS)} can be resized)"
        )
    return _Robots(layout, starts, radius, max_speed, goals)


def _task(t: _Table, robots: _Robots) -> TaskSpec:
    every = {f for fields in _TASK_FIELDS.values() for f in fields}
    t.reject_unknown(("kind", *sorted(every)))
    kind: TaskKind = t.string("kind", choices=get_args(TaskKind))  # type: ignore[assignment]
    t.reject_unused(("kind", *_TASK_FIELDS[kind]), f"task kind {kind!r}")
    n = robots.starts.shape[0]
    tolerance = t.number("goal_tolerance", gt=0.0)
    if kind == "approach_orbit_return":
        orbit_radius = t.number("orbit_radius", gt=0.0)
        return TaskSpec(
            kind=kind,
            center=_frozen(t.point("center")),
            orbit_radius=orbit_radius,
            orbit_ring=t.number("orbit_ring", gt=0.0, lt=orbit_radius),
            orbit_speed=t.number("orbit_speed", gt=0.0, le=robots.max_speed),
            orbit_turns=t.number("orbit_turns", gt=0.0),
            goal_tolerance=tolerance,
        )
    if kind == "goto":
        raw = t._get("goals", _MISSING)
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
        return TaskSpec(kind=kind, goals=_frozen(goals), goal_tolerance=tolerance)
    arr = t.array("waypoints", what="[[x, y], ...] or one such list per robot")
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 1:
        arr = np.broadcast_to(arr, (n, *arr.shape)).copy()
    elif not (arr.ndim == 3 and arr.shape[2] == 2 and arr.shape[1] >= 1):
        raise t.error(
            "waypoints", f"must be [[x, y], ...] or one such list per robot, got shape {arr.shape}"
        )
    if arr.shape[0] != n:
        raise t.error("waypoints", f"has {arr.shape[0]} lists but there are {n} robots")
    return TaskSpec(kind=kind, waypoints=_frozen(arr), goal_tolerance=tolerance)


def _orca(t: _Table) -> OrcaParams:
    t.reject_unknown(_ORCA_FIELDS)
    return OrcaParams(
        neighbor_dist=t.number("neighbor_dist", gt=0.0),
        max_neighbors=t.integer("max_neighbors", ge=1),
        time_horizon=t.number("time_horizon", gt=0.0),
        time_horizon_obst=t.number("time_horizon_obst", gt=0.0),
    )


def _obstacle(t: _Table) -> NDArray[np.float64]:
    t.reject_unknown(_OBSTACLE_FIELDS)
    vertices = t.points("vertices")
    return validate_polygon(vertices, name=f"{t.label}: {t.name('vertices')}")


def _dynamic_obstacle(t: _Table, obstacle_speed: float | None) -> DynamicObstacleSpec:
    every = {f for fields in _MOTION_FIELDS.values() for f in fields}
    t.reject_unknown((*_DYNAMIC_FIELDS, *sorted(every)))
    motion: MotionKind = t.string("motion", choices=get_args(MotionKind))  # type: ignore[assignment]
    t.reject_unused((*_DYNAMIC_FIELDS, *_MOTION_FIELDS[motion]), f"motion {motion!r}")
    radius = t.number("radius", gt=0.0)
    max_speed = t.number("max_speed", gt=0.0)
    points = area = velocity = None
    if motion in ("back_and_forth", "waypoints"):
        points = t.points("points", min_count=2)
        if motion == "back_and_forth" and points.shape[0] != 2:
            raise t.error("points", f"must be exactly 2 points (the ends), got {points.shape[0]}")
        if (np.diff(points, axis=0) == 0.0).all(axis=1).any():
            raise t.error("points", "has two consecutive equal points")
        start = t.point("start", points[0])
    else:
        start = t.point("start")
    if motion in ("bounce", "random_waypoints"):
        area = t.area("area")
        inner_lo, inner_hi = area[:2] + radius, area[2:] - radius
        if not ((inner_lo <= start).all() and (start <= inner_hi).all()):
            raise t.error(
                "start",
                f"{start.tolist()} must keep the disc (radius {radius} m) inside area "
                f"{area.tolist()}",
            )
    if motion == "bounce":
        velocity = t.point("velocity")
        speed = float(np.hypot(*velocity))
        if speed == 0.0 or speed > max_speed * (1.0 + 1e-9):
            raise t.error(
                "velocity", f"speed must be > 0 and <= max_speed {max_speed:g} m/s, got {speed:g}"
            )
    if obstacle_speed is not None:
        if velocity is not None:
            velocity = velocity * (obstacle_speed / float(np.hypot(*velocity)))
        max_speed = obstacle_speed
    return DynamicObstacleSpec(
        motion=motion,
        radius=radius,
        max_speed=max_speed,
        start=_frozen(start),
        velocity=None if velocity is None else _frozen(velocity),
        points=None if points is None else _frozen(points),
        area=None if area is None else _frozen(area),
    )


def _check_clearances(
    label: str,
    robots: _Robots,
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
    for k, poly in enumerate(obstacles):
        for what, pts in targets:
            clearance = polygon_signed_distance(pts, poly)
            bad = np.flatnonzero(clearance < r - _OVERLAP_TOLERANCE)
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
        bad = np.flatnonzero(d < r + mover.radius - _OVERLAP_TOLERANCE)
        if bad.size:
            raise ValueError(
                f"{label}: {name} {mover.start.tolist()} overlaps robot {int(bad[0])} at start "
                f"({d[bad[0]]:.4g} m apart < {r + mover.radius:g} m)"
            )
        for k, poly in enumerate(obstacles):
            gap = float(polygon_signed_distance(mover.start[None, :], poly)[0])
            if gap < mover.radius - _OVERLAP_TOLERANCE:
                raise ValueError(
                    f"{label}: {name} {mover.start.tolist()} overlaps obstacles[{k}] "
                    f"(clearance {gap:.4g} m < radius {mover.radius:g} m)"
                )
        for o in range(m):
            other = movers[o]
            gap = float(np.hypot(*(mover.start - other.start)))
            if gap < mover.radius + other.radius - _OVERLAP_TOLERANCE:
                raise ValueError(
                    f"{label}: {name} overlaps dynamic_obstacles[{o}] at start ({gap:.4g} m apart)"
                )


def _closest_overlap(points: NDArray[np.float64], min_dist: float) -> tuple[int, int, float] | None:
    """The first pair (i < j) closer than ``min_dist``, with its distance, or None."""
    n = points.shape[0]
    limit = (min_dist - _OVERLAP_TOLERANCE) ** 2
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


def _frozen(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(arr, dtype=np.float64)
    out.setflags(write=False)
    return out


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _all_numbers(value: Any) -> bool:
    if isinstance(value, list):
        return all(_all_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not _is_bool(value)


_TOML_TYPES = {str: "string", bool: "boolean", int: "integer", float: "float", list: "array",
               dict: "table"}  # fmt: skip


def _type_name(value: Any) -> str:
    return _TOML_TYPES.get(type(value), type(value).__name__)


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{_type_name(value)} {text}"
