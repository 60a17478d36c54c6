"""Layout generators: rings, grids, groups and the per-reset random draw."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from orca_env.core.geometry import polygon_signed_distance
from orca_env.scenes import layouts, load_scene


def pairwise_min(points: np.ndarray) -> float:
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    d[np.diag_indices(len(points))] = np.inf
    return float(d.min())


def test_ring() -> None:
    p = layouts.ring(4, 2.0, (1.0, -1.0), math.pi / 2)
    np.testing.assert_allclose(p, [[1.0, 1.0], [-1.0, -1.0], [1.0, -3.0], [3.0, -1.0]], atol=1e-12)
    q = layouts.ring(12, 2.0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 2.0)
    np.testing.assert_allclose(q[0], [2.0, 0.0])
    cross = q[0, 0] * q[1, 1] - q[0, 1] * q[1, 0]
    assert cross > 0  # counter-clockwise
    with pytest.raises(ValueError, match="radius"):
        layouts.ring(3, 0.0)
    with pytest.raises(ValueError, match="n must be a positive integer"):
        layouts.ring(0, 1.0)


def test_antipodes() -> None:
    p = np.array([[1.0, 2.0], [3.0, 0.5]])
    np.testing.assert_allclose(layouts.antipodes(p, (1.0, 1.0)), [[1.0, 0.0], [-1.0, 1.5]])


def test_grid() -> None:
    g = layouts.grid(2, 3, (0.5, 1.0), (10.0, 0.0))
    assert g.shape == (6, 2)
    np.testing.assert_allclose(g.mean(axis=0), [10.0, 0.0])
    np.testing.assert_allclose(g[:3, 1], -0.5)  # row 0 first, x fastest
    np.testing.assert_allclose(g[:3, 0], [9.5, 10.0, 10.5])


@pytest.mark.parametrize(
    ("total", "parts", "out"), [(12, 2, [6, 6]), (13, 2, [7, 6]), (5, 3, [2, 2, 1]), (1, 2, [1, 0])]
)
def test_split_count(total: int, parts: int, out: list[int]) -> None:
    assert layouts.split_count(total, parts) == out


@pytest.mark.parametrize("n", [1, 4, 6, 7, 20])
def test_group(n: int) -> None:
    spec = layouts.Group(start=(-3.0, 0.0), goal=(3.0, 0.0), spacing=0.4, row_length=6)
    starts, goals = layouts.group(n, spec)
    assert starts.shape == goals.shape == (n, 2)
    rows = math.ceil(n / 6)
    travel = np.linalg.norm(goals - starts, axis=1)
    np.testing.assert_allclose(travel, 6.0 + (rows - 1) * 0.4)
    np.testing.assert_allclose(starts[:, 0].max(), -3.0)  # front row on start
    np.testing.assert_allclose(goals[:, 0].min(), 3.0)  # near goal row on goal
    np.testing.assert_allclose(starts[: min(n, 6), 1].mean(), 0.0, atol=1e-12)  # centred rows
    assert pairwise_min(starts) >= 0.4 - 1e-9 if n > 1 else True


def test_groups_and_errors() -> None:
    a = layouts.Group((-3.0, 0.0), (3.0, 0.0), 0.4, 6)
    b = layouts.Group((0.0, -3.0), (0.0, 3.0), 0.4, 6)
    starts, goals = layouts.groups(12, [a, b])
    assert starts.shape == (12, 2)
    np.testing.assert_allclose(goals[6:, 0], starts[6:, 0])
    with pytest.raises(ValueError, match="at least one group"):
        layouts.groups(3, [])
    with pytest.raises(ValueError, match="start and goal must differ"):
        layouts.group(3, layouts.Group((0.0, 0.0), (0.0, 0.0), 0.4, 2))


def test_scale_area() -> None:
    np.testing.assert_allclose(layouts.scale_area([0, 0, 2, 4], 2.0), [-1, -2, 3, 6])


AREA = np.array([-2.0, -1.0, 3.0, 2.0])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_deterministic_per_seed(seed: int) -> None:
    a = layouts.random_starts_goals(np.random.default_rng(seed), 20, AREA, 0.1, 0.1)
    b = layouts.random_starts_goals(np.random.default_rng(seed), 20, AREA, 0.1, 0.1)
    c = layouts.random_starts_goals(np.random.default_rng(seed + 100), 20, AREA, 0.1, 0.1)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])
    assert not np.allclose(a[0], a[1])


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 40),
    radius=st.floats(0.05, 0.3),
    gap=st.floats(0.0, 0.3),
)
def test_random_non_overlapping_inside(seed: int, n: int, radius: float, gap: float) -> None:
    area = np.array([0.0, 0.0, 6.0, 5.0])
    d = 2 * radius + gap
    assume(n * math.pi * d * d / 4 / ((6.0 - 2 * radius + d) * (5.0 - 2 * radius + d)) < 0.4)
    starts, goals = layouts.random_starts_goals(np.random.default_rng(seed), n, area, radius, gap)
    for p in (starts, goals):
        assert p.shape == (n, 2)
        assert (p >= area[:2] + radius).all() and (p <= area[2:] - radius).all()
        if n > 1:
            assert pairwise_min(p) >= 2 * radius + gap


def test_random_avoids_obstacles() -> None:
    box = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    starts, goals = layouts.random_starts_goals(
        np.random.default_rng(5), 30, [-3.0, -3.0, 3.0, 3.0], 0.1, 0.05, obstacles=[box]
    )
    for p in (starts, goals):
        assert polygon_signed_distance(p, box).min() >= 0.15


@pytest.mark.parametrize(
    ("n", "area", "radius", "gap"),
    [
        (500, [-2.0, -2.0, 2.0, 2.0], 0.1, 0.1),  # denser than any packing
        (2, [0.0, 0.0, 0.1, 5.0], 0.1, 0.0),  # narrower than a robot
    ],
)
def test_random_impossible_density(n: int, area: list[float], radius: float, gap: float) -> None:
    with pytest.raises(ValueError, match="impossible density"):
        layouts.random_starts_goals(np.random.default_rng(0), n, area, radius, gap)


def test_random_budget_exhausted() -> None:
    # 80 % cover is below the hexagonal packing but far beyond what rejection sampling reaches
    n = 90
    side = math.sqrt(n * math.pi * 0.25**2 / 4 / 0.8) - 0.25 + 0.2
    with pytest.raises(ValueError, match="could not place the starts of 90 robots"):
        layouts.random_starts_goals(
            np.random.default_rng(0), n, [0, 0, side, side], 0.1, 0.05, max_attempts=2
        )


@pytest.mark.parametrize(
    "bad", [dict(area=[0.0, 0.0, -1.0, 1.0]), dict(radius=0.0), dict(min_gap=-0.1), dict(n=0)]
)
def test_random_bad_arguments(bad: dict) -> None:
    args = dict(n=3, area=[0.0, 0.0, 2.0, 2.0], radius=0.1, min_gap=0.0) | bad
    with pytest.raises(ValueError):
        layouts.random_starts_goals(np.random.default_rng(0), **args)


def test_random_scene_layout() -> None:
    scene = load_scene("random")
    a = layouts.random_scene_layout(scene, np.random.default_rng(3))
    b = layouts.random_scene_layout(scene, np.random.default_rng(3))
    assert a[0].shape == a[1].shape == (scene.num_robots, 2)
    np.testing.assert_array_equal(a[0], b[0])
    # the stored layout is the seed-0 draw
    c = layouts.random_scene_layout(scene, np.random.default_rng(0))
    np.testing.assert_array_equal(c[0], scene.starts)
    np.testing.assert_array_equal(c[1], scene.task.goals)
    with pytest.raises(ValueError, match="no random layout"):
        layouts.random_scene_layout(load_scene("scene1"), np.random.default_rng(0))
