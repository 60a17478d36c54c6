"""Scripted motions of the non-cooperative dynamic obstacles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import orca_env
from orca_env.core.geometry import point_segment_distance
from orca_env.scenes.spec import DynamicObstacleSpec
from orca_env.world.dynamic_obstacles import DynamicObstacles

NO_ROBOTS = np.zeros((0, 2))


def spec(motion: str, **fields: object) -> DynamicObstacleSpec:
    """A spec with array fields converted; radius 0.1 m and 1 m/s unless given."""
    values: dict = {"radius": 0.1, "max_speed": 1.0, **fields}
    for key in ("start", "velocity", "points", "area"):
        if values.get(key) is not None:
            values[key] = np.asarray(values[key], dtype=np.float64)
    return DynamicObstacleSpec(motion=motion, **values)  # type: ignore[arg-type]


def simulate(
    specs: list[DynamicObstacleSpec],
    steps: int,
    dt: float,
    seed: int = 0,
    robots: NDArray[np.float64] = NO_ROBOTS,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """((steps + 1, M, 2) positions, (steps, M, 2) velocities) from reset on."""
    obstacles = DynamicObstacles(specs)
    rng = np.random.default_rng(seed)
    obstacles.reset(rng)
    positions, velocities = [obstacles.positions.copy()], []
    for _ in range(steps):
        obstacles.step(dt, robots, rng)
        positions.append(obstacles.positions.copy())
        velocities.append(obstacles.velocities.copy())
    return np.array(positions), np.array(velocities)


def step_lengths(positions: NDArray[np.float64]) -> NDArray[np.float64]:
    """(steps, M) distance moved per step."""
    return np.linalg.norm(np.diff(positions, axis=0), axis=-1)


def mirror(u0: float, lo: float, hi: float, travel: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where a point starting at ``u0`` in [lo, hi] is after ``travel``, reflected by the walls."""
    width = hi - lo
    m = np.mod(u0 - lo + travel, 2 * width)
    return lo + np.where(m <= width, m, 2 * width - m)


# -- bounce -------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.5, 4.0),
    st.floats(0.5, 4.0),
    st.floats(0.05, 0.2),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(-math.pi, math.pi),
    st.floats(0.1, 3.0),
    st.floats(0.01, 0.25),
)
def test_bounce_reflects_inside_its_area(
    w: float, h: float, r: float, fx: float, fy: float, heading: float, speed: float, dt: float
) -> None:
    """A bouncing disc stays in its area and moves like a specular reflection off the walls.

    Steps are kept no longer than the free width, the range where one reflection per step is
    enough (see ``test_bounce_with_steps_longer_than_the_area``).
    """
    area = (-1.0, 2.0, -1.0 + w, 2.0 + h)
    lo = np.array([area[0] + r, area[1] + r])
    hi = np.array([area[2] - r, area[3] - r])
    if speed * dt > min(hi - lo):
        speed = 0.9 * min(hi - lo) / dt
    start = lo + np.array([fx, fy]) * (hi - lo)
    velocity = speed * np.array([math.cos(heading), math.sin(heading)])
    positions, velocities = simulate(
        [spec("bounce", radius=r, max_speed=speed, start=start, velocity=velocity, area=area)],
        200,
        dt,
    )
    p = positions[:, 0]
    assert (p >= lo - 1e-9).all() and (p <= hi + 1e-9).all()
    assert (step_lengths(positions) <= speed * dt * (1 + 1e-9)).all()
    travel = np.arange(201) * dt
    for axis in (0, 1):
        expected = mirror(start[axis], lo[axis], hi[axis], velocity[axis] * travel)
        np.testing.assert_allclose(p[:, axis], expected, atol=1e-7)
    np.testing.assert_allclose(velocities[:, 0], np.diff(p, axis=0) / dt, atol=1e-9)


def test_bounce_reverses_at_a_wall() -> None:
    """Heading for the wall at x = 0.9: reflected there, then moving back."""
    positions, velocities = simulate(
        [spec("bounce", start=[0.0, 0.0], velocity=[0.5, 0.0], area=[-1.0, -1.0, 1.0, 1.0])],
        6,
        0.5,
    )
    np.testing.assert_allclose(positions[:, 0, 0], [0.0, 0.25, 0.5, 0.75, 0.8, 0.55, 0.3])
    assert (velocities[:4, 0, 0] > 0).all() and (velocities[4:, 0, 0] < 0).all()
    assert not positions[:, 0, 1].any()


def test_bounce_velocity_capped_at_max_speed() -> None:
    """An initial velocity faster than max_speed is scaled down to it."""
    positions, _ = simulate(
        [
            spec(
                "bounce",
                max_speed=0.5,
                start=[0.0, 0.0],
                velocity=[3.0, 4.0],
                area=[-9.0, -9.0, 9.0, 9.0],
            )
        ],
        4,
        0.1,
    )
    np.testing.assert_allclose(step_lengths(positions), 0.05, rtol=1e-12)


def test_bounce_with_steps_longer_than_the_area() -> None:
    """A small area and a long step: still inside, still at most max_speed * dt per step."""
    positions, _ = simulate(
        [
            spec(
                "bounce",
                radius=0.15,
                start=[0.2, 0.2],
                velocity=[1.0, 0.0],
                area=[0.0, 0.0, 0.4, 0.4],
            )
        ],
        20,
        0.25,
    )
    x = positions[:, 0, 0]
    assert (x >= 0.15 - 1e-9).all() and (x <= 0.25 + 1e-9).all()
    assert (step_lengths(positions) <= 0.25 * (1 + 1e-9)).all()


# -- back_and_forth, waypoints --------------------------------------------------------------


def test_back_and_forth_reaches_both_ends() -> None:
    """It shuttles on the segment, arriving exactly at each end in turn."""
    ends = np.array([[0.0, 0.0], [1.2, 0.9]])  # 1.5 m long
    positions, _ = simulate(
        [spec("back_and_forth", max_speed=0.4, start=ends[0], points=ends)], 40, 0.5
    )
    p = positions[:, 0]
    assert (step_lengths(positions) <= 0.2 * (1 + 1e-12)).all()
    at_end = [int(i) for i in range(len(p)) for e in (0, 1) if np.array_equal(p[i], ends[e])]
    hits = [int(np.array_equal(p[i], ends[1])) for i in at_end]
    assert hits[:5] == [0, 1, 0, 1, 0]
    # 1.5 m at 0.2 m per step: 7.5 steps per leg, so an end is reached every 8 steps.
    assert at_end[:5] == [0, 8, 16, 24, 32]
    # On the segment all the time.
    direction = (ends[1] - ends[0]) / 1.5
    along = (p - ends[0]) @ direction
    np.testing.assert_allclose(p, ends[0] + along[:, None] * direction, atol=1e-12)
    assert along.min() >= -1e-12 and along.max() <= 1.5 + 1e-12


def test_waypoints_loop_in_order() -> None:
    """It visits the points in order and starts over after the last."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    positions, _ = simulate(
        [spec("waypoints", max_speed=1.0, start=square[0], points=square)], 60, 0.25
    )
    p = positions[:, 0]
    assert (step_lengths(positions) <= 0.25 * (1 + 1e-12)).all()
    visits = [k for i in range(1, len(p)) for k in range(4) if np.array_equal(p[i], square[k])]
    # Consecutive duplicates (a waypoint reached then left) collapse to one visit each.
    order = [k for j, k in enumerate(visits) if j == 0 or visits[j - 1] != k]
    assert len(order) >= 12
    assert all((b - a) % 4 == 1 for a, b in itertools.pairwise(order))


def test_waypoints_from_another_start() -> None:
    """Starting off the loop, it first goes to points[0]."""
    pts = np.array([[2.0, 0.0], [2.0, 2.0]])
    positions, _ = simulate([spec("waypoints", start=[0.0, 0.0], points=pts)], 3, 1.0)
    np.testing.assert_allclose(positions[:, 0], [[0, 0], [1, 0], [2, 0], [2, 1]], atol=1e-12)


# -- random_waypoints ---------------------------------------------------------------------


def random_spec(
    area: tuple[float, float, float, float] = (-1.0, 0.0, 2.0, 1.5),
) -> DynamicObstacleSpec:
    """A random walker of radius 0.2 m at 0.8 m/s in ``area``."""
    return spec("random_waypoints", radius=0.2, max_speed=0.8, start=[0.5, 0.75], area=area)


def test_random_waypoints_stay_in_area_and_move() -> None:
    """The disc stays in its area, moves at most max_speed * dt and covers the area."""
    positions, _ = simulate([random_spec()], 600, 0.1, seed=4)
    p = positions[:, 0]
    assert (p[:, 0] >= -0.8 - 1e-12).all() and (p[:, 0] <= 1.8 + 1e-12).all()
    assert (p[:, 1] >= 0.2 - 1e-12).all() and (p[:, 1] <= 1.3 + 1e-12).all()
    lengths = step_lengths(positions)
    assert (lengths <= 0.08 * (1 + 1e-12)).all()
    assert np.median(lengths) == pytest.approx(0.08)
    assert np.ptp(p[:, 0]) > 1.5 and np.ptp(p[:, 1]) > 0.6


def test_random_waypoints_are_seeded() -> None:
    """Same generator seed, same path; another seed, another path."""
    a, _ = simulate([random_spec(), random_spec()], 100, 0.1, seed=1)
    b, _ = simulate([random_spec(), random_spec()], 100, 0.1, seed=1)
    c, _ = simulate([random_spec(), random_spec()], 100, 0.1, seed=2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:, 0], a[:, 1])  # two walkers draw different targets


def test_reset_restarts_the_motion() -> None:
    """reset() with the same seed repeats the same random path from the start."""
    obstacles = DynamicObstacles([random_spec()])
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(9)
        obstacles.reset(rng)
        path = [obstacles.positions.copy()]
        for _ in range(30):
            obstacles.step(0.1, NO_ROBOTS, rng)
            path.append(obstacles.positions.copy())
        runs.append(np.array(path))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0][0, 0], [0.5, 0.75])


# -- pursue -------------------------------------------------------------------------------


def test_pursue_approaches_the_nearest_robot() -> None:
    """Each step it closes max_speed * dt on the nearest robot, then sits on it."""
    robots = np.array([[3.0, 4.0], [-6.0, 0.0], [10.0, 10.0]])
    positions, _ = simulate(
        [spec("pursue", max_speed=0.5, start=[0.0, 0.0])], 12, 1.0, robots=robots
    )
    p = positions[:, 0]
    distance = np.linalg.norm(p - robots[0], axis=1)
    np.testing.assert_allclose(distance[:11], 5.0 - 0.5 * np.arange(11), atol=1e-12)
    np.testing.assert_array_equal(p[-1], robots[0])
    assert (step_lengths(positions) <= 0.5 * (1 + 1e-12)).all()


def test_pursue_switches_to_whoever_is_nearest() -> None:
    """The chase follows the robot nearest now, and stands still without robots."""
    obstacles = DynamicObstacles([spec("pursue", max_speed=1.0, start=[0.0, 0.0])])
    rng = np.random.default_rng(0)
    obstacles.reset(rng)
    obstacles.step(0.5, np.array([[2.0, 0.0], [0.0, -5.0]]), rng)
    np.testing.assert_allclose(obstacles.positions[0], [0.5, 0.0], atol=1e-12)
    obstacles.step(0.5, np.array([[2.0, 0.0], [0.5, 1.0]]), rng)
    np.testing.assert_allclose(obstacles.positions[0], [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(obstacles.velocities[0], [0.0, 1.0], atol=1e-12)
    obstacles.step(0.5, NO_ROBOTS, rng)
    np.testing.assert_allclose(obstacles.positions[0], [0.5, 0.5], atol=1e-12)
    assert not obstacles.velocities.any()


# -- every motion -------------------------------------------------------------------------


motion_specs = st.sampled_from(
    [
        spec("bounce", start=[0.0, 0.0], velocity=[0.6, -0.8], area=[-1.0, -1.0, 1.0, 1.0]),
        spec("back_and_forth", start=[0.0, 0.0], points=[[0.0, 0.0], [0.3, 1.7]]),
        spec("waypoints", start=[1.0, 1.0], points=[[0.0, 0.0], [0.3, 0.0], [0.0, 2.0]]),
        spec("random_waypoints", start=[0.0, 0.0], area=[-1.0, -1.0, 1.0, 1.0]),
        spec("pursue", start=[0.0, 0.0]),
    ]
)


@settings(max_examples=40, deadline=None)
@given(st.lists(motion_specs, min_size=1, max_size=5), st.floats(0.01, 0.2), st.integers(0, 99))
def test_no_motion_exceeds_max_speed(
    specs: list[DynamicObstacleSpec], dt: float, seed: int
) -> None:
    """Whatever the mix, no obstacle moves more than max_speed * dt in a step."""
    robots = np.random.default_rng(seed).uniform(-2.0, 2.0, (3, 2))
    positions, velocities = simulate(specs, 80, dt, seed=seed, robots=robots)
    limit = np.array([s.max_speed for s in specs]) * dt
    assert (step_lengths(positions) <= limit * (1 + 1e-9)).all()
    np.testing.assert_allclose(velocities, np.diff(positions, axis=0) / dt, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(motion_specs, min_size=1, max_size=5), st.floats(0.01, 0.3), st.integers(0, 99))
def test_next_velocities_are_the_next_step(
    specs: list[DynamicObstacleSpec], dt: float, seed: int
) -> None:
    """The oracle's preview is bit-identical to the velocities of the step that follows, and it
    draws nothing from the episode's generator (the random targets stay the same)."""
    robots = np.random.default_rng(seed).uniform(-2.0, 2.0, (3, 2))
    obstacles, twin = DynamicObstacles(specs), DynamicObstacles(specs)
    rng, twin_rng = np.random.default_rng(seed), np.random.default_rng(seed)
    obstacles.reset(rng)
    twin.reset(twin_rng)
    for _ in range(80):
        preview = obstacles.next_velocities(dt, robots)
        obstacles.step(dt, robots, rng)
        twin.step(dt, robots, twin_rng)
        np.testing.assert_array_equal(preview, obstacles.velocities)
        np.testing.assert_array_equal(obstacles.positions, twin.positions)
        robots = robots + 0.05


WITH_DYNAMIC = [
    name for name in orca_env.list_scenes() if orca_env.load_scene(name).dynamic_obstacles
]


@pytest.mark.parametrize("name", WITH_DYNAMIC)
def test_obstacle_speed_option_in_the_env(name: str) -> None:
    """obstacle_speed 1.5: the obstacles move at up to, and reach, 1.5 m/s, and keep to their
    lines (back_and_forth) and areas (bounce)."""
    env = orca_env.parallel_env(name, obstacle_speed=1.5, max_cycles=120)
    env.reset(seed=0)
    assert all(s.max_speed == 1.5 for s in env.scene.dynamic_obstacles)
    while env.agents:
        env.step({a: np.zeros(2) for a in env.agents})
    lengths = step_lengths(env.dynamic_trajectory)
    dt = env.scene.time_step
    assert (lengths <= 1.5 * dt * (1 + 1e-9)).all()
    assert np.median(lengths, axis=0) == pytest.approx([1.5 * dt] * lengths.shape[1])
    for k, ob in enumerate(env.scene.dynamic_obstacles):
        path = env.dynamic_trajectory[:, k]
        if ob.motion == "bounce":
            lo, hi = ob.area[:2] + ob.radius, ob.area[2:] - ob.radius
            assert (path >= lo - 1e-9).all() and (path <= hi + 1e-9).all()
        if ob.motion == "back_and_forth":
            a, b = ob.points[:1], ob.points[1:]
            assert point_segment_distance(path, a, b).max() < 1e-3  # points rounded to mm


def test_the_built_in_scenes_have_both_wall_and_line_motions() -> None:
    """The env test above sees a bounce (scene3_erratic) and a back_and_forth (scene3)."""
    motions = {ob.motion for n in WITH_DYNAMIC for ob in orca_env.load_scene(n).dynamic_obstacles}
    assert {"scene3", "scene3_erratic"} <= set(WITH_DYNAMIC)
    assert {"bounce", "back_and_forth"} <= motions
