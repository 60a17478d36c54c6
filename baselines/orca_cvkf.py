"""``orca_cvkf``: ours, ORCA with full responsibility on constant-velocity Kalman estimates.

Every robot keeps one :class:`~baselines.filters.ConstantVelocityKalman` track per entity
(itself included): state position and velocity, white-acceleration process noise, position
measurements with sigma² = ``scene.noise_std²``. ORCA gets the filtered positions (its own
too) and the filtered velocities of the others; the robot's own velocity is still its last
command (odometry). Against dynamic obstacles (``measurement.kinds == 1``) it takes full
responsibility (share 1.0, the paper's Eq. 5), against robots ORCA's 0.5.

Parameters (chosen by simulation at 1 cm noise, dt = 0.05 s; 2-D RMS errors):

* ``accel_std`` = ``ACCEL_STD`` = 2 m/s²: the standard deviation of the per-step white
  acceleration, the robots' ``max_accel`` of the ``holonomic_accel`` model. Velocity error
  about 0.10 m/s on a constant-velocity or orbiting (0.5 m/s on a 0.8 m ring) target against
  0.40 m/s for finite differences, position error 1.0 cm against 1.4 cm raw. Smaller values
  smooth more (1 m/s²: 0.06 m/s) but lag further after an obstacle reverses at 0.94 m/s (peak
  position error 6 cm instead of 4 cm); larger ones approach the finite difference (8 m/s²:
  0.27 m/s).
* ``init_speed_std`` = ``INIT_SPEED_STD`` = 1 m/s: a new track starts at its measurement, at
  rest, with this velocity uncertainty (covers the robots' and the obstacles' 0.94 m/s).

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.filters import ConstantVelocityKalman
from baselines.orca_common import MeasuredOrcaPolicy
from baselines.perturbation import PERTURBATION_ANGLE

ACCEL_STD = 2.0
"""m/s²: white-acceleration standard deviation of the constant-velocity filter."""
INIT_SPEED_STD = 1.0
"""m/s: velocity standard deviation of a new track (started at rest)."""


class OrcaCVKalmanPolicy(MeasuredOrcaPolicy):
    """ORCA + full responsibility + constant-velocity Kalman filter; see the module docstring.

    Args:
        accel_std: m/s², process noise of the filter.
        init_speed_std: m/s, velocity uncertainty of a new track.
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
    """

    name: ClassVar[str] = "orca_cvkf"
    needs_true_state: ClassVar[bool] = False
    dynamic_share: ClassVar[float] = 1.0

    def __init__(
        self,
        accel_std: float = ACCEL_STD,
        init_speed_std: float = INIT_SPEED_STD,
        perturbation: float = PERTURBATION_ANGLE,
    ) -> None:
        super().__init__(perturbation)
        if not (np.isfinite(accel_std) and accel_std >= 0):
            raise ValueError(f"accel_std must be finite and >= 0 (m/s²), got {accel_std}")
        if not (np.isfinite(init_speed_std) and init_speed_std >= 0):
            raise ValueError(f"init_speed_std must be finite and >= 0 (m/s), got {init_speed_std}")
        self.accel_std = float(accel_std)
        self.init_speed_std = float(init_speed_std)

    def _reset_estimator(self) -> None:
        self.filter = ConstantVelocityKalman(
            self.num_robots * self.num_entities,
            self.time_step,
            self.measurement_var,
            self.accel_std,
            self.init_speed_std,
        )

    def _estimate(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pos, vel, _ = self.filter.step(z, mask)
        return pos, vel
