"""What a policy is to the environment: the interface every controller implements.

A policy maps what the robots observe (``observations`` and ``infos[agent]["measurement"]``,
see :class:`orca_env.env.observations.Measurement`) plus the known static map and scene
parameters (:class:`PolicyContext`) to velocity commands. It never reads the true state; the one
exception, ``orca_oracle``, declares ``needs_true_state = True`` and is marked as not a fair
entry everywhere it is reported. The scripted policies are in ``baselines``; this module is in
the environment's layer so that the environment's own tools (recording an episode) can drive
any policy without importing them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from orca_env.env.observations import BatchMeasurement, StepRows
from orca_env.scenes.spec import Scene


@dataclass(frozen=True)
class PolicyContext:
    """Everything a policy may know besides its per-step inputs.

    Attributes:
        scene: the scene: static polygons (known map), robot radius and max speed, time step,
            the ORCA parameters it was designed for (``scene.orca``), dynamic obstacles' radii.
        entity_names: names of the measured entities, robots first (``robot_i``), then
            dynamic obstacles (``dynamic_k``).
        num_robots: N.
        world: the true state, handed only to policies with ``needs_true_state`` (the oracle).
        step_rows: where the env leaves its last step's measurements as stacked rows
            (:class:`~orca_env.env.observations.StepRows`; ``rows_of(measurements)``), for a
            policy acting for many robots at once; None when the env keeps none.
    """

    scene: Scene
    entity_names: tuple[str, ...]
    num_robots: int
    world: Any = None
    step_rows: StepRows | None = None


@runtime_checkable
class Policy(Protocol):
    """A controller for every robot of an episode."""

    name: ClassVar[str]
    needs_true_state: ClassVar[bool]

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Start an episode (clear filters and memories); ``seed`` seeds any randomness."""

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """One (2,) velocity command (m/s) per agent in ``observations``."""


@runtime_checkable
class BatchedPolicy(Protocol):
    """A controller for every robot of E copies of a scene at once (the batched env,
    :class:`orca_env.OrcaVectorEnv`), one call per step for all copies.

    :func:`baselines.batched.make_batched_policy` builds the built-in ones; a policy's
    ``batched()`` method may return one (the learned residual's does). Driven by
    :class:`baselines.rollout.BatchedPolicies`: :meth:`reset` once, :meth:`reset_copy` whenever
    a copy starts an episode, :meth:`act` every step. Two optional class attributes:
    ``needs_true_state`` (True: ``reset``'s context carries the batched env's true state in
    ``world``) and ``takes_observations`` (True: see :class:`ObservingBatchedPolicy`).
    """

    @property
    def name(self) -> str:
        """The registry name of the policy (``orca_kf``, ``greedy``, ...)."""
        ...

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        """Prepare E = ``num_envs`` copies of the scene of ``context``; with ``seed``, copy k
        as if by ``reset_copy(k, seed + k)``."""

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        """Start copy ``copy``'s new episode (its memories cleared, its randomness seeded with
        ``seed``, as a single policy's ``reset(context, seed)``)."""

    def act(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) velocity commands (m/s) of every robot of ``active`` (E, N) bool, zeros
        for the others, from the step's measurements ``batch`` (the env's ``measurements``)."""
        ...


@runtime_checkable
class ObservingBatchedPolicy(BatchedPolicy, Protocol):
    """A :class:`BatchedPolicy` whose ``act`` needs the env's (E, N, D) observations as well
    (``takes_observations = True``), as the learned residual's batched form does."""

    takes_observations: ClassVar[bool]

    def act(
        self,
        batch: BatchMeasurement,
        active: NDArray[np.bool_],
        observations: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float64]:
        """As :meth:`BatchedPolicy.act`, from ``observations`` too (required)."""
        ...


def context_of(env: Any, policy: Policy) -> PolicyContext:
    """The context ``env`` (an :class:`orca_env.OrcaParallelEnv`) gives ``policy``."""
    return PolicyContext(
        scene=env.scene,
        entity_names=tuple(env.entity_names),
        num_robots=env.scene.num_robots,
        world=env.world if policy.needs_true_state else None,
        step_rows=getattr(env, "step_rows", None),
    )
