"""Solver speed against RVO2 (pyrvo 0.4.3), side by side in one process on the same states.

Each case builds one state, then alternates timed steps of both solvers on it: ours is
``orca_velocities`` (validation included) plus the position update, RVO2's is ``do_step`` (its
k-d tree build, neighbour search, solve and update), with the state written back into the
simulator, untimed, before every step. The figure reported is the median over repetitions, and
the ratio is ours / pyrvo. Start-up (imports plus loading the compiled code from numba's on-disk
cache) and a cold compile are measured in fresh subprocesses.

Obstacle preparation (:func:`obstacle_prep_times`, :func:`tree_agreement`; run
``orca-env perf --obstacle-prep``) is timed per tree build on one convex polygon and
on random segments, with how often the fast tree's answers differ from RVO2's tree's.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.batched import make_batched_policy
from baselines.registry import make_policy
from orca_env.core.obstacles import prepare_obstacles
from orca_env.core.solver import AgentParams, orca_velocities
from orca_env.env.parallel import parallel_env
from orca_env.env.policy import PolicyContext, context_of
from orca_env.env.single_agent import orca_on_true_state
from orca_env.env.vector import orca_on_true_state_batch, vector_env
from orca_env.reference.pyrvo_adapter import make_simulator, set_pref_velocities
from orca_env.reporting import format_perf, perf_growth

PARAMS: AgentParams = {
    "radius": 0.5,
    "max_speed": 2.0,
    "time_step": 0.25,
    "neighbor_dist": 10.0,
    "max_neighbors": 10,
    "time_horizon": 5.0,
    "time_horizon_obst": 5.0,
}
"""Agent parameters of every case (RVO2's Blocks example, with radius 0.5 m)."""


@dataclass
class PerfRow:
    """One benchmark case: milliseconds per step for both solvers."""

    n: int
    layout: str
    obstacles: int
    ours_ms: float
    pyrvo_ms: float | None

    @property
    def ratio(self) -> float | None:
        return None if self.pyrvo_ms is None else self.ours_ms / self.pyrvo_ms


def make_state(
    n: int, layout: str, with_obstacles: bool, seed: int = 0
) -> tuple[NDArray, NDArray, NDArray, list[NDArray]]:
    """(positions, velocities, pref_velocities, obstacles) of one benchmark case.

    ``random``: uniform in a square with 12 m² per agent, random velocities and preferences.
    ``circle``: on a ring 3 m apart, heading for the antipode at half speed. Obstacles: squares
    of 2 m on a lattice, one per 50 agents (at least 4), taking agents off them.
    """
    rng = np.random.default_rng(seed)
    if layout == "random":
        side = math.sqrt(12.0 * n)
        pos = rng.uniform(-side / 2, side / 2, (n, 2))
        pref = rng.uniform(-1.0, 1.0, (n, 2)) * 2.0
        vel = rng.uniform(-1.0, 1.0, (n, 2))
        extent = side / 2
    elif layout == "circle":
        ring = max(3.0 * n / (2 * math.pi), 3.0)
        angle = np.arange(n) * 2 * math.pi / max(n, 1)
        pos = ring * np.column_stack([np.cos(angle), np.sin(angle)])
        pref = -pos / np.linalg.norm(pos, axis=1, keepdims=True) * 2.0
        vel = pref * 0.5
        extent = ring
    else:
        raise ValueError(f"layout must be 'random' or 'circle', got {layout!r}")
    obstacles: list[NDArray] = []
    if with_obstacles:
        count = max(4, n // 50)
        per_row = math.ceil(math.sqrt(count))
        centres = np.linspace(-0.8 * extent, 0.8 * extent, per_row)
        square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
        for cx in centres:
            for cy in centres:
                if len(obstacles) < count:
                    obstacles.append(square + np.array([cx, cy]))
        clear = np.ones(n, dtype=bool)
        for poly in obstacles:
            lo, hi = poly.min(axis=0) - 0.6, poly.max(axis=0) + 0.6
            clear &= ~((pos > lo) & (pos < hi)).all(axis=1)
        pos, vel, pref = pos[clear], vel[clear], pref[clear]
    return pos, vel, pref, obstacles


def _time_case(n: int, layout: str, with_obstacles: bool, repeats: int, use_pyrvo: bool) -> PerfRow:
    pos, vel, pref, obstacles = make_state(n, layout, with_obstacles)
    dt = float(PARAMS["time_step"])

    def ours() -> float:
        start = time.perf_counter()
        new_vel = orca_velocities(pos, vel, pref, obstacles=obstacles, **PARAMS)
        _ = pos + new_vel * dt
        return time.perf_counter() - start

    ours()  # compile or load from the cache
    sim: Any = None  # a pyrvo.RVOSimulator when use_pyrvo
    if use_pyrvo:
        sim = make_simulator(pos, vel, obstacles=obstacles, **PARAMS)
        set_pref_velocities(sim, pref)
        xy = [(float(x), float(y)) for x, y in pos]
        uv = [(float(x), float(y)) for x, y in vel]

    def theirs() -> float:
        for i in range(len(xy)):
            sim.set_agent_position(i, xy[i])
            sim.set_agent_velocity(i, uv[i])
        start = time.perf_counter()
        sim.do_step()
        return time.perf_counter() - start

    ours_t, theirs_t = [], []
    for _ in range(repeats):
        ours_t.append(ours())
        if sim is not None:
            theirs_t.append(theirs())
    return PerfRow(
        n=int(pos.shape[0]),
        layout=layout,
        obstacles=len(obstacles),
        ours_ms=statistics.median(ours_t) * 1e3,
        pyrvo_ms=statistics.median(theirs_t) * 1e3 if theirs_t else None,
    )


_STARTUP_SNIPPET = """
import time
t0 = time.perf_counter()
import numpy as np
import orca_env
p = np.random.default_rng(0).uniform(-5, 5, (20, 2))
orca_env.orca_velocities(p, np.zeros_like(p), -p, radius=0.3, max_speed=1.0, time_step=0.1,
    neighbor_dist=3.0, max_neighbors=5, time_horizon=2.0, time_horizon_obst=2.0,
    obstacles=[[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]])
print(time.perf_counter() - t0)
"""


def startup_seconds(cold: bool = False) -> tuple[float, float]:
    """(import-to-first-solve seconds inside the process, whole process wall seconds).

    ``cold`` points numba at an empty cache directory, so everything compiles.
    """
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
        start = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", _STARTUP_SNIPPET],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - start
    return float(out.stdout.strip().splitlines()[-1]), wall


def run_perf(
    sizes: tuple[int, ...] = (12, 100, 1000, 5000),
    layouts: tuple[str, ...] = ("random", "circle"),
    obstacle_modes: tuple[bool, ...] = (False, True),
    repeats: int | None = None,
    use_pyrvo: bool = True,
) -> list[PerfRow]:
    """Time every size x layout x obstacle case; ``repeats`` defaults to more for small N."""
    rows = []
    for n in sizes:
        reps = repeats if repeats is not None else max(15, min(400, 20000 // max(n, 1)))
        for layout in layouts:
            for with_obst in obstacle_modes:
                rows.append(_time_case(n, layout, with_obst, reps, use_pyrvo))
    return rows


def format_table(rows: list[PerfRow]) -> str:
    """A markdown table of the rows (:func:`orca_env.reporting.format_perf`)."""
    return format_perf(rows_as_dicts(rows))


def growth(rows: list[PerfRow], small: int = 1000, large: int = 5000) -> list[str]:
    """Lines saying how ours grows from ``small`` to ``large`` agents, per layout and obstacles
    (:func:`orca_env.reporting.perf_growth`)."""
    return perf_growth(rows_as_dicts(rows), small, large)


def rows_as_dicts(rows: list[PerfRow]) -> list[dict]:
    """JSON-ready rows with the ratio included."""
    return [{**asdict(r), "ratio": r.ratio} for r in rows]


def env_steps_per_second(
    scene: str = "scene3", steps: int = 3000, seed: int = 0
) -> dict[str, float]:
    """Robot-steps per second of the parallel env with ORCA commands for every robot.

    One solver call per step computes every robot's command from the true state
    (:func:`orca_env.env.single_agent.orca_on_true_state`); no rendering. Episodes are reset
    when they end. Returns robot-steps/s with and without the solver, and the robot count.
    """
    env = parallel_env(scene)
    n = env.scene.num_robots

    def run(use_solver: bool) -> float:
        env.reset(seed=seed)
        zero = np.zeros(2)
        robot_steps = 0
        start = time.perf_counter()
        for _ in range(steps):
            if not env.agents:
                env.reset()
            if use_solver:
                commands = orca_on_true_state(env)
                actions = {a: commands[env.agent_name_mapping[a]] for a in env.agents}
            else:
                actions = {a: zero for a in env.agents}
            robot_steps += len(actions)
            env.step(actions)
        return robot_steps / (time.perf_counter() - start)

    run(True)  # warm-up: compile or load the solver
    return {"robots": n, "with_orca": run(True), "env_only": run(False)}


def policy_steps_per_second(
    scene: str = "scene3", policy: str = "orca", steps: int = 3000, seed: int = 0
) -> float:
    """Robot-steps per second of the parallel env driven by the policy of spec ``policy`` in the
    bench's rollout loop (the policy's ``act``, then ``env.step``); episodes are reset when they
    end, and a first short run warms up the compiled code."""
    env = parallel_env(scene)
    controller = make_policy(policy)

    def run(count: int) -> float:
        observations, infos = env.reset(seed=seed)
        controller.reset(context_of(env, controller), seed=seed)
        robot_steps = 0
        start = time.perf_counter()
        for _ in range(count):
            if not env.agents:
                observations, infos = env.reset()
                controller.reset(context_of(env, controller))
            actions = controller.act(observations, infos)
            robot_steps += len(actions)
            observations, _, _, _, infos = env.step(actions)
        return robot_steps / (time.perf_counter() - start)

    run(min(steps, 50))
    return run(steps)


VECTOR_DRIVES = ("zero", "orca")
"""How :func:`vector_steps_per_second` drives the robots besides a batched policy: zero
commands, or ORCA on the true state for every robot of every copy (one solver call per step)."""


def vector_steps_per_second(
    scene: str = "scene3",
    num_envs: int = 64,
    steps: int = 300,
    seed: int = 0,
    drive: str = "zero",
) -> float:
    """Robot-steps per second of ``vector_env(scene, num_envs, info_format="none")`` driven by
    ``drive``: one of :data:`VECTOR_DRIVES` (``"orca"`` is
    :func:`~orca_env.env.vector.orca_on_true_state_batch`, the batched form of the single env's
    ORCA row), or the spec of a policy with a batched form
    (:func:`baselines.batched.make_batched_policy`, acting on the env's ``measurements``).
    Robot-steps are the robots acting in each step, summed; copies reset themselves, and a
    batched policy restarts a copy's episode with the copy's seed.

    Raises:
        ValueError: a ``drive`` that is neither (the message lists both).
    """
    policy = None
    if drive not in VECTOR_DRIVES:
        try:
            policy = make_batched_policy(drive)
        except ValueError as error:
            raise ValueError(f"drive must be one of {list(VECTOR_DRIVES)} or {error}") from None
    env = vector_env(scene, num_envs, info_format="none")
    env.reset(seed=seed)
    zero = np.zeros((num_envs, env.num_robots, 2))
    if policy is not None:
        world = env.world if getattr(policy, "needs_true_state", False) else None
        context = PolicyContext(env.scene, env.entity_names, env.num_robots, world)
        policy.reset(context, num_envs, seed=seed)

    def commands() -> NDArray[np.float64]:
        if policy is not None:
            for k in env.ended.tolist():
                policy.reset_copy(k, env.episode_seeds[k])
            return policy.act(env.measurements, env.active)
        return orca_on_true_state_batch(env) if drive == "orca" else zero

    env.step(commands())  # warm-up
    robot_steps = 0
    start = time.perf_counter()
    for _ in range(steps):
        robot_steps += int(env.active.sum())
        env.step(commands())
    return robot_steps / (time.perf_counter() - start)


VMAS_INSTALL = "pip install vmas==1.5.2 gym==0.26.2 six"
"""What ``perf-env --vmas`` needs (VMAS is a peer measured side by side, not a dependency)."""


def vmas_steps_per_second(num_envs: int = 1024, num_agents: int = 12, steps: int = 20) -> float:
    """Agent-steps per second of VMAS's ``navigation`` scenario (``num_agents`` agents,
    ``num_envs`` batched environments, torch on the CPU with one thread, zero actions): the
    peer the batched env is compared with.

    Raises:
        ImportError: VMAS is not installed (the message says how: :data:`VMAS_INSTALL`).
    """
    try:
        import torch
        import vmas
    except ImportError as error:
        raise ImportError(f"perf-env --vmas needs VMAS and torch: {VMAS_INSTALL}") from error
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = vmas.make_env(
            "navigation",
            num_envs=num_envs,
            device="cpu",
            continuous_actions=True,
            n_agents=num_agents,
        )
        env.reset()
        actions = [torch.zeros(num_envs, 2) for _ in range(num_agents)]
        for _ in range(3):  # warm-up
            env.step(actions)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        return num_envs * num_agents * steps / (time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)


@dataclass
class ScaleRow:
    """Throughput of one policy driving a (large) scene: the rollout loop's figures.

    Attributes:
        policy: the policy spec. robots: N.
        robot_steps_per_second: acting robots summed over the timed steps, per second.
        steps_per_second: env steps per second (policy and env together).
        env_ms, policy_ms: mean wall time per step of ``env.step`` and of ``policy.act``, ms.
    """

    policy: str
    robots: int
    robot_steps_per_second: float
    steps_per_second: float
    env_ms: float
    policy_ms: float


def scale_steps_per_second(
    scene: str, policy: str = "orca", steps: int = 20, seed: int = 0, **options: Any
) -> ScaleRow:
    """:class:`ScaleRow` of ``parallel_env(scene, **options)`` driven by the policy of spec
    ``policy`` (the bench's rollout loop), timed over ``steps`` steps after two untimed ones
    (numba's compile or cache load excluded); no trajectory is recorded, episodes are reset
    when they end. For the scale figures, e.g. ``scene="random", num_robots=10_000,
    sensing_neighbors=16``."""
    env = parallel_env(scene, record_trajectory=False, **options)
    controller = make_policy(policy)
    observations, infos = env.reset(seed=seed)
    controller.reset(context_of(env, controller), seed=seed)
    env_s = policy_s = 0.0
    robot_steps = 0
    for step in range(steps + 2):
        if not env.agents:
            observations, infos = env.reset()
            controller.reset(context_of(env, controller))
        start = time.perf_counter()
        actions = controller.act(observations, infos)
        middle = time.perf_counter()
        observations, _, _, _, infos = env.step(actions)
        end = time.perf_counter()
        if step >= 2:
            policy_s += middle - start
            env_s += end - middle
            robot_steps += len(actions)
    total = env_s + policy_s
    return ScaleRow(
        policy=policy,
        robots=env.scene.num_robots,
        robot_steps_per_second=robot_steps / total,
        steps_per_second=steps / total,
        env_ms=1e3 * env_s / steps,
        policy_ms=1e3 * policy_s / steps,
    )


BATCHED_SCALE_COPIES = 64
"""Copies of :func:`batched_scale_row` in ``perf-env`` with scene options, unless
``--num-envs`` gives others."""


def batched_scale_row(
    scene: str,
    policy: str,
    num_envs: int = 64,
    steps: int = 50,
    seed: int = 0,
    **options: Any,
) -> ScaleRow:
    """:class:`ScaleRow` of ``vector_env(scene, num_envs, info_format="none", **options)``
    driven by the batched form of ``policy`` (:func:`baselines.batched.make_batched_policy`,
    on the env's ``measurements``), timed over ``steps`` batched steps after two untimed ones;
    copies reset themselves, a copy's new episode restarts the policy's copy with its seed.
    ``env_ms`` and ``policy_ms`` are per batched step of all copies. Its ``policy`` reads
    ``SPEC (vector_env, E copies)``."""
    env = vector_env(scene, num_envs, info_format="none", **options)
    batched = make_batched_policy(policy)
    env.reset(seed=seed)
    world = env.world if getattr(batched, "needs_true_state", False) else None
    batched.reset(PolicyContext(env.scene, env.entity_names, env.num_robots, world), num_envs, seed)
    env_s = policy_s = 0.0
    robot_steps = 0
    for step in range(steps + 2):
        for k in env.ended.tolist():
            batched.reset_copy(k, env.episode_seeds[k])
        acting = int(env.active.sum())
        start = time.perf_counter()
        commands = batched.act(env.measurements, env.active)
        middle = time.perf_counter()
        env.step(commands)
        end = time.perf_counter()
        if step >= 2:
            policy_s += middle - start
            env_s += end - middle
            robot_steps += acting
    total = env_s + policy_s
    return ScaleRow(
        policy=f"{policy} (vector_env, {num_envs} copies)",
        robots=env.num_robots,
        robot_steps_per_second=robot_steps / total,
        steps_per_second=steps / total,
        env_ms=1e3 * env_s / steps,
        policy_ms=1e3 * policy_s / steps,
    )


def format_scale(
    scene: str, options: dict[str, Any], rows: list[ScaleRow], pyrvo_loop: float | None
) -> str:
    """A markdown table of :class:`ScaleRow` figures with each one's ratio to R
    (``pyrvo_loop``, agent-steps/s of :func:`pyrvo_loop_steps_per_second` with 12 agents;
    None when pyrvo is not installed)."""
    given = ", ".join(f"{k}={v}" for k, v in options.items())
    lines = [
        f"{scene} ({given})",
        "",
        "| policy | robots | robot-steps per second | x R | steps per second | env step (ms) "
        "| policy act (ms) |",
        "|:--|--:|--:|--:|--:|--:|--:|",
    ]
    for r in rows:
        ratio = "-" if pyrvo_loop is None else f"{r.robot_steps_per_second / pyrvo_loop:.2f}"
        lines.append(
            f"| {r.policy} | {r.robots:,} | {r.robot_steps_per_second:,.0f} | {ratio} "
            f"| {r.steps_per_second:.1f} | {r.env_ms:.1f} | {r.policy_ms:.1f} |"
        )
    lines.append(
        "| R: bare Python loop around pyrvo, 12 agents | 12 | "
        + (
            "pyrvo not installed | - | | | |"
            if pyrvo_loop is None
            else f"{pyrvo_loop:,.0f} | 1.00 | | | |"
        )
    )
    return "\n".join(lines)


def pyrvo_loop_steps_per_second(num_agents: int = 12, steps: int = 3000) -> float:
    """Agent-steps per second of a bare Python loop around pyrvo (set preferences, do_step)."""
    angle = np.arange(num_agents) * 2 * math.pi / num_agents
    pos = 2.0 * np.column_stack([np.cos(angle), np.sin(angle)])
    sim = make_simulator(
        pos,
        np.zeros_like(pos),
        radius=0.1,
        max_speed=0.94,
        time_step=0.05,
        neighbor_dist=4.0,
        max_neighbors=10,
        time_horizon=2.0,
        time_horizon_obst=2.0,
    )
    goals = [(-float(x), -float(y)) for x, y in pos]
    start = time.perf_counter()
    for _ in range(steps):
        for i in range(num_agents):
            p = sim.get_agent_position(i).to_tuple()
            sim.set_agent_pref_velocity(i, (goals[i][0] - p[0], goals[i][1] - p[1]))
        sim.do_step()
    return num_agents * steps / (time.perf_counter() - start)


def convex_polygon(vertices: int, radius: float = 10.0) -> NDArray[np.float64]:
    """(vertices, 2) regular polygon, counter-clockwise, m: the worst case of RVO2's tree build
    (every edge has all others on its left, so the tree is a chain)."""
    angle = np.arange(vertices) * 2.0 * math.pi / vertices
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def random_segments(count: int, seed: int = 0) -> list[NDArray[np.float64]]:
    """``count`` segments of 0.2 to 1.5 m at random places and angles (crossing freely), in a
    square of 9 m^2 per segment: a map of wall pieces, as from an occupancy grid."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, 3.0 * math.sqrt(count), (count, 2))
    angle = rng.uniform(0.0, 2.0 * math.pi, count)
    direction = np.column_stack([np.cos(angle), np.sin(angle)])
    end = start + rng.uniform(0.2, 1.5, (count, 1)) * direction
    return [np.array([a, b]) for a, b in zip(start, end, strict=True)]


OBSTACLE_PREP_CASES: dict[str, Any] = {
    "polygon, 100 vertices": lambda: [convex_polygon(100)],
    "polygon, 1,000 vertices": lambda: [convex_polygon(1000)],
    "polygon, 2,000 vertices": lambda: [convex_polygon(2000)],
    "10,000 random segments": lambda: random_segments(10_000),
}
"""The maps :func:`obstacle_prep_times` times: one convex polygon, and wall pieces."""


@dataclass
class ObstaclePrepRow:
    """Seconds ``prepare_obstacles`` takes for one map with each tree build."""

    case: str
    input_edges: int
    auto_build: str
    seconds: dict[str, float]
    edges_after_splits: dict[str, int]


def obstacle_prep_times(
    cases: tuple[str, ...] = tuple(OBSTACLE_PREP_CASES), builds: tuple[str, ...] = ("rvo2", "fast")
) -> list[ObstaclePrepRow]:
    """Time ``prepare_obstacles(map, tree=build)`` (validation, edge list, tree) per case."""
    for build in builds:  # compile or load from the cache
        prepare_obstacles([convex_polygon(5)], tree=build)
    rows = []
    for case in cases:
        polygons = OBSTACLE_PREP_CASES[case]()
        seconds, edges = {}, {}
        for build in builds:
            start = time.perf_counter()
            prepared = prepare_obstacles(polygons, tree=build)
            seconds[build] = time.perf_counter() - start
            edges[build] = prepared.num_edges
        rows.append(
            ObstaclePrepRow(
                case=case,
                input_edges=sum(len(p) for p in polygons),
                auto_build=prepare_obstacles(polygons).tree_build,
                seconds=seconds,
                edges_after_splits=edges,
            )
        )
    return rows


def format_obstacle_prep(rows: list[ObstaclePrepRow]) -> str:
    """A markdown table of :func:`obstacle_prep_times` rows."""
    builds = list(rows[0].seconds) if rows else []
    head = ["map", "input edges", *(f"tree={b} s" for b in builds)]
    head += [*(f"edges after splits ({b})" for b in builds), "tree=auto picks"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r.case, f"{r.input_edges:,}", *(f"{r.seconds[b]:.3f}" for b in builds)]
        cells += [*(f"{r.edges_after_splits[b]:,}" for b in builds), r.auto_build]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tree_agreement(maps: int = 20, agents: int = 200, seed: int = 0) -> dict[str, float]:
    """How the solver's answers with the fast tree differ from those with RVO2's exact tree.

    Each map has 100 to 400 random segments (200 to 800 edges, so both trees build quickly and
    differ); ``agents`` agents at random places off the segments (10 cm clear), random
    velocities and preferences, :data:`PARAMS`. Returns the agents compared, the share whose
    velocity differs at all, the share differing by more than 1e-6 m/s, the largest difference
    (m/s) and the share of maps whose trees differ; and, for scale, the same shares for RVO2's
    exact tree built from the same segments listed in another order (RVO2's tree depends on
    the order: it takes the first of the best split edges).
    """
    rng = np.random.default_rng(seed)
    compared = differ = differ_big = trees_differ = reorder_differ = reorder_big = 0
    largest = reorder_largest = 0.0
    radius = float(PARAMS["radius"])
    for k in range(maps):
        segments = random_segments(int(rng.integers(100, 401)), seed=seed * 1000 + k)
        side = 3.0 * math.sqrt(len(segments))
        pos = rng.uniform(0.0, side, (4 * agents, 2))
        a = np.array([s[0] for s in segments])
        e = np.array([s[1] - s[0] for s in segments])
        t = np.clip(
            np.einsum("nmk,mk->nm", pos[:, None, :] - a[None], e) / (e * e).sum(axis=1), 0.0, 1.0
        )
        gap = np.hypot(*(pos[:, None, :] - a[None] - t[..., None] * e[None]).transpose(2, 0, 1))
        pos = pos[gap.min(axis=1) > radius + 0.1][:agents]
        vel = rng.uniform(-1.0, 1.0, pos.shape)
        pref = rng.uniform(-2.0, 2.0, pos.shape)
        exact = prepare_obstacles(segments, tree="rvo2")
        fast = prepare_obstacles(segments, tree="fast")
        trees_differ += not np.array_equal(exact.tree_vertex, fast.tree_vertex)
        v_exact = orca_velocities(pos, vel, pref, obstacles=exact, **PARAMS)
        v_fast = orca_velocities(pos, vel, pref, obstacles=fast, **PARAMS)
        diff = np.hypot(*(v_exact - v_fast).T)
        compared += len(pos)
        differ += int((diff > 0.0).sum())
        differ_big += int((diff > 1e-6).sum())
        largest = max(largest, float(diff.max(initial=0.0)))
        shuffled = [segments[i] for i in rng.permutation(len(segments))]
        v_reordered = orca_velocities(pos, vel, pref, obstacles=shuffled, **PARAMS)
        diff = np.hypot(*(v_exact - v_reordered).T)
        reorder_differ += int((diff > 0.0).sum())
        reorder_big += int((diff > 1e-6).sum())
        reorder_largest = max(reorder_largest, float(diff.max(initial=0.0)))
    return {
        "agents": compared,
        "differ_share": differ / max(compared, 1),
        "differ_over_1e-6_share": differ_big / max(compared, 1),
        "largest_difference": largest,
        "maps_with_different_trees": trees_differ / max(maps, 1),
        "reordered_differ_share": reorder_differ / max(compared, 1),
        "reordered_differ_over_1e-6_share": reorder_big / max(compared, 1),
        "reordered_largest_difference": reorder_largest,
    }


def obstacle_prep_report() -> str:
    """The obstacle-preparation table and the fast tree's agreement with RVO2's, as text."""
    lines = [format_obstacle_prep(obstacle_prep_times())]
    agreement = tree_agreement()
    lines.append(
        f"fast tree vs RVO2's on {agreement['agents']:,} agents in 20 random maps of 200 to 800 "
        f"edges ({agreement['maps_with_different_trees']:.0%} of the trees differ): "
        f"{agreement['differ_share']:.3%} of the velocities differ, "
        f"{agreement['differ_over_1e-6_share']:.3%} by more than 1e-6 m/s, at most by "
        f"{agreement['largest_difference']:.3g} m/s; RVO2's own tree, the segments listed in "
        f"another order: {agreement['reordered_differ_share']:.3%}, "
        f"{agreement['reordered_differ_over_1e-6_share']:.3%}, at most "
        f"{agreement['reordered_largest_difference']:.3g} m/s"
    )
    return "\n".join(lines)
