"""``orca_kf``: the paper's method, ORCA with full responsibility and the Eq. 8 filter.

* **Eq. 5.** Against a dynamic obstacle (``measurement.kinds == 1``), which does not run ORCA,
  the robot takes the whole escape vector u (share 1.0, ``cooperative=False``); against other
  robots ORCA's 0.5. The option ``dynamic_share`` (default 1.0) sets that share:
  ``orca_kf:dynamic_share=0.5`` is Eq. 8 alone (ORCA's reciprocity with the filter).
* **Eq. 8.** Every measured position (the robot's own and every other entity's) goes through
  the simplified Kalman filter, one track per robot and entity, per axis, with
  sigma² = ``scene.noise_std²`` (the paper: 1 cm²): ``K = p / (p + sigma²)``,
  ``x <- x + K (y - x)``, ``p <- (1 - K) p``. The others' velocities are finite differences of
  the filtered positions (zero on a track's first step); the robot's own velocity is its last
  command.

Eq. 8 as printed has no motion model, and there are three ways to read it (``reading``):

* ``literal``: exactly as printed. p -> 0, K -> 0 and each estimate freezes into the running
  mean of all its measurements (tested: more than 1 m behind a 0.5 m/s target after 5 s).
* ``random_walk`` (the default of earlier versions): a prediction step ``p <- p + q`` with
  ``q = (max_speed * dt)²`` per step, the farthest a robot moves in a step. It keeps up with
  anything as fast as the robots, but the steady gain is K = 0.96: it passes the noise through
  (1.41 cm -> 1.36 cm RMS at 1 cm noise). A random walk cannot both follow a target that
  moves 4.7 cm per step and average away 1 cm of noise.
* ``predicted`` (default): the prediction uses what is known before the measurement, as the
  paper's "estimate of the current position" allows. The robot's own track moves by its own
  executed command x dt (odometry: exact for the holonomic model, so its q is small,
  ``OWN_PROCESS_FRACTION`` of a step, squared); another entity's track moves by its tracked
  velocity x dt (the finite difference of the filtered positions), with q =
  (``OTHER_PROCESS_FRACTION`` x max_speed x dt)², the random walk's, since robots turn and
  obstacles reverse (a smaller q smooths more, but lags: see the constant). With
  other dynamics than holonomic the executed command is not the velocity, and the own track
  uses the random-walk q.

The figures of each reading (estimation error, scene outcomes) are in the project's docs
(docs/baselines.md). ``process_var`` overrides q of every track (m²).

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.filters import FiniteDifference, PositionKalman
from baselines.helpers import refuse_bounded_measurements
from baselines.orca_common import MeasuredOrcaPolicy
from baselines.perturbation import PERTURBATION_ANGLE

READINGS = ("predicted", "random_walk", "literal")
"""The readings of Eq. 8 (see the module docstring); the first is the default."""
OWN_PROCESS_FRACTION = 0.002
"""Own track, ``predicted`` reading: q = (fraction x max_speed x dt)² (0.09 mm per step)."""
OTHER_PROCESS_FRACTION = 1.0
"""Other tracks, ``predicted`` reading: q = (fraction x max_speed x dt)² (4.7 cm per step).

Measured on 20 episodes each (1 cm noise): 0.25 smooths the others' positions more (2-D RMS
error 1.17 cm against 1.36 cm on scene3) but the finite-difference velocity of smoother
positions lags, and ORCA's reciprocity needs the current one: scene1 had a contact in 35 % of
episodes against 10 % with 1.0."""


class OrcaKalmanPolicy(MeasuredOrcaPolicy):
    """The paper's method (Eq. 5 + Eq. 8); see the module docstring.

    Args:
        reading: how Eq. 8 predicts, one of :data:`READINGS` (default ``predicted``).
        literal: shorthand for ``reading="literal"`` (Eq. 8 as printed; freezes).
        process_var: q in m² per step for every track, overriding the reading's.
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
        margin: m added to the own radius in the solver (default 0, as in the paper).
        hard_noncooperative: keep lines against non-cooperative entities hard in LP 3.
        dynamic_share: share of u against dynamic obstacles in [0, 1] (None: 1.0, Eq. 5;
            0.5: ORCA's reciprocity).
    """

    name: ClassVar[str] = "orca_kf"
    needs_true_state: ClassVar[bool] = False
    DEFAULT_DYNAMIC_SHARE: ClassVar[float] = 1.0

    def __init__(
        self,
        reading: str = READINGS[0],
        literal: bool = False,
        process_var: float | None = None,
        perturbation: float = PERTURBATION_ANGLE,
        margin: float = 0.0,
        hard_noncooperative: bool = False,
        dynamic_share: float | None = None,
        kinematics: str = "holonomic",
        epsilon: float | None = None,
    ) -> None:
        super().__init__(
            perturbation, margin, hard_noncooperative, dynamic_share, kinematics, epsilon
        )
        if reading not in READINGS:
            raise ValueError(f"reading must be one of {READINGS}, got {reading!r}")
        if process_var is not None and not (np.isfinite(process_var) and process_var >= 0):
            raise ValueError(f"process_var must be finite and >= 0 (m²), got {process_var}")
        self.literal = bool(literal) or reading == "literal"
        self.reading = "literal" if self.literal else reading
        self.process_var_option = process_var

    def process_variance(self) -> NDArray[np.float64]:
        """(C * N * E,) q (m² per step) of every track this episode (0 when literal), C the
        copies of :meth:`setup` (1 after :meth:`reset`); every copy has the same."""
        n, e = self.num_robots, self.num_entities
        step = self.max_speed * self.time_step
        q = np.full((n, e), step**2)
        if self.literal:
            q[:] = 0.0
        elif self.process_var_option is not None:
            q[:] = float(self.process_var_option)
        elif self.reading == "predicted":
            q[:] = (OTHER_PROCESS_FRACTION * step) ** 2
            if self.context is not None and self.context.scene.dynamics == "holonomic":
                q[np.arange(n), np.arange(n)] = (OWN_PROCESS_FRACTION * step) ** 2
            else:
                q[np.arange(n), np.arange(n)] = step**2
        return np.tile(q.reshape(-1), self.num_copies)

    def _reset_estimator(self) -> None:
        assert self.context is not None
        refuse_bounded_measurements(self.name, self.context.scene)
        t = self.num_copies * self.num_robots * self.num_entities
        self.filter = PositionKalman(t, self.measurement_var, self.process_variance())
        self.difference = FiniteDifference(t, self.time_step)
        self._velocity = np.zeros((t, 2))

    def _reset_tracks(self, tracks: slice) -> None:
        self.filter.reset(tracks)
        self.difference.reset(tracks)
        self._velocity[tracks] = 0.0

    def _estimate(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        displacement = None
        if self.reading == "predicted":
            c, n, e = self.num_copies, self.num_robots, self.num_entities
            moved = (self._velocity * self.time_step).reshape(c, n, e, 2)
            moved[:, np.arange(n), np.arange(n)] = self.own_commands * self.time_step
            displacement = moved.reshape(-1, 2)
        filtered, _ = self.filter.step(z, mask, displacement)
        pos, vel, _ = self.difference.step(filtered, mask)
        self._velocity = vel
        return pos, vel
