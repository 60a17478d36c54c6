"""``orca_oracle``: ORCA on the TRUE state. The upper bound of the ORCA family, NOT a fair entry.

It reads ``context.world`` (true positions and velocities of the robots and the dynamic
obstacles, the task state) and so sees through the measurement noise that every other policy
faces; report it only as the ceiling, never ranked with the others. ``needs_true_state`` is
True, so :func:`baselines.base.context_of` hands it the world.

One solver call per step for all robots: true positions, true velocities (the robots' executed
ones, the obstacles' last-step ones), preferred velocities from the task on the true positions,
the scene's ORCA parameters, share 0.5 against robots and full responsibility (1.0, the
paper's Eq. 5) against dynamic obstacles.

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from baselines.perturbation import PERTURBATION_ANGLE, draw_angles, rotate
from orca_env.core.solver import solve
from orca_env.scenes import tasks


class OrcaOraclePolicy:
    """ORCA with full responsibility on the true state: the upper bound, not a fair entry.

    Args:
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
    """

    name: ClassVar[str] = "orca_oracle"
    needs_true_state: ClassVar[bool] = True

    def __init__(self, perturbation: float = PERTURBATION_ANGLE) -> None:
        if not np.isfinite(perturbation) or perturbation < 0:
            raise ValueError(f"perturbation must be a finite angle >= 0 (rad), got {perturbation}")
        self.perturbation = float(perturbation)
        self.world: Any = None

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Start an episode; ``context.world`` must be the true state (a World)."""
        if context.world is None:
            raise ValueError("orca_oracle needs the true state: PolicyContext.world is None")
        self.context = context
        self.world = context.world
        self.rng = np.random.default_rng(seed)

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """One (2,) command (m/s) per agent in ``observations`` (agent names ``robot_i``)."""
        if self.world is None:
            raise RuntimeError("orca_oracle: call reset(context, seed) before act()")
        world, scene = self.world, self.context.scene
        n = world.num_robots
        pref = tasks.preferred_velocities(
            scene.task,
            world.task_state,
            world.positions,
            world.max_speed,
            world.starts,
            world.goals,
        )
        pref = rotate(pref, draw_angles(self.rng, n, self.perturbation))
        out = solve(world.orca_inputs(pref, dynamic_share=1.0))
        index = {name: i for i, name in enumerate(self.context.entity_names[:n])}
        commands = {}
        for agent in observations:
            if agent not in index:
                raise ValueError(f"orca_oracle: unknown agent {agent!r}")
            commands[agent] = out[index[agent]].copy()
        return commands
