"""``hard_noncooperative``: linear program 3 keeps the lines against non-cooperative agents hard.

RVO2 (the default) relaxes every agent line when the half-planes are infeasible; with the flag
the lines against neighbours that will not yield are kept like obstacle lines.
"""

from __future__ import annotations

import numpy as np
import pytest

from orca_env import orca_velocities
from orca_env.core.linear_programs import linear_program2
from orca_env.core.solver import orca_lines, validate_inputs

PARAMS = dict(
    radius=0.3,
    max_speed=1.0,
    time_step=0.1,
    neighbor_dist=5.0,
    max_neighbors=10,
    time_horizon=2.0,
    time_horizon_obst=2.0,
)


def crowd(seed: int, n: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A dense random crowd closing in on its centre, with random non-cooperative members."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1.2, 1.2, (n, 2))
    velocities = -positions / np.maximum(np.linalg.norm(positions, axis=1, keepdims=True), 1e-9)
    pref = velocities + rng.normal(0.0, 0.2, (n, 2))
    cooperative = rng.random(n) < 0.6
    return positions, velocities, pref, cooperative


def violation(lines: np.ndarray, v: np.ndarray) -> np.ndarray:
    """How far ``v`` lies on the forbidden side of each line (<= 0: satisfied), m/s."""
    return lines[:, 2] * (lines[:, 1] - v[1]) - lines[:, 3] * (lines[:, 0] - v[0])


@pytest.mark.parametrize("seed", range(40))
def test_hard_lines_hold_whenever_they_can(seed: int) -> None:
    positions, velocities, pref, coop = crowd(seed)
    out = orca_velocities(
        positions, velocities, pref, cooperative=coop, hard_noncooperative=True, **PARAMS
    )
    inputs = validate_inputs(
        positions, velocities, pref, cooperative=coop, hard_noncooperative=True, **PARAMS
    )
    for i in range(len(positions)):
        lines, num_hard, neighbors = orca_lines(i, inputs)
        assert all(not coop[j] for j in neighbors[:num_hard])
        assert all(coop[j] for j in neighbors[num_hard:])
        feasible, _, _ = linear_program2(lines[:num_hard], num_hard, 1.0, 0.0, 0.0, False)
        if feasible == num_hard:  # the hard lines alone admit a velocity: the result keeps them
            assert violation(lines[:num_hard], out[i]).max(initial=0.0) <= 1e-6
        assert np.hypot(*out[i]) <= 1.0 + 1e-12


def test_some_crowd_differs_from_rvo2s_relaxation() -> None:
    """Somewhere in these crowds RVO2's LP 3 breaks a non-cooperative line and the flag not."""
    broken_by_rvo2 = 0
    for seed in range(40):
        positions, velocities, pref, coop = crowd(seed)
        rvo2 = orca_velocities(positions, velocities, pref, cooperative=coop, **PARAMS)
        inputs = validate_inputs(
            positions, velocities, pref, cooperative=coop, hard_noncooperative=True, **PARAMS
        )
        for i in range(len(positions)):
            lines, num_hard, _ = orca_lines(i, inputs)
            if num_hard and violation(lines[:num_hard], rvo2[i]).max() > 1e-3:
                broken_by_rvo2 += 1
    assert broken_by_rvo2 > 0


@pytest.mark.parametrize("seed", range(10))
def test_without_non_cooperative_agents_the_flag_changes_nothing(seed: int) -> None:
    positions, velocities, pref, _ = crowd(seed)
    plain = orca_velocities(positions, velocities, pref, **PARAMS)
    flagged = orca_velocities(positions, velocities, pref, hard_noncooperative=True, **PARAMS)
    np.testing.assert_array_equal(plain, flagged)


def test_flag_must_be_a_bool() -> None:
    positions, velocities, pref, _ = crowd(0)
    with pytest.raises(ValueError, match="hard_noncooperative"):
        orca_velocities(positions, velocities, pref, hard_noncooperative="yes", **PARAMS)
