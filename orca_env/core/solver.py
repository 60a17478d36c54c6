"""The ORCA solver: RVO2's ``Agent::computeNewVelocity`` for every agent, vectorised and compiled.

:func:`orca_velocities` is the public entry point (validated, float64). The compiled kernel takes
one snapshot of the state, so agent order never matters, exactly as RVO2's ``doStep`` computes
every new velocity before integrating any.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orca_env.core._jit import compiled, compiled_inline, compiled_leaf
from orca_env.core.constants import (
    COOPERATIVE_SHARE,
    MAX_COORDINATE,
    MAX_RADIUS,
    MAX_SPEED,
    NONCOOPERATIVE_SHARE,
    OBSTACLE_SLACK,
    TIME_RANGE,
    TINY_SPEED_SQ,
)
from orca_env.core.linear_programs import linear_program2, linear_program3
from orca_env.core.neighbors import (
    agent_neighbors,
    nearest_agents_unless_tied,
    query_obstacle_neighbors,
)
from orca_env.core.obstacles import PreparedObstacles, empty_obstacles, prepare_obstacles
from orca_env.core.orca_lines import agent_line, obstacle_lines


@compiled_leaf
def _stop_if_obstacles_broken(
    lines: np.ndarray, num_obst: int, rx: float, ry: float
) -> tuple[float, float]:
    """Zero velocity instead of ``(rx, ry)`` when that breaks an obstacle line and zero does not.

    Only reached when linearProgram2 failed on an obstacle line, i.e. the obstacle lines alone
    are (numerically) infeasible: typically several lines through the origin, where v = 0 is
    the only safe velocity and rounding decides what RVO2's linearProgram3 returns.
    """
    worst_result = 0.0
    worst_zero = 0.0
    for k in range(num_obst):
        px, py, dx, dy = lines[k, 0], lines[k, 1], lines[k, 2], lines[k, 3]
        worst_result = max(worst_result, dx * (py - ry) - dy * (px - rx))
        worst_zero = max(worst_zero, dx * py - dy * px)
    if worst_result > OBSTACLE_SLACK and worst_zero <= OBSTACLE_SLACK:
        return 0.0, 0.0
    return rx, ry


@compiled_leaf
def _solve_agents(
    n: int,
    only_agent: int,
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radius: np.ndarray,
    max_speed: np.ndarray,
    share: np.ndarray,
    nbr_idx: np.ndarray,
    nbr_count: np.ndarray,
    horizons: np.ndarray,
    points: np.ndarray,
    directions: np.ndarray,
    next_vertex: np.ndarray,
    prev_vertex: np.ndarray,
    convex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    hard_noncooperative: bool,
    hard_lines: np.ndarray,
    index_buffer: np.ndarray,
    distance_buffer: np.ndarray,
    lines: np.ndarray,
    scratch: np.ndarray,
    line_agents: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int, int]:
    """Write the new velocity of each of the first ``n`` agents (only ``only_agent`` if >= 0)
    into ``out``, from agent i's ``nbr_count[i]`` neighbours ``nbr_idx[i]`` (nearest first);
    returns the last agent's ``(num_lines, num_obstacle_lines, num_hard_lines)``.

    Arguments as in :func:`_solve_all`, with its buffers (``index_buffer``, ``distance_buffer``:
    the tree's stack and sides, one more than its nodes, then the edges found; ``lines``,
    ``scratch``: neighbours plus edges plus hard lines, 4 columns; ``line_agents``:
    neighbours), reused from agent to agent. ``hard_lines`` (n, P, 4), or (0, 0, 4) for none,
    holds P extra half-planes per agent (NH-ORCA's trackable velocities,
    :mod:`orca_env.core.nonholonomic`), kept hard like the obstacle lines and placed after them.
    A non-empty ``line_agents`` receives each agent line's neighbour, in line order.
    ``horizons`` is (1 / time_step, 1 / time_horizon, time_horizon_obst, 1 / time_horizon_obst).

    A leaf (no reference counting of its arrays) with at most 30 arguments, hence ``horizons``
    as one array: measured, a call with 31 or more took about twice as long.
    """
    n_edges = points.shape[0]
    record = line_agents.shape[0] > 0
    tree_nodes = max(n_edges, 1) + 1
    tree_stack, edge_idx = index_buffer[:tree_nodes], index_buffer[tree_nodes:]
    tree_sides, edge_dist = distance_buffer[:tree_nodes], distance_buffer[tree_nodes:]
    num_hard_lines = hard_lines.shape[1] if hard_lines.shape[0] > 0 else 0
    inv_time_step, inv_time_horizon = horizons[0], horizons[1]
    time_horizon_obst, inv_time_horizon_obst = horizons[2], horizons[3]
    num_lines = num_obst = num_hard = 0
    for i in range(n):
        if only_agent >= 0 and i != only_agent:
            continue
        px, py = positions[i, 0], positions[i, 1]
        vx, vy = velocities[i, 0], velocities[i, 1]
        num_obst = 0
        if n_edges > 0:
            reach = time_horizon_obst * max_speed[i] + radius[i]
            num_edges = query_obstacle_neighbors(
                px=px,
                py=py,
                range_sq=reach * reach,
                points=points,
                next_vertex=next_vertex,
                tree_vertex=tree_vertex,
                tree_left=tree_left,
                tree_right=tree_right,
                tree_bounds=tree_bounds,
                stack=tree_stack,
                sides=tree_sides,
                nbr_idx=edge_idx,
                nbr_dist=edge_dist,
            )
            num_obst = obstacle_lines(
                pos_x=px,
                pos_y=py,
                vel_x=vx,
                vel_y=vy,
                radius=radius[i],
                inv_time_horizon_obst=inv_time_horizon_obst,
                neighbors=edge_idx,
                num_neighbors=num_edges,
                points=points,
                directions=directions,
                next_vertex=next_vertex,
                prev_vertex=prev_vertex,
                convex=convex,
                lines=lines,
            )
        for h in range(num_hard_lines):
            for c in range(4):
                lines[num_obst, c] = hard_lines[i, h, c]
            num_obst += 1
        num_lines = num_obst
        num_hard = num_obst
        # RVO2 order: agents nearest first. Kept hard: non-cooperative ones first (pass 0).
        for hard_pass in range(2 if hard_noncooperative else 1):
            for k in range(nbr_count[i]):
                j = nbr_idx[i, k]
                if hard_noncooperative and (share[j] >= NONCOOPERATIVE_SHARE) != (hard_pass == 0):
                    continue
                lpx, lpy, ldx, ldy = agent_line(
                    rel_px=positions[j, 0] - px,
                    rel_py=positions[j, 1] - py,
                    rel_vx=vx - velocities[j, 0],
                    rel_vy=vy - velocities[j, 1],
                    vel_x=vx,
                    vel_y=vy,
                    combined_radius=radius[i] + radius[j],
                    inv_time_horizon=inv_time_horizon,
                    inv_time_step=inv_time_step,
                    share=share[j],
                    tie_sign=1.0 if i < j else -1.0,
                )
                lines[num_lines, 0] = lpx
                lines[num_lines, 1] = lpy
                lines[num_lines, 2] = ldx
                lines[num_lines, 3] = ldy
                num_lines += 1
                if record:
                    line_agents[num_lines - num_obst - 1] = j
            if hard_pass == 0 and hard_noncooperative:
                num_hard = num_lines
        fail, rx, ry = linear_program2(
            lines=lines,
            num_lines=num_lines,
            radius=max_speed[i],
            opt_x=pref_velocities[i, 0],
            opt_y=pref_velocities[i, 1],
            direction_opt=False,
        )
        if fail < num_lines:
            keep_hard = num_hard
            if num_hard_lines > 0 and num_obst <= fail < num_hard:
                # The hard set itself is infeasible (typically an enlarged disc already
                # overlapping a non-cooperative one, whose escape the trackable set cannot
                # reach): linearProgram3 with it hard would keep a velocity that breaks it;
                # the lines against the non-cooperative entities become soft instead.
                keep_hard = num_obst
            rx, ry = linear_program3(
                lines=lines,
                num_lines=num_lines,
                num_obstacle_lines=keep_hard,
                begin_line=fail,
                radius=max_speed[i],
                rx=rx,
                ry=ry,
                scratch=scratch,
            )
            if fail < num_obst:
                rx, ry = _stop_if_obstacles_broken(lines, num_obst, rx, ry)
        # linearProgram3 can leave the disc by ~1e-7 through rounding: put it back.
        speed_sq = rx * rx + ry * ry
        if speed_sq > max_speed[i] * max_speed[i]:
            scale = max_speed[i] / math.sqrt(speed_sq)
            rx, ry = rx * scale, ry * scale
        elif speed_sq < TINY_SPEED_SQ:
            # Squares may have underflowed (see TINY_SPEED_SQ): compare the lengths themselves.
            speed = math.hypot(rx, ry)
            if speed > max_speed[i]:
                scale = max_speed[i] / speed
                rx, ry = rx * scale, ry * scale
        out[i, 0] = rx
        out[i, 1] = ry
    return num_lines, num_obst, num_hard


@compiled
def _solve_all(
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radius: np.ndarray,
    max_speed: np.ndarray,
    share: np.ndarray,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    points: np.ndarray,
    directions: np.ndarray,
    next_vertex: np.ndarray,
    prev_vertex: np.ndarray,
    convex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    hard_noncooperative: bool,
    hard_lines: np.ndarray,
    only_agent: int,
    out: np.ndarray,
) -> tuple[np.ndarray, int, np.ndarray]:
    """Write every agent's new velocity into ``out`` (N, 2).

    The arguments are the fields of :class:`SolverInputs` (units at :func:`orca_velocities`),
    its obstacles given as the arrays of :class:`PreparedObstacles`; :func:`_run_kernel` passes
    each from its named field.

    With ``hard_noncooperative`` the lines against non-cooperative neighbours (share 1) come
    right after the obstacle lines and linearProgram3 keeps them hard too (RVO2 relaxes them).
    ``hard_lines`` (N, P, 4), or (0, 0, 4) for none: P extra hard half-planes per agent, after
    its obstacle lines (see :func:`_solve_agents`).
    With ``only_agent >= 0`` just that agent is solved, and its lines, number of hard lines
    (obstacle lines, then the non-cooperative ones if kept hard) and agent neighbours in line
    order are returned (for inspection); otherwise empty arrays are returned.
    """
    n = positions.shape[0]
    nbr_idx, nbr_count = agent_neighbors(
        positions=positions,
        neighbor_dist=neighbor_dist,
        max_neighbors=max_neighbors,
        only_agent=only_agent,
    )
    k_cap = max(max_neighbors, 1)
    n_hard = hard_lines.shape[1] if hard_lines.shape[0] > 0 else 0
    index_buffer, distance_buffer, lines, scratch = _buffers(points.shape[0], k_cap, n_hard)
    line_agents = np.empty(k_cap if only_agent >= 0 else 0, dtype=np.int64)
    horizons = _horizons(time_step, time_horizon, time_horizon_obst)
    num_lines, num_obst, num_hard = _solve_agents(
        n,
        only_agent,
        positions,
        velocities,
        pref_velocities,
        radius,
        max_speed,
        share,
        nbr_idx,
        nbr_count,
        horizons,
        points,
        directions,
        next_vertex,
        prev_vertex,
        convex,
        tree_vertex,
        tree_left,
        tree_right,
        tree_bounds,
        hard_noncooperative,
        hard_lines,
        index_buffer,
        distance_buffer,
        lines,
        scratch,
        line_agents,
        out,
    )
    if only_agent < 0:
        return lines[:0].copy(), 0, line_agents[:0].copy()
    neighbors = line_agents[: num_lines - num_obst].copy()
    return lines[:num_lines].copy(), num_hard, neighbors


@compiled_inline
def _horizons(time_step: float, time_horizon: float, time_horizon_obst: float) -> np.ndarray:
    """:func:`_solve_agents`'s ``horizons``."""
    return np.array(
        [1.0 / time_step, 1.0 / time_horizon, time_horizon_obst, 1.0 / time_horizon_obst]
    )


@compiled_inline
def _buffers(
    n_edges: int, k_cap: int, n_hard: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_solve_agents`'s buffers for ``n_edges`` obstacle edges, ``k_cap`` agent
    neighbours and ``n_hard`` hard lines per agent: ``index_buffer``, ``distance_buffer``,
    ``lines``, ``scratch``."""
    m_cap = max(n_edges, 1)
    return (
        np.empty(2 * m_cap + 1, dtype=np.int64),
        np.empty(2 * m_cap + 1, dtype=np.float64),
        np.empty((k_cap + n_edges + n_hard, 4), dtype=np.float64),
        np.empty((k_cap + n_edges + n_hard, 4), dtype=np.float64),
    )


class SolverInputs(NamedTuple):
    """Validated, contiguous float64 solver inputs (see :func:`orca_velocities` for units)."""

    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    pref_velocities: NDArray[np.float64]
    radius: NDArray[np.float64]
    max_speed: NDArray[np.float64]
    share: NDArray[np.float64]
    time_step: float
    neighbor_dist: float
    max_neighbors: int
    time_horizon: float
    time_horizon_obst: float
    obstacles: PreparedObstacles
    hard_noncooperative: bool = False
    hard_lines: NDArray[np.float64] | None = None
    """(N, P, 4) extra hard half-planes per agent (stacked (G, N, P, 4) for
    :func:`solve_groups`), or None: NH-ORCA's trackable velocities."""


NO_HARD_LINES = np.zeros((0, 0, 4))
"""The kernels' ``hard_lines`` when there are none."""
NO_GROUP_HARD_LINES = np.zeros((0, 0, 0, 4))
""":func:`solve_groups`' ``hard_lines`` when there are none."""


class AgentParams(TypedDict):
    """Keyword arguments of :func:`orca_velocities` (and of the RVO2 reference's
    ``make_simulator``) that describe the agents, one value shared by all of them."""

    radius: float
    max_speed: float
    time_step: float
    neighbor_dist: float
    max_neighbors: int
    time_horizon: float
    time_horizon_obst: float


def _real_array(name: str, value: ArrayLike, expected: str) -> NDArray[np.float64]:
    """``value`` as float64; ValueError naming ``name`` unless it holds real numbers.

    Bools, strings, complex numbers and other objects are refused rather than converted
    (``"0.3"`` or ``True`` would otherwise pass silently as 0.3 or 1.0).
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be real numbers of shape {expected}: {exc}") from None
    if arr.dtype.kind not in "fiu":
        raise ValueError(
            f"{name} must be real numbers (int or float) of shape {expected}, "
            f"got {type(value).__name__} of dtype {arr.dtype}: {value!r}"
        )
    return arr.astype(np.float64, copy=False)


def _state_array(
    name: str, value: ArrayLike, n: int | None, bound: float, unit: str
) -> NDArray[np.float64]:
    arr = np.ascontiguousarray(_real_array(name, value, "(N, 2)"))
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        expected = "(N, 2)" if n is None else f"({n}, 2)"
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        agent = int(np.flatnonzero(~finite.all(axis=1))[0])
        raise ValueError(f"{name} contains NaN or infinite values (first at agent {agent})")
    too_big = np.abs(arr) > bound
    if too_big.any():
        agent = int(np.flatnonzero(too_big.any(axis=1))[0])
        raise ValueError(
            f"{name} must be within +-{bound:g} {unit} per component, got "
            f"{arr[agent].tolist()} at agent {agent}"
        )
    return arr


def _per_agent(name: str, value: ArrayLike, n: int, bound: float, unit: str) -> NDArray[np.float64]:
    arr = _real_array(name, value, "() or (N,)")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    if (arr < 0).any():
        agent = int(np.flatnonzero(arr < 0)[0])
        raise ValueError(f"{name} must be >= 0, got {arr[agent]} at agent {agent}")
    if (arr > bound).any():
        agent = int(np.flatnonzero(arr > bound)[0])
        raise ValueError(f"{name} must be <= {bound:g} {unit}, got {arr[agent]} at agent {agent}")
    return np.ascontiguousarray(arr)


def _scalar(name: str, value: float, *, positive: bool) -> float:
    arr = _real_array(name, value, "()")
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a single number, got shape {arr.shape}")
    x = float(arr)
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return x


def _time(name: str, value: float) -> float:
    x = _scalar(name, value, positive=True)
    lo, hi = TIME_RANGE
    if not lo <= x <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}] s, got {value!r}")
    return x


@compiled_leaf
def _all_in_range(
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radius: np.ndarray,
    max_speed: np.ndarray,
) -> bool:
    """Whether every value is finite and inside its valid range (one pass, no copies).

    (N, 2) positions within +-``MAX_COORDINATE``, velocities within +-``MAX_SPEED``, (N,) radius
    in [0, ``MAX_RADIUS``] and max_speed in [0, ``MAX_SPEED``]; NaN fails every comparison.
    """
    for i in range(positions.shape[0]):
        for d in range(2):
            if not (
                abs(positions[i, d]) <= MAX_COORDINATE
                and abs(velocities[i, d]) <= MAX_SPEED
                and abs(pref_velocities[i, d]) <= MAX_SPEED
            ):
                return False
        if not (0.0 <= radius[i] <= MAX_RADIUS and 0.0 <= max_speed[i] <= MAX_SPEED):
            return False
    return True


_FLOAT64 = np.dtype(np.float64)
_BOOL = np.dtype(np.bool_)


def _plain_state(value: object, n: int) -> bool:
    """Whether ``value`` is an (n, 2) float64 C-contiguous ndarray (used as it is)."""
    return (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == (n, 2)
        and value.flags.c_contiguous
    )


def _plain_number(value: object) -> bool:
    """Whether ``value`` is a Python float, a numpy float64 or a Python int that numpy reads as
    an int64 (not a bool): a number the full checks convert with ``float``."""
    kind = type(value)
    return kind is float or kind is np.float64 or (kind is int and -(2**63) <= value < 2**63)  # type: ignore[operator]


def _plain_per_agent(
    value: object, n: int, filled: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """``value`` as an (n,) float64 array: ``filled`` set to it when it is a plain number (see
    :func:`_plain_number`), ``value`` itself when it is an (n,) float64 C-contiguous ndarray;
    None otherwise. The range is checked later."""
    if _plain_number(value):
        filled.fill(value)
        return filled
    if (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == (n,)
        and value.flags.c_contiguous
    ):
        return value
    return None


def _validate_plain(
    positions: object,
    velocities: object,
    pref_velocities: object,
    radius: object,
    max_speed: object,
    time_step: object,
    neighbor_dist: object,
    max_neighbors: object,
    time_horizon: object,
    time_horizon_obst: object,
    obstacles: PreparedObstacles | Iterable[ArrayLike] | None,
    cooperative: object,
    hard_noncooperative: object,
) -> SolverInputs | None:
    """:func:`validate_inputs` for the common case, without copies or per-agent Python work.

    Returns the same :class:`SolverInputs` as the full checks when every state array is an
    (N, 2) float64 C-contiguous ndarray, ``radius`` and ``max_speed`` plain numbers or (N,)
    such arrays, the times and ``neighbor_dist`` plain numbers (see :func:`_plain_number`),
    ``max_neighbors`` a Python int, ``cooperative`` None or an (N,) bool array, and every value
    in range; None otherwise, and the full checks then run (and name what is wrong).
    """
    if type(positions) is not np.ndarray:
        return None
    n = positions.shape[0]
    if not (
        (hard_noncooperative is False or hard_noncooperative is True)
        and _plain_state(positions, n)
        and _plain_state(velocities, n)
        and _plain_state(pref_velocities, n)
        and type(max_neighbors) is int
        and max_neighbors >= 0
        and _plain_number(time_step)
        and _plain_number(neighbor_dist)
        and _plain_number(time_horizon)
        and _plain_number(time_horizon_obst)
    ):
        return None
    lo, hi = TIME_RANGE
    if not (
        lo <= time_step <= hi  # type: ignore[operator]
        and lo <= time_horizon <= hi  # type: ignore[operator]
        and lo <= time_horizon_obst <= hi  # type: ignore[operator]
        and 0.0 <= neighbor_dist < math.inf  # type: ignore[operator]
    ):
        return None
    per_agent = np.empty((3, n))  # radius, max_speed and share when given as numbers
    radius_arr = _plain_per_agent(radius, n, per_agent[0])
    max_speed_arr = _plain_per_agent(max_speed, n, per_agent[1])
    if radius_arr is None or max_speed_arr is None:
        return None
    if cooperative is None:
        share = per_agent[2]
        share.fill(COOPERATIVE_SHARE)
    elif (
        type(cooperative) is np.ndarray and cooperative.dtype is _BOOL and cooperative.shape == (n,)
    ):
        share = np.where(cooperative, COOPERATIVE_SHARE, NONCOOPERATIVE_SHARE)
    else:
        return None
    if not _all_in_range(positions, velocities, pref_velocities, radius_arr, max_speed_arr):
        return None
    return SolverInputs(
        positions,  # _plain_state checked these three
        velocities,  # type: ignore[arg-type]
        pref_velocities,  # type: ignore[arg-type]
        radius_arr,
        max_speed_arr,
        share,
        float(time_step),  # type: ignore[arg-type]
        float(neighbor_dist),  # type: ignore[arg-type]
        min(max_neighbors, max(n - 1, 0)),  # _neighbor_cap
        float(time_horizon),  # type: ignore[arg-type]
        float(time_horizon_obst),  # type: ignore[arg-type]
        prepare_obstacles(obstacles) if obstacles is not None else empty_obstacles(),
        hard_noncooperative,
    )


def validate_inputs(
    positions: ArrayLike,
    velocities: ArrayLike,
    pref_velocities: ArrayLike,
    *,
    radius: ArrayLike,
    max_speed: ArrayLike,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    obstacles: PreparedObstacles | Iterable[ArrayLike] = (),
    cooperative: ArrayLike | None = None,
    hard_noncooperative: bool = False,
) -> SolverInputs:
    """Check and convert :func:`orca_velocities` arguments (ValueError names the argument).

    Inputs that are already float64 C-contiguous arrays (and plain numbers) are checked in one
    compiled pass and used without copies; anything else goes through the full conversion.
    Either way every check applies and the result is the same.
    """
    plain = _validate_plain(
        positions,
        velocities,
        pref_velocities,
        radius,
        max_speed,
        time_step,
        neighbor_dist,
        max_neighbors,
        time_horizon,
        time_horizon_obst,
        obstacles,
        cooperative,
        hard_noncooperative,
    )
    if plain is not None:
        return plain
    return _validate_checked(
        positions,
        velocities,
        pref_velocities,
        radius,
        max_speed,
        time_step,
        neighbor_dist,
        max_neighbors,
        time_horizon,
        time_horizon_obst,
        obstacles,
        cooperative,
        hard_noncooperative,
    )


def _validate_checked(
    positions: ArrayLike,
    velocities: ArrayLike,
    pref_velocities: ArrayLike,
    radius: ArrayLike,
    max_speed: ArrayLike,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    obstacles: PreparedObstacles | Iterable[ArrayLike] | None,
    cooperative: ArrayLike | None,
    hard_noncooperative: bool,
) -> SolverInputs:
    """:func:`validate_inputs`'s full checks and conversions, for any input."""
    if not isinstance(hard_noncooperative, (bool, np.bool_)):
        raise ValueError(f"hard_noncooperative must be a bool, got {hard_noncooperative!r}")
    pos = _state_array("positions", positions, None, MAX_COORDINATE, "m")
    n = pos.shape[0]
    vel = _state_array("velocities", velocities, n, MAX_SPEED, "m/s")
    pref = _state_array("pref_velocities", pref_velocities, n, MAX_SPEED, "m/s")
    if isinstance(max_neighbors, (bool, np.bool_)) or not isinstance(
        max_neighbors, (int, np.integer)
    ):
        raise ValueError(f"max_neighbors must be an int, got {max_neighbors!r}")
    if max_neighbors < 0:
        raise ValueError(f"max_neighbors must be >= 0, got {max_neighbors}")
    if cooperative is None:
        share = np.full(n, COOPERATIVE_SHARE)
    else:
        coop = np.asarray(cooperative)
        if coop.shape != (n,) or coop.dtype != np.bool_:
            raise ValueError(
                f"cooperative must be a bool array of shape ({n},), got {coop.dtype} {coop.shape}"
            )
        share = np.where(coop, COOPERATIVE_SHARE, NONCOOPERATIVE_SHARE)
    return SolverInputs(
        positions=pos,
        velocities=vel,
        pref_velocities=pref,
        radius=_per_agent("radius", radius, n, MAX_RADIUS, "m"),
        max_speed=_per_agent("max_speed", max_speed, n, MAX_SPEED, "m/s"),
        share=share,
        time_step=_time("time_step", time_step),
        neighbor_dist=_scalar("neighbor_dist", neighbor_dist, positive=False),
        max_neighbors=_neighbor_cap(max_neighbors, n),
        time_horizon=_time("time_horizon", time_horizon),
        time_horizon_obst=_time("time_horizon_obst", time_horizon_obst),
        obstacles=prepare_obstacles(obstacles) if obstacles is not None else empty_obstacles(),
        hard_noncooperative=bool(hard_noncooperative),
    )


def _neighbor_cap(max_neighbors: int, n: int) -> int:
    """``max_neighbors`` capped at N - 1: no more neighbours exist, and the kernel's buffers are
    (N, max_neighbors)."""
    return min(int(max_neighbors), max(n - 1, 0))


def _run_kernel(
    inputs: SolverInputs, only_agent: int, out: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int, NDArray[np.int64]]:
    """Call the compiled kernel on ``inputs`` (see :func:`_solve_all`).

    The arguments go by position, in :func:`_solve_all`'s order, each named in a comment:
    numba's dispatcher spends about 2 us matching 23 keyword arguments, a tenth of a 12-agent
    call.
    """
    obstacles = inputs.obstacles
    return _solve_all(
        inputs.positions,  # positions
        inputs.velocities,  # velocities
        inputs.pref_velocities,  # pref_velocities
        inputs.radius,  # radius
        inputs.max_speed,  # max_speed
        inputs.share,  # share
        inputs.time_step,  # time_step
        inputs.neighbor_dist,  # neighbor_dist
        # Also for SolverInputs built directly (the world's), not by validate_inputs.
        _neighbor_cap(inputs.max_neighbors, inputs.positions.shape[0]),  # max_neighbors
        inputs.time_horizon,  # time_horizon
        inputs.time_horizon_obst,  # time_horizon_obst
        obstacles.points,  # points
        obstacles.directions,  # directions
        obstacles.next_vertex,  # next_vertex
        obstacles.prev_vertex,  # prev_vertex
        obstacles.convex,  # convex
        obstacles.tree_vertex,  # tree_vertex
        obstacles.tree_left,  # tree_left
        obstacles.tree_right,  # tree_right
        obstacles.tree_bounds,  # tree_bounds
        bool(inputs.hard_noncooperative),  # hard_noncooperative
        NO_HARD_LINES if inputs.hard_lines is None else inputs.hard_lines,  # hard_lines
        only_agent,  # only_agent
        out,  # out
    )


@compiled_leaf
def _all_finite(values: np.ndarray) -> bool:
    """Whether every entry of the (N, 2) array is finite."""
    for i in range(values.shape[0]):
        if not (math.isfinite(values[i, 0]) and math.isfinite(values[i, 1])):
            return False
    return True


def solve(inputs: SolverInputs) -> NDArray[np.float64]:
    """New velocities (N, 2) for already validated inputs; the hot path for callers that loop.

    The pre-validated entry point: nothing is checked. ``inputs`` comes from
    :func:`validate_inputs`, or is a :class:`SolverInputs` the caller built with the same
    contract: (N, 2) and (N,) C-contiguous float64 arrays, every value inside the ranges of
    :func:`orca_velocities`, ``share`` 0.5 (cooperative) or 1.0 per agent, and ``obstacles``
    from :func:`~orca_env.core.obstacles.prepare_obstacles`. Outside that contract the result
    is undefined.
    """
    out = np.empty_like(inputs.positions)
    _run_kernel(inputs, only_agent=-1, out=out)
    if not _all_finite(out):  # pragma: no cover - guarded by the fallbacks above
        agent = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise FloatingPointError(f"ORCA produced a non-finite velocity for agent {agent}")
    return out


def solve_agent(inputs: SolverInputs, agent: int) -> NDArray[np.float64]:
    """(2,) new velocity of one agent only, for validated inputs: what ``solve(inputs)[agent]``
    returns, without computing the others (a decentralised robot solving its own view)."""
    n = inputs.positions.shape[0]
    if not 0 <= agent < n:
        raise ValueError(f"agent must be in [0, {n}), got {agent}")
    out = np.zeros_like(inputs.positions)
    _run_kernel(inputs, only_agent=agent, out=out)
    if not np.isfinite(out[agent]).all():  # pragma: no cover - guarded by the fallbacks
        raise FloatingPointError(f"ORCA produced a non-finite velocity for agent {agent}")
    return out[agent].copy()


@compiled
def _solve_groups(
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radius: np.ndarray,
    max_speed: np.ndarray,
    share: np.ndarray,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    points: np.ndarray,
    directions: np.ndarray,
    next_vertex: np.ndarray,
    prev_vertex: np.ndarray,
    convex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    hard_noncooperative: bool,
    hard_lines: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write group g's new velocities into ``out[g]`` (G, n, 2): :func:`_solve_all` on each
    group's rows of the (G, n, ...) arrays (``hard_lines`` (G, n, P, 4), or (0, 0, 0, 4) for
    none); see :func:`solve_groups`."""
    none = np.zeros((0, 0, 4))
    for g in range(positions.shape[0]):
        group_lines = hard_lines[g] if hard_lines.shape[0] > 0 else none
        _solve_all(
            positions[g],
            velocities[g],
            pref_velocities[g],
            radius[g],
            max_speed[g],
            share[g],
            time_step,
            neighbor_dist,
            max_neighbors,
            time_horizon,
            time_horizon_obst,
            points,
            directions,
            next_vertex,
            prev_vertex,
            convex,
            tree_vertex,
            tree_left,
            tree_right,
            tree_bounds,
            hard_noncooperative,
            group_lines,
            -1,
            out[g],
        )


def solve_groups(inputs: SolverInputs) -> NDArray[np.float64]:
    """(G, n, 2) new velocities of G independent groups of n agents in one compiled call: row
    g is ``solve`` of group g, bit for bit (E copies of a scene solved at once).

    The pre-validated entry point, like :func:`solve`: ``inputs`` holds (G, n, 2) and (G, n)
    C-contiguous float64 arrays (the groups stacked), the scalars and obstacles shared by
    every group, all inside :func:`solve`'s contract; nothing is checked.
    """
    out = np.empty_like(inputs.positions)
    obstacles = inputs.obstacles
    _solve_groups(
        inputs.positions,
        inputs.velocities,
        inputs.pref_velocities,
        inputs.radius,
        inputs.max_speed,
        inputs.share,
        inputs.time_step,
        inputs.neighbor_dist,
        _neighbor_cap(inputs.max_neighbors, inputs.positions.shape[1]),
        inputs.time_horizon,
        inputs.time_horizon_obst,
        obstacles.points,
        obstacles.directions,
        obstacles.next_vertex,
        obstacles.prev_vertex,
        obstacles.convex,
        obstacles.tree_vertex,
        obstacles.tree_left,
        obstacles.tree_right,
        obstacles.tree_bounds,
        bool(inputs.hard_noncooperative),
        NO_GROUP_HARD_LINES if inputs.hard_lines is None else inputs.hard_lines,
        out,
    )
    if not _all_finite(out.reshape(-1, 2)):  # pragma: no cover - as in solve
        raise FloatingPointError("ORCA produced a non-finite velocity")
    return out


@compiled
def _solve_views(
    agents: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radius: np.ndarray,
    max_speed: np.ndarray,
    share: np.ndarray,
    visible: np.ndarray,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    points: np.ndarray,
    directions: np.ndarray,
    next_vertex: np.ndarray,
    prev_vertex: np.ndarray,
    convex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    hard_noncooperative: bool,
    hard_lines: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write each view's own new velocity into ``out`` (A, 2); see :func:`solve_views`.

    View ``a`` is gathered into buffers shared by all views (its agent first, then the visible
    entities in index order), its agent's neighbours found as :func:`agent_neighbors` finds
    them, and solved by :func:`_solve_agents` for that agent only: what :func:`solve_agent`
    gives for agent 0 of the gathered inputs.
    """
    num_entities = visible.shape[1]
    # One set of buffers for every view (sized for a view of all E entities): a view is a
    # small problem, and allocating its arrays cost about as much as solving it.
    members = np.empty(num_entities, dtype=np.int64)
    sub_positions = np.empty((num_entities, 2), dtype=np.float64)
    sub_velocities = np.empty((num_entities, 2), dtype=np.float64)
    sub_radius = np.empty(num_entities, dtype=np.float64)
    sub_share = np.empty(num_entities, dtype=np.float64)
    k_cap = max(min(max_neighbors, num_entities - 1), 1)
    nbr = np.empty((1, k_cap + 1), dtype=np.int64)  # one more: nearest_agents_unless_tied
    nbr_count = np.empty(1, dtype=np.int64)
    # The view's own agent's rows: the only ones of these _solve_agents reads.
    own_pref = np.empty((1, 2), dtype=np.float64)
    own_max_speed = np.empty(1, dtype=np.float64)
    own_out = np.empty((1, 2), dtype=np.float64)
    no_line_agents = np.empty(0, dtype=np.int64)
    horizons = _horizons(time_step, time_horizon, time_horizon_obst)
    nbr_dist = np.empty(k_cap + 1, dtype=np.float64)
    n_hard = hard_lines.shape[1] if hard_lines.shape[0] > 0 else 0
    index_buffer, distance_buffer, lines, scratch = _buffers(points.shape[0], k_cap, n_hard)
    own_hard = np.empty((1 if n_hard > 0 else 0, n_hard, 4), dtype=np.float64)
    for a in range(agents.shape[0]):
        own = agents[a]
        members[0] = own
        k = 1
        for e in range(num_entities):
            if e != own and visible[a, e]:
                members[k] = e
                k += 1
        for t in range(k):
            e = members[t]
            sub_positions[t, 0] = positions[a, e, 0]
            sub_positions[t, 1] = positions[a, e, 1]
            sub_velocities[t, 0] = velocities[a, e, 0]
            sub_velocities[t, 1] = velocities[a, e, 1]
            sub_radius[t] = radius[a, e]
            sub_share[t] = share[a, e]
        # agent_neighbors(sub_positions[:k], ..., only_agent=0): a scan of the view, or the
        # grid itself where two neighbours are equally far (its scan order decides them).
        view_neighbors = min(max_neighbors, k - 1)  # _neighbor_cap
        found = 0
        if view_neighbors > 0 and neighbor_dist > 0.0:
            found = nearest_agents_unless_tied(
                0, sub_positions, k, neighbor_dist, view_neighbors, nbr[0], nbr_dist
            )
        if found < 0:
            grid_idx, grid_count = agent_neighbors(
                sub_positions[:k], neighbor_dist, view_neighbors, 0
            )
            found = grid_count[0]
            nbr[0, :found] = grid_idx[0, :found]
        nbr_count[0] = found
        own_pref[0, 0] = pref_velocities[a, 0]
        own_pref[0, 1] = pref_velocities[a, 1]
        own_max_speed[0] = max_speed[a]
        for h in range(n_hard):
            for c in range(4):
                own_hard[0, h, c] = hard_lines[a, h, c]
        _solve_agents(
            1,
            0,
            sub_positions,
            sub_velocities,
            own_pref,
            sub_radius,
            own_max_speed,
            sub_share,
            nbr,
            nbr_count,
            horizons,
            points,
            directions,
            next_vertex,
            prev_vertex,
            convex,
            tree_vertex,
            tree_left,
            tree_right,
            tree_bounds,
            hard_noncooperative,
            own_hard,
            index_buffer,
            distance_buffer,
            lines,
            scratch,
            no_line_agents,
            own_out,
        )
        out[a, 0] = own_out[0, 0]
        out[a, 1] = own_out[0, 1]


def solve_views(
    agents: NDArray[np.int64],
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    pref_velocities: NDArray[np.float64],
    radius: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    share: NDArray[np.float64],
    visible: NDArray[np.bool_],
    *,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    obstacles: PreparedObstacles,
    hard_noncooperative: bool = False,
    hard_lines: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """(A, 2) new velocities (m/s) of A agents, each solving its own view of E entities.

    View ``a`` is agent ``agents[a]``'s estimate of every entity: the result row is what
    :func:`solve_agent` returns for agent 0 of the :class:`SolverInputs` holding entity
    ``agents[a]`` first, then the entities with ``visible[a]`` True in index order (the agent
    itself skipped), with every row's ``max_speed[a]`` and the other entities' preferred
    velocities equal to their velocities (a decentralised robot solving what it sees). All views
    are solved in one compiled call, bit for bit as one :func:`solve_agent` call each.

    The pre-validated entry point, like :func:`solve`: nothing is checked, the arrays must be
    C-contiguous, of the dtypes and shapes below, with values inside the ranges of
    :func:`orca_velocities`.

    Args:
        agents: (A,) int64, each view's own entity index.
        positions: (A, E, 2) m.
        velocities: (A, E, 2) m/s, the lines are built from these
            (``velocities[a, agents[a]]`` is the agent's own velocity).
        pref_velocities: (A, 2) m/s, each view's own preferred velocity.
        radius: (A, E) m.
        max_speed: (A,) m/s, each view's own speed limit.
        share: (A, E) float64, 0.5 (cooperative) or 1.0 per entity, as in :class:`SolverInputs`.
        visible: (A, E) bool, the entities each agent avoids.
        time_step: as in :func:`orca_velocities`, shared by every view; so are the next five.
        neighbor_dist: as in :func:`orca_velocities`.
        max_neighbors: as in :func:`orca_velocities`.
        time_horizon: as in :func:`orca_velocities`.
        time_horizon_obst: as in :func:`orca_velocities`.
        hard_noncooperative: as in :func:`orca_velocities`.
        obstacles: from :func:`~orca_env.core.obstacles.prepare_obstacles`.
        hard_lines: (A, P, 4) C-contiguous float64, P extra half-planes (point, unit
            direction, permitted to the left) each view's agent must keep, like its obstacle
            lines (NH-ORCA's trackable velocities); None: none.
    """
    out = np.empty((agents.shape[0], 2))
    _solve_views(
        agents,
        positions,
        velocities,
        pref_velocities,
        radius,
        max_speed,
        share,
        visible,
        float(time_step),
        float(neighbor_dist),
        int(max_neighbors),
        float(time_horizon),
        float(time_horizon_obst),
        obstacles.points,
        obstacles.directions,
        obstacles.next_vertex,
        obstacles.prev_vertex,
        obstacles.convex,
        obstacles.tree_vertex,
        obstacles.tree_left,
        obstacles.tree_right,
        obstacles.tree_bounds,
        bool(hard_noncooperative),
        NO_HARD_LINES if hard_lines is None else hard_lines,
        out,
    )
    if not _all_finite(out):  # pragma: no cover - guarded by the fallbacks of the kernel
        view = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise FloatingPointError(f"ORCA produced a non-finite velocity for view {view}")
    return out


def orca_velocities(
    positions: ArrayLike,
    velocities: ArrayLike,
    pref_velocities: ArrayLike,
    *,
    radius: ArrayLike,
    max_speed: ArrayLike,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    obstacles: PreparedObstacles | Iterable[ArrayLike] = (),
    cooperative: ArrayLike | None = None,
    hard_noncooperative: bool = False,
) -> NDArray[np.float64]:
    """The velocity RVO2's ``Agent::computeNewVelocity`` chooses for every agent, in float64.

    Every number must be a real number (int or float, numpy or Python); bools, strings and
    complex numbers are refused, not converted. Valid ranges (chosen so that every product the
    solver forms stays finite and no square underflows; outside them ValueError names the
    argument; the bounds are defined in :mod:`orca_env.core.constants`):

    - ``positions`` and obstacle vertices: |x|, |y| <= 1e7 m (``MAX_COORDINATE``; projected map
      coordinates fit); obstacle edges >= 1e-6 m (``MIN_EDGE_LENGTH``).
    - ``velocities``, ``pref_velocities``: |component| <= 1e6 m/s; ``max_speed`` in [0, 1e6]
      m/s (``MAX_SPEED``); ``radius`` in [0, 1e6] m (``MAX_RADIUS``).
    - ``time_step``, ``time_horizon``, ``time_horizon_obst``: in [1e-9, 1e9] s (``TIME_RANGE``).
    - ``neighbor_dist``: finite and >= 0; ``max_neighbors``: an int >= 0, used as
      ``min(max_neighbors, N - 1)`` (there are no more neighbours than that, and the work
      buffers are (N, max_neighbors)).

    Args:
        positions: (N, 2) agent positions, m.
        velocities: (N, 2) current velocities, m/s (the ORCA lines are built from these).
        pref_velocities: (N, 2) preferred velocities, m/s.
        radius: agent radius, m; a scalar or (N,).
        max_speed: the speed limit, m/s; a scalar or (N,).
        time_step: simulation step, s; used when two discs already overlap (RVO2 then asks
            them to separate within one step).
        neighbor_dist: agents closer than this are considered, m.
        max_neighbors: at most this many nearest agents are considered (capped at N - 1).
        time_horizon: agent-agent horizon tau, s.
        time_horizon_obst: agent-obstacle horizon, s; obstacle edges within
            ``time_horizon_obst * max_speed + radius`` are considered.
        obstacles: a sequence of (K, 2) vertex arrays, counter-clockwise (K = 2: a segment), or a
            :class:`~orca_env.core.obstacles.PreparedObstacles` built once and reused. Clockwise,
            self-intersecting or degenerate polygons are rejected with ValueError.
        cooperative: (N,) bool, default all True. Agent i takes half of the escape vector u
            against a cooperative neighbour (ORCA) and all of it against a non-cooperative one
            (the paper's Eq. 5).
        hard_noncooperative: when the half-planes are infeasible, RVO2's linearProgram3 keeps
            the obstacle lines hard and relaxes every agent line (default, False). True keeps
            the lines against non-cooperative neighbours hard as well: they will not yield, so
            relaxing them means planning a contact.

    Returns:
        (N, 2) float64 new velocities, m/s, each within its agent's max-speed disc.

    Raises:
        ValueError: a wrong shape, a value that is not a real number (bool, string, complex),
            a NaN or infinite value, a value outside the valid ranges above (a negative radius
            or speed, a non-positive time included), or an invalid polygon; the message names
            the argument (``obstacles[k]`` for a polygon).
    """
    # validate_inputs, one call shorter (this is the hot path of callers that loop).
    args = (
        positions,
        velocities,
        pref_velocities,
        radius,
        max_speed,
        time_step,
        neighbor_dist,
        max_neighbors,
        time_horizon,
        time_horizon_obst,
        obstacles,
        cooperative,
        hard_noncooperative,
    )
    inputs = _validate_plain(*args)
    if inputs is None:
        inputs = _validate_checked(*args)
    return solve(inputs)


def orca_lines(
    agent: int, inputs: SolverInputs
) -> tuple[NDArray[np.float64], int, NDArray[np.int64]]:
    """The half-planes agent ``agent`` solves over, for inspection and tests.

    Returns:
        lines: (L, 4) rows ``(px, py, dx, dy)``; the permitted side is left of the direction.
        num_hard_lines: the first this many rows are kept hard by linearProgram3: the
            obstacle lines, then (with ``hard_noncooperative``) the lines against
            non-cooperative agents, nearest first; the rest come from agents, nearest first.
        neighbors: indices of the agents behind the agent rows, in the same order.
    """
    n = inputs.positions.shape[0]
    if not 0 <= agent < n:
        raise ValueError(f"agent must be in [0, {n}), got {agent}")
    return _run_kernel(inputs, only_agent=agent, out=np.empty_like(inputs.positions))
