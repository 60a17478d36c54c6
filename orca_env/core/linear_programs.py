"""RVO2's incremental linear programs over ORCA half-planes inside the max-speed disc.

A line is a row ``(px, py, dx, dy)`` of a float64 array: a point on the line and its unit
direction. The permitted half-plane lies to the *left* of the direction, that is
``det(d, p - v) <= 0``. These are compiled with numba and called from the solver; each mirrors
the function of the same name in RVO2's ``Agent.cc``, in float64.
"""

from __future__ import annotations

import math

import numpy as np

from orca_env.core._jit import compiled_inline, compiled_leaf
from orca_env.core.constants import RVO_EPSILON


@compiled_inline
def det(ax: float, ay: float, bx: float, by: float) -> float:
    """The 2-D cross product ``a x b`` (RVO2's ``det``): positive when b points left of a."""
    return ax * by - ay * bx


@compiled_leaf
def linear_program1(
    lines: np.ndarray,
    line_no: int,
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[bool, float, float]:
    """Optimise on line ``line_no`` subject to lines ``0..line_no-1`` and the disc.

    Returns ``(feasible, x, y)``; when infeasible the point is meaningless.
    """
    px, py, dx, dy = lines[line_no, 0], lines[line_no, 1], lines[line_no, 2], lines[line_no, 3]
    dot = px * dx + py * dy
    discriminant = dot * dot + radius * radius - (px * px + py * py)
    if discriminant < 0.0:
        return False, 0.0, 0.0
    sqrt_disc = math.sqrt(discriminant)
    t_left = -dot - sqrt_disc
    t_right = -dot + sqrt_disc
    for i in range(line_no):
        qx, qy, ex, ey = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        denominator = det(dx, dy, ex, ey)
        numerator = det(ex, ey, px - qx, py - qy)
        if abs(denominator) <= RVO_EPSILON:
            if numerator < 0.0:
                return False, 0.0, 0.0
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        if opt_x * dx + opt_y * dy > 0.0:
            return True, px + t_right * dx, py + t_right * dy
        return True, px + t_left * dx, py + t_left * dy
    t = dx * (opt_x - px) + dy * (opt_y - py)
    if t < t_left:
        t = t_left
    elif t > t_right:
        t = t_right
    return True, px + t * dx, py + t * dy


@compiled_leaf
def linear_program2(
    lines: np.ndarray,
    num_lines: int,
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[int, float, float]:
    """Point nearest ``opt`` (or furthest along it when ``direction_opt``) in the feasible set.

    Returns ``(fail, x, y)``: ``fail == num_lines`` on success, else the index of the line that
    could not be satisfied, with the result computed before it.
    """
    if direction_opt:
        rx, ry = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        norm = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        rx, ry = opt_x / norm * radius, opt_y / norm * radius
    else:
        rx, ry = opt_x, opt_y
    for i in range(num_lines):
        if det(lines[i, 2], lines[i, 3], lines[i, 0] - rx, lines[i, 1] - ry) > 0.0:
            ok, nx, ny = linear_program1(lines, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, rx, ry
            rx, ry = nx, ny
    return num_lines, rx, ry


@compiled_leaf
def linear_program3(
    lines: np.ndarray,
    num_lines: int,
    num_obstacle_lines: int,
    begin_line: int,
    radius: float,
    rx: float,
    ry: float,
    scratch: np.ndarray,
) -> tuple[float, float]:
    """Minimise the largest violation of the agent lines, keeping obstacle lines hard.

    ``scratch`` is a (>= num_lines, 4) work array for the projected lines.
    """
    distance = 0.0
    for i in range(begin_line, num_lines):
        px, py, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if det(dx, dy, px - rx, py - ry) > distance:
            for k in range(num_obstacle_lines):
                for c in range(4):
                    scratch[k, c] = lines[k, c]
            n_proj = num_obstacle_lines
            for j in range(num_obstacle_lines, i):
                qx, qy, ex, ey = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
                determinant = det(dx, dy, ex, ey)
                if abs(determinant) <= RVO_EPSILON:
                    if dx * ex + dy * ey > 0.0:
                        continue
                    point_x = 0.5 * (px + qx)
                    point_y = 0.5 * (py + qy)
                else:
                    s = det(ex, ey, px - qx, py - qy) / determinant
                    point_x = px + s * dx
                    point_y = py + s * dy
                wx, wy = ex - dx, ey - dy
                norm = math.sqrt(wx * wx + wy * wy)
                scratch[n_proj, 0] = point_x
                scratch[n_proj, 1] = point_y
                scratch[n_proj, 2] = wx / norm
                scratch[n_proj, 3] = wy / norm
                n_proj += 1
            fail, nx, ny = linear_program2(scratch, n_proj, radius, -dy, dx, True)
            if fail >= n_proj:
                rx, ry = nx, ny
            distance = det(dx, dy, px - rx, py - ry)
    return rx, ry
