"""Non-cooperative dynamic obstacles: discs on scripted motions that do not run ORCA.

They ignore the robots (except ``pursue``, which heads for the nearest robot's true position)
and may be faster than the robots. Every motion moves at most ``max_speed * dt`` per step and
never overshoots a target point.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orca_env.scenes.spec import DynamicObstacleSpec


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
            p = self.positions[k]
            if spec.motion == "bounce":
                new = p + self._bounce[k] * dt
                x0, y0, x1, y1 = np.asarray(spec.area, dtype=np.float64)
                r = spec.radius
                for axis, lo, hi in ((0, x0 + r, x1 - r), (1, y0 + r, y1 - r)):
                    if new[axis] < lo:
                        new[axis] = 2 * lo - new[axis]
                        self._bounce[k, axis] = abs(self._bounce[k, axis])
                    elif new[axis] > hi:
                        new[axis] = 2 * hi - new[axis]
                        self._bounce[k, axis] = -abs(self._bounce[k, axis])
                self.velocities[k] = (new - p) / dt
                self.positions[k] = new
                continue
            if spec.motion == "pursue":
                if len(robot_positions) == 0:
                    self.velocities[k] = 0.0
                    continue
                d = robot_positions - p
                target = robot_positions[int(np.argmin(np.einsum("ij,ij->i", d, d)))]
            else:
                target = self._targets[k]
            offset = target - p
            dist = float(np.hypot(*offset))
            reach = spec.max_speed * dt
            if dist <= reach:
                new = target.copy()
                if spec.motion != "pursue":
                    self._advance_target(k, spec, rng)
            else:
                new = p + offset * (reach / dist)
            self.velocities[k] = (new - p) / dt
            self.positions[k] = new

    def _advance_target(self, k: int, spec: DynamicObstacleSpec, rng: np.random.Generator) -> None:
        if spec.motion == "random_waypoints":
            self._targets[k] = self._random_point(spec, rng)
            return
        points = np.asarray(spec.points, dtype=np.float64)
        self._target_index[k] = (self._target_index[k] + 1) % len(points)
        self._targets[k] = points[self._target_index[k]]
