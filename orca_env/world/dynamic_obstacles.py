"""Non-cooperative dynamic obstacles: discs on scripted motions that do not run ORCA.

They ignore the robots (except ``pursue``, which heads for the nearest robot's true position)
and may be faster than the robots. Each obstacle's motion is an instance of its class in
:data:`orca_env.scenes.motions.MOTIONS`; this module keeps the arrays and steps the motions in
obstacle order (so random draws come in the same order every run).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orca_env.scenes.motions import Position, motion_for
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
        self.motions = [motion_for(s) for s in self.specs]
        m = len(self.specs)
        self.radii = np.array([s.radius for s in self.specs], dtype=np.float64).reshape(m)
        self.max_speeds = np.array([s.max_speed for s in self.specs], dtype=np.float64).reshape(m)
        self.positions = np.zeros((m, 2))
        self.velocities = np.zeros((m, 2))

    def __len__(self) -> int:
        return len(self.specs)

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the start positions; random targets are drawn from ``rng``."""
        for k, (spec, motion) in enumerate(zip(self.specs, self.motions, strict=True)):
            self.positions[k] = spec.start
            self.velocities[k] = 0.0
            motion.reset(rng)

    def step(
        self, dt: float, robot_positions: NDArray[np.float64], rng: np.random.Generator
    ) -> None:
        """Advance every obstacle by ``dt`` seconds (robot positions are the true ones).

        The motions of :meth:`advance`, each obstacle's row written in turn (at a few obstacles
        this beats building the arrays, measured)."""
        for k, motion in enumerate(self.motions):
            px, py = self.positions[k].tolist()
            nx, ny = motion.step((px, py), dt, robot_positions, rng)
            self.velocities[k] = ((nx - px) / dt, (ny - py) / dt)
            self.positions[k] = (nx, ny)

    def advance(
        self,
        positions: list[list[float]],
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> list[Position]:
        """Each obstacle's position after ``dt`` seconds from ``positions`` (M lists [x, y], m),
        in obstacle order; only the motions' own state changes (the batched world writes the
        positions of every copy at once)."""
        return [
            motion.step((px, py), dt, robot_positions, rng)
            for motion, (px, py) in zip(self.motions, positions, strict=True)
        ]

    def next_velocities(
        self,
        dt: float,
        robot_positions: NDArray[np.float64],
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.float64]:
        """(M, 2) m/s: the velocities the next :meth:`step` will give, without taking it.

        Each motion's :meth:`~orca_env.scenes.motions.Motion.next_velocity`: the scripted
        motions are known to whoever reads the true state (the oracle). No random number is
        drawn (``rng`` is not needed; it is accepted for the callers of the earlier signature):
        a random target is drawn at the step that reaches the previous one.
        """
        out = np.zeros((len(self.motions), 2))
        for k, motion in enumerate(self.motions):
            px, py = self.positions[k].tolist()
            out[k] = motion.next_velocity((px, py), dt, robot_positions)
        return out
