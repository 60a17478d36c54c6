"""The true state of a scene and its step: robots, static polygons, dynamic obstacles.

The step is two-phase, like RVO2's ``doStep``: every command is given from one snapshot, then
robots and dynamic obstacles are integrated together (explicit Euler, ``time_step``), contacts
are detected on the new true state, and the task advances.

What a robot does once its task is done is the scene's ``finished_robots``: ``parked``
(default) stops it dead, velocity exactly zero from the step it finishes, and :attr:`World.parked`
marks it so that sensing reports it as a parked entity (ORCA then avoids it with full
responsibility: it will not yield); ``cooperative`` stops it the same way, one step later, and
reports it as a robot (the behaviour before the option existed: the others expect it to take
half of the avoidance, which it never does); ``rvo2`` keeps it running ORCA on the true state
with a zero preferred velocity, as RVO2's agents do at their goals, so it yields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_leaf
from orca_env.core.constants import COOPERATIVE_SHARE
from orca_env.core.obstacles import prepare_obstacles
from orca_env.core.solver import SolverInputs, solve
from orca_env.scenes import tasks
from orca_env.scenes.layouts import random_scene_layout
from orca_env.scenes.spec import Scene
from orca_env.world import dynamics as dyn
from orca_env.world.collisions import (
    SPARSE_CONTACTS_FROM,
    CollisionTracker,
    ContactCounts,
    SparseCollisionTracker,
    StaticMap,
)
from orca_env.world.dynamic_obstacles import DynamicObstacles


@compiled_leaf
def _fill_entity_rows(
    robot_positions: np.ndarray,
    obstacle_positions: np.ndarray,
    robot_velocities: np.ndarray,
    obstacle_velocities: np.ndarray,
    robot_prefs: np.ndarray,
    done: np.ndarray,
    park: bool,
    parked_share: float,
    positions: np.ndarray,
    velocities: np.ndarray,
    prefs: np.ndarray,
    share: np.ndarray,
) -> None:
    """:meth:`World.orca_inputs`' (E, 2) rows, robots then obstacles (whose velocity is also
    their preference), in one pass instead of three concatenations; with ``park`` the done
    robots' ``share`` entries set to ``parked_share``."""
    n = robot_positions.shape[0]
    for i in range(n):
        positions[i, 0], positions[i, 1] = robot_positions[i, 0], robot_positions[i, 1]
        velocities[i, 0], velocities[i, 1] = robot_velocities[i, 0], robot_velocities[i, 1]
        prefs[i, 0], prefs[i, 1] = robot_prefs[i, 0], robot_prefs[i, 1]
        if park and done[i]:
            share[i] = parked_share
    for k in range(obstacle_positions.shape[0]):
        positions[n + k, 0] = obstacle_positions[k, 0]
        positions[n + k, 1] = obstacle_positions[k, 1]
        velocities[n + k, 0] = prefs[n + k, 0] = obstacle_velocities[k, 0]
        velocities[n + k, 1] = prefs[n + k, 1] = obstacle_velocities[k, 1]


@dataclass
class StepResult:
    """What one step did: contact events and clearances, and who finished."""

    contacts: ContactCounts
    clearance: NDArray[np.float64]
    finished: NDArray[np.bool_]


class World:
    """The simulation of one scene. It owns all true state; nothing else should mutate it.

    Attributes:
        scene: the validated scene.
        positions, velocities: (N, 2) robots, m and m/s (true).
        headings: (N,) rad (used by the unicycle and differential-drive models).
        wheel_speeds: (N, 2) m/s, the (left, right) wheel rim speeds (differential drive).
        commands: (N, 2) m/s, the last commands as executed: clipped to the max-speed disc, zero
            for robots that are done (the robots' odometry).
        starts, goals: (N, 2) m, this episode's (random scenes draw them at reset).
        time: s since reset.
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        n = scene.num_robots
        self.radius = np.full(n, scene.radius)
        self.max_speed = np.full(n, scene.max_speed)
        self.static_map = StaticMap(scene.obstacles)
        self.prepared_obstacles = prepare_obstacles(scene.obstacles)
        self.dynamic = DynamicObstacles(scene.dynamic_obstacles)
        tracker = SparseCollisionTracker if n >= SPARSE_CONTACTS_FROM else CollisionTracker
        self.tracker: CollisionTracker | SparseCollisionTracker = tracker(
            n, self.static_map.num_polygons, len(self.dynamic)
        )
        self.positions = np.zeros((n, 2))
        self.velocities = np.zeros((n, 2))
        self.headings = np.zeros(n)
        self.wheel_speeds = np.zeros((n, 2))
        self.commands = np.zeros((n, 2))
        self.starts = np.asarray(scene.starts, dtype=np.float64).copy()
        goals = scene.task.goals
        self.goals = None if goals is None else np.asarray(goals, dtype=np.float64).copy()
        self.task_state = tasks.new_state(scene.task, self.starts)
        self.time = 0.0
        # Per-entity constants of the solver inputs (robots first, then dynamic obstacles).
        self._entity_radius = np.concatenate([self.radius, self.dynamic.radii])
        self._entity_max_speed = np.concatenate([self.max_speed, self.dynamic.max_speeds])
        self._share: dict[float, NDArray[np.float64]] = {}

    @property
    def num_robots(self) -> int:
        return self.scene.num_robots

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the start (a new random layout for random scenes), drawing from ``rng``."""
        scene = self.scene
        if scene.random_layout:
            self.starts, self.goals = random_scene_layout(scene, rng)
        self.positions = self.starts.copy()
        # New arrays, not zeroed in place: infos handed out earlier hold views of the old ones.
        self.velocities = np.zeros_like(self.positions)
        self.commands = np.zeros_like(self.positions)
        self.wheel_speeds = np.zeros_like(self.positions)
        to_target = (
            tasks.targets(
                scene.task,
                tasks.new_state(scene.task, self.starts),
                self.starts,
                self.starts,
                self.goals,
            )
            - self.starts
        )
        self.headings = np.arctan2(to_target[:, 1], to_target[:, 0])
        self.task_state = tasks.new_state(scene.task, self.starts)
        self.dynamic.reset(rng)
        self.tracker.reset()
        self.tracker.update(
            self.positions, self.radius, self.static_map, self.dynamic.positions, self.dynamic.radii
        )
        self.time = 0.0

    @property
    def parked(self) -> NDArray[np.bool_]:
        """(N,) bool: robots that are done and parked (only with ``finished_robots = parked``)."""
        if self.scene.finished_robots != "parked":
            return np.zeros(self.num_robots, dtype=bool)
        return self.task_state.done.copy()

    def entity_positions(self) -> NDArray[np.float64]:
        """(N + M, 2) true positions, robots first, then dynamic obstacles."""
        return np.concatenate([self.positions, self.dynamic.positions])

    def entity_radii(self) -> NDArray[np.float64]:
        return np.concatenate([self.radius, self.dynamic.radii])

    def next_dynamic_velocities(self) -> NDArray[np.float64]:
        """(M, 2) m/s: what the dynamic obstacles' velocities will be after the next step (their
        scripted motions are part of the true state; the preview draws no random number). For
        the oracle."""
        return self.dynamic.next_velocities(self.scene.time_step, self.positions)

    def orca_inputs(
        self,
        pref_velocities: NDArray[np.float64],
        dynamic_share: float = COOPERATIVE_SHARE,
        dynamic_velocities: NDArray[np.float64] | None = None,
    ) -> SolverInputs:
        """Solver inputs for ORCA on the true state: robots first, then the dynamic obstacles
        as agents moving with their last velocity (which they also keep as preference).

        ``pref_velocities`` (N, 2) are the robots'; ``dynamic_share`` is the robots' share
        against the dynamic obstacles (0.5 plain ORCA, 1.0 the paper's Eq. 5), and against
        parked robots. ``dynamic_velocities`` (M, 2) replaces the obstacles' last velocities
        (the oracle passes their next ones). The world's arrays are valid by construction, so
        ``orca_velocities``' checks are skipped.
        """
        orca = self.scene.orca
        dyn_obst = self.dynamic
        dyn_vel = dyn_obst.velocities if dynamic_velocities is None else dynamic_velocities
        dynamic_share = float(dynamic_share)
        template = self._share.get(dynamic_share)
        if template is None:  # robots cooperative, the obstacles (and parked robots) not
            template = np.full(len(self._entity_radius), dynamic_share)
            template[: self.num_robots] = COOPERATIVE_SHARE
            self._share[dynamic_share] = template
        share = template.copy()
        n, e = self.num_robots, len(template)
        pref = np.asarray(pref_velocities, dtype=np.float64)
        dyn_vel = np.asarray(dyn_vel, dtype=np.float64)
        if pref.shape != (n, 2):
            raise ValueError(f"pref_velocities must have shape ({n}, 2), got {pref.shape}")
        if dyn_vel.shape != (e - n, 2):
            raise ValueError(
                f"dynamic_velocities must have shape ({e - n}, 2), got {dyn_vel.shape}"
            )
        positions, velocities, prefs = np.empty((e, 2)), np.empty((e, 2)), np.empty((e, 2))
        _fill_entity_rows(
            self.positions,
            dyn_obst.positions,
            self.velocities,
            dyn_vel,
            pref,
            self.task_state.done,
            self.scene.finished_robots == "parked",
            dynamic_share,
            positions,
            velocities,
            prefs,
            share,
        )
        return SolverInputs(
            positions=positions,
            velocities=velocities,
            pref_velocities=prefs,
            radius=self._entity_radius.copy(),
            max_speed=self._entity_max_speed.copy(),
            share=share,
            time_step=float(self.scene.time_step),
            neighbor_dist=float(orca.neighbor_dist),
            max_neighbors=int(orca.max_neighbors),
            time_horizon=float(orca.time_horizon),
            time_horizon_obst=float(orca.time_horizon_obst),
            obstacles=self.prepared_obstacles,
        )

    def step(self, commands: NDArray[np.float64], rng: np.random.Generator) -> StepResult:
        """Integrate one step with these (N, 2) commands (m/s, already validated)."""
        scene = self.scene
        dt = scene.time_step
        done = self.task_state.done
        if scene.dynamics == "holonomic" and scene.finished_robots != "rvo2":
            fused = dyn.holonomic_step(commands, self.max_speed, done, self.positions, dt)
            if fused is not None:
                self.commands, self.velocities, moved = fused
                return self._finish_step(moved, rng)
        wheel_commands = scene.action_mode == "wheels"
        if wheel_commands:
            commands = dyn.clip_wheels(commands, self.max_speed)
        else:
            commands = dyn.clip_to_disc(commands, self.max_speed)
        any_done = bool(done.any())
        if any_done:
            commands = np.where(done[:, None], 0.0, commands)
        if scene.finished_robots == "rvo2" and any_done:
            # RVO2's agents keep running ORCA at their goals: zero preference, share 0.5.
            avoid = solve(self.orca_inputs(np.zeros_like(self.positions)))[: self.num_robots]
            if wheel_commands:
                avoid = dyn.tracking_wheel_targets(
                    avoid, self.headings, self.max_speed, scene.wheel_axle, scene.tracking_time, dt
                )
            commands[done] = avoid[done]
        self.commands = commands
        if scene.dynamics == "holonomic":
            vel = dyn.holonomic(commands, self.max_speed)
        elif scene.dynamics == "holonomic_accel":
            vel = dyn.holonomic_accel(
                commands, self.velocities, self.max_speed, scene.max_accel, dt
            )
        elif scene.dynamics == "unicycle":
            vel, self.headings = dyn.unicycle(
                commands, self.headings, self.max_speed, scene.max_angular_speed, dt
            )
        else:
            vel, self.headings, self.wheel_speeds = dyn.differential_drive(
                commands,
                self.headings,
                self.wheel_speeds,
                self.max_speed,
                scene.wheel_axle,
                scene.tracking_time,
                scene.max_wheel_accel,
                dt,
                wheel_commands,
            )
        self.velocities = vel
        return self._finish_step(self.positions + vel * dt, rng)

    def _finish_step(self, moved: NDArray[np.float64], rng: np.random.Generator) -> StepResult:
        """The step's second half, once the robots' commands and velocities are set: robots
        to ``moved`` (N, 2), the dynamic obstacles stepped, contacts and the task updated."""
        scene = self.scene
        dt = scene.time_step
        robots_before = self.positions
        self.positions = moved
        self.dynamic.step(dt, robots_before, rng)
        self.time += dt
        contacts, clearance = self.tracker.update(
            self.positions,
            self.radius,
            self.static_map,
            self.dynamic.positions,
            self.dynamic.radii,
        )
        finished = tasks.advance(
            scene.task, self.task_state, self.positions, self.starts, self.goals, self.time, dt
        )
        if scene.finished_robots == "parked" and finished.any():
            # Parked from the step it finishes: nobody sees a stale velocity.
            self.velocities = np.where(finished[:, None], 0.0, self.velocities)
            self.wheel_speeds = np.where(finished[:, None], 0.0, self.wheel_speeds)
        return StepResult(contacts, clearance, finished)
