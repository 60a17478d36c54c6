"""navground's ORCA on two-wheeled robots, on our scenes' starts: an independent comparison for
NH-ORCA (docs/baselines.md).

navground (https://idsia-robotics.github.io/navground, ``pip install navground==0.7.0``, not a
dependency) is a C++ navigation library with Python bindings. Its ``ORCA`` behaviour on the
``2WDiff`` kinematics plans in the robot's holonomic velocity space and lets the kinematics
turn the command into feasible wheel speeds (its own NH handling, not Alonso-Mora's trackable
set). :func:`navground_episode` runs it on a ``goto`` scene's starts and goals with our robots'
radius, max speed, axle, step, step budget, ORCA horizon and neighbour range, noise-free, and
measures what :func:`orca_env.env.metrics` measures for ours: the closest approach of two
robot discs and each robot's completion time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orca_env.scenes import load_scene


def navground_episode(scene: str, **options: Any) -> dict[str, Any]:
    """One noise-free navground episode of ``scene`` (a ``goto`` scene; ``options`` are scene
    options, e.g. ``num_robots``): ``min_clearance`` (m, the smallest gap between two robot
    discs over the episode, negative for an overlap), ``completion_time`` ((N,) s, None for a
    robot that did not arrive), ``steps``.

    Raises:
        ImportError: without navground.
        ValueError: a scene whose task is not ``goto``, or with static or dynamic obstacles.
    """
    from navground import core, sim

    spec = load_scene(scene, dynamics="differential_drive", noise_std=0.0, **options)
    if spec.task.kind != "goto" or spec.obstacles or spec.dynamic_obstacles:
        raise ValueError(f"{scene}: navground_episode takes goto scenes without obstacles")
    assert spec.task.goals is not None
    starts = np.asarray(spec.starts, dtype=np.float64)
    goals = np.asarray(spec.task.goals, dtype=np.float64)
    world = sim.World()
    agents = []
    for start, goal in zip(starts, goals, strict=True):
        kinematics = core.Kinematics.make_type("2WDiff")
        behavior = core.Behavior.make_type("ORCA")
        task = sim.Task.make_type("Waypoints")
        sensing = sim.StateEstimation.make_type("Bounded")
        if kinematics is None or behavior is None or task is None or sensing is None:
            raise ImportError("navground lacks 2WDiff, ORCA, Waypoints or Bounded")
        kinematics.max_speed = spec.max_speed
        kinematics.set("wheel_axis", spec.wheel_axle)
        behavior.optimal_speed = spec.max_speed
        behavior.horizon = spec.orca.neighbor_dist
        behavior.set("time_horizon", spec.orca.time_horizon)
        behavior.set("max_neighbors", spec.orca.max_neighbors)
        task.set("waypoints", [goal.tolist()])
        task.set("tolerance", spec.task.goal_tolerance)
        task.set("loop", False)
        sensing.set("range", spec.orca.neighbor_dist)
        agent = sim.Agent(
            radius=spec.radius,
            behavior=behavior,
            kinematics=kinematics,
            task=task,
            state_estimations=[sensing],
        )
        agent.position = start.tolist()
        heading = goal - start
        agent.orientation = math.atan2(heading[1], heading[0])
        world.add_agent(agent)
        agents.append(agent)
    n = len(agents)
    done: list[float | None] = [None] * n
    clearance = math.inf
    upper = np.triu(np.ones((n, n), dtype=bool), 1)
    steps = 0
    for step in range(1, spec.max_cycles + 1):
        world.update(spec.time_step)
        steps = step
        pos = np.array([a.position for a in agents])
        gaps = np.linalg.norm(pos[:, None] - pos[None], axis=-1) - 2.0 * spec.radius
        clearance = min(clearance, float(gaps[upper].min()))
        for i, p in enumerate(pos):
            if done[i] is None and np.hypot(*(p - goals[i])) <= spec.task.goal_tolerance:
                done[i] = step * spec.time_step
        if all(d is not None for d in done):
            break
    return {"min_clearance": clearance, "completion_time": done, "steps": steps}
