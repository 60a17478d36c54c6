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
- ``differential_drive``: two wheels whose rim speeds are bounded by the max speed and change
  by at most ``max_wheel_accel * dt`` a step, an axle of ``axle_length``; a desired velocity is
  tracked by the controller of :mod:`orca_env.core.differential_drive` (or, with
  ``action_mode = "wheels"``, the action is the wheel speeds), and the robot moves on the exact
  arc of its wheel speeds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_inline, compiled_leaf
from orca_env.core.differential_drive import differential_drive_rows, wheel_targets


def clip_to_disc(vectors: NDArray[np.float64], max_norm: NDArray | float) -> NDArray[np.float64]:
    """(N, 2) finite vectors scaled down where longer than ``max_norm`` (scalar or (N,)).

    Any finite length works: when a component exceeds 1e150 (its square could overflow) every
    row is first divided by its largest |component|, so ``[1e300, 0]`` becomes
    ``[max_norm, 0]`` rather than zero. Ordinary vectors take the plain formula, bit for bit.
    """
    if (
        type(vectors) is np.ndarray
        and vectors.dtype == np.float64
        and vectors.ndim == 2
        and vectors.shape[1] == 2
    ):
        limits = np.asarray(max_norm, dtype=np.float64).reshape(-1)
        if limits.shape[0] in (1, vectors.shape[0]):
            out = np.empty_like(vectors, order="C")
            if _clip_rows(vectors, limits, out):
                return out
            return _clip_huge(vectors, max_norm)
    if np.abs(vectors).max(initial=0.0) > 1e150:
        return _clip_huge(vectors, max_norm)
    norm = np.sqrt((vectors * vectors).sum(axis=1))
    scale = np.minimum(1.0, max_norm / np.maximum(norm, 1e-300))
    return vectors * scale[:, None]


@compiled_inline
def _clip_vector(x: float, y: float, limit: float) -> tuple[float, float]:
    """(x, y) scaled down onto the disc of radius ``limit`` if longer: the plain formula of
    :func:`clip_to_disc` for one finite vector."""
    scale = min(1.0, limit / max(math.sqrt(x * x + y * y), 1e-300))
    return x * scale, y * scale


@compiled_leaf
def _clip_rows(vectors: np.ndarray, limits: np.ndarray, out: np.ndarray) -> bool:
    """:func:`clip_to_disc`'s plain formula, row by row into ``out`` (the same operations, so
    bit for bit); ``limits`` holds one max norm, or one per row. False, with ``out`` unfinished,
    when a component exceeds 1e150 (the caller then takes :func:`_clip_huge`)."""
    n = vectors.shape[0]
    for i in range(n):
        if abs(vectors[i, 0]) > 1e150 or abs(vectors[i, 1]) > 1e150:
            return False
    shared = limits.shape[0] == 1
    for i in range(n):
        limit = limits[0] if shared else limits[i]
        out[i, 0], out[i, 1] = _clip_vector(vectors[i, 0], vectors[i, 1], limit)
    return True


def _clip_huge(vectors: NDArray[np.float64], max_norm: NDArray | float) -> NDArray[np.float64]:
    """:func:`clip_to_disc` without squaring anything large: rows scaled to |component| <= 1."""
    big = np.abs(vectors).max(axis=1)
    unit = vectors / np.where(big > 0.0, big, 1.0)[:, None]
    unit_norm = np.sqrt((unit * unit).sum(axis=1))  # 0, or in [1, sqrt(2)]
    # The row's length is big * unit_norm; the clipped one min(that, max_norm).
    length = np.minimum(big, max_norm / np.maximum(unit_norm, 1e-300))
    return unit * length[:, None]


def holonomic(commands: NDArray[np.float64], max_speed: NDArray | float) -> NDArray[np.float64]:
    """Velocities (N, 2), m/s, of ideal holonomic robots."""
    return clip_to_disc(commands, max_speed)


def holonomic_step(
    commands: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    done: NDArray[np.bool_],
    positions: NDArray[np.float64],
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """A holonomic world step's first half in one pass: (N, 2) commands clipped to the
    (N,) ``max_speed`` and zeroed where ``done``, the velocities :func:`holonomic` makes of
    them, and the positions after ``dt`` s (``positions + velocities * dt``): the values of
    those numpy operations, bit for bit. None when the inputs are not (N, 2) float64 arrays
    or a component exceeds 1e150: the caller then takes the general path."""
    n = positions.shape[0]
    if not (
        type(commands) is np.ndarray
        and commands.dtype == np.float64
        and commands.shape == (n, 2)
        and max_speed.shape == (n,)
    ):
        return None
    clipped, velocities, moved = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    if not _holonomic_rows(commands, max_speed, done, positions, dt, clipped, velocities, moved):
        return None
    return clipped, velocities, moved


@compiled_leaf
def _holonomic_rows(
    commands: np.ndarray,
    max_speed: np.ndarray,
    done: np.ndarray,
    positions: np.ndarray,
    dt: float,
    clipped: np.ndarray,
    velocities: np.ndarray,
    moved: np.ndarray,
) -> bool:
    """:func:`holonomic_step` into its three (N, 2) outputs; False (outputs unfinished) when a
    component exceeds 1e150. Each clip is :func:`_clip_vector`, as in :func:`_clip_rows`."""
    n = commands.shape[0]
    for i in range(n):
        if abs(commands[i, 0]) > 1e150 or abs(commands[i, 1]) > 1e150:
            return False
    for i in range(n):
        x, y = (0.0, 0.0) if done[i] else _clip_vector(commands[i, 0], commands[i, 1], max_speed[i])
        clipped[i, 0], clipped[i, 1] = x, y
        x, y = _clip_vector(x, y, max_speed[i])
        velocities[i, 0], velocities[i, 1] = x, y
        moved[i, 0] = positions[i, 0] + x * dt
        moved[i, 1] = positions[i, 1] + y * dt
    return True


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


def differential_drive(
    commands: NDArray[np.float64],
    headings: NDArray[np.float64],
    wheels: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    axle: float,
    tracking_time: float,
    max_wheel_accel: float,
    dt: float,
    wheel_commands: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(velocities (N, 2) m/s, new headings (N,) rad, new wheel speeds (N, 2) m/s) of
    differential-drive robots after one step of ``dt`` s.

    ``commands`` (N, 2): desired velocities, m/s, inside the max-speed discs, or with
    ``wheel_commands`` the (left, right) wheel speeds inside [-max_speed, max_speed];
    ``headings`` (N,) rad; ``wheels`` (N, 2) the current (left, right) rim speeds, m/s;
    ``max_speed`` (N,) m/s; ``axle`` m; ``tracking_time`` s (``dt`` when shorter);
    ``max_wheel_accel`` m/s². The velocities are each step's chord over ``dt``.
    """
    n = commands.shape[0]
    velocities, new_headings, new_wheels = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
    differential_drive_rows(
        np.ascontiguousarray(commands, dtype=np.float64),
        np.ascontiguousarray(headings, dtype=np.float64),
        np.ascontiguousarray(wheels, dtype=np.float64),
        np.ascontiguousarray(max_speed, dtype=np.float64),
        float(axle),
        max(float(tracking_time), float(dt)),
        float(max_wheel_accel) * float(dt),
        float(dt),
        bool(wheel_commands),
        velocities,
        new_headings,
        new_wheels,
    )
    return velocities, new_headings, new_wheels


def clip_wheels(
    commands: NDArray[np.float64], max_speed: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N, 2) (left, right) wheel-speed commands, m/s, each clipped to [-max_speed, max_speed]
    ((N,) m/s)."""
    limit = np.asarray(max_speed, dtype=np.float64)[:, None]
    return np.clip(commands, -limit, limit)


def tracking_wheel_targets(
    velocities: NDArray[np.float64],
    headings: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    axle: float,
    tracking_time: float,
    dt: float,
) -> NDArray[np.float64]:
    """(N, 2) (left, right) wheel speeds, m/s, with which the tracking controller follows the
    (N, 2) holonomic ``velocities`` (m/s, clipped to the (N,) max-speed discs) from ``headings``
    (N,) rad: what ``differential_drive`` does with a velocity command, for a policy that
    sends wheel speeds (``action_mode = "wheels"``)."""
    target = clip_to_disc(np.ascontiguousarray(velocities, dtype=np.float64), max_speed)
    return wheel_targets(target, headings, max_speed, axle, max(float(tracking_time), float(dt)))
