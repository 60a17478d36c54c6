"""Property tests (hypothesis) of the linear programs and the solver, plus degenerate states."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from core_helpers import SQUARE, TEMPLATES, random_state, solve
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import orca_env
from orca_env.core.linear_programs import linear_program2
from orca_env.core.solver import orca_lines, validate_inputs

Array = NDArray[np.float64]

# ---------------------------------------------------------------------------------------------
# linearProgram2 against an independent brute force


def det(ax: float, ay: float, bx: float, by: float) -> float:
    """2-D cross product."""
    return ax * by - ay * bx


def is_feasible(lines: Array, radius: float, x: Array, tol: float) -> bool:
    """Whether ``x`` is in the disc and on the permitted side of every line, within ``tol``."""
    if math.hypot(x[0], x[1]) > radius + tol:
        return False
    return all(det(d0, d1, p0 - x[0], p1 - x[1]) <= tol for p0, p1, d0, d1 in lines)


def boundary_candidates(lines: Array, radius: float, opt: Array, direction: bool) -> list[Array]:
    """Every point where the optimum of the LP can lie.

    Nearest point to ``opt``: opt itself, its projection on one boundary (a line, or the circle
    radially), or a corner of two boundaries (two lines, a line and the circle). Furthest along
    the direction ``opt``: a corner, or the circle point ``radius * opt``.
    """
    cands: list[Array] = []
    norm = math.hypot(opt[0], opt[1])
    if direction:
        cands.append(opt * radius)
    else:
        cands.append(opt.copy())
        if norm > 0:
            cands.append(opt / norm * radius)
        for p0, p1, d0, d1 in lines:
            t = (opt[0] - p0) * d0 + (opt[1] - p1) * d1
            cands.append(np.array([p0 + t * d0, p1 + t * d1]))
    for p0, p1, d0, d1 in lines:
        dot = p0 * d0 + p1 * d1
        disc = dot * dot + radius * radius - (p0 * p0 + p1 * p1)
        if disc >= 0:
            for t in (-dot - math.sqrt(disc), -dot + math.sqrt(disc)):
                cands.append(np.array([p0 + t * d0, p1 + t * d1]))
    for (p0, p1, d0, d1), (q0, q1, e0, e1) in itertools.combinations(lines, 2):
        denom = det(d0, d1, e0, e1)
        if abs(denom) > 1e-12:
            t = det(e0, e1, p0 - q0, p1 - q1) / denom
            cands.append(np.array([p0 + t * d0, p1 + t * d1]))
    return cands


def brute_force(
    lines: Array, radius: float, opt: Array, direction: bool, tol: float = 1e-9
) -> Array | None:
    """The optimum over all feasible candidates, or None when none is feasible."""
    feasible = [c for c in boundary_candidates(lines, radius, opt, direction)]
    feasible = [c for c in feasible if is_feasible(lines, radius, c, tol)]
    if not feasible:
        return None
    if direction:
        return max(feasible, key=lambda c: float(c @ opt))
    return min(feasible, key=lambda c: math.hypot(*(c - opt)))


def tightened(lines: Array, eps: float) -> Array:
    """Lines moved ``eps`` into their permitted side."""
    out = lines.copy()
    out[:, 0] -= eps * lines[:, 3]
    out[:, 1] += eps * lines[:, 2]
    return out


coord = st.floats(-3.0, 3.0)
angle = st.floats(-math.pi, math.pi)
line_lists = st.lists(st.tuples(coord, coord, angle), max_size=6)


def as_lines(raw: list[tuple[float, float, float]]) -> Array:
    """(px, py, angle) triples as rows (px, py, cos, sin)."""
    rows = [(px, py, math.cos(a), math.sin(a)) for px, py, a in raw]
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def no_nearly_parallel(lines: Array) -> bool:
    """Keep clear of RVO2's parallel band and of coincident lines.

    RVO2 treats |det| <= 1e-5 as parallel, so lines in (1e-12, 1e-4] are excluded; exactly
    parallel ones stay, except two with the same direction on the same line (offset <= 1e-9),
    a known defect (see test_linear_program2_coincident_parallel_lines).
    """
    for a, b in itertools.combinations(lines, 2):
        cross = abs(det(a[2], a[3], b[2], b[3]))
        if 1e-12 < cross <= 1e-4:
            return False
        same_direction = a[2] * b[2] + a[3] * b[3] > 0
        if (
            cross <= 1e-12
            and same_direction
            and abs(det(a[2], a[3], b[0] - a[0], b[1] - a[1])) <= 1e-9
        ):
            return False
    return True


@settings(max_examples=800, deadline=None)
@given(
    raw=line_lists,
    opt=st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
    radius=st.floats(0.05, 5.0),
)
def test_linear_program2_nearest_point(
    raw: list[tuple[float, float, float]], opt: tuple[float, float], radius: float
) -> None:
    """Feasible: the nearest point to opt in the feasible set. Infeasible: no room at all."""
    lines = as_lines(raw)
    assume(no_nearly_parallel(lines))
    o = np.array(opt)
    fail, x, y = linear_program2(lines, len(lines), radius, o[0], o[1], False)
    ours = np.array([x, y])
    assert 0 <= fail <= len(lines)
    if fail == len(lines):
        assert is_feasible(lines, radius, ours, 1e-6)
        assert math.hypot(x, y) <= radius + 1e-9
        ref = brute_force(lines, radius, o, False)
        if ref is None:  # a sliver thinner than 1e-9: accept any point of it
            ref = brute_force(lines, radius, o, False, tol=1e-6)
        assert ref is not None
        assert math.hypot(*(ours - o)) <= math.hypot(*(ref - o)) + 1e-6
        assert math.hypot(*(ours - ref)) <= 1e-3
    else:
        # The point returned is the optimum before the failing line: it satisfies lines < fail.
        assert is_feasible(lines[:fail], radius, ours, 1e-6)
        # Infeasible only if there is no room: the problem tightened by 1e-6 has no point.
        assert brute_force(tightened(lines, 1e-6), radius - 1e-6, o, False) is None


@settings(max_examples=600, deadline=None)
@given(raw=line_lists, theta=angle, radius=st.floats(0.05, 5.0))
def test_linear_program2_direction(
    raw: list[tuple[float, float, float]], theta: float, radius: float
) -> None:
    """direction_opt: the feasible point furthest along the (unit) direction."""
    lines = as_lines(raw)
    assume(no_nearly_parallel(lines))
    u = np.array([math.cos(theta), math.sin(theta)])
    fail, x, y = linear_program2(lines, len(lines), radius, u[0], u[1], True)
    ours = np.array([x, y])
    if fail == len(lines):
        assert is_feasible(lines, radius, ours, 1e-6)
        ref = brute_force(lines, radius, u, True)
        if ref is None:
            ref = brute_force(lines, radius, u, True, tol=1e-6)
        assert ref is not None
        assert ours @ u >= ref @ u - 1e-6
    else:
        assert brute_force(tightened(lines, 1e-6), radius - 1e-6, u, True) is None


@pytest.mark.parametrize(
    ("lines", "radius", "opt", "expected"),
    [
        ([], 1.0, (0.3, 0.4), (0.3, 0.4)),
        ([], 1.0, (3.0, 4.0), (0.6, 0.8)),
        ([(0.5, 0.0, 0.0, 1.0)], 2.0, (1.0, 0.0), (0.5, 0.0)),  # keep x <= 0.5
        ([(0.5, 0.0, 0.0, 1.0)], 2.0, (0.0, 1.0), (0.0, 1.0)),  # already feasible
        ([(0.5, 0.0, 0.0, 1.0), (0.0, 0.5, -1.0, 0.0)], 2.0, (1.0, 1.0), (0.5, 0.5)),
        ([(0.0, 3.0, -1.0, 0.0)], 2.0, (0.0, 3.0), (0.0, 2.0)),  # line outside the disc
    ],
)
def test_linear_program2_examples(
    lines: list[tuple[float, ...]], radius: float, opt: tuple[float, float], expected: Any
) -> None:
    """Hand-checked optima."""
    arr = np.array(lines, dtype=np.float64).reshape(-1, 4)
    fail, x, y = linear_program2(arr, len(arr), radius, opt[0], opt[1], False)
    assert fail == len(arr)
    np.testing.assert_allclose([x, y], expected, atol=1e-12)


@pytest.mark.xfail(
    strict=True,
    reason="defect inherited from RVO2's linearProgram1: a line that coincides with an earlier one "
    "(same direction) is seen violated by rounding (~1e-151 here) and, being parallel with a "
    "numerator of the wrong sign by the same rounding, declared infeasible; linearProgram3 then "
    "moves the answer from (0, 1) to (0, 2). Hits ~0.3 % of random coincident pairs.",
)
def test_linear_program2_coincident_parallel_lines() -> None:
    """Two lines on y = 1 with the same direction: y >= 1 is feasible, the optimum is (0, 1)."""
    a = 2.8279273423423228e-151
    lines = np.array([[-2.0, 1.0, math.cos(a), math.sin(a)], [-1.0, 1.0, math.cos(a), math.sin(a)]])
    fail, x, y = linear_program2(lines, 2, 2.0, 0.0, 0.0, False)
    assert fail == 2
    np.testing.assert_allclose([x, y], [0.0, 1.0], atol=1e-12)


def test_linear_program2_reports_the_failing_line() -> None:
    """Two half-planes that do not meet inside the disc: fail names the second one."""
    lines = np.array([[0.5, 0.0, 0.0, -1.0], [-0.5, 0.0, 0.0, 1.0]])  # x >= 0.5 and x <= -0.5
    fail, _, _ = linear_program2(lines, 2, 2.0, 0.0, 0.0, False)
    assert fail == 1


# ---------------------------------------------------------------------------------------------
# The solver

PARAMS: dict[str, Any] = {
    "radius": 0.5,
    "max_speed": 1.5,
    "time_step": 0.1,
    "neighbor_dist": 8.0,
    "max_neighbors": 10,
    "time_horizon": 3.0,
    "time_horizon_obst": 3.0,
}

L_SHAPE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.7], [0.7, 0.7], [0.7, 2.0], [0.0, 2.0]])

vec = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))


@st.composite
def states(draw: st.DrawFn, max_agents: int = 8) -> dict[str, Any]:
    """Small, often overlapping states with optional obstacles (the solver's keyword arguments)."""
    n = draw(st.integers(1, max_agents))
    arrays = st.lists(vec, min_size=n, max_size=n)
    obstacles = [
        TEMPLATES[k] * scale + np.array(offset)
        for k, scale, offset in draw(
            st.lists(
                st.tuples(st.integers(0, len(TEMPLATES) - 1), st.floats(0.3, 3.0), vec),
                max_size=3,
            )
        )
    ]
    per_agent = st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)
    return {
        "positions": np.array(draw(arrays)),
        "velocities": np.array(draw(arrays)),
        "pref_velocities": np.array(draw(arrays)) * 1.5,
        "radius": draw(st.one_of(st.floats(0.0, 1.0), per_agent.map(np.array))),
        "max_speed": draw(st.one_of(st.floats(0.0, 3.0), per_agent.map(lambda v: 3 * np.array(v)))),
        "time_step": draw(st.floats(0.01, 1.0)),
        "neighbor_dist": draw(st.just(0.0) | st.floats(1e-9, 10.0)),
        "max_neighbors": draw(st.integers(0, 10)),
        "time_horizon": draw(st.floats(0.1, 10.0)),
        "time_horizon_obst": draw(st.floats(0.1, 10.0)),
        "obstacles": obstacles,
        "cooperative": draw(
            st.none()
            | st.lists(st.booleans(), min_size=n, max_size=n).map(lambda v: np.array(v, dtype=bool))
        ),
    }


def speed_limit(state: dict[str, Any]) -> Array:
    """Each agent's max speed as an (N,) array."""
    return np.broadcast_to(state["max_speed"], (len(state["positions"]),))


@settings(max_examples=600, deadline=None)
@given(state=states())
def test_speed_never_exceeds_max_speed(state: dict[str, Any]) -> None:
    """Finite and inside the max-speed disc, also when agents overlap or sit in obstacles."""
    out = solve(state)
    assert out.shape == state["positions"].shape
    assert np.isfinite(out).all()
    assert (np.hypot(*out.T) <= speed_limit(state) * (1 + 1e-12) + 1e-12).all()


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 40),
    with_obstacles=st.booleans(),
    perm_seed=st.integers(0, 2**32 - 1),
)
def test_permutation_equivariance(seed: int, n: int, with_obstacles: bool, perm_seed: int) -> None:
    """Permuting the agents permutes the result, bit for bit."""
    state = random_state(seed, n, with_obstacles)
    perm = np.random.default_rng(perm_seed).permutation(n)
    permuted = {
        k: (v[perm] if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v)
        for k, v in state.items()
    }
    np.testing.assert_array_equal(solve(permuted), solve(state)[perm])


@settings(max_examples=200, deadline=None)
@given(
    p=vec,
    v=vec,
    pref=vec,
    radius=st.floats(0.0, 1.0),
    max_speed=st.floats(0.0, 3.0),
    tau=st.floats(0.1, 10.0),
    cooperative=st.booleans(),
)
def test_head_on_pair_is_point_symmetric(
    p: tuple[float, float],
    v: tuple[float, float],
    pref: tuple[float, float],
    radius: float,
    max_speed: float,
    tau: float,
    cooperative: bool,
) -> None:
    """Agents mirrored through the origin get mirrored answers (also coincident ones)."""
    pos = np.array([p, (-p[0], -p[1])])
    vel = np.array([v, (-v[0], -v[1])])
    prf = np.array([pref, (-pref[0], -pref[1])])
    params = PARAMS | {"radius": radius, "max_speed": max_speed, "time_horizon": tau}
    out = orca_env.orca_velocities(pos, vel, prf, cooperative=np.array([cooperative] * 2), **params)
    np.testing.assert_array_equal(out[1], -out[0])


@pytest.mark.parametrize("radius", [0.1, 0.5])
@pytest.mark.parametrize("velocity", [(0.0, 0.0), (0.4, -0.3)])
@pytest.mark.parametrize("position", [(0.0, 0.0), (-1.5, 2.25)])
def test_coincident_agents_are_pushed_apart(
    position: tuple[float, float], velocity: tuple[float, float], radius: float
) -> None:
    """Two agents on the same spot with the same velocity get different escapes (mirrored at rest).

    RVO2 divides by zero here; the fallback pushes them apart along +x and -x by agent order.
    """
    pos = np.array([position, position])
    vel = np.array([velocity, velocity])
    out = orca_env.orca_velocities(pos, vel, vel, **(PARAMS | {"radius": radius}))
    assert np.hypot(*(out[0] - out[1])) > 0.1
    assert out[0, 0] > out[1, 0]
    if velocity == (0.0, 0.0):
        np.testing.assert_array_equal(out[1], -out[0])


@settings(max_examples=200, deadline=None)
@given(
    p=vec,
    v0=vec,
    v1=vec,
    radius=st.floats(0.05, 1.0),
    tau=st.floats(0.1, 10.0),
    time_step=st.floats(0.01, 1.0),
)
def test_non_cooperative_neighbour_doubles_the_share(
    p: tuple[float, float],
    v0: tuple[float, float],
    v1: tuple[float, float],
    radius: float,
    tau: float,
    time_step: float,
) -> None:
    """Against a non-cooperative neighbour the line passes through v + u, else through v + u/2."""
    pos = np.array([(0.0, 0.0), p])
    vel = np.array([v0, v1])
    params = PARAMS | {
        "radius": radius,
        "time_horizon": tau,
        "time_step": time_step,
        "neighbor_dist": 100.0,
    }
    coop = validate_inputs(pos, vel, vel, cooperative=np.array([True, True]), **params)
    selfish = validate_inputs(pos, vel, vel, cooperative=np.array([True, False]), **params)
    lines_c, _, nb_c = orca_lines(0, coop)
    lines_n, _, nb_n = orca_lines(0, selfish)
    assert list(nb_c) == list(nb_n) == [1]
    np.testing.assert_array_equal(lines_n[:, 2:], lines_c[:, 2:])
    half_u = lines_c[0, :2] - vel[0]
    u = lines_n[0, :2] - vel[0]
    scale = 1.0 + float(np.abs(vel).max()) + float(np.abs(u).max())
    np.testing.assert_allclose(u, 2.0 * half_u, rtol=0, atol=1e-13 * scale)
    # Agent 1 (the non-cooperative one) still meets a cooperative agent 0: its line is unchanged.
    np.testing.assert_array_equal(orca_lines(1, selfish)[0], orca_lines(1, coop)[0])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), other=st.integers(0, 2**32 - 1), n=st.integers(1, 60))
def test_deterministic(seed: int, other: int, n: int) -> None:
    """Same inputs give bit-identical outputs, also after solving another state in between."""
    state = random_state(seed, n, True)
    first = solve(state)
    solve(random_state(other, n + 3, True))
    second = solve(state)
    prepared = solve(state | {"obstacles": orca_env.prepare_obstacles(state["obstacles"])})
    assert first.tobytes() == second.tobytes() == prepared.tobytes()


# ---------------------------------------------------------------------------------------------
# Degenerate states: finite output everywhere RVO2 would divide by zero

SQ2 = SQUARE * 2.0 + 2.0  # square with corners (2, 2) .. (4, 4)

DEGENERATE: dict[str, dict[str, Any]] = {
    "coincident, same velocity": {
        "positions": [[0.0, 0.0], [0.0, 0.0]],
        "velocities": [[0.5, 0.0], [0.5, 0.0]],
    },
    "coincident, at rest": {"positions": [[1.0, 1.0]] * 2, "velocities": [[0.0, 0.0]] * 2},
    "coincident, different velocity": {
        "positions": [[0.0, 0.0]] * 2,
        "velocities": [[0.5, 0.0], [-0.5, 0.2]],
    },
    "three coincident": {"positions": [[0.0, 0.0]] * 3, "velocities": [[0.1, 0.1]] * 3},
    "coincident, zero radius": {
        "positions": [[0.0, 0.0]] * 2,
        "velocities": [[0.0, 0.0]] * 2,
        "radius": 0.0,
    },
    "zero radius": {"positions": [[0.0, 0.0], [0.5, 0.0]], "radius": 0.0},
    "zero max speed": {"max_speed": 0.0},
    "zero max speed, coincident": {"positions": [[0.0, 0.0]] * 2, "max_speed": 0.0},
    "zero neighbor_dist": {"neighbor_dist": 0.0},
    "no neighbours allowed": {"max_neighbors": 0},
    "velocity on the agent cut-off centre": {
        "positions": [[0.0, 0.0], [3.0, 0.0]],  # rel_p / tau = (1, 0)
        "velocities": [[1.0, 0.0], [0.0, 0.0]],
    },
    "overlapping, velocity on the time-step cut-off centre": {
        "positions": [[0.0, 0.0], [0.5, 0.0]],  # rel_p / time_step = (5, 0)
        "velocities": [[5.0, 0.0], [0.0, 0.0]],
    },
    "on a polygon vertex": {
        "positions": [[2.0, 2.0], [-3.0, 0.0]],
        "obstacles": [SQ2],
    },
    "on a polygon vertex, zero radius": {
        "positions": [[2.0, 2.0], [-3.0, 0.0]],
        "obstacles": [SQ2],
        "radius": 0.0,
    },
    "on a polygon edge": {"positions": [[3.0, 2.0], [-3.0, 0.0]], "obstacles": [SQ2]},
    "inside a polygon": {"positions": [[3.0, 3.0], [-3.0, 0.0]], "obstacles": [SQ2]},
    "on a segment endpoint": {"positions": [[2.0, 2.0], [-3.0, 0.0]], "obstacles": [SQ2[:2]]},
    "on a segment middle": {"positions": [[3.0, 2.0], [-3.0, 0.0]], "obstacles": [SQ2[:2]]},
    "on a concave vertex": {
        "positions": [[0.7 + 2.0, 0.7 + 2.0], [-3.0, 0.0]],
        "obstacles": [L_SHAPE + 2.0],
    },
    "velocity on an obstacle cut-off centre": {
        "positions": [[0.0, 0.0], [-3.0, 0.0]],  # vertex (2, 2) / tau_obst 3
        "velocities": [[2.0 / 3.0, 2.0 / 3.0], [0.0, 0.0]],
        "obstacles": [SQ2],
    },
    "velocity on a segment cut-off centre, at rest": {
        "positions": [[0.0, 0.0], [-3.0, 0.0]],
        "velocities": [[0.0, 0.0], [0.0, 0.0]],
        "obstacles": [np.array([[0.0, 0.0], [1.0, 0.0]])],
        "radius": 0.0,
    },
    "tiny horizons": {"time_horizon": 1e-9, "time_horizon_obst": 1e-9, "time_step": 1e-9},
    "far from the origin": {
        "positions": [[1e6, 1e6], [1e6 + 0.7, 1e6]],
        "obstacles": [SQUARE + 1e6 + np.array([0.0, 1.0])],
    },
}


@pytest.mark.parametrize("case", DEGENERATE.values(), ids=DEGENERATE.keys())
def test_degenerate_states_are_finite(case: dict[str, Any]) -> None:
    """No NaN: RVO2's divisions by zero are replaced by documented fallbacks."""
    positions = np.array(case.get("positions", [[0.0, 0.0], [1.2, 0.1]]), dtype=float)
    n = len(positions)
    velocities = np.array(case.get("velocities", [[0.3, 0.0]] * n), dtype=float)
    pref = np.tile([1.0, 0.5], (n, 1))
    params = PARAMS | {k: v for k, v in case.items() if k in PARAMS or k == "obstacles"}
    out = orca_env.orca_velocities(positions, velocities, pref, **params)
    assert np.isfinite(out).all()
    assert (np.hypot(*out.T) <= params["max_speed"] + 1e-9).all()


# ---------------------------------------------------------------------------------------------
# Defects found by these tests: fixed ones guard against regressions, the RVO2-inherited one
# stays visible as an xfail


def test_lp3_result_stays_in_disc() -> None:
    """linearProgram3 keeps the result inside the max-speed disc (to 1e-9 m/s)."""
    positions = [
        [-2.7807910442352295, -0.6385917663574219],
        [-3.095421314239502, 0.07045448571443558],
        [-3.144819974899292, 0.2463364452123642],
        [-2.93434739112854, 0.37981560826301575],
        [-1.5595126152038574, -0.8936855792999268],
        [-2.7109453678131104, -1.9168401956558228],
        [-4.120792388916016, -0.3396400809288025],
        [-4.294840335845947, -0.3603830337524414],
        [-4.146243572235107, 0.09964802116155624],
    ]
    velocities = [
        [-0.20508936047554016, -0.3622913658618927],
        [-0.01869657076895237, 0.032027628272771835],
        [0.21855735778808594, -0.2704373598098755],
        [1.1713387966156006, -0.1630840301513672],
        [0.8987633585929871, 0.3204915225505829],
        [0.25749415159225464, -1.2354121208190918],
        [0.028888307511806488, -0.023786265403032303],
        [-1.1988835334777832, -1.0091365575790405],
        [-0.3475586175918579, 0.7607381343841553],
    ]
    pref = np.zeros((9, 2))
    pref[0] = [-2.6589765548706055, 1.01047945022583]
    radius = [0.8751482963562012, 0.8552976250648499, 0.7340368628501892, 0.489200621843338,
              0.7041362524032593, 0.1524476557970047, 0.8256198167800903, 0.18569718301296234,
              0.6236327290534973]  # fmt: skip
    max_speed = 2.64646577835083
    params = {
        "radius": radius,
        "max_speed": max_speed,
        "time_step": 0.11377035081386566,
        "neighbor_dist": 5.813933849334717,
        "max_neighbors": 8,
        "time_horizon": 3.4909543991088867,
        "time_horizon_obst": 8.909749031066895,
    }
    out = orca_env.orca_velocities(positions, velocities, pref, **params)
    inputs = validate_inputs(positions, velocities, pref, **params)
    lines, _, _ = orca_lines(0, inputs)
    fail, _, _ = linear_program2(lines, len(lines), max_speed, pref[0, 0], pref[0, 1], False)
    assert fail < len(lines)  # the overlapping agent needs linearProgram3
    assert math.hypot(*out[0]) <= max_speed + 1e-9


def test_hard_obstacle_lines_when_only_rest_is_safe() -> None:
    """Obstacle lines are hard: when v = 0 satisfies all of them, so does the result.

    Two segments and an 8-gon give three leg lines through v = 0 whose half-planes meet only
    there. RVO2 2.0.3 (float32) returns ~(-2e-7, 2e-7) for this agent; linearProgram3 alone
    returned a velocity breaking a line by 1.35 m/s, so the solver stops instead.
    """
    polygons = [
        [[3.272778034210205, -1.1987347602844238], [0.029286691918969154, -3.4357244968414307]],
        [[2.5205307006835938, 6.647253036499023], [6.123188018798828, 8.688047409057617]],
        [[-4.447588920593262, 4.436532497406006], [-4.972700119018555, 4.1915435791015625],
         [-5.228097438812256, 3.91715145111084], [-5.154791355133057, 3.7411632537841797],
         [-4.8751702308654785, 3.0353832244873047], [-4.614650249481201, 3.528441905975342],
         [-4.3096394538879395, 3.2436153888702393], [-4.008710861206055, 3.681264638900757]],
    ]  # fmt: skip
    args = (
        [[7.321775436401367, -2.153390407562256]],
        [[-2.7035512924194336, 1.5769864320755005]],
        [[-2.031355381011963, 2.3575804233551025]],
    )
    params = {
        "radius": 0.8026276230812073,
        "max_speed": 2.8894221782684326,
        "time_step": 0.08661265671253204,
        "neighbor_dist": 1.6124165058135986,
        "max_neighbors": 9,
        "time_horizon": 7.800593376159668,
        "time_horizon_obst": 5.98976993560791,
        "obstacles": [np.array(p) for p in polygons],
    }
    out = orca_env.orca_velocities(*args, **params)[0]
    lines, num_obst, _ = orca_lines(0, validate_inputs(*args, **params))
    assert num_obst == len(lines) >= 3
    at_rest = lines[:, 2] * lines[:, 1] - lines[:, 3] * lines[:, 0]
    assert (at_rest <= 1e-12).all()  # v = 0 is safe
    violation = lines[:, 2] * (lines[:, 1] - out[1]) - lines[:, 3] * (lines[:, 0] - out[0])
    assert violation.max() <= 1e-6


@pytest.mark.parametrize(("spread", "neighbor_dist"), [(4.0, 1e-9), (4000.0, 1e-6), (4e6, 1e-3)])
def test_tiny_neighbor_dist_over_a_wide_area(spread: float, neighbor_dist: float) -> None:
    """Agents further apart than neighbor_dist simply have no neighbours."""
    positions = np.array([[0.0, 0.0], [spread, spread]])
    pref = np.array([[0.3, 0.4], [-0.3, 0.0]])
    out = orca_env.orca_velocities(
        positions, np.zeros((2, 2)), pref, **(PARAMS | {"neighbor_dist": neighbor_dist})
    )
    np.testing.assert_allclose(out, pref, atol=1e-12)
