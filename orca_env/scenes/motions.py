"""The motions of dynamic obstacles: one class per ``motion`` of a scene file, in a registry.

A motion class owns everything about its motion: the scene-file fields it takes and their
validation (:meth:`Motion.read`, which the loader calls), and, as an instance bound to one
obstacle's :class:`~orca_env.scenes.spec.DynamicObstacleSpec`, its state: :meth:`Motion.reset`,
:meth:`Motion.step` and :meth:`Motion.next_velocity` (the velocity the next step will give,
without taking it: the oracle's preview). :class:`orca_env.world.dynamic_obstacles.DynamicObstacles`
keeps the arrays (positions, velocities) and calls the motions in obstacle order.

Every motion moves at most ``max_speed * dt`` per step. Positions are ``(x, y)`` tuples of
floats in m, ``dt`` is in s, ``robot_positions`` is the (N, 2) array of the robots' true
positions in m before the step.

Adding a motion: a subclass with ``name`` and ``fields``, :meth:`Motion.read` and
:meth:`Motion.next_position` (plus :meth:`Motion.reset` and :meth:`Motion.step` when it has
state), decorated with :func:`register_motion`; then its row in docs/scenes.md.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

from orca_env.scenes.spec import DynamicObstacleSpec
from orca_env.scenes.toml_table import Table

Position = tuple[float, float]
"""(x, y), m."""


class Motion:
    """One obstacle's scripted motion; subclasses are registered with :func:`register_motion`.

    Class attributes:
        name: the ``motion`` string of the scene file.
        fields: its own scene-file fields, besides ``motion``, ``radius``, ``max_speed`` and
            ``start`` (which every motion has).
    """

    name: ClassVar[str]
    fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, spec: DynamicObstacleSpec) -> None:
        self.spec = spec

    @classmethod
    def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
        """Read and validate ``start`` and this motion's fields from its ``[[dynamic_obstacles]]``
        table: keyword arguments of :class:`DynamicObstacleSpec` (``start``, and any of
        ``velocity``, ``points``, ``area``, ``params``). ``radius`` m, ``max_speed`` m/s."""
        return {"start": t.point("start")}

    @classmethod
    def with_max_speed(cls, values: dict[str, Any], max_speed: float) -> dict[str, Any]:
        """The fields :meth:`read` gave, for another ``max_speed`` (m/s, the ``obstacle_speed``
        option); unchanged unless the motion stores a speed of its own."""
        return values

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the start of the motion (the obstacle is at ``spec.start``)."""

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        """Where the next step takes the obstacle from ``position``, without changing state."""
        raise NotImplementedError

    def step(
        self,
        position: Position,
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> Position:
        """Take the step: the new position; advances the motion's own state, drawing any random
        numbers from ``rng``."""
        return self.next_position(position, dt, robot_positions)

    def next_velocity(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        """(vx, vy) m/s: the velocity the next :meth:`step` will give, without taking it."""
        (px, py), (nx, ny) = position, self.next_position(position, dt, robot_positions)
        return (nx - px) / dt, (ny - py) / dt


MOTIONS: dict[str, type[Motion]] = {}
"""Motion name -> class, in registration order (the order error messages list them in)."""

M = TypeVar("M", bound=type[Motion])


def register_motion(cls: M) -> M:
    """Class decorator: make ``cls`` the motion ``cls.name`` of scene files."""
    name = cls.name
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise ValueError(f"motion name must match [a-z][a-z0-9_]*, got {name!r}")
    if MOTIONS.get(name, cls) is not cls:
        raise ValueError(f"motion {name!r} is already registered ({MOTIONS[name].__qualname__})")
    MOTIONS[name] = cls
    return cls


def motion_for(spec: DynamicObstacleSpec) -> Motion:
    """The motion instance that moves the obstacle ``spec``."""
    if spec.motion not in MOTIONS:
        raise ValueError(f"unknown motion {spec.motion!r}; motions: {', '.join(MOTIONS)}")
    return MOTIONS[spec.motion](spec)


def _start_in_area(t: Table, radius: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(start, area) with the disc of ``radius`` m inside the area at start."""
    start = t.point("start")
    area = t.area("area")
    inner_lo, inner_hi = area[:2] + radius, area[2:] - radius
    if not ((inner_lo <= start).all() and (start <= inner_hi).all()):
        raise t.error(
            "start",
            f"{start.tolist()} must keep the disc (radius {radius} m) inside area {area.tolist()}",
        )
    return start, area


def _toward(
    position: Sequence[float], target: Sequence[float], reach: float
) -> tuple[Position, bool]:
    """(new position, target reached): ``reach`` m straight toward ``target``, never past it."""
    (px, py), (tx, ty) = position, target
    ox, oy = tx - px, ty - py
    dist = math.hypot(ox, oy)
    if dist <= reach:
        return (tx, ty), True
    return (px + ox * (reach / dist), py + oy * (reach / dist)), False


def _reflect(x: float, v: float, lo: float, hi: float) -> tuple[float, float]:
    """Fold position ``x`` moving with ``v`` back into [lo, hi] by mirror reflections.

    Any number of reflections per step (a step may be longer than the free width); the
    velocity flips once per reflection. A free width of zero pins the disc at ``lo``.
    """
    width = hi - lo
    if width <= 0.0:
        return lo, 0.0
    q = math.floor((x - lo) / width)
    rest = (x - lo) - q * width
    if q % 2 == 0:
        return lo + rest, v
    return hi - rest, -v


@register_motion
class Bounce(Motion):
    """Constant ``velocity``, reflected by the walls of ``area`` (the disc stays inside)."""

    name = "bounce"
    fields = ("velocity", "area")

    @classmethod
    def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
        start, area = _start_in_area(t, radius)
        velocity = t.point("velocity")
        speed = float(np.hypot(*velocity))
        if speed == 0.0 or speed > max_speed * (1.0 + 1e-9):
            raise t.error(
                "velocity", f"speed must be > 0 and <= max_speed {max_speed:g} m/s, got {speed:g}"
            )
        return {"start": start, "area": area, "velocity": velocity}

    @classmethod
    def with_max_speed(cls, values: dict[str, Any], max_speed: float) -> dict[str, Any]:
        velocity = values["velocity"]
        return {**values, "velocity": velocity * (max_speed / float(np.hypot(*velocity)))}

    def reset(self, rng: np.random.Generator) -> None:
        v = np.asarray(self.spec.velocity, dtype=np.float64)
        speed = float(np.hypot(*v))
        scaled = v * (min(speed, self.spec.max_speed) / speed if speed > 0 else 0.0)
        vx, vy = scaled.tolist()
        self._velocity: Position = (vx, vy)

    def _fold(self, position: Position, dt: float) -> tuple[Position, Position]:
        """(new position, new velocity) after ``dt`` s, reflected by the walls."""
        (px, py), (vx, vy) = position, self._velocity
        x0, y0, x1, y1 = np.asarray(self.spec.area, dtype=np.float64).tolist()
        r = self.spec.radius
        nx, vx = _reflect(px + vx * dt, vx, x0 + r, x1 - r)
        ny, vy = _reflect(py + vy * dt, vy, y0 + r, y1 - r)
        return (nx, ny), (vx, vy)

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        return self._fold(position, dt)[0]

    def step(
        self,
        position: Position,
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> Position:
        new, self._velocity = self._fold(position, dt)
        return new


@register_motion
class BackAndForth(Motion):
    """Between ``points[0]`` and ``points[1]``, arriving exactly at each end; heads for
    ``points[1]`` first."""

    name = "back_and_forth"
    fields = ("points",)
    first_target: ClassVar[int] = 1

    @classmethod
    def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
        points = t.points("points", min_count=2)
        if cls.first_target == 1 and points.shape[0] != 2:
            raise t.error("points", f"must be exactly 2 points (the ends), got {points.shape[0]}")
        if (np.diff(points, axis=0) == 0.0).all(axis=1).any():
            raise t.error("points", "has two consecutive equal points")
        return {"start": t.point("start", points[0]), "points": points}

    def reset(self, rng: np.random.Generator) -> None:
        self._points = np.asarray(self.spec.points, dtype=np.float64)
        self._index = self.first_target

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        target = self._points[self._index].tolist()
        return _toward(position, target, self.spec.max_speed * dt)[0]

    def step(
        self,
        position: Position,
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> Position:
        target = self._points[self._index].tolist()
        new, reached = _toward(position, target, self.spec.max_speed * dt)
        if reached:
            self._index = (self._index + 1) % len(self._points)
        return new


@register_motion
class Waypoints(BackAndForth):
    """Loops through ``points`` in order, starting with ``points[0]``."""

    name = "waypoints"
    first_target = 0


@register_motion
class RandomWaypoints(Motion):
    """Straight to a target drawn uniformly inside ``area`` (the disc inside), then the next;
    a target is drawn at reset and at the step that reaches the previous one."""

    name = "random_waypoints"
    fields = ("area",)

    @classmethod
    def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
        start, area = _start_in_area(t, radius)
        return {"start": start, "area": area}

    def _draw(self, rng: np.random.Generator) -> Position:
        x0, y0, x1, y1 = np.asarray(self.spec.area, dtype=np.float64)
        r = self.spec.radius
        return float(rng.uniform(x0 + r, x1 - r)), float(rng.uniform(y0 + r, y1 - r))

    def reset(self, rng: np.random.Generator) -> None:
        self._target = self._draw(rng)

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        return _toward(position, self._target, self.spec.max_speed * dt)[0]

    def step(
        self,
        position: Position,
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> Position:
        new, reached = _toward(position, self._target, self.spec.max_speed * dt)
        if reached:
            self._target = self._draw(rng)
        return new


@register_motion
class Pursue(Motion):
    """Heads for the nearest robot's true position (stands still without robots)."""

    name = "pursue"

    def next_position(
        self, position: Position, dt: float, robot_positions: NDArray[np.float64]
    ) -> Position:
        if len(robot_positions) == 0:
            return position
        d = robot_positions - np.asarray(position, dtype=np.float64)
        nearest = robot_positions[int(np.argmin((d * d).sum(axis=1)))].tolist()
        return _toward(position, nearest, self.spec.max_speed * dt)[0]
