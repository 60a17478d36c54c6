"""Measured-state policies never read the true state; the same seed gives the same commands."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from baseline_helpers import (
    MEASURED_POLICIES,
    PoisonedWorld,
    measurement,
    open_context,
    run_steps,
)

import orca_env
from baselines import PolicyContext, make_policy
from orca_env.env.observations import KIND_DYNAMIC, KIND_ROBOT


def _context(env: orca_env.OrcaParallelEnv, world: object = None) -> PolicyContext:
    return PolicyContext(
        scene=env.scene,
        entity_names=tuple(env.entity_names),
        num_robots=env.scene.num_robots,
        world=world,
    )


@pytest.mark.parametrize("name", MEASURED_POLICIES)
def test_runs_without_the_world_and_never_touches_it(name: str) -> None:
    env = orca_env.parallel_env("scene3")
    policy = make_policy(name)
    assert policy.needs_true_state is False
    without = run_steps(env, policy, seed=2, steps=25, context=_context(env, None))
    poisoned = run_steps(env, policy, seed=2, steps=25, context=_context(env, PoisonedWorld()))
    assert len(without) == len(poisoned) == 25
    for a, b in zip(without, poisoned, strict=True):
        for agent in a:
            np.testing.assert_array_equal(a[agent], b[agent])


@pytest.mark.parametrize("name", MEASURED_POLICIES)
def test_changing_the_true_state_alone_changes_nothing(name: str) -> None:
    env = orca_env.parallel_env("scene3")
    observations, infos = env.reset(seed=4)
    step = {a: np.zeros(2) for a in env.agents}
    observations, _, _, _, infos = env.step(step)

    def commands() -> dict[str, np.ndarray]:
        policy = make_policy(name)
        policy.reset(_context(env, env.world), seed=0)  # even handed the world, it must not look
        policy.act(observations, infos)
        return policy.act(observations, infos)

    before = commands()
    env.world.positions = env.world.positions + 0.5
    env.world.velocities = np.ones_like(env.world.velocities)
    env.world.dynamic.positions[...] = env.world.positions[:2]
    env.world.dynamic.velocities[...] = -1.0
    after = commands()
    for agent in before:
        np.testing.assert_array_equal(before[agent], after[agent])


def test_hand_built_measurements_are_all_a_policy_needs() -> None:
    """Robot 0 heads right at a dynamic obstacle coming at it: every ORCA variant swerves, and
    full responsibility (orca_kf, orca_cvkf) swerves more than orca's half share."""
    context = open_context("scene1", num_robots=1)
    context = dataclasses.replace(context, entity_names=("robot_0", "dynamic_0"))
    kinds = np.array([KIND_ROBOT, KIND_DYNAMIC])
    lateral = {}
    for name in ("orca", "orca_kf", "orca_cvkf", "apf", "greedy"):
        policy = make_policy(name, perturbation=0.0) if name.startswith("orca") else None
        policy = policy or make_policy(name)
        policy.reset(context, seed=0)
        command = None
        for k in range(10):
            t = k * 0.05
            pos = np.array([[0.9 * t, 0.0], [1.5 - 0.9 * t, 0.02]])
            m = measurement(0, pos, kinds, time=t, command=(0.9, 0.0), pref=(0.9, 0.0))
            command = policy.act(
                {"robot_0": np.zeros(1, np.float32)}, {"robot_0": {"measurement": m}}
            )
        lateral[name] = abs(command["robot_0"][1])
    assert lateral["greedy"] == 0.0
    assert lateral["orca"] > 0.05
    assert lateral["orca_kf"] > lateral["orca"]
    assert lateral["orca_cvkf"] > lateral["orca"]


@pytest.mark.parametrize("name", [*MEASURED_POLICIES, "orca_oracle"])
def test_same_seed_same_commands(name: str) -> None:
    env = orca_env.parallel_env("scene3")
    first = run_steps(env, make_policy(name), seed=7, steps=40)
    second = run_steps(env, make_policy(name), seed=7, steps=40)
    assert len(first) == len(second) == 40
    for a, b in zip(first, second, strict=True):
        assert a.keys() == b.keys()
        for agent in a:
            np.testing.assert_array_equal(a[agent], b[agent])


@pytest.mark.parametrize("name", ["orca", "orca_kf", "orca_cvkf", "orca_oracle"])
def test_perturbation_is_seeded(name: str) -> None:
    """Same env seed, other policy seed: the symmetry-breaking draws (only) differ."""
    env = orca_env.parallel_env("scene1", num_robots=4, noise_std=0.0)
    policy = make_policy(name)
    observations, infos = env.reset(seed=0)
    context = _context(env, env.world if policy.needs_true_state else None)
    policy.reset(context, seed=1)
    a = policy.act(observations, infos)
    policy.reset(context, seed=2)
    b = policy.act(observations, infos)
    assert any(not np.array_equal(a[k], b[k]) for k in a)
    quiet = make_policy(name, perturbation=0.0)
    quiet.reset(context, seed=1)
    c = quiet.act(observations, infos)
    quiet.reset(context, seed=2)
    d = quiet.act(observations, infos)
    for k in c:
        np.testing.assert_array_equal(c[k], d[k])


def test_oracle_has_no_dynamic_contact_on_scene3() -> None:
    """scene3 (v1) poses the paper's question: non-cooperative obstacles on constant-velocity
    legs, no faster than the robots. The true-state oracle never touches one (20 seeds; the
    leaderboard's 200 episodes are a slow test)."""
    from orca_env.bench import bench

    row = bench(["scene3"], ["orca_oracle"], 20, seed=0, workers=1, progress=False)[0]
    assert row["collision_kinds"]["dynamic"] == 0, row
    assert row["collision_rate_1mm"] == 0.0, row


@pytest.mark.parametrize("name", ["orca", "orca_kf", "orca_cvkf"])
def test_parked_robots_are_avoided_with_full_responsibility(name: str) -> None:
    """A parked robot (kind 2) is non-cooperative and at rest for every ORCA baseline: the
    command equals ORCA's with ``cooperative=False`` and zero velocity for it, whatever its
    measured history."""
    from baseline_helpers import measurement, open_context

    from baselines.orca_common import orca_command
    from orca_env.env.observations import KIND_PARKED

    context = open_context("scene1", num_robots=2)
    policy = make_policy(
        name, perturbation=0.0, **({"margin_sigmas": 0.0} if name == "orca_cvkf" else {})
    )
    policy.reset(context, seed=0)
    positions = np.array([[0.0, 0.0], [0.5, 0.0]])
    kinds = np.array([KIND_ROBOT, KIND_ROBOT])
    infos = {"robot_0": {"measurement": measurement(0, positions, kinds, pref=(0.9, 0.0))}}
    policy.act({"robot_0": np.zeros(1)}, infos)  # first step: tracks start
    parked = np.array([KIND_ROBOT, KIND_PARKED])
    moved = positions + np.array([[0.0, 0.0], [0.02, 0.0]])  # noise would give it a velocity
    m = measurement(0, moved, parked, pref=(0.9, 0.0))
    command = policy.act({"robot_0": np.zeros(1)}, {"robot_0": {"measurement": m}})["robot_0"]
    estimates = policy.track({"robot_0": np.zeros(1)}, {"robot_0": {"measurement": m}})
    scene = context.scene
    expected = orca_env.orca_velocities(
        estimates.positions[0],
        np.zeros((2, 2)),
        np.array([[0.9, 0.0], [0.0, 0.0]]),
        radius=scene.radius,
        max_speed=scene.max_speed,
        time_step=scene.time_step,
        neighbor_dist=scene.orca.neighbor_dist,
        max_neighbors=scene.orca.max_neighbors,
        time_horizon=scene.orca.time_horizon,
        time_horizon_obst=scene.orca.time_horizon_obst,
        cooperative=np.array([True, False]),
    )[0]
    assert np.hypot(*command) > 0.0
    if name == "orca":  # raw positions: the track above is the same measurement again
        np.testing.assert_allclose(command, expected, atol=1e-9)
    cooperative = orca_command(
        0, estimates.positions[0], np.zeros((2, 2)), np.ones(2, bool),
        np.full(2, scene.radius), kinds, np.zeros(2), np.array([0.9, 0.0]), scene.max_speed,
        1.0, scene.orca, scene.time_step, policy.obstacles,
    )  # fmt: skip
    assert not np.allclose(cooperative, expected)  # the share matters in this state
