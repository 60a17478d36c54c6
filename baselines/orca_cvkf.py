"""``orca_cvkf``: ours, ORCA with full responsibility on constant-velocity Kalman estimates.

Every robot keeps one :class:`~baselines.filters.ConstantVelocityKalman` track per entity
(itself included): state position and velocity, white-acceleration process noise, position
measurements with sigma² = ``scene.noise_std²``. ORCA gets the filtered positions (its own
too) and the filtered velocities of the others; the robot's own velocity is still its last
command (odometry). Against dynamic obstacles (``measurement.kinds == 1``) it takes full
responsibility (share 1.0, the paper's Eq. 5), against robots ORCA's 0.5. Each entity's radius
in the solver grows by ``margin_sigmas`` standard deviations of its position estimate (its own
included), because ORCA steers neighbours to exactly touching distance, where any estimation
error becomes a contact.

The two parts come apart through options, each one spec (docs/baselines.md, "The paper's
method taken apart"):

* ``filter``: ``"cv"`` (default, the filter above) or ``"none"``: ORCA gets the positions as
  measured and the others' velocities as finite differences of consecutive measurements
  (:class:`~baselines.filters.FiniteDifference`, exactly ``orca``'s estimates), while the
  margin stays ``margin_sigmas`` standard deviations of the position estimate used, a raw
  measurement's: ``margin_sigmas * sqrt(2) * scene.noise_std`` for every measured entity.
  ``orca_cvkf:filter=none`` is the margin alone. The ``accel_std_*`` and ``init_speed_std``
  options are then unused.
* ``margin_sigmas=0``: the filter without its margin.
* ``dynamic_share`` (default 1.0, Eq. 5): the share of u against dynamic obstacles; 0.5 is
  ORCA's reciprocity.

Parameters, chosen by simulation at 1 cm noise and dt = 0.05 s (errors are 2-D RMS; episode
figures are contact events robot / static / dynamic summed over seeds 0-9 unless stated, on the
first version of scene3, whose dynamic obstacles also crossed the orbit region):

* ``accel_std_dynamic`` = ``ACCEL_STD_DYNAMIC`` = 4 m/s² for dynamic obstacles (scripted
  motions, constant velocity between instant turns and reversals): velocity error 0.16 m/s on
  a constant-velocity target against 0.40 m/s for finite differences, 0.19 m/s on scene3's
  obstacles in episodes (2 m/s²: 0.20); peak position error 2.4 cm after a 0.94 m/s reversal
  (2 m/s²: 3.7 cm). On scene3 seeds 10-39: 14 / 0 / 83 events, 27 of 30 episodes with a
  contact, against 18 / 0 / 144 and 30 of 30 with 2 m/s².
* ``accel_std_robot`` = ``ACCEL_STD_ROBOT`` = 8 m/s² for robots: ORCA changes a robot's
  velocity by up to 2 x 0.94 m/s from one step to the next, and ORCA's reciprocity needs the
  neighbour's *current* velocity, so responsiveness beats smoothness here: velocity error 0.24
  m/s in scene1 episodes (finite differences 0.40, 2 m/s²: 0.11), but scene3 gave 6 / 0 / 55
  events at 8 m/s² against 34 / 0 / 61 at 2 m/s² (both with 2 m/s² for obstacles).
* ``margin_sigmas`` = ``MARGIN_SIGMAS`` = 2: the margin is 2 x the 2-D position standard
  deviation of the track (2.7 cm for a settled robot track at 1 cm noise, 2.5 cm for an
  obstacle track, 2.8 cm for a new one; about 0 without noise). It matters most: without it
  (8 / 2 m/s²) scene1 had 4 robot events, scene3 164 / 20 / 221, circle (seeds 0-4) 82 robot
  events; with it 0, 6 / 0 / 55 and 0. For comparison ``orca`` had 100 / 14 / 200 on scene3
  and ``orca`` with a fixed 2 cm ``margin`` 12 / 0 / 77. 0 turns it off.
* ``init_speed_std`` = ``INIT_SPEED_STD`` = 1 m/s: a new track starts at its measurement, at
  rest, with this velocity uncertainty (covers the robots' and the obstacles' 0.94 m/s).

With these defaults: scene1 0 / 0 / 0, scene3 10 / 0 / 25 (every episode still has a contact
with a dynamic obstacle: they are as fast as the robots), circle 0 events.

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.filters import ConstantVelocityKalman, FiniteDifference
from baselines.helpers import refuse_bounded_measurements
from baselines.orca_common import MeasuredOrcaPolicy
from baselines.perturbation import PERTURBATION_ANGLE
from orca_env.env.observations import KIND_DYNAMIC

ACCEL_STD_ROBOT = 8.0
"""m/s²: white-acceleration standard deviation of robot tracks."""
ACCEL_STD_DYNAMIC = 4.0
"""m/s²: white-acceleration standard deviation of dynamic-obstacle tracks."""
MARGIN_SIGMAS = 2.0
"""Radius margin in 2-D position standard deviations of each track."""
INIT_SPEED_STD = 1.0
"""m/s: velocity standard deviation of a new track (started at rest)."""
FILTERS = ("cv", "none")
"""Values of the option ``filter`` (the first is the default): the constant-velocity Kalman
filter, or none (positions as measured, velocities by finite difference)."""


def _check(name: str, value: float, unit: str) -> float:
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0 ({unit}), got {value}")
    return float(value)


class OrcaCVKalmanPolicy(MeasuredOrcaPolicy):
    """ORCA + full responsibility + constant-velocity Kalman filter; see the module docstring.

    Args:
        accel_std_robot: m/s², process noise of robot tracks.
        accel_std_dynamic: m/s², process noise of dynamic-obstacle tracks.
        margin_sigmas: radius margin in 2-D position standard deviations (0: none).
        init_speed_std: m/s, velocity uncertainty of a new track.
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
        margin: m, a fixed margin added to the own radius on top (default 0).
        hard_noncooperative: keep lines against non-cooperative entities hard in LP 3.
        dynamic_share: share of u against dynamic obstacles in [0, 1] (None: 1.0, Eq. 5;
            0.5: ORCA's reciprocity).
        filter: one of :data:`FILTERS`: ``"cv"`` (default) the constant-velocity Kalman
            filter, ``"none"`` raw positions and finite-difference velocities (``orca``'s),
            the margin then ``margin_sigmas * sqrt(2) * noise_std``.
    """

    name: ClassVar[str] = "orca_cvkf"
    needs_true_state: ClassVar[bool] = False
    DEFAULT_DYNAMIC_SHARE: ClassVar[float] = 1.0
    filter: ConstantVelocityKalman | FiniteDifference
    """The tracker of every track (after :meth:`setup`): which one is the option ``filter``."""

    def __init__(
        self,
        accel_std_robot: float = ACCEL_STD_ROBOT,
        accel_std_dynamic: float = ACCEL_STD_DYNAMIC,
        margin_sigmas: float = MARGIN_SIGMAS,
        init_speed_std: float = INIT_SPEED_STD,
        perturbation: float = PERTURBATION_ANGLE,
        margin: float = 0.0,
        hard_noncooperative: bool = False,
        dynamic_share: float | None = None,
        filter: str = FILTERS[0],
        kinematics: str = "holonomic",
        epsilon: float | None = None,
    ) -> None:
        super().__init__(
            perturbation, margin, hard_noncooperative, dynamic_share, kinematics, epsilon
        )
        self.accel_std_robot = _check("accel_std_robot", accel_std_robot, "m/s²")
        self.accel_std_dynamic = _check("accel_std_dynamic", accel_std_dynamic, "m/s²")
        self.margin_sigmas = _check("margin_sigmas", margin_sigmas, "standard deviations")
        self.init_speed_std = _check("init_speed_std", init_speed_std, "m/s")
        if not isinstance(filter, str) or filter not in FILTERS:
            raise ValueError(f"filter must be one of {FILTERS}, got {filter!r}")
        self.filter_name = filter  # the option; self.filter is the tracker object

    def _reset_estimator(self) -> None:
        assert self.context is not None
        refuse_bounded_measurements(self.name, self.context.scene)
        t = self.num_copies * self.num_robots * self.num_entities
        if self.filter_name == "none":
            self.filter = FiniteDifference(t, self.time_step)
            self.noise_std = float(self.context.scene.noise_std)
            return
        self.filter = ConstantVelocityKalman(
            t, self.time_step, self.measurement_var, self.accel_std_robot, self.init_speed_std
        )

    def _reset_tracks(self, tracks: slice) -> None:
        self.filter.reset(tracks)

    def _estimate(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if isinstance(self.filter, FiniteDifference):
            pos, vel, _ = self.filter.step(z, mask)
            return pos, vel
        # Process noise by kind (measurement.kinds), for every observer's track of the entity.
        per_entity = np.where(
            self.kinds == KIND_DYNAMIC, self.accel_std_dynamic, self.accel_std_robot
        )  # (C, E)
        accel_std = self.filter.accel_std.reshape(self.num_copies, self.num_robots, -1)
        accel_std[:] = per_entity[:, None, :]
        pos, vel, _ = self.filter.step(z, mask)
        return pos, vel

    def _radius_margins(self) -> NDArray[np.float64] | None:
        if self.margin_sigmas == 0.0:
            return None
        if isinstance(self.filter, FiniteDifference):
            # A raw measurement's 2-D standard deviation, on the tracks measured this step.
            margin = self.margin_sigmas * np.sqrt(2.0) * self.noise_std
            return np.where(self.filter.active, margin, 0.0)
        return self.margin_sigmas * np.sqrt(2.0) * self.filter.position_std()
