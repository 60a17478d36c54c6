"""Robot dynamics: how a commanded velocity becomes the velocity a robot actually moves with.

Three models, chosen per scene (``Scene.dynamics``) or option (``dynamics=``):

- ``holonomic``: the robot moves with its command, clipped to the max-speed disc (RVO2's model).
- ``holonomic_accel``: the velocity moves toward the clipped command by at most
  ``max_accel * dt`` per step (a wheeled robot's traction limit).
- ``unicycle`` (differential drive): the robot has a heading and drives only forward. Each step
  it turns toward the command's direction at up to ``max_angular_speed``, then drives at the
  command's speed times the cosine of the heading error left after turning (zero when that
  error exceeds 90 degrees): the component of the command it can follow. A command below 1e-9
  m/s stops it without turning.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def clip_to_disc(vectors: NDArray[np.float64], max_norm: NDArray | float) -> NDArray[np.float64]:
    """(N, 2) vectors scaled down where longer than ``max_norm`` (scalar or (N,))."""
    norm = np.sqrt((vectors * vectors).sum(axis=1))
    scale = np.minimum(1.0, max_norm / np.maximum(norm, 1e-300))
    return vectors * scale[:, None]


def holonomic(commands: NDArray[np.float64], max_speed: NDArray | float) -> NDArray[np.float64]:
    """Velocities (N, 2), m/s, of ideal holonomic robots."""
    return clip_to_disc(commands, max_speed)


def holonomic_accel(
    commands: NDArray[np.float64],
    velocities: NDArray[np.float64],
    max_speed: NDArray | float,
    max_accel: float,
    dt: float,
) -> NDArray[np.float64]:
    """Velocities (N, 2), m/s, after one step of acceleration toward the clipped commands."""
    target = clip_to_disc(commands, max_speed)
    change = clip_to_disc(target - velocities, max_accel * dt)
    return clip_to_disc(velocities + change, max_speed)


def unicycle(
    commands: NDArray[np.float64],
    headings: NDArray[np.float64],
    max_speed: NDArray | float,
    max_angular_speed: float,
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(velocities (N, 2) m/s, new headings (N,) rad) of differential-drive robots."""
    target = clip_to_disc(commands, max_speed)
    speed = np.sqrt(np.einsum("ij,ij->i", target, target))
    moving = speed > 1e-9
    desired = np.arctan2(target[:, 1], target[:, 0])
    error = np.angle(np.exp(1j * (desired - headings)))
    max_turn = max_angular_speed * dt
    turn = np.where(moving, np.clip(error, -max_turn, max_turn), 0.0)
    new_headings = np.angle(np.exp(1j * (headings + turn)))
    forward = np.where(moving, speed * np.maximum(np.cos(error - turn), 0.0), 0.0)
    velocities = forward[:, None] * np.column_stack([np.cos(new_headings), np.sin(new_headings)])
    return velocities, new_headings
