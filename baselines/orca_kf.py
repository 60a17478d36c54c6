"""``orca_kf``: the paper's method, ORCA with full responsibility and the Eq. 8 filter.

* **Eq. 5.** Against a dynamic obstacle (``measurement.kinds == 1``), which does not run ORCA,
  the robot takes the whole escape vector u (share 1.0, ``cooperative=False``); against other
  robots ORCA's 0.5.
* **Eq. 8.** Every measured position (the robot's own and every other entity's) goes through
  the simplified Kalman filter, one track per robot and entity, per axis, with
  sigma² = ``scene.noise_std²`` (the paper: 1 cm²). The others' velocities are finite
  differences of the filtered positions (zero on a track's first step); the robot's own
  velocity is its last command.

**Deviation from the paper (default).** Eq. 8 as printed has no process noise: p -> 0, K -> 0
and each estimate freezes into the running mean of all its measurements (DESIGN.md; tested:
more than 1 m behind a 0.5 m/s target after 5 s). ``literal=True`` runs it that way. The
default adds the smallest change that works, a prediction step ``p <- p + q`` (a random-walk
model) with ``q = (max_speed * dt)²`` per step: the step standard deviation equals the
farthest a robot can move in one step (0.047 m at 0.94 m/s and 0.05 s), so the filter keeps up
with anything as fast as the robots (lag about 1 mm at max speed). The price of that choice,
measured: at 1 cm noise the steady gain is K = 0.96 and the position error drops only from
1.41 cm to about 1.36 cm (RMS, 2-D); a random-walk model cannot both follow a target that moves
4.7 cm per step and average away 1 cm of noise. ``process_var`` overrides q (m²).

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.filters import FiniteDifference, PositionKalman
from baselines.orca_common import MeasuredOrcaPolicy
from baselines.perturbation import PERTURBATION_ANGLE


class OrcaKalmanPolicy(MeasuredOrcaPolicy):
    """The paper's method (Eq. 5 + Eq. 8); see the module docstring.

    Args:
        literal: run Eq. 8 exactly as printed (no process noise; freezes, for comparison).
        process_var: q in m² per step; default ``(scene.max_speed * scene.time_step)²``.
            Ignored when ``literal``.
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
        safety_margin: m added to the own radius in the solver (default 0, as in the paper).
    """

    name: ClassVar[str] = "orca_kf"
    needs_true_state: ClassVar[bool] = False
    dynamic_share: ClassVar[float] = 1.0

    def __init__(
        self,
        literal: bool = False,
        process_var: float | None = None,
        perturbation: float = PERTURBATION_ANGLE,
        safety_margin: float = 0.0,
    ) -> None:
        super().__init__(perturbation, safety_margin)
        if process_var is not None and not (np.isfinite(process_var) and process_var >= 0):
            raise ValueError(f"process_var must be finite and >= 0 (m²), got {process_var}")
        self.literal = bool(literal)
        self.process_var_option = process_var

    def process_variance(self) -> float:
        """q (m² per step) used by this episode's filters (0 when literal)."""
        if self.literal:
            return 0.0
        if self.process_var_option is not None:
            return float(self.process_var_option)
        return (self.max_speed * self.time_step) ** 2

    def _reset_estimator(self) -> None:
        t = self.num_robots * self.num_entities
        self.filter = PositionKalman(t, self.measurement_var, self.process_variance())
        self.difference = FiniteDifference(t, self.time_step)

    def _estimate(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        filtered, _ = self.filter.step(z, mask)
        pos, vel, _ = self.difference.step(filtered, mask)
        return pos, vel
