"""What the measured-state ORCA policies share: ORCA per robot on its own estimates.

Each robot runs ORCA on what *it* measured: its own (estimated) position and its last command
as its velocity, the other visible entities' estimated positions and velocities, the known
static map and the scene's ORCA parameters (``scene.orca``). The robot is placed first in the
solver's arrays and only its own result is used; every robot's view is solved in one
compiled call per step (:func:`orca_commands`). How positions and velocities are estimated
from the measurements is the subclass's business (:meth:`MeasuredOrcaPolicy._estimate`), and
so is any margin added to the radii the solver sees (:meth:`MeasuredOrcaPolicy._radius_margins`;
collisions are still judged on the true radii). The option ``dynamic_share`` is the share of
the escape vector u the robot takes against a dynamic obstacle (0.5 is ORCA's reciprocity, as
if the obstacle ran ORCA too; 1.0 the paper's Eq. 5, full responsibility); its default is the
class's ``DEFAULT_DYNAMIC_SHARE`` (``orca`` 0.5, ``orca_kf`` and ``orca_cvkf`` 1.0), and every
route to the solver reads the instance's value (:meth:`MeasuredOrcaPolicy.solve`, the bounded
route :func:`baselines.orca_sparse.act_bounded`, the batched one
:class:`baselines.batched.BatchedOrcaPolicy`). ``margin`` (m, default 0: the paper has none)
adds a fixed margin to the robot's own radius, against robots, dynamic obstacles and static
edges alike. Parked robots (kind 2) are
avoided with full responsibility and taken to be at rest, by every variant: they will not
yield. Preferred velocities get the seeded random turn of :mod:`baselines.perturbation` to
break symmetric deadlocks.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from baselines.helpers import measurements_of
from baselines.nonholonomic import NhPlan, check_kinematics, nh_plan
from baselines.perturbation import PERTURBATION_ANGLE, draw_angles, rotate
from orca_env.core.constants import COOPERATIVE_SHARE, NONCOOPERATIVE_SHARE
from orca_env.core.obstacles import PreparedObstacles, prepare_obstacles
from orca_env.core.solver import solve_views
from orca_env.env.observations import KIND_DYNAMIC, KIND_PARKED, KIND_ROBOT, Measurement
from orca_env.scenes.spec import OrcaParams


def check_dynamic_share(value: object) -> float:
    """``value`` as a share of u against dynamic obstacles: a finite number in [0, 1].

    Raises:
        ValueError: anything else (a bool, a string, NaN, outside [0, 1]), naming
            ``dynamic_share`` and the value.
    """
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not np.isfinite(float(value))
        or not 0.0 <= float(value) <= 1.0
    ):
        raise ValueError(
            f"dynamic_share must be a finite number in [0, 1] (the share of u taken against "
            f"dynamic obstacles: 0.5 reciprocal, 1.0 Eq. 5), got {value!r}"
        )
    return float(value)


def orca_commands(
    robots: NDArray[np.int64],
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    visible: NDArray[np.bool_],
    radii: NDArray[np.float64],
    kinds: NDArray[np.int64],
    own_velocities: NDArray[np.float64],
    pref_velocities: NDArray[np.float64],
    max_speeds: NDArray[np.float64],
    dynamic_share: float,
    params: OrcaParams,
    time_step: float,
    obstacles: PreparedObstacles,
    hard_noncooperative: bool = False,
    hard_lines: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The (A, 2) velocities (m/s) ORCA picks for A robots, each from its own estimates.

    One compiled call (:func:`orca_env.core.solver.solve_views`) for every robot; row ``a`` is
    what :func:`orca_command` returns for robot ``robots[a]`` from row ``a`` of every argument.

    Args:
        robots: (A,) entity indices of the robots.
        positions: (A, E, 2) each robot's estimated entity positions, m.
        velocities: (A, E, 2) each robot's estimated entity velocities, m/s; its own velocity
            estimate is ignored.
        visible: (A, E) bool, the entities each robot avoids (itself skipped).
        radii: (A, E) m.
        kinds: (A, E) 0 robot, 1 dynamic obstacle, 2 parked robot.
        own_velocities: (A, 2) m/s (the last commands).
        pref_velocities: (A, 2) m/s.
        max_speeds: (A,) m/s.
        hard_lines: (A, P, 4) extra hard half-planes per robot (NH-ORCA's trackable
            velocities, :mod:`baselines.nonholonomic`) or None.

    The other arguments are as in :func:`orca_command`.
    """
    robots = np.asarray(robots, dtype=np.int64)
    views = np.arange(robots.size)
    parked = kinds == KIND_PARKED
    vel = np.array(velocities, dtype=np.float64)
    vel[parked] = 0.0
    vel[views, robots] = own_velocities
    share = np.where(
        kinds == KIND_DYNAMIC,
        float(dynamic_share),
        np.where(parked, NONCOOPERATIVE_SHARE, COOPERATIVE_SHARE),
    )
    return solve_views(
        robots,
        np.ascontiguousarray(positions, dtype=np.float64),
        vel,
        np.ascontiguousarray(pref_velocities, dtype=np.float64),
        np.ascontiguousarray(radii, dtype=np.float64),
        np.ascontiguousarray(max_speeds, dtype=np.float64),
        share,
        np.ascontiguousarray(visible, dtype=np.bool_),
        time_step=float(time_step),
        neighbor_dist=float(params.neighbor_dist),
        max_neighbors=int(params.max_neighbors),
        time_horizon=float(params.time_horizon),
        time_horizon_obst=float(params.time_horizon_obst),
        obstacles=obstacles,
        hard_noncooperative=bool(hard_noncooperative),
        hard_lines=None if hard_lines is None else np.ascontiguousarray(hard_lines),
    )


def orca_command(
    robot: int,
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    visible: NDArray[np.bool_],
    radii: NDArray[np.float64],
    kinds: NDArray[np.int64],
    own_velocity: NDArray[np.float64],
    pref_velocity: NDArray[np.float64],
    max_speed: float,
    dynamic_share: float,
    params: OrcaParams,
    time_step: float,
    obstacles: PreparedObstacles,
    hard_noncooperative: bool = False,
) -> NDArray[np.float64]:
    """The (2,) velocity (m/s) ORCA picks for entity ``robot`` from one robot's estimates.

    The robot is placed first in the solver's arrays, then the entities it avoids in index
    order, and only its own result is used (one view of :func:`orca_commands`).

    Args:
        robot: this robot's entity index.
        positions: (E, 2) estimated entity positions, m; ``positions[robot]`` is the robot's
            own estimate.
        velocities: (E, 2) estimated entity velocities, m/s; ``velocities[robot]`` is ignored.
        visible: (E,) bool, the entities to avoid (``robot`` itself is skipped).
        radii: (E,) m.
        kinds: (E,) 0 robot, 1 dynamic obstacle, 2 parked robot (avoided with
            full responsibility and taken to be at rest: it will not yield).
        own_velocity: (2,) m/s, the velocity the half-planes are built from (the last command).
        pref_velocity: (2,) m/s.
        max_speed: m/s. dynamic_share: share of u against dynamic obstacles, in [0, 1] (0.5
            ORCA's reciprocity, 1.0 the paper's Eq. 5).
        params: the scene's ORCA parameters. time_step: s. obstacles: the prepared static map.
        hard_noncooperative: keep the lines against non-cooperative entities hard in
            linearProgram3 (see :func:`orca_env.orca_velocities`).
    """
    return orca_commands(
        np.array([robot]),
        np.asarray(positions)[None],
        np.asarray(velocities)[None],
        np.asarray(visible)[None],
        np.asarray(radii)[None],
        np.asarray(kinds)[None],
        np.asarray(own_velocity)[None],
        np.asarray(pref_velocity)[None],
        np.array([max_speed], dtype=np.float64),
        dynamic_share,
        params,
        time_step,
        obstacles,
        hard_noncooperative,
    )[0]


def nh_solver_inputs(
    nh: NhPlan,
    robots: NDArray[np.int64],
    radii: NDArray[np.float64],
    kinds: NDArray[np.int64],
    commands: NDArray[np.float64],
    headings: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """NH-ORCA's changes to the solver inputs of A robots (:mod:`baselines.nonholonomic`):
    the (A, E) ``radii`` (m) with ``epsilon`` added to each robot's own and to every robot of
    kind 0 it avoids, the (A, 2) own velocities (m/s) from the (A, 2) last ``commands``, and
    the (A, P, 4) trackable half-planes at the (A,) ``headings`` (rad)."""
    radii = radii + np.where(kinds == KIND_ROBOT, nh.epsilon, 0.0)
    return radii, nh.own_velocities(commands, headings), nh.hard_lines(headings)


class OrcaEstimates(NamedTuple):
    """One step's estimates of every acting robot (:meth:`MeasuredOrcaPolicy.track`).

    Attributes:
        pairs: (agent, measurement) of the A acting robots, in the observations' order.
        positions, velocities: (N, E, 2) each robot's estimates of every entity, m and m/s.
        mask: (N, E) bool, which entities each robot avoids this step.
        margins: (N, E) m added to the entity radii, or None.
        pref_velocities: (A, 2) m/s, the perturbed preferred velocities, in ``pairs`` order.
    """

    pairs: list[tuple[str, Measurement]]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    mask: NDArray[np.bool_]
    margins: NDArray[np.float64] | None
    pref_velocities: NDArray[np.float64]


class MeasuredOrcaPolicy:
    """Base of ``orca``, ``orca_kf`` and ``orca_cvkf``: ORCA per robot on its estimates.

    Args:
        perturbation: rad, largest random turn of each preferred velocity per robot and step
            (symmetry breaking, :mod:`baselines.perturbation`); 0 turns it off.
        margin: m, added to the robot's own radius in the solver (0: none).
        hard_noncooperative: keep the lines against dynamic obstacles and parked robots hard
            in linearProgram3 (default False, RVO2's: every agent line is relaxed).
        dynamic_share: share of u taken against dynamic obstacles, a number in [0, 1] (0.5
            ORCA's reciprocity, 1.0 the paper's Eq. 5); None: the class's
            ``DEFAULT_DYNAMIC_SHARE``. Held in ``self.dynamic_share``.
        kinematics: ``holonomic`` (default) or ``nh``: NH-ORCA for differential-drive robots
            (:mod:`baselines.nonholonomic`).
        epsilon: m, NH-ORCA's tracking error bound (None: half the robot's radius).

    Subclasses set ``name``, ``DEFAULT_DYNAMIC_SHARE`` and implement ``_reset_estimator``,
    ``_reset_tracks`` and ``_estimate`` (and may override ``_radius_margins``), elementwise per
    track, so that one object can also filter the tracks of C copies of a scene at once
    (:meth:`setup`, :meth:`reset_tracks`, :meth:`estimate`; :mod:`baselines.batched`).
    ``act`` must be called once per environment step with every acting robot: a robot left
    out of a call loses its tracks (they restart from its next measurement). ``act`` is
    :meth:`track` (the filters, once per step) followed by :meth:`solve` (ORCA); the residual
    learner calls them apart.
    """

    name: ClassVar[str] = ""
    needs_true_state: ClassVar[bool] = False
    DEFAULT_DYNAMIC_SHARE: ClassVar[float] = COOPERATIVE_SHARE
    """The default of the option ``dynamic_share`` (share of u against dynamic obstacles)."""

    def __init__(
        self,
        perturbation: float = PERTURBATION_ANGLE,
        margin: float = 0.0,
        hard_noncooperative: bool = False,
        dynamic_share: float | None = None,
        kinematics: str = "holonomic",
        epsilon: float | None = None,
    ) -> None:
        self.kinematics, self.epsilon = check_kinematics(kinematics, epsilon)
        if not np.isfinite(perturbation) or perturbation < 0:
            raise ValueError(f"perturbation must be a finite angle >= 0 (rad), got {perturbation}")
        if not np.isfinite(margin) or margin < 0:
            raise ValueError(f"margin must be finite and >= 0 (m), got {margin}")
        self.perturbation = float(perturbation)
        self.margin = float(margin)
        self.hard_noncooperative = bool(hard_noncooperative)
        self.dynamic_share = check_dynamic_share(
            self.DEFAULT_DYNAMIC_SHARE if dynamic_share is None else dynamic_share
        )
        self.context: PolicyContext | None = None

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Start an episode: prepare the static map, seed the perturbation, clear the tracks."""
        self.setup(context, num_copies=1)
        self.rng = np.random.default_rng(seed)

    def setup(self, context: PolicyContext, num_copies: int) -> None:
        """Prepare the static map and clear the tracks of ``num_copies`` copies of the scene.

        What :meth:`reset` does but for seeding the perturbation: the estimator then holds
        C x N x E tracks (row ``(k * N + i) * E + e``: copy k's robot i's track of entity e),
        for :class:`baselines.batched.BatchedOrcaPolicy`; :meth:`reset` uses one copy.
        """
        if num_copies < 1:
            raise ValueError(f"num_copies must be >= 1, got {num_copies}")
        self.context = context
        scene = context.scene
        self.num_copies = int(num_copies)
        self.num_robots = int(context.num_robots)
        self.num_entities = len(context.entity_names)
        self.time_step = float(scene.time_step)
        self.measurement_var = float(scene.noise_std) ** 2
        self.max_speed = float(scene.max_speed)
        self.obstacles = prepare_obstacles(scene.obstacles)
        self.nh = nh_plan(scene, self.kinematics, self.epsilon, self.name)
        if self.nh is not None and scene.sensing_neighbors is not None:
            raise ValueError(
                f"{self.name}: kinematics=nh takes the dense measurement; the scene's "
                f"sensing_neighbors = {scene.sensing_neighbors} is not supported"
            )
        self.kinds = np.zeros((self.num_copies, self.num_entities), dtype=np.int64)
        self.own_commands = np.zeros((self.num_copies, self.num_robots, 2))
        self._reset_estimator()

    def reset_tracks(self, copy: int) -> None:
        """Forget every track of copy ``copy`` (its rows as a fresh :meth:`setup` leaves them)."""
        per_copy = self.num_robots * self.num_entities
        self._reset_tracks(slice(copy * per_copy, (copy + 1) * per_copy))

    def _reset_estimator(self) -> None:
        """Create the trackers for ``num_copies * num_robots * num_entities`` tracks."""
        raise NotImplementedError

    def _reset_tracks(self, tracks: slice) -> None:
        """Forget the tracks of the slice ``tracks`` (rows of the estimator's arrays)."""
        raise NotImplementedError

    def _estimate(
        self, z: NDArray[np.float64], mask: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions (T, 2) m and velocities (T, 2) m/s of all T = C * N * E tracks.

        ``z`` (T, 2) holds every robot's measurements of every entity (row
        ``(k * N + i) * E + e``), ``mask`` (T,) which were measured this step (rows of robots
        that do not act are False); ``self.kinds`` (C, E) holds this step's entity kinds of
        each copy (``measurement.kinds``) and ``self.own_commands`` (C, N, 2) each robot's last
        executed command (odometry), m/s. Elementwise per track: a track's result depends only
        on its own rows and state, so the copies of a batch do not interact.
        """
        raise NotImplementedError

    def _radius_margins(self) -> NDArray[np.float64] | None:
        """(T,) m added to each track's entity radius after ``_estimate``, or None (no margin)."""
        return None

    def estimate(
        self,
        z: NDArray[np.float64],
        mask: NDArray[np.bool_],
        kinds: NDArray[np.int64],
        own_commands: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
        """Step the filters of all T = C * N * E tracks once: positions (T, 2) m, velocities
        (T, 2) m/s and radius margins (T,) m or None.

        ``z`` (T, 2) m and ``mask`` (T,) as in :meth:`_estimate`; ``kinds`` (C, E) each copy's
        entity kinds; ``own_commands`` (C, N, 2) m/s (zero rows for robots that do not act).
        """
        self.kinds = kinds
        self.own_commands = own_commands
        pos, vel = self._estimate(z, mask)
        return pos, vel, self._radius_margins()

    def track(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> OrcaEstimates:
        """Run this step's filters on every agent's measurement (call once per step)."""
        if self.context is None:
            raise RuntimeError(f"{self.name}: call reset(context, seed) before act()")
        n, e = self.num_robots, self.num_entities
        pairs = measurements_of(observations, infos)
        z = np.zeros((n, e, 2))
        mask = np.zeros((n, e), dtype=bool)
        own_commands = np.zeros((1, n, 2))
        for _, m in pairs:
            z[m.robot] = m.positions
            mask[m.robot] = m.visible
            own_commands[0, m.robot] = m.command
        kinds = np.asarray(pairs[0][1].kinds)[None] if pairs else self.kinds
        pos, vel, margins = self.estimate(
            z.reshape(n * e, 2), mask.reshape(n * e), kinds, own_commands
        )
        angles = draw_angles(self.rng, n, self.perturbation)
        robots = [m.robot for _, m in pairs]
        prefs = rotate(np.array([m.pref_velocity for _, m in pairs]).reshape(-1, 2), angles[robots])
        return OrcaEstimates(
            pairs=pairs,
            positions=pos.reshape(n, e, 2),
            velocities=vel.reshape(n, e, 2),
            mask=mask,
            margins=None if margins is None else margins.reshape(n, e),
            pref_velocities=prefs,
        )

    def solve(
        self,
        estimates: OrcaEstimates,
        pref_shift: dict[str, NDArray[np.float64]] | None = None,
    ) -> dict[str, NDArray[np.float64]]:
        """One ORCA command (2,) m/s per agent of ``estimates`` (of ``pref_shift`` if given).

        ``pref_shift`` maps agents to a (2,) m/s shift of their (perturbed) preferred velocity;
        with it, only those agents are solved. ``solve`` may be called more than once per
        ``track``.
        """
        assert self.context is not None
        pairs: Iterable[tuple[tuple[str, Measurement], NDArray[np.float64]]] = zip(
            estimates.pairs, estimates.pref_velocities, strict=True
        )
        if pref_shift is not None:
            pairs = [((a, m), p + pref_shift[a]) for (a, m), p in pairs if a in pref_shift]
        solved = list(pairs)
        if not solved:
            return {}
        measurements = [m for (_, m), _ in solved]
        robots = np.array([m.robot for m in measurements], dtype=np.int64)
        radii = np.array([m.radii for m in measurements], dtype=np.float64)
        if estimates.margins is not None:
            radii += estimates.margins[robots]
        radii[np.arange(robots.size), robots] += self.margin
        kinds = np.array([m.kinds for m in measurements])
        commands = np.array([m.command for m in measurements], dtype=np.float64)
        max_speeds = np.array([m.max_speed for m in measurements], dtype=np.float64)
        hard_lines = headings = None
        own_radii = radii[np.arange(robots.size), robots]
        if self.nh is not None:
            headings = np.array([m.heading for m in measurements], dtype=np.float64)
            radii, commands, hard_lines = nh_solver_inputs(
                self.nh, robots, radii, kinds, commands, headings
            )
        velocities = orca_commands(
            robots,
            estimates.positions[robots],
            estimates.velocities[robots],
            estimates.mask[robots],
            radii,
            kinds,
            commands,
            np.array([pref for _, pref in solved], dtype=np.float64),
            max_speeds,
            self.dynamic_share,
            self.context.scene.orca,
            measurements[0].time_step,
            self.obstacles,
            self.hard_noncooperative,
            hard_lines,
        )
        if self.nh is not None:
            assert headings is not None
            own_positions = estimates.positions[robots, robots]
            velocities = self.nh.commands(
                velocities, headings, max_speeds, own_positions, own_radii
            )
        return dict(zip([agent for (agent, _), _ in solved], velocities, strict=True))

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """One ORCA command (2,) m/s per agent in ``observations``, from its measurement."""
        return self.solve(self.track(observations, infos))
