"""Run one episode of a policy in a parallel environment."""

from __future__ import annotations

from typing import Any

from orca_env.env.policy import Policy, context_of


def run_episode(
    env: Any, policy: Policy, seed: int | None = None, max_steps: int | None = None
) -> dict[str, Any]:
    """Reset ``env`` (an :class:`orca_env.OrcaParallelEnv`) and ``policy`` with ``seed``, run.

    The policy gets ``context_of(env, policy)`` (the true state only if it declares
    ``needs_true_state``). Runs until every robot has terminated or been truncated, or for at
    most ``max_steps`` steps. Returns the environment's episode metrics (final when the
    episode ended, see ``OrcaParallelEnv.episode_metrics``) plus ``steps``.
    """
    observations, infos = env.reset(seed=seed)
    policy.reset(context_of(env, policy), seed=seed)
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        actions = policy.act(observations, infos)
        observations, _, _, _, infos = env.step(actions)
        steps += 1
    return {**env.episode_metrics(), "steps": steps}
