"""``apf``: an artificial potential field, the passive classic (no velocities, no prediction).

Command of robot i (m/s): ``ATTRACTION_GAIN * pref_velocity`` (the task's velocity toward its
target) plus, for every measured entity j and every static edge whose clearance rho (m: centre
distance minus both radii for an entity; distance to the edge's nearest point minus the own
radius for an edge) is below ``INFLUENCE_DISTANCE``, a push straight away from it of

    ``REPULSION_GAIN * (1 / max(rho, MIN_CLEARANCE) - 1 / INFLUENCE_DISTANCE)``  (m/s),

then scaled onto the max-speed disc. This is the gradient magnitude of Khatib's potential
without its 1 / rho² factor, which would react only a few centimetres before contact at these
speeds. Constants, with units:

* ``ATTRACTION_GAIN`` = 1 (dimensionless): the task's preferred velocity as is.
* ``INFLUENCE_DISTANCE`` = 0.5 m: about a quarter second of closing at twice the max speed,
  plus margin; farther things do not repel.
* ``REPULSION_GAIN`` = 0.05 m²/s: 0.1 m/s of push at 0.25 m clearance, 0.4 m/s at 0.1 m,
  0.9 m/s (about the max speed) at 0.05 m.
* ``MIN_CLEARANCE`` = 0.01 m: the clearance floor (overlapping counts as 1 cm).

Measured positions are used raw (no filter). It ignores that others move, so it is expected to
collide with fast dynamic obstacles and to stop in local minima (between two repellers, or
head-on with a symmetric neighbour); it does nothing about symmetric deadlocks.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from baselines.greedy import clip_speed
from baselines.orca_common import measurements_of
from orca_env.world.collisions import StaticMap

ATTRACTION_GAIN = 1.0
"""Dimensionless: weight of the task's preferred velocity."""
INFLUENCE_DISTANCE = 0.5
"""m: clearance beyond which entities and edges do not repel."""
REPULSION_GAIN = 0.05
"""m²/s: repulsion speed per unit of (1/rho - 1/INFLUENCE_DISTANCE)."""
MIN_CLEARANCE = 0.01
"""m: clearance floor in the repulsion."""


def _repulsion(away: NDArray[np.float64], clearance: NDArray[np.float64]) -> NDArray[np.float64]:
    """(2,) sum of the pushes along the (K, 2) vectors ``away`` at (K,) clearances (m)."""
    near = clearance < INFLUENCE_DISTANCE
    if not near.any():
        return np.zeros(2)
    away, clearance = away[near], clearance[near]
    norm = np.hypot(away[:, 0], away[:, 1])
    # Exactly on top of each other: push along +x (a documented, arbitrary direction).
    unit = np.where(norm[:, None] > 0.0, away / np.where(norm > 0.0, norm, 1.0)[:, None], 0.0)
    unit[norm == 0.0] = (1.0, 0.0)
    rho = np.maximum(clearance, MIN_CLEARANCE)
    magnitude = REPULSION_GAIN * (1.0 / rho - 1.0 / INFLUENCE_DISTANCE)
    return (magnitude[:, None] * unit).sum(axis=0)


def closest_points(
    point: NDArray[np.float64], starts: NDArray[np.float64], ends: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(M, 2) nearest point of each segment ``starts[m] -> ends[m]`` (m) to ``point`` (2,)."""
    d = ends - starts
    length_sq = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", point - starts, d) / np.where(length_sq > 0, length_sq, 1.0)
    return starts + np.clip(t, 0.0, 1.0)[:, None] * d


class PotentialFieldPolicy:
    """Attraction to the preferred velocity, repulsion from near things; see the module doc."""

    name: ClassVar[str] = "apf"
    needs_true_state: ClassVar[bool] = False

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Build the static edges once; ``seed`` is unused (the policy is deterministic)."""
        self.context = context
        static = StaticMap(context.scene.obstacles)
        self.edge_starts, self.edge_ends = static.starts, static.ends

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """One (2,) command (m/s) per agent in ``observations``."""
        commands = {}
        for agent, m in measurements_of(observations, infos):
            own = np.asarray(m.positions[m.robot], dtype=np.float64)
            others = np.asarray(m.visible, dtype=bool).copy()
            others[m.robot] = False
            pos = np.asarray(m.positions, dtype=np.float64)[others]
            clearance = np.hypot(*(pos - own).T) - np.asarray(m.radii)[others] - m.radius
            push = _repulsion(own - pos, clearance)
            if self.edge_starts.shape[0]:
                nearest = closest_points(own, self.edge_starts, self.edge_ends)
                edge_clearance = np.hypot(*(own - nearest).T) - m.radius
                push = push + _repulsion(own - nearest, edge_clearance)
            command = ATTRACTION_GAIN * np.asarray(m.pref_velocity, dtype=np.float64) + push
            commands[agent] = clip_speed(command, float(m.max_speed))
        return commands
