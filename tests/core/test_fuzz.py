"""Fuzzing the solver's contract: a clean result or a ValueError/TypeError naming an argument.

Every argument of ``orca_velocities`` is drawn mostly valid (from small scenes to the edges of
the documented valid ranges) and sometimes wrong: extreme magnitudes, NaN, infinities, tiny
denormals, bools, numeric strings, complex numbers, None, wrong shapes. The solver must then
either return a fresh, finite (N, 2) float64 array inside every agent's max-speed disc, or raise
ValueError/TypeError whose message names an argument; any other exception, a NaN or a numpy
warning fails. 200 derandomised cases run by default, many more with ``pytest -m slow``.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from core_helpers import TEMPLATES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import orca_env

ARGUMENTS = (
    "positions",
    "velocities",
    "pref_velocities",
    "radius",
    "max_speed",
    "time_step",
    "neighbor_dist",
    "max_neighbors",
    "time_horizon",
    "time_horizon_obst",
    "obstacles",
    "cooperative",
    "hard_noncooperative",
)

WRONG_TYPES = st.sampled_from(
    [None, True, False, np.bool_(True), "0.3", "fast", b"1", 1 + 0j, 0.5j, object(), [], {}]
)
EXTREME = st.sampled_from(
    [
        *(0.0, -0.0, 1e-320, 1e-300, 1e-162, 1e-7, 1e6, 1e6 + 1, 1e7, 1.00001e7, 1e154, 1e155),
        *(1e9, 1.1e9, 1e-9, 9e-10, 1e170, 1e200, 1e300, 1.7e308, -1e-9, -1e6, -1e200),
        *(np.nan, np.inf, -np.inf),
    ]
)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
ODD_NUMBER = st.one_of(EXTREME, ANY_FLOAT, WRONG_TYPES, st.just(np.array([1.0, 2.0])))
OTHER_DTYPES = (np.float32, np.int64, np.bool_, np.complex128, object, "U8")
"""float32 and int64 are accepted; bool, complex, object and string arrays are refused."""


def _number(lo: float, hi: float, typical: tuple[float, float]) -> st.SearchStrategy:
    """Valid reals in [lo, hi]: mostly in ``typical``, sometimes anywhere or at the ends."""
    return st.one_of(
        st.floats(*typical),
        st.floats(*typical),
        st.floats(lo, hi),
        st.sampled_from([lo, hi]),
        st.integers(max(int(lo), 1), 3),
    )


def _state(n: int, bound: float) -> st.SearchStrategy:
    """Valid (n, 2) arrays: small values, or values up to the bound."""
    element = st.one_of(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-bound, bound))
    return st.lists(st.tuples(element, element), min_size=n, max_size=n).map(
        lambda rows: np.array(rows, dtype=np.float64).reshape(n, 2)
    )


@st.composite
def _odd_state(draw: st.DrawFn, n: int, bound: float) -> Any:
    """An (n, 2) array with an odd entry, shape or dtype, or something else entirely."""
    arr = draw(_state(n, bound))
    kind = draw(st.integers(0, 3))
    if kind == 0 and n:
        arr[draw(st.integers(0, n - 1)), draw(st.integers(0, 1))] = draw(
            st.one_of(EXTREME, ANY_FLOAT)
        )
        return arr
    if kind == 1:
        return arr.astype(draw(st.sampled_from(OTHER_DTYPES)))
    if kind == 2:
        return draw(st.sampled_from([np.zeros((n, 3)), np.zeros(n), np.zeros((n + 1, 2)), 1.0]))
    return draw(WRONG_TYPES)


@st.composite
def _obstacles(draw: st.DrawFn, odd: bool, base: float = 0.0) -> Any:
    """Template polygons at valid scales and offsets around ``base`` (m, both axes); ``odd``:
    one of them made invalid."""
    polys = []
    for _ in range(draw(st.integers(int(odd), 3))):
        poly = TEMPLATES[draw(st.integers(0, len(TEMPLATES) - 1))]
        scale = draw(st.floats(0.1, 3.0) | st.sampled_from([1e-6 * 1.01, 1e-3, 1e5]))
        offset = draw(st.floats(-5.0, 5.0) | st.sampled_from([4e6, -4e6, 9.9e6]))
        polys.append(np.clip(poly * scale + offset + base, -1e7, 1e7))
    if odd:
        bad = polys[draw(st.integers(0, len(polys) - 1))].copy()
        how = draw(st.integers(0, 3))
        if how == 0:
            bad[0, draw(st.integers(0, 1))] = draw(st.one_of(EXTREME, ANY_FLOAT))
        elif how == 1:
            bad = bad[::-1].copy() * draw(st.sampled_from([1e-7, 1.0, 1e-170]))  # clockwise
        elif how == 2:
            bad = bad.astype(draw(st.sampled_from(OTHER_DTYPES)))
        else:
            bad = draw(WRONG_TYPES)
        polys[draw(st.integers(0, len(polys) - 1))] = bad
    return polys


@st.composite
def solver_calls(draw: st.DrawFn) -> dict[str, Any]:
    """Keyword arguments for ``orca_velocities`` (the three state arrays included): all valid,
    or with one or two of them odd (often invalid, sometimes a valid extreme)."""
    n = draw(st.sampled_from([0, 1, 2, 3, 5, 12]))
    # Map-style coordinates: agents and obstacles together far from the origin.
    base = draw(st.sampled_from([0.0, 0.0, 4e6, -9.99e6]))
    odd = set(draw(st.just([]) | st.lists(st.sampled_from(ARGUMENTS), max_size=2)))
    coop = st.none() | st.lists(st.booleans(), min_size=n, max_size=n).map(
        lambda v: np.array(v, dtype=bool)
    )
    valid = {
        "positions": _state(n, 1e7).map(lambda p: np.clip(p + base, -1e7, 1e7)),
        "velocities": _state(n, 1e6),
        "pref_velocities": _state(n, 1e6),
        "radius": _number(0.0, 1e6, (0.0, 1.0))
        | st.lists(st.floats(0.0, 2.0), min_size=n, max_size=n).map(np.array),
        "max_speed": _number(0.0, 1e6, (0.0, 3.0)),
        "time_step": _number(1e-9, 1e9, (0.01, 1.0)),
        "neighbor_dist": _number(0.0, 1e300, (0.0, 10.0)),
        "max_neighbors": st.integers(0, 20) | st.sampled_from([10**6, 10**7, 2**70, np.int64(3)]),
        "time_horizon": _number(1e-9, 1e9, (0.1, 10.0)),
        "time_horizon_obst": _number(1e-9, 1e9, (0.1, 10.0)),
        "obstacles": _obstacles(False, base),
        "cooperative": coop,
        "hard_noncooperative": st.booleans(),
    }
    wrong = {
        "positions": _odd_state(n, 1e7),
        "velocities": _odd_state(n, 1e6),
        "pref_velocities": _odd_state(n, 1e6),
        "max_neighbors": st.sampled_from([-1, 2.0, True, "3", None, 1 + 0j]),
        "obstacles": _obstacles(True, base) | WRONG_TYPES | st.just(np.zeros((3, 2))),
        "cooperative": WRONG_TYPES | st.just(np.ones(n)) | st.just(np.ones(n + 1, dtype=bool)),
        "hard_noncooperative": WRONG_TYPES.filter(lambda v: not isinstance(v, (bool, np.bool_))),
    }
    return {
        name: draw(wrong.get(name, ODD_NUMBER) if name in odd else valid[name])
        for name in ARGUMENTS
    }


def check_contract(call: dict[str, Any]) -> None:
    """A fresh finite (N, 2) float64 result inside the disc, or an error naming an argument."""
    kwargs = dict(call)
    state = [kwargs.pop(k) for k in ("positions", "velocities", "pref_velocities")]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow or a ComplexWarning fails too
        try:
            out = orca_env.orca_velocities(*state, **kwargs)
        except (ValueError, TypeError) as err:
            assert any(name in str(err) for name in ARGUMENTS), err
            return
    n = np.asarray(call["positions"]).shape[0]
    assert isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == (n, 2)
    assert out.flags.c_contiguous and out.flags.writeable
    for value in call.values():
        assert not (isinstance(value, np.ndarray) and np.shares_memory(out, value))
    assert np.isfinite(out).all()
    limit = np.broadcast_to(np.asarray(call["max_speed"], dtype=np.float64), (n,))
    assert (np.hypot(out[:, 0], out[:, 1]) <= limit * (1 + 1e-12) + 1e-300).all()


@settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(call=solver_calls())
def test_solver_contract(call: dict[str, Any]) -> None:
    """200 fixed cases (derandomised): the contract holds."""
    check_contract(call)


@pytest.mark.slow
@settings(
    max_examples=5000,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(call=solver_calls())
def test_solver_contract_many(call: dict[str, Any]) -> None:
    """Thousands of random cases (``pytest -m slow``)."""
    check_contract(call)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("time_horizon_obst", 1e170),
        ("max_speed", 1e200),
        ("radius", 1e155),
        ("max_speed", 1e155),
        ("time_step", 1e-300),
        ("positions", np.array([[-9e307, 0.0], [9e307, 0.0], [0.0, 1.0]])),
        ("obstacles", [np.array([[0.0, 0.0], [1e-163, 0.0]])]),
    ],
)
def test_found_extremes_are_named(name: str, value: Any) -> None:
    """The fuzzing pass's findings: each now a ValueError naming the argument (they were a
    ZeroDivisionError, a non-finite velocity, or numpy's 'negative dimensions')."""
    call = {
        "positions": np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]),
        "velocities": np.zeros((3, 2)),
        "pref_velocities": np.ones((3, 2)),
        "radius": 0.3,
        "max_speed": 1.0,
        "time_step": 0.1,
        "neighbor_dist": 5.0,
        "max_neighbors": 4,
        "time_horizon": 2.0,
        "time_horizon_obst": 2.0,
        "obstacles": [np.array([[3.0, 3.0], [4.0, 3.0], [4.0, 4.0]])],
    }
    call[name] = value
    with pytest.raises(ValueError, match=name):
        check_contract_raising(call)


def check_contract_raising(call: dict[str, Any]) -> None:
    """orca_velocities on ``call`` (the state arrays passed positionally)."""
    kwargs = dict(call)
    state = [kwargs.pop(k) for k in ("positions", "velocities", "pref_velocities")]
    orca_env.orca_velocities(*state, **kwargs)
