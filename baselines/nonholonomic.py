"""NH-ORCA for the ORCA baselines: the option ``kinematics=nh`` (Alonso-Mora, Breitenmoser,
Rufli, Beardsley, Siegwart, "Optimal Reciprocal Collision Avoidance for Multiple Non-Holonomic
Robots", DARS 2010).

With ``kinematics=nh`` a baseline plans for differential-drive robots (a scene with
``dynamics = "differential_drive"``): each robot plans a holonomic velocity that its tracking
controller follows within ``epsilon`` m (option, default half the robot's radius, valid in
(0, radius]). Per robot and step:

* its radius, and that of every other robot it avoids (they run the same planner), is enlarged
  by ``epsilon``; parked robots and dynamic obstacles are not (they do not track anything);
* the linear program is restricted to the trackable set: the convex polygon of
  :func:`orca_env.core.nonholonomic.trackable_polygon` for the robot's max speed, axle,
  controller ``tracking_time`` and step, turned to its heading (the measurement's
  ``heading``), entered as hard half-planes beside the static edges;
* the robot's own velocity in the half-planes is its last holonomic command (the paper's
  choice), or with ``action_mode = "wheels"`` its forward speed along its heading;
* the chosen velocity is shortened where the controller's next step (the exact arc, from the
  robot's position and heading) would take the robot's disc deeper into the ``epsilon`` band
  around a static obstacle than it is (or into it deeper than ``epsilon``), down to turning
  in place (:func:`orca_env.core.nonholonomic.guard_static`): the ORCA lines bound only the
  holonomic path, and the trackable set bounds the error of one plan, so replanned every
  step the sideways error would add up along a wall;
* that velocity is the command; with ``action_mode = "wheels"`` it is turned into the
  controller's wheel speeds (:func:`orca_env.core.differential_drive.wheel_targets`).

``kinematics=holonomic`` (default) is the plain baseline. ``kinematics=nh`` on a scene whose
robots have no wheels (any other dynamics) is refused with a ValueError naming the option:
the trackable set is that of the differential-drive controller, meaningless elsewhere.
"""

from __future__ import annotations

import numbers
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from orca_env.core.differential_drive import wheel_targets
from orca_env.core.nonholonomic import guard_static, polygon_lines, trackable_polygon
from orca_env.core.proximity import FlatEdges, flat_edges
from orca_env.scenes.spec import Scene

KINEMATICS: tuple[str, ...] = ("holonomic", "nh")
"""Values of the option ``kinematics``: plain (holonomic) planning, or NH-ORCA."""
DEFAULT_EPSILON_SHARE = 0.5
"""NH-ORCA's default tracking error bound, as a share of the robot's radius."""


def check_kinematics(kinematics: object, epsilon: object) -> tuple[str, float | None]:
    """The options ``kinematics`` and ``epsilon`` checked (epsilon's range against the radius
    is checked once the scene is known, :func:`nh_plan`).

    Raises:
        ValueError: ``kinematics`` not one of :data:`KINEMATICS`; ``epsilon`` not a finite
            number > 0, or given without ``kinematics=nh``.
    """
    if not isinstance(kinematics, str) or kinematics not in KINEMATICS:
        raise ValueError(f"kinematics must be one of {list(KINEMATICS)}, got {kinematics!r}")
    if epsilon is None:
        return kinematics, None
    if (
        isinstance(epsilon, bool)
        or not isinstance(epsilon, numbers.Real)
        or not np.isfinite(float(epsilon))
        or float(epsilon) <= 0.0
    ):
        raise ValueError(
            f"epsilon must be a finite number > 0 (m, NH-ORCA's tracking error bound), "
            f"got {epsilon!r}"
        )
    if kinematics != "nh":
        raise ValueError("epsilon is NH-ORCA's tracking error bound: it needs kinematics=nh")
    return kinematics, float(epsilon)


class NhPlan(NamedTuple):
    """What NH-ORCA needs of a scene, computed once per episode (:func:`nh_plan`).

    Attributes:
        epsilon: m, the tracking error bound (added to the robots' radii).
        polygon: (P, 2) m/s, the trackable velocities in the robot's frame (x forward).
        axle: m. tracking_time: s (at least one step). wheels: the action is wheel speeds.
        time_step: s. walls: the static polygons as
            :func:`orca_env.core.proximity.flat_edges` gives them.
    """

    epsilon: float
    polygon: NDArray[np.float64]
    axle: float
    tracking_time: float
    wheels: bool
    time_step: float
    walls: FlatEdges

    def hard_lines(self, headings: NDArray[np.float64]) -> NDArray[np.float64]:
        """(A, P, 4) the trackable polygon's half-planes at each of the (A,) headings, rad."""
        return polygon_lines(self.polygon, np.asarray(headings, dtype=np.float64))

    def own_velocities(
        self, commands: NDArray[np.float64], headings: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """(A, 2) m/s, the robots' own velocities for the half-planes: their last commands
        (holonomic), or with wheel commands (left, right) the forward speed along the heading."""
        commands = np.asarray(commands, dtype=np.float64)
        if not self.wheels:
            return commands
        forward = 0.5 * commands.sum(axis=-1)
        return forward[..., None] * np.stack([np.cos(headings), np.sin(headings)], axis=-1)

    def commands(
        self,
        velocities: NDArray[np.float64],
        headings: NDArray[np.float64],
        max_speeds: NDArray[np.float64],
        positions: NDArray[np.float64],
        radii: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """(A, 2) the actions for the chosen (A, 2) holonomic velocities (m/s) of robots at
        (A, 2) ``positions`` (m) with (A,) ``radii`` (m, without epsilon): the velocities
        shortened next to static obstacles (:func:`orca_env.core.nonholonomic.guard_static`),
        or with wheel commands the controller's (left, right) wheel speeds for those."""
        velocities = guard_static(
            np.ascontiguousarray(velocities, dtype=np.float64),
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(headings, dtype=np.float64),
            np.ascontiguousarray(max_speeds, dtype=np.float64),
            np.ascontiguousarray(radii, dtype=np.float64),
            self.epsilon,
            self.axle,
            self.tracking_time,
            self.time_step,
            *self.walls,
        )
        if not self.wheels:
            return velocities
        return wheel_targets(velocities, headings, max_speeds, self.axle, self.tracking_time)


def nh_plan(scene: Scene, kinematics: str, epsilon: float | None, label: str) -> NhPlan | None:
    """NH-ORCA's plan for ``scene`` with these options, or None for holonomic planning.

    Raises:
        ValueError: ``kinematics=nh`` on a scene without differential-drive robots, an
            ``epsilon`` above the robot's radius, or holonomic planning on a scene whose
            actions are wheel speeds (each naming the option and ``label``).
    """
    if kinematics != "nh":
        if scene.action_mode == "wheels":
            raise ValueError(
                f"{label}: action_mode = 'wheels' takes wheel speeds, and holonomic planning "
                f"sends velocities; use kinematics=nh, which sends the controller's wheel speeds"
            )
        return None
    if scene.dynamics != "differential_drive":
        raise ValueError(
            f"{label}: kinematics=nh plans for differential-drive robots, but the scene's "
            f"dynamics is {scene.dynamics!r}; use dynamics=differential_drive (--dynamics)"
        )
    eps = DEFAULT_EPSILON_SHARE * scene.radius if epsilon is None else float(epsilon)
    if not 0.0 < eps <= scene.radius:
        raise ValueError(
            f"{label}: epsilon must be in (0, {scene.radius:g}] m (the robot's radius), got {eps!r}"
        )
    dt = float(scene.time_step)
    tracking_time = max(float(scene.tracking_time), dt)
    axle = scene.wheel_axle
    polygon = trackable_polygon(eps, float(scene.max_speed), axle, tracking_time, dt)
    walls = flat_edges([np.asarray(p, dtype=np.float64) for p in scene.obstacles])
    return NhPlan(eps, polygon, axle, tracking_time, scene.action_mode == "wheels", dt, walls)
