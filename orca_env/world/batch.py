"""E copies of one scene's :class:`~orca_env.world.World`, their true state stacked.

:class:`BatchedWorld` steps every copy with the operations of :meth:`World.step`, on arrays
with a leading copy axis ((E, N, 2) positions, ...) or on the copies' robots stacked as E * N
rows, so copy k's state is bit for bit that of a :class:`World` stepped alone with the same
commands and generator. What stays per copy, in Python: the dynamic obstacles' scripted
motions (each copy's :class:`~orca_env.world.dynamic_obstacles.DynamicObstacles`, whose arrays
are views of the batch's), the reset (each copy's :class:`World`, whose state is then copied
in), and RVO2-style finished robots (``finished_robots = "rvo2"``), which solve ORCA per copy.
"""

from __future__ import annotations

import copy as copy_module
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orca_env.core.constants import COOPERATIVE_SHARE
from orca_env.core.proximity import update_contacts_batch
from orca_env.core.solver import SolverInputs, solve
from orca_env.scenes import tasks
from orca_env.scenes.spec import Scene
from orca_env.world import dynamics as dyn
from orca_env.world.collisions import (
    CONTACT_TOLERANCE,
    DEEP_CONTACT_DEPTH,
    CollisionTracker,
    ContactCounts,
)
from orca_env.world.world import World

__all__ = ["BatchStepResult", "BatchedWorld"]


@dataclass
class BatchStepResult:
    """What one step did to every copy, robots stacked as E * N rows (copy k's robots are rows
    ``k * N`` to ``(k + 1) * N``): contact events and gaps, clearances (m), who finished."""

    contacts: ContactCounts
    clearance: NDArray[np.float64]
    finished: NDArray[np.bool_]


class BatchedWorld:
    """The true state of E copies of ``scene`` (module docstring).

    Attributes:
        scene: the scene every copy runs.
        num_copies: E.
        copies: the E :class:`World` objects (their reset and dynamic obstacles; their robot
            arrays are not kept up to date: read this object's, or :meth:`copy_world`).
        positions, velocities, commands: (E, N, 2) robots, m and m/s (true; commands as
            executed).
        headings: (E, N) rad. wheel_speeds: (E, N, 2) m/s (differential drive).
        starts, goals: (E, N, 2) m (goals None when the task has none).
        dynamic_positions, dynamic_velocities: (E, M, 2) dynamic obstacles, m and m/s.
        task_state: the copies' task state, (E * N,) arrays.
        time: (E,) s since each copy's reset.
    """

    def __init__(self, scene: Scene, num_copies: int) -> None:
        self.scene = scene
        self.num_copies = e = int(num_copies)
        self.copies = [World(scene) for _ in range(e)]
        first = self.copies[0]
        n, m = scene.num_robots, len(first.dynamic)
        k = first.static_map.num_polygons
        self.static_map = first.static_map
        self.radius = first.radius
        self.max_speed = first.max_speed
        self._max_speed_rows = np.tile(first.max_speed, e)
        self.dynamic_radii = first.dynamic.radii
        self.positions = np.zeros((e, n, 2))
        self.velocities = np.zeros((e, n, 2))
        self.commands = np.zeros((e, n, 2))
        self.headings = np.zeros((e, n))
        self.wheel_speeds = np.zeros((e, n, 2))
        self.starts = np.zeros((e, n, 2))
        self.goals = None if first.goals is None else np.zeros((e, n, 2))
        self.dynamic_positions = np.zeros((e, m, 2))
        self.dynamic_velocities = np.zeros((e, m, 2))
        self._flags = tuple(np.zeros((e, n, c), dtype=bool) for c in (n, k, m, n, k, m))
        for c, world in enumerate(self.copies):
            world.dynamic.positions = self.dynamic_positions[c]
            world.dynamic.velocities = self.dynamic_velocities[c]
            world.tracker = CollisionTracker(n, k, m, tuple(f[c] for f in self._flags))
        self.task_state = tasks.new_state(scene.task, np.zeros((e * n, 2)))
        self.time = np.zeros(e)
        self._views: dict[int, World] = {}

    @property
    def num_robots(self) -> int:
        return self.scene.num_robots

    def rows(self, copy: int) -> slice:
        """Copy ``copy``'s rows of the stacked (E * N) arrays."""
        n = self.num_robots
        return slice(copy * n, (copy + 1) * n)

    def reset_copy(self, copy: int, rng: np.random.Generator) -> None:
        """Back to the start, as :meth:`World.reset` with ``rng``, for copy ``copy`` only."""
        world = self.copies[copy]
        world.reset(rng)  # its obstacles and contact flags are views of this batch's
        self.positions[copy] = world.positions
        self.velocities[copy] = world.velocities
        self.commands[copy] = world.commands
        self.headings[copy] = world.headings
        self.wheel_speeds[copy] = world.wheel_speeds
        self.starts[copy] = world.starts
        if self.goals is not None:
            self.goals[copy] = world.goals
        rows, state = self.rows(copy), self.task_state
        fresh = world.task_state
        state.phase[rows] = fresh.phase
        state.swept[rows] = fresh.swept
        state.last_angle[rows] = fresh.last_angle
        state.done[rows] = fresh.done
        state.done_time[rows] = fresh.done_time
        self.time[copy] = 0.0

    def next_dynamic_velocities(self) -> NDArray[np.float64]:
        """(E, M, 2) m/s: :meth:`World.next_dynamic_velocities` of every copy (for the oracle;
        no random number drawn)."""
        dt = self.scene.time_step
        return np.stack(
            [w.dynamic.next_velocities(dt, self.positions[c]) for c, w in enumerate(self.copies)]
        )

    def copy_world(self, copy: int) -> World:
        """A :class:`World` of copy ``copy`` whose state is (views of) this batch's now: for
        what reads one world's true state (``World.orca_inputs``, the oracle). The same object
        for a copy every call, refreshed by each call (the batch's arrays are new every step);
        do not step or reset it."""
        world, rows = self._views.get(copy), self.rows(copy)
        if world is None:  # shares the copy's obstacles and maps, not its robot arrays
            world = self._views[copy] = copy_module.copy(self.copies[copy])
        world.positions = self.positions[copy]
        world.velocities = self.velocities[copy]
        world.commands = self.commands[copy]
        world.headings = self.headings[copy]
        world.wheel_speeds = self.wheel_speeds[copy]
        world.starts = self.starts[copy]
        world.goals = None if self.goals is None else self.goals[copy]
        state = self.task_state
        world.task_state = tasks.TaskState(
            phase=state.phase[rows],
            swept=state.swept[rows],
            last_angle=state.last_angle[rows],
            done=state.done[rows],
            done_time=state.done_time[rows],
        )
        world.time = float(self.time[copy])
        return world

    @property
    def starts_rows(self) -> NDArray[np.float64]:
        """(E * N, 2) m, the starts stacked."""
        return self.starts.reshape(-1, 2)

    @property
    def goals_rows(self) -> NDArray[np.float64] | None:
        """(E * N, 2) m, the goals stacked (None when the task has none)."""
        return None if self.goals is None else self.goals.reshape(-1, 2)

    def entity_positions(self) -> NDArray[np.float64]:
        """(E, N + M, 2) true positions, each copy's robots first, then its obstacles."""
        return np.concatenate([self.positions, self.dynamic_positions], axis=1)

    def preferred_velocities(self) -> NDArray[np.float64]:
        """(E, N, 2) m/s: what each copy's task asks of its robots at their true positions
        (:func:`~orca_env.scenes.tasks.preferred_velocities`; zero for robots that are done)."""
        e, n = self.num_copies, self.num_robots
        pref = tasks.preferred_velocities(
            self.scene.task,
            self.task_state,
            self.positions.reshape(e * n, 2),
            self._max_speed_rows,
            self.starts_rows,
            self.goals_rows,
        )
        return pref.reshape(e, n, 2)

    def orca_inputs(
        self,
        pref_velocities: NDArray[np.float64],
        dynamic_share: float = COOPERATIVE_SHARE,
        dynamic_velocities: NDArray[np.float64] | None = None,
    ) -> SolverInputs:
        """Solver inputs of every copy for ORCA on the true state, stacked (E, N + M, ...) for
        :func:`~orca_env.core.solver.solve_groups`: copy k's rows are
        :meth:`World.orca_inputs` of copy k with ``pref_velocities[k]`` ((E, N, 2) m/s) and
        ``dynamic_velocities[k]`` ((E, M, 2) m/s, replacing the obstacles' last velocities)."""
        e, n = self.num_copies, self.num_robots
        scene, orca = self.scene, self.scene.orca
        first = self.copies[0]
        m = len(first.dynamic)
        share = np.full((e, n + m), float(dynamic_share))
        share[:, :n] = COOPERATIVE_SHARE
        if scene.finished_robots == "parked":
            share[:, :n][self.task_state.done.reshape(e, n)] = float(dynamic_share)
        dyn_vel = self.dynamic_velocities if dynamic_velocities is None else dynamic_velocities
        return SolverInputs(
            positions=np.concatenate([self.positions, self.dynamic_positions], axis=1),
            velocities=np.concatenate([self.velocities, dyn_vel], axis=1),
            pref_velocities=np.concatenate([pref_velocities, dyn_vel], axis=1),
            radius=np.tile(np.concatenate([self.radius, self.dynamic_radii]), (e, 1)),
            max_speed=np.tile(np.concatenate([self.max_speed, first.dynamic.max_speeds]), (e, 1)),
            share=share,
            time_step=float(scene.time_step),
            neighbor_dist=float(orca.neighbor_dist),
            max_neighbors=int(orca.max_neighbors),
            time_horizon=float(orca.time_horizon),
            time_horizon_obst=float(orca.time_horizon_obst),
            obstacles=first.prepared_obstacles,
        )

    def step(
        self, commands: NDArray[np.float64], rngs: list[np.random.Generator]
    ) -> BatchStepResult:
        """Integrate one step of every copy with these (E, N, 2) commands (m/s, validated),
        copy k drawing from ``rngs[k]`` (:meth:`World.step`, copy by copy the same numbers)."""
        scene = self.scene
        e, n = self.num_copies, self.num_robots
        dt = scene.time_step
        state = self.task_state
        done = state.done
        wheel_commands = scene.action_mode == "wheels"
        if wheel_commands:
            flat = dyn.clip_wheels(commands.reshape(e * n, 2), self._max_speed_rows)
        else:
            flat = dyn.clip_to_disc(commands.reshape(e * n, 2), self._max_speed_rows)
        any_done = bool(done.any())
        if any_done:
            flat = np.where(done[:, None], 0.0, flat)
        if scene.finished_robots == "rvo2" and any_done:
            self.commands = flat.reshape(e, n, 2)
            self._rvo2_finished_commands(done.reshape(e, n))
        self.commands = flat.reshape(e, n, 2)
        speeds = self._max_speed_rows
        if scene.dynamics == "holonomic":
            vel = dyn.holonomic(flat, speeds)
        elif scene.dynamics == "holonomic_accel":
            vel = dyn.holonomic_accel(
                flat, self.velocities.reshape(e * n, 2), speeds, scene.max_accel, dt
            )
        elif scene.dynamics == "unicycle":
            vel, headings = dyn.unicycle(
                flat, self.headings.reshape(e * n), speeds, scene.max_angular_speed, dt
            )
            self.headings = headings.reshape(e, n)
        else:
            vel, headings, wheels = dyn.differential_drive(
                flat,
                self.headings.reshape(e * n),
                self.wheel_speeds.reshape(e * n, 2),
                speeds,
                scene.wheel_axle,
                scene.tracking_time,
                scene.max_wheel_accel,
                dt,
                wheel_commands,
            )
            self.headings = headings.reshape(e, n)
            self.wheel_speeds = wheels.reshape(e, n, 2)
        robots_before = self.positions
        self.velocities = vel.reshape(e, n, 2)
        self.positions = self.positions + self.velocities * dt
        if self.dynamic_positions.shape[1]:  # every copy's obstacles, their arrays written once
            before = self.dynamic_positions.tolist()
            after = np.array(
                [
                    world.dynamic.advance(before[c], dt, robots_before[c], rngs[c])
                    for c, world in enumerate(self.copies)
                ]
            )
            self.dynamic_velocities[...] = (after - self.dynamic_positions) / dt
            self.dynamic_positions[...] = after
        self.time += dt
        static = self.static_map
        signed = static.signed_distances(self.positions.reshape(e * n, 2))
        events, deep, gaps, clearance = update_contacts_batch(
            self.positions,
            self.radius,
            self.dynamic_positions,
            self.dynamic_radii,
            signed.reshape(e, n, -1),
            self._flags[0],
            self._flags[1],
            self._flags[2],
            CONTACT_TOLERANCE,
            self._flags[3],
            self._flags[4],
            self._flags[5],
            DEEP_CONTACT_DEPTH,
        )
        contacts = ContactCounts.from_tables(
            events.reshape(-1, 3), deep.reshape(-1, 3), gaps.reshape(-1, 3)
        )
        finished = tasks.advance(
            scene.task,
            state,
            self.positions.reshape(e * n, 2),
            self.starts_rows,
            self.goals_rows,
            np.repeat(self.time, n),
            dt,
        )
        if scene.finished_robots == "parked" and finished.any():
            self.velocities = np.where(finished.reshape(e, n, 1), 0.0, self.velocities)
            self.wheel_speeds = np.where(finished.reshape(e, n, 1), 0.0, self.wheel_speeds)
        return BatchStepResult(contacts, clearance.reshape(-1), finished)

    def _rvo2_finished_commands(self, done: NDArray[np.bool_]) -> None:
        """RVO2's agents keep running ORCA at their goals: in each copy with finished robots,
        their commands (in ``self.commands``, in place) from ORCA on the copy's true state with
        zero preference (:meth:`World.step`)."""
        n = self.num_robots
        for c in np.flatnonzero(done.any(axis=1)):
            world = self.copy_world(int(c))
            avoid = solve(world.orca_inputs(np.zeros((n, 2))))[:n]
            if self.scene.action_mode == "wheels":
                scene = self.scene
                avoid = dyn.tracking_wheel_targets(
                    avoid,
                    self.headings[c],
                    self.max_speed,
                    scene.wheel_axle,
                    scene.tracking_time,
                    scene.time_step,
                )
            self.commands[c][done[c]] = avoid[done[c]]
