"""Run RVO2 2.0.3 (through the ``pyrvo`` binding) on the same inputs as :func:`orca_velocities`.

pyrvo is a test and benchmark dependency only (``pip install --no-deps pyrvo==0.4.3``; it declares
ir-sim, which it does not need). Known quirks handled here: ``clear_agents()`` leaves ghost
neighbours in the k-d tree, so a fresh simulator is built per state, and agents are added only
after ``set_agent_defaults`` (before it, ``add_agent`` silently adds nothing).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def import_pyrvo() -> Any:
    """The pyrvo module, or an ImportError that says how to install it."""
    try:
        import pyrvo
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "pyrvo is needed for the RVO2 reference: pip install --no-deps pyrvo==0.4.3"
        ) from exc
    return pyrvo


def make_simulator(
    positions: ArrayLike,
    velocities: ArrayLike,
    *,
    radius: ArrayLike,
    max_speed: ArrayLike,
    time_step: float,
    neighbor_dist: float,
    max_neighbors: int,
    time_horizon: float,
    time_horizon_obst: float,
    obstacles: Sequence[ArrayLike] = (),
) -> Any:
    """A fresh ``pyrvo.RVOSimulator`` holding this state (RVO2 stores it in float32)."""
    pyrvo = import_pyrvo()
    pos = np.asarray(positions, dtype=np.float64)
    vel = np.asarray(velocities, dtype=np.float64)
    n = pos.shape[0]
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    speeds = np.broadcast_to(np.asarray(max_speed, dtype=np.float64), (n,))
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(float(time_step))
    sim.set_agent_defaults(
        float(neighbor_dist),
        int(max_neighbors),
        float(time_horizon),
        float(time_horizon_obst),
        1.0,
        1.0,
    )
    for i in range(n):
        sim.add_agent(
            (float(pos[i, 0]), float(pos[i, 1])),
            float(neighbor_dist),
            int(max_neighbors),
            float(time_horizon),
            float(time_horizon_obst),
            float(radii[i]),
            float(speeds[i]),
            (float(vel[i, 0]), float(vel[i, 1])),
        )
    for poly in obstacles:
        sim.add_obstacle([(float(x), float(y)) for x, y in np.asarray(poly, dtype=np.float64)])
    if len(obstacles):
        sim.process_obstacles()
    return sim


def set_pref_velocities(sim: Any, pref_velocities: ArrayLike) -> None:
    """Hand every agent its preferred velocity (m/s)."""
    for i, (x, y) in enumerate(np.asarray(pref_velocities, dtype=np.float64)):
        sim.set_agent_pref_velocity(i, (float(x), float(y)))


def velocities_of(sim: Any) -> NDArray[np.float64]:
    """(N, 2) current velocities."""
    return np.array(
        [sim.get_agent_velocity(i).to_tuple() for i in range(sim.get_num_agents())], dtype=float
    ).reshape(-1, 2)


def positions_of(sim: Any) -> NDArray[np.float64]:
    """(N, 2) current positions."""
    return np.array(
        [sim.get_agent_position(i).to_tuple() for i in range(sim.get_num_agents())], dtype=float
    ).reshape(-1, 2)


def pyrvo_velocities(
    positions: ArrayLike,
    velocities: ArrayLike,
    pref_velocities: ArrayLike,
    **params: Any,
) -> NDArray[np.float64]:
    """RVO2's new velocities for one state: a fresh simulator, one ``do_step``, read back."""
    sim = make_simulator(positions, velocities, **params)
    set_pref_velocities(sim, pref_velocities)
    sim.do_step()
    return velocities_of(sim)
