"""load_scene's options and its validation: every error names the file and the field."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from orca_env.scenes import list_scenes, load_scene
from orca_env.scenes.loader import DATA_DIR, MAX_CYCLES, MAX_ROBOTS, NeighborCountWarning

MINIMAL = """
id = "mine"
version = 1
description = "A user's scene."
time_step = 0.1
max_cycles = 50
[robots]
radius = 0.2
max_speed = 1.0
layout = "list"
positions = [[0.0, 0.0], [1.0, 0.0]]
[task]
kind = "goto"
goals = [[0.0, 2.0], [1.0, 2.0]]
goal_tolerance = 0.1
[orca]
neighbor_dist = 5.0
max_neighbors = 5
time_horizon = 2.0
time_horizon_obst = 1.0
"""


def variant(tmp_path: Path, name: str, pattern: str, new: str) -> Path:
    """A copy of built-in ``name`` with the first match of the (multi-line) regex replaced."""
    text = (DATA_DIR / f"{name}.toml").read_text()
    changed, hits = re.subn(pattern, new, text, count=1, flags=re.MULTILINE)
    assert hits == 1, f"pattern {pattern!r} not found in {name}.toml"
    path = tmp_path / f"my_{name}.toml"
    path.write_text(changed)
    return path


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "user.toml"
    path.write_text(text)
    return path


def neighbor_warnings(scene: str | Path, **options: object) -> list[warnings.WarningMessage]:
    """The NeighborCountWarnings that loading ``scene`` with ``options`` emits."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene(scene, **options)  # type: ignore[arg-type]
    return [w for w in caught if issubclass(w.category, NeighborCountWarning)]


# more robots than the built-in max_neighbors covers: the warning is expected there
more_robots = pytest.mark.filterwarnings("ignore::orca_env.scenes.loader.NeighborCountWarning")


def error(scene: str | Path, **options: object) -> str:
    with pytest.raises(ValueError) as info:
        load_scene(scene, **options)  # type: ignore[arg-type]
    return str(info.value)


# ---------------------------------------------------------------- options


@more_robots
@pytest.mark.parametrize("n", [1, 5, 20, 50])
def test_num_robots_circle(n: int) -> None:
    s = load_scene("circle", num_robots=n)
    assert s.num_robots == n and s.task.goals.shape == (n, 2)
    np.testing.assert_allclose(np.linalg.norm(s.starts, axis=1), 3.0)
    np.testing.assert_allclose(s.task.goals, -s.starts)


@pytest.mark.parametrize("name", ["scene1", "scene3"])
def test_num_robots_orbit_scenes(name: str) -> None:
    s = load_scene(name, num_robots=8)
    assert s.num_robots == 8
    np.testing.assert_allclose(np.linalg.norm(s.starts - s.task.center, axis=1), 2.0)


@more_robots
@pytest.mark.parametrize(("n", "split"), [(12, (6, 6)), (13, (7, 6)), (2, (1, 1)), (40, (20, 20))])
def test_num_robots_crossing_split_in_half(n: int, split: tuple[int, int]) -> None:
    s = load_scene("crossing", num_robots=n)
    assert s.num_robots == n
    heading = s.task.goals - s.starts
    along_x = (np.abs(heading[:, 1]) < 1e-9) & (heading[:, 0] > 0)
    along_y = (np.abs(heading[:, 0]) < 1e-9) & (heading[:, 1] > 0)
    assert (along_x.sum(), along_y.sum()) == split
    assert (along_x | along_y).all()


@more_robots
def test_num_robots_crossing_groups_do_not_overlap() -> None:
    s = load_scene("crossing", num_robots=100)  # loading checks every pair
    # each robot travels the same distance, goals stay past the crossing centre
    travel = np.linalg.norm(s.task.goals - s.starts, axis=1)
    np.testing.assert_allclose(travel, travel[0])
    assert (np.max(s.task.goals, axis=1) >= 3.0 - 1e-9).all()


@more_robots
@pytest.mark.parametrize("n", [3, 12, 48])
def test_num_robots_random_keeps_density(n: int) -> None:
    base = load_scene("random")
    s = load_scene("random", num_robots=n)
    assert s.num_robots == n and s.task.goals.shape == (n, 2) and s.random_layout

    def area(a: np.ndarray) -> float:
        return float((a[2] - a[0]) * (a[3] - a[1]))

    assert n / area(s.random_area) == pytest.approx(base.num_robots / area(base.random_area))


@pytest.mark.parametrize(("name", "count"), [("scene2", 8), ("blocks", 100)])
def test_num_robots_on_fixed_layout(name: str, count: int) -> None:
    assert load_scene(name, num_robots=count).num_robots == count  # its own count is fine
    msg = error(name, num_robots=count + 1)
    assert msg.startswith(f"{name}.toml: ") and "fixed robot count" in msg
    assert f"({count} robots" in msg


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "12"])
def test_num_robots_invalid(bad: object) -> None:
    assert error("circle", num_robots=bad).startswith(
        "circle.toml: option num_robots must be a positive integer"
    )


@more_robots
def test_num_robots_too_many_overlap() -> None:
    assert "overlap at start" in error("circle", num_robots=200)
    assert load_scene("circle", num_robots=94).num_robots == 94


@pytest.mark.parametrize("name", ["scene1", "random", "blocks"])
@pytest.mark.parametrize("value", [0.0, 0.05])
def test_noise_std(name: str, value: float) -> None:
    assert load_scene(name, noise_std=value).noise_std == value


@pytest.mark.parametrize(
    ("option", "value", "what"),
    [
        ("noise_std", -0.01, "must be >= 0"),
        ("noise_std", math.nan, "must be finite"),
        ("noise_std", "loud", "must be a number"),
        ("sensing_range", 0.0, "must be > 0"),
        ("sensing_range", -1.0, "must be > 0"),
        ("obstacle_speed", 0.0, "must be > 0"),
        ("obstacle_speed", -0.5, "must be > 0"),
        ("obstacle_speed", math.inf, "must be finite"),
        ("time_step", 0.0, "must be > 0"),
        ("time_step", -0.05, "must be > 0"),
        ("time_step", 1e300, "must be <= 1e+09"),
        ("noise_std", 1e200, "must be <= 1000"),
        ("obstacle_speed", 1e300, "must be <= 1e+06"),
        ("max_cycles", 0, "must be a positive integer"),
        ("max_cycles", 1.5, "must be a positive integer"),
        ("max_cycles", 10_000_001, "must be <= 10,000,000 (the maximum)"),
        ("num_robots", 10_001, "must be <= 10,000 (the maximum)"),
        ("num_robots", 2**63 - 1, "must be <= 10,000 (the maximum)"),
        ("dynamics", "tank", "must be one of holonomic, holonomic_accel, unicycle"),
        ("finished_robots", "nope", "must be one of parked, cooperative, rvo2"),
        ("finished_robots", 3, "must be one of parked, cooperative, rvo2"),
    ],
)
def test_invalid_options(option: str, value: object, what: str) -> None:
    msg = error("scene3", **{option: value})
    assert msg.startswith(f"scene3.toml: option {option} {what}")


def test_sensing_range_and_dynamics() -> None:
    assert load_scene("scene1", sensing_range=1.5).sensing_range == 1.5
    assert load_scene("scene1", sensing_range=math.inf).sensing_range == math.inf
    assert load_scene("scene1").dynamics == "holonomic"
    for kind in ("holonomic", "holonomic_accel", "unicycle"):
        assert load_scene("scene1", dynamics=kind).dynamics == kind


@pytest.mark.parametrize("name", ["scene3", "scene3_erratic"])
@pytest.mark.parametrize("speed", [0.5, 0.94, 1.5, 3.0])
def test_obstacle_speed(name: str, speed: float) -> None:
    base = load_scene(name)
    s = load_scene(name, obstacle_speed=speed)
    assert s.max_speed == base.max_speed
    for old, new in zip(base.dynamic_obstacles, s.dynamic_obstacles, strict=True):
        assert new.max_speed == speed
        np.testing.assert_array_equal(new.start, old.start)
        if new.motion == "back_and_forth":
            np.testing.assert_array_equal(new.points, old.points)
        if new.motion == "bounce":
            assert np.linalg.norm(new.velocity) == pytest.approx(speed)
            direction = old.velocity / np.linalg.norm(old.velocity)
            np.testing.assert_allclose(new.velocity / speed, direction)


def test_time_step_keeps_duration_unless_max_cycles_given() -> None:
    base = load_scene("scene1")
    assert (base.time_step, base.max_cycles) == (0.05, 1200)
    s = load_scene("scene1", time_step=0.1)
    assert (s.time_step, s.max_cycles) == (0.1, 600)
    s = load_scene("scene1", time_step=0.03)
    assert s.max_cycles == 2000
    s = load_scene("scene1", time_step=0.1, max_cycles=77)
    assert (s.time_step, s.max_cycles) == (0.1, 77)
    assert load_scene("scene1", max_cycles=10).max_cycles == 10


def test_unknown_scene_and_missing_file(tmp_path: Path) -> None:
    msg = error("scene4")
    assert "unknown scene 'scene4'" in msg and "did you mean" in msg and "scene1" in msg
    with pytest.raises(FileNotFoundError, match=r"nope\.toml"):
        load_scene(tmp_path / "nope.toml")


def test_a_folder_named_like_a_scene_file_is_not_missing(tmp_path: Path) -> None:
    folder = tmp_path / "x.toml"
    folder.mkdir()
    with pytest.raises(IsADirectoryError, match=r"x\.toml' is a directory, not a TOML file"):
        load_scene(folder)
    with pytest.raises(IsADirectoryError, match="is a directory"):
        load_scene(str(folder))


BIG = 2**63 - 1
"""The largest TOML integer: the fuzzing pass's ``count = 9223372036854775807``."""


@pytest.mark.parametrize(
    ("name", "pattern", "new", "field"),
    [
        ("scene1", r"^count = \d+", f"count = {BIG}", "robots.count"),
        ("crossing", r"^count = \d+", f"count = {BIG}", "robots.count"),
        ("random", r"^count = \d+", f"count = {BIG}", "robots.count"),
        ("circle", r"^count = \d+", f"count = {MAX_ROBOTS + 1}", "robots.count"),
        ("scene2", r"^rows = \d+", f"rows = {BIG}", "robots.rows x robots.cols"),
        ("scene2", r"^cols = \d+", "cols = 100000", "robots.rows x robots.cols"),
        ("scene1", r"^max_cycles = \d+", f"max_cycles = {BIG}", "max_cycles"),
        ("scene1", r"^max_cycles = \d+", f"max_cycles = {MAX_CYCLES + 1}", "max_cycles"),
    ],
)
def test_counts_beyond_the_maximum_name_file_and_field(
    tmp_path: Path, name: str, pattern: str, new: str, field: str
) -> None:
    path = variant(tmp_path, name, pattern, new)
    msg = error(path)
    assert msg.startswith(f"{path}: {field} ") and "the maximum" in msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    ("name", "pattern", "new", "message"),
    [
        ("scene1", r"^center = \[0\.0, 0\.0\]", "center = [-1e300, 0.0]",
         "robots.center must hold numbers within +-1e+07 m"),
        ("scene1", r"^max_speed = [\d.]+", "max_speed = 1e300",
         "robots.max_speed must be <= 1e+06"),
        ("scene1", r"^radius = [\d.]+", "radius = 1e300", "robots.radius must be <= 1e+06"),
        ("scene1", r"^time_step = [\d.]+", "time_step = 1e300", "time_step must be <= 1e+09"),
        ("scene1", r"^circle_radius = [\d.]+", "circle_radius = 1e300",
         "robots.circle_radius must be within +-1e+07"),
        ("scene1", r"^circle_radius = [\d.]+(.|\n)*?^center = \[0\.0, 0\.0\]",
         "circle_radius = 9e6\ncenter = [9e6, 0.0]",
         "robots: the layout puts a start at 1.8e+07 m, outside the solver's coordinate range"),
    ],
)  # fmt: skip
def test_out_of_range_fields_name_file_and_field(
    tmp_path: Path, name: str, pattern: str, new: str, message: str
) -> None:
    path = variant(tmp_path, name, pattern, new)
    assert error(path).startswith(f"{path}: {message}")


def test_count_at_the_maximum_is_still_a_scene(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene1", r"^max_cycles = \d+", f"max_cycles = {MAX_CYCLES}")
    assert load_scene(path).max_cycles == MAX_CYCLES


def test_too_many_listed_positions(tmp_path: Path) -> None:
    points = ", ".join(f"[{i}.0, 0.0]" for i in range(MAX_ROBOTS + 1))
    text = MINIMAL.replace("positions = [[0.0, 0.0], [1.0, 0.0]]", f"positions = [{points}]")
    msg = error(write(tmp_path, text))
    assert "user.toml: robots.positions has 10,001 robots, more than the maximum" in msg


def test_time_step_option_cannot_rescale_beyond_the_step_maximum() -> None:
    msg = error("scene1", time_step=1e-6)
    assert msg.startswith("scene1.toml: option time_step = 1e-06 s rescales max_cycles")
    assert "more than the maximum 10,000,000" in msg
    assert load_scene("scene1", time_step=1e-6, max_cycles=10).max_cycles == 10


def test_minimal_user_file_defaults(tmp_path: Path) -> None:
    s = load_scene(write(tmp_path, MINIMAL))
    assert s.id == "mine" and s.version == 1 and s.num_robots == 2
    assert (s.noise_std, s.sensing_range, s.dynamics) == (0.01, math.inf, "holonomic")
    assert s.obstacles == () and s.dynamic_obstacles == () and not s.random_layout


def test_random_seed_changes_initial_layout(tmp_path: Path) -> None:
    a = load_scene("random")
    b = load_scene(variant(tmp_path, "random", r"^seed = 0", "seed = 7"))
    assert not np.allclose(a.starts, b.starts)
    np.testing.assert_array_equal(a.starts, load_scene("random").starts)


# ---------------------------------------------------------------- unknown fields


@pytest.mark.parametrize(
    ("name", "pattern", "new", "field", "hint"),
    [
        ("scene1", r"^time_step =", "time_stp =", "time_stp", "time_step"),
        ("scene1", r"^\[sensing\]", "[sensng]", "sensng", "sensing"),
        ("scene1", r"^radius =", "radus =", "robots.radus", "radius"),
        ("scene1", r"^circle_radius =", "circle_radus =", "robots.circle_radus", "circle_radius"),
        ("scene1", r"^orbit_ring =", "orbit_rng =", "task.orbit_rng", "orbit_ring"),
        ("scene1", r"^neighbor_dist =", "neighbour_dist =", "orca.neighbour_dist", "neighbor_dist"),
        ("scene1", r"^noise_std =", "noise_sd =", "sensing.noise_sd", "noise_std"),
        ("scene1", r"^max_accel =", "max_acel =", "dynamics.max_acel", "max_accel"),
        ("scene2", r"^vertices =", "vertice =", "obstacles[0].vertice", "vertices"),
        ("scene2", r"^goal_shift =", "goal_shfit =", "robots.goal_shfit", "goal_shift"),
        ("scene3_erratic", r"^velocity =", "velocty =", "dynamic_obstacles[1].velocty", "velocity"),
        ("crossing", r"^row_length =", "row_lenght =", "robots.groups[0].row_lenght", "row_length"),
        ("random", r"^min_gap =", "min_gapp =", "robots.min_gapp", "min_gap"),
    ],
)
def test_typo_in_field_name(
    tmp_path: Path, name: str, pattern: str, new: str, field: str, hint: str
) -> None:
    path = variant(tmp_path, name, pattern, new)
    msg = error(path)
    assert msg == f"{path}: unknown field '{field}' (did you mean '{hint}'?)"


def test_unknown_field_without_close_match_lists_known(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene1", r"^\[orca\]", "[orca]\nzzz = 1")
    msg = error(path)
    assert msg.startswith(f"{path}: unknown field 'orca.zzz' (known: max_neighbors")


@pytest.mark.parametrize(
    ("name", "pattern", "new", "expected"),
    [
        (
            "scene2",
            r'^layout = "grid".*$',
            'layout = "grid"\ncircle_radius = 2.0',
            "robots.circle_radius is not used by layout 'grid'",
        ),
        (
            "scene1",
            r"^orbit_turns = .*$",
            'orbit_turns = 1.0\ngoals = "layout"',
            "task.goals is not used by task kind 'approach_orbit_return'",
        ),
        (
            "scene3_erratic",
            r"^velocity = .*$",
            "velocity = [0.752, 0.564]\npoints = [[0.0, 0.0], [1.0, 0.0]]",
            "dynamic_obstacles[1].points is not used by motion 'bounce'",
        ),
    ],
)
def test_field_not_used_by_choice(
    tmp_path: Path, name: str, pattern: str, new: str, expected: str
) -> None:
    path = variant(tmp_path, name, pattern, new)
    assert error(path).startswith(f"{path}: {expected}")


# ---------------------------------------------------------------- missing and wrong types


@pytest.mark.parametrize(
    ("name", "pattern", "field"),
    [
        ("scene1", r"^id = .*\n", "id"),
        ("scene1", r"^max_cycles = .*\n", "max_cycles"),
        ("scene1", r"^max_speed = .*\n", "robots.max_speed"),
        ("scene1", r"^count = .*\n", "robots.count"),
        ("scene1", r"^layout = .*\n", "robots.layout"),
        ("scene1", r"^orbit_speed = .*\n", "task.orbit_speed"),
        ("scene1", r"^\[orca\]\n(.*\n){4}", "orca"),
        ("scene1", r"^\[task\]\n(.*\n){9}", "task"),
        ("scene2", r"^goals = .*\n", "task.goals"),
        ("scene3_erratic", r"^velocity = .*\n", "dynamic_obstacles[1].velocity"),
        ("scene3_erratic", r"^area = .*\n", "dynamic_obstacles[1].area"),
        ("crossing", r"^goal = .*\n", "robots.groups[0].goal"),
    ],
)
def test_missing_required_field(tmp_path: Path, name: str, pattern: str, field: str) -> None:
    path = variant(tmp_path, name, pattern, "")
    assert error(path).startswith(f"{path}: {field} is required")


@pytest.mark.parametrize(
    ("name", "pattern", "new", "expected"),
    [
        (
            "scene1",
            r"^radius = 0.1",
            'radius = "big"',
            "robots.radius must be a number, got string 'big'",
        ),
        ("scene1", r"^count = 12", "count = 12.5", "robots.count must be an integer, got float"),
        (
            "scene1",
            r"^max_neighbors = 11",
            "max_neighbors = true",
            "orca.max_neighbors must be an integer, got boolean True",
        ),
        ("scene1", r"^center = \[0.0, 0.0\]", "center = [1.0]", "robots.center must be [x, y]"),
        ("scene1", r"^center = \[0.0, 0.0\]", 'center = ["a", 0]', "robots.center must be [x, y]"),
        ("scene1", r'^layout = "circle"', "layout = 3", "robots.layout must be a string"),
        ("scene1", r'^layout = "circle"', 'layout = "ring"', "robots.layout must be one of"),
        ("scene1", r"^description = ", "description = 5\nold = ", "unknown field 'old'"),
        ("scene1", r"^range = inf", 'range = "far"', "sensing.range must be a number"),
        ("scene1", r'^model = "holonomic"', 'model = "tank"', "dynamics.model must be one of"),
        ("scene1", r"^time_step = 0.05", "time_step = nan", "time_step must be finite"),
        ("circle", r'^goals = "layout"', 'goals = "antipodes"', 'task.goals must be "layout"'),
        ("scene2", r"^spacing = .*$", "spacing = 0.4", "robots.spacing must be [x, y]"),
        (
            "scene2",
            r"^vertices = .*$",
            'vertices = [["a", 1.0], [0.0, 1.0], [0.0, 0.0]]',
            "obstacles[0].vertices must be a list of [x, y] points (numbers)",
        ),
        (
            "scene2",
            r"^vertices = .*$",
            "vertices = [[0.0, 1.0, 2.0], [0.0, 1.0]]",
            "obstacles[0].vertices must be a list of [x, y] points; its rows",
        ),
        (
            "scene3_erratic",
            r'^motion = "bounce"',
            'motion = "teleport"',
            "dynamic_obstacles[1].motion must be one of",
        ),
        ("random", r"^area = .*$", "area = [0.0, 0.0, 1.0]", "robots.area must be [x_min"),
    ],
)
def test_wrong_type(tmp_path: Path, name: str, pattern: str, new: str, expected: str) -> None:
    path = variant(tmp_path, name, pattern, new)
    assert error(path).startswith(f"{path}: {expected}")


def test_obstacles_must_be_array_of_tables(tmp_path: Path) -> None:
    path = write(tmp_path, MINIMAL + "[obstacles]\nvertices = [[5.0, 5.0], [6.0, 5.0]]\n")
    assert error(path).startswith(f"{path}: obstacles must be an array of tables ([[obstacles]])")


def test_section_must_be_a_table(tmp_path: Path) -> None:
    path = write(tmp_path, "sensing = 3\n" + MINIMAL)
    assert error(path).startswith(f"{path}: sensing must be a table, got integer")


# ---------------------------------------------------------------- values out of range


@pytest.mark.parametrize(
    ("name", "pattern", "new", "expected"),
    [
        ("scene1", r"^radius = 0.1", "radius = -0.1", "robots.radius must be > 0, got -0.1"),
        ("scene1", r"^radius = 0.1", "radius = 0", "robots.radius must be > 0, got 0"),
        ("scene1", r"^time_step = 0.05", "time_step = 0.0", "time_step must be > 0, got 0.0"),
        ("scene1", r"^time_step = 0.05", "time_step = -0.05", "time_step must be > 0"),
        ("scene1", r"^max_cycles = 1200", "max_cycles = 0", "max_cycles must be >= 1, got 0"),
        ("scene1", r"^version = 2", "version = -1", "version must be >= 0, got -1"),
        ("scene1", r"^max_speed = 0.94", "max_speed = -0.94", "robots.max_speed must be > 0"),
        ("scene1", r"^count = 12", "count = 0", "robots.count must be >= 1, got 0"),
        ("scene1", r"^circle_radius = 2.0", "circle_radius = 0.0", "robots.circle_radius must"),
        ("scene1", r"^orbit_radius = 1.1", "orbit_radius = -1.1", "task.orbit_radius must be > 0"),
        ("scene1", r"^orbit_ring = 0.8", "orbit_ring = 1.2", "task.orbit_ring must be < 1.1"),
        ("scene1", r"^orbit_speed = 0.5", "orbit_speed = 1.5", "task.orbit_speed must be <= 0.94"),
        ("scene1", r"^orbit_turns = 1.0", "orbit_turns = 0", "task.orbit_turns must be > 0"),
        ("scene1", r"^goal_tolerance = 0.05", "goal_tolerance = 0", "task.goal_tolerance must"),
        ("scene1", r"^noise_std = 0.01", "noise_std = -0.01", "sensing.noise_std must be >= 0"),
        ("scene1", r"^range = inf", "range = 0", "sensing.range must be > 0"),
        ("scene1", r"^neighbor_dist = 4.0", "neighbor_dist = 0", "orca.neighbor_dist must be > 0"),
        ("scene1", r"^max_neighbors = 11", "max_neighbors = 0", "orca.max_neighbors must be >= 1"),
        ("scene1", r"^time_horizon = 2.0", "time_horizon = -2.0", "orca.time_horizon must be > 0"),
        ("scene1", r"^time_horizon_obst = 2.0", "time_horizon_obst = 0", "orca.time_horizon_obst"),
        ("scene1", r"^max_accel = 2.0", "max_accel = 0", "dynamics.max_accel must be > 0"),
        ("scene1", r'^id = "scene1"', 'id = "Scene 1"', "id must match"),
        ("scene2", r"^spacing = .*$", "spacing = [0.4, -0.4]", "robots.spacing must be > 0"),
        ("scene2", r"^rows = 2", "rows = 0", "robots.rows must be >= 1"),
        ("scene3", r"^radius = 0.15", "radius = 0", "dynamic_obstacles[0].radius must be > 0"),
        (
            "scene3",
            r"^max_speed = 0.94 +# m/s; the robots",
            "max_speed = -1.0 #",
            "dynamic_obstacles[0].max_speed must be > 0",
        ),
        (
            "scene3_erratic",
            r"^velocity = .*$",
            "velocity = [2.0, 0.0]",
            "dynamic_obstacles[1].velocity speed must be > 0 and <= max_speed",
        ),
        (
            "scene3_erratic",
            r"^velocity = .*$",
            "velocity = [0.0, 0.0]",
            "dynamic_obstacles[1].velocity",
        ),
        (
            "scene3",
            r"^points = .*$",
            "points = [[0.0, 0.8], [1.0, 0.8], [2.0, 0.8]]",
            "dynamic_obstacles[0].points must be exactly 2 points",
        ),
        (
            "scene3",
            r"^points = .*$",
            "points = [[0.0, 0.8], [0.0, 0.8]]",
            "dynamic_obstacles[0].points has two consecutive equal points",
        ),
        (
            "scene3_erratic",
            r"^start = \[2.45, 0.2\]",
            "start = [2.65, 0.2]",
            "dynamic_obstacles[1].start",
        ),
        ("random", r"^area = .*$", "area = [2.0, -2.0, -2.0, 2.0]", "robots.area needs x_min"),
        ("random", r"^min_gap = 0.1", "min_gap = -0.1", "robots.min_gap must be >= 0"),
        ("crossing", r"^spacing = 0.4", "spacing = 0", "robots.groups[0].spacing must be > 0"),
        ("crossing", r"^goal = .*$", "goal = [-3.0, 0.0]", "robots.groups[0].goal must differ"),
    ],
)
def test_bad_value(tmp_path: Path, name: str, pattern: str, new: str, expected: str) -> None:
    path = variant(tmp_path, name, pattern, new)
    assert error(path).startswith(f"{path}: {expected}")


def test_radius_message_exactly(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene1", r"^radius = 0.1", "radius = -0.1")
    assert error(path) == f"{path}: robots.radius must be > 0, got -0.1"


def test_random_impossible_density(tmp_path: Path) -> None:
    path = variant(tmp_path, "random", r"^count = 12", "count = 500")
    msg = error(path)
    assert msg.startswith(f"{path}: robots: random_starts_goals: impossible density")


# ---------------------------------------------------------------- TOML syntax and polygons


@pytest.mark.parametrize(
    ("pattern", "new"),
    [
        (r"^radius = 0.1", "radius = "),
        (r"^radius = 0.1", "radius = 0.1\nradius = 0.2"),
        (r"^\[task\]", "[task"),
        (r"^center = \[0.0, 0.0\]", "center = [0.0, 0.0"),
    ],
)
def test_malformed_toml(tmp_path: Path, pattern: str, new: str) -> None:
    path = variant(tmp_path, "scene1", pattern, new)
    assert error(path).startswith(f"{path}: invalid TOML: ")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_bytes(b'id = "\xff\xfe"\n')
    assert error(path).startswith(f"{path}: invalid TOML: ")


@pytest.mark.parametrize(
    ("vertices", "what"),
    [
        ("[[-0.75, 0.25], [-0.75, 1.75], [0.75, 1.75], [0.75, 0.25]]", "clockwise"),
        ("[[-0.75, 0.25], [0.75, 1.75], [0.75, 0.25], [-0.75, 1.75]]", "self-intersecting"),
        ("[[-0.75, 0.25]]", "at least 2 vertices"),
        ("[[-0.75, 0.25], [0.75, 0.25], [0.75, 0.25], [-0.75, 1.75]]", "same point"),
        ("[[-0.75, 0.25], [0.0, 0.25], [0.75, 0.25]]", "zero area"),
    ],
)
def test_invalid_polygon(tmp_path: Path, vertices: str, what: str) -> None:
    path = variant(tmp_path, "scene2", r"^vertices = .*$", f"vertices = {vertices}")
    msg = error(path)
    assert msg.startswith(f"{path}: obstacles[0].vertices: ") and what in msg


def test_invalid_second_polygon_named(tmp_path: Path) -> None:
    text = (DATA_DIR / "scene2.toml").read_text()
    text = text.replace(
        "[[-0.75, -1.75], [0.75, -1.75], [0.75, -0.25], [-0.75, -0.25]]",
        "[[-0.75, -1.75], [-0.75, -0.25], [0.75, -0.25], [0.75, -1.75]]",
    )
    path = write(tmp_path, text)
    assert error(path).startswith(f"{path}: obstacles[1].vertices: the polygon is clockwise")


# ---------------------------------------------------------------- goals and clearances


def test_goal_count_must_match(tmp_path: Path) -> None:
    goals = ", ".join(f"[{1.2 + 0.3 * k}, 0.0]" for k in range(7))
    path = variant(tmp_path, "scene2", r'^goals = "layout"', f"goals = [{goals}]")
    assert error(path).startswith(f"{path}: task.goals has 7 goals but there are 8 robots")


def test_explicit_goals_do_not_follow_num_robots(tmp_path: Path) -> None:
    s = load_scene("circle")
    goals = ", ".join(f"[{float(x)!r}, {float(y)!r}]" for x, y in s.task.goals)
    path = variant(tmp_path, "circle", r'^goals = "layout"', f"goals = [{goals}]")
    np.testing.assert_array_equal(load_scene(path).task.goals, s.task.goals)
    assert "task.goals has 12 goals but there are 10 robots" in error(path, num_robots=10)


def test_layout_goals_need_a_layout_that_implies_them(tmp_path: Path) -> None:
    text = MINIMAL.replace("goals = [[0.0, 2.0], [1.0, 2.0]]", 'goals = "layout"')
    path = write(tmp_path, text)
    assert error(path).startswith(f"{path}: task.goals = \"layout\", but robots.layout 'list'")


def test_robots_overlap_each_other(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene2", r"^spacing = .*$", "spacing = [0.1, 0.4]")
    assert error(path).startswith(f"{path}: robots: robots 0 and 1 overlap at start")


def test_robots_overlap_obstacle(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene2", r"^center = .*$", "center = [-0.9, 0.0]")
    msg = error(path)
    assert msg.startswith(f"{path}: robots: the start of robot") and "obstacles[" in msg


def test_goal_inside_obstacle_clearance(tmp_path: Path) -> None:
    path = variant(tmp_path, "scene2", r"^goal_shift = .*$", "goal_shift = [1.75, 0.0]")
    msg = error(path)
    assert msg.startswith(f"{path}: task.goals: the goal of robot") and "obstacles[" in msg


# scene3's first mover has a start of its own; scene3_erratic's starts at its first point
_MOVED_START = {
    "scene3": (r"^start = \[0.690, -1.047\].*$", "start = {}"),
    "scene3_erratic": (r'^motion = "back_and_forth"', 'motion = "back_and_forth"\nstart = {}'),
}


@pytest.mark.parametrize("name", ["scene3", "scene3_erratic"])
def test_dynamic_obstacle_overlaps_robot(tmp_path: Path, name: str) -> None:
    # robot 0 starts at (1.0, 0.5) + 2 m at 15 deg = (2.93, 1.02) in both scenes
    pattern, new = _MOVED_START[name]
    path = variant(tmp_path, name, pattern, new.format("[2.9, 1.0]"))
    assert error(path).startswith(f"{path}: dynamic_obstacles[0].start [2.9, 1.0] overlaps robot 0")


@pytest.mark.parametrize(
    ("name", "start"),
    [
        ("scene3", "[2.3, 1.25]"),  # inside the box at 30 deg, x 2.199..2.399, y 1.15..1.35
        ("scene3_erratic", "[1.0, 1.8]"),  # 0.1 m below the box at 90 deg, x 0.9..1.1, y 1.9..
    ],
)
def test_dynamic_obstacle_overlaps_box(tmp_path: Path, name: str, start: str) -> None:
    pattern, new = _MOVED_START[name]
    path = variant(tmp_path, name, pattern, new.format(start))
    assert error(path).startswith(
        f"{path}: dynamic_obstacles[0].start {start} overlaps obstacles[0]"
    )


# ---------------------------------------------------------------- max_neighbors warning


@pytest.mark.parametrize("name", list_scenes())
def test_builtin_scenes_cover_every_neighbor(name: str) -> None:
    """At its own robot count, every built-in scene's max_neighbors covers every other robot
    and dynamic obstacle, so it loads without a NeighborCountWarning."""
    assert neighbor_warnings(name) == []
    s = load_scene(name)
    assert s.orca.max_neighbors >= s.num_robots - 1 + len(s.dynamic_obstacles)


@pytest.mark.parametrize(("n", "warns"), [(12, False), (13, True), (20, True)])
def test_more_robots_than_max_neighbors_warns(n: int, warns: bool) -> None:
    caught = neighbor_warnings("circle", num_robots=n)  # max_neighbors = 11
    assert len(caught) == int(warns)
    if warns:
        msg = str(caught[0].message)
        assert msg.startswith("circle.toml: orca.max_neighbors = 11 is below the ")
        assert f"({n - 1} robots, 0 dynamic obstacles)" in msg
        assert issubclass(caught[0].category, UserWarning)
        assert caught[0].filename == __file__  # it points at the caller of load_scene


def test_max_neighbors_counts_dynamic_obstacles(tmp_path: Path) -> None:
    """scene3: 11 other robots + 2 dynamic obstacles = 13 entities; its 13 is enough (see
    test_builtin_scenes_cover_every_neighbor), 12 is too few."""
    path = variant(tmp_path, "scene3", r"^max_neighbors = 13", "max_neighbors = 12")
    with pytest.warns(NeighborCountWarning, match=r"is below the 13 other entities") as caught:
        s = load_scene(path)
    assert s.orca.max_neighbors == 12  # a warning, not an error: the scene still loads
    assert str(caught[0].message).startswith(f"{path}: orca.max_neighbors = 12")
    assert "(11 robots, 2 dynamic obstacles)" in str(caught[0].message)


# ---------------------------------------------------------------- finished robots


@pytest.mark.parametrize("kind", ["parked", "cooperative", "rvo2"])
def test_finished_robots(kind: str) -> None:
    assert load_scene("scene1").finished_robots == "parked"
    assert load_scene("scene1", finished_robots=kind).finished_robots == kind
    assert load_scene("blocks", finished_robots=kind).finished_robots == kind


def test_finished_robots_invalid() -> None:
    msg = error("scene1", finished_robots="nope")
    assert msg.startswith("scene1.toml: option finished_robots must be one of ")
    assert "parked" in msg and "cooperative" in msg and "rvo2" in msg and "'nope'" in msg


# ---------------------------------------------------------------- waypoints and other motions


def test_waypoints_task(tmp_path: Path) -> None:
    text = MINIMAL.replace(
        'kind = "goto"\ngoals = [[0.0, 2.0], [1.0, 2.0]]',
        'kind = "waypoints"\nwaypoints = [[0.0, 3.0], [3.0, 3.0], [3.0, 0.0]]',
    )
    s = load_scene(write(tmp_path, text))
    assert s.task.kind == "waypoints" and s.task.waypoints.shape == (2, 3, 2)
    per_robot = text.replace(
        "waypoints = [[0.0, 3.0], [3.0, 3.0], [3.0, 0.0]]",
        "waypoints = [[[0.0, 3.0]], [[1.0, 3.0]], [[2.0, 3.0]]]",
    )
    path = write(tmp_path, per_robot)
    assert error(path).startswith(f"{path}: task.waypoints has 3 lists but there are 2 robots")
    bad = text.replace("waypoints = [[0.0, 3.0], [3.0, 3.0], [3.0, 0.0]]", "waypoints = [1.0, 2.0]")
    path = write(tmp_path, bad)
    assert error(path).startswith(f"{path}: task.waypoints must be [[x, y], ...]")


@pytest.mark.parametrize(
    ("motion", "fields", "expected"),
    [
        ("pursue", "start = [5.0, 5.0]", None),
        ("random_waypoints", "start = [5.0, 5.0]\narea = [4.0, 4.0, 6.0, 6.0]", None),
        ("waypoints", "points = [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]]", None),
        ("pursue", "", "dynamic_obstacles[0].start is required"),
        ("random_waypoints", "start = [5.0, 5.0]", "dynamic_obstacles[0].area is required"),
        ("waypoints", "points = [[5.0, 5.0]]", "dynamic_obstacles[0].points needs at least 2"),
        (
            "pursue",
            "start = [5.0, 5.0]\nvelocity = [1.0, 0.0]",
            "dynamic_obstacles[0].velocity is not used by motion 'pursue'",
        ),
    ],
)
def test_other_motions(tmp_path: Path, motion: str, fields: str, expected: str | None) -> None:
    text = MINIMAL + (
        f'[[dynamic_obstacles]]\nmotion = "{motion}"\nradius = 0.2\nmax_speed = 1.0\n{fields}\n'
    )
    path = write(tmp_path, text)
    if expected is None:
        ob = load_scene(path).dynamic_obstacles[0]
        assert ob.motion == motion
        if motion == "waypoints":
            np.testing.assert_array_equal(ob.start, ob.points[0])
    else:
        assert error(path).startswith(f"{path}: {expected}")


@more_robots
def test_many_robots_without_bounded_sensing_warn_and_name_the_option() -> None:
    from orca_env.scenes.loader import DenseSensingWarning

    def dense(**options: object) -> list[str]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_scene("random", **options)  # type: ignore[arg-type]
        return [str(w.message) for w in caught if issubclass(w.category, DenseSensingWarning)]

    (message,) = dense(num_robots=1001)
    assert "1001 robots measures all 1001 entities" in message
    assert "sensing_neighbors" in message
    assert dense(num_robots=1000) == []
    assert dense(num_robots=5000, sensing_neighbors=16) == []
