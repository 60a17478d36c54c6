"""The residual wrapper: both modes, the reward terms, bad actions, the PettingZoo API."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from baselines.base import context_of
from baselines.registry import make_policy
from baselines.rollout import run_episode
from orca_env.env.parallel import parallel_env
from training.residual_env import (
    ResidualConfig,
    ResidualController,
    ResidualParallelEnv,
    RewardWeights,
)


class ConstantResidual:
    """A policy that runs the residual controller with one fixed action for every robot."""

    name = "constant_residual"
    needs_true_state = False

    def __init__(self, config: ResidualConfig, action: tuple[float, float]) -> None:
        self.controller = ResidualController(config)
        self.action = np.array(action)

    def reset(self, context, seed=None) -> None:
        self.controller.reset(context, seed=seed)

    def act(self, observations, infos):
        learning = self.controller.observe(observations, infos)
        return self.controller.commands({a: self.action for a in learning})


@pytest.mark.parametrize("mode", ["output", "preferred"])
@pytest.mark.parametrize("base", ["orca", "orca_kf"])
def test_zero_correction_is_the_base_policy_exactly(mode: str, base: str) -> None:
    options = {"max_cycles": 120}
    alone = run_episode(parallel_env("scene3", **options), make_policy(base), seed=3)
    residual = ConstantResidual(ResidualConfig(base=base, mode=mode), (0.0, 0.0))
    env = parallel_env("scene3", **options)
    with_residual = run_episode(env, residual, seed=3)
    assert with_residual == alone


def _one_step(
    mode: str, action: tuple[float, float], max_correction: float = 0.5, **options: object
):
    env = parallel_env(options.pop("scene", "scene3"), max_cycles=50, **options)
    observations, infos = env.reset(seed=1)
    controller = ResidualController(ResidualConfig(mode=mode, max_correction=max_correction))
    controller.reset(context_of(env, controller.base), seed=1)
    learning = controller.observe(observations, infos)
    commands = controller.commands({a: np.array(action) for a in learning})
    return env, learning, controller, commands, infos


def test_learning_observation_is_the_observation_then_the_scaled_base_velocity() -> None:
    env, learning, controller, _, _ = _one_step("output", (0.0, 0.0))
    observations, _ = parallel_env("scene3").reset(seed=1)
    for agent, vector in learning.items():
        size = env.observation_space(agent).shape[0]
        assert vector.dtype == np.float32 and vector.shape == (size + 2,)
        np.testing.assert_array_equal(vector[:size], observations[agent])
        base = controller.base_velocities()[agent] / env.scene.max_speed
        np.testing.assert_allclose(vector[size:], base, rtol=1e-6)


def test_output_mode_adds_the_scaled_correction_and_clips_to_the_disc() -> None:
    env, _, controller, commands, _ = _one_step("output", (0.2, -0.4), max_correction=0.5)
    speed = env.scene.max_speed
    for agent, command in commands.items():
        expected = controller.base_velocities()[agent] + np.array([0.2, -0.4]) * 0.5 * speed
        if np.linalg.norm(expected) > speed:
            expected *= speed / np.linalg.norm(expected)
        np.testing.assert_allclose(command, expected, atol=1e-12)
    _, _, _, commands, _ = _one_step("output", (1.0, 1.0), max_correction=2.0)
    for command in commands.values():
        assert np.linalg.norm(command) <= speed * (1 + 1e-12)


def test_preferred_mode_is_orca_on_the_shifted_preference() -> None:
    # One robot alone: ORCA answers its (perturbed) preference plus the shift, within the disc.
    env, _, controller, commands, infos = _one_step(
        "preferred", (1.0, 0.0), max_correction=0.5, scene="scene1", num_robots=1
    )
    speed = env.scene.max_speed
    # The perturbed preference of this step (the ORCA family's symmetry-breaking turn):
    (agent, _), perturbed = controller._estimates.pairs[0], controller._estimates.pref_velocities[0]
    expected = perturbed + np.array([0.5 * speed, 0.0])
    expected *= min(1.0, speed / np.linalg.norm(expected))
    np.testing.assert_allclose(commands[agent], expected, atol=1e-9)
    assert not np.allclose(commands[agent], controller.base_velocities()[agent])
    pref = infos[agent]["measurement"].pref_velocity
    assert np.arccos(perturbed @ pref / np.linalg.norm(pref) ** 2) <= 0.05 + 1e-9
    # Among others, ORCA's half-planes still hold the command back: it differs from output mode.
    _, _, _, preferred, _ = _one_step("preferred", (1.0, 0.0))
    _, _, _, output, _ = _one_step("output", (1.0, 0.0))
    assert any(not np.allclose(preferred[a], output[a]) for a in preferred)
    for command in preferred.values():
        assert np.linalg.norm(command) <= speed * (1 + 1e-9)


def test_actions_outside_the_box_are_clipped() -> None:
    _, _, _, big, _ = _one_step("output", (5.0, -7.0))
    _, _, _, edge, _ = _one_step("output", (1.0, -1.0))
    for agent in big:
        np.testing.assert_array_equal(big[agent], edge[agent])


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.array([np.nan, 0.0]), "not finite"),
        (np.array([np.inf, 0.0]), "not finite"),
        (np.zeros(3), r"shape \(2,\)"),
        ("left", "2 numbers"),
    ],
)
def test_bad_actions_are_errors_naming_the_robot(action: object, message: str) -> None:
    env = ResidualParallelEnv("scene3", max_cycles=20)
    observations, _ = env.reset(seed=0)
    actions = {a: np.zeros(2) for a in observations}
    actions["robot_4"] = action
    with pytest.raises(ValueError, match=f"robot_4.*{message}|{message}.*robot_4"):
        env.step(actions)
    del actions["robot_4"]
    with pytest.raises(ValueError, match="no residual action for robot_4"):
        env.step(actions)
    with pytest.raises(ValueError, match=r"unknown agents: \['robot_99'\]"):
        env.step({**actions, "robot_4": np.zeros(2), "robot_99": np.zeros(2)})


def test_reward_is_the_documented_sum_of_terms() -> None:
    weights = RewardWeights()
    env = ResidualParallelEnv("scene3", reward=weights, max_cycles=400)
    _, infos = env.reset(seed=5)
    rng = np.random.default_rng(0)
    checked_terms = capped = 0
    dt = env.scene.time_step
    while env.agents:
        actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        acting = list(env.agents)
        cap = {a: np.linalg.norm(infos[a]["measurement"].pref_velocity) * dt for a in acting}
        _, rewards, terminations, _, infos = env.step(actions)
        out = env.env.last_step
        for agent in acting:
            i = env.env.agent_name_mapping[agent]
            a = np.clip(actions[agent], -1, 1)
            capped += out.progress[i] > cap[agent]
            expected = (
                weights.progress * min(out.progress[i], cap[agent])
                + weights.done * out.finished[i]
                - (0.0 if terminations[agent] else weights.time)
                - sum(weights.collision[k] * out.contacts[k][i] for k in weights.collision)
                - weights.closeness * max(0.0, 1.0 - out.clearance[i] / weights.close_distance)
                - weights.correction * float(a @ a)
            )
            assert rewards[agent] == pytest.approx(expected, abs=1e-12)
            assert "env_reward" in infos[agent]
            checked_terms += 1
    assert checked_terms > 100 and capped > 0


def test_config_and_weights_are_validated() -> None:
    with pytest.raises(ValueError, match="base"):
        ResidualConfig(base="greedy")
    with pytest.raises(ValueError, match="mode"):
        ResidualConfig(mode="sideways")
    with pytest.raises(ValueError, match="max_correction"):
        ResidualConfig(max_correction=0.0)
    with pytest.raises(ValueError, match="closeness"):
        RewardWeights(closeness=float("nan"))
    with pytest.raises(ValueError, match="collision"):
        RewardWeights(collision={"robot": 1.0})


@pytest.mark.parametrize("mode", ["output", "preferred"])
def test_pettingzoo_parallel_api(mode: str) -> None:
    env = ResidualParallelEnv("scene1", ResidualConfig(mode=mode), max_cycles=60)
    parallel_api_test(env, num_cycles=200)


def test_misuse_gives_clear_errors() -> None:
    env = ResidualParallelEnv("scene3", max_cycles=5)
    with pytest.raises(RuntimeError, match="never called"):
        env.step({})
    env.reset(seed=0)
    with pytest.raises(TypeError, match="must be a dict"):
        env.step(None)  # type: ignore[arg-type]
