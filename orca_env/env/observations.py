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

Each of the K entity slots (other robots and dynamic obstacles, nearest first by measured
distance) holds: relative position now (2), relative position one step earlier (2), kind
(0 robot, 1 dynamic obstacle), radius, mask (1 present, 0 empty slot).
All entity positions are noisy measurements (no true state). Empty slots are zeros with mask 0.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

ENTITY_FIELDS = 7
STATIC_FIELDS = 3
KIND_ROBOT, KIND_DYNAMIC = 0, 1


def observation_size(k_nearest: int, k_static: int, history: int) -> int:
    """Length of one robot's observation vector."""
    return 6 + 2 * history + ENTITY_FIELDS * k_nearest + STATIC_FIELDS * k_static


class Measurement(NamedTuple):
    """What robot ``robot`` measured this step: the input of the scripted baselines.

    A NamedTuple, so PettingZoo's and Gymnasium's equality checks compare it field by field.

    Entity ``e`` is robot ``e`` for ``e < num_robots``, else dynamic obstacle
    ``e - num_robots``; entity ``robot`` is the robot itself.

    Attributes:
        time: s since reset.
        robot: this robot's entity index.
        num_robots: N.
        positions: (E, 2) measured positions, m (zeros where not visible: check ``visible``).
        visible: (E,) bool.
        kinds: (E,) int, 0 robot, 1 dynamic obstacle.
        radii: (E,) m (known sizes).
        command: (2,) m/s, this robot's last command (odometry).
        pref_velocity: (2,) m/s, what the task asks for now.
        target: (2,) m, the point the task heads for now.
        max_speed: m/s.
        radius: m.
        time_step: s.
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

    @property
    def own_position(self) -> NDArray[np.float64]:
        """(2,) m, the robot's measured own position."""
        return self.positions[self.robot]


def build_observations(
    measured: NDArray[np.float64],
    previous: NDArray[np.float64],
    visible: NDArray[np.bool_],
    kinds: NDArray[np.int64],
    radii: NDArray[np.float64],
    targets: NDArray[np.float64],
    prefs: NDArray[np.float64],
    history: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    static_closest: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    k_nearest: int,
    k_static: int,
) -> NDArray[np.float32]:
    """(N, D) observations of every robot (layout in the module docstring).

    Args:
        measured: (N, E, 2) this step's measurements; previous: the last step's.
        visible: (N, E).
        kinds, radii: (E,).
        targets, prefs: (N, 2) from the task on the measured own positions.
        history: (N, H, 2) commands, newest first.
        max_speed: (N,).
        static_closest: (distances (N, S), closest points (N, S, 2)) from the measured own
            positions to every static edge, or None when there are none.
    """
    n, e, _ = measured.shape
    idx = np.arange(n)
    own = measured[idx, idx]
    rel = measured - own[:, None, :]
    rel_prev = previous - previous[idx, idx][:, None, :]
    finite_rel = np.nan_to_num(rel)
    dist = np.where(visible, np.einsum("nek,nek->ne", finite_rel, finite_rel), np.inf)
    dist[idx, idx] = np.inf
    k = min(k_nearest, e - 1)
    parts = [
        targets - own,
        prefs,
        history.reshape(n, -1),
        max_speed[:, None],
        radii[:n, None],
    ]
    entities = np.zeros((n, k_nearest, ENTITY_FIELDS))
    if k > 0:
        order = np.argsort(dist, axis=1, kind="stable")[:, :k]
        present = np.isfinite(np.take_along_axis(dist, order, axis=1))
        entities[:, :k, 0:2] = np.take_along_axis(rel, order[..., None], axis=1)
        entities[:, :k, 2:4] = np.take_along_axis(rel_prev, order[..., None], axis=1)
        entities[:, :k, 4] = kinds[order]
        entities[:, :k, 5] = radii[order]
        entities[:, :k, 6] = 1.0
        entities[:, :k][~present] = 0.0
    parts.append(np.nan_to_num(entities, nan=0.0).reshape(n, -1))
    static = np.zeros((n, k_static, STATIC_FIELDS))
    if static_closest is not None and k_static > 0:
        sdist, spoints = static_closest
        s = min(k_static, sdist.shape[1])
        order = np.argsort(sdist, axis=1, kind="stable")[:, :s]
        static[:, :s, 0:2] = np.take_along_axis(spoints, order[..., None], axis=1) - own[:, None]
        static[:, :s, 2] = 1.0
    parts.append(static.reshape(n, -1))
    return np.concatenate(parts, axis=1).astype(np.float32)
