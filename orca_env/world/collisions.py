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

    def closest_points(self, points: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """((N, E) distances, (N, E, 2) closest points) from every point to every edge."""
        p = points[:, None, :]
        ab = self.ends - self.starts
        t = np.einsum("nei,ei->ne", p - self.starts, ab) / np.einsum("ei,ei->e", ab, ab)
        t = np.clip(t, 0.0, 1.0)
        closest = self.starts + t[..., None] * ab
        diff = p - closest
        return np.sqrt(np.einsum("nei,nei->ne", diff, diff)), closest

    def signed_distances(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, K) signed distance from each point to each polygon, negative inside."""
        n = points.shape[0]
        if self.num_polygons == 0:
            return np.zeros((n, 0))
        dist, _ = self.closest_points(points)
        per_polygon = np.minimum.reduceat(dist, self._first_edge, axis=1)
        # Even-odd crossing test over all edges at once.
        x, y = points[:, 0:1], points[:, 1:2]
        y1, y2 = self.starts[:, 1], self.ends[:, 1]
        x1, x2 = self.starts[:, 0], self.ends[:, 0]
        straddles = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        crossings = (straddles & (x < x_cross)).astype(np.int64)
        inside = (np.add.reduceat(crossings, self._first_edge, axis=1) % 2 == 1) & self.solid
        return np.where(inside, -per_polygon, per_polygon)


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
        n = robot_pos.shape[0]
        diff = robot_pos[:, None, :] - robot_pos[None, :, :]
        gap_rr = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) - (
            robot_radius[:, None] + robot_radius[None, :]
        )
        np.fill_diagonal(gap_rr, np.inf)
        gap_rs = static_map.signed_distances(robot_pos) - robot_radius[:, None]
        d = robot_pos[:, None, :] - dyn_pos[None, :, :]
        gap_rd = np.sqrt(np.einsum("ijk,ijk->ij", d, d)) - (robot_radius[:, None] + dyn_radius)
        counts = []
        for gap, previous in (
            (gap_rr, self._robot),
            (gap_rs, self._static),
            (gap_rd, self._dynamic),
        ):
            now = (gap < -CONTACT_TOLERANCE) | (previous & (gap <= 0.0))
            counts.append((now & ~previous).sum(axis=1).astype(np.int64))
            previous[...] = now
        clearance = np.full(n, np.inf)
        for gap in (gap_rr, gap_rs, gap_rd):
            if gap.shape[1]:
                clearance = np.minimum(clearance, gap.min(axis=1))
        return ContactCounts(*counts), clearance
