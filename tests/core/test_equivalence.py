"""Our solver against RVO2 2.0.3 (through pyrvo) on random states: velocities and ORCA lines.

RVO2 stores everything in float32, so every input is rounded to float32 first; the two solvers then
see the same numbers and differ only by arithmetic precision. Where the linear programs are
ill-conditioned that difference can move the answer a lot, so the aggregate agreement is asserted
at 99.9 % and every mismatch must be one of the explained kinds (see ``_classify``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from matplotlib.path import Path
from numpy.typing import NDArray

import orca_env
from orca_env.core.linear_programs import linear_program2
from orca_env.core.solver import orca_lines, validate_inputs

pytest.importorskip("pyrvo")

from orca_env.reference.pyrvo_adapter import (
    make_simulator,
    pyrvo_velocities,
    set_pref_velocities,
)

Array = NDArray[np.float64]

TOL = 1e-4  # m/s: agreement threshold (Euclidean norm of the difference)
SCENES_PER_KIND = 1000
MIN_AGENTS = 10_000
MIN_FRACTION = 0.999
CLEARANCE = 1e-3  # m: kept agents are this much clear of each other and of obstacles


def f32(x: Any) -> Array:
    """Round to float32 and back: RVO2's storage precision."""
    return np.asarray(x, dtype=np.float64).astype(np.float32).astype(np.float64)


@dataclass(frozen=True)
class Scene:
    """One solver call: state, parameters and (float32-rounded) obstacle polygons."""

    positions: Array
    velocities: Array
    pref_velocities: Array
    params: dict[str, Any]
    polygons: list[Array]

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])


def star_polygon(rng: np.random.Generator, centre: Array, r_max: float) -> Array:
    """A CCW polygon star-shaped around ``centre`` (sorted angles, every gap below pi)."""
    k = int(rng.integers(3, 9))
    while True:
        ang = np.sort(rng.uniform(0.0, 2.0 * np.pi, k))
        if np.diff(np.r_[ang, ang[0] + 2.0 * np.pi]).max() < 0.9 * np.pi:
            break
    rad = rng.uniform(0.3, 1.0, k) * r_max
    return f32(centre + np.c_[rad * np.cos(ang), rad * np.sin(ang)])


def random_obstacles(rng: np.random.Generator, half: float) -> list[Array]:
    """Up to 9 polygons and segments in disjoint discs inside the square [-half, half]^2."""
    polys: list[Array] = []
    discs: list[tuple[Array, float]] = []
    for _ in range(int(rng.integers(1, 10))):
        for _try in range(20):
            c = rng.uniform(-half, half, 2)
            r_max = rng.uniform(0.5, 4.0)
            if all(np.hypot(*(c - c2)) > r_max + r2 + 0.5 for c2, r2 in discs):
                break
        else:
            continue
        discs.append((c, r_max))
        if rng.random() < 0.3:
            a = rng.uniform(0.0, 2.0 * np.pi)
            d = np.array([np.cos(a), np.sin(a)]) * r_max * rng.uniform(0.3, 1.0)
            polys.append(f32(np.stack([c - d, c + d])))
        else:
            polys.append(star_polygon(rng, c, r_max))
    return polys


def segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance from each row of ``p`` to the segment a-b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.hypot(*(p - (a + t[:, None] * ab)).T)


def clear_of_obstacles(p: Array, r: Array, polys: list[Array], margin: float) -> NDArray[np.bool_]:
    """Agents whose disc (plus ``margin``) is outside every polygon and off every edge."""
    ok = np.ones(len(p), dtype=bool)
    for poly in polys:
        k = len(poly)
        for e in range(k if k > 2 else 1):
            ok &= segment_distance(p, poly[e], poly[(e + 1) % k]) >= r + margin
        if k > 2:
            ok &= ~Path(poly).contains_points(p)
    return ok


def random_vectors(rng: np.random.Generator, n: int, scale: Array) -> Array:
    """``n`` float32-rounded vectors with uniform direction and length up to ``scale``."""
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    m = rng.uniform(0.0, 1.0, n) * scale
    return f32(np.c_[m * np.cos(a), m * np.sin(a)])


def make_scene(seed: int, with_obstacles: bool, *, overlap: bool = False) -> Scene:
    """A random scene; unless ``overlap``, agents overlapping another agent or an obstacle go."""
    rng = np.random.default_rng([seed, int(with_obstacles), int(overlap)])
    n = int(rng.integers(1, 201))
    if rng.random() < 0.5:
        radius = f32(rng.uniform(0.1, 1.0, n))
    else:
        radius = np.full(n, f32(rng.uniform(0.1, 1.0)))
    spacing = rng.uniform(0.6 if overlap else 1.5, 6.0) * radius.mean()
    half = 0.5 * np.sqrt(n) * spacing + 1.0
    pos = f32(rng.uniform(-half, half, (n, 2)))
    if rng.random() < 0.5:
        max_speed = f32(rng.uniform(0.2, 3.0, n))
    else:
        max_speed = np.full(n, f32(rng.uniform(0.2, 3.0)))
    polys = random_obstacles(rng, half) if with_obstacles else []
    if not overlap:
        candidates = np.flatnonzero(clear_of_obstacles(pos, radius, polys, CLEARANCE))
        kept: list[int] = []
        for i in candidates:
            if kept:
                gap = np.hypot(*(pos[kept] - pos[i]).T) - radius[kept] - radius[i]
                if gap.min() <= CLEARANCE:
                    continue
            kept.append(int(i))
        pos, radius, max_speed = pos[kept], radius[kept], max_speed[kept]
    n = len(pos)
    params = {
        "radius": radius,
        "max_speed": max_speed,
        "time_step": float(f32(rng.uniform(0.05, 0.5))),
        "neighbor_dist": float(f32(rng.uniform(0.5, 20.0))),
        "max_neighbors": int(rng.integers(0, 21)),
        "time_horizon": float(f32(rng.uniform(0.5, 10.0))),
        "time_horizon_obst": float(f32(rng.uniform(0.5, 10.0))),
    }
    vel = random_vectors(rng, n, max_speed * 1.1)
    pref = random_vectors(rng, n, max_speed * 1.5)
    return Scene(pos, vel, pref, params, polys)


def prepared_or_none(scene: Scene) -> orca_env.PreparedObstacles | None:
    """The scene's obstacles prepared, or None when ``prepare_obstacles`` rejects them."""
    try:
        return orca_env.prepare_obstacles(scene.polygons)
    except ValueError:
        return None


def ours(scene: Scene, obstacles: Any = None) -> Array:
    """Our velocities for the scene."""
    obst = scene.polygons if obstacles is None else obstacles
    return orca_env.orca_velocities(
        scene.positions, scene.velocities, scene.pref_velocities, obstacles=obst, **scene.params
    )


def rvo2(scene: Scene) -> Array:
    """RVO2's velocities for the scene."""
    return pyrvo_velocities(
        scene.positions,
        scene.velocities,
        scene.pref_velocities,
        obstacles=scene.polygons,
        **scene.params,
    )


def rvo2_simulator(scene: Scene) -> Any:
    """A pyrvo simulator that has run one step on the scene (its ORCA lines are readable)."""
    sim = make_simulator(
        scene.positions, scene.velocities, obstacles=scene.polygons, **scene.params
    )
    set_pref_velocities(sim, scene.pref_velocities)
    sim.do_step()
    return sim


def rvo2_lines(sim: Any, agent: int) -> Array:
    """RVO2's ORCA lines of ``agent`` as rows (px, py, dx, dy)."""
    rows = []
    for k in range(sim.get_agent_num_orca_lines(agent)):
        (dx, dy), (px, py) = sim.get_agent_orca_line(agent, k)
        rows.append((px, py, dx, dy))
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def violations(lines: Array, v: Array) -> Array:
    """Signed violation of each line at velocity ``v`` (positive: on the forbidden side)."""
    return lines[:, 2] * (lines[:, 1] - v[1]) - lines[:, 3] * (lines[:, 0] - v[0])


def shifted(lines: Array, eps: float) -> Array:
    """Lines moved ``eps`` towards their permitted side (eps < 0 tightens them)."""
    out = lines.copy()
    out[:, 0] += eps * lines[:, 3]
    out[:, 1] -= eps * lines[:, 2]
    return out


@dataclass
class Comparison:
    """Our and RVO2's velocities for a set of scenes."""

    scenes: list[Scene]
    ours: list[Array]
    rvo2: list[Array]
    rejected: int

    @property
    def agents(self) -> int:
        return sum(s.n for s in self.scenes)

    def mismatches(self) -> list[tuple[int, int, float]]:
        """(scene index, agent, |difference|) where the two differ by more than TOL."""
        out = []
        for k, (a, b) in enumerate(zip(self.ours, self.rvo2, strict=True)):
            d = np.hypot(*(a - b).T)
            out.extend((k, int(i), float(d[i])) for i in np.flatnonzero(d > TOL))
        return out


@functools.cache
def comparison(with_obstacles: bool) -> Comparison:
    """Run both solvers on SCENES_PER_KIND non-overlapping scenes (computed once per session)."""
    scenes, mine, theirs, rejected = [], [], [], 0
    for seed in range(SCENES_PER_KIND):
        scene = make_scene(seed, with_obstacles)
        prepared = prepared_or_none(scene)
        if prepared is None:
            rejected += 1
            continue
        scenes.append(scene)
        mine.append(ours(scene, prepared))
        theirs.append(rvo2(scene))
    return Comparison(scenes, mine, theirs, rejected)


KINDS = [pytest.param(False, id="no-obstacles"), pytest.param(True, id="obstacles")]


@pytest.mark.parametrize("with_obstacles", KINDS)
def test_generated_scenes_are_meaningful(with_obstacles: bool) -> None:
    """Enough agents, mostly with neighbours; obstacle scenes mostly survive validation."""
    comp = comparison(with_obstacles)
    assert comp.agents >= MIN_AGENTS
    assert comp.rejected <= 0.1 * SCENES_PER_KIND
    sizes = [s.n for s in comp.scenes]
    assert min(sizes) <= 5 and max(sizes) >= 100
    if with_obstacles:
        assert all(s.polygons for s in comp.scenes)
        kept = [s for s in comp.scenes if s.n]
        clear = [clear_of_obstacles(s.positions, s.params["radius"], s.polygons, 0.0) for s in kept]
        assert all(c.all() for c in clear)


@pytest.mark.parametrize("with_obstacles", KINDS)
def test_agreement_with_rvo2(with_obstacles: bool) -> None:
    """At least 99.9 % of non-overlapping agents get RVO2's velocity within 1e-4 m/s."""
    comp = comparison(with_obstacles)
    bad = comp.mismatches()
    fraction = 1.0 - len(bad) / comp.agents
    print(
        f"\nobstacles={with_obstacles}: {comp.agents} agents in {len(comp.scenes)} scenes, "
        f"{len(bad)} differ by > {TOL}, agreement {fraction:.5%}, "
        f"largest difference {max((d for *_, d in bad), default=0.0):.3g} m/s"
    )
    assert comp.agents >= MIN_AGENTS
    assert fraction >= MIN_FRACTION


def _hard_violation(lines: Array, num_obst: int, v: Array, max_speed: float) -> float:
    """Largest violation of the constraints linearProgram3 keeps hard: obstacles and the disc."""
    disc = float(np.hypot(*v)) - max_speed
    return max([disc, *violations(lines[:num_obst], v)])


def _agent_violation(lines: Array, num_obst: int, v: Array) -> float:
    """Largest violation of the agent lines (linearProgram3's objective)."""
    return float(violations(lines[num_obst:], v).max(initial=-np.inf))


def _classify(scene: Scene, sim: Any, agent: int, mine: Array, theirs: Array) -> str:
    """Why our answer for ``agent`` differs from RVO2's; raises AssertionError if unexplained.

    Kinds:
        lp3: our linearProgram2 is infeasible, and our linearProgram3 answer is at least as good
            as RVO2's (hard constraints first, then the largest agent-line violation): the minimax
            objective is flat and float32 rounding moves RVO2's point.
        lp2: our linearProgram2 is feasible and we return its exact optimum; RVO2's float32
            linearProgram2 gave up (its answer breaks a line or is further from the preference).
        near-tie: the lines differ because two neighbours (agents or obstacle edges) are closer
            to equally far than float32 resolves, so RVO2 takes them in another order.
        degenerate: the obstacle lines alone admit a single point (feasible when relaxed by 1e-9,
            empty when tightened by 1e-9: lines of several obstacles meeting at v = 0), so whether
            linearProgram1 finds it is decided by rounding; here RVO2 found it and we did not.
    """
    inputs = validate_inputs(
        scene.positions,
        scene.velocities,
        scene.pref_velocities,
        obstacles=scene.polygons,
        **scene.params,
    )
    lines, num_obst, _ = orca_lines(agent, inputs)
    theirs_lines = rvo2_lines(sim, agent)
    same = theirs_lines.shape == lines.shape and (
        not len(lines) or np.abs(theirs_lines - lines).max() <= TOL
    )
    if not same:
        assert has_distance_ties(scene, inputs.obstacles, agent), "the lines differ"
        return "near-tie"
    max_speed = float(inputs.max_speed[agent])
    pref = inputs.pref_velocities[agent]
    fail, _, _ = linear_program2(lines, len(lines), max_speed, pref[0], pref[1], False)
    hard_mine = _hard_violation(lines, num_obst, mine, max_speed)
    hard_theirs = _hard_violation(lines, num_obst, theirs, max_speed)
    if fail == len(lines):
        assert violations(lines, mine).max(initial=0.0) <= 1e-9
        assert np.hypot(*mine) <= max_speed + 1e-9
        worse = violations(lines, theirs).max(initial=0.0) > 1e-6 or hard_theirs > 1e-6
        assert worse or np.hypot(*(theirs - pref)) >= np.hypot(*(mine - pref)) - 1e-6
        return "lp2"
    if hard_mine <= max(hard_theirs, 0.0) + 1e-6:
        agent_mine = _agent_violation(lines, num_obst, mine)
        agent_theirs = _agent_violation(lines, num_obst, theirs)
        assert hard_mine < hard_theirs - 1e-6 or agent_mine <= agent_theirs + TOL
        return "lp3"
    obst = lines[:num_obst]
    assert fail < num_obst, "we break a hard line although linearProgram2 failed on an agent line"
    relaxed, _, _ = linear_program2(shifted(obst, 1e-9), num_obst, max_speed + 1e-9, *pref, False)
    tight, _, _ = linear_program2(shifted(obst, -1e-9), num_obst, max_speed - 1e-9, *pref, False)
    assert relaxed == num_obst, "the obstacle lines are infeasible, not degenerate"
    assert tight < num_obst, "the obstacle lines have room, we should have satisfied them"
    return "degenerate"


@pytest.mark.parametrize("with_obstacles", KINDS)
def test_mismatches_are_explained(with_obstacles: bool) -> None:
    """Every mismatch is an ill-conditioned linear program or a float32 near-tie (see kinds)."""
    comp = comparison(with_obstacles)
    kinds: dict[str, int] = {}
    sims: dict[int, Any] = {}
    for k, agent, _ in comp.mismatches():
        scene = comp.scenes[k]
        sim = sims.setdefault(k, rvo2_simulator(scene))
        kind = _classify(scene, sim, agent, comp.ours[k][agent], comp.rvo2[k][agent])
        kinds[kind] = kinds.get(kind, 0) + 1
    print(f"\nobstacles={with_obstacles}: mismatch kinds {kinds}")
    if not with_obstacles:
        assert "degenerate" not in kinds


@pytest.mark.parametrize("with_obstacles", KINDS)
def test_overlapping_states(with_obstacles: bool) -> None:
    """Overlapping agents: ours stays finite and within max_speed; agreement is only reported.

    RVO2's float32 arithmetic loses precision when discs overlap (and may exceed max_speed), so
    nothing is asserted about RVO2 here.
    """
    agents = agree = overlapping = 0
    for seed in range(100):
        scene = make_scene(seed, with_obstacles, overlap=True)
        prepared = prepared_or_none(scene)
        if prepared is None or scene.n < 2:
            continue
        mine = ours(scene, prepared)
        theirs = rvo2(scene)
        assert np.isfinite(mine).all()
        assert (np.hypot(*mine.T) <= scene.params["max_speed"] * (1 + 1e-12) + 1e-12).all()
        gaps = np.hypot(*(scene.positions[:, None] - scene.positions[None]).T)
        r = scene.params["radius"]
        gaps = gaps - r[:, None] - r[None]
        np.fill_diagonal(gaps, np.inf)
        overlapping += int((gaps.min(axis=1) < 0).sum())
        agents += scene.n
        agree += int((np.hypot(*(mine - theirs).T) <= TOL).sum())
    print(
        f"\noverlapping, obstacles={with_obstacles}: {agents} agents ({overlapping} overlapping), "
        f"agreement with RVO2 {agree / agents:.3%}"
    )
    assert overlapping >= 0.2 * agents


@pytest.mark.parametrize("with_obstacles", KINDS)
def test_no_agents(with_obstacles: bool) -> None:
    """N = 0 gives an empty (0, 2) float64 array, like RVO2."""
    empty = np.zeros((0, 2))
    polys = [np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])] if with_obstacles else []
    params = {
        "radius": 0.5,
        "max_speed": 1.0,
        "time_step": 0.1,
        "neighbor_dist": 5.0,
        "max_neighbors": 4,
        "time_horizon": 2.0,
        "time_horizon_obst": 2.0,
    }
    scene = Scene(empty, empty, empty, params, polys)
    result = ours(scene)
    assert result.shape == (0, 2) and result.dtype == np.float64
    assert rvo2(scene).shape == (0, 2)


@pytest.mark.parametrize("max_neighbors", [0, 10])
@pytest.mark.parametrize("max_speed", [0.0, 0.5, 2.0])
@pytest.mark.parametrize("pref", [(0.0, 0.0), (0.3, -0.2), (3.0, 4.0), (-10.0, 0.001), (0.0, -0.5)])
def test_single_agent(pref: tuple[float, float], max_speed: float, max_neighbors: int) -> None:
    """N = 1 without obstacles: the preferred velocity clipped to the max-speed disc."""
    p = f32(np.array([pref]))
    params = {
        "radius": 0.4,
        "max_speed": max_speed,
        "time_step": 0.1,
        "neighbor_dist": 10.0,
        "max_neighbors": max_neighbors,
        "time_horizon": 2.0,
        "time_horizon_obst": 2.0,
    }
    scene = Scene(f32([[1.5, -2.25]]), f32([[0.7, 0.1]]), p, params, [])
    norm = np.hypot(*p[0])
    expected = p if norm <= max_speed else p / norm * max_speed
    np.testing.assert_allclose(ours(scene), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rvo2(scene), expected, rtol=0, atol=TOL)


@pytest.mark.parametrize("seed", range(12))
def test_prepared_obstacles_match_plain_sequence(seed: int) -> None:
    """Obstacles given once as PreparedObstacles give bit-identical results, reused or not."""
    scene = make_scene(seed, True)
    prepared = prepared_or_none(scene)
    if prepared is None:
        pytest.skip("prepare_obstacles rejected this random obstacle set")
    plain = ours(scene)
    assert np.array_equal(ours(scene, prepared), plain)
    assert np.array_equal(ours(scene, prepared), plain)
    assert np.array_equal(ours(scene, tuple(scene.polygons)), plain)


def _near_ties(values: Array) -> bool:
    """Whether two values differ, but by less than float32 can resolve (relative 1e-6)."""
    v = np.sort(values)
    gaps = np.diff(v)
    return bool(((gaps > 0) & (gaps <= 1e-6 * np.abs(v[1:]))).any())


def has_distance_ties(scene: Scene, prepared: orca_env.PreparedObstacles, agent: int) -> bool:
    """Whether RVO2's float32 may order ``agent``'s neighbours differently from our float64.

    True when two candidate agent neighbours, or two obstacle edges, are nearly (not exactly)
    equally far away. Exact ties (two edges meeting at the nearest vertex) are not counted: both
    solvers compute the same number for them and order them the same way.
    """
    p = scene.positions[agent]
    d = np.sort(np.sum((scene.positions - p) ** 2, axis=1))[1:][: scene.params["max_neighbors"] + 1]
    if len(d) > 1 and (np.diff(d) <= 1e-6 * d[1:]).any():
        return True
    if prepared.num_edges == 0:
        return False
    a = prepared.points
    edge = prepared.points[prepared.next_vertex] - a
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / np.einsum("ij,ij->i", edge, edge), 0, 1)
    dist_sq = np.sum((a + t[:, None] * edge - p) ** 2, axis=1)
    reach = scene.params["time_horizon_obst"] * _of(scene, "max_speed", agent)
    reach += _of(scene, "radius", agent)
    outside = (a[:, 0] - p[0]) * edge[:, 1] - (a[:, 1] - p[1]) * edge[:, 0] < 0
    return _near_ties(dist_sq[outside & (dist_sq < reach**2 * (1 + 1e-6))])


def _of(scene: Scene, name: str, agent: int) -> float:
    """Agent ``agent``'s value of the scalar-or-(N,) parameter ``name``."""
    return float(np.broadcast_to(scene.params[name], (scene.n,))[agent])


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("with_obstacles", KINDS)
def test_lines_match_rvo2(seed: int, with_obstacles: bool) -> None:
    """Every agent's ORCA lines equal RVO2's: same count, order and values within 1e-4."""
    scene = make_scene(1000 + seed, with_obstacles)
    prepared = prepared_or_none(scene)
    if prepared is None:
        pytest.skip("prepare_obstacles rejected this random obstacle set")
    inputs = validate_inputs(
        scene.positions, scene.velocities, scene.pref_velocities, obstacles=prepared, **scene.params
    )
    sim = rvo2_simulator(scene)
    compared = 0
    for agent in range(scene.n):
        if has_distance_ties(scene, prepared, agent):
            continue
        lines, num_obst, neighbors = orca_lines(agent, inputs)
        theirs = rvo2_lines(sim, agent)
        assert lines.shape == theirs.shape, f"agent {agent}"
        assert num_obst == len(lines) - sim.get_agent_num_agent_neighbors(agent)
        assert len(neighbors) == sim.get_agent_num_agent_neighbors(agent)
        for k, j in enumerate(neighbors):
            assert sim.get_agent_agent_neighbor(agent, k) == j
        if len(lines):
            np.testing.assert_allclose(lines, theirs, rtol=0, atol=TOL, err_msg=f"agent {agent}")
        compared += 1
    assert compared >= 0.9 * scene.n
