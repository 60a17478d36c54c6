"""Plain numpy geometry on points, segments and polygons (metres)."""

from __future__ import annotations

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
