"""The task logic: the orbit is paced, so circling faster than asked does not end it sooner."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import orca_env
from orca_env.scenes import load_scene, tasks
from orca_env.scenes.spec import TaskSpec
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


@pytest.mark.parametrize("per_robot", [False, True])
def test_advance_marks_who_finished_now_and_when(per_robot: bool) -> None:
    """goto: done within the tolerance; ``finished`` only for the step it happens; the done
    time is the step's time (each robot's own clock when given per robot); a new done array,
    the earlier one left as it was."""
    goals = np.array([[0.0, 0.0], [5.0, 0.0], [9.0, 9.0]])
    task = TaskSpec(kind="goto", goals=goals)
    state = tasks.new_state(task, np.zeros((3, 2)))
    clock = np.array([1.0, 2.0, 3.0]) if per_robot else 1.5
    earlier = state.done
    positions = np.array([[0.01, 0.0], [4.0, 0.0], [9.0, 9.0]])
    finished = tasks.advance(task, state, positions, np.zeros((3, 2)), goals, clock)
    assert finished.tolist() == [True, False, True] and state.done.tolist() == finished.tolist()
    assert earlier.tolist() == [False, False, False]
    want = [1.0, np.inf, 3.0] if per_robot else [1.5, np.inf, 1.5]
    assert state.done_time.tolist() == want
    again = tasks.advance(task, state, positions, np.zeros((3, 2)), goals, 7.0)
    assert not again.any() and state.done_time.tolist() == want


def test_kernel_arrays_are_cached_by_identity() -> None:
    """The same task, starts and goals objects give the same arrays; new starts new ones."""
    task = load_scene("scene3").task
    starts = np.zeros((3, 2))
    first = tasks._arrays(task, starts, None)
    assert tasks._arrays(task, starts, None) is first
    other = tasks._arrays(task, starts.copy(), None)
    assert other is not first and other[1] is not first[1]
    waypoints = TaskSpec(kind="waypoints", waypoints=np.ones((2, 3, 2)))
    tiled = tasks._arrays(waypoints, np.zeros((6, 2)), None)[2]  # three copies of two robots
    assert tiled.shape == (6, 3, 2) and (tiled == 1.0).all()
