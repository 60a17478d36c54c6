"""Compiled 2-D lidar: the range of every beam of every robot to the first thing it meets.

A beam is a ray from a robot's centre. It meets the static edges (segments of the obstacle
polygons, walked on the obstacle tree of :class:`~orca_env.core.obstacles.PreparedObstacles`)
and the discs of the other robots and of the dynamic obstacles. Its range is the smallest
t >= 0 with origin + t * direction on an edge or in a disc (closed sets: an origin inside a
disc, or exactly on an edge, reads 0), and ``max_range`` where it meets nothing closer. A robot
never sees itself.

Beam layout (:func:`beam_offsets`): B beams over a field of view ``fov`` (rad) centred on the
robot's heading, beam k at ``heading - fov / 2 + (k + 0.5) * fov / B``: the centres of B equal
sectors, counter-clockwise, so a full circle (``fov`` = 2 pi) has no beam twice.

Cost per robot: one pass over the other discs and over the tree's edges near it (subtrees
whose bounding box is out of range are skipped); each disc or edge in range is tested only
against the beams of its angular window, so a robot pays for what is near it, not for B times
everything. Pure functions on arrays, batched over a leading copy axis; no random numbers (the
range noise is the environment's).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_inline, compiled_leaf

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
ANGLE_TOLERANCE = 1e-6
"""rad: the most :func:`approx_atan2` may be off (its error is below 3e-7); the beam windows are
widened by it, so no beam is missed (which beams hit and their ranges are computed exactly)."""
_ATAN_COEFFICIENTS = (
    0.9999961115422411,
    -0.3331736800615432,
    0.19807815022831543,
    -0.13233339801992777,
    0.07962362765070152,
    -0.033604179955574714,
    0.006811779377373692,
)
"""atan(a) ~ a * P(a^2) on [0, 1], P's coefficients from the constant term up (a least-squares
fit for the smallest largest error)."""


def beam_offsets(beams: int, fov: float) -> NDArray[np.float64]:
    """(B,) rad, each beam's angle from the heading (module docstring: sector centres)."""
    return -0.5 * fov + (np.arange(beams, dtype=np.float64) + 0.5) * (fov / beams)


@compiled_inline
def approx_atan2(y: float, x: float) -> float:
    """``math.atan2(y, x)`` within :data:`ANGLE_TOLERANCE` rad, for (x, y) != (0, 0), at a
    fraction of its cost: the direction angles only choose which beams to test."""
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    a = ax / ay if swap else ay / ax
    s = a * a
    c = _ATAN_COEFFICIENTS
    angle = a * (c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * (c[5] + s * c[6]))))))
    if swap:
        angle = HALF_PI - angle
    if x < 0.0:
        angle = math.pi - angle
    return -angle if y < 0.0 else angle


@compiled_inline
def _box_in_range(bounds: np.ndarray, node: int, px: float, py: float, range_sq: float) -> bool:
    """Whether the subtree's bounding box comes within sqrt(range_sq) of (px, py)."""
    bx = max(bounds[node, 0] - px, px - bounds[node, 2], 0.0)
    by = max(bounds[node, 1] - py, py - bounds[node, 3], 0.0)
    return bx * bx + by * by <= range_sq


@compiled_inline
def _window(
    arc_start: float, arc_width: float, fov_start: float, delta: float, beams: int
) -> tuple[int, int, int, int]:
    """The beams whose angles may lie in the arc [arc_start, arc_start + arc_width] (rad, width
    at most pi): (first, last) of the arc at its place in [fov_start, fov_start + 2 pi), and
    (first, last) of its part past a full turn (empty, last < first, unless it wraps), clipped
    to [0, B - 1]. Rounded outward (floor, ceil): with rounding errors far below a beam's
    spacing this keeps every beam of the arc."""
    rel = arc_start - fov_start
    rel -= TWO_PI * math.floor(rel / TWO_PI)
    top = beams - 1.0
    first = max(math.floor(rel / delta - 0.5), 0.0)
    last = min(math.ceil((rel + arc_width) / delta - 0.5), top)
    wrap = rel + arc_width - TWO_PI  # the end of the arc measured from fov_start again
    last_wrapped = -1.0
    if wrap > -delta:
        last_wrapped = min(math.ceil(wrap / delta - 0.5), top)
    return int(first), int(last), 0, int(last_wrapped)


@compiled_inline
def disc_hit(ox: float, oy: float, ux: float, uy: float, cx: float, cy: float, r: float) -> float:
    """Range along the unit direction (ux, uy) from (ox, oy) to the disc (c, r), m; inf when
    the ray misses it. The origin must lie outside the disc."""
    wx, wy = cx - ox, cy - oy
    b = wx * ux + wy * uy
    if b <= 0.0:
        return math.inf
    c2 = wx * wx + wy * wy - r * r
    disc = b * b - c2
    if disc < 0.0:
        return math.inf
    return c2 / (b + math.sqrt(disc))  # b - sqrt(disc), without the cancellation


@compiled_inline
def segment_hit(
    ox: float, oy: float, ux: float, uy: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Range along the unit direction (ux, uy) from (ox, oy) to the segment a-b, m; inf when
    the ray misses it (a collinear segment ahead is met at its nearer end)."""
    ex, ey = bx - ax, by - ay
    wx, wy = ax - ox, ay - oy
    denom = ux * ey - uy * ex
    if denom == 0.0:
        if wx * uy - wy * ux != 0.0:
            return math.inf
        ta = wx * ux + wy * uy
        tb = (bx - ox) * ux + (by - oy) * uy
        if ta * tb <= 0.0:
            return 0.0
        return min(ta, tb) if ta > 0.0 else math.inf
    t = (wx * ey - wy * ex) / denom
    s = (wx * uy - wy * ux) / denom
    if t >= 0.0 and 0.0 <= s <= 1.0:
        return t
    return math.inf


@compiled_leaf
def cast_beams(
    origins: np.ndarray,
    headings: np.ndarray,
    entity_positions: np.ndarray,
    entity_radii: np.ndarray,
    beam_cos: np.ndarray,
    beam_sin: np.ndarray,
    fov: float,
    max_range: float,
    points: np.ndarray,
    next_vertex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    stack: np.ndarray,
    directions: np.ndarray,
    ranges: np.ndarray,
    heading_vectors: np.ndarray,
) -> None:
    """Fill ``ranges`` (C, N, B) with every beam's range, m (``max_range`` where it meets
    nothing nearer), and ``heading_vectors`` (C, N, 2) with (cos, sin) of each heading.

    Args:
        origins: (C, N, 2) m, the robots' true centres, copy by copy.
        headings: (C, N) rad, the direction each robot's field of view is centred on.
        entity_positions: (C, E, 2) m, robots first (entity i is robot i), then the dynamic
            obstacles.
        entity_radii: (E,) m.
        beam_cos: (B,) the cosines of :func:`beam_offsets`.
        beam_sin: (B,) their sines.
        fov: rad, in (0, 2 pi].
        max_range: m, > 0.
        points: the static edges' vertices (:class:`PreparedObstacles`).
        next_vertex: each vertex's successor.
        tree_vertex: the obstacle tree's vertex per node.
        tree_left: its left child per node.
        tree_right: its right child per node.
        tree_bounds: its bounding box per node.
        stack: int64 scratch of at least ``len(tree_vertex) + 1`` entries.
        directions: (B, 2) float64 scratch (one robot's beam directions).
        ranges: the output ranges.
        heading_vectors: the output heading vectors.
    """
    copies, n, beams = ranges.shape
    ent = entity_positions.shape[1]
    delta = fov / beams
    range_sq = max_range * max_range
    has_tree = tree_vertex.shape[0] > 0
    for c in range(copies):
        for i in range(n):
            ox, oy = origins[c, i, 0], origins[c, i, 1]
            h = headings[c, i]
            ch, sh = math.cos(h), math.sin(h)
            heading_vectors[c, i, 0], heading_vectors[c, i, 1] = ch, sh
            fov_start = h - 0.5 * fov
            for k in range(beams):
                ranges[c, i, k] = max_range
                directions[k, 0] = ch * beam_cos[k] - sh * beam_sin[k]
                directions[k, 1] = sh * beam_cos[k] + ch * beam_sin[k]
            for j in range(ent):
                if j == i:
                    continue
                cx, cy = entity_positions[c, j, 0], entity_positions[c, j, 1]
                r = entity_radii[j]
                dx, dy = cx - ox, cy - oy
                d2 = dx * dx + dy * dy
                if d2 <= r * r:
                    for k in range(beams):
                        ranges[c, i, k] = 0.0
                    continue
                if d2 >= (max_range + r) * (max_range + r):
                    continue
                # Half the angle the disc spans, asin(r / d), bounded above by its tangent.
                half = min(r / math.sqrt(d2 - r * r), HALF_PI) + ANGLE_TOLERANCE
                arc_start = approx_atan2(dy, dx) - half
                f0, l0, f1, l1 = _window(arc_start, 2.0 * half, fov_start, delta, beams)
                for first, last in ((f0, l0), (f1, l1)):
                    for k in range(first, last + 1):
                        t = disc_hit(ox, oy, directions[k, 0], directions[k, 1], cx, cy, r)
                        if t < ranges[c, i, k]:
                            ranges[c, i, k] = t
            if not has_tree or not _box_in_range(tree_bounds, 0, ox, oy, range_sq):
                continue
            stack[0] = 0
            top = 1
            while top > 0:
                top -= 1
                node = stack[top]
                for child in (tree_left[node], tree_right[node]):
                    if child >= 0 and _box_in_range(tree_bounds, child, ox, oy, range_sq):
                        stack[top] = child
                        top += 1
                v = tree_vertex[node]
                ax, ay = points[v, 0], points[v, 1]
                w = next_vertex[v]
                bx, by = points[w, 0], points[w, 1]
                ex, ey = bx - ax, by - ay
                length_sq = ex * ex + ey * ey
                if length_sq == 0.0:
                    continue
                s = ((ox - ax) * ex + (oy - ay) * ey) / length_sq
                s = min(max(s, 0.0), 1.0)
                qx, qy = ax + s * ex - ox, ay + s * ey - oy
                gap_sq = qx * qx + qy * qy
                if gap_sq >= range_sq:
                    continue
                if gap_sq == 0.0:
                    for k in range(beams):
                        ranges[c, i, k] = 0.0
                    continue
                angle_a = approx_atan2(ay - oy, ax - ox)
                width = approx_atan2(by - oy, bx - ox) - angle_a
                width -= TWO_PI * math.floor((width + math.pi) / TWO_PI)  # into [-pi, pi)
                arc_start = angle_a
                if width < 0.0:
                    arc_start, width = angle_a + width, -width
                if width > math.pi - 4.0 * ANGLE_TOLERANCE:
                    # Nearly on the segment's line between its ends: which side the arc lies
                    # on is within the angles' error, so every beam is tested.
                    f0, l0, f1, l1 = 0, beams - 1, 0, -1
                else:
                    arc_start -= ANGLE_TOLERANCE
                    width += 2.0 * ANGLE_TOLERANCE
                    f0, l0, f1, l1 = _window(arc_start, width, fov_start, delta, beams)
                for first, last in ((f0, l0), (f1, l1)):
                    for k in range(first, last + 1):
                        ux, uy = directions[k, 0], directions[k, 1]
                        t = segment_hit(ox, oy, ux, uy, ax, ay, bx, by)
                        if t < ranges[c, i, k]:
                            ranges[c, i, k] = t


@compiled_leaf
def follow_velocity(velocities: np.ndarray, headings: np.ndarray) -> None:
    """In place: each of the (R,) ``headings`` (rad) becomes the direction of its (R, 2)
    velocity (m/s), and stays as it was while that velocity is zero."""
    for i in range(headings.shape[0]):
        vx, vy = velocities[i, 0], velocities[i, 1]
        if vx != 0.0 or vy != 0.0:
            headings[i] = math.atan2(vy, vx)


@compiled_leaf
def add_range_noise(ranges: np.ndarray, normals: np.ndarray, std: float, max_range: float) -> None:
    """In place: each of the (N, B) ``ranges`` (m) below ``max_range`` (a beam that met
    something), in robot then beam order, becomes itself plus the next of the ``normals``
    times ``std`` (m), clipped to [0, ``max_range``]; the others stay at ``max_range``."""
    j = 0
    for i in range(ranges.shape[0]):
        for k in range(ranges.shape[1]):
            value = ranges[i, k]
            if value < max_range:
                noisy = normals[j] * std + value
                j += 1
                ranges[i, k] = min(max(noisy, 0.0), max_range)
