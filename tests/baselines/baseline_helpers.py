"""Shared helpers of the baseline tests (a uniquely named module: the test folders have no
``__init__.py``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

import orca_env
from baselines.base import Policy, PolicyContext, context_of
from orca_env.env.observations import KIND_DYNAMIC, KIND_ROBOT, Measurement

MEASURED_POLICIES = ("greedy", "orca", "orca_kf", "orca_cvkf", "apf")
"""Every built-in policy that must never read the true state."""


class PoisonedWorld:
    """A stand-in for the true state that fails on any use."""

    def __getattr__(self, name: str) -> Any:
        raise AssertionError(f"a measured-state policy read the true state (world.{name})")


def run_steps(
    env: Any, policy: Policy, seed: int, steps: int, context: PolicyContext | None = None
) -> list[dict[str, NDArray[np.float64]]]:
    """Reset both, run ``steps`` steps (or until the episode ends); the commands of each step."""
    observations, infos = env.reset(seed=seed)
    policy.reset(context if context is not None else context_of(env, policy), seed=seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        actions = policy.act(observations, infos)
        out.append({a: np.array(v, dtype=np.float64) for a, v in actions.items()})
        observations, _, _, _, infos = env.step(actions)
    return out


def measurement(
    robot: int,
    positions: NDArray[np.float64],
    kinds: NDArray[np.int64],
    *,
    time: float = 0.0,
    command: tuple[float, float] = (0.0, 0.0),
    pref: tuple[float, float] = (0.0, 0.0),
    radius: float = 0.1,
    max_speed: float = 0.94,
    time_step: float = 0.05,
) -> Measurement:
    """A hand-built :class:`Measurement` of ``robot`` (every entity visible)."""
    e = positions.shape[0]
    radii = np.where(kinds == KIND_DYNAMIC, 0.15, radius).astype(np.float64)
    return Measurement(
        time=time,
        robot=robot,
        num_robots=int((kinds == KIND_ROBOT).sum()),
        positions=np.asarray(positions, dtype=np.float64),
        visible=np.ones(e, dtype=bool),
        kinds=np.asarray(kinds, dtype=np.int64),
        radii=radii,
        command=np.asarray(command, dtype=np.float64),
        pref_velocity=np.asarray(pref, dtype=np.float64),
        target=np.asarray(positions[robot], dtype=np.float64) + np.asarray(pref),
        max_speed=max_speed,
        radius=radius,
        time_step=time_step,
    )


def open_context(scene: str = "scene1", num_robots: int | None = 2) -> PolicyContext:
    """A context without the true state for a scene (only the static map and parameters)."""
    options = {} if num_robots is None else {"num_robots": num_robots}
    env = orca_env.parallel_env(scene, **options)
    return PolicyContext(
        scene=env.scene, entity_names=tuple(env.entity_names), num_robots=env.scene.num_robots
    )
