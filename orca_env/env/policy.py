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

from orca_env.env.observations import StepRows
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


def context_of(env: Any, policy: Policy) -> PolicyContext:
    """The context ``env`` (an :class:`orca_env.OrcaParallelEnv`) gives ``policy``."""
    return PolicyContext(
        scene=env.scene,
        entity_names=tuple(env.entity_names),
        num_robots=env.scene.num_robots,
        world=env.world if policy.needs_true_state else None,
        step_rows=getattr(env, "step_rows", None),
    )
