"""Invalid arguments raise ValueError naming the argument (and, for polygons, obstacles[k])."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

import orca_env

N = 3
GOOD: dict[str, Any] = {
    "positions": np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]),
    "velocities": np.zeros((N, 2)),
    "pref_velocities": np.ones((N, 2)),
    "radius": 0.4,
    "max_speed": 1.0,
    "time_step": 0.1,
    "neighbor_dist": 5.0,
    "max_neighbors": 4,
    "time_horizon": 2.0,
    "time_horizon_obst": 2.0,
    "obstacles": [np.array([[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]])],
    "cooperative": None,
}
STATE = ("positions", "velocities", "pref_velocities")


def call(**changes: Any) -> np.ndarray:
    """orca_velocities on GOOD with some arguments replaced."""
    kwargs = GOOD | changes
    args = [kwargs.pop(name) for name in STATE]
    return orca_env.orca_velocities(*args, **kwargs)


def with_nan(value: float, row: int = 1, col: int = 0) -> np.ndarray:
    """A (N, 2) array of small numbers with ``value`` at one entry."""
    arr = np.full((N, 2), 0.5)
    arr[row, col] = value
    return arr


def test_good_arguments_are_accepted() -> None:
    """The baseline used below is valid (so each failure is caused by the one change)."""
    assert call().shape == (N, 2)
    assert call(cooperative=np.array([True, False, True])).shape == (N, 2)
    assert call(radius=np.full(N, 0.3), max_speed=[1.0, 2.0, 0.0], max_neighbors=np.int64(2)).shape


BAD_STATE = {
    "(N, 3)": np.zeros((N, 3)),
    "(N,)": np.zeros(N),
    "(N, 2, 1)": np.zeros((N, 2, 1)),
    "scalar": 1.0,
    "not numbers": [["a", "b"]] * N,
    "ragged": [[0.0, 0.0], [1.0]],
}


@pytest.mark.parametrize("value", BAD_STATE.values(), ids=BAD_STATE.keys())
@pytest.mark.parametrize("name", STATE)
def test_state_of_wrong_shape(name: str, value: Any) -> None:
    """positions / velocities / pref_velocities of a wrong shape or type."""
    with pytest.raises(ValueError, match=name):
        call(**{name: value})


@pytest.mark.parametrize("rows", [N - 1, N + 1, 0])
@pytest.mark.parametrize("name", ["velocities", "pref_velocities"])
def test_state_with_mismatched_n(name: str, rows: int) -> None:
    """velocities and pref_velocities must have as many rows as positions."""
    with pytest.raises(ValueError, match=name):
        call(**{name: np.zeros((rows, 2))})


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("col", [0, 1])
@pytest.mark.parametrize("name", STATE)
def test_state_not_finite(name: str, col: int, value: float) -> None:
    """NaN or infinite entries in any state array."""
    with pytest.raises(ValueError, match=name):
        call(**{name: with_nan(value, col=col)})


PER_AGENT_BAD = {
    "negative": -0.1,
    "negative entry": [0.5, -0.5, 0.5],
    "nan": np.nan,
    "inf": np.inf,
    "nan entry": [0.5, np.nan, 0.5],
    "too long": np.full(N + 1, 0.5),
    "too short": np.full(N - 1, 0.5),
    "2-D": np.full((N, 1), 0.5),
    "not a number": "fast",
}


@pytest.mark.parametrize("value", PER_AGENT_BAD.values(), ids=PER_AGENT_BAD.keys())
@pytest.mark.parametrize("name", ["radius", "max_speed"])
def test_per_agent_parameter(name: str, value: Any) -> None:
    """radius and max_speed: scalar or (N,), finite and >= 0."""
    with pytest.raises(ValueError, match=name):
        call(**{name: value})


@pytest.mark.parametrize("value", [0.0, -0.1, -np.inf, np.nan, np.inf, "soon", None])
@pytest.mark.parametrize("name", ["time_step", "time_horizon", "time_horizon_obst"])
def test_times_must_be_positive_and_finite(name: str, value: Any) -> None:
    """Time step and horizons: finite and > 0."""
    with pytest.raises(ValueError, match=name):
        call(**{name: value})


@pytest.mark.parametrize("value", [-1e-9, -5.0, np.nan, np.inf, "far"])
def test_neighbor_dist(value: Any) -> None:
    """neighbor_dist: finite and >= 0 (zero is allowed: no neighbours)."""
    with pytest.raises(ValueError, match="neighbor_dist"):
        call(neighbor_dist=value)
    assert call(neighbor_dist=0.0).shape == (N, 2)


@pytest.mark.parametrize("value", [-1, 2.5, 3.0, True, False, np.float64(2.0), "3", None])
def test_max_neighbors(value: Any) -> None:
    """max_neighbors: a non-negative int (not a float, a bool or a string)."""
    with pytest.raises(ValueError, match="max_neighbors"):
        call(max_neighbors=value)


COOPERATIVE_BAD = {
    "too long": np.ones(N + 1, dtype=bool),
    "too short": np.ones(N - 1, dtype=bool),
    "2-D": np.ones((N, 1), dtype=bool),
    "scalar": np.bool_(True),
    "int": np.ones(N, dtype=int),
    "float": np.ones(N),
    "int list": [1, 0, 1],
}


@pytest.mark.parametrize("value", COOPERATIVE_BAD.values(), ids=COOPERATIVE_BAD.keys())
def test_cooperative(value: Any) -> None:
    """cooperative: a bool array of shape (N,)."""
    with pytest.raises(ValueError, match="cooperative"):
        call(cooperative=value)


GOOD_POLYGON = np.array([[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]])
BAD_POLYGONS = {
    "one vertex": ([[0.0, 0.0]], "at least 2"),
    "no vertex": (np.zeros((0, 2)), "at least 2"),
    "(K, 3)": ([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "shape"),
    "flat list": ([0.0, 1.0, 2.0], "shape"),
    "nan": ([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]], "NaN"),
    "inf": ([[0.0, 0.0], [1.0, 0.0], [np.inf, 1.0]], "NaN or infinite"),
    "clockwise triangle": ([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]], "clockwise"),
    "clockwise square": ([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]], "clockwise"),
    "bow-tie": ([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]], "self-intersecting"),
    # Zero signed area: rejected (the message speaks of collinear vertices, which it is not).
    "symmetric bow-tie": ([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]], ""),
    "pentagram": (
        [[np.cos(a), np.sin(a)] for a in np.linspace(0, 4 * np.pi, 5, endpoint=False)],
        "self-intersecting",
    ),
    "collinear triangle": ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "zero area"),
    "collinear square": ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], "zero area"),
    "repeated vertex": ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]], "same point"),
    "closed ring (last = first)": ([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], "same point"),
    "degenerate segment": ([[1.0, 2.0], [1.0, 2.0]], "same point"),
    "not numbers": ([["a", "b"], ["c", "d"]], "numbers"),
}


@pytest.mark.parametrize("position", [0, 1, 2])
@pytest.mark.parametrize(("polygon", "reason"), BAD_POLYGONS.values(), ids=BAD_POLYGONS.keys())
def test_bad_polygon(polygon: Any, reason: str, position: int) -> None:
    """An invalid polygon is named obstacles[k], with what is wrong with it."""
    obstacles = [GOOD_POLYGON + 10.0 * i for i in range(3)]
    obstacles[position] = polygon
    pattern = re.escape(f"obstacles[{position}]") + ".*" + re.escape(reason)
    with pytest.raises(ValueError, match=pattern):
        call(obstacles=obstacles)
    with pytest.raises(ValueError, match=pattern):
        orca_env.prepare_obstacles(obstacles)


@pytest.mark.parametrize("polygon", [GOOD_POLYGON, np.array([[0.0, 0.0], [1.0, 0.0]])])
def test_single_array_instead_of_list(polygon: np.ndarray) -> None:
    """A lone (K, 2) array is refused: it is ambiguous (K polygons of 2 vertices, or one)."""
    with pytest.raises(ValueError, match="obstacles"):
        call(obstacles=polygon)


@pytest.mark.parametrize("value", [5, 2.5, object()])
def test_obstacles_not_a_sequence(value: Any) -> None:
    """Something that is not a sequence of polygons."""
    with pytest.raises(ValueError, match="obstacles"):
        call(obstacles=value)


@pytest.mark.parametrize(
    "polygon",
    [
        [[0.0, 0.0], [1.0, 0.0]],  # a segment
        [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.5], [0.0, 2.0]],  # concave, CCW
        np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], dtype=np.float32),
    ],
)
def test_valid_polygons_are_accepted(polygon: Any) -> None:
    """Segments, concave CCW polygons and float32 vertices are fine (the checks are not blanket)."""
    assert np.isfinite(call(obstacles=[polygon])).all()


# -- valid ranges, real numbers, max_neighbors cap ----------------------------------------


def with_value(value: float, row: int = 1) -> np.ndarray:
    """The GOOD positions with one coordinate replaced."""
    arr = GOOD["positions"].copy()
    arr[row, 0] = value
    return arr


OUT_OF_RANGE = [
    ("positions", with_value(1.0000001e7)),
    ("positions", with_value(-1.7e308)),
    ("velocities", np.full((N, 2), 1.1e6)),
    ("pref_velocities", np.full((N, 2), -1e300)),
    ("radius", 1.1e6),
    ("radius", [0.1, 1e155, 0.1]),
    ("max_speed", 1e200),
    ("time_step", 1e-300),
    ("time_step", 9.9e-10),
    ("time_horizon", 1.1e9),
    ("time_horizon_obst", 1e170),
]


@pytest.mark.parametrize(("name", "value"), OUT_OF_RANGE)
def test_outside_the_valid_ranges(name: str, value: Any) -> None:
    """Values beyond the documented ranges: ValueError naming the argument (they were a
    ZeroDivisionError, a non-finite velocity or a numpy error naming nothing)."""
    with pytest.raises(ValueError, match=rf"{name} must be"):
        call(**{name: value})


def test_the_edges_of_the_valid_ranges_solve() -> None:
    """At the bounds the result is finite and inside the disc (with an obstacle in range)."""
    positions = np.array([[1e7, -1e7], [1e7 - 0.5, -1e7], [1e7, -1e7 + 0.7]])
    edges = {
        "positions": positions,
        "velocities": np.full((N, 2), -1e6),
        "pref_velocities": np.full((N, 2), 1e6),
        "max_speed": 1e6,
        "radius": [0.0, 1e-300, 0.2],
        "time_step": 1e-9,
        "time_horizon": 1e9,
        "time_horizon_obst": 1e9,
        "obstacles": [np.array([[1e7 - 1.0, -1e7 + 0.2], [1e7 - 1.0 + 1e-6, -1e7 + 0.2]])],
    }
    for changes in [edges, {"time_step": 1e9, "time_horizon": 1e-9, "time_horizon_obst": 1e-9}]:
        out = call(**changes)
        assert np.isfinite(out).all()
        speed = np.broadcast_to(changes.get("max_speed", GOOD["max_speed"]), (N,))
        assert (np.hypot(*out.T) <= speed * (1 + 1e-12)).all()


def test_tiny_velocities_stay_inside_a_zero_disc() -> None:
    """Below 1e-154 m/s the squares underflow; a zero max_speed still gives exactly zero."""
    out = call(pref_velocities=np.full((N, 2), 1e-277), max_speed=[0.0, 1e-200, 1.0])
    assert out[0].tolist() == [0.0, 0.0]
    assert np.hypot(*out[1]) <= 1e-200


NOT_REAL = {
    "bool": True,
    "numpy bool": np.bool_(False),
    "numeric string": "0.3",
    "complex": 0.3 + 0j,
    "numpy complex": np.complex128(1.0),
    "bytes": b"1",
}


@pytest.mark.parametrize("value", NOT_REAL.values(), ids=NOT_REAL.keys())
@pytest.mark.parametrize(
    "name",
    ["radius", "max_speed", "time_step", "neighbor_dist", "time_horizon", "time_horizon_obst"],
)
def test_scalars_must_be_real_numbers(name: str, value: Any) -> None:
    """Bools, strings and complex numbers are refused, not converted to 1.0 or 0.3."""
    with pytest.raises(ValueError, match=name):
        call(**{name: value})


@pytest.mark.parametrize("dtype", [bool, complex, object, "U4"])
@pytest.mark.parametrize("name", [*STATE, "radius", "max_speed"])
def test_arrays_must_hold_real_numbers(name: str, dtype: Any) -> None:
    """Bool, complex, object and string arrays are refused (float32 and ints are fine)."""
    good = np.asarray(GOOD[name]) if name in STATE else np.full(N, 0.5)
    with pytest.raises(ValueError, match=name):
        call(**{name: good.astype(dtype)})
    assert call(**{name: good.astype(np.float32)}).shape == (N, 2)


@pytest.mark.parametrize("dtype", [bool, complex, "U4"])
def test_polygon_vertices_must_be_real_numbers(dtype: Any) -> None:
    polygon = GOOD_POLYGON.astype(dtype)
    with pytest.raises(ValueError, match=re.escape("obstacles[0]") + ".*real numbers"):
        call(obstacles=[polygon])
    # Not served from the cache of the same polygon as floats, either.
    assert call(obstacles=[GOOD_POLYGON]).shape == (N, 2)
    with pytest.raises(ValueError, match=re.escape("obstacles[0]")):
        call(obstacles=[polygon])


@pytest.mark.parametrize(
    ("polygon", "reason"),
    [
        ([[0.0, 0.0], [1e-7, 0.0]], "edge 0 is 1e-07 m long"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0 - 1e-7, 1.0]], "edge 2"),
        ([[5.0, 5.0], [5.0 + 1e-163, 5.0]], "same point"),
        ([[0.0, 0.0], [1e-163, 0.0]], "edge 0"),
        ([[0.0, 0.0], [1.1e7, 0.0]], "within +-1e+07 m"),
    ],
)
def test_polygon_edge_length_and_coordinates(polygon: Any, reason: str) -> None:
    with pytest.raises(ValueError, match=re.escape("obstacles[0]") + ".*" + re.escape(reason)):
        call(obstacles=[polygon])


@pytest.mark.parametrize("max_neighbors", [10**6, 2**70, np.uint64(2**63)])
def test_max_neighbors_is_capped_at_n_minus_one(max_neighbors: int) -> None:
    """Huge max_neighbors work (they allocated (N, max_neighbors) or broke numba's typing) and
    give the same result as N - 1."""
    rng = np.random.default_rng(0)
    n = 40
    state = {
        "positions": rng.uniform(-3, 3, (n, 2)),
        "velocities": rng.uniform(-1, 1, (n, 2)),
        "pref_velocities": rng.uniform(-1, 1, (n, 2)),
        "cooperative": None,
    }
    capped = call(**state, max_neighbors=n - 1, neighbor_dist=10.0)
    np.testing.assert_array_equal(
        call(**state, max_neighbors=max_neighbors, neighbor_dist=10.0), capped
    )
    kwargs = GOOD | state | {"max_neighbors": max_neighbors}
    args = [kwargs.pop(name) for name in STATE]
    assert orca_env.core.validate_inputs(*args, **kwargs).max_neighbors == n - 1
