"""Trackers for measured positions, vectorised over a batch of T tracks (numpy).

A track is one robot's estimate of one entity (itself included); a policy keeps N x E of them
and steps them all once per environment step. Every tracker has the same interface:

* ``reset()`` forgets every track, ``reset(tracks)`` those of a slice (one copy's, in a batch
  of E environment copies);
* ``step(z, mask)`` takes this step's (T, 2) measured positions (m) and a (T,) bool ``mask``
  (measured this step). A track measured for the first time, or again after a step without a
  measurement, starts afresh from ``z``; a track not measured is dropped (its estimate is then
  meaningless until it is measured again). Rows where ``mask`` is False are ignored in ``z``.

Each ``step`` is one compiled loop over the tracks (numba, no ``fastmath``: the operations of
the numpy form, in its order, so the results are the same bits), elementwise per track: a
track's result depends only on its own row, however many tracks are stepped together.

Three trackers:

* :class:`FiniteDifference`: no filtering; velocity = (z_n - z_{n-1}) / dt. With 1 cm noise per
  axis and dt = 0.05 s its velocity noise is sqrt(2) * 0.01 / 0.05 = 0.28 m/s per axis.
* :class:`PositionKalman`: the paper's simplified Kalman filter (Eq. 8), per axis,
  ``K = p / (p + sigma^2)``, ``x <- x + K (y - x)``, ``p <- (1 - K) p``. ``process_var = 0`` is
  Eq. 8 literally: p -> 0, K -> 0 and the estimate freezes into the running mean of all
  measurements (useless for anything that moves). ``process_var = q > 0`` adds the missing
  prediction step ``p <- p + q`` (a random-walk model), the smallest change that tracks; with
  a ``displacement`` per track the prediction also moves the estimate (``x <- x + d``), which
  is how ``orca_kf``'s ``predicted`` reading uses what is known before the measurement.
* :class:`ConstantVelocityKalman`: state (x, y, vx, vy), constant-velocity model with
  white-acceleration noise (integrated as the environment integrates), position measurements;
  gives velocity too.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

MIN_MEASUREMENT_VAR = 1e-12
"""m²: floor of the measurement variance, so that exact (noise-free) sensing divides by > 0."""
ALL_TRACKS = slice(None)
"""The default of every tracker's ``reset``: forget every track."""


def _check_step(
    z: NDArray[np.float64], mask: NDArray[np.bool_], num_tracks: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    z = np.asarray(z, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if z.shape != (num_tracks, 2) or mask.shape != (num_tracks,):
        raise ValueError(
            f"expected z ({num_tracks}, 2) and mask ({num_tracks},), got {z.shape} and {mask.shape}"
        )
    return z, mask


class FiniteDifference:
    """Raw positions, velocity by finite difference of consecutive measurements.

    Args:
        num_tracks: T.
        dt: s between two calls of :meth:`step`.

    ``step`` returns positions (T, 2) m (the measurements), velocities (T, 2) m/s (zero for a
    track measured for the first time) and ``fresh`` (T,) bool (just started).
    """

    def __init__(self, num_tracks: int, dt: float) -> None:
        self.num_tracks, self.dt = int(num_tracks), float(dt)
        self.positions = np.zeros((self.num_tracks, 2))
        self.active = np.zeros(self.num_tracks, dtype=bool)

    def reset(self, tracks: slice = ALL_TRACKS) -> None:
        """Forget the tracks of the slice ``tracks`` (default: every track)."""
        self.positions[tracks] = 0.0
        self.active[tracks] = False

    def step(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Take this step's measurements; see the class docstring for what comes back."""
        z, mask = _check_step(z, mask, self.num_tracks)
        vel = np.zeros((self.num_tracks, 2))
        fresh = np.zeros(self.num_tracks, dtype=bool)
        _finite_difference_step(z, mask, self.dt, self.positions, self.active, vel, fresh)
        return self.positions.copy(), vel, fresh


class PositionKalman:
    """The paper's Eq. 8 per axis over T tracks, optionally with a prediction step.

    Args:
        num_tracks: T.
        measurement_var: sigma², m² per axis (the sensor's; the paper: 1 cm² = 1e-4 m²).
        process_var: q, m² per step (a scalar or (T,), one per track), added to p before each
            update (``p <- p + q``). 0 is Eq. 8 literally (freezes into the running mean, see
            the module docstring), unless a displacement is given to :meth:`step`.

    A new track starts at its first measurement with ``p = sigma²`` (the variance of one
    measurement), so the literal filter's estimate is exactly the running mean. ``step``
    returns estimates (T, 2) m and ``fresh`` (T,) bool; ``variance`` (T,) holds p, m².
    """

    def __init__(
        self,
        num_tracks: int,
        measurement_var: float,
        process_var: float | NDArray[np.float64] = 0.0,
    ) -> None:
        if measurement_var < 0:
            raise ValueError("measurement_var must be >= 0")
        self.num_tracks = int(num_tracks)
        self.measurement_var = max(float(measurement_var), MIN_MEASUREMENT_VAR)
        q = np.broadcast_to(np.asarray(process_var, dtype=np.float64), (self.num_tracks,))
        if not (np.isfinite(q).all() and (q >= 0).all()):
            raise ValueError("process_var must be finite and >= 0")
        self.process_var = q.copy()
        self.estimates = np.zeros((self.num_tracks, 2))
        self.variance = np.zeros(self.num_tracks)
        self.active = np.zeros(self.num_tracks, dtype=bool)

    @property
    def literal(self) -> bool:
        """True when this is Eq. 8 as printed (no process noise)."""
        return not self.process_var.any()

    def reset(self, tracks: slice = ALL_TRACKS) -> None:
        """Forget the tracks of the slice ``tracks`` (default: every track)."""
        self.estimates[tracks] = 0.0
        self.variance[tracks] = 0.0
        self.active[tracks] = False

    def step(
        self,
        z: NDArray[np.float64],
        mask: NDArray[np.bool_],
        displacement: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Predict and update every measured track with ``z``; start new ones.

        The prediction moves each estimate by ``displacement`` (T, 2) m, what is known of the
        track's motion since the last step (None: no motion model, the random walk), and
        grows its variance by ``process_var`` (``p += q``), the variance of that prediction's
        error.
        """
        z, mask = _check_step(z, mask, self.num_tracks)
        moved = displacement is not None
        d = np.ascontiguousarray(displacement if moved else _NO_DISPLACEMENT, dtype=np.float64)
        if moved and d.shape != (self.num_tracks, 2):
            raise ValueError(f"expected displacement ({self.num_tracks}, 2), got {d.shape}")
        fresh = np.zeros(self.num_tracks, dtype=bool)
        _position_kalman_step(
            z,
            mask,
            d,
            moved,
            self.measurement_var,
            self.process_var,
            self.estimates,
            self.variance,
            self.active,
            fresh,
        )
        return self.estimates.copy(), fresh


class ConstantVelocityKalman:
    """Constant-velocity Kalman filter over T tracks: state (x, y, vx, vy), measured (x, y).

    Model per axis, step dt, as the environment integrates (explicit Euler with the new
    velocity): ``v <- v + a dt``, then ``x <- x + v dt``, with a white acceleration
    a ~ N(0, accel_std²) constant over each step. So F = [[1, dt], [0, 1]], G = [dt², dt]ᵀ and
    ``Q = accel_std² dt² [[dt², dt], [dt, 1]]``; measurement ``y = x + N(0, sigma²)``.

    Why not the textbook piecewise-constant form ``accel_std² [[dt⁴/4, dt³/2], [dt³/2, dt²]]``
    (velocity changing linearly within the step): with it, as sigma² -> 0 the velocity gain
    tends to 2 / dt and the velocity error obeys e <- -e + ..., which rings without decay; on
    the noise-free ``circle`` scene it reached 80 m/s of velocity error within 180 steps. With
    the form above the noise-free limit is exactly the finite difference, which is the truth
    for this environment's kinematics.
    Both axes share F, H, Q and R, so the 4x4 covariance is block-diagonal with two equal 2x2
    blocks; it is stored as one (T, 2, 2) block ``[[var_x, cov_xv], [cov_xv, var_v]]``.

    Args:
        num_tracks: T.
        dt: s per step.
        measurement_var: sigma², m² per axis.
        accel_std: m/s², standard deviation of the white acceleration (how fast a track may
            turn); a scalar or (T,), one per track.
        init_speed_std: m/s, standard deviation of the velocity of a new track (started at rest).

    ``step`` returns positions (T, 2) m, velocities (T, 2) m/s and ``fresh`` (T,) bool;
    :meth:`position_std` the (T,) per-axis position standard deviation, m.
    """

    def __init__(
        self,
        num_tracks: int,
        dt: float,
        measurement_var: float,
        accel_std: float | NDArray[np.float64],
        init_speed_std: float,
    ) -> None:
        self.num_tracks, self.dt = int(num_tracks), float(dt)
        accel = np.broadcast_to(np.asarray(accel_std, dtype=np.float64), (self.num_tracks,))
        if self.dt <= 0 or measurement_var < 0 or init_speed_std < 0 or not (accel >= 0).all():
            raise ValueError("dt must be > 0; variances and standard deviations >= 0")
        self.measurement_var = max(float(measurement_var), MIN_MEASUREMENT_VAR)
        self.accel_std = accel.copy()
        self.init_speed_std = float(init_speed_std)
        # Per unit of accel_std²: G G^T with G = [dt², dt].
        self.unit_process_cov = np.array([[dt**4, dt**3], [dt**3, dt**2]], dtype=np.float64)
        self.positions = np.zeros((self.num_tracks, 2))
        self.velocities = np.zeros((self.num_tracks, 2))
        self.covariance = np.zeros((self.num_tracks, 2, 2))
        self.active = np.zeros(self.num_tracks, dtype=bool)

    def position_std(self) -> NDArray[np.float64]:
        """(T,) m, the per-axis standard deviation of each position estimate (0 if no track)."""
        return np.sqrt(np.maximum(self.covariance[:, 0, 0], 0.0))

    def reset(self, tracks: slice = ALL_TRACKS) -> None:
        """Forget the tracks of the slice ``tracks`` (default: every track)."""
        self.positions[tracks] = 0.0
        self.velocities[tracks] = 0.0
        self.covariance[tracks] = 0.0
        self.active[tracks] = False

    def step(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Predict and update every measured track with ``z``; start new ones at rest."""
        z, mask = _check_step(z, mask, self.num_tracks)
        fresh = np.zeros(self.num_tracks, dtype=bool)
        _constant_velocity_step(
            z,
            mask,
            self.dt,
            self.measurement_var,
            self.unit_process_cov,
            self.accel_std,
            self.init_speed_std**2,
            self.positions,
            self.velocities,
            self.covariance,
            self.active,
            fresh,
        )
        return self.positions.copy(), self.velocities.copy(), fresh


_NO_DISPLACEMENT = np.zeros((0, 2))
"""What :class:`PositionKalman`'s kernel gets without a displacement (not read)."""


@njit(cache=True)
def _finite_difference_step(
    z: NDArray[np.float64],
    mask: NDArray[np.bool_],
    dt: float,
    positions: NDArray[np.float64],
    active: NDArray[np.bool_],
    vel: NDArray[np.float64],
    fresh: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """:meth:`FiniteDifference.step` on every track: updates ``positions`` and ``active`` in
    place, writes ``vel`` and ``fresh`` (given zeroed)."""
    for t in range(z.shape[0]):
        if mask[t]:
            if active[t]:
                vel[t, 0] = (z[t, 0] - positions[t, 0]) / dt
                vel[t, 1] = (z[t, 1] - positions[t, 1]) / dt
            else:
                fresh[t] = True
            positions[t, 0] = z[t, 0]
            positions[t, 1] = z[t, 1]
        active[t] = mask[t]


@njit(cache=True)
def _position_kalman_step(
    z: NDArray[np.float64],
    mask: NDArray[np.bool_],
    displacement: NDArray[np.float64],
    moved: bool,
    r: float,
    process_var: NDArray[np.float64],
    estimates: NDArray[np.float64],
    variance: NDArray[np.float64],
    active: NDArray[np.bool_],
    fresh: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """:meth:`PositionKalman.step` on every track: updates the state arrays in place, writes
    ``fresh`` (given zeroed); ``displacement`` is read only when ``moved``."""
    for t in range(z.shape[0]):
        if mask[t]:
            if active[t]:
                p = variance[t] + process_var[t]
                gain = p / (p + r)
                for axis in range(2):
                    x = estimates[t, axis]
                    if moved:
                        x = x + displacement[t, axis]
                    estimates[t, axis] = x + gain * (z[t, axis] - x)
                variance[t] = (1.0 - gain) * p
            else:
                fresh[t] = True
                estimates[t, 0] = z[t, 0]
                estimates[t, 1] = z[t, 1]
                variance[t] = r
        active[t] = mask[t]


@njit(cache=True)
def _constant_velocity_step(
    z: NDArray[np.float64],
    mask: NDArray[np.bool_],
    dt: float,
    r: float,
    unit: NDArray[np.float64],
    accel_std: NDArray[np.float64],
    init_speed_var: float,
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    covariance: NDArray[np.float64],
    active: NDArray[np.bool_],
    fresh: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    """:meth:`ConstantVelocityKalman.step` on every track: updates the state arrays in place,
    writes ``fresh`` (given zeroed)."""
    for t in range(z.shape[0]):
        if mask[t]:
            if active[t]:
                q = accel_std[t] * accel_std[t]
                a, b, v = covariance[t, 0, 0], covariance[t, 0, 1], covariance[t, 1, 1]
                # Predict: P <- F P F^T + Q with F = [[1, dt], [0, 1]].
                a = a + 2.0 * dt * b + dt * dt * v + q * unit[0, 0]
                b = b + dt * v + q * unit[0, 1]
                v = v + q * unit[1, 1]
                # Update with H = [1, 0].
                s = a + r
                k_pos, k_vel = a / s, b / s
                for axis in range(2):
                    pos = positions[t, axis] + dt * velocities[t, axis]
                    innovation = z[t, axis] - pos
                    positions[t, axis] = pos + k_pos * innovation
                    velocities[t, axis] = velocities[t, axis] + k_vel * innovation
                covariance[t, 0, 0] = a * (r / s)
                covariance[t, 0, 1] = covariance[t, 1, 0] = b * (r / s)
                covariance[t, 1, 1] = v - b * b / s
            else:
                fresh[t] = True
                positions[t, 0], positions[t, 1] = z[t, 0], z[t, 1]
                velocities[t, 0] = velocities[t, 1] = 0.0
                covariance[t, 0, 0], covariance[t, 0, 1] = r, 0.0
                covariance[t, 1, 0], covariance[t, 1, 1] = 0.0, init_speed_var
        active[t] = mask[t]
