"""Every built-in policy on short episodes: finite commands within max speed, for exactly the
agents asked, on the paper's scenes 1 (4 robots) and 3."""

from __future__ import annotations

import numpy as np
import pytest
from baseline_helpers import run_steps

import orca_env
from baselines import BUILTIN_POLICIES, Policy, context_of, make_policy, run_episode

SCENES = [("scene1", {"num_robots": 4}), ("scene3", {})]


@pytest.mark.parametrize("name", list(BUILTIN_POLICIES))
@pytest.mark.parametrize(("scene", "options"), SCENES, ids=[s for s, _ in SCENES])
def test_short_episode_commands_are_finite_and_within_max_speed(
    name: str, scene: str, options: dict
) -> None:
    env = orca_env.parallel_env(scene, **options)
    policy = make_policy(name)
    assert isinstance(policy, Policy)
    assert policy.name == name
    observations, infos = env.reset(seed=3)
    policy.reset(context_of(env, policy), seed=3)
    max_speed = env.scene.max_speed
    for _ in range(40):
        actions = policy.act(observations, infos)
        assert set(actions) == set(observations)
        for command in actions.values():
            command = np.asarray(command)
            assert command.shape == (2,)
            assert np.isfinite(command).all()
            assert np.hypot(*command) <= max_speed * (1 + 1e-9)
        observations, _, _, _, infos = env.step(actions)


@pytest.mark.parametrize("name", list(BUILTIN_POLICIES))
def test_commands_only_for_the_agents_asked(name: str) -> None:
    env = orca_env.parallel_env("scene3")
    policy = make_policy(name)
    observations, infos = env.reset(seed=0)
    policy.reset(context_of(env, policy), seed=0)
    subset = {a: observations[a] for a in ("robot_2", "robot_7")}
    actions = policy.act(subset, infos)
    assert sorted(actions) == ["robot_2", "robot_7"]
    assert policy.act({}, infos) == {}


@pytest.mark.parametrize("name", ["orca", "orca_kf", "orca_cvkf"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_orca_family_finishes_scene1_with_shallow_contacts_at_most(name: str, seed: int) -> None:
    """Without a margin ORCA keeps robots at touching distance, so 1 cm noise makes a few
    shallow contacts (the leaderboard: a few % of episodes); orca_cvkf's margin makes none."""
    env = orca_env.parallel_env("scene1", noise_std=0.01)
    result = run_episode(env, make_policy(name), seed=seed)
    assert result["success"], result
    assert max(result["max_penetration"].values()) < 0.02, result
    if name == "orca_cvkf":
        assert result["collisions"] == {"robot": 0, "static": 0, "dynamic": 0}, result


def test_greedy_is_the_preferred_velocity() -> None:
    env = orca_env.parallel_env("scene3")
    policy = make_policy("greedy")
    observations, infos = env.reset(seed=0)
    policy.reset(context_of(env, policy), seed=0)
    actions = policy.act(observations, infos)
    for agent, command in actions.items():
        np.testing.assert_array_equal(command, infos[agent]["measurement"].pref_velocity)


def test_act_before_reset_and_missing_measurement_raise() -> None:
    env = orca_env.parallel_env("scene1", num_robots=4)
    observations, infos = env.reset(seed=0)
    policy = make_policy("orca")
    with pytest.raises(RuntimeError, match="reset"):
        policy.act(observations, infos)
    policy.reset(context_of(env, policy), seed=0)
    with pytest.raises(ValueError, match="measurement"):
        policy.act(observations, {})


def test_reset_clears_per_robot_state() -> None:
    env = orca_env.parallel_env("scene3")
    for name in ("orca", "orca_kf", "orca_cvkf"):
        policy = make_policy(name)
        first = run_steps(env, policy, seed=5, steps=30)
        again = run_steps(env, policy, seed=5, steps=30)  # same policy object, reset again
        for a, b in zip(first, again, strict=True):
            assert a.keys() == b.keys()
            for agent in a:
                np.testing.assert_array_equal(a[agent], b[agent])


def test_oracle_needs_the_world() -> None:
    env = orca_env.parallel_env("scene3")
    policy = make_policy("orca_oracle")
    assert policy.needs_true_state
    assert context_of(env, policy).world is env.world
    context = context_of(env, make_policy("orca"))
    assert context.world is None
    with pytest.raises(ValueError, match="true state"):
        policy.reset(context, seed=0)


def test_oracle_matches_measured_pipeline_without_noise() -> None:
    """At zero noise orca_kf (raw-like filter, full responsibility) equals the oracle without
    its extras (no margin, last obstacle velocities, RVO2's linear program 3)."""
    env = orca_env.parallel_env("scene3", noise_std=0.0)
    plain = "orca_oracle:margin=0,preview=false,hard_noncooperative=false"
    oracle = run_steps(env, make_policy(plain), seed=1, steps=60)
    measured = run_steps(env, make_policy("orca_kf"), seed=1, steps=60)
    for a, b in zip(oracle[1:], measured[1:], strict=True):  # step 0: no velocities yet
        for agent in a:
            np.testing.assert_allclose(a[agent], b[agent], atol=1e-6)


@pytest.mark.parametrize("name", ["orca", "orca_kf", "orca_cvkf", "orca_oracle"])
def test_bad_options_raise(name: str) -> None:
    with pytest.raises(ValueError, match="perturbation"):
        make_policy(name, perturbation=-1.0)


def test_apf_pushes_away_from_near_things_only() -> None:
    from baseline_helpers import measurement, open_context

    from baselines import PotentialFieldPolicy
    from baselines.apf import INFLUENCE_DISTANCE

    context = open_context("scene2", num_robots=None)  # walls
    policy = PotentialFieldPolicy()
    policy.reset(context, seed=0)
    n, e = context.num_robots, len(context.entity_names)
    kinds = np.zeros(e, dtype=np.int64)
    far = np.array([[50.0 + 3 * k, 50.0] for k in range(e)])
    m = measurement(0, far, kinds, pref=(0.3, 0.0), radius=context.scene.radius)
    free = policy.act({"robot_0": np.zeros(1)}, {"robot_0": {"measurement": m}})["robot_0"]
    np.testing.assert_allclose(free, [0.3, 0.0])  # nothing within the influence distance
    close = far.copy()
    close[1] = close[0] + [2 * context.scene.radius + 0.05, 0.0]  # 5 cm ahead
    m = measurement(0, close, kinds, pref=(0.3, 0.0), radius=context.scene.radius)
    pushed = policy.act({"robot_0": np.zeros(1)}, {"robot_0": {"measurement": m}})["robot_0"]
    assert pushed[0] < 0.0 and abs(pushed[1]) < 1e-12  # straight back
    assert np.hypot(*pushed) <= context.scene.max_speed * (1 + 1e-9)
    assert n == e and INFLUENCE_DISTANCE > 0.05


def test_apf_pushes_away_from_static_edges() -> None:
    from baseline_helpers import measurement, open_context

    from baselines import PotentialFieldPolicy

    context = open_context("scene3_erratic", num_robots=None)  # a box: x 0.9..1.1, y 1.9..2.1
    policy = PotentialFieldPolicy()
    policy.reset(context, seed=0)
    e = len(context.entity_names)
    kinds = np.array([0] * context.num_robots + [1] * (e - context.num_robots))
    pos = np.array([[50.0 + 3 * k, 50.0] for k in range(e)])
    pos[0] = (1.0, 1.75)  # 5 cm below the box (radius 0.1)
    m = measurement(0, pos, kinds, pref=(0.0, 0.0), radius=context.scene.radius)
    pushed = policy.act({"robot_0": np.zeros(1)}, {"robot_0": {"measurement": m}})["robot_0"]
    assert pushed[1] < -0.5 and abs(pushed[0]) < 1e-12


def test_perturbation_prevents_the_symmetric_circle_deadlock() -> None:
    """docs/design.md, symmetric deadlock: noise-free antipodal swap on a circle. Without the
    turn of the preferred velocity the ring never opens; with the default 0.05 rad it does."""
    env = orca_env.parallel_env("circle", noise_std=0.0)
    stuck = run_episode(env, make_policy("orca", perturbation=0.0), seed=0)
    assert not stuck["success"] and stuck["stuck"] == env.scene.num_robots
    for seed in (0, 1):
        freed = run_episode(env, make_policy("orca"), seed=seed)
        assert freed["success"], freed
