"""Task logic: each robot's current target and preferred velocity, and when it is done.

The task belongs to the scene, not to the policy. Progress (phase changes, arrival) is judged on
the true state, like a referee; the preferred velocity handed to the robot is computed from its
own *measured* position, so it carries no true state.

``approach_orbit_return`` (the paper's scenes 1 and 3), per robot:

1. approach: head for the nearest point of the orbit ring (radius ``orbit_ring`` around
   ``center``) until closer than ``orbit_radius`` to the centre;
2. orbit: circle the centre counter-clockwise at ``orbit_speed``, steered back to the ring
   (radial gain 1/s), until the angle swept around the centre reaches ``orbit_turns`` turns;
3. return: go back to the start; done within ``goal_tolerance`` of it.

``goto``: go to the goal. ``waypoints``: visit the waypoints in order; done at the last.
Going to a point, the preferred speed is ``max_speed``, slowing linearly inside
``max_speed * ARRIVAL_TIME`` of the point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orca_env.scenes.spec import TaskSpec

ARRIVAL_TIME = 1.0
"""s: a robot going to a point slows down over its last ``max_speed * ARRIVAL_TIME`` metres."""

APPROACH, ORBIT, RETURN, DONE = 0, 1, 2, 3
"""Phases of ``approach_orbit_return``; ``goto`` uses 0 then DONE, ``waypoints`` the index."""


@dataclass
class TaskState:
    """Per-robot progress: (N,) arrays."""

    phase: NDArray[np.int64]
    swept: NDArray[np.float64]
    last_angle: NDArray[np.float64]
    done: NDArray[np.bool_]
    done_time: NDArray[np.float64]


def _done_phase(task: TaskSpec) -> int:
    if task.kind == "waypoints":
        return int(np.asarray(task.waypoints).shape[1])
    return DONE


def new_state(task: TaskSpec, starts: NDArray[np.float64]) -> TaskState:
    """Everyone at the first phase."""
    n = starts.shape[0]
    rel = starts - task.center
    return TaskState(
        phase=np.zeros(n, dtype=np.int64),
        swept=np.zeros(n),
        last_angle=np.arctan2(rel[:, 1], rel[:, 0]),
        done=np.zeros(n, dtype=bool),
        done_time=np.full(n, np.inf),
    )


def targets(
    task: TaskSpec,
    state: TaskState,
    positions: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """(N, 2) the point each robot is heading for now (m); in orbit, its point on the ring."""
    if task.kind == "goto":
        return np.asarray(goals, dtype=np.float64).copy()
    if task.kind == "waypoints":
        wp = np.asarray(task.waypoints, dtype=np.float64)
        idx = np.minimum(state.phase, wp.shape[1] - 1)
        return wp[np.arange(wp.shape[0]), idx]
    rel = positions - task.center
    dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    unit = rel / np.maximum(dist, 1e-9)[:, None]
    ring_point = task.center + task.orbit_ring * unit
    return np.where((state.phase >= RETURN)[:, None], starts, ring_point)


def _toward(points: NDArray, positions: NDArray, max_speed: NDArray) -> NDArray:
    offset = points - positions
    dist = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    speed = np.minimum(max_speed, dist / ARRIVAL_TIME)
    return offset * (speed / np.maximum(dist, 1e-12))[:, None]


def preferred_velocities(
    task: TaskSpec,
    state: TaskState,
    positions: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """(N, 2) m/s preferred velocities from the given (measured) positions; zero when done."""
    target = targets(task, state, positions, starts, goals)
    pref = _toward(target, positions, max_speed)
    if task.kind == "approach_orbit_return":
        orbiting = state.phase == ORBIT
        if orbiting.any():
            rel = positions[orbiting] - task.center
            dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
            unit = rel / np.maximum(dist, 1e-9)[:, None]
            tangent = np.column_stack([-unit[:, 1], unit[:, 0]])
            radial = (task.orbit_ring - dist)[:, None] * unit
            v = task.orbit_speed * tangent + radial
            norm = np.sqrt(np.einsum("ij,ij->i", v, v))
            limit = max_speed[orbiting]
            pref[orbiting] = v * np.minimum(1.0, limit / np.maximum(norm, 1e-12))[:, None]
    pref[state.done] = 0.0
    return pref


def advance(
    task: TaskSpec,
    state: TaskState,
    true_positions: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
    time: float,
) -> NDArray[np.bool_]:
    """Update phases from the true positions at ``time`` (s); returns who finished just now."""
    tol_sq = task.goal_tolerance**2
    before = state.done.copy()
    if task.kind == "approach_orbit_return":
        rel = true_positions - task.center
        angle = np.arctan2(rel[:, 1], rel[:, 0])
        dist_sq = np.einsum("ij,ij->i", rel, rel)
        step = np.angle(np.exp(1j * (angle - state.last_angle)))
        orbiting = state.phase == ORBIT
        state.swept[orbiting] += step[orbiting]
        state.last_angle = angle
        start_orbit = (state.phase == APPROACH) & (dist_sq < task.orbit_radius**2)
        state.phase[start_orbit] = ORBIT
        state.swept[start_orbit] = 0.0
        state.phase[orbiting & (state.swept >= 2 * np.pi * task.orbit_turns)] = RETURN
        home = starts - true_positions
        arrived = (state.phase == RETURN) & (np.einsum("ij,ij->i", home, home) <= tol_sq)
        state.phase[arrived] = DONE
    elif task.kind == "goto":
        off = np.asarray(goals) - true_positions
        state.phase[np.einsum("ij,ij->i", off, off) <= tol_sq] = DONE
    else:
        wp = np.asarray(task.waypoints, dtype=np.float64)
        last = wp.shape[1]
        active = state.phase < last
        idx = np.minimum(state.phase, last - 1)
        off = wp[np.arange(wp.shape[0]), idx] - true_positions
        state.phase[active & (np.einsum("ij,ij->i", off, off) <= tol_sq)] += 1
    state.done = state.phase >= _done_phase(task)
    finished = state.done & ~before
    state.done_time[finished] = time
    return finished
