"""The sparse contact tracker (grid, sorted pair keys) against the dense one (N x N flags)."""

from __future__ import annotations

import numpy as np
import pytest

from orca_env.world.collisions import (
    CONTACT_KINDS,
    CollisionTracker,
    SparseCollisionTracker,
    StaticMap,
)


@pytest.mark.parametrize("seed", range(4))
def test_sparse_tracker_matches_the_dense_one_step_by_step(seed: int) -> None:
    """Random walks of crowded discs (contacts start, deepen, end and start again) among
    polygons and dynamic discs: the same events, deep events, gaps and clearances."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 120)), int(rng.integers(0, 4))
    side = np.sqrt(n) * 0.25
    radius = rng.uniform(0.05, 0.15, n) if seed % 2 else np.full(n, 0.1)
    static = StaticMap(
        [
            np.array([[0.0, 0.0], [0.6, 0.0], [0.6, 0.4], [0.0, 0.4]]),
            np.array([[-1.0, 1.0], [-0.2, 1.3]]),
        ]
    )
    dyn_radius = rng.uniform(0.1, 0.3, m)
    dense = CollisionTracker(n, static.num_polygons, m)
    sparse = SparseCollisionTracker(n, static.num_polygons, m)
    pos = rng.uniform(-side, side, size=(n, 2))
    dyn = rng.uniform(-side, side, size=(m, 2))
    seen = {"events": 0, "deep": 0}
    for step in range(60):
        if step == 30:
            dense.reset()
            sparse.reset()
        want, want_clear = dense.update(pos, radius, static, dyn, dyn_radius)
        got, got_clear = sparse.update(pos, radius, static, dyn, dyn_radius)
        np.testing.assert_array_equal(got.gaps, want.gaps)
        np.testing.assert_array_equal(got_clear, want_clear)
        for got_table, want_table in zip(got.event_table(), want.event_table(), strict=True):
            np.testing.assert_array_equal(got_table, want_table)
        for kind in CONTACT_KINDS:
            np.testing.assert_array_equal(got.deep_events(kind), want.deep_events(kind))
        flags = dense.flags
        pairs, deep_pairs = sparse.robot_pairs
        assert pairs.tolist() == np.flatnonzero(flags[0].ravel()).tolist()
        assert deep_pairs.tolist() == np.flatnonzero(flags[3].ravel()).tolist()
        seen["events"] += int(want.events("robot").sum())
        seen["deep"] += int(want.deep_events("robot").sum())
        pos = pos + rng.normal(0.0, 0.04, size=pos.shape)
        # Some pairs exactly at touching distance and just inside the tolerance.
        if n >= 4:
            pos[1] = pos[0] + [radius[0] + radius[1], 0.0]
            pos[3] = pos[2] + [radius[2] + radius[3] - 5e-7, 0.0]
        dyn = dyn + rng.normal(0.0, 0.05, size=dyn.shape)
    assert seen["events"] > 0 and seen["deep"] > 0


def test_one_robot_has_no_robot_gap() -> None:
    static = StaticMap([])
    counts, clearance = SparseCollisionTracker(1, 0, 0).update(
        np.zeros((1, 2)), np.full(1, 0.1), static, np.zeros((0, 2)), np.zeros(0)
    )
    assert counts.gaps[0, 0] == np.inf and clearance[0] == np.inf


def test_a_packed_crowd_grows_the_pair_buffers() -> None:
    """200 discs on a lattice closer than a diameter: about 730 pairs in contact, far past the
    first buffers of 64 keys, the same pairs and counts as the dense tracker."""
    lattice = np.stack(np.meshgrid(np.arange(20), np.arange(10)), axis=-1).reshape(-1, 2) * 0.19
    radius, static, none = np.full(200, 0.1), StaticMap([]), np.zeros((0, 2))
    dense, sparse = CollisionTracker(200, 0, 0), SparseCollisionTracker(200, 0, 0)
    for step in range(3):
        pos = lattice + np.random.default_rng(step).normal(0.0, 0.003, lattice.shape)
        want, _ = dense.update(pos, radius, static, none, np.zeros(0))
        got, _ = sparse.update(pos, radius, static, none, np.zeros(0))
        for got_table, want_table in zip(got.event_table(), want.event_table(), strict=True):
            np.testing.assert_array_equal(got_table, want_table)
        pairs, deep_pairs = sparse.robot_pairs
        assert pairs.size > 64 * 8
        assert pairs.tolist() == np.flatnonzero(dense.flags[0].ravel()).tolist()
        assert deep_pairs.tolist() == np.flatnonzero(dense.flags[3].ravel()).tolist()
