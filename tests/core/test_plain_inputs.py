"""``validate_inputs``'s fast path for plain inputs (float64 C-contiguous arrays, plain numbers)
returns what the full checks return, and steps aside (None) wherever they would convert or
refuse something."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from orca_env.core import solver
from orca_env.core.obstacles import prepare_obstacles

N = 5
SPECIAL = [0.0, -0.0, 1e-9, 0.5, 1e6, 1e6 + 1.0, 1e7, 1e7 + 2.0, -1.0, np.nan, np.inf, -np.inf]


def numbers() -> st.SearchStrategy[Any]:
    """Scalars of the types callers pass, in and out of every valid range."""
    values = st.sampled_from(SPECIAL) | st.floats(-2e7, 2e7)
    return st.one_of(
        values,
        values.map(np.float64),
        st.integers(-3, 3),
        st.sampled_from([2**63 - 1, 2**63, 2**64 + 5, -(2**63) - 1, True, False, "0.3"]),
        values.map(np.float32),
        st.integers(0, 3).map(np.int64),
    )


def state_arrays(n: int) -> st.SearchStrategy[Any]:
    """(n, 2) arrays, mostly plain float64, some with a bad value, dtype, layout or shape."""
    base = st.lists(st.sampled_from(SPECIAL) | st.floats(-5, 5), min_size=2 * n, max_size=2 * n)
    plain = base.map(lambda v: np.array(v, dtype=np.float64).reshape(n, 2))
    return st.one_of(
        plain,
        plain.map(lambda a: np.asfortranarray(np.repeat(a, 2, axis=1))[:, ::2]),
        plain.map(lambda a: a.astype(np.float32)),
        plain.map(lambda a: a.tolist()),
        plain.map(lambda a: a[:-1]),
        plain.map(lambda a: a.astype(">f8")),
    )


def per_agent(n: int) -> st.SearchStrategy[Any]:
    arrays = st.lists(st.sampled_from(SPECIAL) | st.floats(0, 2), min_size=n, max_size=n)
    return numbers() | arrays.map(np.array) | arrays.map(lambda v: np.array(v)[::-1])


def run(fn: Any, args: dict[str, Any]) -> Any:
    try:
        return fn(**args)
    except ValueError as exc:
        return exc


def assert_same(plain: solver.SolverInputs, checked: solver.SolverInputs) -> None:
    """Field by field: arrays bit for bit, the rest equal and of the same type."""
    for field, a, b in zip(plain._fields, plain, checked, strict=True):
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, field
            assert a.tobytes() == b.tobytes(), field
        else:
            assert type(a) is type(b) and a == b, field


def check(args: dict[str, Any]) -> bool:
    """The fast path's answer agrees with the full checks'; True when it took the call."""
    args["obstacles"] = prepare_obstacles([np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])])
    plain = run(solver._validate_plain, args)
    checked = run(solver._validate_checked, args)
    if plain is None:
        return False
    assert not isinstance(plain, Exception), "the fast path must not raise"
    assert not isinstance(checked, Exception), f"fast path accepted what fails: {checked}"
    assert_same(plain, checked)
    return True


COOPERATIVE = [None, np.ones(N, dtype=bool), np.arange(N) % 2 == 0]


def valid_args() -> dict[str, Any]:
    """Plain, valid arguments: the fast path takes them."""
    rng = np.random.default_rng(1)
    return {
        "positions": rng.uniform(-5, 5, (N, 2)),
        "velocities": rng.uniform(-1, 1, (N, 2)),
        "pref_velocities": rng.uniform(-1, 1, (N, 2)),
        "radius": 0.3,
        "max_speed": np.full(N, 1.5),
        "time_step": 0.1,
        "neighbor_dist": 3.0,
        "max_neighbors": 4,
        "time_horizon": 2.0,
        "time_horizon_obst": 1,
        "cooperative": None,
        "hard_noncooperative": False,
    }


REPLACEMENTS: dict[str, st.SearchStrategy[Any]] = {
    "positions": state_arrays(N),
    "velocities": state_arrays(N),
    "pref_velocities": state_arrays(N),
    "radius": per_agent(N),
    "max_speed": per_agent(N),
    "time_step": numbers(),
    "neighbor_dist": numbers(),
    "max_neighbors": st.one_of(st.integers(-2, 12), st.sampled_from([True, np.int64(3), 2.0])),
    "time_horizon": numbers(),
    "time_horizon_obst": numbers(),
    "cooperative": st.sampled_from([None, np.ones(N, bool), np.ones(N), np.ones(N - 1, bool)]),
    "hard_noncooperative": st.sampled_from([False, True, np.bool_(True), 0, 1, None]),
}


@settings(max_examples=1500, deadline=None)
@given(data=st.data(), name=st.sampled_from(sorted(REPLACEMENTS)))
def test_any_inputs(data: st.DataObject, name: str) -> None:
    """One argument replaced by a value of any type callers pass, in or out of range."""
    assert check(valid_args())
    check(valid_args() | {name: data.draw(REPLACEMENTS[name])})


def with_one_special(values: np.ndarray, special: tuple[int, float] | None) -> np.ndarray:
    """``values`` with one entry (flat index, value) replaced, or as they are."""
    if special is not None:
        values.flat[special[0] % values.size] = special[1]
    return values


maybe_special = st.none() | st.tuples(st.integers(0, 2 * N - 1), st.sampled_from(SPECIAL))
plain_state = st.builds(
    with_one_special,
    st.lists(st.floats(-5, 5), min_size=2 * N, max_size=2 * N).map(
        lambda v: np.array(v, dtype=np.float64).reshape(N, 2)
    ),
    maybe_special,
)
plain_per_agent = st.builds(
    with_one_special,
    st.lists(st.floats(0, 2), min_size=N, max_size=N).map(np.array),
    maybe_special,
)
plain_number = st.floats(0.01, 3) | st.integers(1, 3) | st.sampled_from(SPECIAL)


@settings(max_examples=1000, deadline=None)
@given(
    positions=plain_state,
    velocities=plain_state,
    pref_velocities=plain_state,
    radius=plain_number | plain_per_agent,
    max_speed=plain_number | plain_per_agent,
    time_step=plain_number,
    neighbor_dist=plain_number,
    max_neighbors=st.integers(-1, 12),
    time_horizon=plain_number,
    time_horizon_obst=plain_number,
    cooperative=st.sampled_from(COOPERATIVE),
    hard_noncooperative=st.booleans(),
)
def test_plain_inputs(**args: Any) -> None:
    """Plain types throughout, values in and out of range: the range checks agree."""
    check(args)


def test_plain_inputs_take_the_fast_path_without_copies() -> None:
    rng = np.random.default_rng(0)
    pos, vel, pref = (rng.uniform(-1, 1, (N, 2)) for _ in range(3))
    radius = np.full(N, 0.2)
    args = {
        "positions": pos,
        "velocities": vel,
        "pref_velocities": pref,
        "radius": radius,
        "max_speed": 1,
        "time_step": 0.1,
        "neighbor_dist": 3,
        "max_neighbors": 4,
        "time_horizon": np.float64(2.0),
        "time_horizon_obst": 2.0,
        "obstacles": [],
        "cooperative": None,
        "hard_noncooperative": False,
    }
    inputs = solver._validate_plain(**args)
    assert inputs is not None
    assert inputs.positions is pos and inputs.velocities is vel and inputs.radius is radius
    assert_same(inputs, solver._validate_checked(**args))
