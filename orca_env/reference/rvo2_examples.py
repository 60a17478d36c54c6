"""RVO2's own examples, Circle and Blocks, run with our solver or with RVO2 (pyrvo) side by side.

Both runners use RVO2's two-phase step (every new velocity from one snapshot, then integrate),
RVO2's preferred velocity (the vector to the goal, normalised when longer than 1 m) and the
examples' perturbation of up to 1e-4 m/s in a random direction, drawn from one seeded generator
in the same order for both, so a seed names the same perturbation sequence.

Parameters are those of RVO2's ``examples/Circle.cc`` and ``examples/Blocks.cc``
(docs/design.md, RVO2 semantics).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from orca_env.core.geometry import polygon_signed_distance
from orca_env.core.neighbors import agent_neighbors
from orca_env.core.obstacles import prepare_obstacles
from orca_env.core.solver import AgentParams, solve, validate_inputs

SolverName = Literal["orca_env", "pyrvo"]
"""The solvers an example runs with: ours or RVO2 through pyrvo."""

PERTURBATION = 1e-4
"""Largest random change of a preferred velocity per step, m/s (RVO2's examples)."""


@dataclass(frozen=True)
class Example:
    """One of RVO2's example scenarios.

    Attributes:
        name: ``"circle"`` or ``"blocks"``.
        starts, goals: (N, 2) start and goal positions, m.
        obstacles: counter-clockwise polygons, m.
        radius, max_speed: m and m/s, the same for every agent.
        time_step, neighbor_dist, max_neighbors, time_horizon, time_horizon_obst: RVO2's agent
            defaults (s, m, count, s, s).
        goal_tolerance: an agent has arrived once it is within this distance of its goal, m.
        max_steps: step budget of one run.
    """

    name: str
    starts: NDArray[np.float64]
    goals: NDArray[np.float64]
    obstacles: tuple[NDArray[np.float64], ...]
    radius: float
    max_speed: float
    time_step: float
    neighbor_dist: float
    max_neighbors: int
    time_horizon: float
    time_horizon_obst: float
    goal_tolerance: float
    max_steps: int

    def solver_params(self) -> AgentParams:
        """The keyword arguments :func:`orca_env.orca_velocities` takes besides the state."""
        return {
            "radius": self.radius,
            "max_speed": self.max_speed,
            "time_step": self.time_step,
            "neighbor_dist": self.neighbor_dist,
            "max_neighbors": self.max_neighbors,
            "time_horizon": self.time_horizon,
            "time_horizon_obst": self.time_horizon_obst,
        }


def circle_example(num_agents: int = 250, ring_radius: float = 200.0) -> Example:
    """RVO2's Circle: agents evenly on a circle swap to the antipodes."""
    angles = np.arange(num_agents) * 2.0 * math.pi / num_agents
    starts = ring_radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return Example(
        name="circle",
        starts=starts,
        goals=-starts,
        obstacles=(),
        radius=1.5,
        max_speed=2.0,
        time_step=0.25,
        neighbor_dist=15.0,
        max_neighbors=10,
        time_horizon=10.0,
        time_horizon_obst=10.0,
        goal_tolerance=1.5,
        max_steps=6000,
    )


def blocks_example() -> Example:
    """RVO2's Blocks: four groups of 25 cross to the opposite corners between four blocks."""
    starts, goals = [], []
    for i in range(5):
        for j in range(5):
            for sx, sy in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
                starts.append((sx * (55.0 + 10.0 * i), sy * (55.0 + 10.0 * j)))
                goals.append((-sx * 75.0, -sy * 75.0))
    blocks = (
        [(-10.0, 40.0), (-40.0, 40.0), (-40.0, 10.0), (-10.0, 10.0)],
        [(10.0, 40.0), (10.0, 10.0), (40.0, 10.0), (40.0, 40.0)],
        [(10.0, -40.0), (40.0, -40.0), (40.0, -10.0), (10.0, -10.0)],
        [(-10.0, -40.0), (-10.0, -10.0), (-40.0, -10.0), (-40.0, -40.0)],
    )
    return Example(
        name="blocks",
        starts=np.array(starts),
        goals=np.array(goals),
        obstacles=tuple(np.array(b) for b in blocks),
        radius=2.0,
        max_speed=2.0,
        time_step=0.25,
        neighbor_dist=15.0,
        max_neighbors=10,
        time_horizon=5.0,
        time_horizon_obst=5.0,
        goal_tolerance=20.0,
        max_steps=8000,
    )


EXAMPLES = {"circle": circle_example, "blocks": blocks_example}


def preferred_velocities(positions: NDArray[np.float64], goals: NDArray[np.float64]) -> NDArray:
    """RVO2's examples: the vector to the goal, normalised when longer than 1 (m/s)."""
    to_goal = goals - positions
    dist_sq = np.einsum("ij,ij->i", to_goal, to_goal)
    scale = np.where(dist_sq > 1.0, 1.0 / np.sqrt(np.maximum(dist_sq, 1.0)), 1.0)
    return to_goal * scale[:, None]


def perturbation(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """(n, 2) random vectors of length below :data:`PERTURBATION` in random directions."""
    angle = rng.uniform(0.0, 2.0 * math.pi, n)
    length = rng.uniform(0.0, PERTURBATION, n)
    return length[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])


@dataclass
class RunResult:
    """What one run of an example measured.

    Attributes:
        solver: ``"orca_env"`` or ``"pyrvo"``.
        seed: perturbation seed.
        time_step: s.
        steps: steps taken.
        finished: every agent arrived within the step budget.
        finish_time: time the last agent arrived, s (None when not finished).
        arrival_times: (N,) first time each agent was within the goal tolerance, s (inf if never).
        min_separation: smallest centre distance of two agents over the run, m.
        max_obstacle_penetration: deepest overlap of an agent disc with an obstacle, m
            (radius minus signed distance to the polygon; <= 0 means no contact).
        wall_time: seconds of wall time the run took.
        trajectory: (steps + 1, N, 2) positions when recorded, else None.
    """

    solver: str
    seed: int
    time_step: float
    steps: int
    finished: bool
    finish_time: float | None
    arrival_times: NDArray[np.float64]
    min_separation: float
    max_obstacle_penetration: float
    wall_time: float
    trajectory: NDArray[np.float64] | None = field(default=None, repr=False)

    def mean_arrival_time(self) -> float:
        """Mean arrival time over agents, s; an agent that never arrived counts with the time the
        run ended (censored), so a jam raises the mean instead of vanishing from it."""
        end = self.steps * self.time_step
        return float(np.mean(np.where(np.isfinite(self.arrival_times), self.arrival_times, end)))


def _nearest_distance(positions: NDArray[np.float64], search: float) -> float:
    idx, count = agent_neighbors(positions, search, 1)
    if not count.any():
        return math.inf
    has = count > 0
    diff = positions[has] - positions[idx[has, 0]]
    return float(np.sqrt(np.einsum("ij,ij->i", diff, diff)).min())


def _penetration(example: Example, positions: NDArray[np.float64]) -> float:
    if not example.obstacles:
        return -math.inf
    signed = np.min([polygon_signed_distance(positions, p) for p in example.obstacles], axis=0)
    return float((example.radius - signed).max())


def run_example(
    example: Example,
    seed: int,
    solver: SolverName = "orca_env",
    *,
    max_steps: int | None = None,
    record: bool = False,
) -> RunResult:
    """Run ``example`` until every agent arrived or the step budget is spent.

    Args:
        example: the scenario.
        seed: seeds the preferred-velocity perturbation.
        solver: our ``orca_env`` solver or RVO2 through ``pyrvo``.
        max_steps: overrides the example's step budget.
        record: keep the (steps + 1, N, 2) trajectory.
    """
    rng = np.random.default_rng(seed)
    budget = example.max_steps if max_steps is None else max_steps
    n = example.starts.shape[0]
    dt = example.time_step
    positions = example.starts.astype(np.float64).copy()
    velocities = np.zeros_like(positions)
    obstacles = prepare_obstacles(example.obstacles)
    sim = None
    if solver == "pyrvo":
        from orca_env.reference.pyrvo_adapter import (
            make_simulator,
            positions_of,
            set_pref_velocities,
        )

        sim = make_simulator(
            positions, velocities, obstacles=example.obstacles, **example.solver_params()
        )
    elif solver != "orca_env":
        raise ValueError(f"solver must be 'orca_env' or 'pyrvo', got {solver!r}")
    arrival = np.full(n, math.inf)
    tol_sq = example.goal_tolerance**2
    search = 4.0 * example.radius + example.max_speed * dt * 4.0
    min_sep = _nearest_distance(positions, search)
    penetration = _penetration(example, positions)
    frames = [positions.copy()] if record else []
    start = time.perf_counter()
    steps = 0
    while steps < budget:
        to_goal = example.goals - positions
        arrived = np.einsum("ij,ij->i", to_goal, to_goal) <= tol_sq
        arrival[arrived & ~np.isfinite(arrival)] = steps * dt
        if arrived.all():
            break
        pref = preferred_velocities(positions, example.goals) + perturbation(rng, n)
        if sim is None:
            inputs = validate_inputs(
                positions, velocities, pref, obstacles=obstacles, **example.solver_params()
            )
            velocities = solve(inputs)
            positions = positions + velocities * dt
        else:
            set_pref_velocities(sim, pref)
            sim.do_step()
            positions = positions_of(sim)
        steps += 1
        min_sep = min(min_sep, _nearest_distance(positions, search))
        penetration = max(penetration, _penetration(example, positions))
        if record:
            frames.append(positions.copy())
    else:
        to_goal = example.goals - positions
        arrived = np.einsum("ij,ij->i", to_goal, to_goal) <= tol_sq
        arrival[arrived & ~np.isfinite(arrival)] = steps * dt
    finished = bool(np.isfinite(arrival).all())
    return RunResult(
        solver=solver,
        seed=seed,
        time_step=dt,
        steps=steps,
        finished=finished,
        finish_time=float(arrival.max()) if finished else None,
        arrival_times=arrival,
        min_separation=min_sep,
        max_obstacle_penetration=penetration,
        wall_time=time.perf_counter() - start,
        trajectory=np.array(frames) if record else None,
    )
