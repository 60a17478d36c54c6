"""The compiled lidar against a brute-force numpy reference, and against known geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from orca_env.core.lidar import ANGLE_TOLERANCE, approx_atan2, beam_offsets
from orca_env.core.obstacles import prepare_obstacles
from orca_env.world.collisions import StaticMap
from orca_env.world.lidar import Lidar, LidarSpec


def brute_force_ranges(
    origins: NDArray[np.float64],
    headings: NDArray[np.float64],
    entities: NDArray[np.float64],
    radii: NDArray[np.float64],
    starts: NDArray[np.float64],
    ends: NDArray[np.float64],
    beams: int,
    fov: float,
    max_range: float,
) -> NDArray[np.float64]:
    """(N, B) m: every beam against every segment and every other disc, in numpy (the first
    point of the ray on a segment or in a closed disc, ``max_range`` beyond)."""
    n = origins.shape[0]
    angles = headings[:, None] + beam_offsets(beams, fov)[None, :]  # (N, B)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (N, B, 2)
    o = origins[:, None, None, :]  # (N, 1, 1, 2)
    best = np.full((n, beams), max_range)
    if len(starts):
        a, e = starts[None, None], (ends - starts)[None, None]  # (1, 1, S, 2)
        w = a - o
        uu = u[:, :, None, :]
        denom = uu[..., 0] * e[..., 1] - uu[..., 1] * e[..., 0]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom
            s = (w[..., 0] * uu[..., 1] - w[..., 1] * uu[..., 0]) / denom
        hit = (denom != 0) & (t >= 0) & (s >= 0) & (s <= 1)
        best = np.minimum(best, np.where(hit, t, np.inf).min(axis=2))
    w = entities[None, None, :, :] - o  # (N, 1, E, 2)
    b = (w * u[:, :, None, :]).sum(-1)  # (N, B, E)
    c2 = (w * w).sum(-1) - radii**2  # (N, 1, E)
    disc = b * b - c2
    with np.errstate(invalid="ignore"):
        t = c2 / (b + np.sqrt(disc))
    hit = (b > 0) & (disc >= 0)
    t = np.where(hit, t, np.inf)
    t = np.where(c2 <= 0, 0.0, t)  # the origin inside the disc
    t[np.arange(n), :, np.arange(n)] = np.inf  # a robot does not see itself
    return np.minimum(best, t.min(axis=2))


def segment_gaps(points: NDArray[np.float64], starts: NDArray, ends: NDArray) -> NDArray:
    """(N, S) m, each point's distance to each segment."""
    e = ends - starts
    w = points[:, None] - starts[None]
    s = np.clip((w * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    return np.linalg.norm(w - s[..., None] * e, axis=-1)


def closest_graze(
    origins: NDArray, headings: NDArray, beams: int, fov: float, points: NDArray, discs: NDArray,
    radii: NDArray,
) -> float:  # fmt: skip
    """m: how near any beam comes to passing exactly through a segment end (``points``) or to
    touching a disc's rim, ahead of the robot (where rounding decides hit or miss)."""
    angles = headings[:, None] + beam_offsets(beams, fov)[None, :]
    u = np.stack([np.cos(angles), np.sin(angles)], axis=-1)[:, :, None, :]  # (N, B, 1, 2)
    nearest = np.inf
    for targets, widths in ((points, np.zeros(len(points))), (discs, radii)):
        if not len(targets):
            continue
        w = targets[None, None] - origins[:, None, None, :]  # (N, 1, P, 2)
        ahead = (w * u).sum(-1) > 0
        side = np.abs(w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0])
        miss = np.abs(side - widths)
        nearest = min(nearest, float(np.where(ahead, miss, np.inf).min(initial=np.inf)))
    return nearest


def cast(
    lidar: Lidar, origins: NDArray, headings: NDArray, entities: NDArray, radii: NDArray
) -> NDArray[np.float64]:
    ranges, vectors = lidar.true_ranges(origins[None], headings[None], entities[None], radii)
    np.testing.assert_allclose(vectors[0], np.stack([np.cos(headings), np.sin(headings)], -1))
    return ranges[0]


coordinate = st.floats(-6.0, 6.0, allow_nan=False)
point = st.tuples(coordinate, coordinate)


@settings(max_examples=200, deadline=None)
@given(
    robots=st.lists(point, min_size=1, max_size=5),
    headings=st.lists(st.floats(-10.0, 10.0), min_size=5, max_size=5),
    others=st.lists(st.tuples(coordinate, coordinate, st.floats(0.05, 1.5)), max_size=5),
    segments=st.lists(st.tuples(point, point), max_size=6),
    boxes=st.lists(st.tuples(point, st.floats(0.05, 3.0), st.floats(0.05, 3.0)), max_size=3),
    beams=st.integers(1, 90),
    fov=st.floats(0.01, 2.0 * math.pi),
    max_range=st.floats(0.1, 12.0),
)
def test_ranges_match_brute_force(
    robots: list, headings: list, others: list, segments: list, boxes: list, beams: int,
    fov: float, max_range: float,
) -> None:  # fmt: skip
    """Random segments, boxes (closed polygons, walked on the obstacle tree) and discs, robots
    anywhere outside them, any beam count, field of view and range."""
    segs = [np.array(s, dtype=np.float64) for s in segments]
    segs = [s for s in segs if np.linalg.norm(s[1] - s[0]) > 1e-3]
    for (x, y), w, h in boxes:
        segs.append(np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]]))
    origins = np.array(robots, dtype=np.float64)
    n = len(origins)
    discs = np.array([o[:2] for o in others], dtype=np.float64).reshape(-1, 2)
    entities = np.concatenate([origins, discs])
    radii = np.concatenate([np.full(n, 0.2), [o[2] for o in others]])
    # Away from the degenerate cases (an origin on an edge or on a disc's rim).
    gaps = np.abs(np.linalg.norm(entities[None] - origins[:, None], axis=-1) - radii[None])
    gaps[np.arange(n), np.arange(n)] = np.inf
    assume(gaps.min(initial=np.inf) > 1e-6)
    static = StaticMap(segs)
    if segs:
        assume(segment_gaps(origins, static.starts, static.ends).min() > 1e-6)
    heading = np.array(headings[:n], dtype=np.float64)
    ends = np.concatenate([static.starts, static.ends]) if segs else np.zeros((0, 2))
    others_of = np.ones(len(entities), dtype=bool)
    if n == 1:
        others_of[0] = False  # a lone robot's own disc is never seen
    graze = closest_graze(origins, heading, beams, fov, ends, entities[others_of], radii[others_of])
    assume(graze > 1e-9)
    lidar = Lidar(LidarSpec(beams, max_range, fov, 0.0), prepare_obstacles(segs))
    got = cast(lidar, origins, heading, entities, radii)
    want = brute_force_ranges(
        origins, heading, entities, radii, static.starts, static.ends, beams, fov, max_range
    )
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_a_wall_and_a_disc_at_known_distances() -> None:
    """A wall x = 2 (y up to 1.5) and a disc of radius 1 at (0, 3): a beam at angle a from
    the x axis reads 2 / cos a on the wall, the disc's near side along it, the max range where
    it meets nothing; the robot itself is unseen."""
    wall = np.array([[2.0, -10.0], [2.0, 1.5]])
    lidar = Lidar(LidarSpec(4, 5.0, math.pi / 2, 0.0), prepare_obstacles([wall]))
    origins = np.zeros((1, 2))
    entities = np.array([[0.0, 0.0], [0.0, 3.0]])
    radii = np.array([0.3, 1.0])
    offsets = np.array([-3, -1, 1, 3]) * math.pi / 16
    np.testing.assert_allclose(lidar.offsets, offsets)
    ahead = cast(lidar, origins, np.array([0.0]), entities, radii)[0]
    np.testing.assert_allclose(ahead, 2.0 / np.cos(offsets), rtol=1e-14)
    up = cast(lidar, origins, np.array([math.pi / 2]), entities, radii)[0]
    d, r = 3.0, 1.0
    inner = np.abs(offsets) < math.asin(r / d)
    assert inner.sum() == 2
    near = d * np.cos(offsets[inner]) - np.sqrt(r**2 - (d * np.sin(offsets[inner])) ** 2)
    np.testing.assert_allclose(up[inner], near, rtol=1e-12)
    np.testing.assert_array_equal(up[~inner], 5.0)
    behind = cast(lidar, origins, np.array([math.pi]), entities, radii)[0]
    np.testing.assert_array_equal(behind, 5.0)  # nothing within the fov behind it


def test_max_range_clips_and_an_origin_inside_a_disc_reads_zero() -> None:
    wall = np.array([[6.0, -10.0], [6.0, 10.0]])
    lidar = Lidar(LidarSpec(8, 5.0, 2 * math.pi, 0.0), prepare_obstacles([wall]))
    alone = cast(lidar, np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)), np.array([0.2]))
    np.testing.assert_array_equal(alone, 5.0)
    overlapping = np.array([[0.0, 0.0], [0.1, 0.0]])
    ranges = cast(lidar, overlapping, np.zeros(2), overlapping, np.array([0.2, 0.2]))
    np.testing.assert_array_equal(ranges, 0.0)


def test_a_square_room_from_its_centre() -> None:
    """Inside a closed 4 m square polygon, the full circle of beams meets the walls at 2 /
    max(|cos|, |sin|)."""
    room = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    lidar = Lidar(LidarSpec(360, 10.0, 2 * math.pi, 0.0), prepare_obstacles([room]))
    heading = 0.3
    got = cast(lidar, np.zeros((1, 2)), np.array([heading]), np.zeros((1, 2)), np.array([0.2]))
    angles = heading + lidar.offsets
    want = 2.0 / np.maximum(np.abs(np.cos(angles)), np.abs(np.sin(angles)))
    np.testing.assert_allclose(got[0], want, rtol=1e-12)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("beams", 0, "lidar_beams"),
        ("beams", -3, "lidar_beams"),
        ("beams", 2.0, "lidar_beams"),
        ("beams", True, "lidar_beams"),
        ("max_range", 0.0, "lidar_range"),
        ("max_range", -1.0, "lidar_range"),
        ("max_range", math.inf, "lidar_range"),
        ("max_range", math.nan, "lidar_range"),
        ("fov", 0.0, "lidar_fov"),
        ("fov", 7.0, "lidar_fov"),
        ("fov", math.nan, "lidar_fov"),
        ("noise", -0.01, "lidar_noise"),
        ("noise", math.nan, "lidar_noise"),
        ("noise", "1", "lidar_noise"),
    ],
)
def test_bad_settings_name_the_option(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LidarSpec(**{field: value})  # type: ignore[arg-type]


def test_the_approximate_angle_is_within_its_tolerance() -> None:
    """Over random directions at every scale, the axes and the diagonals (either sign)."""
    rng = np.random.default_rng(0)
    points = rng.normal(size=(200_000, 2)) * 10.0 ** rng.uniform(-6, 6, (200_000, 1))
    special = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1), (-0.0, -1)]
    points = np.concatenate([points, np.array(special, dtype=np.float64)])
    errors = [abs(approx_atan2(y, x) - math.atan2(y, x)) for x, y in points]
    assert max(errors) < 0.5 * ANGLE_TOLERANCE


def test_a_robot_all_but_on_a_long_wall_sees_it() -> None:
    """1e-8 m beside a 28 m diagonal wall the wall spans pi less 1e-9 rad, below the error of
    the angles that choose the beams: every beam toward it still meets it."""
    along, normal = np.array([1.0, 1.0]) / math.sqrt(2), np.array([-1.0, 1.0]) / math.sqrt(2)
    gap = 1e-8
    wall = np.array([-14.0 * along + gap * normal, 14.0 * along + gap * normal])
    lidar = Lidar(LidarSpec(64, 5.0, 2 * math.pi, 0.0), prepare_obstacles([wall]))
    got = cast(lidar, np.zeros((1, 2)), np.array([0.3]), np.zeros((1, 2)), np.array([0.2]))[0]
    angles = 0.3 + lidar.offsets
    toward = np.cos(angles) * normal[0] + np.sin(angles) * normal[1]  # > 0: facing the wall
    np.testing.assert_allclose(got[toward > 0], gap / toward[toward > 0], rtol=1e-6)
    np.testing.assert_array_equal(got[toward < 0], 5.0)
