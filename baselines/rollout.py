"""Run episodes of a policy: one in a parallel environment, or many in a batched one."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from baselines.batched import has_batched_form, make_batched_policy
from baselines.registry import make_policy
from baselines.user import as_policy
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.policy import (
    BatchedPolicy,
    ObservingBatchedPolicy,
    Policy,
    PolicyContext,
    context_of,
)
from orca_env.env.vector import OrcaVectorEnv, vector_env
from orca_env.scenes.spec import Scene


def run_episode(
    env: Any, policy: Policy | Callable[..., Any], seed: int | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Reset ``env`` (an :class:`orca_env.OrcaParallelEnv`) and ``policy`` with ``seed``, run.

    ``policy`` is a policy object, or anything :func:`baselines.user.as_policy` takes (a
    policy class, a factory, a plain function ``(measurement) -> velocity`` or
    ``(observations) -> actions``). The policy gets ``context_of(env, policy)`` (the true
    state only if it declares ``needs_true_state``). Runs until every robot has terminated or
    been truncated, or for at most ``max_steps`` steps. Returns the environment's episode
    metrics (final when the episode ended, see ``OrcaParallelEnv.episode_metrics``) plus
    ``steps``, ``robots`` (N) and ``max_speed`` (m/s): what
    :func:`orca_env.env.metrics.row_values` needs.
    """
    label = getattr(policy, "__name__", type(policy).__name__)
    acting: Policy = policy if isinstance(policy, Policy) else as_policy(policy, label)
    observations, infos = env.reset(seed=seed)
    acting.reset(context_of(env, acting), seed=seed)
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        actions = acting.act(observations, infos)
        observations, _, _, _, infos = env.step(actions)
        steps += 1
    return {
        **env.episode_metrics(),
        "steps": steps,
        "robots": env.scene.num_robots,
        "max_speed": env.scene.max_speed,
    }


class PerCopyPolicies:
    """Drives every copy of a batched env with its own policy object (any policy).

    Copy k's policy sees what the single env would hand it: the observations and infos of its
    acting robots, its context, and the true state of its own copy only when it declares
    ``needs_true_state`` (a :class:`~orca_env.world.World` whose arrays are refreshed to the
    copy's before every call). Needs the env's ``"measurement"`` infos.
    """

    def __init__(
        self, make: Callable[[], Policy], env: OrcaVectorEnv, first: Policy | None = None
    ) -> None:
        self.env = env
        self.policies = [make() if k or first is None else first for k in range(env.num_envs)]
        self._contexts: list[PolicyContext] = []
        for k, policy in enumerate(self.policies):
            world = env.world.copy_world(k) if policy.needs_true_state else None
            self._contexts.append(
                PolicyContext(
                    scene=env.scene,
                    entity_names=env.entity_names,
                    num_robots=env.num_robots,
                    world=world,
                )
            )

    def reset_copy(self, k: int, seed: int) -> None:
        """Start copy k's new episode (its policy reset with ``seed``)."""
        if self.policies[k].needs_true_state:
            self.env.world.copy_world(k)
        self.policies[k].reset(self._contexts[k], seed=seed)

    def act(
        self, observations: NDArray[np.float32], infos: list[dict[str, Any]]
    ) -> NDArray[np.float64]:
        """(E, N, 2) commands: each active copy's policy on its acting robots (zeros else)."""
        env = self.env
        commands = np.zeros((env.num_envs, env.num_robots, 2))
        agents = env.possible_agents
        for k in np.flatnonzero(env.active.any(axis=1)).tolist():
            policy = self.policies[k]
            if policy.needs_true_state:
                env.world.copy_world(k)
            rows = np.flatnonzero(env.active[k]).tolist()
            acting = {agents[j]: observations[k, j] for j in rows}
            actions = policy.act(acting, infos[k])
            for j in rows:
                commands[k, j] = actions[agents[j]]
        return commands


class BatchedPolicies:
    """Drives every copy of a batched env with one batched policy, acting on the env's
    ``measurements`` (and its observations, for a policy with ``takes_observations``): the
    same commands as :class:`PerCopyPolicies` of that spec.

    ``policy`` is a spec of :data:`baselines.batched.BATCHED_POLICIES` or a
    :class:`~orca_env.env.policy.BatchedPolicy` already built, e.g. what a policy's
    ``batched()`` method gives.
    """

    def __init__(self, policy: str | BatchedPolicy, env: OrcaVectorEnv) -> None:
        self.env = env
        self.policy: BatchedPolicy = (
            make_batched_policy(policy) if isinstance(policy, str) else policy
        )
        self._observations = bool(getattr(self.policy, "takes_observations", False))
        world = env.world if getattr(self.policy, "needs_true_state", False) else None
        context = PolicyContext(env.scene, env.entity_names, env.num_robots, world)
        self.policy.reset(context, env.num_envs)

    def reset_copy(self, k: int, seed: int) -> None:
        """Start copy k's new episode (its tracks cleared, its generator seeded)."""
        self.policy.reset_copy(k, seed)

    def act(
        self, observations: NDArray[np.float32], infos: list[dict[str, Any]]
    ) -> NDArray[np.float64]:
        """(E, N, 2) commands of every active robot (zeros else)."""
        if self._observations:
            observing = cast(ObservingBatchedPolicy, self.policy)  # takes_observations said so
            return observing.act(self.env.measurements, self.env.active, observations)
        return self.policy.act(self.env.measurements, self.env.active)


def run_episodes(
    scene: str | Scene,
    policy: str,
    seeds: Sequence[int],
    num_envs: int = 64,
    **options: Any,
) -> list[dict[str, Any]]:
    """The episodes of ``seeds`` of the policy of spec ``policy`` in a batched env of up to
    ``num_envs`` copies; returns, in ``seeds`` order, what :func:`run_episode` returns for each
    seed with a new policy object, bit for bit (the batched env is the single env copy by copy,
    and a batched policy the single policies).

    A policy with a batched form (:func:`baselines.batched.has_batched_form`, or a policy
    object with a ``batched()`` method, as the learned residual has) acts for every copy in one
    call (:class:`BatchedPolicies`); any other has an object per copy
    (:class:`PerCopyPolicies`). Copies take the next episode of ``seeds`` when theirs ends and
    idle when none is left. ``options`` are the env's (``info_format`` must stay
    ``"measurement"`` for a policy without a batched form).
    """
    if not seeds:
        return []
    seeds = [int(s) for s in seeds]
    total = len(seeds)

    def schedule(c: int) -> int | None:
        return seeds[c] if c < total else None

    env = vector_env(scene, min(num_envs, total), seed_schedule=schedule, **options)
    driver: BatchedPolicies | PerCopyPolicies
    if has_batched_form(policy):
        driver = BatchedPolicies(policy, env)
    else:
        first = make_policy(policy)
        batched = getattr(first, "batched", None)
        if callable(batched):
            driver = BatchedPolicies(batched(), env)
        else:
            driver = PerCopyPolicies(lambda: make_policy(policy), env, first)
    observations, infos = env.reset()
    running = list(range(env.num_envs))  # the episode index each copy plays
    for k in range(env.num_envs):
        driver.reset_copy(k, seeds[running[k]])
    steps = np.zeros(env.num_envs, dtype=np.int64)
    results: list[dict[str, Any]] = [{} for _ in seeds]
    while env.active.any():
        started = env.episodes_started
        commands = driver.act(observations, infos)
        steps += env.active.any(axis=1)
        observations, _, _, _, infos = env.step(commands)
        for j, k in enumerate(env.ended.tolist()):
            results[running[k]] = {
                **infos[k][EPISODE_METRICS_KEY],
                "steps": int(steps[k]),
                "robots": env.scene.num_robots,
                "max_speed": env.scene.max_speed,
            }
            steps[k] = 0
            if not env.idle[k]:
                running[k] = started + j
                driver.reset_copy(k, seeds[running[k]])
    return results
