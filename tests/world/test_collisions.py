"""Contact events and their depth on hand-made discs (``orca_env.world.collisions``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.typing import NDArray

from orca_env.core.proximity import update_contacts
from orca_env.world.collisions import (
    CONTACT_KINDS,
    CONTACT_TOLERANCE,
    DEEP_CONTACT_DEPTH,
    CollisionTracker,
    ContactCounts,
    StaticMap,
)

RADIUS = 0.125
"""m, both discs."""
NO_DYNAMIC = (np.zeros((0, 2)), np.zeros(0))


def two_discs(overlap: float) -> NDArray[np.float64]:
    """Centres of two discs of ``RADIUS`` overlapping by ``overlap`` m (negative: a gap)."""
    return np.array([[0.0, 0.0], [2 * RADIUS - overlap, 0.0]])


class TwoDiscs:
    """A tracker for two robots and nothing else; ``at(overlap)`` runs one step."""

    def __init__(self) -> None:
        self.tracker = CollisionTracker(2, 0, 0)
        self.radius = np.full(2, RADIUS)
        self.static = StaticMap([])

    def at(self, overlap: float) -> tuple[ContactCounts, NDArray[np.float64]]:
        return self.tracker.update(two_discs(overlap), self.radius, self.static, *NO_DYNAMIC)


def events(counts: ContactCounts) -> tuple[list[int], list[int]]:
    """Robot-robot events (per robot) over 1 um and over 1 mm."""
    return counts.robot.tolist(), counts.robot_1mm.tolist()


def test_thresholds() -> None:
    assert CONTACT_TOLERANCE == 1e-6 and DEEP_CONTACT_DEPTH == 1e-3
    assert CONTACT_KINDS == ("robot", "static", "dynamic")


def test_counts_have_one_field_per_contact_kind() -> None:
    """ContactCounts follows CONTACT_KINDS: events, deep events, the gaps, then the (N, 3)
    tables whose columns the per-kind fields are."""
    names = [f.name for f in dataclasses.fields(ContactCounts)]
    assert names == [
        *CONTACT_KINDS,
        *(f"{k}_1mm" for k in CONTACT_KINDS),
        "gaps",
        "events_by_kind",
        "deep_events_by_kind",
    ]
    counts, _ = TwoDiscs().at(0.002)
    events, deep = counts.event_table()
    for c, kind in enumerate(CONTACT_KINDS):
        assert counts.events(kind) is getattr(counts, kind)
        assert counts.deep_events(kind) is getattr(counts, f"{kind}_1mm")
        assert np.shares_memory(events[:, c], counts.events(kind))
        assert events[:, c].tolist() == counts.events(kind).tolist()
        assert deep[:, c].tolist() == counts.deep_events(kind).tolist()
    by_fields = ContactCounts(*(getattr(counts, n) for n in names[:7]))
    assert by_fields.events_by_kind is None
    assert [t.tolist() for t in by_fields.event_table()] == [events.tolist(), deep.tolist()]
    assert counts.events("robot").tolist() == counts.deep_events("robot").tolist() == [1, 1]


def test_static_map_edges() -> None:
    """A polygon of k vertices has k edges, a segment one; only polygons are solid."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    segment = np.array([[2.0, 0.0], [3.0, 0.0]])
    static = StaticMap([square, segment])
    assert static.num_polygons == 2 and static.owner.tolist() == [0, 0, 0, 0, 1]
    assert static.solid.tolist() == [True, False]
    np.testing.assert_array_equal(static.ends[3], square[0])
    np.testing.assert_array_equal(static.starts[4], segment[0])


def test_half_a_millimetre_is_a_contact_but_not_a_deep_one() -> None:
    discs = TwoDiscs()
    counts, clearance = discs.at(0.0005)
    assert events(counts) == ([1, 1], [0, 0])
    assert counts.static.tolist() == counts.dynamic.tolist() == [0, 0]
    assert counts.static_1mm.tolist() == counts.dynamic_1mm.tolist() == [0, 0]
    assert counts.gaps.shape == (2, 3)
    np.testing.assert_allclose(counts.gaps[:, 0], -0.0005, atol=1e-12)
    assert np.isinf(counts.gaps[:, 1:]).all() and (counts.gaps[:, 1:] > 0).all()
    np.testing.assert_allclose(counts.penetration("robot"), 0.0005, atol=1e-12)
    assert counts.penetration("static").tolist() == [0.0, 0.0]
    assert counts.penetration("dynamic").tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(clearance, counts.gaps.min(axis=1))


def test_deep_contact_counts_once_per_start() -> None:
    discs = TwoDiscs()
    assert events(discs.at(0.0005)[0]) == ([1, 1], [0, 0])
    counts, clearance = discs.at(0.002)  # pushed in: the same contact, now a deep one
    assert events(counts) == ([0, 0], [1, 1])
    np.testing.assert_allclose(counts.penetration("robot"), 0.002, atol=1e-12)
    np.testing.assert_allclose(clearance, -0.002, atol=1e-12)
    for overlap in (0.003, 0.002, 0.0005, 0.0):  # lasting, shallower, touching: no new event
        assert events(discs.at(overlap)[0]) == ([0, 0], [0, 0])
    assert events(discs.at(-0.001)[0]) == ([0, 0], [0, 0])  # separated
    assert events(discs.at(0.002)[0]) == ([1, 1], [1, 1])  # re-contact, deep at once
    assert events(discs.at(0.0009)[0]) == ([0, 0], [0, 0])
    assert events(discs.at(-1e-9)[0]) == ([0, 0], [0, 0])
    assert events(discs.at(0.0009)[0]) == ([1, 1], [0, 0])  # shallow re-contact
    assert events(discs.at(0.0011)[0]) == ([0, 0], [1, 1])


def test_deep_contact_needs_separation_not_only_a_shallower_overlap() -> None:
    discs = TwoDiscs()
    assert events(discs.at(0.002)[0]) == ([1, 1], [1, 1])
    assert events(discs.at(0.0005)[0]) == ([0, 0], [0, 0])  # still overlapping
    assert events(discs.at(0.002)[0]) == ([0, 0], [0, 0])


def test_reset_clears_the_deep_flags() -> None:
    discs = TwoDiscs()
    assert events(discs.at(0.002)[0]) == ([1, 1], [1, 1])
    discs.tracker.reset()
    assert events(discs.at(0.002)[0]) == ([1, 1], [1, 1])


def test_gaps_and_deep_events_by_kind() -> None:
    """One robot in a box by 2 mm and under a dynamic disc by 0.5 mm; a second robot apart."""
    box = np.array([[0.123, -1.0], [1.0, -1.0], [1.0, 1.0], [0.123, 1.0]])  # face at x = 0.123
    static = StaticMap([box])
    tracker = CollisionTracker(2, 1, 1)
    robots = np.array([[0.0, 0.0], [-3.0, 0.0]])
    dyn_pos = np.array([[-0.2495, 0.0]])  # 0.125 + 0.125 - 0.0005 from robot 0
    radius = np.full(2, RADIUS)
    counts, clearance = tracker.update(robots, radius, static, dyn_pos, np.full(1, RADIUS))
    assert counts.robot.tolist() == counts.robot_1mm.tolist() == [0, 0]
    assert counts.static.tolist() == counts.static_1mm.tolist() == [1, 0]
    assert counts.dynamic.tolist() == [1, 0] and counts.dynamic_1mm.tolist() == [0, 0]
    gap_robot = 3.0 - 2 * RADIUS
    np.testing.assert_allclose(counts.gaps[0], [gap_robot, -0.002, -0.0005], atol=1e-12)
    gaps_far = [gap_robot, 3.123 - RADIUS, 3.0 - 0.2495 - 2 * RADIUS]
    np.testing.assert_allclose(counts.gaps[1], gaps_far, atol=1e-12)
    np.testing.assert_allclose(counts.penetration("static"), [0.002, 0.0], atol=1e-12)
    np.testing.assert_allclose(counts.penetration("dynamic"), [0.0005, 0.0], atol=1e-12)
    assert counts.penetration("robot").tolist() == [0.0, 0.0]
    np.testing.assert_allclose(clearance, [-0.002, gaps_far[2]], atol=1e-12)


def test_kernel_alone_returns_the_row_minimum_as_clearance() -> None:
    flags = [np.zeros((2, 2), bool), np.zeros((2, 0), bool), np.zeros((2, 0), bool)]
    deep = [np.zeros_like(f) for f in flags]
    pos = two_discs(0.002)
    ev, deep_ev, gaps, clearance = update_contacts(
        pos, np.full(2, RADIUS), *NO_DYNAMIC, np.zeros((2, 0)), *flags, 1e-6, *deep, 1e-3
    )
    assert ev[:, 0].tolist() == deep_ev[:, 0].tolist() == [1, 1]
    assert flags[0][0, 1] and deep[0][0, 1]
    np.testing.assert_array_equal(clearance, gaps.min(axis=1))
    assert clearance == pytest.approx([-0.002, -0.002], abs=1e-12)
