"""Robot layouts: pure functions that place starts (and goals where the layout implies them).

Every position is in metres, every array is float64 of shape (N, 2). Nothing here keeps state;
the only randomness is the generator passed to :func:`random_starts_goals`, which the world calls
with the episode's ``np_random`` at every reset of a ``random_layout`` scene
(:func:`random_scene_layout`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orca_env.core.proximity import FlatEdges, edges_clearance, flat_edges, segments_clear
from orca_env.scenes.spec import FreeRegion

if TYPE_CHECKING:
    from orca_env.scenes.spec import DynamicObstacleSpec, Scene

HEX_PACKING_DENSITY = math.pi / (2.0 * math.sqrt(3.0))
"""Densest packing of equal discs in the plane (about 0.9069): no layout can be denser."""


def ring(
    n: int, radius: float, center: ArrayLike = (0.0, 0.0), start_angle: float = 0.0
) -> NDArray[np.float64]:
    """``n`` points evenly on a circle, counter-clockwise from ``start_angle``.

    Args:
        n: number of points (> 0).
        radius: circle radius, m (> 0).
        center: (2,) circle centre, m.
        start_angle: angle of point 0 from the +x axis, rad.

    Returns:
        (n, 2) positions, m.
    """
    _check_count(n, "n")
    if not radius > 0.0:
        raise ValueError(f"ring: radius must be > 0, got {radius}")
    angles = start_angle + 2.0 * math.pi * np.arange(n) / n
    c = _point(center, "center")
    return c + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def antipodes(points: ArrayLike, center: ArrayLike = (0.0, 0.0)) -> NDArray[np.float64]:
    """Each point reflected through ``center`` (m): the goals of a circle swap."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return 2.0 * _point(center, "center") - p


def grid(
    rows: int, cols: int, spacing: ArrayLike, center: ArrayLike = (0.0, 0.0)
) -> NDArray[np.float64]:
    """A ``rows`` x ``cols`` grid centred on ``center``, row-major (x varies fastest).

    Args:
        rows: number of rows (along y).
        cols: number of columns (along x).
        spacing: (2,) ``(dx, dy)`` distance between neighbouring columns and rows, m.
        center: (2,) centre of the grid, m.

    Returns:
        (rows * cols, 2) positions, m; row 0 has the smallest y.
    """
    _check_count(rows, "rows")
    _check_count(cols, "cols")
    d = _point(spacing, "spacing")
    xs = (np.arange(cols) - (cols - 1) / 2.0) * d[0]
    ys = (np.arange(rows) - (rows - 1) / 2.0) * d[1]
    gx, gy = np.meshgrid(xs, ys)
    return _point(center, "center") + np.column_stack([gx.ravel(), gy.ravel()])


@dataclass(frozen=True)
class Group:
    """A block of robots that travels together from ``start`` towards ``goal``.

    Attributes:
        start: (2,) centre of the front row (the row nearest the goal), m.
        goal: (2,) centre of the goal block's near row (the one nearest the start), m.
        spacing: distance between neighbours within a row and between rows, m.
        row_length: robots per row; rows stack behind the front row, perpendicular to the
            heading ``goal - start``.
    """

    start: tuple[float, float]
    goal: tuple[float, float]
    spacing: float
    row_length: int


def split_count(total: int, parts: int) -> list[int]:
    """``total`` split into ``parts`` near-equal counts, the first ones taking the remainder."""
    _check_count(total, "total")
    _check_count(parts, "parts")
    base, extra = divmod(total, parts)
    return [base + (1 if k < extra else 0) for k in range(parts)]


def group(n: int, spec: Group) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Starts and goals of one :class:`Group` of ``n`` robots.

    The goal block is the start block moved forward so that its near row lies on ``goal``;
    the front row goes to the far goal row and every robot travels the same distance,
    ``|goal - start| + (rows - 1) * spacing`` m, so nobody has to pass a robot that has
    already stopped. A last, incomplete row is centred.

    Returns:
        ``(starts, goals)``, each (n, 2), m.
    """
    _check_count(n, "n")
    _check_count(spec.row_length, "row_length")
    if not spec.spacing > 0.0:
        raise ValueError(f"group: spacing must be > 0, got {spec.spacing}")
    start = _point(spec.start, "start")
    goal = _point(spec.goal, "goal")
    travel = goal - start
    length = float(np.hypot(*travel))
    if length == 0.0:
        raise ValueError("group: start and goal must differ")
    heading = travel / length
    left = np.array([-heading[1], heading[0]])
    rows = math.ceil(n / spec.row_length)
    starts = np.empty((n, 2))
    goals = np.empty((n, 2))
    for k in range(rows):
        first = k * spec.row_length
        m = min(spec.row_length, n - first)
        offsets = (np.arange(m) - (m - 1) / 2.0) * spec.spacing
        lateral = offsets[:, None] * left
        starts[first : first + m] = start - k * spec.spacing * heading + lateral
        goals[first : first + m] = goal + (rows - 1 - k) * spec.spacing * heading + lateral
    return starts, goals


def groups(total: int, specs: Sequence[Group]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``total`` robots split evenly over ``specs`` (see :func:`split_count` and :func:`group`).

    Returns:
        ``(starts, goals)``, each (total, 2), m, group by group.
    """
    if not specs:
        raise ValueError("groups: at least one group is needed")
    parts = [group(n, s) for n, s in zip(split_count(total, len(specs)), specs, strict=True) if n]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def scale_area(area: ArrayLike, factor: float) -> NDArray[np.float64]:
    """``(x_min, y_min, x_max, y_max)`` (m) scaled about its centre by ``factor`` per side."""
    a = np.asarray(area, dtype=np.float64)
    c = 0.5 * (a[:2] + a[2:])
    half = 0.5 * (a[2:] - a[:2]) * factor
    return np.concatenate([c - half, c + half])


def random_starts_goals(
    rng: np.random.Generator,
    n: int,
    area: ArrayLike,
    radius: float,
    min_gap: float,
    obstacles: Sequence[ArrayLike] = (),
    max_attempts: int = 50,
    region: FreeRegion | None = None,
    keep_clear: Sequence[tuple[ArrayLike, float]] = (),
    line_of_sight: bool = False,
    goals_keep_off: Sequence[tuple[ArrayLike, float]] = (),
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Draw ``n`` non-overlapping starts and ``n`` non-overlapping goals inside ``area``.

    Rejection sampling: uniform candidates for the disc centres (kept ``radius`` inside the
    area's walls and ``radius + min_gap`` clear of every obstacle), accepted when at least
    ``2 * radius + min_gap`` from every centre accepted before. A set that jams (no room left
    for the next disc within ``100 * n + 200`` candidates) is drawn again from scratch, up to
    ``max_attempts`` times. Starts are drawn first, then goals, from the same generator, so a
    generator state gives one layout. With a ``region`` (a map's reachable free cells) the
    candidates are uniform over the region's cells instead (those inside ``area``), and the
    density is judged against the region's area.

    Args:
        rng: the episode's generator.
        n: number of robots.
        area: (4,) ``(x_min, y_min, x_max, y_max)``, m.
        radius: robot radius, m.
        min_gap: free space between two discs, and between a disc and an obstacle, m (>= 0):
            the clearance.
        obstacles: counter-clockwise polygons (K, 2), m, to keep clear of.
        max_attempts: fresh starts per set before giving up.
        region: where to draw (None: anywhere in ``area``).
        keep_clear: discs ``(centre (2,) m, radius m)`` the starts keep ``radius + min_gap``
            clear of (the dynamic obstacles' starts).
        line_of_sight: each robot's goal is drawn where the straight path from its start
            keeps the robot's disc clear of every obstacle edge (the segment at least
            ``radius`` from every edge), so that no obstacle stands between start and goal;
            the goals are then drawn one robot at a time, with ``1000 * n + 200`` candidates.
        goals_keep_off: paths ``(points (P, 2) m, radius m)``, each a polyline through its
            points, that the goals keep ``radius + min_gap`` (plus their own radius) off: the
            lanes of the dynamic obstacles, so that no robot parks in one.

    Raises:
        ValueError: when the density is impossible (denser than the hexagonal packing, or the
            area narrower than one robot, or a region with no cell) or the budget runs out,
            saying what to relax.
    """
    _check_count(n, "n")
    a = np.asarray(area, dtype=np.float64).reshape(-1)
    if a.shape != (4,) or not np.isfinite(a).all() or not (a[0] < a[2] and a[1] < a[3]):
        raise ValueError(f"random_starts_goals: area must be (x_min, y_min, x_max, y_max), got {a}")
    if not radius > 0.0 or not min_gap >= 0.0:
        raise ValueError(
            f"random_starts_goals: need radius > 0 and min_gap >= 0, got {radius}, {min_gap}"
        )
    lo = a[:2] + radius
    hi = a[2:] - radius
    diameter = 2.0 * radius + min_gap
    span = hi - lo
    where = f"the area {a.tolist()} m"
    room = float(np.prod(np.maximum(span, 0.0) + diameter))
    if region is not None:
        if region.centers.shape[0] == 0:
            raise ValueError(
                "random_starts_goals: the map has no free space where a robot fits (no free "
                f"cell is radius {radius:g} m + half a cell from the blocked ones); use smaller "
                "robots or another map"
            )
        where = f"the map's free space where a robot fits ({region.area:.4g} m^2)"
        room = region.area
    fraction = n * math.pi * diameter**2 / 4.0 / room if room > 0.0 else math.inf
    what = f"{n} robots of radius {radius:g} m with a gap of {min_gap:g} m in {where}"
    advice = "use fewer robots, a larger area or a smaller min_gap"
    if region is not None:
        advice = "use fewer or smaller robots, or a smaller clearance (min_gap)"
    if (span < 0.0).any() or fraction > HEX_PACKING_DENSITY:
        raise ValueError(
            f"random_starts_goals: impossible density: {what} (discs of {diameter:g} m would cover "
            f"{fraction:.2f} of it, above the densest packing {HEX_PACKING_DENSITY:.3f}); {advice}"
        )
    budget = 100 * n + 200
    polys = [np.asarray(p, dtype=np.float64) for p in obstacles]
    edges = flat_edges(polys)
    propose = _uniform(lo, hi) if region is None else _in_region(region, lo, hi)
    discs = [_path(np.reshape(c, (1, 2)), float(r) + radius + min_gap) for c, r in keep_clear]
    lanes = [_path(np.reshape(p, (-1, 2)), float(r) + radius + min_gap) for p, r in goals_keep_off]
    sets: list[NDArray[np.float64]] = []
    for label in ("starts", "goals"):
        drawn = None
        sight = None
        if label == "goals" and line_of_sight and edges[3].shape[0]:
            sight = _Sight(sets[0], edges[0], edges[1], radius)
            budget = 1000 * n + 200
        for _ in range(max_attempts):
            drawn = _draw(
                rng,
                n,
                propose,
                diameter,
                edges,
                radius + min_gap,
                budget,
                discs if label == "starts" else lanes,
                sight,
            )
            if drawn is not None:
                break
        if drawn is None:
            raise ValueError(
                f"random_starts_goals: could not place the {label} of {what} in {max_attempts} "
                f"attempts of {budget} draws (discs cover {fraction:.2f} of the area); {advice}"
            )
        sets.append(drawn)
    return sets[0], sets[1]


def random_scene_layout(
    scene: Scene, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Starts and goals of a ``random_layout`` scene for one episode (call at every reset).

    Uses the scene's robot count, ``random_area``, ``radius``, ``random_min_gap`` and static
    obstacles. Returns ``(starts, goals)``, each (N, 2), m.
    """
    if not scene.random_layout or scene.random_area is None:
        raise ValueError(f"scene {scene.id!r} has no random layout")
    return random_starts_goals(
        rng,
        scene.num_robots,
        scene.random_area,
        scene.radius,
        scene.random_min_gap,
        scene.obstacles,
        region=scene.random_region,
        line_of_sight=scene.random_line_of_sight,
        keep_clear=starts_keep_off(scene.dynamic_obstacles),
        goals_keep_off=goals_keep_off(scene.dynamic_obstacles),
    )


def starts_keep_off(movers: Sequence[DynamicObstacleSpec]) -> list[tuple[ArrayLike, float]]:
    """The ``keep_clear`` of :func:`random_starts_goals`: the dynamic obstacles' start discs."""
    return [(d.start, d.radius) for d in movers]


def goals_keep_off(movers: Sequence[DynamicObstacleSpec]) -> list[tuple[ArrayLike, float]]:
    """The ``goals_keep_off`` of :func:`random_starts_goals`: the dynamic obstacles' lanes."""
    return [(lane, d.radius) for d in movers for lane in _lane(d)]


def _lane(mover: DynamicObstacleSpec) -> list[NDArray[np.float64]]:
    """The path a dynamic obstacle that follows points drives, as polylines (m): from its start
    through its ``points`` (a ``waypoints`` loop closed); only its start for other motions."""
    start = np.asarray(mover.start, dtype=np.float64)[None, :]
    if mover.points is None or mover.motion not in ("back_and_forth", "waypoints"):
        return [start]
    points = np.asarray(mover.points, dtype=np.float64)
    loop = mover.motion == "waypoints"
    return [np.concatenate([start, points, points[:1]] if loop else [start, points])]


def _path(points: NDArray[np.float64], gap: float) -> tuple[FlatEdges, float]:
    """A polyline (P, 2) m (P = 1: a point) as flat segments, and the distance to keep, m."""
    ends = points[1:] if points.shape[0] > 1 else points
    segments = [np.stack([a, b]) for a, b in zip(points[: ends.shape[0]], ends, strict=True)]
    return flat_edges(segments), gap


_Proposal = Callable[[np.random.Generator, int], NDArray[np.float64]]
"""``(rng, batch) -> (batch', 2)`` candidate centres, m (``batch' <= batch``)."""


def _uniform(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> _Proposal:
    def propose(rng: np.random.Generator, batch: int) -> NDArray[np.float64]:
        return rng.uniform(lo, hi, size=(batch, 2))

    return propose


def _in_region(region: FreeRegion, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> _Proposal:
    centers = np.asarray(region.centers, dtype=np.float64)
    half = region.cell_size / 2.0

    def propose(rng: np.random.Generator, batch: int) -> NDArray[np.float64]:
        cells = centers[rng.integers(0, centers.shape[0], size=batch)]
        points = cells + rng.uniform(-half, half, size=(batch, 2))
        return points[((points >= lo) & (points <= hi)).all(axis=1)]

    return propose


@dataclass(frozen=True)
class _Sight:
    """What a goal must see: the starts (N, 2) m, the obstacle edges (E, 2) from ``a`` to ``b``
    m, and the robot radius m the straight path must keep from every edge."""

    starts: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    radius: float

    def clear(self, robot: int, goals: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(B,) whether the segment from ``robot``'s start to each of the (B, 2) goals is at
        least ``radius`` from every edge (:func:`orca_env.core.proximity.segments_clear`)."""
        out = np.empty(goals.shape[0], dtype=bool)
        segments_clear(
            np.ascontiguousarray(self.starts[robot]),
            np.ascontiguousarray(goals),
            self.a,
            self.b,
            self.radius,
            out,
        )
        return out


def _draw(
    rng: np.random.Generator,
    n: int,
    propose: _Proposal,
    min_dist: float,
    edges: FlatEdges,
    clearance: float,
    budget: int,
    keep_clear: list[tuple[FlatEdges, float]],
    sight: _Sight | None = None,
) -> NDArray[np.float64] | None:
    out = np.empty((n, 2))
    count = 0
    draws = 0
    min_sq = min_dist * min_dist
    while count < n and draws < budget:
        batch = min(max(64, 2 * (n - count)), budget - draws)
        if sight is not None:
            batch = min(64, budget - draws)  # one robot per batch: its start decides
        candidates = propose(rng, batch)
        draws += batch
        for path, gap in keep_clear:
            candidates = candidates[edges_clearance(candidates, path) >= gap]
        if edges[3].shape[0]:
            candidates = candidates[edges_clearance(candidates, edges) >= clearance]
        if sight is not None:
            candidates = candidates[sight.clear(count, candidates)]
            if count:
                diff = candidates[:, None, :] - out[None, :count]
                far = np.einsum("ijk,ijk->ij", diff, diff).min(axis=1) >= min_sq
                candidates = candidates[far]
            if candidates.shape[0]:
                out[count] = candidates[0]
                count += 1
            continue
        for c in candidates:
            if count:
                diff = out[:count] - c
                if np.einsum("ij,ij->i", diff, diff).min() < min_sq:
                    continue
            out[count] = c
            count += 1
            if count == n:
                break
    return out if count == n else None


def _check_count(value: int, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    p = np.asarray(value, dtype=np.float64).reshape(-1)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ValueError(f"{name} must be two finite numbers, got {value!r}")
    return p
