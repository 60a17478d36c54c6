"""Maps as scene input: grid-to-polygon conversion, the ROS and Moving AI readers, the sampler's
clearance on a map, bad input, and the generated warehouse map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from orca_env.core.geometry import point_segment_distance, points_in_polygon
from orca_env.core.obstacles import validate_polygon
from orca_env.scenes import load_scene, maps, warehouse_map
from orca_env.scenes.layouts import random_scene_layout
from orca_env.scenes.loader import DATA_DIR, NeighborCountWarning


def canonical(poly: np.ndarray) -> list[list[float]]:
    """The ring started at its lexicographically smallest vertex (same orientation)."""
    k = min(range(len(poly)), key=lambda i: (poly[i, 0], poly[i, 1]))
    return np.roll(poly, -k, axis=0).tolist()


def area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygons(grid: list[list[int]] | np.ndarray, tolerance: float = 0.0) -> list[np.ndarray]:
    out = maps.grid_polygons(np.array(grid, dtype=bool), tolerance)
    for p in out:
        validate_polygon(p)  # counter-clockwise, simple
    return out


def cell_centres(shape: tuple[int, int]) -> np.ndarray:
    """(H * W, 2) centres in the cell coordinates of grid_polygons, row-major."""
    h, w = shape
    rows, cols = np.mgrid[0:h, 0:w]
    return np.column_stack([cols.ravel() + 0.5, h - 0.5 - rows.ravel()])


# --- conversion -----------------------------------------------------------------------------


def test_single_block_is_its_square() -> None:
    (poly,) = polygons([[0, 0, 0, 0], [0, 1, 1, 0], [0, 1, 1, 0]])
    assert canonical(poly) == [[1.0, 0.0], [3.0, 0.0], [3.0, 2.0], [1.0, 2.0]]


def test_block_with_hole_is_cut_into_hole_free_polygons() -> None:
    out = polygons([[1, 1, 1], [1, 0, 1], [1, 1, 1]])
    assert len(out) == 2
    assert sorted(canonical(p) for p in out) == [
        [[0.0, 0.0], [1.0, 0.0], [1.0, 3.0], [0.0, 3.0]],
        [[1.0, 0.0], [3.0, 0.0], [3.0, 3.0], [1.0, 3.0], [1.0, 2.0], [2.0, 2.0], [2.0, 1.0],
         [1.0, 1.0]],
    ]  # fmt: skip
    assert sum(area(p) for p in out) == 8.0
    hole = np.array([[1.5, 1.5]])
    assert not any(points_in_polygon(hole, p)[0] for p in out)


def test_diagonal_touching_cells_are_two_squares() -> None:
    for grid in ([[1, 0], [0, 1]], [[0, 1], [1, 0]]):
        out = polygons(grid)
        assert len(out) == 2 and all(area(p) == 1.0 and len(p) == 4 for p in out)
    # a ring closed only by a diagonal touch: its inner cell is enclosed (4-connected), so the
    # ring is cut, and no polygon touches itself at the touching corner
    out = polygons([[1, 1, 0], [1, 0, 1], [0, 1, 1]])
    assert sum(area(p) for p in out) == 6.0


def test_border_ring() -> None:
    grid = np.ones((6, 8), dtype=bool)
    grid[1:-1, 1:-1] = False
    out = polygons(grid)
    assert len(out) == 2
    assert sum(area(p) for p in out) == grid.sum()
    inside = np.column_stack([np.linspace(1.5, 6.5, 11), np.full(11, 3.0)])
    assert not any(points_in_polygon(inside, p).any() for p in out)


@pytest.mark.parametrize("seed", range(12))
def test_exact_outline_covers_exactly_the_blocked_cells(seed: int) -> None:
    """Against brute force: with tolerance 0 every cell centre is inside exactly one polygon
    if the cell is blocked, inside none if free; the areas add up to the blocked count."""
    rng = np.random.default_rng(seed)
    grid = rng.random((11, 13)) < 0.45
    out = polygons(grid)
    centres = cell_centres(grid.shape)
    hits = np.sum([points_in_polygon(centres, p) for p in out], axis=0)
    np.testing.assert_array_equal(hits, grid.ravel().astype(int))
    assert sum(area(p) for p in out) == pytest.approx(grid.sum(), abs=1e-9)


def test_tolerance_simplifies_a_staircase_within_bounds() -> None:
    grid = np.tril(np.ones((12, 12), dtype=bool))  # a staircase hypotenuse
    (exact,) = polygons(grid, 0.0)
    (coarse,) = polygons(grid, 0.75)
    assert len(coarse) < len(exact) / 4
    ends = np.roll(coarse, -1, axis=0)
    assert point_segment_distance(exact, coarse, ends).min(axis=1).max() <= 0.75 + 1e-9


def test_free_region_is_the_largest_reachable_part() -> None:
    cells = np.zeros((12, 20), dtype=np.int8)
    cells[:, 8] = maps.OCCUPIED  # a wall: the left part (8 columns) is smaller
    grid = maps.OccupancyGrid(cells, 0.5, (0.0, 0.0), "test")
    region = maps.free_region(grid, radius=0.3)
    assert region.cell_size == 0.5
    assert (region.centers[:, 0] > 4.5).all()  # right of the wall (x 4.0 to 4.5)
    # a cell fits when its centre is radius + half a cell from every blocked cell's centre
    assert region.centers[:, 0].min() == pytest.approx(5.25)
    assert maps.free_region(grid, radius=10.0).centers.shape == (0, 2)


# --- readers --------------------------------------------------------------------------------


def write_ros_map(folder: Path, pixels: np.ndarray, name: str = "m.png", **fields: object) -> Path:
    Image.fromarray(pixels.astype(np.uint8)).save(folder / name)
    meta = {"image": name, "resolution": 0.5, "origin": [1.0, 2.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, **fields}  # fmt: skip
    text = "".join(f"{k}: {v}\n" for k, v in meta.items() if v is not None)
    path = folder / "m.yaml"
    path.write_text(text)
    return path


PIXELS = np.array([[0, 128, 254], [254, 254, 0]])  # occupied, unknown, free / free, free, occupied


def test_ros_map_semantics(tmp_path: Path) -> None:
    grid = maps.read_ros_map(write_ros_map(tmp_path, PIXELS))
    np.testing.assert_array_equal(grid.cells, [[100, -1, 0], [0, 0, 100]])
    assert grid.resolution == 0.5 and grid.origin == (1.0, 2.0)
    np.testing.assert_array_equal(grid.bounds, [1.0, 2.0, 2.5, 3.0])
    negated = maps.read_ros_map(write_ros_map(tmp_path, PIXELS, negate=1))
    np.testing.assert_array_equal(negated.cells, [[0, -1, 100], [100, 100, 0]])
    # the thresholds: p = (255 - 128) / 255 = 0.498 is free below free_thresh 0.5, occupied
    # above occupied_thresh 0.4
    loose = maps.read_ros_map(write_ros_map(tmp_path, PIXELS, free_thresh=0.5, occupied_thresh=0.6))
    assert loose.cells[0, 1] == maps.FREE
    strict = maps.read_ros_map(write_ros_map(tmp_path, PIXELS, occupied_thresh=0.4))
    assert strict.cells[0, 1] == maps.OCCUPIED
    # unknown cells are blocked unless [map] unknown = "free"
    np.testing.assert_array_equal(grid.blocked(), [[1, 1, 0], [0, 0, 1]])
    np.testing.assert_array_equal(grid.blocked("free"), [[1, 0, 0], [0, 0, 1]])


def test_ros_map_places_polygons_by_origin_and_resolution(tmp_path: Path) -> None:
    grid = maps.read_ros_map(write_ros_map(tmp_path, PIXELS))
    out = maps.grid_obstacles(grid, tolerance=0.0, unknown="free")
    # the top-left pixel is the cell x 1.0-1.5, y 2.5-3.0; the bottom-right one x 2.0-2.5, y 2.0-2.5
    assert sorted(canonical(p) for p in out) == [
        [[1.0, 2.5], [1.5, 2.5], [1.5, 3.0], [1.0, 3.0]],
        [[2.0, 2.0], [2.5, 2.0], [2.5, 2.5], [2.0, 2.5]],
    ]


def test_ros_map_colour_and_pgm(tmp_path: Path) -> None:
    rgb = np.stack([PIXELS, PIXELS, PIXELS, np.full_like(PIXELS, 255)], axis=2)
    colour = maps.read_ros_map(write_ros_map(tmp_path, rgb))
    grey = maps.read_ros_map(write_ros_map(tmp_path, PIXELS, name="m.pgm", image="m.pgm"))
    np.testing.assert_array_equal(colour.cells, grey.cells)
    np.testing.assert_array_equal(grey.cells, [[100, -1, 0], [0, 0, 100]])


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"resolution": None}, "resolution is required"),
        ({"negate": None}, "negate is required"),
        ({"resolution": -1}, "resolution must be > 0"),
        ({"origin": "[1.0, 2.0]"}, "origin must be [x, y, yaw]"),
        ({"origin": "[1.0, 2.0, 0.5]"}, "origin yaw must be 0"),
        ({"free_thresh": 0.9}, r"free_thresh \(0.9\) must not exceed occupied_thresh"),
        ({"mode": "raw"}, "mode must be one of trinary, scale"),
        ({"negate": 2}, "negate must be 0 or 1"),
    ],
)
def test_ros_map_bad_yaml(tmp_path: Path, fields: dict[str, object], message: str) -> None:
    path = write_ros_map(tmp_path, PIXELS, **fields)
    with pytest.raises(ValueError, match=f"m.yaml: {message}".replace("[", r"\[")):
        maps.read_ros_map(path)


def test_image_that_is_not_a_grid(tmp_path: Path) -> None:
    path = write_ros_map(tmp_path, PIXELS)
    (tmp_path / "m.png").write_text("not an image")
    with pytest.raises(ValueError, match=r"m.png: not an image that can be read as a grid"):
        maps.read_ros_map(path)
    Image.fromarray(np.zeros((2, 2), dtype=np.uint16)).save(tmp_path / "m.png")
    with pytest.raises(ValueError, match=r"m.png: image mode I;16 is not an 8-bit"):
        maps.read_ros_map(path)
    (tmp_path / "m.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"m\.png"):
        maps.read_ros_map(path)


MOVINGAI = "type octile\nheight 3\nwidth 4\nmap\n.@G.\nTOSW\n....\n"


def test_movingai_parser(tmp_path: Path) -> None:
    path = tmp_path / "m.map"
    path.write_text(MOVINGAI)
    grid = maps.read_movingai_map(path, resolution=2.0, origin=(-1.0, 0.0))
    np.testing.assert_array_equal(grid.blocked(), [[0, 1, 0, 0], [1, 1, 0, 1], [0, 0, 0, 0]])
    np.testing.assert_array_equal(grid.bounds, [-1.0, 0.0, 7.0, 6.0])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("height 3\nwidth 4\nmap\n", "line 1 must be 'type <value>'"),
        ("type octile\nheight x\nwidth 4\nmap\n", "height must be a positive integer"),
        ("type octile\nheight 3\nwidth 4\n.@G.\n", "line 4 must be 'map'"),
        (
            "type octile\nheight 3\nwidth 4\nmap\n.@G.\n....\n",
            "the map has fewer than height = 3 rows",
        ),
        ("type octile\nheight 1\nwidth 4\nmap\n.@G\n", "line 5 has 3 cells, width = 4"),
        ("type octile\nheight 1\nwidth 4\nmap\n.@x.\n", "line 5, column 3: unknown terrain 'x'"),
        (
            "type octile\nheight 1\nwidth 4\nmap\n....\n....\n",
            "the map has more than height = 1 rows",
        ),
    ],
)
def test_movingai_bad_input(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "m.map"
    path.write_text(text)
    with pytest.raises(ValueError, match=f"m.map: {message}"):
        maps.read_movingai_map(path, 1.0)


# --- scenes on a map ------------------------------------------------------------------------

ROOM_MAP = "\n".join(
    ["type octile", "height 14", "width 20", "map"]
    + ["@" * 20]
    + ["@" + "." * 18 + "@"] * 3
    + ["@" + "." * 6 + "@@" + "." * 10 + "@"] * 2  # a pillar
    + ["@" + "." * 12 + "@@@@@" + ".@"]  # a room's wall in the north-east ...
    + ["@" + "." * 12 + "@...@" + ".@"] * 3  # ... with an enclosed inside
    + ["@" + "." * 12 + "@@@@@" + ".@"]
    + ["@" + "." * 18 + "@"] * 2
    + ["@" * 20]
)


def write_map_scene(folder: Path, count: int = 6, extra: str = "", robots: str = "") -> Path:
    (folder / "room.map").write_text(ROOM_MAP + "\n")
    scene = folder / "room.toml"
    scene.write_text(
        f"""id = "room"
version = 0
description = "a test map"
time_step = 0.1
max_cycles = 100
[map]
file = "room.map"
resolution = 0.5
{extra}
[robots]
radius = 0.2
max_speed = 1.0
layout = "random"
count = {count}
min_gap = 0.1
{robots}
[task]
kind = "goto"
goals = "layout"
goal_tolerance = 0.1
[orca]
neighbor_dist = 4.0
max_neighbors = 10
time_horizon = 2.0
time_horizon_obst = 2.0
"""
    )
    return scene


def edges_of(scene_obstacles: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    starts = np.concatenate(scene_obstacles)
    ends = np.concatenate([np.roll(p, -1, axis=0) for p in scene_obstacles])
    return starts, ends


@pytest.mark.parametrize("clearance", [0.0, 0.1, 0.3])
def test_sampler_clearance_on_a_map(tmp_path: Path, clearance: float) -> None:
    scene = load_scene(write_map_scene(tmp_path), clearance=clearance)
    assert scene.random_min_gap == clearance and scene.random_region is not None
    a, b = edges_of(scene.obstacles)
    room = np.array([[6.5, 1.5], [8.5, 1.5], [8.5, 3.5], [6.5, 3.5]])  # the enclosed inside
    for seed in range(8):
        starts, goals = random_scene_layout(scene, np.random.default_rng(seed))
        for points in (starts, goals):
            assert point_segment_distance(points, a, b).min() >= scene.radius + clearance
            d = np.linalg.norm(points[:, None] - points[None], axis=-1)
            d[np.diag_indices(len(points))] = np.inf
            assert d.min() >= 2 * scene.radius + clearance
            assert not points_in_polygon(points, room).any()  # unreachable: never drawn
            assert not np.any([points_in_polygon(points, p) for p in scene.obstacles])


def test_map_scene_is_deterministic(tmp_path: Path) -> None:
    path = write_map_scene(tmp_path)
    first, second = load_scene(path), load_scene(path)
    np.testing.assert_array_equal(first.starts, second.starts)
    np.testing.assert_array_equal(first.task.goals, second.task.goals)
    draws = [random_scene_layout(first, np.random.default_rng(7)) for _ in range(2)]
    np.testing.assert_array_equal(draws[0][0], draws[1][0])
    np.testing.assert_array_equal(draws[0][1], draws[1][1])
    other = random_scene_layout(first, np.random.default_rng(8))
    assert not np.array_equal(draws[0][0], other[0])


def test_map_scene_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"room.toml: robots: .*impossible density.*free space"):
        load_scene(write_map_scene(tmp_path, count=500))
    with pytest.raises(ValueError, match=r"scene1.toml: option clearance applies to drawn layouts"):
        load_scene("scene1", clearance=0.1)
    path = write_map_scene(tmp_path)
    text = path.read_text()
    path.write_text(text.replace('file = "room.map"', 'file = "nowhere.map"'))
    with pytest.raises(ValueError, match=r"room.toml: map.file 'nowhere.map': no such file"):
        load_scene(path)
    path.write_text(text.replace("resolution = 0.5\n", ""))
    with pytest.raises(ValueError, match=r"room.toml: map.resolution is required"):
        load_scene(path)
    (tmp_path / "m.yaml").write_text("image: m.png\n")
    path.write_text(text.replace('file = "room.map"\nresolution = 0.5', 'file = "m.yaml"'))
    with pytest.raises(ValueError, match=r"room.toml: map.file: .*m.yaml: resolution is required"):
        load_scene(path)
    path.write_text(text.replace("resolution = 0.5", "resolution = 0.5\ntolerance = -1"))
    with pytest.raises(ValueError, match=r"room.toml: map.tolerance must be >= 0"):
        load_scene(path)
    full = "\n".join(["type octile", "height 2", "width 2", "map", "@@", "@@"])
    (tmp_path / "room.map").write_text(full)
    path.write_text(text)
    with pytest.raises(ValueError, match=r"room.toml: robots: .*no free space where a robot fits"):
        load_scene(path)


def test_scene_option_clearance_is_checked() -> None:
    with pytest.raises(ValueError, match="option clearance must be >= 0"):
        load_scene("random", clearance=-0.1)
    assert load_scene("random", clearance=0.3).random_min_gap == 0.3


# --- the warehouse --------------------------------------------------------------------------


def test_warehouse_files_are_what_the_generator_writes(tmp_path: Path) -> None:
    image, meta = warehouse_map.write(tmp_path)
    shipped = DATA_DIR / "maps"
    assert meta.read_text() == (shipped / "warehouse.yaml").read_text()
    np.testing.assert_array_equal(
        np.asarray(Image.open(image)), np.asarray(Image.open(shipped / "warehouse.png"))
    )
    grid = maps.read_ros_map(shipped / "warehouse.yaml")
    np.testing.assert_array_equal(grid.blocked(), warehouse_map.warehouse_grid())


def test_warehouse_scene() -> None:
    scene = load_scene("warehouse")
    edges = sum(len(p) for p in scene.obstacles)
    assert edges >= 1000
    assert scene.num_robots == 100 and len(scene.dynamic_obstacles) == 4
    assert scene.map_source is not None and scene.map_source.endswith("warehouse.yaml")
    # the forklifts' lanes keep their discs at least 0.3 m clear of every edge
    a, b = edges_of(scene.obstacles)
    for mover in scene.dynamic_obstacles:
        assert mover.points is not None
        ring = mover.points if mover.motion == "waypoints" else mover.points[:2]
        path = np.concatenate(
            [np.linspace(p, q, 200) for p, q in zip(ring, np.roll(ring, -1, axis=0), strict=True)]
        )
        assert point_segment_distance(path, a, b).min() >= mover.radius + 0.3
    # goals keep off the forklifts' lanes, starts off their start discs, at every reset
    keep = scene.radius + scene.random_min_gap
    lanes = [
        (np.concatenate([[m.start], m.points, m.points[:1]] if m.motion == "waypoints" else
                        [[m.start], m.points]), m)
        for m in scene.dynamic_obstacles
        if m.points is not None
    ]  # fmt: skip
    for seed in range(2):
        starts, goals = random_scene_layout(scene, np.random.default_rng(seed))
        for lane, m in lanes:
            gap = point_segment_distance(goals, lane[:-1], lane[1:]).min()
            assert gap >= m.radius + keep
            assert np.linalg.norm(starts - m.start, axis=1).min() >= m.radius + keep
    assert load_scene("warehouse", num_robots=50).num_robots == 50
    with pytest.warns(NeighborCountWarning, match="max_neighbors = 103"):
        assert load_scene("warehouse", num_robots=200).num_robots == 200


def test_polygons_clearance_against_brute_force() -> None:
    """The compiled pass over every edge (the sampler's and the loader's checks) is the least
    signed distance over the polygons."""
    from orca_env.core.geometry import polygon_signed_distance
    from orca_env.core.proximity import polygons_clearance

    segment = np.array([[20.0, 0.0], [21.0, 3.0]])
    out = [*polygons(np.random.default_rng(3).random((9, 9)) < 0.4), segment]
    points = np.random.default_rng(4).uniform(-1.0, 22.0, size=(700, 2))
    fast = polygons_clearance(points, out)
    brute = np.min([polygon_signed_distance(points, p) for p in out], axis=0)
    np.testing.assert_allclose(fast, brute, rtol=0.0, atol=1e-12)
    assert (brute < 0.0).any()
    assert (polygons_clearance(points, []) == np.inf).all()


def test_line_of_sight_goals(tmp_path: Path) -> None:
    """Each goal is drawn where the straight path from its start keeps the robot's disc clear
    of every edge: checked on 400 points along every path."""
    scene = load_scene(write_map_scene(tmp_path, count=8, robots="line_of_sight = true"))
    assert scene.random_line_of_sight
    a, b = edges_of(scene.obstacles)
    t = np.linspace(0.0, 1.0, 400)[:, None]
    for seed in range(6):
        starts, goals = random_scene_layout(scene, np.random.default_rng(seed))
        for s, g in zip(starts, goals, strict=True):
            path = s + t * (g - s)
            assert point_segment_distance(path, a, b).min() >= scene.radius - 1e-12
    plain = load_scene(write_map_scene(tmp_path, count=8))
    blocked = 0
    for seed in range(6):  # without it, some paths run into the pillar or the room
        starts, goals = random_scene_layout(plain, np.random.default_rng(seed))
        for s, g in zip(starts, goals, strict=True):
            blocked += point_segment_distance(s + t * (g - s), a, b).min() < plain.radius
    assert blocked > 0
    path = write_map_scene(tmp_path, robots="line_of_sight = 1")
    with pytest.raises(ValueError, match=r"room.toml: robots.line_of_sight must be true or false"):
        load_scene(path)


def test_segments_clear_against_sampling() -> None:
    """The compiled segment-to-edges test against the distance of 2,001 points along each
    segment (cases within the sampling error of the clearance are skipped)."""
    from orca_env.core.proximity import segments_clear

    rng = np.random.default_rng(5)
    a = rng.uniform(0.0, 10.0, size=(30, 2))
    b = a + rng.normal(0.0, 1.0, size=(30, 2))
    start = np.array([5.0, 5.0])
    ends = rng.uniform(0.0, 10.0, size=(300, 2))
    out = np.empty(300, dtype=bool)
    segments_clear(start, ends, a, b, 0.3, out)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    checked = 0
    for k, end in enumerate(ends):
        seg = start + t * (end - start)
        # sample the edges too: distance between the two segments, up to the sampling step
        step = np.linalg.norm(end - start) / 2000 + np.linalg.norm(b - a, axis=1).max() / 2000
        d = point_segment_distance(seg, a, b).min()
        if abs(d - 0.3) > step:
            assert out[k] == (d >= 0.3), k
            checked += 1
    assert checked > 250 and out.any() and not out.all()


def test_load_map_rereads_a_changed_image(tmp_path: Path) -> None:
    import os

    path = write_ros_map(tmp_path, PIXELS)
    first = maps.load_map(path)
    assert maps.load_map(path) is first  # served from the cache
    write_ros_map(tmp_path, 254 - PIXELS)  # the same YAML, another image
    stat = (tmp_path / "m.png").stat()
    os.utime(tmp_path / "m.png", ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    again = maps.load_map(path)
    assert again is not first
    np.testing.assert_array_equal(again.cells, [[0, -1, 100], [100, 100, 0]])


def test_import_converts_no_map() -> None:
    """Registering the scenes reads their headers only: ``import orca_env`` neither imports
    scikit-image nor converts the warehouse map."""
    import subprocess
    import sys

    code = "import sys, orca_env; assert 'skimage' not in sys.modules, 'skimage imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_scene_header_of_a_map_scene() -> None:
    from orca_env.scenes.loader import scene_header

    header = scene_header("warehouse")
    scene = load_scene("warehouse")
    assert (header.version, header.max_cycles) == (scene.version, scene.max_cycles)
