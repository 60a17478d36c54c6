"""The task logic: the orbit is paced, so circling faster than asked does not end it sooner."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import orca_env
from orca_env.scenes import load_scene, tasks
from orca_env.scenes.tasks import ORBIT, RETURN


def _orbit_steps(speed: float, time_step: float | None) -> int:
    """Steps a robot moving along the ring of scene1 at ``speed`` (m/s) orbits before it turns
    to the return phase."""
    task = load_scene("scene1").task
    dt = 0.05
    centre, ring = np.asarray(task.center), float(task.orbit_ring)
    angle = 0.0
    position = centre + ring * np.array([[1.0, 0.0]])
    state = tasks.new_state(task, position)
    state.phase[:] = ORBIT
    state.last_angle[:] = angle
    for step in range(1, 10_000):
        angle += speed * dt / ring
        position = centre + ring * np.array([[math.cos(angle), math.sin(angle)]])
        tasks.advance(task, state, position, position, None, step * dt, time_step)
        if state.phase[0] >= RETURN:
            return step
    raise AssertionError("never finished the orbit")


def test_orbiting_faster_than_asked_does_not_finish_sooner() -> None:
    task = load_scene("scene1").task
    asked = _orbit_steps(task.orbit_speed, 0.05)
    assert _orbit_steps(1.8 * task.orbit_speed, 0.05) == asked
    assert _orbit_steps(0.8 * task.orbit_speed, 0.05) > asked
    # Without the pace (no time step), the faster orbit would end in 1 / 1.8 of the steps.
    assert _orbit_steps(1.8 * task.orbit_speed, None) == pytest.approx(asked / 1.8, abs=1)
    assert tasks.orbit_sweep_per_step(task, 0.05) == pytest.approx(
        task.orbit_speed * 0.05 / task.orbit_ring
    )


def _completion_times(scene: str, orbit_gain: float) -> list[Any]:
    """Each robot's completion time (s) in one noise-free episode where every robot commands
    its preferred velocity, times ``orbit_gain`` while it orbits."""
    env = orca_env.parallel_env(scene, noise_std=0.0)
    _, infos = env.reset(seed=0)
    while env.agents:
        phase = env.world.task_state.phase
        actions = {}
        for agent in env.agents:
            i = env.agent_name_mapping[agent]
            gain = orbit_gain if phase[i] == ORBIT else 1.0
            actions[agent] = gain * infos[agent]["measurement"].pref_velocity
        _, _, _, _, infos = env.step(actions)
    return env.episode_metrics()["completion_time"]


def test_a_robot_orbiting_too_fast_in_the_env_does_not_finish_sooner() -> None:
    asked = _completion_times("scene1", 1.0)
    fast = _completion_times("scene1", 1.8)
    assert None not in asked and None not in fast
    assert all(f >= a - 1e-9 for f, a in zip(fast, asked, strict=True))
