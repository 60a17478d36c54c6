"""``orca`` on bounded measurements (the scene's ``sensing_neighbors``): the same policy on
S-slot views instead of E-entity ones.

The semantics are :mod:`baselines.orca`'s: the policy's ``dynamic_share`` against dynamic
obstacles (0.5 by default, the instance's value of the option), 0.5 against robots (parked
robots with full responsibility, at rest), positions as measured, the other entities'
velocities the finite difference of this robot's consecutive measurements of the same entity
(matched by entity index; zero when the entity was not measured by this robot in the last
step, or the robot did not act then), its own velocity its last command, the seeded turn of
each preferred velocity (the same draws). Each robot keeps one track per slot (N x S, not
N x E), and every robot's view is solved in one :func:`~orca_env.core.solver.solve_views` call
over (A, S) arrays. With K >= E - 1 and every entity in range the views hold every entity in
index order, as the dense views do, and the commands are the dense policy's bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from baselines.helpers import measurements_of
from baselines.orca_common import MeasuredOrcaPolicy, orca_commands
from baselines.perturbation import draw_angles, rotate


@njit(cache=True)
def _slot_velocities(
    robots: np.ndarray,
    positions: np.ndarray,
    entities: np.ndarray,
    last_positions: np.ndarray,
    last_entities: np.ndarray,
    acted: np.ndarray,
    dt: float,
) -> np.ndarray:
    """(A, S, 2) finite differences of each slot against the same entity in the robot's last
    slots (both sorted by index, -1 last), zero where there is none; the last slots and
    ``acted`` (N,) bool are then replaced by this step's."""
    views, slots = entities.shape
    velocities = np.zeros((views, slots, 2))
    for a in range(views):
        i = robots[a]
        if not acted[i]:
            continue
        q = 0
        for s in range(slots):
            j = entities[a, s]
            if j < 0:
                break
            while q < slots and 0 <= last_entities[i, q] < j:
                q += 1
            if q < slots and last_entities[i, q] == j:
                velocities[a, s, 0] = (positions[a, s, 0] - last_positions[i, q, 0]) / dt
                velocities[a, s, 1] = (positions[a, s, 1] - last_positions[i, q, 1]) / dt
    acted[:] = False
    for a in range(views):
        i = robots[a]
        acted[i] = True
        last_entities[i] = entities[a]
        last_positions[i] = positions[a]
    return velocities


class SlotTracks:
    """Finite-difference tracks of bounded measurements: each robot's last measured slots.

    Args:
        num_robots: N.
        num_slots: S = K + 1.
        dt: s between two calls of :meth:`step`.
    """

    def __init__(self, num_robots: int, num_slots: int, dt: float) -> None:
        self.dt = float(dt)
        self.positions = np.zeros((num_robots, num_slots, 2))
        self.entities = np.full((num_robots, num_slots), -1, dtype=np.int64)
        self.acted = np.zeros(num_robots, dtype=np.bool_)

    def reset(self) -> None:
        """Forget every track."""
        self.acted[...] = False

    def step(
        self,
        robots: NDArray[np.int64],
        positions: NDArray[np.float64],
        entities: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """(A, S, 2) m/s velocities of this step's measurements of the A robots ``robots``:
        ``positions`` (A, S, 2) m, ``entities`` (A, S) (sorted by index, -1 empty). Zero where
        the robot did not measure that entity in the last step (or did not act then); the
        robots not in ``robots`` lose their tracks (as :class:`~baselines.filters.FiniteDifference`
        drops tracks not measured)."""
        velocities: NDArray[np.float64] = _slot_velocities(
            robots, positions, entities, self.positions, self.entities, self.acted, self.dt
        )
        return velocities


def act_bounded(
    policy: MeasuredOrcaPolicy,
    tracks: SlotTracks,
    observations: dict[str, NDArray[np.float32]],
    infos: dict[str, dict],
) -> dict[str, NDArray[np.float64]]:
    """One ORCA command (2,) m/s per agent in ``observations`` from its bounded measurement,
    for ``policy`` (its ``dynamic_share`` option, ``margin``, perturbation generator and
    obstacles)."""
    if policy.context is None:
        raise RuntimeError(f"{policy.name}: call reset(context, seed) before act()")
    agents = list(observations)
    try:
        measurements = [infos[agent]["measurement"] for agent in agents]
    except (KeyError, TypeError):
        measurements_of(observations, infos)  # raises, naming the agent
        raise
    angles = draw_angles(policy.rng, policy.num_robots, policy.perturbation)
    if not measurements:
        tracks.reset()
        return {}
    if measurements[0].entities is None:
        raise ValueError(f"{policy.name}: expected bounded measurements (sensing_neighbors)")
    step_rows = policy.context.step_rows
    rows = step_rows.rows_of(measurements) if step_rows is not None else None
    if rows is not None and rows.entities is not None:  # the env's arrays (read only)
        robots, positions, entities = rows.robots, rows.positions, rows.entities
        pref_rows, command_rows, max_speeds = rows.pref_velocity, rows.command, rows.max_speed
    else:
        robots = np.array([m.robot for m in measurements], dtype=np.int64)
        positions = np.array([m.positions for m in measurements], dtype=np.float64)
        entities = np.array([m.entities for m in measurements], dtype=np.int64)
        pref_rows = np.array([m.pref_velocity for m in measurements])
        command_rows = np.array([m.command for m in measurements], dtype=np.float64)
        max_speeds = np.array([m.max_speed for m in measurements], dtype=np.float64)
    visible = entities >= 0
    first = measurements[0]
    if rows is not None or all(
        m.kinds is first.kinds and m.radii is first.radii for m in measurements
    ):
        # The env's: one (E,) table of each for every robot; one gather.
        slot = np.maximum(entities, 0)
        kinds = np.where(visible, np.asarray(first.kinds)[slot], 0)
        radii = np.where(visible, np.asarray(first.radii, dtype=np.float64)[slot], 0.0)
    else:
        kinds = np.array([np.where(m.entities >= 0, m.kinds[m.entities], 0) for m in measurements])
        radii = np.array(
            [np.where(m.entities >= 0, m.radii[m.entities], 0.0) for m in measurements]
        )
    views = np.arange(robots.size)
    own = np.argmax(entities == robots[:, None], axis=1)
    velocities = tracks.step(robots, positions, entities)
    radii[views, own] += policy.margin
    prefs = rotate(pref_rows, angles[robots])
    commands = orca_commands(
        own,
        positions,
        velocities,
        visible,
        radii,
        kinds,
        command_rows,
        prefs,
        max_speeds,
        policy.dynamic_share,
        policy.context.scene.orca,
        measurements[0].time_step,
        policy.obstacles,
        policy.hard_noncooperative,
    )
    return dict(zip(agents, commands, strict=True))
