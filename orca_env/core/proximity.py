"""Compiled proximity kernels for the environment's step: contact gaps and nearest neighbours.

The ``*_sparse`` kernels and :func:`nearest_entities` do the same work on the uniform grid of
:func:`orca_env.core.neighbors.build_agent_grid` (cost about linear in the number of robots, no
N x E array): bounded measurements, their observations, and contacts between many robots.

Pure functions on arrays (numba), used by the world's collision tracker and the env's
observation builder, where a few dozen small numpy calls per step would cost more than the
arithmetic. Distances in metres. Static geometry comes as flat edge arrays: edge ``s`` runs from
``edge_start[s]`` to ``edge_end[s]`` and belongs to polygon ``edge_owner[s]`` (edges of one
polygon are contiguous); ``solid[k]`` tells whether polygon k has an inside (K >= 3 vertices).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled, compiled_inline, compiled_leaf
from orca_env.core.neighbors import (
    _insert_sorted,
    build_agent_grid,
    ring_buffer,
    ring_cells,
    ring_reach,
    rings_cover_grid,
)


@compiled_inline
def _closest_on_segment(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float, float]:
    """(distance, x, y) of the point of segment a-b closest to p."""
    ex, ey = bx - ax, by - ay
    length_sq = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / length_sq if length_sq > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    cx, cy = ax + t * ex, ay + t * ey
    return math.sqrt((px - cx) ** 2 + (py - cy) ** 2), cx, cy


FlatEdges = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]
"""``(edge_start, edge_end, edge_owner, solid)``: polygons as the kernels here take them."""


def flat_edges(polygons: Sequence[NDArray[np.float64]]) -> FlatEdges:
    """``(edge_start, edge_end, edge_owner, solid)`` of (K, 2) polygons (m), as the kernels here
    take them: a polygon of K >= 3 vertices has K edges and an inside, a 2-vertex one is one
    segment with no inside."""
    starts, ends, owner, solid = [], [], [], []
    for k, poly in enumerate(polygons):
        if len(poly) == 2:
            starts.append(poly[:1])
            ends.append(poly[1:])
            owner.append([k])
        else:
            starts.append(poly)
            ends.append(np.roll(poly, -1, axis=0))
            owner.append([k] * len(poly))
        solid.append(len(poly) > 2)
    return (
        np.concatenate(starts) if starts else np.zeros((0, 2)),
        np.concatenate(ends) if ends else np.zeros((0, 2)),
        np.concatenate(owner).astype(np.int64) if owner else np.zeros(0, np.int64),
        np.array(solid, dtype=bool),
    )


def polygons_clearance(
    points: NDArray[np.float64], polygons: Sequence[NDArray[np.float64]]
) -> NDArray[np.float64]:
    """(N,) m: the least signed distance from each (N, 2) point to the polygons (negative inside
    one), :func:`polygon_signed_distances` over :func:`flat_edges`; ``inf`` without polygons."""
    return edges_clearance(points, flat_edges([np.asarray(q, dtype=np.float64) for q in polygons]))


def edges_clearance(points: NDArray[np.float64], edges: FlatEdges) -> NDArray[np.float64]:
    """:func:`polygons_clearance` of polygons already flattened by :func:`flat_edges`."""
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    if not edges[3].shape[0]:
        return np.full(p.shape[0], np.inf)
    return polygon_signed_distances(p, *edges).min(axis=1)


@compiled_inline
def _side(px: float, py: float, qx: float, qy: float, rx: float, ry: float) -> float:
    """Twice the signed area of p, q, r: positive when r lies left of p -> q."""
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


@compiled_leaf
def segments_clear(
    start: np.ndarray,
    ends: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    clearance: float,
    out: np.ndarray,
) -> None:
    """Into ``out`` (B,): whether the segment from ``start`` (2,) to each of the (B, 2)
    ``ends`` stays at least ``clearance`` (m) from every edge: the segments do not cross and
    each end of one is at least ``clearance`` from the other (the segment-to-segment
    distance). Stops at the first edge too close."""
    sx, sy = start[0], start[1]
    for i in range(ends.shape[0]):
        gx, gy = ends[i, 0], ends[i, 1]
        ok = True
        for e in range(edge_start.shape[0]):
            ax, ay = edge_start[e, 0], edge_start[e, 1]
            bx, by = edge_end[e, 0], edge_end[e, 1]
            d1 = _side(sx, sy, gx, gy, ax, ay)
            d2 = _side(sx, sy, gx, gy, bx, by)
            d3 = _side(ax, ay, bx, by, sx, sy)
            d4 = _side(ax, ay, bx, by, gx, gy)
            if d1 * d2 < 0.0 and d3 * d4 < 0.0:
                ok = False
                break
            if (
                _closest_on_segment(sx, sy, ax, ay, bx, by)[0] < clearance
                or _closest_on_segment(gx, gy, ax, ay, bx, by)[0] < clearance
                or _closest_on_segment(ax, ay, sx, sy, gx, gy)[0] < clearance
                or _closest_on_segment(bx, by, sx, sy, gx, gy)[0] < clearance
            ):
                ok = False
                break
        out[i] = ok


@compiled
def polygon_signed_distances(
    points: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    edge_owner: np.ndarray,
    solid: np.ndarray,
) -> np.ndarray:
    """(N, K) signed distance from each point to each polygon's boundary, negative inside."""
    n = points.shape[0]
    k = solid.shape[0]
    out = np.full((n, k), np.inf)
    crossings = np.empty(k, dtype=np.int64)
    for i in range(n):
        px, py = points[i, 0], points[i, 1]
        crossings[:] = 0
        for s in range(edge_start.shape[0]):
            owner = edge_owner[s]
            ax, ay = edge_start[s, 0], edge_start[s, 1]
            bx, by = edge_end[s, 0], edge_end[s, 1]
            d, _, _ = _closest_on_segment(px, py, ax, ay, bx, by)
            out[i, owner] = min(out[i, owner], d)
            if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
                crossings[owner] += 1
        for p in range(k):
            if solid[p] and crossings[p] % 2 == 1:
                out[i, p] = -out[i, p]
    return out


@compiled_inline
def _contact(gap: float, was: bool, tolerance: float) -> bool:
    """Whether a pair is in contact now: deeper than ``tolerance``, or was and has not separated."""
    return gap < -tolerance or (was and gap <= 0.0)


@compiled
def update_contacts(
    robot_pos: np.ndarray,
    robot_radius: np.ndarray,
    dyn_pos: np.ndarray,
    dyn_radius: np.ndarray,
    static_signed: np.ndarray,
    in_robot: np.ndarray,
    in_static: np.ndarray,
    in_dynamic: np.ndarray,
    tolerance: float,
    deep_robot: np.ndarray,
    deep_static: np.ndarray,
    deep_dynamic: np.ndarray,
    deep_tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Contact events of one step, per-kind gaps and clearances; updates the contact flags.

    A pair is in contact when it overlaps by more than ``tolerance``, or was in contact and has
    not separated yet (gap <= 0). Deep contacts follow the same rule with ``deep_tolerance``
    and their own flags. Args: robot and dynamic-obstacle positions (N, 2), (M, 2) and radii;
    ``static_signed`` (N, K) signed distances of the robot centres to the polygons; the (N, N),
    (N, K), (N, M) bool contact flags of the last step, then the deep ones (updated in place).

    Returns:
        events (N, 3) int: new contacts with robots, static polygons, dynamic obstacles;
        deep_events (N, 3) int: new deep contacts, same columns;
        gaps (N, 3): the smallest gap to a robot, a static polygon, a dynamic obstacle, m
        (negative when overlapping, inf when there is none of that kind);
        clearance (N,): the smallest gap to anything (the row minimum of ``gaps``), m.
    """
    n = robot_pos.shape[0]
    events = np.zeros((n, 3), dtype=np.int64)
    deep_events = np.zeros((n, 3), dtype=np.int64)
    gaps = np.full((n, 3), np.inf)
    clearance = np.full(n, np.inf)
    for i in range(n):
        for j in range(n):
            if j == i:
                continue
            dx = robot_pos[i, 0] - robot_pos[j, 0]
            dy = robot_pos[i, 1] - robot_pos[j, 1]
            gap = math.sqrt(dx * dx + dy * dy) - robot_radius[i] - robot_radius[j]
            gaps[i, 0] = min(gaps[i, 0], gap)
            now = _contact(gap, in_robot[i, j], tolerance)
            if now and not in_robot[i, j]:
                events[i, 0] += 1
            in_robot[i, j] = now
            deep = _contact(gap, deep_robot[i, j], deep_tolerance)
            if deep and not deep_robot[i, j]:
                deep_events[i, 0] += 1
            deep_robot[i, j] = deep
        _static_and_dynamic_contacts(
            i,
            robot_pos,
            robot_radius,
            dyn_pos,
            dyn_radius,
            static_signed,
            in_static,
            in_dynamic,
            tolerance,
            deep_static,
            deep_dynamic,
            deep_tolerance,
            events,
            deep_events,
            gaps,
        )
        clearance[i] = min(gaps[i, 0], gaps[i, 1], gaps[i, 2])
    return events, deep_events, gaps, clearance


@compiled_inline
def _static_and_dynamic_contacts(
    i: int,
    robot_pos: np.ndarray,
    robot_radius: np.ndarray,
    dyn_pos: np.ndarray,
    dyn_radius: np.ndarray,
    static_signed: np.ndarray,
    in_static: np.ndarray,
    in_dynamic: np.ndarray,
    tolerance: float,
    deep_static: np.ndarray,
    deep_dynamic: np.ndarray,
    deep_tolerance: float,
    events: np.ndarray,
    deep_events: np.ndarray,
    gaps: np.ndarray,
) -> None:
    """Robot i's contacts with the static polygons and the dynamic obstacles (columns 1, 2 of
    ``events``, ``deep_events`` and ``gaps``; flags updated in place)."""
    for p in range(static_signed.shape[1]):
        gap = static_signed[i, p] - robot_radius[i]
        gaps[i, 1] = min(gaps[i, 1], gap)
        now = _contact(gap, in_static[i, p], tolerance)
        if now and not in_static[i, p]:
            events[i, 1] += 1
        in_static[i, p] = now
        deep = _contact(gap, deep_static[i, p], deep_tolerance)
        if deep and not deep_static[i, p]:
            deep_events[i, 1] += 1
        deep_static[i, p] = deep
    for m in range(dyn_pos.shape[0]):
        dx = robot_pos[i, 0] - dyn_pos[m, 0]
        dy = robot_pos[i, 1] - dyn_pos[m, 1]
        gap = math.sqrt(dx * dx + dy * dy) - robot_radius[i] - dyn_radius[m]
        gaps[i, 2] = min(gaps[i, 2], gap)
        now = _contact(gap, in_dynamic[i, m], tolerance)
        if now and not in_dynamic[i, m]:
            events[i, 2] += 1
        in_dynamic[i, m] = now
        deep = _contact(gap, deep_dynamic[i, m], deep_tolerance)
        if deep and not deep_dynamic[i, m]:
            deep_events[i, 2] += 1
        deep_dynamic[i, m] = deep


@compiled_inline
def _contains(keys: np.ndarray, key: int) -> bool:
    """Whether the sorted int64 array ``keys`` holds ``key`` (binary search)."""
    lo, hi = 0, keys.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo < keys.shape[0] and keys[lo] == key


@compiled_inline
def _track_pair(
    key: int,
    gap: float,
    old_pairs: np.ndarray,
    tolerance: float,
    events: np.ndarray,
    i: int,
    pairs: np.ndarray,
    count: int,
) -> tuple[np.ndarray, int]:
    """Pair ``key`` (gap ``gap``, m) at one tolerance: counts a new contact of robot i in
    ``events[i, 0]`` and appends the key to ``pairs[:count]`` (doubled when full) if the pair
    is in contact after this step. Returns the pairs buffer and its new count."""
    was = _contains(old_pairs, key)
    if not _contact(gap, was, tolerance):
        return pairs, count
    if not was:
        events[i, 0] += 1
    if count == pairs.shape[0]:
        pairs = np.concatenate((pairs, np.empty_like(pairs)))
    pairs[count] = key
    return pairs, count + 1


@compiled
def update_contacts_sparse(
    robot_pos: np.ndarray,
    robot_radius: np.ndarray,
    dyn_pos: np.ndarray,
    dyn_radius: np.ndarray,
    static_signed: np.ndarray,
    robot_pairs: np.ndarray,
    in_static: np.ndarray,
    in_dynamic: np.ndarray,
    tolerance: float,
    deep_robot_pairs: np.ndarray,
    deep_static: np.ndarray,
    deep_dynamic: np.ndarray,
    deep_tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`update_contacts` with the robot-robot contacts kept as sorted pair keys instead
    of (N, N) flags, and robot pairs found on a uniform grid: the same events, deep events,
    gaps and clearances, bit for bit.

    ``robot_pairs`` and ``deep_robot_pairs`` (int64, sorted) hold ``i * N + j`` for every
    ordered pair (i, j) in (deep) contact after the last step (both orders of a pair, as the
    dense flags hold them). A pair can only be in contact with gap <= 0, so only pairs that
    close are looked at; each robot's smallest gap to a robot comes from a ring search that
    stops once nothing outside the scanned cells can be nearer (gap bound: ring distance minus
    both radii, the largest radius for the other). Static and dynamic contacts: as in
    :func:`update_contacts`, (N, K) and (N, M) flags.

    Returns:
        events, deep_events (N, 3), gaps (N, 3), clearance (N,) as :func:`update_contacts`,
        then the new sorted ``robot_pairs`` and ``deep_robot_pairs``.
    """
    n = robot_pos.shape[0]
    events = np.zeros((n, 3), dtype=np.int64)
    deep_events = np.zeros((n, 3), dtype=np.int64)
    gaps = np.full((n, 3), np.inf)
    clearance = np.full(n, np.inf)
    new_pairs = np.empty(max(robot_pairs.shape[0] * 2, 64), dtype=np.int64)
    new_deep = np.empty(max(deep_robot_pairs.shape[0] * 2, 64), dtype=np.int64)
    num_pairs, num_deep = 0, 0
    r_max = 0.0
    for i in range(n):
        r_max = max(r_max, robot_radius[i])
    x0, y0, cell, nx, ny, cell_start, order, sorted_positions = build_agent_grid(robot_pos, 0.0)
    cells = ring_buffer(nx, ny)
    for i in range(n):
        px, py = robot_pos[i, 0], robot_pos[i, 1]
        cx = min(max(int((px - x0) / cell), 0), nx - 1)
        cy = min(max(int((py - y0) / cell), 0), ny - 1)
        best = np.inf
        r = 0
        while n > 1:
            for q in range(ring_cells(cx, cy, r, nx, ny, cells)):
                c = cells[q]
                for s in range(cell_start[c], cell_start[c + 1]):
                    j = order[s]
                    if j == i:
                        continue
                    dx = px - sorted_positions[s, 0]
                    dy = py - sorted_positions[s, 1]
                    gap = math.sqrt(dx * dx + dy * dy) - robot_radius[i] - robot_radius[j]
                    best = min(best, gap)
                    if gap > 0.0:
                        continue  # neither in contact now nor staying in contact
                    key = i * n + j
                    new_pairs, num_pairs = _track_pair(
                        key, gap, robot_pairs, tolerance, events, i, new_pairs, num_pairs
                    )
                    new_deep, num_deep = _track_pair(
                        key,
                        gap,
                        deep_robot_pairs,
                        deep_tolerance,
                        deep_events,
                        i,
                        new_deep,
                        num_deep,
                    )
            if rings_cover_grid(cx, cy, r, nx, ny):
                break
            bound = ring_reach(px, py, x0, y0, cell, cx, cy, r) - robot_radius[i] - r_max
            if bound > 0.0 and bound > best:
                break
            r += 1
        gaps[i, 0] = best
        _static_and_dynamic_contacts(
            i,
            robot_pos,
            robot_radius,
            dyn_pos,
            dyn_radius,
            static_signed,
            in_static,
            in_dynamic,
            tolerance,
            deep_static,
            deep_dynamic,
            deep_tolerance,
            events,
            deep_events,
            gaps,
        )
        clearance[i] = min(gaps[i, 0], gaps[i, 1], gaps[i, 2])
    pairs = np.sort(new_pairs[:num_pairs])
    deep_pairs = np.sort(new_deep[:num_deep])
    return events, deep_events, gaps, clearance, pairs, deep_pairs


@compiled_inline
def _before(d: float, j: int, dist_k: float, idx_k: int) -> bool:
    """Whether entity j at squared distance d comes before entity idx_k at dist_k (nearer,
    ties by index)."""
    return d < dist_k or (d == dist_k and j < idx_k)


@compiled
def nearest_entities(
    positions: np.ndarray, num_observers: int, max_others: int, range_sq: float
) -> np.ndarray:
    """(N, K + 1) int64: each observer's own entity index and those of the K = ``max_others``
    nearest other entities with squared true centre distance <= ``range_sq`` (m², inf for no
    limit; ties by index), sorted by entity index, padded with -1 at the end.

    ``positions`` (E, 2) m, the observers first (observer i is entity i). Entities are binned
    in the uniform grid of :func:`~orca_env.core.neighbors.build_agent_grid`; each observer
    scans square rings of cells until nothing outside them can enter its list.
    """
    e = positions.shape[0]
    slots = max_others + 1
    out = np.full((num_observers, slots), -1, dtype=np.int64)
    idx = np.empty(max(max_others, 1), dtype=np.int64)
    dist = np.empty(max(max_others, 1))
    x0, y0, cell, nx, ny, cell_start, order, sorted_positions = build_agent_grid(positions, 0.0)
    cells = ring_buffer(nx, ny)
    for i in range(num_observers):
        px, py = positions[i, 0], positions[i, 1]
        cx = min(max(int((px - x0) / cell), 0), nx - 1)
        cy = min(max(int((py - y0) / cell), 0), ny - 1)
        count = 0
        limit = range_sq
        r = 0
        while max_others > 0 and e > 1:
            for q in range(ring_cells(cx, cy, r, nx, ny, cells)):
                c = cells[q]
                for s in range(cell_start[c], cell_start[c + 1]):
                    j = order[s]
                    if j == i:
                        continue
                    dx = sorted_positions[s, 0] - px
                    dy = sorted_positions[s, 1] - py
                    d = dx * dx + dy * dy
                    if not d <= range_sq:
                        continue
                    if count == max_others and not _before(d, j, dist[count - 1], idx[count - 1]):
                        continue
                    if count < max_others:
                        count += 1
                    k = count - 1
                    while k != 0 and _before(d, j, dist[k - 1], idx[k - 1]):
                        idx[k] = idx[k - 1]
                        dist[k] = dist[k - 1]
                        k -= 1
                    idx[k] = j
                    dist[k] = d
                    if count == max_others:
                        limit = dist[count - 1]
            if rings_cover_grid(cx, cy, r, nx, ny):
                break
            reach = ring_reach(px, py, x0, y0, cell, cx, cy, r)
            if reach > 0.0 and reach * reach > limit:
                break
            r += 1
        # Own index and the found ones, sorted by index (insertion sort of K + 1 values).
        row = out[i]
        row[0] = i
        for a in range(count):
            j = idx[a]
            b = a + 1
            while b > 0 and row[b - 1] > j:
                row[b] = row[b - 1]
                b -= 1
            row[b] = j
    return out


@compiled_inline
def _insert(idx: np.ndarray, dist: np.ndarray, count: int, cap: int, j: int, d: float) -> int:
    """Keep the ``cap`` nearest: insert j at distance d unless the list is full of nearer ones."""
    if count == cap and d >= dist[count - 1]:
        return count
    return _insert_sorted(idx, dist, count, cap, j, d)


@compiled_inline
def _fill_static_slots(
    i: int,
    ox: float,
    oy: float,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    k_static: int,
    static_offset: int,
    sidx: np.ndarray,
    sdist: np.ndarray,
    out: np.ndarray,
) -> None:
    """Robot i's L nearest static edges from (ox, oy): closest point relative, mask (3 values
    from ``static_offset + 3 * slot``), nearest first (ties by index)."""
    scount = 0
    if k_static > 0:
        for s in range(edge_start.shape[0]):
            d, _, _ = _closest_on_segment(
                ox, oy, edge_start[s, 0], edge_start[s, 1], edge_end[s, 0], edge_end[s, 1]
            )
            scount = _insert(sidx, sdist, scount, k_static, s, d)
    for slot in range(scount):
        s = sidx[slot]
        _, cx, cy = _closest_on_segment(
            ox, oy, edge_start[s, 0], edge_start[s, 1], edge_end[s, 0], edge_end[s, 1]
        )
        base = static_offset + 3 * slot
        out[i, base] = cx - ox
        out[i, base + 1] = cy - oy
        out[i, base + 2] = 1.0


@compiled
def fill_neighbor_observations(
    measured: np.ndarray,
    previous: np.ndarray,
    visible: np.ndarray,
    previous_visible: np.ndarray,
    kinds: np.ndarray,
    radii: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    k_nearest: int,
    k_static: int,
    entity_offset: int,
    static_offset: int,
    out: np.ndarray,
) -> None:
    """Write each robot's K nearest visible entities and L nearest static edges into ``out``.

    Robot i's own measured position is ``measured[i, i]``. Entity slot (7 values from
    ``entity_offset + 7 * slot``): relative position now, one step earlier (the current one if
    the entity was not visible then), kind, radius, mask. Static
    slot: closest point relative, mask (3 values from ``static_offset + 3 * slot``). Slots are
    ordered nearest first (ties by index); unused slots are left as they are (zeros).
    """
    n, e = measured.shape[0], measured.shape[1]
    idx = np.empty(max(k_nearest, 1), dtype=np.int64)
    dist = np.empty(max(k_nearest, 1))
    sidx = np.empty(max(k_static, 1), dtype=np.int64)
    sdist = np.empty(max(k_static, 1))
    for i in range(n):
        ox, oy = measured[i, i, 0], measured[i, i, 1]
        count = 0
        if k_nearest > 0:
            for j in range(e):
                if j == i or not visible[i, j]:
                    continue
                dx, dy = measured[i, j, 0] - ox, measured[i, j, 1] - oy
                count = _insert(idx, dist, count, k_nearest, j, dx * dx + dy * dy)
        px, py = previous[i, i, 0], previous[i, i, 1]
        for slot in range(count):
            j = idx[slot]
            base = entity_offset + 7 * slot
            out[i, base] = measured[i, j, 0] - ox
            out[i, base + 1] = measured[i, j, 1] - oy
            if previous_visible[i, j]:
                out[i, base + 2] = previous[i, j, 0] - px
                out[i, base + 3] = previous[i, j, 1] - py
            else:
                out[i, base + 2] = out[i, base]
                out[i, base + 3] = out[i, base + 1]
            out[i, base + 4] = kinds[j]
            out[i, base + 5] = radii[j]
            out[i, base + 6] = 1.0
        _fill_static_slots(
            i, ox, oy, edge_start, edge_end, k_static, static_offset, sidx, sdist, out
        )


@compiled
def update_contacts_batch(
    robot_pos: np.ndarray,
    robot_radius: np.ndarray,
    dyn_pos: np.ndarray,
    dyn_radius: np.ndarray,
    static_signed: np.ndarray,
    in_robot: np.ndarray,
    in_static: np.ndarray,
    in_dynamic: np.ndarray,
    tolerance: float,
    deep_robot: np.ndarray,
    deep_static: np.ndarray,
    deep_dynamic: np.ndarray,
    deep_tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`update_contacts` for E copies of a scene at once: every state argument and result
    gains a leading copy axis ((E, N, 2) positions, (E, N, N) flags, (E, N, 3) events, (E, N)
    clearance); the radii are shared. Copy k's rows are :func:`update_contacts` of copy k."""
    copies, n = robot_pos.shape[0], robot_pos.shape[1]
    events = np.empty((copies, n, 3), dtype=np.int64)
    deep_events = np.empty((copies, n, 3), dtype=np.int64)
    gaps = np.empty((copies, n, 3))
    clearance = np.empty((copies, n))
    for k in range(copies):
        ev, deep, gap, clear = update_contacts(
            robot_pos[k],
            robot_radius,
            dyn_pos[k],
            dyn_radius,
            static_signed[k],
            in_robot[k],
            in_static[k],
            in_dynamic[k],
            tolerance,
            deep_robot[k],
            deep_static[k],
            deep_dynamic[k],
            deep_tolerance,
        )
        events[k], deep_events[k], gaps[k], clearance[k] = ev, deep, gap, clear
    return events, deep_events, gaps, clearance


@compiled
def fill_neighbor_observations_batch(
    measured: np.ndarray,
    previous: np.ndarray,
    visible: np.ndarray,
    previous_visible: np.ndarray,
    kinds: np.ndarray,
    radii: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    k_nearest: int,
    k_static: int,
    entity_offset: int,
    static_offset: int,
    out: np.ndarray,
) -> None:
    """:func:`fill_neighbor_observations` for E copies: ``measured``, ``previous`` (E, N, Ent,
    2), ``visible``, ``previous_visible`` (E, N, Ent), ``kinds`` (E, Ent), ``out`` (E, N, D);
    the radii and the static edges are shared."""
    for k in range(measured.shape[0]):
        fill_neighbor_observations(
            measured[k],
            previous[k],
            visible[k],
            previous_visible[k],
            kinds[k],
            radii,
            edge_start,
            edge_end,
            k_nearest,
            k_static,
            entity_offset,
            static_offset,
            out[k],
        )


@compiled_inline
def _find_slot(entities: np.ndarray, j: int) -> int:
    """The slot of entity j in one robot's (S,) slots (sorted by index, -1 last), or -1."""
    lo, hi = 0, entities.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        e = entities[mid]
        if 0 <= e < j:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < entities.shape[0] and entities[lo] == j else -1


@compiled
def fill_neighbor_observations_sparse(
    measured: np.ndarray,
    entities: np.ndarray,
    previous: np.ndarray,
    previous_entities: np.ndarray,
    kinds: np.ndarray,
    radii: np.ndarray,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    k_nearest: int,
    k_static: int,
    entity_offset: int,
    static_offset: int,
    out: np.ndarray,
) -> None:
    """:func:`fill_neighbor_observations` on bounded measurements: robot i measured the
    entities ``entities[i]`` (S,) (sorted by index, itself among them, -1 for an empty slot) at
    ``measured[i]`` (S, 2); ``previous`` and ``previous_entities`` are the last step's. The
    entity one step earlier is the one with the same index in the last step's slots (the
    current position if it was not measured then). ``kinds`` and ``radii`` are (E,). Slots
    come out as the dense kernel's would for the same measured entities (nearest first, ties
    by index)."""
    n, slots = measured.shape[0], measured.shape[1]
    idx = np.empty(max(k_nearest, 1), dtype=np.int64)
    dist = np.empty(max(k_nearest, 1))
    sidx = np.empty(max(k_static, 1), dtype=np.int64)
    sdist = np.empty(max(k_static, 1))
    for i in range(n):
        own, prev_own = 0, 0
        for s in range(slots):
            if entities[i, s] == i:
                own = s
            if previous_entities[i, s] == i:
                prev_own = s
        ox, oy = measured[i, own, 0], measured[i, own, 1]
        count = 0
        if k_nearest > 0:
            for s in range(slots):
                if s == own or entities[i, s] < 0:
                    continue
                dx, dy = measured[i, s, 0] - ox, measured[i, s, 1] - oy
                count = _insert(idx, dist, count, k_nearest, s, dx * dx + dy * dy)
        px, py = previous[i, prev_own, 0], previous[i, prev_own, 1]
        for slot in range(count):
            s = idx[slot]
            j = entities[i, s]
            base = entity_offset + 7 * slot
            out[i, base] = measured[i, s, 0] - ox
            out[i, base + 1] = measured[i, s, 1] - oy
            earlier = _find_slot(previous_entities[i], j)
            if earlier >= 0:
                out[i, base + 2] = previous[i, earlier, 0] - px
                out[i, base + 3] = previous[i, earlier, 1] - py
            else:
                out[i, base + 2] = out[i, base]
                out[i, base + 3] = out[i, base + 1]
            out[i, base + 4] = kinds[j]
            out[i, base + 5] = radii[j]
            out[i, base + 6] = 1.0
        _fill_static_slots(
            i, ox, oy, edge_start, edge_end, k_static, static_offset, sidx, sdist, out
        )


@compiled
def slot_positions(positions: np.ndarray, entities: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """(N, S, 2) ``noise[t] + positions[entities[i, s]]`` for the t-th filled slot in row order
    (zeros in empty slots, ``entities`` -1); ``noise`` (T, 2) with T the filled slots, or (0, 2)
    for exact positions."""
    n, slots = entities.shape
    out = np.zeros((n, slots, 2))
    noisy = noise.shape[0] > 0
    t = 0
    for i in range(n):
        for s in range(slots):
            j = entities[i, s]
            if j < 0:
                continue
            if noisy:
                out[i, s, 0] = noise[t, 0] + positions[j, 0]
                out[i, s, 1] = noise[t, 1] + positions[j, 1]
            else:
                out[i, s, 0] = positions[j, 0]
                out[i, s, 1] = positions[j, 1]
            t += 1
    return out
