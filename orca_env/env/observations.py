"""The fixed-size learning observation and the raw measurement channel.

Observation layout of one robot (float32, positions in metres relative to the robot's own
*measured* position, velocities in m/s), with K = ``k_nearest``, H = ``history`` and
L = ``k_static``:

| slice | size | content |
|---|---|---|
| own | 2 | current target minus own measured position |
| own | 2 | preferred velocity (from the task, computed on the measured position) |
| own | 2H | last H commands, newest first (odometry: what the robot knows of its velocity) |
| own | 2 | max speed, radius |
| entities | 7K | K nearest others, nearest first, each: see below |
| static | 3L | L nearest static edges, each: closest point relative (2), mask |
| heading | 2 | cos and sin of the robot's heading; only where the dynamics has one |

The heading columns exist only in scenes whose robots have a heading
(``differential_drive``, :attr:`~orca_env.scenes.spec.Scene.has_heading`); every other scene's
observation ends with the static slots, as before.

Each of the K entity slots (other robots and dynamic obstacles, nearest first by measured
distance) holds: relative position now (2), relative position one step earlier (2), kind
(0 robot, 1 dynamic obstacle, 2 parked robot), radius, mask (1 present, 0 empty slot).
All entity positions are noisy measurements (no true state). Empty slots are zeros with mask 0.
With a bounded measurement (the scene's ``sensing_neighbors``) the K nearest come from what the
robot measured, and "one step earlier" is the same entity (by index) in the last measurement.
"""

from __future__ import annotations

import operator
import weakref
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_leaf
from orca_env.core.proximity import (
    fill_neighbor_observations,
    fill_neighbor_observations_sparse,
)
from orca_env.world.collisions import StaticMap

ENTITY_FIELDS = 7
STATIC_FIELDS = 3
KIND_ROBOT, KIND_DYNAMIC, KIND_PARKED = 0, 1, 2
"""Entity kinds in measurements and observations: a robot, a dynamic obstacle (does not run
ORCA), a parked robot (done with its task, motionless; scenes with ``finished_robots =
parked``)."""


HEADING_FIELDS = 2
"""The heading columns at the end of an observation with a heading: cos, sin."""


def observation_size(k_nearest: int, k_static: int, history: int, heading: bool = False) -> int:
    """Length of one robot's observation vector (``heading``: with the heading columns)."""
    size = 6 + 2 * history + ENTITY_FIELDS * k_nearest + STATIC_FIELDS * k_static
    return size + (HEADING_FIELDS if heading else 0)


def fill_heading(out: NDArray[np.float64], headings: NDArray[np.float64]) -> None:
    """The heading columns, the last two of the (..., D) observations ``out``, from the (...)
    ``headings`` in rad: cos, sin."""
    out[..., -2] = np.cos(headings)
    out[..., -1] = np.sin(headings)


class Measurement(NamedTuple):
    """What robot ``robot`` measured this step: the input of the scripted baselines.

    A NamedTuple, so PettingZoo's and Gymnasium's equality checks compare it field by field.
    Build it with named fields (``Measurement(time=..., robot=..., ...)``): thirteen
    positional values are easy to misorder.

    Entity ``e`` is robot ``e`` for ``e < num_robots``, else dynamic obstacle
    ``e - num_robots``; entity ``robot`` is the robot itself.

    Two forms. Dense (``entities`` None, the default measurement): row ``e`` of ``positions``
    and ``visible`` is entity ``e``, for all E entities. Bounded (the scene's
    ``sensing_neighbors`` = K): ``positions`` and ``visible`` have S = K + 1 slots, slot ``s``
    holding entity ``entities[s]`` (sorted by index, the robot itself among them; -1, not
    visible, zeros, for an empty slot). In both forms ``kinds`` and ``radii`` are the (E,)
    tables of every entity (the same arrays for every robot of a step): a slot's kind is
    ``kinds[entities[s]]``.

    Attributes:
        time: s since reset.
        robot: this robot's entity index.
        num_robots: N.
        positions: (E, 2) or (S, 2) measured positions, m (zeros where not visible: check
            ``visible``).
        visible: (E,) or (S,) bool (bounded: ``entities >= 0``).
        kinds: (E,) int, 0 robot, 1 dynamic obstacle, 2 parked robot (done, motionless).
        radii: (E,) m (known sizes).
        command: (2,) m/s, this robot's last command (odometry).
        pref_velocity: (2,) m/s, what the task asks for now.
        target: (2,) m, the point the task heads for now.
        max_speed: m/s.
        radius: m.
        time_step: s.
        entities: (S,) int64, the entity of each slot of a bounded measurement; None when
            dense.
        heading: rad, the robot's heading (odometry, exact), in scenes whose dynamics has one
            (``differential_drive``); None in the others.
    """

    time: float
    robot: int
    num_robots: int
    positions: NDArray[np.float64]
    visible: NDArray[np.bool_]
    kinds: NDArray[np.int64]
    radii: NDArray[np.float64]
    command: NDArray[np.float64]
    pref_velocity: NDArray[np.float64]
    target: NDArray[np.float64]
    max_speed: float
    radius: float
    time_step: float
    entities: NDArray[np.int64] | None = None
    heading: float | None = None

    @property
    def own_slot(self) -> int:
        """The row of the robot itself in the per-entity fields (``robot`` when dense)."""
        if self.entities is None:
            return self.robot
        return int(np.flatnonzero(self.entities == self.robot)[0])

    @property
    def own_position(self) -> NDArray[np.float64]:
        """(2,) m, the robot's measured own position."""
        return self.positions[self.own_slot]

    def as_arrays(self) -> dict[str, NDArray[Any]]:
        """Every field as a numpy array under its own name: the (E, 2), (E,) and (2,) arrays as
        they are, the scalars as 0-d arrays (``time``, ``max_speed``, ``radius``, ``time_step``
        float64; ``robot``, ``num_robots`` int64), ``entities`` (S,) int64 only when bounded.
        The ``info_format="arrays"`` infos."""
        # Not strict: a measurement built positionally with the thirteen values of before
        # ``entities`` existed (tuple.__new__) is a dense one and gives the dense keys.
        return {  # np.asarray passes the arrays through as they are (no copy)
            name: np.asarray(value, _SCALAR_DTYPES.get(name))
            for name, value in zip(self._fields, self)  # noqa: B905
            if value is not None
        }


class MeasurementRows:
    """One env step's :class:`Measurement` objects and the arrays their fields are rows of.

    The parallel env's measurements of a step are row views of a few stacked arrays; a policy
    that acts for many robots at once reads these instead of stacking the rows again (about
    half a millisecond a step at 1,000 robots). Find them with :func:`measurement_rows`. The
    arrays are the env's own, not copies: read them, never write to them.

    Attributes (A robots, those of ``measurements`` in order; S slots, or E entities when
    dense): ``measurements`` the list of A; ``robots`` (A,) int64; ``positions`` (A, S, 2);
    ``visible`` (A, S); ``entities`` (A, S) int64 or None (dense); ``command``,
    ``pref_velocity``, ``target`` (A, 2); ``max_speed``, ``radius`` (A,); ``kinds`` the (E,)
    table every measurement of the step shares.
    """

    __slots__ = (
        "__weakref__",
        "command",
        "entities",
        "kinds",
        "max_speed",
        "measurements",
        "positions",
        "pref_velocity",
        "radius",
        "robots",
        "target",
        "visible",
    )

    def __init__(
        self,
        measurements: list[Measurement],
        robots: NDArray[np.int64],
        positions: NDArray[np.float64],
        visible: NDArray[np.bool_],
        entities: NDArray[np.int64] | None,
        command: NDArray[np.float64],
        pref_velocity: NDArray[np.float64],
        target: NDArray[np.float64],
        max_speed: NDArray[np.float64],
        radius: NDArray[np.float64],
        kinds: NDArray[np.int64],
    ) -> None:
        self.measurements = measurements
        self.robots, self.positions, self.visible = robots, positions, visible
        self.entities, self.command, self.pref_velocity = entities, command, pref_velocity
        self.target, self.max_speed, self.radius, self.kinds = target, max_speed, radius, kinds


_STEP_ROWS: weakref.WeakValueDictionary[int, MeasurementRows] = weakref.WeakValueDictionary()
"""The registered rows by the id of their ``kinds`` (which they keep alive, so the id is not
reused while registered); an entry lasts as long as its env keeps it (until its next step)."""


def register_rows(rows: MeasurementRows) -> None:
    """Make ``rows`` findable by :func:`measurement_rows` while the caller keeps a reference to
    it (the env keeps the rows of its last step)."""
    _STEP_ROWS[id(rows.kinds)] = rows


def measurement_rows(measurements: Sequence[Measurement]) -> MeasurementRows | None:
    """The registered :class:`MeasurementRows` of exactly these measurements (the same objects,
    in the same order: one env step's, as its infos hand them out), or None (then stack the
    fields yourself): measurements of an earlier step, reordered, filtered or made elsewhere."""
    if not measurements:
        return None
    kinds = measurements[0].kinds
    rows = _STEP_ROWS.get(id(kinds))
    if (
        rows is None
        or rows.kinds is not kinds
        or len(rows.measurements) != len(measurements)
        or not all(map(operator.is_, rows.measurements, measurements))
    ):
        return None
    return rows


_SCALAR_DTYPES: dict[str, type[np.generic]] = {
    "time": np.float64,
    "robot": np.int64,
    "num_robots": np.int64,
    "max_speed": np.float64,
    "radius": np.float64,
    "time_step": np.float64,
    "heading": np.float64,
}
"""The dtype of each scalar field of :class:`Measurement` in :meth:`Measurement.as_arrays`."""


class BatchMeasurement(NamedTuple):
    """What every robot of E copies measured this step, as stacked arrays: the batched env's
    form of :class:`Measurement` (``OrcaVectorEnv.measurements``), for policies that act for
    every robot of every copy at once.

    Row ``[k, i]`` is robot i of copy k: its :class:`Measurement` is :meth:`measurement`
    ``(k, i)``, field for field. Entity indices are those of one copy (robots first, then
    dynamic obstacles).

    Attributes:
        time: (E,) s since each copy's reset.
        positions: (E, N, Ent, 2) measured positions, m (zeros where not visible).
        visible: (E, N, Ent) bool.
        kinds: (E, Ent) int64, each copy's entity kinds (0 robot, 1 dynamic, 2 parked).
        radii: (Ent,) m.
        command: (E, N, 2) m/s, each robot's last command (odometry).
        pref_velocity: (E, N, 2) m/s.
        target: (E, N, 2) m.
        max_speed: (N,) m/s.
        radius: (N,) m.
        time_step: s.
        heading: (E, N) rad, each robot's heading where the dynamics has one, else None.
    """

    time: NDArray[np.float64]
    positions: NDArray[np.float64]
    visible: NDArray[np.bool_]
    kinds: NDArray[np.int64]
    radii: NDArray[np.float64]
    command: NDArray[np.float64]
    pref_velocity: NDArray[np.float64]
    target: NDArray[np.float64]
    max_speed: NDArray[np.float64]
    radius: NDArray[np.float64]
    time_step: float
    heading: NDArray[np.float64] | None = None

    @property
    def num_robots(self) -> int:
        """N, robots per copy."""
        return int(self.positions.shape[1])

    def measurement(self, copy: int, robot: int) -> Measurement:
        """Robot ``robot`` of copy ``copy`` as a :class:`Measurement` (views of these arrays)."""
        return Measurement(
            time=float(self.time[copy]),
            robot=int(robot),
            num_robots=self.num_robots,
            positions=self.positions[copy, robot],
            visible=self.visible[copy, robot],
            kinds=self.kinds[copy],
            radii=self.radii,
            command=self.command[copy, robot],
            pref_velocity=self.pref_velocity[copy, robot],
            target=self.target[copy, robot],
            max_speed=float(self.max_speed[robot]),
            radius=float(self.radius[robot]),
            time_step=float(self.time_step),
            heading=None if self.heading is None else float(self.heading[copy, robot]),
        )

    @classmethod
    def stack(cls, copies: list[list[Measurement]]) -> BatchMeasurement:
        """The batch of E copies' measurements, ``copies[k][i]`` robot i of copy k (every copy
        lists all N robots in index order; fields copied)."""
        first = copies[0][0]
        return cls(
            time=np.array([c[0].time for c in copies], dtype=np.float64),
            positions=np.array([[m.positions for m in c] for c in copies], dtype=np.float64),
            visible=np.array([[m.visible for m in c] for c in copies], dtype=np.bool_),
            kinds=np.array([c[0].kinds for c in copies], dtype=np.int64),
            radii=np.array(first.radii, dtype=np.float64),
            command=np.array([[m.command for m in c] for c in copies], dtype=np.float64),
            pref_velocity=np.array(
                [[m.pref_velocity for m in c] for c in copies], dtype=np.float64
            ),
            target=np.array([[m.target for m in c] for c in copies], dtype=np.float64),
            max_speed=np.array([m.max_speed for m in copies[0]], dtype=np.float64),
            radius=np.array([m.radius for m in copies[0]], dtype=np.float64),
            time_step=float(first.time_step),
            heading=(
                None
                if first.heading is None
                else np.array([[m.heading for m in c] for c in copies], dtype=np.float64)
            ),
        )


def build_observations(
    *,
    measured: NDArray[np.float64],
    previous: NDArray[np.float64],
    visible: NDArray[np.bool_],
    previous_visible: NDArray[np.bool_],
    kinds: NDArray[np.int64],
    radii: NDArray[np.float64],
    targets: NDArray[np.float64],
    prefs: NDArray[np.float64],
    history: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    static_map: StaticMap,
    k_nearest: int,
    k_static: int,
    entities: NDArray[np.int64] | None = None,
    previous_entities: NDArray[np.int64] | None = None,
    headings: NDArray[np.float64] | None = None,
) -> NDArray[np.float32]:
    """(N, D) observations of every robot (layout in the module docstring); every argument
    is given by name.

    Args:
        measured: (N, E, 2) this step's measurements; previous: the last step's. Bounded
            measurements: (N, S, 2), with ``entities`` and ``previous_entities`` (N, S) the
            entity of each slot (-1 empty; see :func:`orca_env.world.sensing.measure_nearest`).
        visible, previous_visible: (N, E) for both (N, S) when bounded.
        kinds, radii: (E,).
        targets, prefs: (N, 2) from the task on the measured own positions.
        history: (N, H, 2) commands, newest first.
        max_speed: (N,).
        static_map: the static edges (the map is known exactly).
        headings: (N,) rad, the heading columns' source; None: no heading columns.
    """
    n = measured.shape[0]
    h = history.shape[1]
    if entities is None:
        own = measured.diagonal(axis1=0, axis2=1).T  # (N, 2): observer i's entity i
    else:
        own = measured[np.arange(n), own_slots(entities)]
    out = np.zeros((n, observation_size(k_nearest, k_static, h, headings is not None)))
    if headings is not None:
        fill_heading(out, headings)
    _fill_own_fields(targets, own, prefs, history, max_speed, radii, out)
    entity_offset = 6 + 2 * h
    if entities is not None:
        assert previous_entities is not None
        fill_neighbor_observations_sparse(
            measured,
            entities,
            previous,
            previous_entities,
            kinds,
            radii,
            static_map.starts,
            static_map.ends,
            k_nearest,
            k_static,
            entity_offset,
            entity_offset + ENTITY_FIELDS * k_nearest,
            out,
        )
        return out.astype(np.float32)
    fill_neighbor_observations(
        measured,
        previous,
        visible,
        previous_visible,
        kinds,
        radii,
        static_map.starts,
        static_map.ends,
        k_nearest,
        k_static,
        entity_offset,
        entity_offset + ENTITY_FIELDS * k_nearest,
        out,
    )
    return out.astype(np.float32)


@compiled_leaf
def _fill_own_fields(
    targets: np.ndarray,
    own: np.ndarray,
    prefs: np.ndarray,
    history: np.ndarray,
    max_speed: np.ndarray,
    radii: np.ndarray,
    out: np.ndarray,
) -> None:
    """The own fields of the (N, D) observations ``out`` (the layout's first 6 + 2H columns):
    target minus own position, preferred velocity, the (N, H, 2) ``history``, max speed and
    radius (the first N of the (E,) ``radii``)."""
    h = history.shape[1]
    for i in range(out.shape[0]):
        out[i, 0] = targets[i, 0] - own[i, 0]
        out[i, 1] = targets[i, 1] - own[i, 1]
        out[i, 2] = prefs[i, 0]
        out[i, 3] = prefs[i, 1]
        for k in range(h):
            out[i, 4 + 2 * k] = history[i, k, 0]
            out[i, 5 + 2 * k] = history[i, k, 1]
        out[i, 4 + 2 * h] = max_speed[i]
        out[i, 5 + 2 * h] = radii[i]


@compiled_leaf
def push_history(history: np.ndarray, commands: np.ndarray) -> None:
    """Odometry in place: each robot's (H, 2) commands of ``history`` (R, H, 2) move one slot
    back (the oldest drops out) and the (R, 2) ``commands`` become the newest."""
    for i in range(history.shape[0]):
        for k in range(history.shape[1] - 1, 0, -1):
            history[i, k, 0] = history[i, k - 1, 0]
            history[i, k, 1] = history[i, k - 1, 1]
        if history.shape[1] > 0:
            history[i, 0, 0] = commands[i, 0]
            history[i, 0, 1] = commands[i, 1]


def own_slots(entities: NDArray[np.int64]) -> NDArray[np.int64]:
    """(N,) the slot of each robot itself in bounded measurements' (N, S) ``entities``."""
    n = entities.shape[0]
    return np.argmax(entities == np.arange(n)[:, None], axis=1)
