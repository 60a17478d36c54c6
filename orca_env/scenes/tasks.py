"""Task logic: each robot's current target and preferred velocity, and when it is done.

The task belongs to the scene, not to the policy. Progress (phase changes, arrival) is judged on
the true state, like a referee; the preferred velocity handed to the robot is computed from its
own *measured* position, so it carries no true state.

``approach_orbit_return`` (the paper's scenes 1 and 3), per robot:

1. approach: head for the nearest point of the orbit ring (radius ``orbit_ring`` around
   ``center``) until closer than ``orbit_radius`` to the centre;
2. orbit: circle the centre counter-clockwise at ``orbit_speed``, steered back to the ring
   (radial gain 1/s), until the angle swept around the centre reaches ``orbit_turns`` turns.
   The orbit is paced: a step counts at most the angle that orbiting on the ring at
   ``orbit_speed`` sweeps, so circling faster than asked (or cutting inside the ring) does
   not end it sooner;
3. return: go back to the start; done within ``goal_tolerance`` of it.

``goto``: go to the goal. ``waypoints``: visit the waypoints in order; done at the last.
Going to a point, the preferred speed is ``max_speed``, slowing linearly inside
``max_speed * ARRIVAL_TIME`` of the point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_leaf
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


_KIND_CODE = {"approach_orbit_return": 0, "goto": 1, "waypoints": 2}


def _done_phase(task: TaskSpec) -> int:
    if task.kind == "waypoints":
        return int(np.asarray(task.waypoints).shape[1])
    return DONE


_ArraysEntry = tuple[
    TaskSpec, Any, Any, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
]
_ARRAYS_CACHE: dict[tuple[int, int, int], _ArraysEntry] = {}
"""The last :func:`_arrays` results by the identity of their arguments (kept alive by the entry,
so an id is not reused while cached): a step asks for the same ones four times. A task's
waypoints that needed a copy (another dtype, or tiled for several copies) are read once per
entry: the task's arrays are not to be changed in place."""
_ARRAYS_CACHE_SIZE = 32


def _arrays(
    task: TaskSpec, starts: NDArray[np.float64], goals: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(center, goals, waypoints) as float64 arrays of fixed rank for the compiled kernels.

    ``starts`` may stack several copies of the scene's robots (E * N rows, the batched env):
    the task's per-robot waypoints then repeat for every copy."""
    key = (id(task), id(starts), id(goals))
    entry = _ARRAYS_CACHE.get(key)
    if entry is not None and entry[0] is task and entry[1] is starts and entry[2] is goals:
        return entry[3]
    arrays = _make_arrays(task, starts, goals)
    if len(_ARRAYS_CACHE) >= _ARRAYS_CACHE_SIZE:
        _ARRAYS_CACHE.clear()
    _ARRAYS_CACHE[key] = (task, starts, goals, arrays)
    return arrays


def _make_arrays(
    task: TaskSpec, starts: NDArray[np.float64], goals: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    n = starts.shape[0]
    g = starts if goals is None else np.asarray(goals, dtype=np.float64)
    wp = task.waypoints
    waypoints = np.zeros((n, 1, 2)) if wp is None else np.asarray(wp, dtype=np.float64)
    if waypoints.shape[0] != n:
        waypoints = np.tile(waypoints, (n // waypoints.shape[0], 1, 1))
    return np.asarray(task.center, dtype=np.float64), g, waypoints


@compiled_leaf
def _targets_and_prefs(
    kind: int,
    phase: np.ndarray,
    done: np.ndarray,
    positions: np.ndarray,
    max_speed: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    waypoints: np.ndarray,
    center: np.ndarray,
    orbit_ring: float,
    orbit_speed: float,
    arrival_time: float,
    target: np.ndarray,
    pref: np.ndarray,
) -> None:
    """Into ``target`` and ``pref`` (N, 2), the latter zeros on entry (left so where done)."""
    n = positions.shape[0]
    for i in range(n):
        px, py = positions[i, 0], positions[i, 1]
        if kind == 1:
            tx, ty = goals[i, 0], goals[i, 1]
        elif kind == 2:
            w = min(phase[i], waypoints.shape[1] - 1)
            tx, ty = waypoints[i, w, 0], waypoints[i, w, 1]
        else:
            rx, ry = px - center[0], py - center[1]
            dist = max(math.sqrt(rx * rx + ry * ry), 1e-9)
            ux, uy = rx / dist, ry / dist
            if phase[i] >= RETURN:
                tx, ty = starts[i, 0], starts[i, 1]
            else:
                tx, ty = center[0] + orbit_ring * ux, center[1] + orbit_ring * uy
        target[i, 0], target[i, 1] = tx, ty
        if done[i]:
            continue
        if kind == 0 and phase[i] == ORBIT:
            rx, ry = px - center[0], py - center[1]
            dist = math.sqrt(rx * rx + ry * ry)
            ux, uy = rx / max(dist, 1e-9), ry / max(dist, 1e-9)
            vx = orbit_speed * -uy + (orbit_ring - dist) * ux
            vy = orbit_speed * ux + (orbit_ring - dist) * uy
            norm = math.sqrt(vx * vx + vy * vy)
            scale = min(1.0, max_speed[i] / max(norm, 1e-12))
            pref[i, 0], pref[i, 1] = vx * scale, vy * scale
            continue
        ox, oy = tx - px, ty - py
        dist = math.sqrt(ox * ox + oy * oy)
        speed = min(max_speed[i], dist / arrival_time)
        scale = speed / max(dist, 1e-12)
        pref[i, 0], pref[i, 1] = ox * scale, oy * scale


def targets_and_preferred(
    task: TaskSpec,
    state: TaskState,
    positions: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(:func:`targets`, :func:`preferred_velocities`) in one compiled pass."""
    center, g, waypoints = _arrays(task, starts, goals)
    n = positions.shape[0]
    target, pref = np.empty((n, 2)), np.zeros((n, 2))
    _targets_and_prefs(
        _KIND_CODE[task.kind],
        state.phase,
        state.done,
        np.ascontiguousarray(positions, float),
        np.ascontiguousarray(max_speed, float),
        starts,
        g,
        waypoints,
        center,
        float(task.orbit_ring),
        float(task.orbit_speed),
        ARRIVAL_TIME,
        target,
        pref,
    )
    return target, pref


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
    speed = np.ones(positions.shape[0])
    return targets_and_preferred(task, state, positions, speed, starts, goals)[0]


def preferred_velocities(
    task: TaskSpec,
    state: TaskState,
    positions: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """(N, 2) m/s preferred velocities from the given (measured) positions; zero when done."""
    return targets_and_preferred(task, state, positions, max_speed, starts, goals)[1]


@compiled_leaf
def _advance(
    kind: int,
    phase: np.ndarray,
    swept: np.ndarray,
    last_angle: np.ndarray,
    positions: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    waypoints: np.ndarray,
    center: np.ndarray,
    orbit_radius: float,
    orbit_turns: float,
    tolerance: float,
    done_phase: int,
    max_sweep: float,
    was_done: np.ndarray,
    done: np.ndarray,
    finished: np.ndarray,
    done_time: np.ndarray,
    time: float,
    times: np.ndarray,
) -> None:
    """Phases, swept angles and last angles in place; then into ``done`` and ``finished`` (N,)
    who is done and who finished in this step (done now, not in ``was_done``), and their
    ``done_time``: each robot's ``times[i]`` where ``times`` has N rows, else ``time``."""
    tol_sq = tolerance * tolerance
    per_robot = times.shape[0] > 0
    for i in range(positions.shape[0]):
        px, py = positions[i, 0], positions[i, 1]
        if kind == 0:
            rx, ry = px - center[0], py - center[1]
            angle = math.atan2(ry, rx)
            step = (angle - last_angle[i] + math.pi) % (2.0 * math.pi) - math.pi
            last_angle[i] = angle
            if phase[i] == ORBIT:
                swept[i] += min(step, max_sweep)
                if swept[i] >= 2.0 * math.pi * orbit_turns:
                    phase[i] = RETURN
            elif phase[i] == APPROACH and rx * rx + ry * ry < orbit_radius * orbit_radius:
                phase[i] = ORBIT
                swept[i] = 0.0
            if phase[i] == RETURN:
                hx, hy = starts[i, 0] - px, starts[i, 1] - py
                if hx * hx + hy * hy <= tol_sq:
                    phase[i] = DONE
        elif kind == 1:
            gx, gy = goals[i, 0] - px, goals[i, 1] - py
            if phase[i] < DONE and gx * gx + gy * gy <= tol_sq:
                phase[i] = DONE
        elif phase[i] < done_phase:
            w = phase[i]
            wx, wy = waypoints[i, w, 0] - px, waypoints[i, w, 1] - py
            if wx * wx + wy * wy <= tol_sq:
                phase[i] += 1
    for i in range(positions.shape[0]):
        done[i] = phase[i] >= done_phase
        finished[i] = done[i] and not was_done[i]
        if finished[i]:
            done_time[i] = times[i] if per_robot else time


def orbit_sweep_per_step(task: TaskSpec, time_step: float) -> float:
    """rad: the angle a robot orbiting on the ring at the task's ``orbit_speed`` sweeps in
    ``time_step`` s, the most one step of the orbit counts (:func:`advance`)."""
    return float(task.orbit_speed) * float(time_step) / float(task.orbit_ring)


def advance(
    task: TaskSpec,
    state: TaskState,
    true_positions: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
    time: float | NDArray[np.float64],
    time_step: float | None = None,
) -> NDArray[np.bool_]:
    """Update phases from the true positions at ``time`` (s; or (N,), each robot's clock);
    returns who finished just now.

    With ``time_step`` (s, the step just taken) an orbiting robot's swept angle grows by at
    most what orbiting on the ring at ``orbit_speed`` sweeps in a step
    (``orbit_speed * time_step / orbit_ring`` rad, :func:`orbit_sweep_per_step`): the orbit is
    done as the task asks, and circling faster, or inside the ring, does not end it sooner.
    Without it the angle counts as swept (no pace).
    """
    center, g, waypoints = _arrays(task, starts, goals)
    done_phase = _done_phase(task)
    max_sweep = math.inf if time_step is None else orbit_sweep_per_step(task, time_step)
    n = state.phase.shape[0]
    done, finished = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    per_robot = isinstance(time, np.ndarray)
    _advance(
        _KIND_CODE[task.kind],
        state.phase,
        state.swept,
        state.last_angle,
        np.ascontiguousarray(true_positions, float),
        starts,
        g,
        waypoints,
        center,
        float(task.orbit_radius),
        float(task.orbit_turns),
        float(task.goal_tolerance),
        done_phase,
        max_sweep,
        state.done,
        done,
        finished,
        state.done_time,
        0.0 if per_robot else float(time),
        np.ascontiguousarray(time, float) if per_robot else _NO_ROWS,
    )
    state.done = done
    return finished


_NO_ROWS = np.zeros(0)
"""The ``times`` of :func:`_advance` when every robot has the same clock."""
