"""Every built-in baseline for every robot of E copies of a scene at once.

A batched policy acts for every active robot of E copies of one scene (the batched
environment's :class:`~orca_env.env.observations.BatchMeasurement`) in one call per step, bit
for bit as E independent single-env policies of the same spec, each reset with its copy's seed
and called with its copy's acting robots (:data:`BATCHED_POLICIES`, :func:`make_batched_policy`):

* :class:`BatchedOrcaPolicy` (``orca``, ``orca_kf``, ``orca_cvkf``, the
  :class:`~baselines.orca_common.MeasuredOrcaPolicy` family, built by
  :func:`~baselines.registry.make_policy` from the spec, so with every option of it, e.g.
  ``dynamic_share`` or ``orca_cvkf``'s ``filter``): the filters run once on all
  E x N x Ent tracks (one policy object set up for E copies, :meth:`MeasuredOrcaPolicy.setup`;
  the filters are elementwise per track, so copies do not interact); a copy's new episode
  clears its rows (:meth:`BatchedOrcaPolicy.reset_copy`); each copy's perturbation angles come
  from its own generator, seeded as the single policy's ``reset(context, seed)`` seeds it and
  drawn in the same order (in blocks of :data:`ANGLE_BLOCK` steps ahead: the same numbers as one
  draw per step); every active robot of every copy is solved in one
  :func:`~baselines.orca_common.orca_commands` call (the views of all copies concatenated). A
  robot inactive at a step loses its tracks, as a robot the single policy is not called for; a
  copy with no active robot at a step is as a single policy not called that step: its tracks
  are dropped and its generator does not advance.
* :class:`BatchedGreedy`, :class:`BatchedPotentialField` (``greedy``, ``apf``): the single
  policy's arithmetic on the stacked rows (no state, no randomness).
* :class:`BatchedOracle` (``orca_oracle``): the copies' true state in one
  :func:`~orca_env.core.solver.solve_groups` call.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from baselines.apf import PotentialFieldPolicy
from baselines.base import BatchedPolicy, PolicyContext
from baselines.greedy import GreedyPolicy
from baselines.helpers import clip_speeds
from baselines.nonholonomic import nh_plan
from baselines.oracle import OrcaOraclePolicy, oracle_nh_inputs
from baselines.orca_common import MeasuredOrcaPolicy, nh_solver_inputs, orca_commands
from baselines.perturbation import draw_angles, rotate
from baselines.registry import BUILTIN_POLICIES, make_policy, parse_policy_spec
from orca_env.core.solver import solve_groups
from orca_env.env.observations import BatchMeasurement

BATCHED_POLICIES: tuple[str, ...] = tuple(
    name
    for name, cls in BUILTIN_POLICIES.items()
    if issubclass(cls, (MeasuredOrcaPolicy, GreedyPolicy, PotentialFieldPolicy, OrcaOraclePolicy))
)
"""The policies :func:`make_batched_policy` builds (every spec of these names)."""
ANGLE_BLOCK = 64
"""Steps of perturbation angles drawn ahead per copy (one generator call per block)."""


class BatchedEstimates(NamedTuple):
    """One step's estimates of every robot of E copies (:meth:`BatchedOrcaPolicy.track`).

    Attributes:
        batch: the step's measurements.
        copies, robots: (A,) int64, copy and robot index of each active robot, in row order.
        positions, velocities: (E, N, Ent, 2) each robot's estimates of every entity, m and
            m/s (meaningful where ``mask``).
        mask: (E, N, Ent) bool, the entities each robot avoids (False rows: inactive robots).
        margins: (E, N, Ent) m added to the entity radii, or None.
        pref_velocities: (E, N, 2) m/s, the perturbed preferred velocities (zero rows for
            inactive robots).
    """

    batch: BatchMeasurement
    copies: NDArray[np.int64]
    robots: NDArray[np.int64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    mask: NDArray[np.bool_]
    margins: NDArray[np.float64] | None
    pref_velocities: NDArray[np.float64]


class BatchedOrcaPolicy:
    """One measured-state ORCA policy for every robot of E copies of a scene (module docstring).

    Args:
        policy: a :class:`MeasuredOrcaPolicy` (its options are the batch's); this object
            takes it over (its tracks become the batch's).

    Call :meth:`reset` once, :meth:`reset_copy` whenever a copy starts an episode, then per
    step :meth:`act` (or :meth:`track` then :meth:`solve`, as the residual learner does).
    """

    def __init__(self, policy: MeasuredOrcaPolicy) -> None:
        if not isinstance(policy, MeasuredOrcaPolicy):
            raise TypeError(f"expected a MeasuredOrcaPolicy, got {type(policy).__name__}")
        self.policy = policy
        self.num_envs = 0

    @property
    def name(self) -> str:
        """The registry name of the policy (``orca``, ``orca_kf``, ``orca_cvkf``)."""
        return self.policy.name

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        """Prepare E = ``num_envs`` copies of the scene of ``context``, every track cleared.

        With ``seed``, copy k is reset as by ``reset_copy(k, seed + k)`` (the batched env's
        seeding); without, each copy's generator is unseeded until :meth:`reset_copy`.
        """
        self.policy.setup(context, num_copies=num_envs)
        self.num_envs = int(num_envs)
        self.num_robots = self.policy.num_robots
        self.num_entities = self.policy.num_entities
        self._rngs = [
            np.random.default_rng(None if seed is None else seed + k) for k in range(num_envs)
        ]
        self._angles = np.zeros((self.num_envs, ANGLE_BLOCK, self.num_robots))
        self._cursor = np.full(self.num_envs, ANGLE_BLOCK, dtype=np.int64)
        self._envs = np.arange(self.num_envs)

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        """Start copy ``copy``'s new episode: its tracks cleared and its perturbation generator
        seeded with ``seed``, as the single policy's ``reset(context, seed)`` does."""
        if not 0 <= copy < self.num_envs:
            raise IndexError(f"copy {copy} out of range for {self.num_envs} copies")
        self.policy.reset_tracks(copy)
        self._rngs[copy] = np.random.default_rng(seed)
        self._cursor[copy] = ANGLE_BLOCK

    def _draw_angles(self, acting: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N) rad: this step's angles of the copies in ``acting`` (E,) (zeros elsewhere)."""
        n, angle = self.num_robots, self.policy.perturbation
        for k in np.flatnonzero(acting & (self._cursor == ANGLE_BLOCK)).tolist():
            self._angles[k] = draw_angles(self._rngs[k], ANGLE_BLOCK * n, angle).reshape(-1, n)
            self._cursor[k] = 0
        angles = np.where(acting[:, None], self._angles[self._envs, self._cursor % ANGLE_BLOCK], 0)
        self._cursor += acting
        return angles

    def track(
        self,
        batch: BatchMeasurement,
        active: NDArray[np.bool_],
        untouched: NDArray[np.bool_] | None = None,
    ) -> BatchedEstimates:
        """Run this step's filters on every robot of every copy (call once per step).

        Args:
            batch: the step's measurements, (E, N, ...) as in :class:`BatchMeasurement`.
            active: (E, N) bool, the robots that act this step (the others lose their tracks).
            untouched: (E,) bool, copies this call leaves as they are (their tracks, kinds and
                generators; their rows of ``batch`` are not read and ``active`` must be False
                there), or None: for a step of some copies only, e.g. the final step of the
                copies whose episodes ended, taken before they restart.
        """
        if untouched is None or not untouched.any():
            return self._track(batch, active)
        active = np.where(untouched[:, None], False, active)
        state = self._track_state()
        saved = [getattr(holder, name).copy() for holder, name in state]
        kinds = self.policy.kinds.copy()
        estimates = self._track(batch, active)
        rows = np.repeat(untouched, self.num_robots * self.num_entities)
        for (holder, name), before in zip(state, saved, strict=True):
            getattr(holder, name)[rows] = before[rows]  # the filters may have made new arrays
        self.policy.kinds = np.where(untouched[:, None], kinds, self.policy.kinds)
        return estimates

    def _track_state(self) -> list[tuple[Any, str]]:
        """Where the per-track state is: (object, attribute) of every array of T = E * N * Ent
        rows held by the policy or its filters."""
        t = self.num_envs * self.num_robots * self.num_entities
        holders = [self.policy, *(v for v in vars(self.policy).values() if hasattr(v, "__dict__"))]
        return [
            (holder, name)
            for holder in holders
            for name, value in vars(holder).items()
            if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == t
        ]

    def _track(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> BatchedEstimates:
        """:meth:`track` of every copy."""
        if self.num_envs == 0:
            raise RuntimeError(f"{self.name}: call reset(context, num_envs) before act()")
        e, n, ent = self.num_envs, self.num_robots, self.num_entities
        active = np.asarray(active, dtype=np.bool_)
        if active.shape != (e, n) or batch.positions.shape != (e, n, ent, 2):
            raise ValueError(
                f"expected active ({e}, {n}) and measurements ({e}, {n}, {ent}, 2), got "
                f"{active.shape} and {batch.positions.shape}"
            )
        acting: NDArray[np.bool_] = np.any(active, axis=1)
        mask = batch.visible & active[:, :, None]
        own_commands = np.where(active[:, :, None], batch.command, 0.0)
        kinds = np.where(acting[:, None], batch.kinds, self.policy.kinds)
        z = np.ascontiguousarray(batch.positions, dtype=np.float64).reshape(-1, 2)
        pos, vel, margins = self.policy.estimate(z, mask.reshape(-1), kinds, own_commands)
        angles = self._draw_angles(acting)
        copies, robots = np.nonzero(active)
        pref = np.asarray(batch.pref_velocity, dtype=np.float64)
        if robots.size == e * n:
            prefs = rotate(pref, angles)
        else:
            prefs = np.zeros((e, n, 2))
            prefs[copies, robots] = rotate(pref[copies, robots], angles[copies, robots])
        return BatchedEstimates(
            batch=batch,
            copies=copies,
            robots=robots,
            positions=pos.reshape(e, n, ent, 2),
            velocities=vel.reshape(e, n, ent, 2),
            mask=mask,
            margins=None if margins is None else margins.reshape(e, n, ent),
            pref_velocities=prefs,
        )

    def solve(
        self, estimates: BatchedEstimates, pref_shift: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """(E, N, 2) m/s: the ORCA command of every active robot of ``estimates`` (zero rows
        for the others), in one compiled call.

        ``pref_shift`` (E, N, 2) m/s is added to each (perturbed) preferred velocity, as the
        single policy's ``solve(estimates, pref_shift)`` adds its per-agent shifts. ``solve``
        may be called more than once per :meth:`track`.
        """
        policy = self.policy
        assert policy.context is not None
        batch, copies, robots = estimates.batch, estimates.copies, estimates.robots
        e, n = self.num_envs, self.num_robots
        out = np.zeros((e, n, 2))
        if robots.size == 0:
            return out
        everyone = robots.size == e * n  # then the rows are the views, in order: no gathers

        def views(per_robot: NDArray[Any]) -> NDArray[Any]:
            """(A, ...) rows of an (E, N, ...) array, one per active robot."""
            rows = per_robot.reshape(e * n, *per_robot.shape[2:])
            return rows if everyone else rows[copies * n + robots]

        prefs = views(estimates.pref_velocities)
        if pref_shift is not None:
            prefs = prefs + views(np.asarray(pref_shift, dtype=np.float64))
        radii = np.repeat(np.asarray(batch.radii, dtype=np.float64)[None], robots.size, axis=0)
        if estimates.margins is not None:
            radii += views(estimates.margins)
        radii[np.arange(robots.size), robots] += policy.margin
        kinds = np.asarray(batch.kinds, dtype=np.int64)
        view_kinds = np.repeat(kinds, n, axis=0) if everyone else kinds[copies]
        commands = views(np.asarray(batch.command, dtype=np.float64))
        max_speeds = np.asarray(batch.max_speed, dtype=np.float64)[robots]
        hard_lines = headings = None
        own_radii = radii[np.arange(robots.size), robots]
        if policy.nh is not None:
            if batch.heading is None:
                raise ValueError(f"{self.name}: kinematics=nh needs the robots' headings")
            headings = np.asarray(batch.heading, dtype=np.float64)[copies, robots]
            radii, commands, hard_lines = nh_solver_inputs(
                policy.nh, robots, radii, view_kinds, commands, headings
            )
        velocities = orca_commands(
            robots,
            views(estimates.positions),
            views(estimates.velocities),
            views(estimates.mask),
            radii,
            view_kinds,
            commands,
            prefs,
            max_speeds,
            policy.dynamic_share,  # the instance's (the spec's option)
            policy.context.scene.orca,
            batch.time_step,
            policy.obstacles,
            policy.hard_noncooperative,
            hard_lines,
        )
        if policy.nh is not None:
            assert headings is not None
            own_positions = views(estimates.positions)[np.arange(robots.size), robots]
            velocities = policy.nh.commands(
                velocities, headings, max_speeds, own_positions, own_radii
            )
        out[copies, robots] = velocities
        return out

    def act(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) m/s: one ORCA command per active robot (zero rows for the others);
        :meth:`track` then :meth:`solve`."""
        return self.solve(self.track(batch, active))


class BatchedGreedy:
    """``greedy`` for every robot of E copies: the preferred velocities clipped to the max
    speed, as :class:`~baselines.greedy.GreedyPolicy` gives them."""

    name = GreedyPolicy.name

    def __init__(self, policy: GreedyPolicy) -> None:
        self.policy = policy

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        """Nothing to prepare (no state, no randomness)."""

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        """Nothing to clear."""

    def act(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) m/s: every active robot's clipped preferred velocity (zeros else)."""
        e, n = active.shape
        speeds = np.tile(np.asarray(batch.max_speed, dtype=np.float64), e)
        pref = np.asarray(batch.pref_velocity, dtype=np.float64).reshape(e * n, 2)
        commands = clip_speeds(pref, speeds).reshape(e, n, 2)
        return np.where(active[:, :, None], commands, 0.0)


class BatchedPotentialField:
    """``apf`` for every robot of E copies in one call: :class:`~baselines.apf.PotentialFieldPolicy`
    on the stacked rows (it is per robot and has no state or randomness), the same commands."""

    name = PotentialFieldPolicy.name

    def __init__(self, policy: PotentialFieldPolicy) -> None:
        self.policy = policy
        self.num_envs = 0

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        """Prepare E = ``num_envs`` copies (``seed`` unused: the policy is deterministic)."""
        self.policy.reset(context)
        self.num_envs = int(num_envs)

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        """Nothing to clear (no state)."""

    def act(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) m/s: the command of every active robot (zero rows for the others)."""
        copies, robots = np.nonzero(active)
        out = np.zeros((*active.shape, 2))
        if robots.size:
            out[copies, robots] = self.policy.commands(
                robots,
                batch.positions[copies, robots],
                batch.visible[copies, robots],
                np.broadcast_to(batch.radii, (robots.size, batch.radii.shape[0])),
                batch.radius[robots],
                batch.pref_velocity[copies, robots],
                batch.max_speed[robots],
            )
        return out


class BatchedOracle:
    """``orca_oracle`` for every robot of E copies: each copy's true state solved in one
    compiled call for all copies (:func:`~orca_env.core.solver.solve_groups`), copy k's
    perturbation drawn from its own generator as the single oracle draws it, the same commands
    as E single oracles. ``reset``'s context must carry the batched env's true state
    (``world``, a :class:`~orca_env.world.batch.BatchedWorld`)."""

    name = OrcaOraclePolicy.name
    needs_true_state = True

    def __init__(self, policy: OrcaOraclePolicy) -> None:
        self.policy = policy
        self.num_envs = 0

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        """Prepare E = ``num_envs`` copies; copy k's generator seeded ``seed + k`` (None:
        unseeded until :meth:`reset_copy`)."""
        if context.world is None:
            raise ValueError("orca_oracle needs the true state: PolicyContext.world is None")
        self.world = context.world
        self.policy.nh = nh_plan(
            context.scene, self.policy.kinematics, self.policy.epsilon, self.policy.name
        )
        self.num_envs = int(num_envs)
        self._rngs = [
            np.random.default_rng(None if seed is None else seed + k) for k in range(num_envs)
        ]

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        """Start copy ``copy``'s episode: its generator seeded with ``seed``."""
        self._rngs[copy] = np.random.default_rng(seed)

    def act(self, batch: BatchMeasurement, active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) m/s: the command of every active robot (zero rows for the others); copies
        without an active robot draw nothing."""
        world, policy = self.world, self.policy
        e, n = active.shape
        pref = world.preferred_velocities()
        acting = np.flatnonzero(active.any(axis=1)).tolist()
        angles = np.zeros((e, n))
        for k in acting:
            angles[k] = draw_angles(self._rngs[k], n, policy.perturbation)
        pref = rotate(pref, angles)
        upcoming = None
        if policy.preview:
            upcoming = world.next_dynamic_velocities()
        inputs = world.orca_inputs(pref, dynamic_share=1.0, dynamic_velocities=upcoming)
        radius = inputs.radius.copy()
        radius[:, :n] += policy.margin
        inputs = inputs._replace(radius=radius, hard_noncooperative=policy.hard_noncooperative)
        if policy.nh is not None:
            inputs = oracle_nh_inputs(policy.nh, inputs, world.commands, world.headings, n)
        solved = solve_groups(inputs)[:, :n]
        if policy.nh is not None:
            rows = solved.reshape(e * n, 2)
            solved = policy.nh.commands(
                rows,
                world.headings.reshape(-1),
                np.tile(world.max_speed, e),
                world.positions.reshape(e * n, 2),
                np.tile(world.radius, e) + policy.margin,
            ).reshape(e, n, 2)
        return np.where(active[:, :, None], solved, 0.0)


def has_batched_form(spec: str) -> bool:
    """Whether the policy of ``spec`` has a batched form (its name in :data:`BATCHED_POLICIES`;
    the options are not checked)."""
    try:
        name, _ = parse_policy_spec(spec)
    except ValueError:
        return False
    return name in BATCHED_POLICIES


def make_batched_policy(spec: str, **kwargs: Any) -> BatchedPolicy:
    """A new batched policy of ``spec`` (``NAME`` or ``NAME:key=value[,...]``, as
    :func:`baselines.registry.make_policy` takes, for a NAME of :data:`BATCHED_POLICIES`): a
    :class:`BatchedOrcaPolicy` for the measured-state ORCA family, :class:`BatchedGreedy` for
    ``greedy``, :class:`BatchedPotentialField` for ``apf``, :class:`BatchedOracle` for
    ``orca_oracle``: each a :class:`~orca_env.env.policy.BatchedPolicy`.

    Raises:
        ValueError: a spec of another policy (e.g. ``residual:PATH``), or one
            :func:`~baselines.registry.make_policy` rejects.
    """
    name, _ = parse_policy_spec(spec)
    if name not in BATCHED_POLICIES:
        raise ValueError(
            f"policy spec {spec!r}: {name!r} has no batched form; batched policies: "
            f"{list(BATCHED_POLICIES)}"
        )
    policy = make_policy(spec, **kwargs)
    if isinstance(policy, GreedyPolicy):
        return BatchedGreedy(policy)
    if isinstance(policy, PotentialFieldPolicy):
        return BatchedPotentialField(policy)
    if isinstance(policy, OrcaOraclePolicy):
        return BatchedOracle(policy)
    assert isinstance(policy, MeasuredOrcaPolicy)
    return BatchedOrcaPolicy(policy)


def make_batched_orca_policy(spec: str, **kwargs: Any) -> BatchedOrcaPolicy:
    """:func:`make_batched_policy` for a spec of the measured-state ORCA family (``orca``,
    ``orca_kf``, ``orca_cvkf``: the residual learner's bases), typed as the
    :class:`BatchedOrcaPolicy` it is, with its :meth:`~BatchedOrcaPolicy.track` and
    :meth:`~BatchedOrcaPolicy.solve`.

    Raises:
        ValueError: a spec of another policy.
    """
    policy = make_batched_policy(spec, **kwargs)
    if not isinstance(policy, BatchedOrcaPolicy):
        raise ValueError(
            f"policy spec {spec!r}: expected a policy of the measured-state ORCA family, "
            f"got {policy.name!r}"
        )
    return policy


def policy_speed(
    spec: str = "orca_kf", scene: str = "scene3", num_envs: int = 64, steps: int = 100
) -> dict[str, float]:
    """Robot-steps per second of the policy alone: ``num_envs`` single-env policies of ``spec``
    (one ``act`` per copy) against one :class:`BatchedOrcaPolicy`, on the same recorded inputs
    (E single envs, seeds 0..E-1, stepped ``steps`` times with the single policies' commands;
    every robot acts). Best of 3 runs each, after a warm-up. Also the batched policy's time per
    robot-step split into :meth:`~BatchedOrcaPolicy.track` (filters, perturbation) and
    :meth:`~BatchedOrcaPolicy.solve` (the compiled solver call and its inputs), in us."""
    import time

    from orca_env.env.parallel import parallel_env
    from orca_env.env.policy import context_of

    envs = [parallel_env(scene) for _ in range(num_envs)]
    singles = [make_policy(spec) for _ in range(num_envs)]
    contexts = [context_of(env, p) for env, p in zip(envs, singles, strict=True)]
    inputs = [env.reset(seed=k) for k, env in enumerate(envs)]
    for k, p in enumerate(singles):
        p.reset(contexts[k], seed=k)
    recorded, batches = [], []
    for _ in range(steps):
        if not all(len(env.agents) == env.scene.num_robots for env in envs):
            break  # keep every robot acting, as the batches below assume
        recorded.append(inputs)
        batches.append(
            BatchMeasurement.stack(
                [
                    [infos[a]["measurement"] for a in env.agents]
                    for env, (_, infos) in zip(envs, inputs, strict=True)
                ]
            )
        )
        inputs = [
            (o, i)
            for o, _, _, _, i in (
                env.step(p.act(*io)) for env, p, io in zip(envs, singles, inputs, strict=True)
            )
        ]
    batched = make_batched_orca_policy(spec)
    active = np.ones((num_envs, envs[0].scene.num_robots), dtype=np.bool_)
    robot_steps = float(active.sum() * len(batches))

    def run_singles() -> float:
        for k, p in enumerate(singles):
            p.reset(contexts[k], seed=k)
        start = time.perf_counter()
        for step in recorded:
            for p, (observations, infos) in zip(singles, step, strict=True):
                p.act(observations, infos)
        return time.perf_counter() - start

    def run_batched() -> tuple[float, float]:
        batched.reset(contexts[0], num_envs, seed=0)
        tracking = solving = 0.0
        for batch in batches:
            start = time.perf_counter()
            estimates = batched.track(batch, active)
            middle = time.perf_counter()
            batched.solve(estimates)
            tracking, solving = tracking + middle - start, solving + time.perf_counter() - middle
        return tracking, solving

    run_singles(), run_batched()  # warm-up
    single = min(run_singles() for _ in range(3))
    tracking, solving = min((run_batched() for _ in range(3)), key=sum)
    return {
        "single": robot_steps / single,
        "batched": robot_steps / (tracking + solving),
        "track_us": 1e6 * tracking / robot_steps,
        "solve_us": 1e6 * solving / robot_steps,
    }
