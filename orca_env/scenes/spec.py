"""A scene as plain data: what :func:`orca_env.scenes.load_scene` returns and the world consumes.

Every field has a unit in its docstring. Scenes are immutable: ``load_scene`` builds each one
from its file with the options already applied. A field's default here is also the scene
file's default where the file has that field (the loader reads it from the dataclass).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from orca_env.core.constants import PAPER_MAX_WHEEL_ACCEL

TaskKind = Literal["approach_orbit_return", "goto", "waypoints"]
MotionKind = str
"""A dynamic obstacle's motion: a name in :data:`orca_env.scenes.motions.MOTIONS`."""
DynamicsKind = Literal["holonomic", "holonomic_accel", "unicycle", "differential_drive"]
ActionMode = Literal["velocity", "wheels"]
FinishedKind = Literal["parked", "cooperative", "rvo2"]


@dataclass(frozen=True)
class TaskSpec:
    """What each robot is asked to do; the task turns it into a preferred velocity every step.

    Attributes:
        kind: ``approach_orbit_return`` (the paper's scenes 1 and 3: approach ``center``, orbit it
            ``orbit_turns`` times inside ``orbit_radius``, return to the start), ``goto`` (go to
            ``goals``), ``waypoints`` (visit ``waypoints`` in order).
        center: (2,) m, the point to orbit.
        orbit_radius: m, the orbit phase starts once a robot is closer than this to the centre.
        orbit_ring: m, the radius the orbiting robots are steered to (below ``orbit_radius``).
        orbit_speed: m/s, tangential speed while orbiting (counter-clockwise).
        orbit_turns: revolutions to complete before returning.
        goals: (N, 2) m, goto targets (ignored by the other kinds).
        waypoints: (N, W, 2) m, per-robot waypoint lists (``waypoints`` kind).
        goal_tolerance: m, a goal counts as reached within this distance.
    """

    kind: TaskKind
    center: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    orbit_radius: float = 1.1
    orbit_ring: float = 0.8
    orbit_speed: float = 0.5
    orbit_turns: float = 1.0
    goals: NDArray[np.float64] | None = None
    waypoints: NDArray[np.float64] | None = None
    goal_tolerance: float = 0.05


@dataclass(frozen=True)
class DynamicObstacleSpec:
    """A disc that does not run ORCA and ignores the robots (except ``pursue``).

    Attributes:
        motion: the name of its motion class in :data:`orca_env.scenes.motions.MOTIONS`:
            ``bounce`` (constant ``velocity``, reflected by the walls of ``area``),
            ``back_and_forth`` (between ``points[0]`` and ``points[1]``), ``waypoints`` (loop
            through ``points``), ``random_waypoints`` (random targets inside ``area``),
            ``pursue`` (heads for the nearest robot), or a motion registered since.
        radius: m.
        max_speed: m/s (may exceed the robots').
        start: (2,) m.
        velocity: (2,) m/s, initial velocity of ``bounce``.
        points: (P, 2) m.
        area: (4,) ``(x_min, y_min, x_max, y_max)`` in m, for ``bounce`` and ``random_waypoints``.
        params: the values of a registered motion's other fields, by field name (what its
            ``Motion.read`` returns; empty for the built-in motions).
    """

    motion: MotionKind
    radius: float
    max_speed: float
    start: NDArray[np.float64]
    velocity: NDArray[np.float64] | None = None
    points: NDArray[np.float64] | None = None
    area: NDArray[np.float64] | None = None
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class FreeRegion:
    """Where a map scene draws random starts and goals: free cells a robot can reach.

    Attributes:
        centers: (C, 2) m, the centres of the cells, all in one connected region of the map
            (:func:`orca_env.scenes.maps.free_region`).
        cell_size: m, the side of a cell; a drawn point is uniform over the cells' squares.
    """

    centers: NDArray[np.float64]
    cell_size: float

    @property
    def area(self) -> float:
        """m², the region's area."""
        return float(self.centers.shape[0]) * self.cell_size**2


@dataclass(frozen=True)
class OrcaParams:
    """The ORCA parameters the scene was designed for (used by the ``orca`` baselines).

    Attributes: neighbor_dist (m), max_neighbors, time_horizon (s), time_horizon_obst (s).
    """

    neighbor_dist: float = 2.0
    max_neighbors: int = 10
    time_horizon: float = 2.0
    time_horizon_obst: float = 2.0


@dataclass(frozen=True)
class Scene:
    """One scene, validated.

    Attributes:
        id: the scene name, e.g. ``"scene3"``; the registered id is ``orca_env/{id}-v{version}``.
        version: bumped whenever the scene changes what it measures.
        description: one paragraph.
        source: the file it was read from.
        time_step: s.
        max_cycles: steps before truncation.
        starts: (N, 2) m, robot start positions.
        radius: m, robot radius.
        max_speed: m/s, robot speed limit (the paper: 0.94).
        task: what the robots do.
        obstacles: counter-clockwise static polygons, m.
        dynamic_obstacles: non-cooperative moving discs.
        orca: ORCA parameters for the baselines.
        noise_std: m, standard deviation per axis of position measurements (the paper: 0.01,
            that is a variance of 1 cm²).
        sensing_range: m, entities farther than this are not measured (inf: everything).
        sensing_neighbors: the most other entities a robot measures per step, the nearest
            within ``sensing_range`` (true centre distance, ties by entity index); None (the
            default) measures every entity in range (see :mod:`orca_env.world.sensing`).
        dynamics: ``holonomic`` (RVO2's model), ``holonomic_accel``, ``unicycle`` or
            ``differential_drive`` (two wheels with speed and acceleration limits, see
            :mod:`orca_env.core.differential_drive`).
        max_accel: m/s², for ``holonomic_accel``.
        max_angular_speed: rad/s, for ``unicycle``.
        axle_length: m, distance between the two wheels of ``differential_drive``; None (the
            default) is the robot's diameter, ``2 * radius`` (wheels on its rim).
        max_wheel_accel: m/s², the largest change of a wheel's rim speed per second
            (``differential_drive``); the default is what the paper's motor torque allows
            against its masses and wheel inertia (docs/environment.md).
        tracking_time: s, the time constant of ``differential_drive``'s tracking controller
            (it turns at heading error / ``tracking_time``; at least one step is used).
        action_mode: ``velocity`` (default): an action is the desired velocity (m/s, 2
            floats) in every model; ``wheels`` (``differential_drive`` only): the (left, right)
            wheel rim speeds, m/s, each clipped to [-max_speed, max_speed].
        random_layout: for the ``random`` scene: starts and goals are drawn at every reset
            inside ``random_area`` (4,) at the density the robot count implies.
        random_area: (4,) m.
        random_min_gap: m, smallest free gap between two drawn robot discs (and between a
            drawn disc and a static obstacle, a dynamic obstacle's start disc for starts, its lane
            for goals) in ``random_layout`` scenes: the clearance; see
            :func:`orca_env.scenes.layouts.random_scene_layout`.
        random_region: for a ``random_layout`` scene on a map: the free cells where starts and
            goals are drawn (None: anywhere in ``random_area``).
        random_line_of_sight: in ``random_layout`` scenes, each goal is drawn where the
            straight path from the robot's start keeps its disc clear of every static edge.
        map_source: the map file the scene's static obstacles came from (``[map] file``), or
            None.
        finished_robots: what a robot does once its task is done. ``parked`` (default): it
            stops dead (velocity exactly zero from the step it finishes) and the others measure
            it as a parked entity, which the ORCA baselines avoid with full responsibility (it
            will not yield). ``cooperative``: it stops, but is measured as a robot, so ORCA
            takes only half of the avoidance against it (the behaviour of scene versions
            before this option; its velocity is stale for one step). ``rvo2``: RVO2's
            convention, it keeps running ORCA on the true state with a zero preferred
            velocity (yields to the others, share 0.5) and is measured as a robot.
    """

    id: str
    version: int
    description: str
    source: str
    time_step: float
    max_cycles: int
    starts: NDArray[np.float64]
    radius: float
    max_speed: float
    task: TaskSpec
    obstacles: tuple[NDArray[np.float64], ...] = ()
    dynamic_obstacles: tuple[DynamicObstacleSpec, ...] = ()
    orca: OrcaParams = field(default_factory=OrcaParams)
    noise_std: float = 0.01
    sensing_range: float = float("inf")
    sensing_neighbors: int | None = None
    dynamics: DynamicsKind = "holonomic"
    max_accel: float = 2.0
    max_angular_speed: float = 4.0
    axle_length: float | None = None
    max_wheel_accel: float = PAPER_MAX_WHEEL_ACCEL
    tracking_time: float = 0.1
    action_mode: ActionMode = "velocity"
    random_layout: bool = False
    random_area: NDArray[np.float64] | None = None
    random_min_gap: float = 0.0
    random_region: FreeRegion | None = None
    random_line_of_sight: bool = False
    map_source: str | None = None
    finished_robots: FinishedKind = "parked"

    @property
    def num_robots(self) -> int:
        return int(self.starts.shape[0])

    @property
    def wheel_axle(self) -> float:
        """m: ``axle_length``, or the robot's diameter when it is None."""
        return 2.0 * self.radius if self.axle_length is None else float(self.axle_length)

    @property
    def has_heading(self) -> bool:
        """Whether the robots' state and observations carry a heading
        (``differential_drive``)."""
        return self.dynamics == "differential_drive"
