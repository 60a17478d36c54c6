"""Contacts on the true state, counted as events (the start of a contact).

Robots are discs; two discs are in contact when they overlap by more than
``CONTACT_TOLERANCE`` (centre distance below the sum of the radii minus 1 um), a disc and a
polygon when the disc's signed distance to it is below its radius minus that tolerance: ORCA
puts neighbours exactly at touching distance, and rounding must not count as collisions.
Nothing happens physically on contact: the simulation is kinematic, discs may overlap, and
ORCA's own "already colliding" branch (separate within one step) is what pushes robots apart.
A contact that lasts several steps is one event; it ends, and can count again, only once the
two have separated (gap > 0), so touching-distance jitter does not produce new events.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orca_env.core.proximity import polygon_signed_distances, update_contacts

CONTACT_TOLERANCE = 1e-6
"""m: overlap depth below which touching discs are not in contact."""


class StaticMap:
    """All static polygons' edges in flat arrays, for distances from many points at once."""

    def __init__(self, polygons: Sequence[NDArray[np.float64]]) -> None:
        self.polygons = tuple(np.asarray(p, dtype=np.float64) for p in polygons)
        starts, ends, owner, solid = [], [], [], []
        for k, poly in enumerate(self.polygons):
            if len(poly) == 2:
                starts.append(poly[:1])
                ends.append(poly[1:])
                owner.append([k])
            else:
                starts.append(poly)
                ends.append(np.roll(poly, -1, axis=0))
                owner.append([k] * len(poly))
            solid.append(len(poly) > 2)
        self.num_polygons = len(self.polygons)
        self.starts = np.concatenate(starts) if starts else np.zeros((0, 2))
        self.ends = np.concatenate(ends) if ends else np.zeros((0, 2))
        self.owner = np.concatenate(owner).astype(np.int64) if owner else np.zeros(0, np.int64)
        self.solid = np.array(solid, dtype=bool)
        self._first_edge = np.searchsorted(self.owner, np.arange(self.num_polygons))

    def signed_distances(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, K) signed distance from each point to each polygon, negative inside."""
        return polygon_signed_distances(points, self.starts, self.ends, self.owner, self.solid)


@dataclass
class ContactCounts:
    """Contact events of one step per robot, by kind: (N,) int arrays."""

    robot: NDArray[np.int64]
    static: NDArray[np.int64]
    dynamic: NDArray[np.int64]


class CollisionTracker:
    """Remembers which pairs are in contact, to count only the starts of contacts."""

    def __init__(self, num_robots: int, num_static: int, num_dynamic: int) -> None:
        self._robot = np.zeros((num_robots, num_robots), dtype=bool)
        self._static = np.zeros((num_robots, num_static), dtype=bool)
        self._dynamic = np.zeros((num_robots, num_dynamic), dtype=bool)

    def reset(self) -> None:
        for contact in (self._robot, self._static, self._dynamic):
            contact[...] = False

    def update(
        self,
        robot_pos: NDArray[np.float64],
        robot_radius: NDArray[np.float64],
        static_map: StaticMap,
        dyn_pos: NDArray[np.float64],
        dyn_radius: NDArray[np.float64],
    ) -> tuple[ContactCounts, NDArray[np.float64]]:
        """Contact events of this step, and each robot's clearance (m) to anything (N,).

        Clearance is the smallest gap between the robot's disc and another robot's disc, a
        static polygon or a dynamic obstacle's disc; negative when overlapping, inf when alone.
        """
        events, clearance = update_contacts(
            robot_pos,
            robot_radius,
            dyn_pos,
            dyn_radius,
            static_map.signed_distances(robot_pos),
            self._robot,
            self._static,
            self._dynamic,
            CONTACT_TOLERANCE,
        )
        counts = (events[:, 0], events[:, 1], events[:, 2])
        return ContactCounts(*counts), clearance
