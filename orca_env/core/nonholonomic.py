"""NH-ORCA's set of trackable holonomic velocities (Alonso-Mora et al., DARS 2010).

A differential-drive robot running the tracking controller of
:mod:`orca_env.core.differential_drive` follows a held holonomic velocity ``v_H`` with some
error: it must turn before it can move sideways. The trackable set for an error bound
``epsilon`` (m) holds the ``v_H`` whose controlled motion, from the robot's pose and held for
as long as the controller needs to align, never strays farther than ``epsilon`` from the
holonomic path ``p + v_H t``. Planning with holonomic ORCA over that set, with the radius
enlarged by ``epsilon``, keeps the true discs apart.

:func:`trackable_polygon` computes it in the robot's frame (x forward): the largest trackable
speed at 361 headings (bisection on a simulation of the discrete controller, checked at four
points per step), then a convex polygon inside it: the hull of 24 of those points, whose edges
that overreach the set at some of the 361 headings have their ends pulled in, round after
round, then scaled down uniformly until it lies under every one of the 361.
:func:`polygon_lines` turns it into the solver's
half-planes in the world frame for each robot's heading.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled, compiled_inline, compiled_leaf
from orca_env.core.differential_drive import arc_step, tracking_wheels

FINE_ANGLES = 361
"""Headings at which the trackable speed is computed (1 degree apart over the full turn)."""
POLYGON_VERTICES = 24
"""Candidate vertices of the convex approximation (every 15 degrees)."""
CHECKS_PER_STEP = 4
"""Points of each simulated step at which the tracking error is measured."""
SHRINK_ROUNDS = 50
"""Rounds of pulling in the polygon's overreaching edges before the final uniform scaling."""
BISECTIONS = 40
"""Bisection steps on the speed (the bracket shrinks to v_max / 2^40)."""


@compiled_leaf
def tracking_error(
    speed: float,
    angle: float,
    max_speed: float,
    axle: float,
    tracking_time: float,
    dt: float,
    steps: int,
) -> float:
    """m: the largest distance between the controlled robot and the holonomic path over
    ``steps`` steps of ``dt`` s, for ``v_H`` of ``speed`` m/s at ``angle`` rad from the heading
    (held; wheels at their targets each step), checked at :data:`CHECKS_PER_STEP` points a step."""
    vx, vy = speed * math.cos(angle), speed * math.sin(angle)
    x = y = heading = t = 0.0
    worst = 0.0
    for _ in range(steps):
        left, right = tracking_wheels(vx, vy, heading, max_speed, axle, tracking_time)
        for c in range(1, CHECKS_PER_STEP + 1):
            part = dt * c / CHECKS_PER_STEP
            dx, dy, _ = arc_step(left, right, heading, axle, part)
            ex, ey = x + dx - vx * (t + part), y + dy - vy * (t + part)
            worst = max(worst, math.sqrt(ex * ex + ey * ey))
        dx, dy, heading = arc_step(left, right, heading, axle, dt)
        x, y, t = x + dx, y + dy, t + dt
    return worst


def simulation_steps(max_speed: float, axle: float, tracking_time: float, dt: float) -> int:
    """Steps :func:`tracking_error` simulates: a half turn in place at full wheel speed, then
    eight ``tracking_time`` (the heading error decays by e^-8), plus one."""
    half_turn = math.pi * axle / (2.0 * max_speed)
    return math.ceil((half_turn + 8.0 * tracking_time) / dt) + 1


@compiled_leaf
def _trackable_speeds(
    angles: np.ndarray,
    epsilon: float,
    max_speed: float,
    axle: float,
    tracking_time: float,
    dt: float,
    steps: int,
    out: np.ndarray,
) -> None:
    """``out[k]``: the largest speed (m/s, at most ``max_speed``) tracked within ``epsilon`` m
    at ``angles[k]`` rad from the heading (bisection; the error grows with the speed)."""
    for k in range(angles.shape[0]):
        a = angles[k]
        if tracking_error(max_speed, a, max_speed, axle, tracking_time, dt, steps) <= epsilon:
            out[k] = max_speed
            continue
        low, high = 0.0, max_speed
        for _ in range(BISECTIONS):
            mid = 0.5 * (low + high)
            if tracking_error(mid, a, max_speed, axle, tracking_time, dt, steps) <= epsilon:
                low = mid
            else:
                high = mid
        out[k] = low


def trackable_speeds(
    angles: NDArray[np.float64],
    epsilon: float,
    max_speed: float,
    axle: float,
    tracking_time: float,
    dt: float,
) -> NDArray[np.float64]:
    """(K,) m/s: the largest speed tracked within ``epsilon`` m at each of the (K,) ``angles``
    (rad from the heading), for a robot of ``max_speed`` m/s and ``axle`` m whose controller
    has ``tracking_time`` s, stepped every ``dt`` s."""
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    out = np.empty(angles.shape[0])
    steps = simulation_steps(max_speed, axle, tracking_time, dt)
    _trackable_speeds(angles, epsilon, max_speed, axle, tracking_time, dt, steps, out)
    return out


def radial_extent(
    vertices: NDArray[np.float64], angles: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(K,) m/s: how far from the origin the boundary of the convex counter-clockwise polygon
    ``vertices`` (P, 2) lies along each of the (K,) ``angles`` (the origin inside it)."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])  # outward
    offsets = np.einsum("ij,ij->i", normals, vertices)  # > 0: the origin is inside
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    along = directions @ normals.T  # (K, P)
    with np.errstate(divide="ignore"):
        reach = np.where(along > 1e-12, offsets / np.where(along > 1e-12, along, 1.0), np.inf)
    return reach.min(axis=1)


@functools.lru_cache(maxsize=64)
def trackable_polygon(
    epsilon: float, max_speed: float, axle: float, tracking_time: float, dt: float
) -> NDArray[np.float64]:
    """(P, 2) m/s, counter-clockwise: a convex polygon of holonomic velocities in the robot's
    frame (x forward) that the controller tracks within ``epsilon`` m (module docstring);
    cached per argument set (read-only)."""
    from scipy.spatial import ConvexHull  # type: ignore[import-untyped]  # only NH-ORCA needs it

    fine = np.linspace(-np.pi, np.pi, FINE_ANGLES)
    fine_speeds = trackable_speeds(np.abs(fine), epsilon, max_speed, axle, tracking_time, dt)
    pick = np.linspace(0, FINE_ANGLES - 1, POLYGON_VERTICES + 1).round().astype(int)[:-1]
    points = fine_speeds[pick, None] * np.column_stack([np.cos(fine[pick]), np.sin(fine[pick])])
    for _ in range(SHRINK_ROUNDS):
        hull = points[ConvexHull(points).vertices]  # counter-clockwise in 2-D
        ratio = fine_speeds / radial_extent(hull, fine)
        if ratio.min() >= 1.0:
            break
        # Each hull edge that overreaches at some headings: both its ends pulled in by the
        # worst ratio under it (which puts that heading's boundary point on the set's).
        ends = np.arctan2(hull[:, 1], hull[:, 0])
        edge = np.searchsorted(np.sort(ends), fine, side="right") - 1
        order = np.argsort(ends)
        factor = np.ones(len(hull))
        for k in np.flatnonzero(ratio < 1.0):
            first = order[edge[k] % len(hull)]
            second = order[(edge[k] + 1) % len(hull)]
            factor[first] = min(factor[first], ratio[k])
            factor[second] = min(factor[second], ratio[k])
        points = hull * factor[:, None]
    hull = points[ConvexHull(points).vertices]
    scale = min(1.0, float(np.min(fine_speeds / radial_extent(hull, fine))))
    polygon = hull * scale  # the guarantee, whatever the rounds left
    polygon.flags.writeable = False
    return polygon


def polygon_lines(
    polygon: NDArray[np.float64], headings: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(A, P, 4) the solver's half-planes (point, unit direction; permitted to the left) of the
    (P, 2) robot-frame ``polygon`` turned to each of the (A,) ``headings`` (rad)."""
    following = np.roll(polygon, -1, axis=0)
    edges = following - polygon
    directions = edges / np.sqrt((edges * edges).sum(axis=1))[:, None]
    cos, sin = np.cos(headings)[:, None], np.sin(headings)[:, None]
    lines = np.empty((headings.shape[0], polygon.shape[0], 4))
    lines[:, :, 0] = cos * polygon[:, 0] - sin * polygon[:, 1]
    lines[:, :, 1] = sin * polygon[:, 0] + cos * polygon[:, 1]
    lines[:, :, 2] = cos * directions[:, 0] - sin * directions[:, 1]
    lines[:, :, 3] = sin * directions[:, 0] + cos * directions[:, 1]
    return lines


GUARD_BISECTIONS = 30
"""Bisection steps of :func:`guard_static` on the share of a command it keeps."""
TURN_SPEED = 1e-6
"""m/s: the speed :func:`guard_static` leaves a command it must stop, so that the controller
still turns toward it (in place: at most this speed forward)."""
GUARD_TOLERANCE = 1e-9
"""m: the rounding :func:`guard_static` forgives in a step's predicted clearance."""


@compiled_inline
def _least_clearance(
    px: float,
    py: float,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    edge_owner: np.ndarray,
    solid: np.ndarray,
    distances: np.ndarray,
    crossings: np.ndarray,
) -> float:
    """m: the least signed distance from (px, py) to the polygons (negative inside a solid
    one), as :func:`orca_env.core.proximity.polygon_signed_distances` computes it; scratch
    ``distances`` and ``crossings`` (K,), one per polygon."""
    for p in range(solid.shape[0]):
        distances[p] = math.inf
        crossings[p] = 0
    for s in range(edge_start.shape[0]):
        owner = edge_owner[s]
        ax, ay = edge_start[s, 0], edge_start[s, 1]
        ex, ey = edge_end[s, 0] - ax, edge_end[s, 1] - ay
        length_sq = ex * ex + ey * ey
        t = ((px - ax) * ex + (py - ay) * ey) / length_sq if length_sq > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        d = math.sqrt((px - ax - t * ex) ** 2 + (py - ay - t * ey) ** 2)
        distances[owner] = min(distances[owner], d)
        if (ay > py) != (ay + ey > py) and px < ax + (py - ay) * ex / ey:
            crossings[owner] += 1
    least = math.inf
    for p in range(solid.shape[0]):
        least = min(least, -distances[p] if solid[p] and crossings[p] % 2 == 1 else distances[p])
    return least


@compiled_inline
def _step_clearance(
    share: float,
    vx: float,
    vy: float,
    px: float,
    py: float,
    heading: float,
    max_speed: float,
    axle: float,
    tracking_time: float,
    dt: float,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    edge_owner: np.ndarray,
    solid: np.ndarray,
    distances: np.ndarray,
    crossings: np.ndarray,
) -> float:
    """m: the centre's least signed distance to the polygons after one step of ``dt`` s in
    which the controller tracks ``share`` times (vx, vy) m/s from (px, py), ``heading``."""
    left, right = tracking_wheels(share * vx, share * vy, heading, max_speed, axle, tracking_time)
    dx, dy, _ = arc_step(left, right, heading, axle, dt)
    return _least_clearance(
        px + dx, py + dy, edge_start, edge_end, edge_owner, solid, distances, crossings
    )


@compiled
def guard_static(
    velocities: np.ndarray,
    positions: np.ndarray,
    headings: np.ndarray,
    max_speed: np.ndarray,
    radius: np.ndarray,
    epsilon: float,
    axle: float,
    tracking_time: float,
    dt: float,
    edge_start: np.ndarray,
    edge_end: np.ndarray,
    edge_owner: np.ndarray,
    solid: np.ndarray,
) -> np.ndarray:
    """(A, 2) m/s: the (A, 2) holonomic ``velocities`` chosen by NH-ORCA, each shortened so that
    the controller's next step (exact arc from the robot's (A, 2) position, m, and (A,)
    heading, rad) leaves its disc of (A,) ``radius`` m no deeper in the ``epsilon`` m band
    around the static polygons (``edge_*``, ``solid``:
    :func:`orca_env.core.proximity.flat_edges`) than it is, nor deeper than ``epsilon`` in it
    when it is outside. A command that must stop keeps :data:`TURN_SPEED` (the robot turns in
    place toward it, at most ``TURN_SPEED * dt`` m forward). The ORCA lines only bound the
    holonomic path; replanned each step, the controller's sideways error, which the trackable
    set bounds per plan only, would otherwise add up along a wall.
    """
    out = velocities.copy()
    distances = np.empty(solid.shape[0])
    crossings = np.empty(solid.shape[0], dtype=np.int64)
    if edge_start.shape[0] == 0:
        return out
    for i in range(velocities.shape[0]):
        vx, vy = velocities[i, 0], velocities[i, 1]
        speed = math.sqrt(vx * vx + vy * vy)
        if speed <= TURN_SPEED:
            continue
        px, py, heading = positions[i, 0], positions[i, 1], headings[i]
        now = _least_clearance(
            px, py, edge_start, edge_end, edge_owner, solid, distances, crossings
        )
        floor = min(now - radius[i], epsilon) + radius[i] - GUARD_TOLERANCE
        if (
            _step_clearance(
                1.0,
                vx,
                vy,
                px,
                py,
                heading,
                max_speed[i],
                axle,
                tracking_time,
                dt,
                edge_start,
                edge_end,
                edge_owner,
                solid,
                distances,
                crossings,
            )
            >= floor
        ):
            continue
        low, high = 0.0, 1.0
        for _ in range(GUARD_BISECTIONS):
            mid = 0.5 * (low + high)
            reached = _step_clearance(
                mid,
                vx,
                vy,
                px,
                py,
                heading,
                max_speed[i],
                axle,
                tracking_time,
                dt,
                edge_start,
                edge_end,
                edge_owner,
                solid,
                distances,
                crossings,
            )
            if reached >= floor:
                low = mid
            else:
                high = mid
        share = max(low, TURN_SPEED / speed)
        out[i, 0], out[i, 1] = share * vx, share * vy
    return out
