"""``orca_oracle``: ORCA on the TRUE state. The upper bound of the ORCA family, NOT a fair entry.

It reads ``context.world`` (true positions and velocities of the robots and the dynamic
obstacles, the task state) and so sees through the measurement noise that every other policy
faces; report it only as the ceiling, never ranked with the others. ``needs_true_state`` is
True, so :func:`baselines.base.context_of` hands it the world.

One solver call per step for all robots: true positions, true velocities (the robots' executed
ones), preferred velocities from the task on the true positions, the scene's ORCA parameters,
share 0.5 against robots and full responsibility (1.0, the paper's Eq. 5) against dynamic
obstacles and parked robots. What makes it an upper bound rather than one more ORCA variant:

* ``preview`` (default True): the dynamic obstacles enter with the velocity they will have
  after this step (their scripted motion is part of the true state), not the last one. A
  constant-velocity prediction from the last step fails in the one step where an obstacle
  reverses or reflects beside a robot; told the next velocity, ORCA reacts in that step.
* ``hard_noncooperative`` (default True): when the half-planes are infeasible, linear program 3
  keeps the lines against dynamic obstacles and parked robots hard, as it keeps static edges,
  instead of relaxing them like the lines against robots that will yield.
* ``margin`` (m, default ``ORACLE_MARGIN`` = 5 mm) is added to every robot's radius in the
  solver, as the measured-state ORCA policies can add one: when the half-planes are infeasible
  in a crush (scene2's aisle mouth, random), linear program 3 relaxes the lines against robots,
  and without a margin that let true-state robots overlap by up to 6 mm (LEADERBOARD.md).

Symmetry breaking: each preferred velocity is turned by a random angle of at most
``perturbation`` rad (default 0.05), drawn per robot and step from the generator seeded in
``reset`` (see :mod:`baselines.perturbation`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from baselines.nonholonomic import NhPlan, check_kinematics, nh_plan
from baselines.perturbation import PERTURBATION_ANGLE, draw_angles, rotate
from orca_env.core.solver import SolverInputs, solve
from orca_env.scenes import tasks

ORACLE_MARGIN = 0.005
"""m: the oracle's default margin on its own radius (see the module docstring)."""


class OrcaOraclePolicy:
    """ORCA with full responsibility on the true state: the upper bound, not a fair entry.

    Args:
        perturbation: rad, symmetry-breaking turn of the preferred velocity (0: off).
        margin: m added to every robot's radius in the solver (default ``ORACLE_MARGIN``).
        preview: give ORCA the dynamic obstacles' next velocities (True) or their last ones.
        hard_noncooperative: keep lines against non-cooperative entities hard in LP 3.
        kinematics: ``holonomic`` (default) or ``nh``: NH-ORCA for differential-drive robots
            (:mod:`baselines.nonholonomic`; the robots' own velocities are their last
            holonomic commands, as the paper has them).
        epsilon: m, NH-ORCA's tracking error bound (None: half the robot's radius).
    """

    name: ClassVar[str] = "orca_oracle"
    needs_true_state: ClassVar[bool] = True

    def __init__(
        self,
        perturbation: float = PERTURBATION_ANGLE,
        margin: float = ORACLE_MARGIN,
        preview: bool = True,
        hard_noncooperative: bool = True,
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
        self.preview = bool(preview)
        self.hard_noncooperative = bool(hard_noncooperative)
        self.world: Any = None
        self.nh: NhPlan | None = None

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Start an episode; ``context.world`` must be the true state (a World)."""
        if context.world is None:
            raise ValueError("orca_oracle needs the true state: PolicyContext.world is None")
        self.context = context
        self.world = context.world
        self.rng = np.random.default_rng(seed)
        self.nh = nh_plan(context.scene, self.kinematics, self.epsilon, self.name)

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
        upcoming = world.next_dynamic_velocities() if self.preview else None
        inputs = world.orca_inputs(pref, dynamic_share=1.0, dynamic_velocities=upcoming)
        radius = inputs.radius.copy()
        radius[:n] += self.margin
        inputs = inputs._replace(radius=radius, hard_noncooperative=self.hard_noncooperative)
        if self.nh is not None:
            inputs = oracle_nh_inputs(self.nh, inputs, world.commands, world.headings, n)
        out = solve(inputs)[:n]
        if self.nh is not None:
            out = self.nh.commands(
                out, world.headings, world.max_speed, world.positions, world.radius + self.margin
            )
        index = {name: i for i, name in enumerate(self.context.entity_names[:n])}
        commands = {}
        for agent in observations:
            if agent not in index:
                raise ValueError(f"orca_oracle: unknown agent {agent!r}")
            commands[agent] = out[index[agent]].copy()
        return commands


def oracle_nh_inputs(
    nh: NhPlan,
    inputs: SolverInputs,
    commands: NDArray[np.float64],
    headings: NDArray[np.float64],
    n: int,
) -> SolverInputs:
    """The oracle's solver inputs (one world's (E, ...) rows, or (G, E, ...) of G copies) for
    NH-ORCA: the first ``n`` entities' (the robots') radii enlarged by ``epsilon`` (parked
    ones too: on the true state they are robots like the others) and velocities replaced by
    their own velocities from the last ``commands`` ((..., n, 2) m/s), and every entity's
    trackable half-planes (the robots' at their ``headings`` (..., n) rad; the dynamic
    obstacles', whose results are unused, at heading 0)."""
    radius = inputs.radius.copy()
    radius[..., :n] += nh.epsilon
    velocities = inputs.velocities.copy()
    velocities[..., :n, :] = nh.own_velocities(commands, headings)
    all_headings = np.zeros(inputs.radius.shape)
    all_headings[..., :n] = headings
    lines = nh.hard_lines(all_headings.reshape(-1)).reshape(*all_headings.shape, -1, 4)
    return inputs._replace(radius=radius, velocities=velocities, hard_lines=lines)
