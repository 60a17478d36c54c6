"""The batched baselines act bit for bit as one single-env policy per copy."""

from __future__ import annotations

import numpy as np
import pytest

import orca_env
from baselines.batched import (
    BATCHED_POLICIES,
    BatchedGreedy,
    BatchedOrcaPolicy,
    BatchedPotentialField,
    make_batched_orca_policy,
    make_batched_policy,
    policy_speed,
)
from baselines.orca_common import MeasuredOrcaPolicy
from baselines.registry import BUILTIN_POLICIES, make_policy
from baselines.rollout import run_episode, run_episodes
from orca_env.env.observations import BatchMeasurement, Measurement
from orca_env.env.policy import BatchedPolicy, ObservingBatchedPolicy, context_of

NUM_COPIES = 3
STEPS = 75
MAX_CYCLES = (30, 70, 70)
"""Copy 0's episodes end first (it restarts while the others run); in ``random`` robots also
finish at different steps within 70."""
SPECS = (
    "orca",
    "orca_kf",
    "orca_kf:reading=random_walk",
    "orca_kf:reading=literal",
    "orca_cvkf",
    "orca_cvkf:margin=0.02",
    "orca:perturbation=0,hard_noncooperative=true",
    # The paper's method taken apart (docs/baselines.md): each part's spec.
    "orca:dynamic_share=1.0",
    "orca_kf:dynamic_share=0.5",
    "orca_cvkf:margin_sigmas=0,dynamic_share=0.5",
    "orca_cvkf:filter=none",
    "orca_cvkf:filter=none,dynamic_share=0.5",
)


class Copy:
    """One single env and the single policy that drives it, reset as the rollout resets it."""

    def __init__(self, scene: str, spec: str, max_cycles: int) -> None:
        self.env = orca_env.parallel_env(scene, max_cycles=max_cycles)
        policy = make_policy(spec)
        assert isinstance(policy, MeasuredOrcaPolicy)
        self.policy = policy

    def reset(self, seed: int) -> None:
        self.observations, self.infos = self.env.reset(seed=seed)
        self.policy.reset(context_of(self.env, self.policy), seed=seed)

    def acting(self, left_out: int | None = None) -> dict[str, np.ndarray]:
        """The observations of the robots in ``env.agents`` (those the batched env marks),
        but for robot ``left_out``."""
        names = self.env.possible_agents
        skip = names[left_out] if left_out is not None else None
        return {a: self.observations[a] for a in self.env.agents if a != skip}

    def measurements(self) -> list[Measurement]:
        """Every robot's measurement in index order (an inactive robot's: any placeholder)."""
        live = [self.infos[a]["measurement"] for a in self.env.agents]
        by_robot = {m.robot: m for m in live}
        n = self.env.scene.num_robots
        return [by_robot.get(i, live[0]._replace(robot=i)) for i in range(n)]

    def active(self, left_out: int | None = None) -> np.ndarray:
        index = self.env.agent_name_mapping
        out = np.zeros(self.env.scene.num_robots, dtype=bool)
        out[[index[a] for a in self.env.agents]] = True
        if left_out is not None:
            out[left_out] = False
        return out

    def as_array(self, commands: dict[str, np.ndarray]) -> np.ndarray:
        out = np.zeros((self.env.scene.num_robots, 2))
        for agent, command in commands.items():
            out[self.env.agent_name_mapping[agent]] = command
        return out


def run_side_by_side(scene: str, spec: str, seed: int = 5, shift: bool = False) -> int:
    """Steps the copies with their single policies and checks the batched policy's commands
    at every step (``shift``: also the split track / solve with preferred-velocity shifts);
    returns the number of copy restarts."""
    copies = [Copy(scene, spec, MAX_CYCLES[k]) for k in range(NUM_COPIES)]
    for k, c in enumerate(copies):
        c.reset(seed + k)
    batched = make_batched_policy(spec)
    batched.reset(context_of(copies[0].env, copies[0].policy), NUM_COPIES, seed=seed)
    rng = np.random.default_rng(0)
    next_seed, restarts, finished_early = seed + NUM_COPIES, 0, False
    for step in range(STEPS):
        # Every 7th step one robot of copy 1 is left out (commanded zero): it loses its tracks.
        left_out = [None, step % 4 if step % 7 == 3 else None, None]
        batch = BatchMeasurement.stack([c.measurements() for c in copies])
        active = np.array([c.active(out) for c, out in zip(copies, left_out, strict=True)])
        finished_early |= bool((~np.array([c.active() for c in copies[1:]])).any())
        estimates = batched.track(batch, active)
        got = batched.solve(estimates)
        singles = [
            c.policy.track(c.acting(out), c.infos) for c, out in zip(copies, left_out, strict=True)
        ]
        expected = np.array(
            [c.as_array(c.policy.solve(s)) for c, s in zip(copies, singles, strict=True)]
        )
        np.testing.assert_array_equal(got, expected)
        if shift:  # the residual's split: solve again with a preferred-velocity shift
            shifts = rng.normal(0.0, 0.2, got.shape)
            got_shifted = batched.solve(estimates, pref_shift=shifts)
            for k, (c, s) in enumerate(zip(copies, singles, strict=True)):
                index = c.env.agent_name_mapping
                per_agent = {a: shifts[k, index[a]] for a in c.acting(left_out[k])}
                np.testing.assert_array_equal(
                    got_shifted[k], c.as_array(c.policy.solve(s, pref_shift=per_agent))
                )
        for k, c in enumerate(copies):
            c.observations, _, _, _, c.infos = c.env.step(
                {a: expected[k, c.env.agent_name_mapping[a]] for a in c.env.agents}
            )
            if not c.env.agents:
                c.reset(next_seed)
                batched.reset_copy(k, next_seed)
                next_seed, restarts = next_seed + 1, restarts + 1
    if scene == "random":
        assert finished_early, "no robot of copies 1-2 finished before the end"
    return restarts


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("scene", ["scene3", "scene3_erratic", "random", "circle"])
def test_batched_policy_equals_single_policies(scene: str, spec: str) -> None:
    assert run_side_by_side(scene, spec) >= 2


@pytest.mark.parametrize("spec", ["orca_kf", "orca_cvkf"])
def test_batched_solve_with_shift_equals_single_solve(spec: str) -> None:
    run_side_by_side("random", spec, seed=11, shift=True)


def test_every_builtin_policy_has_a_batched_form() -> None:
    assert tuple(BUILTIN_POLICIES) == BATCHED_POLICIES
    assert isinstance(make_batched_policy("orca_cvkf:margin_sigmas=1"), BatchedOrcaPolicy)
    assert make_batched_policy("orca_kf:literal=true").policy.reading == "literal"
    assert isinstance(make_batched_policy("apf"), BatchedPotentialField)
    assert isinstance(make_batched_policy("greedy"), BatchedGreedy)
    assert make_batched_policy("orca_oracle:margin=0.01").policy.margin == 0.01
    assert make_batched_policy("orca:dynamic_share=1.0").policy.dynamic_share == 1.0
    assert make_batched_policy("orca_cvkf:filter=none").policy.filter_name == "none"


def test_every_batched_form_is_a_batched_policy() -> None:
    """What ``make_batched_policy`` returns has the protocol's members (mypy checks their
    types); only the residual's takes observations; the ORCA family's typed form refuses
    another policy."""
    for spec in BATCHED_POLICIES:
        policy = make_batched_policy(spec)
        assert isinstance(policy, BatchedPolicy), spec
        assert policy.name == spec
        assert not getattr(policy, "takes_observations", False), spec
    assert not isinstance(make_policy("orca"), BatchedPolicy)  # a single policy is not one
    assert isinstance(make_batched_orca_policy("orca_kf"), BatchedOrcaPolicy)
    with pytest.raises(ValueError, match="measured-state ORCA family, got 'greedy'"):
        make_batched_orca_policy("greedy")
    pytest.importorskip("stable_baselines3", reason="the residual needs the [train] extra")
    from training.policy import MODELS

    batched = make_policy(f"residual:{MODELS / 'circle_residual.zip'}").batched()
    assert isinstance(batched, ObservingBatchedPolicy) and batched.takes_observations


@pytest.mark.parametrize(
    ("scene", "spec"),
    [
        ("scene2", "apf"),
        ("random", "greedy"),
        ("scene3", "orca_oracle"),
        ("random", "orca_oracle:preview=false,perturbation=0"),
        ("scene3_erratic", "orca_kf"),
        ("scene3", "orca:dynamic_share=1.0"),
        ("scene3", "orca_kf:dynamic_share=0.5"),
        ("scene3", "orca_cvkf:margin_sigmas=0"),
        ("scene3_erratic", "orca_cvkf:filter=none"),
        ("scene3", "orca_cvkf:filter=none,dynamic_share=0.5"),
    ],
)
def test_run_episodes_equals_run_episode(scene: str, spec: str) -> None:
    """Episodes in a batched env with a batched policy (3 copies streaming 5 seeds, so copies
    restart and idle) give what each episode run alone gives."""
    seeds = [11, 3, 7, 19, 2]
    options = {"max_cycles": 90}
    batched = run_episodes(scene, spec, seeds, num_envs=3, **options)
    for seed, metrics in zip(seeds, batched, strict=True):
        alone = run_episode(orca_env.parallel_env(scene, **options), make_policy(spec), seed=seed)
        np.testing.assert_equal(metrics, alone)


@pytest.mark.parametrize("spec", ["residual", "residual:x.zip", "rllib:x"])
def test_other_policies_have_no_batched_form(spec: str) -> None:
    with pytest.raises(ValueError, match=f"policy spec '{spec}'.*no batched form"):
        make_batched_policy(spec)


def test_bad_spec_options_are_rejected() -> None:
    with pytest.raises(ValueError, match="no option 'bogus'"):
        make_batched_policy("orca:bogus=1")


def test_act_checks_shapes_and_reset() -> None:
    env = orca_env.parallel_env("scene1")
    _, infos = env.reset(seed=0)
    row = [infos[a]["measurement"] for a in env.agents]
    batch = BatchMeasurement.stack([row, row])
    active = np.ones((2, len(row)), dtype=bool)
    policy = make_batched_policy("orca")
    with pytest.raises(RuntimeError, match="reset"):
        policy.act(batch, active)
    policy.reset(context_of(env, policy.policy), num_envs=3)
    with pytest.raises(ValueError, match="expected active"):
        policy.act(batch, active)
    with pytest.raises(IndexError):
        policy.reset_copy(3, 0)


def test_policy_speed_reports_both_forms() -> None:
    figures = policy_speed("orca", scene="scene1", num_envs=2, steps=3)
    assert set(figures) == {"single", "batched", "track_us", "solve_us"}
    assert all(np.isfinite(v) and v > 0 for v in figures.values())
