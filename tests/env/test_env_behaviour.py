"""Behaviour of the parallel environment through its public interface.

Determinism, sensing noise, what observations may contain, visibility, action validation,
options, scene-file errors, episode metrics and contact events.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from numpy.typing import NDArray
from scipy import stats

import orca_env
import orca_env.scene1_v2
import orca_env.scene3_v2
from orca_env.env.metrics import EPISODE_METRICS
from orca_env.env.observations import (
    ENTITY_FIELDS,
    KIND_DYNAMIC,
    KIND_PARKED,
    KIND_ROBOT,
    observation_size,
)
from orca_env.env.parallel import (
    OPTIONS,
    PENALTY_COLLISION,
    PENALTY_TIME,
    REWARD_DONE,
    OrcaParallelEnv,
)
from orca_env.env.single_agent import orca_on_true_state
from orca_env.scenes.loader import DATA_DIR
from orca_env.scenes.options import SCENE_OPTIONS
from orca_env.scenes.spec import DynamicObstacleSpec, Scene, TaskSpec

EPISODE_KEYS = set(EPISODE_METRICS)
"""The keys :meth:`OrcaParallelEnv.episode_metrics` documents (``METRIC_TABLE``)."""


def zeros(env: OrcaParallelEnv) -> dict[str, NDArray[np.float64]]:
    """A zero command for every acting robot."""
    return {a: np.zeros(2) for a in env.agents}


def true_entities(env: OrcaParallelEnv) -> NDArray[np.float64]:
    """(E, 2) the true positions now, robots first, from the public trajectories."""
    return np.concatenate([env.trajectory[-1], env.dynamic_trajectory[-1]])


def entity_slots(env: OrcaParallelEnv, obs: NDArray[np.float32]) -> NDArray[np.float32]:
    """(K, 7) the entity slots of one observation (layout of ``orca_env.env.observations``)."""
    start = 6 + 2 * env.history
    return obs[start : start + ENTITY_FIELDS * env.k_nearest].reshape(env.k_nearest, ENTITY_FIELDS)


# -- determinism --------------------------------------------------------------------------


def run_episode(
    scene: str, seed: int, action_seed: int = 7, **options: Any
) -> tuple[NDArray, NDArray, list, list, list]:
    """One whole episode with noisy pref-following actions from a seeded generator."""
    env = orca_env.parallel_env(scene, **options)
    rng = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    all_obs, all_infos, all_rewards = [copy.deepcopy(obs)], [copy.deepcopy(infos)], []
    while env.agents:
        actions = {
            a: 0.8 * infos[a]["measurement"].pref_velocity + rng.normal(0.0, 0.3, 2)
            for a in env.agents
        }
        obs, rewards, _, _, infos = env.step(actions)
        all_obs.append(copy.deepcopy(obs))
        all_infos.append(copy.deepcopy(infos))
        all_rewards.append(rewards)
    return env.trajectory, env.dynamic_trajectory, all_obs, all_infos, all_rewards


DETERMINISM_CASES = [
    pytest.param("scene1", {"max_cycles": 120}, id="scene1"),
    pytest.param("scene3", {"max_cycles": 150, "dynamics": "unicycle"}, id="scene3-unicycle"),
    pytest.param("scene2", {"max_cycles": 100, "dynamics": "holonomic_accel"}, id="scene2"),
    pytest.param("random", {"max_cycles": 150}, id="random"),
    pytest.param("blocks", {"max_cycles": 15, "noise_std": 0.02}, id="blocks"),
]


@pytest.mark.parametrize(("scene", "options"), DETERMINISM_CASES)
def test_same_seed_is_bit_identical(scene: str, options: dict[str, Any]) -> None:
    """Same seed and actions: identical trajectories, observations, rewards and infos."""
    first = run_episode(scene, seed=11, **options)
    second = run_episode(scene, seed=11, **options)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert first[0].shape[0] == options["max_cycles"] + 1
    assert len(first[2]) == len(second[2])
    for obs_1, obs_2 in zip(first[2], second[2], strict=True):
        assert data_equivalence(obs_1, obs_2, exact=True)
    for info_1, info_2 in zip(first[3], second[3], strict=True):
        assert data_equivalence(info_1, info_2, exact=True)
    assert first[4] == second[4]
    assert "episode_metrics" in first[3][-1][next(iter(first[3][-1]))]


@pytest.mark.parametrize(("scene", "options"), DETERMINISM_CASES[:4])
def test_different_seeds_differ(scene: str, options: dict[str, Any]) -> None:
    """Another seed gives other measurements, hence other observations and trajectories."""
    first = run_episode(scene, seed=11, **options)
    other = run_episode(scene, seed=12, **options)
    assert not data_equivalence(first[2][0], other[2][0], exact=True)
    n = min(len(first[0]), len(other[0]))
    assert not np.array_equal(first[0][:n], other[0][:n])


def test_random_layout_redrawn_per_reset_from_the_seed() -> None:
    """The random scene draws a layout per reset, reproducibly from the reset's seed."""
    env = orca_env.parallel_env("random")
    env.reset(seed=5)
    layout_a = env.trajectory[0]
    env.reset()
    layout_b = env.trajectory[0]
    assert not np.array_equal(layout_a, layout_b)
    env.reset(seed=6)
    assert not np.array_equal(env.trajectory[0], layout_a)
    fresh = orca_env.parallel_env("random")
    fresh.reset(seed=5)
    np.testing.assert_array_equal(fresh.trajectory[0], layout_a)
    fresh.reset()
    np.testing.assert_array_equal(fresh.trajectory[0], layout_b)
    radius = env.scene.radius
    for layout in (layout_a, layout_b):
        gaps = np.linalg.norm(layout[:, None] - layout[None], axis=2) + np.eye(len(layout)) * 9
        assert gaps.min() >= 2 * radius


@pytest.mark.parametrize("scene", ["scene1", "scene3"])
def test_trajectory_shapes(scene: str) -> None:
    """trajectory is (T + 1, N, 2) and dynamic_trajectory (T + 1, M, 2), also for M = 0."""
    env = orca_env.parallel_env(scene)
    n, m = env.scene.num_robots, len(env.scene.dynamic_obstacles)
    assert env.trajectory.shape == (0, n, 2)
    env.reset(seed=0)
    for _ in range(3):
        env.step(zeros(env))
    assert env.trajectory.shape == (4, n, 2)
    assert env.dynamic_trajectory.shape == (4, m, 2)
    np.testing.assert_array_equal(env.trajectory[0], env.scene.starts)


def test_reset_with_same_seed_repeats_on_one_env() -> None:
    """Resetting one env with the same seed repeats its observations."""
    env = orca_env.parallel_env("scene3")
    obs_1, _ = env.reset(seed=3)
    for _ in range(5):
        env.step({a: env.action_space(a).sample() for a in env.agents})
    obs_2, _ = env.reset(seed=3)
    assert data_equivalence(obs_1, obs_2, exact=True)


# -- sensing noise ------------------------------------------------------------------------


def measurement_errors(scene: str, noise_std: float, steps: int) -> NDArray[np.float64]:
    """(samples, N, E, 2) measured minus true positions, over reset and ``steps`` steps."""
    env = orca_env.parallel_env(scene, noise_std=noise_std)
    rng = np.random.default_rng(0)
    _, infos = env.reset(seed=21)
    errors = []
    for step in range(steps + 1):
        truth = true_entities(env)
        errors.append([infos[a]["measurement"].positions - truth for a in env.possible_agents])
        if step < steps:
            actions = {a: rng.uniform(-0.5, 0.5, 2) for a in env.agents}
            _, _, _, _, infos = env.step(actions)
    return np.asarray(errors)


@pytest.mark.parametrize("noise_std", [0.01, 0.05])
def test_noise_has_the_configured_variance(noise_std: float) -> None:
    """Per axis: mean ~0 and variance noise_std² (chi-square, p = 1e-6 both sides)."""
    errors = measurement_errors("scene3", noise_std, steps=60)
    for axis in (0, 1):
        samples = errors[..., axis].ravel()
        n = samples.size
        assert n > 10_000
        assert abs(samples.mean()) < 5 * noise_std / np.sqrt(n)
        statistic = (n - 1) * samples.var(ddof=1) / noise_std**2
        assert stats.chi2.ppf(1e-6, n - 1) < statistic < stats.chi2.ppf(1 - 1e-6, n - 1)
        assert samples.var(ddof=1) == pytest.approx(noise_std**2, rel=0.1)
    # Independent between observers: robot 0's and robot 1's errors on the same entities.
    a, b = errors[:, 0].ravel(), errors[:, 1].ravel()
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05


def test_noise_zero_is_exact() -> None:
    """noise_std 0: every measurement is the true position."""
    errors = measurement_errors("scene3", 0.0, steps=10)
    assert not errors.any()


# -- no true state in observations --------------------------------------------------------


def test_observation_uses_measured_own_position() -> None:
    """With noise the target offset is from the measured position, without it from the true."""
    for noise_std in (0.05, 0.0):
        env = orca_env.parallel_env("scene2", noise_std=noise_std)
        obs, infos = env.reset(seed=4)
        for _ in range(3):
            obs, _, _, _, infos = env.step({a: np.array([0.3, 0.0]) for a in env.agents})
        goals = env.world.goals
        true_pos = env.trajectory[-1]
        for i, agent in enumerate(env.possible_agents):
            measured = infos[agent]["measurement"].own_position
            np.testing.assert_allclose(obs[agent][:2], goals[i] - measured, atol=1e-6)
            true_offset = (goals[i] - true_pos[i]).astype(np.float32)
            if noise_std == 0.0:
                np.testing.assert_array_equal(obs[agent][:2], true_offset)
            else:
                assert np.abs(obs[agent][:2] - true_offset).max() > 1e-4


def test_orbit_target_from_measured_position() -> None:
    """In the approach phase the ring target lies toward the *measured* own position."""
    env = orca_env.parallel_env("scene1", noise_std=0.05)
    obs, infos = env.reset(seed=8)
    center, ring = env.scene.task.center, env.scene.task.orbit_ring
    for i, agent in enumerate(env.possible_agents):
        m = infos[agent]["measurement"]
        own = m.own_position
        expected = center + ring * (own - center) / np.linalg.norm(own - center)
        np.testing.assert_allclose(m.target, expected, atol=1e-12)
        true = env.trajectory[-1, i]
        from_true = center + ring * (true - center) / np.linalg.norm(true - center)
        assert np.abs(m.target - from_true).max() > 1e-5
        np.testing.assert_allclose(obs[agent][2:4], m.pref_velocity, atol=1e-6)


def test_entity_offsets_are_measured() -> None:
    """Neighbour slots hold measured offsets: off the true ones with noise, equal without."""
    for noise_std in (0.05, 0.0):
        env = orca_env.parallel_env("scene1", noise_std=noise_std, k_nearest=11)
        obs, _ = env.reset(seed=2)
        truth = env.trajectory[0]
        slots = entity_slots(env, obs["robot_0"])
        true_rel = np.sort(np.linalg.norm(truth[1:] - truth[0], axis=1))
        seen_rel = np.sort(np.linalg.norm(slots[:, 0:2].astype(np.float64), axis=1))
        if noise_std == 0.0:
            np.testing.assert_allclose(seen_rel, true_rel, atol=1e-6)
        else:
            assert np.abs(seen_rel - true_rel).max() > 1e-3


# -- observation layout -------------------------------------------------------------------


def static_edges(scene: Scene) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Every static edge (a two-vertex obstacle is one segment), in scene order."""
    edges = []
    for poly in scene.obstacles:
        p = np.asarray(poly, dtype=np.float64)
        pairs = (
            [(p[0], p[1])] if len(p) == 2 else [(p[k], p[(k + 1) % len(p)]) for k in range(len(p))]
        )
        edges.extend(pairs)
    return edges


def closest_on_segment(x: NDArray, a: NDArray, b: NDArray) -> NDArray[np.float64]:
    """The point of segment ab nearest to x."""
    ab = b - a
    t = np.clip(np.dot(x - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return a + t * ab


def expected_observation(env: OrcaParallelEnv, m: Any, prev: Any, history: list) -> NDArray:
    """One robot's observation rebuilt from its measurements and the known map (module docs)."""
    own, prev_own = m.own_position, prev.own_position
    parts = [m.target - own, m.pref_velocity]
    commands = [*history[::-1], *[np.zeros(2)] * env.history][: env.history]
    parts += [np.asarray(c, dtype=np.float64) for c in commands]
    parts.append(np.array([m.max_speed, m.radius]))
    others = [j for j in range(len(m.positions)) if j != m.robot and m.visible[j]]

    def sq(j: int) -> float:
        dx, dy = m.positions[j] - own
        return float(dx * dx + dy * dy)

    slots = np.zeros((env.k_nearest, ENTITY_FIELDS))
    for slot, j in enumerate(sorted(others, key=lambda j: (sq(j), j))[: env.k_nearest]):
        rel = m.positions[j] - own
        rel_prev = prev.positions[j] - prev_own if prev.visible[j] else rel
        slots[slot] = [*rel, *rel_prev, m.kinds[j], m.radii[j], 1.0]
    parts.append(slots.ravel())
    static = np.zeros((env.k_static, 3))
    points = [closest_on_segment(own, a, b) for a, b in static_edges(env.scene)]
    ranked = sorted(range(len(points)), key=lambda s: (np.linalg.norm(points[s] - own), s))
    for slot, s in enumerate(ranked[: env.k_static]):
        static[slot] = [*(points[s] - own), 1.0]
    parts.append(static.ravel())
    return np.concatenate(parts)


@pytest.mark.parametrize(
    ("scene", "options"),
    [
        pytest.param("scene3", {"sensing_range": 1.5, "noise_std": 0.02}, id="scene3-range"),
        pytest.param("scene2", {}, id="scene2"),
        pytest.param("scene3", {"k_nearest": 2, "k_static": 1, "history": 1}, id="scene3-small"),
        pytest.param("scene2", {"k_nearest": 9, "k_static": 12, "history": 0}, id="scene2-big"),
    ],
)
def test_observation_matches_documented_layout(scene: str, options: dict[str, Any]) -> None:
    """Every observation equals the documented layout rebuilt from the measurements.

    An entity not visible one step earlier reports its current offset as the earlier one.
    """
    env = orca_env.parallel_env(scene, **options)
    rng = np.random.default_rng(5)
    obs, infos = env.reset(seed=1)
    previous = {a: copy.deepcopy(infos[a]["measurement"]) for a in env.agents}
    history: list[NDArray] = []
    newly_visible = 0
    for _ in range(40):
        for a in env.agents:
            m = infos[a]["measurement"]
            expected = expected_observation(env, m, previous[a], history)
            np.testing.assert_allclose(obs[a], expected.astype(np.float32), rtol=1e-6, atol=1e-6)
            newly_visible += int((m.visible & ~previous[a].visible).sum())
        previous = {a: copy.deepcopy(infos[a]["measurement"]) for a in env.agents}
        command = rng.uniform(-0.6, 0.6, 2)  # inside the disc: history = commands as given
        history.append(command)
        obs, _, _, _, infos = env.step({a: command for a in env.agents})
    if "sensing_range" in options:
        assert newly_visible > 0


# -- visibility ---------------------------------------------------------------------------


@pytest.mark.parametrize("scene", ["scene1", "scene3"])
def test_entities_beyond_range_are_masked(scene: str) -> None:
    """Beyond sensing_range: ``visible`` False, zero measurement, and no slot in the obs."""
    sensing_range = 1.5
    env = orca_env.parallel_env(scene, sensing_range=sensing_range, k_nearest=6)
    rng = np.random.default_rng(1)
    obs, infos = env.reset(seed=0)
    hidden_seen = 0
    for _ in range(40):
        truth = true_entities(env)
        for i, agent in enumerate(env.agents):
            m = infos[agent]["measurement"]
            dist = np.linalg.norm(truth - truth[i], axis=1)
            np.testing.assert_array_equal(m.visible, dist <= sensing_range)
            assert not m.positions[~m.visible].any()
            hidden_seen += int((~m.visible).sum())
            slots = entity_slots(env, obs[agent])
            mask = slots[:, 6]
            assert set(np.unique(mask)) <= {0.0, 1.0}
            assert int(mask.sum()) == min(int(m.visible.sum()) - 1, env.k_nearest)
            assert not slots[mask == 0].any()
            present = slots[mask == 1]
            # Present slots are the visible others, nearest first by measured distance.
            measured_rel = m.positions[m.visible] - m.own_position
            measured_dist = np.sort(np.linalg.norm(measured_rel, axis=1))[1:]
            slot_dist = np.linalg.norm(present[:, 0:2].astype(np.float64), axis=1)
            np.testing.assert_allclose(slot_dist, measured_dist[: len(present)], atol=1e-5)
            assert (np.diff(slot_dist) >= -1e-5).all()
            assert (present[:, 5] > 0).all()
        actions = {
            a: 0.6 * infos[a]["measurement"].pref_velocity + rng.normal(0, 0.2, 2)
            for a in env.agents
        }
        obs, _, _, _, infos = env.step(actions)
        if not env.agents:
            break
    assert hidden_seen > 0


def test_dynamic_obstacles_appear_with_their_kind() -> None:
    """Visible dynamic obstacles fill slots with kind 1 and their radius."""
    env = orca_env.parallel_env("scene3", k_nearest=13, noise_std=0.0)
    obs, _ = env.reset(seed=0)
    slots = entity_slots(env, obs["robot_0"])
    dyn = slots[slots[:, 4] == KIND_DYNAMIC]
    assert len(dyn) == len(env.world.dynamic)
    np.testing.assert_allclose(np.sort(dyn[:, 5]), np.sort(env.world.dynamic.radii), atol=1e-6)


# -- actions ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        pytest.param(np.array([np.nan, 0.0]), id="nan"),
        pytest.param(np.array([0.0, np.inf]), id="inf"),
        pytest.param(np.array([-np.inf, np.inf]), id="infs"),
        pytest.param(np.zeros(3), id="shape3"),
        pytest.param(np.zeros((1, 2)), id="shape1x2"),
        pytest.param(0.5, id="scalar"),
        pytest.param("fast", id="string"),
        pytest.param(["a", "b"], id="strings"),
        pytest.param(None, id="none"),
    ],
)
def test_bad_action_names_the_robot(bad: Any) -> None:
    """A NaN, infinite, wrongly shaped or non-numeric action: ValueError naming the robot."""
    env = orca_env.parallel_env("scene1")
    env.reset(seed=0)
    actions: dict[str, Any] = zeros(env)
    actions["robot_3"] = bad
    with pytest.raises(ValueError, match="robot_3"):
        env.step(actions)
    assert env.trajectory.shape[0] == 1  # nothing moved
    env.step(zeros(env))
    assert env.trajectory.shape[0] == 2


def test_missing_action_names_the_robot() -> None:
    """Every acting robot needs an action."""
    env = orca_env.parallel_env("scene1")
    env.reset(seed=0)
    actions = zeros(env)
    del actions["robot_5"]
    with pytest.raises(ValueError, match="robot_5"):
        env.step(actions)
    with pytest.raises(ValueError, match="robot_0"):
        env.step({})


@pytest.mark.parametrize("name", ["robot_99", "ghost", "robot_12"])
def test_unknown_agent_named(name: str) -> None:
    """Actions for agents that do not exist are a ValueError naming them."""
    env = orca_env.parallel_env("scene1")
    env.reset(seed=0)
    actions = zeros(env)
    actions[name] = np.zeros(2)
    with pytest.raises(ValueError, match=re.escape(name)):
        env.step(actions)


def test_step_after_end_is_an_error() -> None:
    """Stepping an ended episode asks for reset()."""
    env = orca_env.parallel_env("scene1", max_cycles=1)
    env.reset(seed=0)
    env.step(zeros(env))
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_actions_outside_disc_move_at_max_speed() -> None:
    """A command outside the max-speed disc moves the robot at max speed in its direction."""
    env = orca_env.parallel_env("scene1", noise_std=0.0)
    env.reset(seed=0)
    command = np.array([5.0, -12.0])
    env.step({a: command for a in env.agents})
    moved = (env.trajectory[1] - env.trajectory[0]) / env.scene.time_step
    expected = command / np.linalg.norm(command) * env.scene.max_speed
    np.testing.assert_allclose(moved, np.broadcast_to(expected, moved.shape), atol=1e-12)


def test_recorded_command_is_clipped() -> None:
    """The odometry (measurement.command, history) records the command as executed."""
    env = orca_env.parallel_env("scene1", noise_std=0.0)
    env.reset(seed=0)
    obs, _, _, _, infos = env.step({a: np.array([5.0, 5.0]) for a in env.agents})
    limit = env.scene.max_speed * (1 + 1e-12)
    for agent in env.agents:
        assert np.linalg.norm(infos[agent]["measurement"].command) <= limit
        assert np.linalg.norm(obs[agent][4:6]) <= limit


def test_command_history_newest_first() -> None:
    """The observation's command history holds the last H commands, newest first."""
    env = orca_env.parallel_env("scene1", noise_std=0.0, history=3)
    env.reset(seed=0)
    commands = [np.array([0.1, 0.2]), np.array([-0.3, 0.1]), np.array([0.0, -0.4])]
    for c in commands:
        obs, _, _, _, infos = env.step({a: c for a in env.agents})
    np.testing.assert_allclose(obs["robot_0"][4:10], np.concatenate(commands[::-1]), atol=1e-7)
    np.testing.assert_array_equal(infos["robot_0"]["measurement"].command, commands[-1])


def near_goal_scene() -> Scene:
    """Robot 0 starts 0.2 m from its goal; robot 1 has far to go."""
    return Scene(
        id="near_goal",
        version=0,
        description="test",
        source="<test>",
        time_step=0.1,
        max_cycles=60,
        starts=np.array([[0.0, 0.0], [0.0, 2.0]]),
        radius=0.1,
        max_speed=1.0,
        task=TaskSpec(kind="goto", goals=np.array([[0.2, 0.0], [4.0, 2.0]]), goal_tolerance=0.05),
        noise_std=0.0,
    )


def test_actions_for_finished_robots_are_ignored() -> None:
    """Once a robot is done, whatever is passed for it (even NaN) has no effect."""
    env = OrcaParallelEnv(near_goal_scene())
    _, infos = env.reset(seed=0)
    while "robot_0" in env.agents:
        actions = {a: infos[a]["measurement"].pref_velocity for a in env.agents}
        _, rewards, terminations, _, infos = env.step(actions)
    assert terminations["robot_0"]
    assert rewards["robot_0"] > REWARD_DONE - 1.0  # the completion reward, once
    parked = env.trajectory[-1, 0].copy()
    for bad in (np.array([1.0, 1.0]), np.array([np.nan, 0.0]), "junk"):
        _, rewards, _, _, infos = env.step({"robot_0": bad, "robot_1": np.zeros(2)})
        assert set(rewards) == {"robot_1"}
        np.testing.assert_array_equal(env.trajectory[-1, 0], parked)
    # The finished robot is still measured by the others.
    assert infos["robot_1"]["measurement"].visible[0]


def finish_robot_0(env: OrcaParallelEnv) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reset ``env``, step with preferred velocities until robot 0 is done; the last obs, infos."""
    obs, infos = env.reset(seed=0)
    while "robot_0" in env.agents:
        actions = {a: infos[a]["measurement"].pref_velocity for a in env.agents}
        obs, _, _, _, infos = env.step(actions)
    return obs, infos


def test_finished_robots_are_parked_and_seen_as_parked() -> None:
    """Default: velocity exactly zero from the finishing step, measured as kind 2 (parked)."""
    env = OrcaParallelEnv(dataclasses.replace(near_goal_scene(), noise_std=0.01))
    obs, infos = finish_robot_0(env)
    assert env.scene.finished_robots == "parked"
    np.testing.assert_array_equal(env.world.velocities[0], [0.0, 0.0])
    assert env.world.parked.tolist() == [True, False]
    m = infos["robot_1"]["measurement"]
    assert m.kinds.tolist() == [KIND_PARKED, KIND_ROBOT]
    slots = entity_slots(env, obs["robot_1"])
    assert slots[0, 4] == KIND_PARKED and slots[0, 6] == 1.0
    env.step({"robot_1": np.zeros(2)})
    np.testing.assert_array_equal(env.world.velocities[0], [0.0, 0.0])


def test_finished_robots_cooperative_is_the_old_behaviour() -> None:
    """``cooperative``: stopped, but measured as a robot (and its velocity is stale one step)."""
    scene = dataclasses.replace(near_goal_scene(), finished_robots="cooperative")
    env = OrcaParallelEnv(scene)
    _, infos = finish_robot_0(env)
    assert not env.world.parked.any()
    assert infos["robot_1"]["measurement"].kinds.tolist() == [KIND_ROBOT, KIND_ROBOT]
    assert np.hypot(*env.world.velocities[0]) > 0.0  # the finishing step's velocity
    env.step({"robot_1": np.zeros(2)})
    np.testing.assert_array_equal(env.world.velocities[0], [0.0, 0.0])


def test_finished_robots_rvo2_keep_avoiding() -> None:
    """``rvo2``: a finished robot yields to one heading straight at it, as RVO2's agents do."""
    scene = dataclasses.replace(near_goal_scene(), finished_robots="rvo2")
    env = OrcaParallelEnv(scene)
    finish_robot_0(env)
    parked = env.world.positions[0].copy()
    for _ in range(40):  # robot 1 drives straight through robot 0's spot
        toward = env.world.positions[0] - env.world.positions[1]
        env.step({"robot_1": toward / np.linalg.norm(toward)})
    assert np.linalg.norm(env.world.positions[0] - parked) > 0.01
    assert env.world.task_state.done[0] and not env.world.parked.any()


def test_finished_robots_option_reaches_the_env() -> None:
    for mode in ("parked", "cooperative", "rvo2"):
        assert orca_env.parallel_env("scene1", finished_robots=mode).scene.finished_robots == mode
    with pytest.raises(ValueError, match="finished_robots"):
        orca_env.parallel_env("scene1", finished_robots="gone")


# -- options ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda **kw: orca_env.parallel_env("scene1", **kw), id="parallel_env"),
        pytest.param(lambda **kw: orca_env.env("scene1", **kw), id="env"),
        pytest.param(lambda **kw: orca_env.scene1_v2.parallel_env(**kw), id="scene1_v2"),
        pytest.param(lambda **kw: orca_env.scene3_v2.env(**kw), id="scene3_v2.env"),
    ],
)
def test_unknown_option_lists_valid_ones(make: Any) -> None:
    """Unknown keyword options are a TypeError naming them and listing the valid ones."""
    with pytest.raises(TypeError) as err:
        make(noise=0.1)
    message = str(err.value)
    assert "noise" in message
    assert all(option in message for option in OPTIONS)


def test_options_are_the_scene_options_then_the_env_ones() -> None:
    env_options = (
        "render_mode",
        "k_nearest",
        "k_static",
        "history",
        "record_trajectory",
        "info_format",
        "observation",
        "lidar_beams",
        "lidar_range",
        "lidar_fov",
        "lidar_noise",
        "lidar_robot",
    )
    assert OPTIONS[: len(SCENE_OPTIONS)] == SCENE_OPTIONS
    assert OPTIONS[len(SCENE_OPTIONS) :] == env_options


@pytest.mark.parametrize("scene", ["scene1", "scene_object"])
def test_the_class_names_an_unknown_option(scene: str) -> None:
    """``OrcaParallelEnv`` itself (not only ``parallel_env``) refuses an unknown keyword."""
    target: str | Scene = (
        orca_env.parallel_env("scene1").scene if scene == "scene_object" else scene
    )
    with pytest.raises(TypeError, match="noise") as err:
        OrcaParallelEnv(target, noise=0.1)
    assert all(option in str(err.value) for option in OPTIONS)


def test_scene_options_reach_the_scene() -> None:
    env = OrcaParallelEnv("scene1", num_robots=3, noise_std=0.0, max_cycles=7)
    assert (env.scene.num_robots, env.scene.noise_std, env.max_cycles) == (3, 0.0, 7)
    scene = env.scene
    assert OrcaParallelEnv(scene, noise_std=None).scene is scene  # None: not an override
    with pytest.raises(ValueError, match="not a Scene"):
        OrcaParallelEnv(scene, noise_std=0.0)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("k_nearest", -1),
        ("k_nearest", 1.5),
        ("k_nearest", "2"),
        ("k_nearest", None),
        ("k_static", -2),
        ("history", -1),
        ("history", 2.0),
    ],
)
def test_bad_observation_sizes(name: str, value: Any) -> None:
    """Observation sizes must be ints >= 0."""
    with pytest.raises(ValueError, match=name):
        orca_env.parallel_env("scene1", **{name: value})


@pytest.mark.parametrize(("k_nearest", "k_static", "history"), [(0, 0, 0), (20, 9, 1), (2, 4, 5)])
def test_observation_sizes(k_nearest: int, k_static: int, history: int) -> None:
    """The observation has the documented length, also when K exceeds the entities."""
    env = orca_env.parallel_env("scene2", k_nearest=k_nearest, k_static=k_static, history=history)
    obs, _ = env.reset(seed=0)
    size = observation_size(k_nearest, k_static, history)
    assert env.observation_space("robot_0").shape == (size,)
    assert all(o.shape == (size,) and o.dtype == np.float32 for o in obs.values())
    if k_nearest > 7:
        slots = entity_slots(env, obs["robot_0"])
        assert slots[:, 6].sum() == 7 and not slots[7:].any()


def test_time_step_option_keeps_duration() -> None:
    """time_step without max_cycles rescales the step budget to keep the episode's seconds."""
    base = orca_env.parallel_env("scene1")
    fast = orca_env.parallel_env("scene1", time_step=0.1)
    assert fast.scene.time_step == 0.1
    assert fast.max_cycles * 0.1 == pytest.approx(base.max_cycles * base.scene.time_step)
    both = orca_env.parallel_env("scene1", time_step=0.1, max_cycles=7)
    assert both.max_cycles == 7


@pytest.mark.parametrize(
    ("pattern", "replacement", "field"),
    [
        (r"^radius =", "radus =", "robots.radus"),
        (r"^orbit_turns =", "orbit_turn =", "task.orbit_turn"),
        (r"^max_cycles =", "max_cylces =", "max_cylces"),
        (r"^noise_std =", "noise_sd =", "sensing.noise_sd"),
        (r"^time_horizon =", "time_horizn =", "orca.time_horizn"),
    ],
)
def test_scene_file_typo_names_the_field(
    tmp_path: Path, pattern: str, replacement: str, field: str
) -> None:
    """A misspelt key in a user's scene file: ValueError naming the dotted field."""
    text = (DATA_DIR / "scene1.toml").read_text()
    good = tmp_path / "good.toml"
    good.write_text(text)
    assert len(orca_env.parallel_env(str(good)).possible_agents) == 12
    bad_text, count = re.subn(pattern, replacement, text, count=1, flags=re.MULTILINE)
    assert count == 1
    bad = tmp_path / "typo.toml"
    bad.write_text(bad_text)
    with pytest.raises(ValueError, match=re.escape(field)) as err:
        orca_env.parallel_env(str(bad))
    assert "typo.toml" in str(err.value)
    with pytest.raises(ValueError, match=re.escape(field)):
        orca_env.parallel_env(bad)  # a Path works too


# -- spaces and infos ---------------------------------------------------------------------


def test_spaces_are_cached_per_agent() -> None:
    """observation_space(agent) and action_space(agent) return the same object every call."""
    env = orca_env.parallel_env("scene3")
    first = {a: (env.observation_space(a), env.action_space(a)) for a in env.possible_agents}
    env.reset(seed=0)
    env.step({a: env.action_space(a).sample() for a in env.agents})
    env.reset(seed=1)
    for a in env.possible_agents:
        assert env.observation_space(a) is first[a][0]
        assert env.action_space(a) is first[a][1]
    with pytest.raises(ValueError, match="robot_12"):
        env.observation_space("robot_12")
    with pytest.raises(ValueError, match="nobody"):
        env.action_space("nobody")
    assert env.action_space("robot_0").high[0] == pytest.approx(env.scene.max_speed)


def test_infos_for_every_agent() -> None:
    """reset and step return an infos entry (with a measurement) for every acting agent."""
    env = OrcaParallelEnv(near_goal_scene())
    obs, infos = env.reset(seed=0)
    assert set(infos) == set(obs) == set(env.possible_agents)
    while env.agents:
        acting = list(env.agents)
        actions = {a: infos[a]["measurement"].pref_velocity for a in acting}
        obs, rewards, terms, truncs, infos = env.step(actions)
        for d in (obs, rewards, terms, truncs, infos):
            assert set(d) == set(acting)
        for a in acting:
            assert infos[a]["measurement"].robot == env.agent_name_mapping[a]


def test_returned_infos_are_not_changed_later() -> None:
    """What step() returned stays as it was after later steps and resets."""
    env = orca_env.parallel_env("scene1", noise_std=0.0)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.array([0.3, 0.2]) for a in env.agents})
    saved = copy.deepcopy(infos)
    env.reset(seed=0)
    assert data_equivalence(infos, saved, exact=True)


def test_infos_of_different_calls_share_no_arrays() -> None:
    """Infos returned by different calls share no object (as Gymnasium's checker asks)."""
    env = orca_env.parallel_env("scene3")
    _, first = env.reset(seed=0)
    _, _, _, _, second = env.step(zeros(env))
    assert not shares_objects(first, second)


def shares_objects(a: Any, b: Any) -> bool:
    """Whether a mutable part (dict, list, array) of ``a`` is the very object of one in ``b``."""

    def parts(x: Any) -> list[Any]:
        if isinstance(x, dict):
            return [x, *(p for v in x.values() for p in parts(v))]
        if isinstance(x, (list, tuple)):
            return [*([x] if isinstance(x, list) else []), *(p for v in x for p in parts(v))]
        return [x] if isinstance(x, np.ndarray) else []

    seen = {id(p) for p in parts(b)}
    return any(id(p) in seen for p in parts(a))


# -- episode metrics ----------------------------------------------------------------------


def test_orca_on_true_state_completes_scene1() -> None:
    """ORCA on the true state: every robot finishes scene 1 without a collision."""
    env = orca_env.parallel_env("scene1")
    _, infos = env.reset(seed=0)
    steps = 0
    while env.agents:
        assert all("episode_metrics" not in infos[a] for a in env.agents)
        commands = orca_on_true_state(env)
        actions = {a: commands[env.agent_name_mapping[a]] for a in env.agents}
        _, rewards, terminations, truncations, infos = env.step(actions)
        steps += 1
        assert not any(truncations.values())
        for a, done in terminations.items():
            if done:
                assert rewards[a] > REWARD_DONE - 1.0
    n = env.scene.num_robots
    episode = infos[next(iter(infos))]["episode_metrics"]
    assert set(episode) >= EPISODE_KEYS
    assert all(info["episode_metrics"] == episode for info in infos.values())
    assert episode == env.episode_metrics()
    assert episode["success"] and episode["stuck"] == 0
    assert episode["collisions"] == {"robot": 0, "static": 0, "dynamic": 0}
    assert not episode["collided"]
    assert episode["collisions_per_robot"] == {k: [0] * n for k in ("robot", "static", "dynamic")}
    assert episode["collisions_1mm"] == {"robot": 0, "static": 0, "dynamic": 0}
    assert not episode["collided_1mm"]
    assert set(episode["max_penetration"]) == {"robot", "static", "dynamic"}
    assert all(0.0 <= d <= 1e-6 for d in episode["max_penetration"].values())
    assert episode["time"] == pytest.approx(steps * env.scene.time_step)
    assert all(0 < t <= episode["time"] + 1e-9 for t in episode["completion_time"])
    assert max(episode["completion_time"]) == pytest.approx(episode["time"])
    optimal = np.asarray(episode["optimal_path_length"])
    path = np.asarray(episode["path_length"])
    assert optimal.shape == path.shape == (n,)
    assert (optimal > 0).all() and (0.5 * optimal < path).all() and (path < 3 * optimal).all()
    assert episode["min_clearance"] >= -1e-6
    assert all(0.0 <= t <= episode["time"] for t in episode["danger_time"])


def test_zero_actions_until_truncation() -> None:
    """Robots that never move: truncated at max_cycles, all stuck, no success."""
    env = orca_env.parallel_env("scene1", max_cycles=25)
    env.reset(seed=0)
    for step in range(1, 26):
        _, rewards, terminations, truncations, infos = env.step(zeros(env))
        assert not any(terminations.values())
        assert all(truncations.values()) == (step == 25)
        assert all(r == pytest.approx(-PENALTY_TIME) for r in rewards.values())
    assert not env.agents
    n = env.scene.num_robots
    episode = infos["robot_0"]["episode_metrics"]
    assert set(episode) >= EPISODE_KEYS
    assert episode["stuck"] == n and not episode["success"]
    assert episode["completion_time"] == [None] * n
    assert episode["path_length"] == [0.0] * n
    assert episode["time"] == pytest.approx(25 * env.scene.time_step)
    assert not episode["collided"] and not episode["collided_1mm"]
    assert episode["collisions_1mm"] == {"robot": 0, "static": 0, "dynamic": 0}
    assert episode["max_penetration"] == {"robot": 0.0, "static": 0.0, "dynamic": 0.0}
    assert episode["min_clearance"] > 0
    assert episode["danger_time"] == [0.0] * n


def test_goto_rewards_are_progress_minus_time() -> None:
    """goto: reward = metres of true progress to the goal - PENALTY_TIME - contact penalties."""
    env = orca_env.parallel_env("scene2", noise_std=0.05)
    rng = np.random.default_rng(2)
    env.reset(seed=0)
    goals = env.world.goals
    events = np.zeros(env.scene.num_robots)
    for _ in range(30):
        before = env.trajectory[-1]
        _, rewards, _, _, _ = env.step({a: rng.uniform(-0.9, 0.9, 2) for a in env.agents})
        after = env.trajectory[-1]
        per_robot = env.episode_metrics()["collisions_per_robot"]
        total = sum(np.asarray(per_robot[k]) * PENALTY_COLLISION[k] for k in PENALTY_COLLISION)
        progress = np.linalg.norm(goals - before, axis=1) - np.linalg.norm(goals - after, axis=1)
        for a, r in rewards.items():
            i = env.agent_name_mapping[a]
            assert r == pytest.approx(progress[i] - PENALTY_TIME - (total[i] - events[i]), abs=1e-9)
        events = total


# -- contact events -----------------------------------------------------------------------

DT = 0.125
"""s; with speeds of 0.5 m/s every position in the contact scenes is exact in binary."""


def contact_scene(
    obstacles: tuple[NDArray[np.float64], ...] = (),
    dynamic: tuple[DynamicObstacleSpec, ...] = (),
) -> Scene:
    """Two robots (radius 0.125 m) at (-1, 0) and (1, 0), goals far away, no noise."""
    return Scene(
        id="contacts",
        version=0,
        description="test",
        source="<test>",
        time_step=DT,
        max_cycles=500,
        starts=np.array([[-1.0, 0.0], [1.0, 0.0]]),
        radius=0.125,
        max_speed=1.0,
        obstacles=obstacles,
        dynamic_obstacles=dynamic,
        noise_std=0.0,
        task=TaskSpec(kind="goto", goals=np.array([[-1.0, 9.0], [1.0, 9.0]]), goal_tolerance=0.01),
    )


def drive(
    env: OrcaParallelEnv,
    v0: tuple[float, float],
    v1: tuple[float, float],
    steps: int,
    kind: str = "robot",
) -> list[int]:
    """Step with constant commands; the event count of ``kind`` after each step (robot-robot
    events once per pair)."""
    counts = []
    for _ in range(steps):
        env.step({"robot_0": np.array(v0), "robot_1": np.array(v1)})
        counts.append(env.episode_metrics()["collisions"][kind])
    return counts


def test_robot_contact_counted_once_per_start() -> None:
    """Touching is not contact; overlapping counts once (per pair) until they separate."""
    env = OrcaParallelEnv(contact_scene())
    env.reset(seed=0)
    # 14 steps of closing at 2 x 0.0625 m: exactly touching (centre distance 0.25 m).
    assert drive(env, (0.5, 0.0), (-0.5, 0.0), 14) == [0] * 14
    np.testing.assert_array_equal(env.trajectory[-1], [[-0.125, 0.0], [0.125, 0.0]])
    assert drive(env, (0.0, 0.0), (0.0, 0.0), 3) == [0] * 3
    assert env.episode_metrics()["min_clearance"] == 0.0
    # Pass through each other (the simulation is kinematic): one event each, not one per step.
    rewards = []
    for _ in range(6):
        _, r, _, _, _ = env.step({"robot_0": np.array([0.5, 0.0]), "robot_1": np.array([-0.5, 0])})
        rewards.append(r)
    metrics = env.episode_metrics()
    assert metrics["collisions_per_robot"]["robot"] == [1, 1]
    assert metrics["collisions"] == {"robot": 1, "static": 0, "dynamic": 0}  # once per pair
    assert metrics["collided"] and metrics["min_clearance"] < 0
    penalty = PENALTY_COLLISION["robot"]
    assert rewards[0]["robot_0"] < -penalty + 0.1  # the start of the contact
    assert all(r["robot_0"] > -1.0 for r in rewards[1:])  # no penalty while it lasts
    np.testing.assert_array_equal(env.trajectory[-1], [[0.25, 0.0], [-0.25, 0.0]])
    # Come back: touching again first (no event), then a second contact.
    counts = drive(env, (-0.5, 0.0), (0.5, 0.0), 3)
    assert counts == [1, 1, 2]
    assert env.episode_metrics()["collisions_per_robot"]["robot"] == [2, 2]


def test_contact_depth_metrics() -> None:
    """Overlaps deeper than 1 mm count apart, once per start; the deepest overlap is kept."""
    env = OrcaParallelEnv(contact_scene())
    env.reset(seed=0)
    assert drive(env, (0.5, 0.0), (-0.5, 0.0), 14) == [0] * 14  # exactly touching
    # 0.004 m/s for one step: 0.5 mm deep, a contact but not a deep one.
    assert drive(env, (0.004, 0.0), (0.0, 0.0), 1) == [1]
    metrics = env.episode_metrics()
    assert metrics["collided"] and not metrics["collided_1mm"]
    assert metrics["collisions_1mm"] == {"robot": 0, "static": 0, "dynamic": 0}
    assert metrics["max_penetration"]["robot"] == pytest.approx(0.0005, abs=1e-12)
    # 1.5 mm further (2 mm deep), then held for a while: one deep event of the pair.
    assert drive(env, (0.012, 0.0), (0.0, 0.0), 1) == [1]
    assert drive(env, (0.0, 0.0), (0.0, 0.0), 4) == [1] * 4
    metrics = env.episode_metrics()
    assert metrics["collided_1mm"]
    assert metrics["collisions_1mm"] == {"robot": 1, "static": 0, "dynamic": 0}
    assert metrics["max_penetration"] == pytest.approx(
        {"robot": 0.002, "static": 0.0, "dynamic": 0.0}, abs=1e-12
    )
    # Back off to 0.5 mm: still the same contact, and the deepest overlap stays 2 mm.
    drive(env, (-0.012, 0.0), (0.0, 0.0), 1)
    assert env.episode_metrics()["max_penetration"]["robot"] == pytest.approx(0.002, abs=1e-12)
    assert env.episode_metrics()["collisions_1mm"]["robot"] == 1
    # Separate, then pass through each other: a second contact, deep; the centres come within
    # 0.5 mm of each other (the 0.5 mm offset stays), an overlap of 0.25 - 0.0005 m.
    assert drive(env, (-0.5, 0.0), (0.5, 0.0), 2) == [1, 1]
    assert drive(env, (0.5, 0.0), (-0.5, 0.0), 6)[-1] == 2
    metrics = env.episode_metrics()
    assert metrics["collisions_1mm"] == {"robot": 2, "static": 0, "dynamic": 0}
    assert metrics["max_penetration"]["robot"] == pytest.approx(0.2495, abs=1e-9)
    assert metrics["max_penetration"]["static"] == metrics["max_penetration"]["dynamic"] == 0.0
    # Reset starts over.
    env.reset(seed=0)
    metrics = env.episode_metrics()
    assert metrics["collisions_1mm"] == {"robot": 0, "static": 0, "dynamic": 0}
    assert metrics["max_penetration"] == {"robot": 0.0, "static": 0.0, "dynamic": 0.0}


def test_static_contact_counted_once_per_start() -> None:
    """A robot resting against a wall is no contact; pushing in counts once until it leaves."""
    box = np.array([[0.5, -0.5], [1.5, -0.5], [1.5, 0.5], [0.5, 0.5]])  # counter-clockwise
    scene = dataclasses.replace(
        contact_scene(obstacles=(box,)), starts=np.array([[-0.375, 0.0], [-1.0, 2.0]])
    )
    env = OrcaParallelEnv(scene)
    env.reset(seed=0)
    # 10 steps of 0.0625 m: centre at 0.25, 0.25 m from the wall (more than the radius).
    assert drive(env, (0.5, 0.0), (0.0, 0.0), 10, "static") == [0] * 10
    # 2 more: centre at 0.375, exactly touching the face at x = 0.5.
    assert drive(env, (0.5, 0.0), (0.0, 0.0), 2, "static") == [0, 0]
    assert env.episode_metrics()["min_clearance"] == 0.0
    # Into the box and deep inside it for a while: one event.
    assert drive(env, (0.5, 0.0), (0.0, 0.0), 12, "static") == [1] * 12
    # Out again (leaving the way it came), then back in: a second event.
    assert drive(env, (-0.5, 0.0), (0.0, 0.0), 15, "static")[-1] == 1
    assert drive(env, (0.5, 0.0), (0.0, 0.0), 6, "static")[-1] == 2
    metrics = env.episode_metrics()
    assert metrics["collisions_per_robot"]["static"] == [2, 0]
    assert metrics["collisions"]["robot"] == metrics["collisions"]["dynamic"] == 0
    assert metrics["collisions_1mm"] == {"robot": 0, "static": 2, "dynamic": 0}
    assert metrics["max_penetration"]["static"] > 2 * 0.125  # the centre went inside the box


def test_dynamic_contact_counted_once_per_pass() -> None:
    """A shuttle passing over a standing robot counts one event per pass."""
    shuttle = DynamicObstacleSpec(
        motion="back_and_forth",
        radius=0.125,
        max_speed=1.0,
        start=np.array([-1.0, -1.0]),
        points=np.array([[-1.0, -1.0], [-1.0, 1.0]]),
    )
    env = OrcaParallelEnv(contact_scene(dynamic=(shuttle,)))
    env.reset(seed=0)
    # One leg is 2 m at 0.125 m per step: 16 steps; three legs cross robot 0 three times.
    counts = drive(env, (0.0, 0.0), (0.0, 0.0), 48, "dynamic")
    assert counts[-1] == 3
    assert np.all(np.diff(counts) >= 0) and set(np.diff([0, *counts])) <= {0, 1}
    assert env.episode_metrics()["collisions_per_robot"]["dynamic"] == [3, 0]
