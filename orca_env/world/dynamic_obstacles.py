"""Non-cooperative dynamic obstacles: discs on scripted motions that do not run ORCA.

They ignore the robots (except ``pursue``, which heads for the nearest robot's true position)
and may be faster than the robots. Every motion moves at most ``max_speed * dt`` per step and
never overshoots a target point.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orca_env.scenes.spec import DynamicObstacleSpec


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


class DynamicObstacles:
    """State of every dynamic obstacle of a scene; :meth:`step` advances them by one step.

    Attributes:
        positions: (M, 2) m.
        velocities: (M, 2) m/s, the velocity of the last step.
        radii: (M,) m.
        max_speeds: (M,) m/s.
    """

    def __init__(self, specs: Sequence[DynamicObstacleSpec]) -> None:
        self.specs = tuple(specs)
        m = len(self.specs)
        self.radii = np.array([s.radius for s in self.specs], dtype=np.float64).reshape(m)
        self.max_speeds = np.array([s.max_speed for s in self.specs], dtype=np.float64).reshape(m)
        self.positions = np.zeros((m, 2))
        self.velocities = np.zeros((m, 2))
        self._targets = np.zeros((m, 2))
        self._target_index = np.zeros(m, dtype=np.int64)
        self._bounce = np.zeros((m, 2))

    def __len__(self) -> int:
        return len(self.specs)

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the start positions; random targets are drawn from ``rng``."""
        for k, spec in enumerate(self.specs):
            self.positions[k] = spec.start
            self.velocities[k] = 0.0
            self._target_index[k] = 0
            if spec.motion == "bounce":
                v = np.asarray(spec.velocity, dtype=np.float64)
                speed = float(np.hypot(*v))
                self._bounce[k] = v * (min(speed, spec.max_speed) / speed if speed > 0 else 0.0)
            elif spec.motion in ("back_and_forth", "waypoints"):
                self._target_index[k] = 1 if spec.motion == "back_and_forth" else 0
                self._targets[k] = np.asarray(spec.points)[self._target_index[k]]
            elif spec.motion == "random_waypoints":
                self._targets[k] = self._random_point(spec, rng)

    @staticmethod
    def _random_point(spec: DynamicObstacleSpec, rng: np.random.Generator) -> NDArray:
        x0, y0, x1, y1 = np.asarray(spec.area, dtype=np.float64)
        r = spec.radius
        return np.array([rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)])

    def step(
        self, dt: float, robot_positions: NDArray[np.float64], rng: np.random.Generator
    ) -> None:
        """Advance every obstacle by ``dt`` seconds (robot positions are the true ones)."""
        for k, spec in enumerate(self.specs):
            px, py = self.positions[k].tolist()
            if spec.motion == "bounce":
                vx, vy = self._bounce[k].tolist()
                nx, ny = px + vx * dt, py + vy * dt
                x0, y0, x1, y1 = np.asarray(spec.area, dtype=np.float64).tolist()
                r = spec.radius
                nx, vx = _reflect(nx, vx, x0 + r, x1 - r)
                ny, vy = _reflect(ny, vy, y0 + r, y1 - r)
                self._bounce[k] = (vx, vy)
            else:
                if spec.motion == "pursue":
                    if len(robot_positions) == 0:
                        self.velocities[k] = 0.0
                        continue
                    d = robot_positions - self.positions[k]
                    tx, ty = robot_positions[int(np.argmin((d * d).sum(axis=1)))].tolist()
                else:
                    tx, ty = self._targets[k].tolist()
                ox, oy = tx - px, ty - py
                dist = math.hypot(ox, oy)
                reach = spec.max_speed * dt
                if dist <= reach:
                    nx, ny = tx, ty
                    if spec.motion != "pursue":
                        self._advance_target(k, spec, rng)
                else:
                    nx, ny = px + ox * (reach / dist), py + oy * (reach / dist)
            self.velocities[k] = ((nx - px) / dt, (ny - py) / dt)
            self.positions[k] = (nx, ny)

    def next_velocities(
        self, dt: float, robot_positions: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """(M, 2) m/s: the velocities the next :meth:`step` will give, without taking it.

        Steps a copy (with a copy of ``rng``, so random targets are the ones the real step will
        draw): the scripted motions are known to whoever reads the true state (the oracle).
        """
        preview = copy.deepcopy(self)
        preview.step(dt, robot_positions, copy.deepcopy(rng))
        return preview.velocities

    def _advance_target(self, k: int, spec: DynamicObstacleSpec, rng: np.random.Generator) -> None:
        if spec.motion == "random_waypoints":
            self._targets[k] = self._random_point(spec, rng)
            return
        points = np.asarray(spec.points, dtype=np.float64)
        self._target_index[k] = (self._target_index[k] + 1) % len(points)
        self._targets[k] = points[self._target_index[k]]
