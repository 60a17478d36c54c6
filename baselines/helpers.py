"""Small helpers every policy uses: reading the measurements, limiting a command's speed."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from orca_env.env.observations import Measurement
from orca_env.scenes.spec import Scene

SPEED_TOLERANCE = 1e-9
"""Relative excess over max speed left alone (rounding; the environment scales it anyway)."""


def measurements_of(
    observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
) -> list[tuple[str, Measurement]]:
    """(agent, measurement) for every agent in ``observations``; ValueError if one is missing."""
    out = []
    for agent in observations:
        try:
            out.append((agent, infos[agent]["measurement"]))
        except (KeyError, TypeError):
            raise ValueError(f"infos[{agent!r}] has no 'measurement'") from None
    return out


def refuse_bounded_measurements(policy: str, scene: Scene) -> None:
    """ValueError when ``scene`` has bounded measurements (``sensing_neighbors``), which
    ``policy`` does not read (it needs every entity's row)."""
    if scene.sensing_neighbors is not None:
        raise ValueError(
            f"{policy} does not take bounded measurements (sensing_neighbors="
            f"{scene.sensing_neighbors}); use orca or greedy, or leave sensing_neighbors unset"
        )


def clip_speed(command: NDArray[np.float64], max_speed: float) -> NDArray[np.float64]:
    """(2,) ``command`` scaled onto the disc of radius ``max_speed`` (m/s) when outside it."""
    if max_speed <= 0.0:
        return np.zeros(2)
    speed = float(np.hypot(command[0], command[1]))
    if speed > max_speed * (1.0 + SPEED_TOLERANCE):
        return command * (max_speed / speed)
    return command


def clip_speeds(
    commands: NDArray[np.float64], max_speed: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(A, 2) :func:`clip_speed` of every row of ``commands`` with its (A,) ``max_speed``, m/s:
    the same operations, so the same numbers."""
    speed = np.hypot(commands[:, 0], commands[:, 1])
    fast = speed > max_speed * (1.0 + SPEED_TOLERANCE)
    scale = max_speed / np.where(fast, speed, 1.0)
    clipped = np.where(fast[:, None], commands * scale[:, None], commands)
    return np.where((max_speed > 0.0)[:, None], clipped, 0.0)
