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
from baselines.helpers import clip_speeds, measurements_of, refuse_bounded_measurements
from orca_env.world.collisions import StaticMap

ATTRACTION_GAIN = 1.0
"""Dimensionless: weight of the task's preferred velocity."""
INFLUENCE_DISTANCE = 0.5
"""m: clearance beyond which entities and edges do not repel."""
REPULSION_GAIN = 0.05
"""m²/s: repulsion speed per unit of (1/rho - 1/INFLUENCE_DISTANCE)."""
MIN_CLEARANCE = 0.01
"""m: clearance floor in the repulsion."""


def repulsion(
    away: NDArray[np.float64], clearance: NDArray[np.float64], active: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """(A, 2) m/s: per robot, the sum of pushes along (A, K, 2) ``away`` vectors.

    ``clearance`` (A, K) m; only ``active`` (A, K) pairs closer than ``INFLUENCE_DISTANCE``
    push. A zero ``away`` vector (exactly on top) pushes along +x (documented, arbitrary).
    """
    near = active & (clearance < INFLUENCE_DISTANCE)
    norm = np.hypot(away[..., 0], away[..., 1])
    unit = away / np.where(norm > 0.0, norm, 1.0)[..., None]
    unit[norm == 0.0] = (1.0, 0.0)
    rho = np.maximum(clearance, MIN_CLEARANCE)
    magnitude = np.where(near, REPULSION_GAIN * (1.0 / rho - 1.0 / INFLUENCE_DISTANCE), 0.0)
    return (magnitude[..., None] * unit).sum(axis=-2)


def closest_points(
    points: NDArray[np.float64], starts: NDArray[np.float64], ends: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(A, M, 2) nearest point of each segment ``starts[m] -> ends[m]`` (m) to each (A, 2) point."""
    d = ends - starts
    length_sq = np.einsum("ij,ij->i", d, d)
    rel = points[:, None, :] - starts[None]
    t = np.einsum("amj,mj->am", rel, d) / np.where(length_sq > 0, length_sq, 1.0)
    return starts[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]


class PotentialFieldPolicy:
    """Attraction to the preferred velocity, repulsion from near things; see the module doc."""

    name: ClassVar[str] = "apf"
    needs_true_state: ClassVar[bool] = False

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Build the static edges once; ``seed`` is unused (the policy is deterministic).
        ValueError on bounded measurements (``sensing_neighbors``)."""
        refuse_bounded_measurements(self.name, context.scene)
        self.context = context
        static = StaticMap(context.scene.obstacles)
        self.edge_starts, self.edge_ends = static.starts, static.ends

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """One (2,) command (m/s) per agent in ``observations``, all robots at once."""
        pairs = measurements_of(observations, infos)
        if not pairs:
            return {}
        commands = self.commands(
            np.array([m.robot for _, m in pairs]),
            np.array([m.positions for _, m in pairs], dtype=np.float64),
            np.array([m.visible for _, m in pairs], dtype=bool),
            np.array([m.radii for _, m in pairs], dtype=np.float64),
            np.array([m.radius for _, m in pairs], dtype=np.float64),
            np.array([m.pref_velocity for _, m in pairs], dtype=np.float64),
            np.array([m.max_speed for _, m in pairs], dtype=np.float64),
        )
        return {agent: commands[k] for k, (agent, _) in enumerate(pairs)}

    def commands(
        self,
        robots: NDArray[np.int64],
        positions: NDArray[np.float64],
        visible: NDArray[np.bool_],
        radii: NDArray[np.float64],
        radius: NDArray[np.float64],
        pref: NDArray[np.float64],
        max_speed: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """(A, 2) m/s, the commands of A robots from their rows: entity indices (A,), measured
        positions (A, E, 2), visibility (A, E), entity radii (A, E) m, own radii (A,) m,
        preferred velocities (A, 2) m/s, max speeds (A,) m/s (the module docstring's field)."""
        rows = np.arange(robots.size)
        active = np.array(visible, dtype=bool)
        active[rows, robots] = False
        own = positions[rows, robots]  # (A, 2)
        away = own[:, None, :] - positions
        clearance = np.hypot(away[..., 0], away[..., 1]) - radii - radius[:, None]
        push = repulsion(away, clearance, active)
        if self.edge_starts.shape[0]:
            away = own[:, None, :] - closest_points(own, self.edge_starts, self.edge_ends)
            clearance = np.hypot(away[..., 0], away[..., 1]) - radius[:, None]
            push += repulsion(away, clearance, np.ones(clearance.shape, dtype=bool))
        return clip_speeds(ATTRACTION_GAIN * pref + push, max_speed)
