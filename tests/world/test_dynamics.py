"""The three robot dynamics models, as functions and inside the World."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from orca_env.scenes import load_scene
from orca_env.world import World
from orca_env.world.dynamics import (
    clip_to_disc,
    holonomic,
    holonomic_accel,
    holonomic_step,
    unicycle,
)

EPS = 1e-9
MAX_STEPS = 64
"""Most steps one example of a convergence test runs: the start is drawn at most this many
steps' worth of change (``max_accel * dt`` or ``max_angular_speed * dt``) from the target, so an
example's work is bounded whatever the drawn limits (with w = 0.1 rad/s and dt = 0.01 s a half
turn alone took 3,142 steps and broke hypothesis' deadline on a loaded machine)."""

coord = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
vector = st.tuples(coord, coord).map(np.array)
speed = st.floats(0.05, 5.0)
step = st.floats(0.01, 0.5)
accel = st.floats(0.1, 20.0)
turn_rate = st.floats(0.1, 20.0)
angle = st.floats(-math.pi, math.pi)


def norms(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row norms."""
    return np.linalg.norm(v, axis=-1)


def wrap(a: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def in_disc(max_speed: float) -> st.SearchStrategy[NDArray[np.float64]]:
    """Vectors inside the disc of radius ``max_speed``."""
    return st.tuples(st.floats(0.0, 1.0), angle).map(
        lambda ra: max_speed * ra[0] * np.array([math.cos(ra[1]), math.sin(ra[1])])
    )


# -- holonomic ----------------------------------------------------------------------------


@given(st.lists(vector, min_size=1, max_size=8), speed)
def test_holonomic_clips_to_the_disc(commands: list, max_speed: float) -> None:
    """Inside the disc the command is kept exactly; outside it is scaled onto the circle."""
    c = np.array(commands)
    v = holonomic(c, max_speed)
    assert (norms(v) <= max_speed * (1 + EPS)).all()
    inside = norms(c) <= max_speed
    np.testing.assert_array_equal(v[inside], c[inside])
    out = ~inside
    np.testing.assert_allclose(norms(v[out]), max_speed, rtol=1e-12)
    # Same direction: parallel and pointing the same way.
    cross = c[out, 0] * v[out, 1] - c[out, 1] * v[out, 0]
    assert (np.abs(cross) <= 1e-9 * (1 + norms(c[out]) ** 2)).all()
    assert (np.einsum("ij,ij->i", c[out], v[out]) > 0).all()


def test_clip_to_disc_per_robot_limits_and_zero() -> None:
    """Limits may differ per robot; a zero vector stays zero."""
    c = np.array([[3.0, 4.0], [3.0, 4.0], [0.0, 0.0]])
    out = clip_to_disc(c, np.array([1.0, 10.0, 1.0]))
    np.testing.assert_allclose(out, [[0.6, 0.8], [3.0, 4.0], [0.0, 0.0]], rtol=1e-15)


@pytest.mark.parametrize("huge", [1e154, 1e200, 1e300, 1.7e308])
def test_huge_commands_keep_their_direction(huge: float) -> None:
    """Any finite command is scaled onto the disc without overflow (1e300 used to give 0)."""
    commands = np.array([[huge, 0.0], [-huge, huge], [0.0, -huge], [huge, 1.0]])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        out = clip_to_disc(commands, np.array([0.94, 2.0, 1.0, 1.0]))
    expected = [[0.94, 0.0], [-math.sqrt(2), math.sqrt(2)], [0.0, -1.0], [1.0, 0.0]]
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-150)
    velocities, _ = unicycle(commands, np.zeros(4), 1.0, 4.0, 0.05)
    assert np.isfinite(velocities).all() and (norms(velocities) <= 1.0 + EPS).all()
    accel = holonomic_accel(commands, np.zeros((4, 2)), 1.0, 2.0, 0.05)
    np.testing.assert_allclose(norms(accel), 0.1, rtol=1e-12)


# -- holonomic_accel ----------------------------------------------------------------------


@given(st.data(), speed, accel, step)
def test_holonomic_accel_limits_the_change(
    data: st.DataObject, max_speed: float, max_accel: float, dt: float
) -> None:
    """|dv| <= max_accel * dt, |v| <= max_speed, and the command is reached when in reach."""
    v = np.array([data.draw(in_disc(max_speed)) for _ in range(4)])
    c = np.array([data.draw(vector) for _ in range(4)])
    new = holonomic_accel(c, v, max_speed, max_accel, dt)
    limit = max_accel * dt
    assert (norms(new - v) <= limit * (1 + EPS) + 1e-12).all()
    assert (norms(new) <= max_speed * (1 + EPS)).all()
    target = clip_to_disc(c, max_speed)
    gap = norms(target - v)
    near = gap <= limit
    np.testing.assert_allclose(new[near], target[near], atol=1e-9)
    far = ~near
    # Otherwise a full-size step straight toward the (clipped) command.
    np.testing.assert_allclose(norms(new[far] - v[far]), limit, rtol=1e-9)
    direction = (target[far] - v[far]) / gap[far, None]
    np.testing.assert_allclose(new[far] - v[far], limit * direction, atol=1e-9)


@given(in_disc(1.0), vector, accel, step)
def test_holonomic_accel_converges(
    start: NDArray, command: NDArray, max_accel: float, dt: float
) -> None:
    """Repeated steps reach the clipped command after ceil(distance / (a dt)) steps.

    The initial velocity lies on the segment from the target to ``start`` (inside the disc, as
    both ends are), at most ``MAX_STEPS`` steps of ``a dt`` away from the target.
    """
    target = clip_to_disc(command[None], 1.0)[0]
    gap = float(np.linalg.norm(start - target))
    shrink = min(1.0, MAX_STEPS * max_accel * dt / gap) if gap > 0.0 else 1.0
    v0 = target + shrink * (start - target)
    steps = math.ceil(np.linalg.norm(target - v0) / (max_accel * dt) + 1e-9)
    assert steps <= MAX_STEPS + 1
    v = v0[None].copy()
    for _ in range(steps):
        v = holonomic_accel(command[None], v, 1.0, max_accel, dt)
    np.testing.assert_allclose(v[0], target, atol=1e-9)


# -- unicycle -----------------------------------------------------------------------------


@settings(max_examples=200)
@given(st.lists(st.tuples(vector, angle), min_size=1, max_size=8), speed, turn_rate, step)
def test_unicycle_forward_only_and_turn_limited(
    cases: list, max_speed: float, max_angular_speed: float, dt: float
) -> None:
    """Never backwards, never sideways, at most max_speed, turning at most w * dt."""
    c = np.array([cmd for cmd, _ in cases])
    h = np.array([head for _, head in cases])
    v, new_h = unicycle(c, h, max_speed, max_angular_speed, dt)
    assert (np.abs(wrap(new_h - h)) <= max_angular_speed * dt + 1e-9).all()
    assert (np.abs(new_h) <= math.pi + 1e-12).all()
    forward = np.column_stack([np.cos(new_h), np.sin(new_h)])
    along = np.einsum("ij,ij->i", v, forward)
    assert (along >= -1e-12).all()
    np.testing.assert_allclose(v, along[:, None] * forward, atol=1e-9)
    assert (norms(v) <= max_speed * (1 + EPS)).all()
    # The robot drives at the part of the command it can follow: never faster than it.
    assert (norms(v) <= norms(clip_to_disc(c, max_speed)) * (1 + EPS) + 1e-12).all()


@given(vector, speed, turn_rate, step)
def test_unicycle_aligned_follows_exactly(
    command: NDArray, max_speed: float, max_angular_speed: float, dt: float
) -> None:
    """Heading along the command: the robot moves with the clipped command, no turn."""
    if np.linalg.norm(command) < 1e-6:
        return
    heading = np.array([math.atan2(command[1], command[0])])
    v, new_h = unicycle(command[None], heading, max_speed, max_angular_speed, dt)
    np.testing.assert_allclose(v[0], clip_to_disc(command[None], max_speed)[0], atol=1e-12)
    assert abs(wrap(new_h[0] - heading[0])) < 1e-12


@given(vector, st.floats(-1.0, 1.0), turn_rate, step)
def test_unicycle_aligns_then_follows(
    command: NDArray, offset: float, max_angular_speed: float, dt: float
) -> None:
    """A constant command is followed exactly once the turn (ceil(error / (w dt)) steps) is done.

    The initial heading error is ``offset`` times the largest error to test: pi (any heading)
    or, for a small turn rate ``w dt``, ``MAX_STEPS`` steps' worth of turning.
    """
    if np.linalg.norm(command) < 1e-6:
        return
    max_turn = max_angular_speed * dt
    error = offset * min(math.pi, MAX_STEPS * max_turn)
    c = command[None]
    h = wrap(math.atan2(command[1], command[0]) - error)[None]
    steps = math.ceil(abs(error) / max_turn) + 1
    assert steps <= MAX_STEPS + 1
    for _ in range(steps):
        v, h = unicycle(c, h, 1.0, max_angular_speed, dt)
    np.testing.assert_allclose(v[0], clip_to_disc(c, 1.0)[0], atol=1e-9)


def test_unicycle_stops_for_tiny_commands_and_turns_in_place_behind() -> None:
    """Below 1e-9 m/s: stop without turning; a command behind it: turn, do not reverse."""
    c = np.array([[1e-10, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    h = np.array([2.0, 0.0, 0.0])
    v, new_h = unicycle(c, h, 1.0, 4.0, 0.1)
    np.testing.assert_array_equal(v[0], [0.0, 0.0])
    assert new_h[0] == 2.0
    np.testing.assert_allclose(v[1], [0.0, 0.0], atol=1e-15)  # 180 deg off, 0.4 rad turned
    assert abs(new_h[1]) == pytest.approx(0.4)
    # 90 deg to the left, 0.4 rad turned: drives at cos(pi/2 - 0.4) of the command's speed.
    assert new_h[2] == pytest.approx(0.4)
    np.testing.assert_allclose(np.linalg.norm(v[2]), math.cos(math.pi / 2 - 0.4), rtol=1e-12)


# -- inside the World ---------------------------------------------------------------------


def run_world(dynamics: str, steps: int = 60) -> tuple[World, list, list, list]:
    """scene1 under ``dynamics`` with random commands (some far outside the disc)."""
    world = World(load_scene("scene1", dynamics=dynamics, noise_std=0.0))
    rng = np.random.default_rng(3)
    world.reset(rng)
    positions, velocities, headings = [world.positions.copy()], [], [world.headings.copy()]
    for _ in range(steps):
        commands = rng.normal(0.0, 1.0, (world.num_robots, 2))
        world.step(commands, rng)
        positions.append(world.positions.copy())
        velocities.append(world.velocities.copy())
        headings.append(world.headings.copy())
    return world, positions, velocities, headings


@pytest.mark.parametrize("dynamics", ["holonomic", "holonomic_accel", "unicycle"])
def test_world_moves_with_its_velocity_within_max_speed(dynamics: str) -> None:
    """Each step moves a robot by velocity * dt, at most max_speed * dt."""
    world, positions, velocities, _ = run_world(dynamics)
    dt, max_speed = world.scene.time_step, world.scene.max_speed
    for k, v in enumerate(velocities):
        np.testing.assert_allclose(positions[k + 1] - positions[k], v * dt, atol=1e-12)
        assert (norms(v) <= max_speed * (1 + EPS)).all()


def test_world_holonomic_accel_limits_acceleration() -> None:
    """In the World, |dv| <= max_accel * dt from rest on."""
    world, _, velocities, _ = run_world("holonomic_accel")
    limit = world.scene.max_accel * world.scene.time_step
    previous = np.zeros_like(velocities[0])
    for v in velocities:
        assert (norms(v - previous) <= limit * (1 + EPS)).all()
        previous = v


def test_world_unicycle_drives_along_its_heading() -> None:
    """In the World, a unicycle moves along its new heading, forward, turning at most w dt."""
    world, positions, _, headings = run_world("unicycle")
    max_turn = world.scene.max_angular_speed * world.scene.time_step
    for k in range(len(positions) - 1):
        moved = positions[k + 1] - positions[k]
        forward = np.column_stack([np.cos(headings[k + 1]), np.sin(headings[k + 1])])
        along = np.einsum("ij,ij->i", moved, forward)
        assert (along >= -1e-12).all()
        np.testing.assert_allclose(moved, along[:, None] * forward, atol=1e-12)
        assert (np.abs(wrap(headings[k + 1] - headings[k])) <= max_turn + 1e-9).all()


def test_world_unicycle_starts_facing_its_target() -> None:
    """At reset a unicycle faces its first target (scene 1: the centre, inward)."""
    world = World(load_scene("scene1", dynamics="unicycle"))
    world.reset(np.random.default_rng(0))
    inward = -world.positions
    np.testing.assert_allclose(
        wrap(world.headings - np.arctan2(inward[:, 1], inward[:, 0])), 0.0, atol=1e-12
    )


big_coord = st.floats(-1e200, 1e200, allow_nan=False) | coord


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(big_coord, big_coord), min_size=1, max_size=6),
    st.lists(speed, min_size=6, max_size=6),
    st.lists(st.booleans(), min_size=6, max_size=6),
    step,
)
def test_holonomic_step_is_clip_zero_clip_integrate(
    commands: list, speeds: list, done: list, dt: float
) -> None:
    """The fused pass gives what its numpy form gives, bit for bit: commands clipped and zeroed
    where done, velocities clipped again, positions + velocities * dt; None (the general path)
    when a component exceeds 1e150."""
    c = np.array(commands)
    n = c.shape[0]
    max_speed, finished = np.array(speeds[:n]), np.array(done[:n])
    positions = np.arange(2 * n, dtype=np.float64).reshape(n, 2)
    fused = holonomic_step(c, max_speed, finished, positions, dt)
    if np.abs(c).max() > 1e150:
        assert fused is None
        return
    assert fused is not None
    clipped = np.where(finished[:, None], 0.0, clip_to_disc(c, max_speed))
    velocities = holonomic(clipped, max_speed)
    for got, want in zip(fused, (clipped, velocities, positions + velocities * dt), strict=True):
        assert got.tobytes() == want.tobytes()


def test_holonomic_step_leaves_other_inputs_to_the_general_path() -> None:
    ones, done = np.ones(2), np.zeros(2, dtype=bool)
    positions = np.zeros((2, 2))
    assert holonomic_step(np.ones((2, 2), np.float32), ones, done, positions, 0.1) is None
    assert holonomic_step(np.ones((3, 2)), ones, done, positions, 0.1) is None
    assert holonomic_step([[1.0, 0.0]] * 2, ones, done, positions, 0.1) is None  # type: ignore[arg-type]


def test_world_takes_huge_commands_at_max_speed() -> None:
    """A command of 1e300 m/s leaves the fused path and moves the robot at max speed along it."""
    world = World(load_scene("circle", num_robots=2))
    world.reset(np.random.default_rng(0))
    start = world.positions.copy()
    world.step(np.array([[1e300, 0.0], [0.0, -1e300]]), np.random.default_rng(0))
    step_length = world.scene.max_speed * world.scene.time_step
    np.testing.assert_allclose(world.positions - start, [[step_length, 0.0], [0.0, -step_length]])
