"""Map-style coordinates: polygons and solver results do not depend on where the origin is.

A fuzzing pass found 46 of 50 counter-clockwise 1 cm polygons at (4e6, 4e6) m rejected as
clockwise (the signed area from absolute coordinates cancelled catastrophically). The checks now
work relative to a vertex; these seeded cases pin that down, and check that translating a whole
scene to such coordinates leaves the solver's velocities unchanged (to 1e-6 m/s).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from core_helpers import DENT, random_state, solve

import orca_env
from orca_env.core.obstacles import validate_polygon


def star_polygon(rng: np.random.Generator, centre: np.ndarray, size: float) -> np.ndarray:
    """A random simple counter-clockwise polygon (3-8 vertices) of about ``size`` m."""
    k = int(rng.integers(3, 9))
    gaps = rng.uniform(0.3, 1.0, k)
    angles = np.cumsum(gaps / gaps.sum() * 2 * np.pi) + rng.uniform(0, 2 * np.pi)
    radii = size * rng.uniform(0.5, 1.0, k)
    return centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


@pytest.mark.parametrize(
    ("where", "size"),
    [(4e6, 0.01), (-4e6, 0.01), (5e5, 0.01), (1e5, 0.001), (9.9e6, 0.05), (0.0, 1e-4)],
)
def test_orientation_far_from_the_origin(where: float, size: float) -> None:
    """50 CCW polygons accepted and their reversals rejected as clockwise, at any offset."""
    rng = np.random.default_rng(int(abs(where)) + int(1 / size))
    for _ in range(50):
        centre = np.array([where, -0.5 * where]) + rng.uniform(-100, 100, 2)
        poly = star_polygon(rng, centre, size)
        np.testing.assert_array_equal(validate_polygon(poly), poly)
        with pytest.raises(ValueError, match="clockwise"):
            validate_polygon(poly[::-1])
    # RVO2's vertex convexity comes out right there too.
    square = np.array([[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]]) + where
    assert orca_env.prepare_obstacles([square]).convex.all()
    dent = DENT * size + where
    convex = orca_env.prepare_obstacles([dent]).convex[:5]  # the input vertices (then splits)
    assert convex.tolist() == [True, True, True, False, True]


@pytest.mark.parametrize(
    ("polygon", "reason"),
    [
        ([[0.0, 0.0], [0.01, 0.01], [0.01, 0.0], [0.0, 0.01]], "self-intersecting"),
        ([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]], "zero area"),
        ([[0.0, 0.0], [0.0, 0.01], [0.01, 0.0]], "clockwise"),
    ],
)
def test_other_checks_far_from_the_origin(polygon: list, reason: str) -> None:
    """Self-intersection, collinearity and orientation at (4e6, 4e6) m as at the origin."""
    far = np.asarray(polygon) + 4e6
    with pytest.raises(ValueError, match=re.escape(reason)):
        validate_polygon(far)


@pytest.mark.parametrize("offset", [(4e6, -4e6), (-9.9e6, 5e5)])
def test_solver_is_translation_invariant(offset: tuple[float, float]) -> None:
    """Agents and obstacles moved to map coordinates: the same velocities (to 1e-6 m/s)."""
    shift = np.asarray(offset)
    for seed in range(12):
        state = random_state(seed, 12)
        moved = state | {
            "positions": state["positions"] + shift,
            "obstacles": [p + shift for p in state["obstacles"]],
        }
        np.testing.assert_allclose(solve(moved), solve(state), atol=1e-6)
