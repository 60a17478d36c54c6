"""Contacts on the true state, counted as events (the start of a contact), and their depth.

Robots are discs; two discs are in contact when they overlap by more than
``CONTACT_TOLERANCE`` (centre distance below the sum of the radii minus 1 um), a disc and a
polygon when the disc's signed distance to it is below its radius minus that tolerance: ORCA
puts neighbours exactly at touching distance, and rounding must not count as collisions.
Nothing happens physically on contact: the simulation is kinematic, discs may overlap, and
ORCA's own "already colliding" branch (separate within one step) is what pushes robots apart.
A contact that lasts several steps is one event; it ends, and can count again, only once the
two have separated (gap > 0), so touching-distance jitter does not produce new events.

Depth, not only counts: deep contacts (overlap deeper than ``DEEP_CONTACT_DEPTH``, 1 mm) are
counted the same way with their own flags (one event from the moment the overlap exceeds
1 mm until the pair separates), and every step reports each robot's smallest gap per kind
(robot, static, dynamic), from which the deepest overlap, max(0, -gap), follows.

Two trackers give the same counts, gaps and clearances bit for bit: :class:`CollisionTracker`
keeps (N, N) robot-pair flags and looks at every pair; :class:`SparseCollisionTracker` keeps
the robot pairs in contact as a sorted list and finds the pairs near enough to touch, and each
robot's nearest robot, on a uniform grid (about linear in N). The world uses the sparse one
from ``SPARSE_CONTACTS_FROM`` robots on, where the pair loop starts to cost.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orca_env.core.proximity import (
    flat_edges,
    polygon_signed_distances,
    update_contacts,
    update_contacts_sparse,
)

CONTACT_TOLERANCE = 1e-6
"""m: overlap depth below which touching discs are not in contact."""
DEEP_CONTACT_DEPTH = 1e-3
"""m: overlap depth beyond which a contact also counts as a deep (> 1 mm) contact event."""
SPARSE_CONTACTS_FROM = 64
"""Robots from which the world tracks robot-robot contacts with :class:`SparseCollisionTracker`
(below it the (N, N) pair loop is cheaper than the grid; both give the same results)."""
CONTACT_KINDS: tuple[str, ...] = ("robot", "static", "dynamic")
"""The kinds of contact, in the column order of :attr:`ContactCounts.gaps`: the one list of
them (rewards, episode metrics and bench rows take theirs from here)."""


class StaticMap:
    """All static polygons' edges in flat arrays, for distances from many points at once."""

    def __init__(self, polygons: Sequence[NDArray[np.float64]]) -> None:
        self.polygons = tuple(np.asarray(p, dtype=np.float64) for p in polygons)
        self.num_polygons = len(self.polygons)
        self.starts, self.ends, self.owner, self.solid = flat_edges(self.polygons)

    def signed_distances(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, K) signed distance from each point to each polygon, negative inside."""
        return polygon_signed_distances(points, self.starts, self.ends, self.owner, self.solid)


@dataclass
class ContactCounts:
    """Contact events of one step per robot, by kind, and the gaps after the step.

    Attributes:
        robot, static, dynamic: (N,) int, contacts started (overlap > ``CONTACT_TOLERANCE``).
        robot_1mm, static_1mm, dynamic_1mm: (N,) int, deep contacts started (overlap >
            ``DEEP_CONTACT_DEPTH``).
        gaps: (N, 3) m, each robot's smallest gap to a robot, a static polygon, a dynamic
            obstacle (columns in ``CONTACT_KINDS`` order; negative when overlapping, inf when
            there is none of that kind).
        events_by_kind, deep_events_by_kind: (N, 3) int, the event columns side by side (in
            ``CONTACT_KINDS`` order; the per-kind fields are views of them), or None when the
            counts were built from the per-kind fields alone (see :meth:`event_table`).
    """

    robot: NDArray[np.int64]
    static: NDArray[np.int64]
    dynamic: NDArray[np.int64]
    robot_1mm: NDArray[np.int64]
    static_1mm: NDArray[np.int64]
    dynamic_1mm: NDArray[np.int64]
    gaps: NDArray[np.float64]
    events_by_kind: NDArray[np.int64] | None = field(default=None, repr=False, compare=False)
    deep_events_by_kind: NDArray[np.int64] | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_tables(
        cls, events: NDArray[np.int64], deep: NDArray[np.int64], gaps: NDArray[np.float64]
    ) -> ContactCounts:
        """The counts of (N, 3) event and deep-event tables and (N, 3) gaps (columns in
        ``CONTACT_KINDS`` order); the per-kind fields are column views."""
        return cls(  # columns in CONTACT_KINDS order: robot, static, dynamic
            events[:, 0],
            events[:, 1],
            events[:, 2],
            deep[:, 0],
            deep[:, 1],
            deep[:, 2],
            gaps,
            events,
            deep,
        )

    def event_table(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(N, 3) contact events and (N, 3) deep contact events, columns in ``CONTACT_KINDS``
        order."""
        events, deep = self.events_by_kind, self.deep_events_by_kind
        if events is None:
            events = np.column_stack([self.events(k) for k in CONTACT_KINDS])
        if deep is None:
            deep = np.column_stack([self.deep_events(k) for k in CONTACT_KINDS])
        return events, deep

    def events(self, kind: str) -> NDArray[np.int64]:
        """(N,) contacts with ``kind`` (one of ``CONTACT_KINDS``) started in the step."""
        events: NDArray[np.int64] = getattr(self, kind)
        return events

    def deep_events(self, kind: str) -> NDArray[np.int64]:
        """(N,) deep contacts (overlap > ``DEEP_CONTACT_DEPTH``) with ``kind`` started."""
        events: NDArray[np.int64] = getattr(self, f"{kind}_1mm")
        return events

    def penetration(self, kind: str) -> NDArray[np.float64]:
        """(N,) m, each robot's deepest overlap with ``kind`` after the step (0.0 when none;
        + 0.0 turns the -0.0 numpy's maximum gives for a gap of exactly 0.0 into 0.0)."""
        return np.maximum(0.0, -self.gaps[:, CONTACT_KINDS.index(kind)]) + 0.0


class CollisionTracker:
    """Remembers which pairs are in (deep) contact, to count only the starts of contacts."""

    def __init__(
        self,
        num_robots: int,
        num_static: int,
        num_dynamic: int,
        flags: tuple[NDArray[np.bool_], ...] | None = None,
    ) -> None:
        """``flags``: the six arrays to keep the contact flags in (:attr:`flags` order), e.g.
        views of a batch's stacked arrays; new zeros when None."""
        if flags is None:
            shapes = [(num_robots, c) for c in (num_robots, num_static, num_dynamic)] * 2
            flags = tuple(np.zeros(shape, dtype=bool) for shape in shapes)
        (
            self._robot,
            self._static,
            self._dynamic,
            self._deep_robot,
            self._deep_static,
            self._deep_dynamic,
        ) = flags

    @property
    def flags(self) -> tuple[NDArray[np.bool_], ...]:
        """The contact flags: (N, N) robot, (N, K) static, (N, M) dynamic pairs in contact,
        then the same three for deep contacts (updated in place)."""
        return (
            self._robot,
            self._static,
            self._dynamic,
            self._deep_robot,
            self._deep_static,
            self._deep_dynamic,
        )

    def reset(self) -> None:
        for contact in self.flags:
            contact[...] = False

    def update(
        self,
        robot_pos: NDArray[np.float64],
        robot_radius: NDArray[np.float64],
        static_map: StaticMap,
        dyn_pos: NDArray[np.float64],
        dyn_radius: NDArray[np.float64],
    ) -> tuple[ContactCounts, NDArray[np.float64]]:
        """Contact events and gaps of this step, and each robot's clearance (m) to anything (N,).

        Clearance is the smallest gap between the robot's disc and another robot's disc, a
        static polygon or a dynamic obstacle's disc; negative when overlapping, inf when alone
        (the row minimum of the counts' ``gaps``).
        """
        events, deep, gaps, clearance = update_contacts(
            robot_pos,
            robot_radius,
            dyn_pos,
            dyn_radius,
            static_map.signed_distances(robot_pos),
            self._robot,
            self._static,
            self._dynamic,
            CONTACT_TOLERANCE,
            self._deep_robot,
            self._deep_static,
            self._deep_dynamic,
            DEEP_CONTACT_DEPTH,
        )
        return ContactCounts.from_tables(events, deep, gaps), clearance


class SparseCollisionTracker:
    """:class:`CollisionTracker` without (N, N) arrays: the same :meth:`update` results, with
    robot pairs in (deep) contact kept as sorted keys ``i * N + j`` (both orders of a pair) and
    found on a uniform grid (:func:`~orca_env.core.proximity.update_contacts_sparse`). Static
    and dynamic contacts keep their (N, K) and (N, M) flags."""

    def __init__(self, num_robots: int, num_static: int, num_dynamic: int) -> None:
        self._num_robots = int(num_robots)
        self._static = np.zeros((num_robots, num_static), dtype=bool)
        self._dynamic = np.zeros((num_robots, num_dynamic), dtype=bool)
        self._deep_static = np.zeros_like(self._static)
        self._deep_dynamic = np.zeros_like(self._dynamic)
        self.reset()

    @property
    def robot_pairs(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(P,) and (Q,) sorted int64 keys ``i * N + j`` of the robot pairs in contact and in
        deep contact after the last update."""
        return self._pairs, self._deep_pairs

    def reset(self) -> None:
        self._pairs = np.zeros(0, dtype=np.int64)
        self._deep_pairs = np.zeros(0, dtype=np.int64)
        for contact in (self._static, self._dynamic, self._deep_static, self._deep_dynamic):
            contact[...] = False

    def update(
        self,
        robot_pos: NDArray[np.float64],
        robot_radius: NDArray[np.float64],
        static_map: StaticMap,
        dyn_pos: NDArray[np.float64],
        dyn_radius: NDArray[np.float64],
    ) -> tuple[ContactCounts, NDArray[np.float64]]:
        """As :meth:`CollisionTracker.update`."""
        events, deep, gaps, clearance, self._pairs, self._deep_pairs = update_contacts_sparse(
            robot_pos,
            robot_radius,
            dyn_pos,
            dyn_radius,
            static_map.signed_distances(robot_pos),
            self._pairs,
            self._static,
            self._dynamic,
            CONTACT_TOLERANCE,
            self._deep_pairs,
            self._deep_static,
            self._deep_dynamic,
            DEEP_CONTACT_DEPTH,
        )
        return ContactCounts.from_tables(events, deep, gaps), clearance
