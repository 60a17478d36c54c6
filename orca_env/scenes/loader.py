"""Scenes from TOML files: :func:`load_scene` reads, validates and applies options.

A scene is a built-in name (a file in ``orca_env/scenes/data/``, see :func:`list_scenes`) or the
path of a user's file in the same format, validated the same way. The schema (every field with
its type, unit and default), the options and the motions are documented in docs/scenes.md.
Every error is a ``ValueError`` whose message starts with the file and names the dotted field,
e.g. ``scene1.toml: robots.radius must be > 0, got -0.1``.

This module resolves the scene and assembles it; :mod:`orca_env.scenes.toml_table` is the
generic validated reader, :mod:`orca_env.scenes.builders` reads each part of the file,
:mod:`orca_env.scenes.motions` the dynamic obstacles' motions, and
:mod:`orca_env.scenes.options` holds the option table.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

from orca_env.core.constants import TIME_RANGE
from orca_env.scenes import builders
from orca_env.scenes.builders import DenseSensingWarning, NeighborCountWarning, frozen
from orca_env.scenes.options import MAX_CYCLES, MAX_ROBOTS, SCENE_OPTIONS, check_scene_options
from orca_env.scenes.spec import Scene
from orca_env.scenes.toml_table import Table, did_you_mean

__all__ = [
    "DATA_DIR",
    "MAX_CYCLES",
    "MAX_ROBOTS",
    "SCENE_OPTIONS",
    "DenseSensingWarning",
    "NeighborCountWarning",
    "SceneHeader",
    "list_scenes",
    "load_scene",
    "scene_header",
]

DATA_DIR = Path(__file__).parent / "data"
"""Folder of the built-in scene files."""

_ID_PATTERN = re.compile(r"[a-z][a-z0-9_]*")
_TOP_FIELDS = (
    "id", "version", "description", "time_step", "max_cycles", "robots", "task", "orca",
    "sensing", "dynamics", "obstacles", "dynamic_obstacles", "map",
)  # fmt: skip


_SCENE_FIELDS = frozenset(f.name for f in dataclasses.fields(Scene))


def list_scenes() -> list[str]:
    """Names of the built-in scenes, sorted."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


class SceneHeader(NamedTuple):
    """A scene file's ``version`` and ``max_cycles`` (steps), read without building the scene."""

    version: int
    max_cycles: int


def scene_header(scene: str | os.PathLike[str]) -> SceneHeader:
    """The ``version`` and ``max_cycles`` fields of a scene file, validated as
    :func:`load_scene` validates them, without reading the rest of the file.

    The registries need only these two; reading them alone keeps ``import orca_env`` from
    building every scene (which validates its polygons with the compiled kernels).

    Raises:
        ValueError, FileNotFoundError, IsADirectoryError: as :func:`load_scene`.
    """
    path, label, _ = _resolve(scene)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{label}: invalid TOML: {exc}") from None
    top = Table(label, data, "")
    return SceneHeader(top.integer("version", ge=0), top.integer("max_cycles", ge=1, le=MAX_CYCLES))


def load_scene(scene: str | os.PathLike[str], **options: Any) -> Scene:
    """Read, validate and return a scene, with options applied.

    Args:
        scene: a built-in name (see :func:`list_scenes`) or the path of a TOML file.
        **options: the scene options, each a row of
            :data:`~orca_env.scenes.options.SCENE_OPTION_TABLE` (``num_robots``,
            ``noise_std``, ``sensing_range``, ``sensing_neighbors``, ``dynamics``,
            ``axle_length``, ``action_mode``, ``obstacle_speed``, ``time_step``,
            ``max_cycles``, ``finished_robots``; docs/scenes.md, options). None means the
            scene's own value. A ``time_step`` without ``max_cycles`` rescales the step budget
            so that the episode keeps its duration in seconds.

    Raises:
        ValueError: an unknown name, invalid TOML, or a field or option that fails validation;
            the message names the file and the field.
        TypeError: an unknown option.
        FileNotFoundError: a path that does not exist.
        IsADirectoryError: a path that is a folder.
    """
    path, label, builtin_id = _resolve(scene)
    checked = check_scene_options(label, options)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{label}: invalid TOML: {exc}") from None
    return _build(Table(label, data, ""), str(path.resolve()), builtin_id, checked)


def _resolve(scene: str | os.PathLike[str]) -> tuple[Path, str, str | None]:
    """(path, label for messages, built-in id or None)."""
    if isinstance(scene, str) and not scene.endswith(".toml") and not re.search(r"[/\\]", scene):
        path = DATA_DIR / f"{scene}.toml"
        if not path.is_file():
            names = list_scenes()
            raise ValueError(
                f"unknown scene {scene!r}{did_you_mean(scene, names)}; built-in scenes: "
                f"{', '.join(names)}; or give the path of a .toml file"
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


def _build(top: Table, source: str, builtin_id: str | None, options: dict[str, Any]) -> Scene:
    """The scene of the top-level table, with the checked ``options`` applied."""
    top.reject_unknown(_TOP_FIELDS)
    scene_id = top.string("id")
    if not _ID_PATTERN.fullmatch(scene_id):
        raise top.error("id", f"must match [a-z][a-z0-9_]*, got {scene_id!r}")
    if builtin_id is not None and scene_id != builtin_id:
        raise top.error("id", f"must be the file's name {builtin_id!r}, got {scene_id!r}")
    version = top.integer("version", ge=0)
    description = top.string("description")
    file_dt = top.number("time_step", gt=0.0, le=TIME_RANGE[1])
    file_cycles = top.integer("max_cycles", ge=1, le=MAX_CYCLES)

    obstacles = tuple(builders.read_obstacle(t) for t in top.tables("obstacles"))
    grid_map = None
    if top.has("map"):
        grid_map = builders.read_map(top.table("map"), Path(source).parent)
        obstacles = obstacles + grid_map.obstacles
    movers = tuple(
        builders.read_dynamic_obstacle(t, options.get("obstacle_speed"))
        for t in top.tables("dynamic_obstacles")
    )
    robots = builders.read_robots(
        top.table("robots"),
        options.get("num_robots"),
        obstacles,
        grid_map,
        options.get("clearance"),
        movers,
    )
    task = builders.read_task(top.table("task"), robots)
    orca = builders.read_orca(top.table("orca"))
    sensing = builders.read_sensing(top.optional_table("sensing"))
    motion_model = builders.read_dynamics(top.optional_table("dynamics"))

    time_step = options.get("time_step", file_dt)
    if "max_cycles" in options:
        max_cycles = options["max_cycles"]
    elif "time_step" in options:
        max_cycles = max(1, math.ceil(file_cycles * file_dt / time_step - 1e-9))
        if max_cycles > MAX_CYCLES:
            raise ValueError(
                f"{top.label}: option time_step = {time_step:g} s rescales max_cycles "
                f"({file_cycles} steps of {file_dt:g} s) to {max_cycles:,} steps, more than the "
                f"maximum {MAX_CYCLES:,}; give the max_cycles option too"
            )
    else:
        max_cycles = file_cycles

    builders.check_clearances(top.label, robots, task, obstacles, movers)
    builders.warn_few_neighbors(top.label, orca, robots.starts.shape[0], len(movers))
    random_layout: dict[str, Any] = {}
    if robots.random_area is not None:
        random_layout = {
            "random_layout": True,
            "random_area": frozen(robots.random_area),
            "random_min_gap": robots.random_min_gap,
            "random_region": robots.random_region,
            "random_line_of_sight": robots.random_line_of_sight,
        }
    fields: dict[str, Any] = {
        "id": scene_id,
        "version": version,
        "description": " ".join(description.split()),
        "source": source,
        "starts": frozen(robots.starts),
        "radius": robots.radius,
        "max_speed": robots.max_speed,
        "task": task,
        "obstacles": obstacles,
        "dynamic_obstacles": movers,
        "orca": orca,
        "map_source": None if grid_map is None else grid_map.source,
        **sensing,
        **motion_model,
        **random_layout,
    }
    # An option named like a Scene field replaces the file's value (or the field's default).
    fields.update((k, v) for k, v in options.items() if k in _SCENE_FIELDS)
    fields.update(time_step=time_step, max_cycles=max_cycles)
    if fields["action_mode"] == "wheels" and fields["dynamics"] != "differential_drive":
        raise ValueError(
            f"{top.label}: action_mode = 'wheels' needs dynamics = 'differential_drive' (the "
            f"only model with wheels), got dynamics = {fields['dynamics']!r}"
        )
    builders.warn_dense_sensing(
        top.label, robots.starts.shape[0], len(movers), fields.get("sensing_neighbors")
    )
    return Scene(**fields)
