"""Compiled proximity kernels for the environment's step: contact gaps and nearest neighbours.

Pure functions on arrays (numba), used by the world's collision tracker and the env's
observation builder, where a few dozen small numpy calls per step would cost more than the
arithmetic. Distances in metres. Static geometry comes as flat edge arrays: edge ``s`` runs from
``edge_start[s]`` to ``edge_end[s]`` and belongs to polygon ``edge_owner[s]`` (edges of one
polygon are contiguous); ``solid[k]`` tells whether polygon k has an inside (K >= 3 vertices).
"""

from __future__ import annotations

import math

import numpy as np

from orca_env.core._jit import compiled, compiled_inline
from orca_env.core.neighbors import _insert_sorted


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
    for i in range(n):
        px, py = points[i, 0], points[i, 1]
        crossings = np.zeros(k, dtype=np.int64)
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
        clearance[i] = min(gaps[i, 0], gaps[i, 1], gaps[i, 2])
    return events, deep_events, gaps, clearance


@compiled_inline
def _insert(idx: np.ndarray, dist: np.ndarray, count: int, cap: int, j: int, d: float) -> int:
    """Keep the ``cap`` nearest: insert j at distance d unless the list is full of nearer ones."""
    if count == cap and d >= dist[count - 1]:
        return count
    return _insert_sorted(idx, dist, count, cap, j, d)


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
