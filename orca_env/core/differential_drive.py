"""Two-wheeled differential drive: the tracking controller, the wheel limits and the exact arc.

A robot has a heading theta (rad) and two wheels whose rim speeds (left, right) are bounded by
its max speed ``v_max`` (m/s) and change by at most ``max_wheel_accel * dt`` per step. Wheel
speeds held for a step move the robot along an arc: forward speed ``v = (right + left) / 2``,
turn rate ``omega = (right - left) / axle``.

The tracking controller turns a desired holonomic velocity (m/s, 2 floats) into wheel targets,
with ``T`` = ``tracking_time`` (s, at least one step) and ``phi`` the heading error (rad, in
(-pi, pi]): ``omega = phi / T`` (clipped to ``2 v_max / axle``, turning in place at full wheel
speed), ``v = |v_H| (phi / 2) / tan(phi / 2)`` (the forward speed that brings a constant-turn arc
of duration ``T`` closest to the holonomic path, 0 when the command points backwards), lowered
to ``v_max - |omega| axle / 2`` so that neither wheel exceeds ``v_max``: turning comes first.
A command below 1e-9 m/s targets both wheels to zero.

Everything here is a compiled function of plain numbers or arrays, shared by the world's step
(:mod:`orca_env.world.dynamics`) and the planners that model it (NH-ORCA,
:mod:`orca_env.core.nonholonomic`).
"""

from __future__ import annotations

import math

import numpy as np

from orca_env.core._jit import compiled_inline, compiled_leaf

STOP_SPEED = 1e-9
"""m/s: a commanded velocity shorter than this stops the wheels without turning."""


@compiled_inline
def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped into [-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@compiled_inline
def _half_cot(phi: float) -> float:
    """``(phi / 2) / tan(phi / 2)``: 1 at 0, 0 at +-pi (its series below 1e-4 rad)."""
    half = 0.5 * abs(phi)
    if half < 1e-4:
        return 1.0 - half * half / 3.0
    return half * math.cos(half) / math.sin(half)


@compiled_inline
def tracking_wheels(
    vx: float,
    vy: float,
    heading: float,
    max_speed: float,
    axle: float,
    tracking_time: float,
) -> tuple[float, float]:
    """(left, right) wheel rim speeds, m/s, that track the holonomic velocity (vx, vy) m/s
    (already inside the max-speed disc) from ``heading`` rad (module docstring)."""
    speed = math.sqrt(vx * vx + vy * vy)
    if speed < STOP_SPEED:
        return 0.0, 0.0
    phi = wrap_angle(math.atan2(vy, vx) - heading)
    half_axle = 0.5 * axle
    max_turn = max_speed / half_axle
    omega = min(max(phi / tracking_time, -max_turn), max_turn)
    forward = min(speed * _half_cot(phi), max_speed - abs(omega) * half_axle)
    forward = max(forward, 0.0)
    return forward - omega * half_axle, forward + omega * half_axle


@compiled_inline
def arc_step(
    left: float, right: float, heading: float, axle: float, dt: float
) -> tuple[float, float, float]:
    """(dx, dy, new heading) after ``dt`` s with these wheel speeds: the exact arc, its chord
    ``2 (v / omega) sin(omega dt / 2)`` along the mid-step heading."""
    forward = 0.5 * (left + right)
    turn = (right - left) / axle * dt
    half = 0.5 * turn
    sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-4 else math.sin(half) / half
    chord = forward * dt * sinc
    mid = heading + half
    return chord * math.cos(mid), chord * math.sin(mid), wrap_angle(heading + turn)


@compiled_inline
def _approach(current: float, target: float, max_change: float) -> float:
    """``target``, or ``current`` moved toward it by at most ``max_change``."""
    return current + min(max(target - current, -max_change), max_change)


@compiled_leaf
def differential_drive_rows(
    commands: np.ndarray,
    headings: np.ndarray,
    wheels: np.ndarray,
    max_speed: np.ndarray,
    axle: float,
    tracking_time: float,
    max_wheel_change: float,
    dt: float,
    wheel_commands: bool,
    velocities: np.ndarray,
    new_headings: np.ndarray,
    new_wheels: np.ndarray,
) -> None:
    """One step of N robots, into the three outputs.

    Args:
        commands: (N, 2) m/s, desired holonomic velocities inside each max-speed disc, or with
            ``wheel_commands`` (left, right) wheel speeds inside [-v_max, v_max].
        headings: (N,) rad. wheels: (N, 2) the (left, right) rim speeds, m/s.
        max_speed: (N,) m/s. axle: m. tracking_time: s (>= dt). max_wheel_change: m/s a wheel
            may change in one step. dt: s.
        velocities: (N, 2) m/s out, the chord of the step divided by ``dt``.
        new_headings: (N,) rad out. new_wheels: (N, 2) m/s out.
    """
    for i in range(commands.shape[0]):
        if wheel_commands:
            left, right = commands[i, 0], commands[i, 1]
        else:
            left, right = tracking_wheels(
                commands[i, 0], commands[i, 1], headings[i], max_speed[i], axle, tracking_time
            )
        left = _approach(wheels[i, 0], left, max_wheel_change)
        right = _approach(wheels[i, 1], right, max_wheel_change)
        dx, dy, heading = arc_step(left, right, headings[i], axle, dt)
        velocities[i, 0] = dx / dt
        velocities[i, 1] = dy / dt
        new_headings[i] = heading
        new_wheels[i, 0] = left
        new_wheels[i, 1] = right


@compiled_leaf
def tracking_wheel_rows(
    velocities: np.ndarray,
    headings: np.ndarray,
    max_speed: np.ndarray,
    axle: float,
    tracking_time: float,
    out: np.ndarray,
) -> None:
    """(N, 2) (left, right) wheel targets, m/s, into ``out``: :func:`tracking_wheels` of each
    row of the (N, 2) holonomic ``velocities`` (inside the max-speed discs) and (N,) headings."""
    for i in range(velocities.shape[0]):
        out[i, 0], out[i, 1] = tracking_wheels(
            velocities[i, 0], velocities[i, 1], headings[i], max_speed[i], axle, tracking_time
        )


def wheel_targets(
    velocities: np.ndarray,
    headings: np.ndarray,
    max_speed: np.ndarray,
    axle: float,
    tracking_time: float,
) -> np.ndarray:
    """(N, 2) (left, right) wheel speeds, m/s: :func:`tracking_wheels` of each of the (N, 2)
    holonomic ``velocities`` (m/s, inside the (N,) ``max_speed`` discs) from the (N,)
    ``headings`` (rad), for ``axle`` m and ``tracking_time`` s (already at least one step)."""
    out = np.empty((velocities.shape[0], 2))
    tracking_wheel_rows(
        np.ascontiguousarray(velocities, dtype=np.float64),
        np.ascontiguousarray(headings, dtype=np.float64),
        np.ascontiguousarray(max_speed, dtype=np.float64),
        float(axle),
        float(tracking_time),
        out,
    )
    return out
