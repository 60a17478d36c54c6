"""ORCA half-planes: one per obstacle edge and one per neighbouring agent (RVO2 semantics).

Each function writes lines ``(px, py, dx, dy)`` (see :mod:`orca_env.core.linear_programs`) and
follows RVO2's ``Agent::computeNewVelocity`` branch for branch, in float64. Where RVO2 would
divide by zero (agents at the same spot with the same velocity, a velocity exactly on a cut-off
centre, an agent exactly on a vertex) a documented fallback direction is used instead of NaN.
"""

from __future__ import annotations

import math

import numpy as np

from orca_env.core._jit import compiled_inline, compiled_leaf
from orca_env.core.constants import RVO_EPSILON
from orca_env.core.linear_programs import det


@compiled_inline
def _unit(x: float, y: float, fallback_x: float, fallback_y: float) -> tuple[float, float]:
    """(x, y) normalised, or the (unit) fallback when its length is zero."""
    norm = math.sqrt(x * x + y * y)
    if norm > 0.0:
        return x / norm, y / norm
    return fallback_x, fallback_y


@compiled_leaf
def agent_line(
    rel_px: float,
    rel_py: float,
    rel_vx: float,
    rel_vy: float,
    vel_x: float,
    vel_y: float,
    combined_radius: float,
    inv_time_horizon: float,
    inv_time_step: float,
    share: float,
    tie_sign: float,
) -> tuple[float, float, float, float]:
    """The ORCA line of an agent against one neighbour.

    Args:
        rel_px: x of the neighbour position minus own position, m.
        rel_py: y of the same, m.
        rel_vx: x of own velocity minus the neighbour velocity, m/s.
        rel_vy: y of the same, m/s.
        vel_x: x of own current velocity, m/s.
        vel_y: y of the same, m/s.
        combined_radius: sum of the two radii, m.
        inv_time_horizon: 1 / time_horizon, 1/s.
        inv_time_step: 1 / time_step, 1/s (used when the discs already overlap).
        share: responsibility for the escape vector u: 0.5 against an agent that runs ORCA,
            1.0 against a non-cooperative one (the paper's Eq. 5).
        tie_sign: +1 or -1 by agent order; picks opposite escape directions for two agents at
            the same position with the same velocity, where RVO2 would produce NaN.

    Returns:
        (px, py, dx, dy): the line passes through ``velocity + share * u``.
    """
    dist_sq = rel_px * rel_px + rel_py * rel_py
    combined_sq = combined_radius * combined_radius
    if dist_sq > combined_sq:
        # RVO2's "no collision" case: the discs do not touch yet. The velocity obstacle is a
        # cone truncated by the cut-off circle (centre rel_p / tau, radius combined / tau); w
        # runs from that centre to the relative velocity.
        wx = rel_vx - inv_time_horizon * rel_px
        wy = rel_vy - inv_time_horizon * rel_py
        w_length_sq = wx * wx + wy * wy
        dot = wx * rel_px + wy * rel_py
        if dot < 0.0 and dot * dot > combined_sq * w_length_sq:
            # RVO2's "project on cut-off circle": the relative velocity is nearest the circle's
            # arc (w points back from the centre, inside the cone's angle): u pushes it out
            # radially, and the line is the circle's tangent there.
            w_length = math.sqrt(w_length_sq)
            ux_unit, uy_unit = wx / w_length, wy / w_length
            dx, dy = uy_unit, -ux_unit
            scale = combined_radius * inv_time_horizon - w_length
            ux, uy = scale * ux_unit, scale * uy_unit
        else:
            # RVO2's "project on legs": the relative velocity is nearest one of the cone's two
            # sides (the tangents from the own position to the neighbour's enlarged disc), leg
            # being the tangent's length. The line runs along that side.
            leg = math.sqrt(dist_sq - combined_sq)
            if det(rel_px, rel_py, wx, wy) > 0.0:
                # RVO2's "project on left leg": w is left of the neighbour's direction.
                dx = (rel_px * leg - rel_py * combined_radius) / dist_sq
                dy = (rel_px * combined_radius + rel_py * leg) / dist_sq
            else:
                # RVO2's "project on right leg"; its direction is negated so that the
                # permitted side stays on the left.
                dx = -(rel_px * leg + rel_py * combined_radius) / dist_sq
                dy = -(-rel_px * combined_radius + rel_py * leg) / dist_sq
            # u: from the relative velocity to its orthogonal projection on the leg.
            along = rel_vx * dx + rel_vy * dy
            ux, uy = along * dx - rel_vx, along * dy - rel_vy
    else:
        # RVO2's "collision" case: the discs already overlap. It projects on the cut-off circle
        # of time_step instead of time_horizon (centre rel_p / time_step), asking the pair to
        # be apart after one step; u pushes the relative velocity out radially.
        wx = rel_vx - inv_time_step * rel_px
        wy = rel_vy - inv_time_step * rel_py
        w_length = math.sqrt(wx * wx + wy * wy)
        if w_length > 0.0:
            ux_unit, uy_unit = wx / w_length, wy / w_length
        else:
            # Not in RVO2 (it divides by zero here): push straight away from the neighbour,
            # or along x by agent order when the two positions coincide.
            ux_unit, uy_unit = _unit(-rel_px, -rel_py, tie_sign, 0.0)
        dx, dy = uy_unit, -ux_unit
        scale = combined_radius * inv_time_step - w_length
        ux, uy = scale * ux_unit, scale * uy_unit
    # RVO2 puts the line through velocity + u / 2: this agent takes its share of u.
    return vel_x + share * ux, vel_y + share * uy, dx, dy


@compiled_leaf
def obstacle_lines(
    pos_x: float,
    pos_y: float,
    vel_x: float,
    vel_y: float,
    radius: float,
    inv_time_horizon_obst: float,
    neighbors: np.ndarray,
    num_neighbors: int,
    points: np.ndarray,
    directions: np.ndarray,
    next_vertex: np.ndarray,
    prev_vertex: np.ndarray,
    convex: np.ndarray,
    lines: np.ndarray,
) -> int:
    """Write the ORCA lines of one agent against its obstacle edges, nearest first.

    ``neighbors[:num_neighbors]`` are vertex indices whose edges are in range, sorted by distance.
    Returns the number of lines written to the start of ``lines``.
    """
    n_lines = 0
    radius_sq = radius * radius
    inv_tau = inv_time_horizon_obst
    for k in range(num_neighbors):
        o1 = neighbors[k]
        o2 = next_vertex[o1]
        rel1x, rel1y = points[o1, 0] - pos_x, points[o1, 1] - pos_y
        rel2x, rel2y = points[o2, 0] - pos_x, points[o2, 1] - pos_y

        already_covered = False
        for j in range(n_lines):
            lpx, lpy, ldx, ldy = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
            if (
                det(inv_tau * rel1x - lpx, inv_tau * rel1y - lpy, ldx, ldy) - inv_tau * radius
                >= -RVO_EPSILON
                and det(inv_tau * rel2x - lpx, inv_tau * rel2y - lpy, ldx, ldy) - inv_tau * radius
                >= -RVO_EPSILON
            ):
                already_covered = True
                break
        if already_covered:
            continue

        dist_sq1 = rel1x * rel1x + rel1y * rel1y
        dist_sq2 = rel2x * rel2x + rel2y * rel2y
        obx, oby = points[o2, 0] - points[o1, 0], points[o2, 1] - points[o1, 1]
        edge_sq = obx * obx + oby * oby
        if edge_sq == 0.0:  # a split piece rounded to nothing (map-size coordinates)
            continue
        s = (-rel1x * obx - rel1y * oby) / edge_sq
        lx, ly = -rel1x - s * obx, -rel1y - s * oby
        dist_sq_line = lx * lx + ly * ly
        dir1x, dir1y = directions[o1, 0], directions[o1, 1]

        if s < 0.0 and dist_sq1 <= radius_sq:
            # Collision with the left vertex; ignored when it is not convex.
            if convex[o1]:
                dx, dy = _unit(-rel1y, rel1x, -dir1x, -dir1y)
                lines[n_lines, 0], lines[n_lines, 1] = 0.0, 0.0
                lines[n_lines, 2], lines[n_lines, 3] = dx, dy
                n_lines += 1
            continue
        if s > 1.0 and dist_sq2 <= radius_sq:
            # Collision with the right vertex; the neighbouring edge handles it unless convex
            # and not facing away.
            if convex[o2] and det(rel2x, rel2y, directions[o2, 0], directions[o2, 1]) >= 0.0:
                dx, dy = _unit(-rel2y, rel2x, -dir1x, -dir1y)
                lines[n_lines, 0], lines[n_lines, 1] = 0.0, 0.0
                lines[n_lines, 2], lines[n_lines, 3] = dx, dy
                n_lines += 1
            continue
        if s >= 0.0 and s <= 1.0 and dist_sq_line <= radius_sq:
            # Collision with the segment.
            lines[n_lines, 0], lines[n_lines, 1] = 0.0, 0.0
            lines[n_lines, 2], lines[n_lines, 3] = -dir1x, -dir1y
            n_lines += 1
            continue

        # No collision: compute the legs. Seen obliquely, both legs come from one vertex.
        if s < 0.0 and dist_sq_line <= radius_sq:
            if not convex[o1]:
                continue
            o2 = o1
            leg1 = math.sqrt(max(dist_sq1 - radius_sq, 0.0))
            left_x = (rel1x * leg1 - rel1y * radius) / dist_sq1
            left_y = (rel1x * radius + rel1y * leg1) / dist_sq1
            right_x = (rel1x * leg1 + rel1y * radius) / dist_sq1
            right_y = (-rel1x * radius + rel1y * leg1) / dist_sq1
        elif s > 1.0 and dist_sq_line <= radius_sq:
            if not convex[o2]:
                continue
            o1 = o2
            leg2 = math.sqrt(max(dist_sq2 - radius_sq, 0.0))
            left_x = (rel2x * leg2 - rel2y * radius) / dist_sq2
            left_y = (rel2x * radius + rel2y * leg2) / dist_sq2
            right_x = (rel2x * leg2 + rel2y * radius) / dist_sq2
            right_y = (-rel2x * radius + rel2y * leg2) / dist_sq2
        else:
            if convex[o1]:
                leg1 = math.sqrt(max(dist_sq1 - radius_sq, 0.0))
                left_x = (rel1x * leg1 - rel1y * radius) / dist_sq1
                left_y = (rel1x * radius + rel1y * leg1) / dist_sq1
            else:
                left_x, left_y = -dir1x, -dir1y
            if convex[o2]:
                leg2 = math.sqrt(max(dist_sq2 - radius_sq, 0.0))
                right_x = (rel2x * leg2 + rel2y * radius) / dist_sq2
                right_y = (-rel2x * radius + rel2y * leg2) / dist_sq2
            else:
                right_x, right_y = dir1x, dir1y

        # A leg at a convex vertex never points into the neighbouring edge: take that edge's
        # cut-off line instead, and add no line if the velocity projects onto such a foreign leg.
        left_neighbor = prev_vertex[o1]
        left_foreign = False
        right_foreign = False
        if (
            convex[o1]
            and det(left_x, left_y, -directions[left_neighbor, 0], -directions[left_neighbor, 1])
            >= 0.0
        ):
            left_x, left_y = -directions[left_neighbor, 0], -directions[left_neighbor, 1]
            left_foreign = True
        if convex[o2] and det(right_x, right_y, directions[o2, 0], directions[o2, 1]) <= 0.0:
            right_x, right_y = directions[o2, 0], directions[o2, 1]
            right_foreign = True

        lcx, lcy = inv_tau * (points[o1, 0] - pos_x), inv_tau * (points[o1, 1] - pos_y)
        rcx, rcy = inv_tau * (points[o2, 0] - pos_x), inv_tau * (points[o2, 1] - pos_y)
        cvx, cvy = rcx - lcx, rcy - lcy
        same_vertex = o1 == o2
        if same_vertex:
            t = 0.5
        else:
            t = ((vel_x - lcx) * cvx + (vel_y - lcy) * cvy) / (cvx * cvx + cvy * cvy)
        t_left = (vel_x - lcx) * left_x + (vel_y - lcy) * left_y
        t_right = (vel_x - rcx) * right_x + (vel_y - rcy) * right_y

        if (t < 0.0 and t_left < 0.0) or (same_vertex and t_left < 0.0 and t_right < 0.0):
            # Project on the left cut-off circle.
            fx, fy = _unit(-lcx, -lcy, dir1y, -dir1x)
            wx, wy = _unit(vel_x - lcx, vel_y - lcy, fx, fy)
            lines[n_lines, 0] = lcx + radius * inv_tau * wx
            lines[n_lines, 1] = lcy + radius * inv_tau * wy
            lines[n_lines, 2], lines[n_lines, 3] = wy, -wx
            n_lines += 1
            continue
        if t > 1.0 and t_right < 0.0:
            # Project on the right cut-off circle.
            fx, fy = _unit(-rcx, -rcy, dir1y, -dir1x)
            wx, wy = _unit(vel_x - rcx, vel_y - rcy, fx, fy)
            lines[n_lines, 0] = rcx + radius * inv_tau * wx
            lines[n_lines, 1] = rcy + radius * inv_tau * wy
            lines[n_lines, 2], lines[n_lines, 3] = wy, -wx
            n_lines += 1
            continue

        # Project on the left leg, the right leg or the cut-off line, whichever is closest.
        if t < 0.0 or t > 1.0 or same_vertex:
            dist_sq_cutoff = math.inf
        else:
            ex, ey = vel_x - (lcx + t * cvx), vel_y - (lcy + t * cvy)
            dist_sq_cutoff = ex * ex + ey * ey
        if t_left < 0.0:
            dist_sq_left = math.inf
        else:
            ex, ey = vel_x - (lcx + t_left * left_x), vel_y - (lcy + t_left * left_y)
            dist_sq_left = ex * ex + ey * ey
        if t_right < 0.0:
            dist_sq_right = math.inf
        else:
            ex, ey = vel_x - (rcx + t_right * right_x), vel_y - (rcy + t_right * right_y)
            dist_sq_right = ex * ex + ey * ey

        if dist_sq_cutoff <= dist_sq_left and dist_sq_cutoff <= dist_sq_right:
            dx, dy = -directions[o1, 0], -directions[o1, 1]
            lines[n_lines, 0] = lcx + radius * inv_tau * -dy
            lines[n_lines, 1] = lcy + radius * inv_tau * dx
            lines[n_lines, 2], lines[n_lines, 3] = dx, dy
            n_lines += 1
            continue
        if dist_sq_left <= dist_sq_right:
            if left_foreign:
                continue
            dx, dy = left_x, left_y
            lines[n_lines, 0] = lcx + radius * inv_tau * -dy
            lines[n_lines, 1] = lcy + radius * inv_tau * dx
            lines[n_lines, 2], lines[n_lines, 3] = dx, dy
            n_lines += 1
            continue
        if right_foreign:
            continue
        dx, dy = -right_x, -right_y
        lines[n_lines, 0] = rcx + radius * inv_tau * -dy
        lines[n_lines, 1] = rcy + radius * inv_tau * dx
        lines[n_lines, 2], lines[n_lines, 3] = dx, dy
        n_lines += 1
    return n_lines
