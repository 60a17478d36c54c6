"""Plain numpy geometry on points, segments and polygons (metres)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


def point_segment_distance(
    points: ArrayLike, seg_start: ArrayLike, seg_end: ArrayLike
) -> NDArray[np.float64]:
    """Distance from each point to each segment.

    Args:
        points: (N, 2).
        seg_start, seg_end: (M, 2) segment end points.

    Returns:
        (N, M) distances.
    """
    p = np.asarray(points, dtype=np.float64)[:, None, :]
    a = np.asarray(seg_start, dtype=np.float64)[None, :, :]
    b = np.asarray(seg_end, dtype=np.float64)[None, :, :]
    ab = b - a
    length_sq = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(length_sq > 0, length_sq, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Whether each of the (N, 2) points lies strictly inside the (K >= 3, 2) polygon (even-odd)."""
    p = np.asarray(points, dtype=np.float64)
    poly = np.asarray(polygon, dtype=np.float64)
    x, y = p[:, 0:1], p[:, 1:2]
    x1, y1 = poly[:, 0][None, :], poly[:, 1][None, :]
    x2, y2 = np.roll(poly[:, 0], -1)[None, :], np.roll(poly[:, 1], -1)[None, :]
    straddles = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    crossings = straddles & (x < x_cross)
    return (crossings.sum(axis=1) % 2) == 1


def polygon_signed_distance(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.float64]:
    """Signed distance from each (N, 2) point to a polygon's boundary: negative inside.

    A 2-vertex polygon is a segment and has no inside.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    ends = np.roll(poly, -1, axis=0) if len(poly) > 2 else poly[1:]
    starts = poly if len(poly) > 2 else poly[:1]
    dist = point_segment_distance(points, starts, ends).min(axis=1)
    if len(poly) > 2:
        dist = np.where(points_in_polygon(points, poly), -dist, dist)
    return dist


def polygons_clearance(
    points: ArrayLike, polygons: Sequence[ArrayLike], chunk: int = 256
) -> NDArray[np.float64]:
    """Distance from each (N, 2) point to the nearest edge of any of the polygons, negated for a
    point strictly inside one (K >= 3, even-odd; a 2-vertex polygon is a segment with no inside).

    For a point outside every polygon this is the least :func:`polygon_signed_distance` over
    the polygons; inside one it is minus the distance to the nearest edge of any of them. All
    edges in one pass, ``chunk`` points at a time (memory ``chunk`` x edges).

    Returns:
        (N,) m; ``inf`` without polygons.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polys = [np.asarray(q, dtype=np.float64) for q in polygons]
    if not polys:
        return np.full(p.shape[0], np.inf)
    starts = np.concatenate([q if len(q) > 2 else q[:1] for q in polys])
    ends = np.concatenate([np.roll(q, -1, axis=0) if len(q) > 2 else q[1:] for q in polys])
    closed = np.concatenate([np.full(len(q) if len(q) > 2 else 1, len(q) > 2) for q in polys])
    sizes = [len(q) if len(q) > 2 else 1 for q in polys]
    first_edge = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    out = np.empty(p.shape[0])
    for s in range(0, p.shape[0], chunk):
        block = p[s : s + chunk]
        dist = point_segment_distance(block, starts, ends).min(axis=1)
        x, y = block[:, 0:1], block[:, 1:2]
        y1, y2 = starts[None, :, 1], ends[None, :, 1]
        straddles = ((y1 > y) != (y2 > y)) & closed[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = starts[None, :, 0] + (y - y1) * (ends[None, :, 0] - starts[None, :, 0]) / (
                y2 - y1
            )
        crossings = straddles & (x < x_cross)
        counts = np.add.reduceat(crossings.astype(np.int64), first_edge, axis=1)
        inside = (counts % 2 == 1).any(axis=1)
        out[s : s + chunk] = np.where(inside, -dist, dist)
    return out
