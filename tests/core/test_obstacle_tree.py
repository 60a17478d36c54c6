"""The obstacle k-d tree builds: RVO2's exact one and the fast one (``prepare_obstacles(tree=)``).

Both must be binary space partitions of the same edges under RVO2's rule, give an exact obstacle
query, and keep the solver's guarantees; on small maps the fast tree is RVO2's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import orca_env
from orca_env.core import obstacles as obstacle_module
from orca_env.core.constants import FAST_TREE_CANDIDATES, OBSTACLE_SLACK, RVO_EPSILON
from orca_env.core.neighbors import query_obstacle_neighbors
from orca_env.core.obstacles import PreparedObstacles, prepare_obstacles
from orca_env.core.solver import orca_lines, solve, validate_inputs

Array = NDArray[np.float64]
FIELDS = (
    "points",
    "directions",
    "next_vertex",
    "prev_vertex",
    "convex",
    "tree_vertex",
    "tree_left",
    "tree_right",
    "tree_bounds",
)


def random_map(seed: int, segments: int, polygons: int) -> list[Array]:
    """Random segments (0.3 to 3 m, crossing each other freely) and star-shaped polygons of 3 to
    12 vertices, in a square of about 9 m^2 per obstacle."""
    rng = np.random.default_rng(seed)
    side = 3.0 * math.sqrt(segments + polygons + 1)
    obstacles: list[Array] = []
    for _ in range(segments):
        a = rng.uniform(0.0, side, 2)
        angle = rng.uniform(0.0, 2.0 * math.pi)
        length = rng.uniform(0.3, 3.0)
        obstacles.append(np.array([a, a + length * np.array([math.cos(angle), math.sin(angle)])]))
    for _ in range(polygons):
        k = int(rng.integers(3, 13))
        angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, k))
        if np.diff(np.r_[angles, angles[0] + 2.0 * math.pi]).max() >= 0.9 * math.pi:
            continue
        radii = rng.uniform(0.4, 1.5, k)
        centre = rng.uniform(0.0, side, 2)
        obstacles.append(centre + np.c_[radii * np.cos(angles), radii * np.sin(angles)])
    return obstacles


def left_of(a: Array, b: Array, c: Array) -> Array:
    """RVO2's leftOf(a, b, c) for rows of c."""
    return (a[0] - c[..., 0]) * (b[1] - a[1]) - (a[1] - c[..., 1]) * (b[0] - a[0])


def subtree_edges(prep: PreparedObstacles, node: int) -> list[int]:
    """The edges (vertex ids) of a node's subtree."""
    edges, stack = [], [node]
    while stack:
        k = stack.pop()
        if k < 0:
            continue
        edges.append(int(prep.tree_vertex[k]))
        stack += [int(prep.tree_left[k]), int(prep.tree_right[k])]
    return edges


def assert_valid_partition(prep: PreparedObstacles, polygons: list[Array]) -> None:
    """Every edge is in the tree once; each subtree is on its side of its parent's line (within
    RVO_EPSILON, RVO2's rule); split vertices lie on the edge they split and keep its direction."""
    m = prep.num_edges
    assert np.array_equal(np.sort(prep.tree_vertex), np.arange(m))
    pts, nxt = prep.points, prep.next_vertex
    for node in range(m):
        i = prep.tree_vertex[node]
        a, b = pts[i], pts[nxt[i]]
        for child, sign in ((prep.tree_left[node], 1.0), (prep.tree_right[node], -1.0)):
            if child < 0:
                continue
            edges = np.array(subtree_edges(prep, int(child)))
            for ends in (pts[edges], pts[nxt[edges]]):
                assert (sign * left_of(a, b, ends) >= -RVO_EPSILON).all()
    assert np.array_equal(prep.prev_vertex[nxt], np.arange(m))
    first = 0
    for poly in polygons:
        k = len(poly)
        for v in range(k):
            a, b = poly[v], poly[(v + 1) % k]
            unit = (b - a) / np.hypot(*(b - a))
            j, pieces = first + v, 0
            while True:
                pieces += 1
                assert np.array_equal(prep.directions[j], prep.directions[first + v])
                off_line = unit[0] * (pts[j] - a)[1] - unit[1] * (pts[j] - a)[0]
                assert abs(off_line) <= 1e-9 * (1.0 + np.abs(a).max())
                j = int(nxt[j])
                if j < prep.num_edges and (j == first + (v + 1) % k):
                    break
                assert j >= sum(len(p) for p in polygons), "a split vertex is appended"
                assert prep.convex[j]
            assert pieces >= 1
        first += k


maps = st.builds(
    random_map,
    seed=st.integers(0, 2**32 - 1),
    segments=st.integers(0, 90),
    polygons=st.integers(0, 8),
)


@settings(max_examples=40, deadline=None)
@given(polygons=maps)
def test_both_trees_partition_the_edges(polygons: list[Array]) -> None:
    for tree in ("rvo2", "fast"):
        assert_valid_partition(prepare_obstacles(polygons, tree=tree), polygons)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    segments=st.integers(0, FAST_TREE_CANDIDATES // 2),
)
def test_fast_tree_is_rvo2s_on_small_maps(seed: int, segments: int) -> None:
    """A map of at most FAST_TREE_CANDIDATES edges: every node scores every edge, as RVO2 does."""
    polygons = random_map(seed, segments, 0)
    exact = prepare_obstacles(polygons, tree="rvo2")
    fast = prepare_obstacles(polygons, tree="fast")
    for field in FIELDS:
        assert np.array_equal(getattr(exact, field), getattr(fast, field)), field


def test_auto_picks_by_edge_count(monkeypatch: pytest.MonkeyPatch) -> None:
    polygons = random_map(7, 60, 3)
    edges = sum(len(p) for p in polygons)
    assert prepare_obstacles(polygons).tree_build == "rvo2"
    assert prepare_obstacles(polygons, tree="fast").tree_build == "fast"
    monkeypatch.setattr(obstacle_module, "RVO2_TREE_MAX_EDGES", edges - 1)
    auto = prepare_obstacles(polygons)
    assert auto.tree_build == "fast"
    fast = prepare_obstacles(polygons, tree="fast")
    for field in FIELDS:
        assert np.array_equal(getattr(auto, field), getattr(fast, field)), field


def test_tree_argument_is_checked() -> None:
    with pytest.raises(ValueError, match="tree must be one of 'auto', 'rvo2', 'fast', got 'kd'"):
        prepare_obstacles([np.array([[0.0, 0.0], [1.0, 0.0]])], tree="kd")


def brute_force_neighbors(prep: PreparedObstacles, p: Array, range_sq: float) -> set[int]:
    """Edges whose outside face p is on and that come closer than sqrt(range_sq)."""
    a, b = prep.points, prep.points[prep.next_vertex]
    e = b - a
    outside = (a[:, 0] - p[0]) * e[:, 1] - (a[:, 1] - p[1]) * e[:, 0] < 0.0
    t = np.clip(((p - a) * e).sum(axis=1) / (e * e).sum(axis=1), 0.0, 1.0)
    d = p - (a + t[:, None] * e)
    return set(np.flatnonzero(outside & ((d * d).sum(axis=1) < range_sq)).tolist())


@settings(max_examples=40, deadline=None)
@given(polygons=maps, seed=st.integers(0, 2**32 - 1))
def test_query_is_exact_with_either_tree(polygons: list[Array], seed: int) -> None:
    """The tree walk finds every edge in range (the tree only prunes), nearest first."""
    rng = np.random.default_rng(seed)
    side = 3.0 * math.sqrt(len(polygons) + 1)
    for tree in ("rvo2", "fast"):
        prep = prepare_obstacles(polygons, tree=tree)
        m = max(prep.num_edges, 1)
        buffers = (
            np.empty(m + 1, dtype=np.int64),
            np.empty(m + 1),
            np.empty(m, dtype=np.int64),
            np.empty(m),
        )
        for p in rng.uniform(-1.0, side + 1.0, (20, 2)):
            range_sq = float(rng.uniform(0.1, 4.0)) ** 2
            count = query_obstacle_neighbors(
                p[0],
                p[1],
                range_sq,
                prep.points,
                prep.next_vertex,
                prep.tree_vertex,
                prep.tree_left,
                prep.tree_right,
                prep.tree_bounds,
                *buffers,
            )
            assert set(buffers[2][:count].tolist()) == brute_force_neighbors(prep, p, range_sq)
            assert (np.diff(buffers[3][:count]) >= 0.0).all()


def segment_distances(p: Array, polygons: list[Array]) -> Array:
    """(N,) distance from each point to the nearest obstacle edge."""
    best = np.full(len(p), np.inf)
    for poly in polygons:
        k = len(poly)
        for v in range(k if k > 2 else 1):
            a, b = poly[v], poly[(v + 1) % k]
            t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
            best = np.minimum(best, np.hypot(*(p - (a + t[:, None] * (b - a))).T))
    return best


def inside_any(p: Array, polygons: list[Array]) -> NDArray[np.bool_]:
    """Whether each point is inside a polygon of three or more vertices (even-odd rule)."""
    inside = np.zeros(len(p), dtype=bool)
    for poly in polygons:
        if len(poly) < 3:
            continue
        hit = np.zeros(len(p), dtype=bool)
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            crosses = (a[1] > p[:, 1]) != (b[1] > p[:, 1])
            x = a[0] + (p[:, 1] - a[1]) * (b[0] - a[0]) / np.where(b[1] == a[1], 1.0, b[1] - a[1])
            hit ^= crosses & (p[:, 0] < x)
        inside |= hit
    return inside


def clear_agents(polygons: list[Array], seed: int, n: int, radius: float) -> Array:
    """Up to n positions whose discs (plus 5 cm) touch no obstacle."""
    side = 3.0 * math.sqrt(len(polygons) + 1)
    p = np.random.default_rng(seed).uniform(0.0, side, (4 * n, 2))
    keep = (segment_distances(p, polygons) > radius + 0.05) & ~inside_any(p, polygons)
    return p[keep][:n]


PARAMS = {
    "radius": 0.2,
    "max_speed": 1.0,
    "time_step": 0.1,
    "neighbor_dist": 3.0,
    "max_neighbors": 8,
    "time_horizon": 2.0,
    "time_horizon_obst": 1.0,
}


@settings(max_examples=25, deadline=None)
@given(polygons=maps, seed=st.integers(0, 2**32 - 1))
def test_fast_tree_velocities_respect_the_obstacle_lines(polygons: list[Array], seed: int) -> None:
    """Agents clear of the obstacles get velocities on the permitted side of every obstacle line
    (v = 0 is always on it, so linearProgram3 keeps them all)."""
    obstacles = prepare_obstacles(polygons, tree="fast")
    pos = clear_agents(polygons, seed, 40, PARAMS["radius"])
    rng = np.random.default_rng(seed)
    inputs = validate_inputs(
        pos,
        rng.uniform(-1.0, 1.0, pos.shape) * 0.7,
        rng.uniform(-1.0, 1.0, pos.shape),
        obstacles=obstacles,
        **PARAMS,  # type: ignore[arg-type]
    )
    new = solve(inputs)
    for i in range(len(pos)):
        lines, num_obst, _ = orca_lines(i, inputs)
        v = new[i]
        broken = lines[:num_obst, 2] * (lines[:num_obst, 1] - v[1]) - lines[:num_obst, 3] * (
            lines[:num_obst, 0] - v[0]
        )
        assert (broken <= OBSTACLE_SLACK).all()


def rollout_clearance(seed: int, tree: str) -> tuple[float, bool]:
    """30 agents crossing a map of 60 segments and polygons for 80 steps with the obstacle tree
    ``tree``: the smallest distance of an agent centre to an edge over the rollout (m) and
    whether an agent centre was ever inside a polygon."""
    polygons = random_map(seed, 60, 6)
    obstacles = prepare_obstacles(polygons, tree=tree)
    pos = clear_agents(polygons, seed, 30, PARAMS["radius"])
    goals = pos[np.random.default_rng(seed).permutation(len(pos))]
    vel = np.zeros_like(pos)
    closest, inside = math.inf, False
    for _ in range(80):
        to_goal = goals - pos
        dist = np.hypot(*to_goal.T)[:, None]
        pref = np.where(dist > 1.0, to_goal / np.maximum(dist, 1e-12), to_goal)
        vel = orca_env.orca_velocities(pos, vel, pref, obstacles=obstacles, **PARAMS)
        pos = pos + vel * PARAMS["time_step"]
        closest = min(closest, float(segment_distances(pos, polygons).min()))
        inside = inside or bool(inside_any(pos, polygons).any())
    return closest, inside


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
@example(seed=126)
def test_fast_tree_rollout_stays_out_of_the_obstacles(seed: int) -> None:
    """A short rollout among 60 segments and polygons (enough edges for the fast tree to sample
    its split candidates, so it is not RVO2's): no agent enters an obstacle, and none comes
    closer to an edge than its radius, unless the same rollout with RVO2's own tree does too.

    ORCA does not promise the radius exactly: with seed 126 an agent ends 0.74 mm inside its
    radius of an edge with either tree, and RVO2 itself (pyrvo, the same rollout) gives the same
    0.74 mm; about one seed in 400 does so.
    """
    closest, inside = rollout_clearance(seed, "fast")
    assert not inside
    if closest < PARAMS["radius"] - 1e-6:
        rvo2_closest, rvo2_inside = rollout_clearance(seed, "rvo2")
        assert not rvo2_inside
        assert closest >= rvo2_closest - 1e-6
