"""Every built-in scene loads, validates and has the numbers its file and the paper give."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from orca_env.core.geometry import point_segment_distance, polygon_signed_distance
from orca_env.core.obstacles import validate_polygon
from orca_env.reference.rvo2_examples import blocks_example
from orca_env.scenes import Scene, list_scenes, load_scene
from orca_env.scenes.loader import DATA_DIR

SCENES = list_scenes()
PAPER_SCENES = ["scene1", "scene2", "scene3"]
PAPER_SPEED = 0.94  # m/s, the paper's robots


def assert_same_scene(a: Scene, b: Scene) -> None:
    """Field-by-field equality (arrays exactly), ignoring ``source``."""
    for name in Scene.__dataclass_fields__:
        if name in ("source", "map_source"):
            continue
        x, y = getattr(a, name), getattr(b, name)
        if name == "task":
            for f in type(x).__dataclass_fields__:
                _assert_equal(getattr(x, f), getattr(y, f), f"task.{f}")
        elif name == "dynamic_obstacles":
            assert len(x) == len(y)
            for k, (p, q) in enumerate(zip(x, y, strict=True)):
                for f in type(p).__dataclass_fields__:
                    _assert_equal(getattr(p, f), getattr(q, f), f"dynamic_obstacles[{k}].{f}")
        elif name == "random_region" and x is not None:
            assert y is not None
            np.testing.assert_array_equal(x.centers, y.centers)
            assert x.cell_size == y.cell_size
        elif name == "obstacles":
            assert len(x) == len(y)
            for p, q in zip(x, y, strict=True):
                np.testing.assert_array_equal(p, q)
        else:
            _assert_equal(x, y, name)


def _assert_equal(x: object, y: object, name: str) -> None:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        assert x is not None and y is not None, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    else:
        assert x == y, name


def test_list_scenes() -> None:
    """Sorted names, the paper's three scenes among them (the tests below cover every one)."""
    assert sorted(SCENES) == SCENES
    assert set(PAPER_SCENES) <= set(SCENES)


@pytest.mark.parametrize("name", SCENES)
def test_scene_loads_and_validates(name: str) -> None:
    s = load_scene(name)
    n = s.num_robots
    assert s.id == name and s.version >= 0 and s.description
    assert Path(s.source) == (DATA_DIR / f"{name}.toml").resolve()
    assert s.time_step > 0 and s.max_cycles > 0
    assert s.starts.shape == (n, 2) and s.starts.dtype == np.float64 and n > 0
    assert np.isfinite(s.starts).all()
    assert not s.starts.flags.writeable
    assert s.radius > 0 and s.max_speed > 0
    assert s.noise_std >= 0 and s.sensing_range > 0
    assert s.dynamics in ("holonomic", "holonomic_accel", "unicycle")
    o = s.orca
    assert o.neighbor_dist > 0 and o.max_neighbors > 0
    assert o.time_horizon > 0 and o.time_horizon_obst > 0
    if s.task.kind == "goto":
        assert s.task.goals is not None and s.task.goals.shape == (n, 2)
    else:
        assert s.task.kind == "approach_orbit_return"
        assert 0 < s.task.orbit_ring < s.task.orbit_radius
        assert 0 < s.task.orbit_speed <= s.max_speed
    assert s.task.goal_tolerance > 0
    # robots do not overlap each other
    d = np.linalg.norm(s.starts[:, None] - s.starts[None], axis=-1)
    d[np.diag_indices(n)] = np.inf
    assert d.min() >= 2 * s.radius - 1e-9
    # counter-clockwise polygons, robots and goals clear of them
    for poly in s.obstacles:
        validate_polygon(poly)
        if len(poly) > 2:
            x, y = poly[:, 0], poly[:, 1]
            assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0
        assert polygon_signed_distance(s.starts, poly).min() >= s.radius - 1e-9
        if s.task.goals is not None:
            assert polygon_signed_distance(s.task.goals, poly).min() >= s.radius - 1e-9
    for ob in s.dynamic_obstacles:
        assert ob.radius > 0 and ob.max_speed > 0 and ob.start.shape == (2,)
        assert np.linalg.norm(s.starts - ob.start, axis=1).min() >= s.radius + ob.radius
        if ob.motion == "bounce":
            assert ob.velocity is not None and ob.area is not None
            assert 0 < np.linalg.norm(ob.velocity) <= ob.max_speed + 1e-12
        if ob.motion == "back_and_forth":
            assert ob.points is not None and ob.points.shape == (2, 2)
        if ob.motion in ("bounce", "random_waypoints"):
            assert ob.area is not None and ob.area.shape == (4,)
            assert (ob.area[:2] + ob.radius <= ob.start).all()
            assert (ob.start <= ob.area[2:] - ob.radius).all()
    if s.random_layout:
        assert s.random_area is not None and s.random_area.shape == (4,)


@pytest.mark.parametrize("name", [n for n in SCENES if n != "blocks"])
def test_neighbor_dist_covers_closing_distance(name: str) -> None:
    """docs/design.md, pitfalls: neighbor_dist < 2 max_speed tau lets agents overlap (blocks keeps
    RVO2's own numbers instead)."""
    s = load_scene(name)
    assert s.orca.neighbor_dist >= 2 * s.max_speed * s.orca.time_horizon


@pytest.mark.parametrize("name", SCENES)
def test_user_copy_loads_identically(name: str, tmp_path: Path) -> None:
    copy = tmp_path / "mine.toml"
    shutil.copy(DATA_DIR / f"{name}.toml", copy)
    if load_scene(name).map_source is not None:  # the map files, where the scene names them
        shutil.copytree(DATA_DIR / "maps", tmp_path / "maps")
    mine = load_scene(copy)
    assert mine.source == str(copy.resolve())
    assert_same_scene(load_scene(name), mine)
    assert_same_scene(load_scene(name), load_scene(str(copy)))


@pytest.mark.parametrize("name", SCENES)
def test_every_number_has_a_comment(name: str) -> None:
    """House rule: a ``key = number`` line carries a unit comment (or a reason)."""
    bare = [
        line
        for line in (DATA_DIR / f"{name}.toml").read_text().splitlines()
        if re.match(r"\s*\w+\s*=\s*[-\[\d.]", line) and re.search(r"\d", line) and "#" not in line
    ]
    assert not bare


def test_paper_numbers() -> None:
    s1, s2, s3 = (load_scene(name) for name in PAPER_SCENES)
    for s in (s1, s2, s3):
        assert s.max_speed == PAPER_SPEED
        assert s.noise_std == 0.01  # variance 1 cm^2
    assert s1.num_robots == 12 and not s1.obstacles and not s1.dynamic_obstacles
    np.testing.assert_allclose(np.linalg.norm(s1.starts, axis=1), 2.0)
    np.testing.assert_array_equal(s1.task.center, [0.0, 0.0])
    assert s1.task.orbit_radius == 1.1 and s1.task.orbit_turns == 1.0
    assert s1.orca.neighbor_dist == 4.0 and s1.orca.time_horizon == 2.0
    assert s1.max_cycles * s1.time_step == pytest.approx(60.0)
    # scene 3: another centre, other starts, static and non-cooperative dynamic obstacles
    assert s3.num_robots == 12 and len(s3.obstacles) == 2 and len(s3.dynamic_obstacles) == 2
    assert not np.allclose(s3.task.center, s1.task.center)
    np.testing.assert_allclose(np.linalg.norm(s3.starts - s3.task.center, axis=1), 2.0)
    assert [d.motion for d in s3.dynamic_obstacles] == ["back_and_forth"] * 2
    for d in s3.dynamic_obstacles:
        assert d.max_speed == s3.max_speed and d.radius == 0.15
    assert s3.task.orbit_radius == 1.1


def test_scene3_reverses_only_far_from_robots() -> None:
    """Scene 3's rule: the obstacles move on long straight lines at constant velocity and
    reverse only where no robot can be within two time horizons of travel."""
    s = load_scene("scene3")
    tau = s.orca.time_horizon
    center = s.task.center
    # where a robot can be: starts on the 2 m circle, the orbit inside it, the way between
    reach = np.linalg.norm(s.starts - center, axis=1).max() + s.radius
    assert reach == pytest.approx(2.0 + s.radius)
    for d in s.dynamic_obstacles:
        assert d.motion == "back_and_forth" and d.points.shape == (2, 2)
        assert d.max_speed == s.max_speed
        a, b = d.points
        assert np.linalg.norm(b - a) == pytest.approx(12.0, abs=0.01)
        # it starts on its line
        assert point_segment_distance(d.start[None], a[None], b[None])[0] < 1e-3
        clearance = 2 * tau * s.max_speed + s.radius + d.radius
        for end in d.points:
            assert np.linalg.norm(end - center) > 6.0
            assert np.linalg.norm(s.starts - end, axis=1).min() >= clearance
            ring = abs(np.linalg.norm(end - center) - s.task.orbit_radius)
            assert ring >= clearance
            assert np.linalg.norm(end - center) - reach - d.radius >= 2 * tau * s.max_speed
        # the line itself stays out of the orbit region
        gap = point_segment_distance(center[None], a[None], b[None])[0]
        assert gap - d.radius > s.task.orbit_radius


def test_scene3_erratic_is_the_old_scene3() -> None:
    """scene3_erratic keeps the first scene3 (its version 0; version 1 paces the orbit, as
    scene3 version 2): the same task, robots and box at 210 deg, a box at 90 deg, a short
    back-and-forth line and a bounce obstacle."""
    old, new = load_scene("scene3_erratic"), load_scene("scene3")
    assert old.version == 1 and new.version == 2
    np.testing.assert_array_equal(old.starts, new.starts)
    np.testing.assert_array_equal(old.task.center, new.task.center)
    assert (old.radius, old.max_speed, old.orca) == (new.radius, new.max_speed, new.orca)
    assert [d.motion for d in old.dynamic_obstacles] == ["back_and_forth", "bounce"]
    for d in old.dynamic_obstacles:
        assert d.max_speed == old.max_speed and d.radius == 0.15
    shuttle, bouncer = old.dynamic_obstacles
    assert np.linalg.norm(shuttle.points[1] - shuttle.points[0]) == pytest.approx(1.6)
    np.testing.assert_array_equal(bouncer.start, [2.45, 0.2])
    np.testing.assert_array_equal(bouncer.area, [2.2, -0.6, 2.7, 1.6])
    boxes = sorted((tuple(p.min(axis=0)), tuple(p.max(axis=0))) for p in old.obstacles)
    assert boxes == [((-0.4, -0.35), (-0.2, -0.15)), ((0.9, 1.9), (1.1, 2.1))]
    new_boxes = sorted((tuple(p.min(axis=0)), tuple(p.max(axis=0))) for p in new.obstacles)
    assert new_boxes == [((-0.4, -0.35), (-0.2, -0.15)), ((2.199, 1.15), (2.399, 1.35))]


def test_scene2_aisle() -> None:
    s = load_scene("scene2")
    assert s.num_robots == 8
    upper, lower = sorted(s.obstacles, key=lambda p: -p[:, 1].max())
    width = upper[:, 1].min() - lower[:, 1].max()
    assert width == pytest.approx(0.5)
    x0, x1 = upper[:, 0].min(), upper[:, 0].max()
    assert x1 - x0 == pytest.approx(1.5)
    assert (s.starts[:, 0] < x0 - s.radius).all()
    assert (s.task.goals[:, 0] > x1 + s.radius).all()
    # the target block mirrors the start block about the aisle's middle
    mirrored = np.column_stack([-s.starts[:, 0], s.starts[:, 1]])
    key = np.lexsort(mirrored.T)
    np.testing.assert_allclose(mirrored[key], s.task.goals[np.lexsort(s.task.goals.T)])


@pytest.mark.parametrize("name", ["scene3", "scene3_erratic"])
def test_scene3_obstacles_off_straight_paths(name: str) -> None:
    """Boxes leave every straight approach path free, and moving obstacles never hit a box."""
    s = load_scene(name)
    for poly in s.obstacles:
        ends = np.roll(poly, -1, axis=0)
        for start in s.starts:
            samples = start + np.linspace(0, 1, 200)[:, None] * (s.task.center - start)
            assert polygon_signed_distance(samples, poly).min() > s.radius
        for ob in s.dynamic_obstacles:
            if ob.motion == "back_and_forth":
                line = point_segment_distance(poly, ob.points[:1], ob.points[1:])
                assert line.min() > ob.radius
                assert polygon_signed_distance(ob.points, poly).min() > ob.radius
            if ob.motion == "bounce":
                lo, hi = ob.area[:2], ob.area[2:]
                outside = (poly < lo).any(axis=1) | (poly > hi).any(axis=1)
                assert outside.all() and len(ends) == 4
                # the box lies entirely beyond one wall of the area
                assert (
                    (poly[:, 0] <= lo[0]).all()
                    or (poly[:, 0] >= hi[0]).all()
                    or (poly[:, 1] <= lo[1]).all()
                    or (poly[:, 1] >= hi[1]).all()
                )
    # Each back-and-forth mover stays out of the orbit region and crosses approach paths,
    # where a robot's share of the avoidance (Eq. 5) decides whether it gets out of the way.
    movers = [d for d in s.dynamic_obstacles if d.motion == "back_and_forth"]
    assert movers
    for mover in movers:
        a, b = mover.points[:1], mover.points[1:]
        center_dist = point_segment_distance(s.task.center[None], a, b)
        assert center_dist.min() - mover.radius > s.task.orbit_ring + s.radius
        crossed = 0
        for start in s.starts:
            samples = start + np.linspace(0, 1, 400)[:, None] * (s.task.center - start)
            gap = point_segment_distance(samples, a, b).min()
            crossed += gap < mover.radius + s.radius
        assert crossed >= 2


def test_blocks_is_rvo2s_example_with_goals_per_robot() -> None:
    """RVO2's geometry and parameters; goals: the group's formation moved to the far corner."""
    s = load_scene("blocks")
    ex = blocks_example()
    np.testing.assert_array_equal(s.starts, ex.starts)
    np.testing.assert_array_equal(s.task.goals, ex.starts - 150.0 * np.sign(ex.starts))
    # every goal lies in the quadrant RVO2's shared corner goal is in, and no two coincide
    np.testing.assert_array_equal(np.sign(s.task.goals), np.sign(ex.goals))
    assert len({tuple(g) for g in s.task.goals}) == 100
    assert len(s.obstacles) == len(ex.obstacles)
    for a, b in zip(s.obstacles, ex.obstacles, strict=True):
        np.testing.assert_array_equal(a, b)
    assert (s.radius, s.max_speed, s.time_step) == (ex.radius, ex.max_speed, ex.time_step)
    assert s.orca.neighbor_dist == ex.neighbor_dist
    # RVO2's example caps neighbours at 10; the scene covers every other robot instead
    assert ex.max_neighbors == 10
    assert s.orca.max_neighbors == s.num_robots - 1 == 99
    assert s.orca.time_horizon == ex.time_horizon
    assert s.orca.time_horizon_obst == ex.time_horizon_obst
    assert s.task.goal_tolerance == 1.0 and ex.goal_tolerance == 20.0
    assert s.max_cycles == ex.max_steps == 8000


def test_circle_is_symmetric() -> None:
    s = load_scene("circle")
    assert s.num_robots == 12
    np.testing.assert_allclose(np.linalg.norm(s.starts, axis=1), 3.0)
    np.testing.assert_allclose(s.task.goals, -s.starts)
    angles = np.arctan2(s.starts[:, 1], s.starts[:, 0])
    np.testing.assert_allclose(np.diff(np.unwrap(angles)), 2 * math.pi / 12)


def test_crossing_groups() -> None:
    s = load_scene("crossing")
    a, b = s.starts[:6], s.starts[6:]
    ga, gb = s.task.goals[:6], s.task.goals[6:]
    np.testing.assert_allclose((ga - a)[:, 1], 0.0)
    assert ((ga - a)[:, 0] > 0).all()
    np.testing.assert_allclose((gb - b)[:, 0], 0.0)
    assert ((gb - b)[:, 1] > 0).all()
    # both groups pass through the square around the origin
    assert (np.abs(a[:, 1]) <= 1.0 + 1e-9).all() and (np.abs(b[:, 0]) <= 1.0 + 1e-9).all()
