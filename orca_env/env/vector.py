"""E copies of a scene as one batched environment: arrays (E, N, ...) in and out.

:func:`vector_env` builds a :class:`OrcaVectorEnv`: the copies' true state stacked
(:class:`~orca_env.world.batch.BatchedWorld`), and every part of the single env's step (sensing,
observations, rewards, metrics, infos) run once for all copies with the same operations, so
copy k is bit for bit :class:`~orca_env.env.parallel.OrcaParallelEnv` with its seed and actions.
Each copy's random numbers come from its own generator, in the single env's order.

The semantics (docs/environment.md, "The batched environment"):

* Seeds: ``reset(seed=s)`` starts copy k's episode 0 with seed ``s + k``; its e-th episode
  (e = 1, 2, ... by autoreset) has seed ``s + k + e * E``, so the copies play the episodes of
  seeds s, s + 1, s + 2, ... of the single env without repeats. ``seed=None`` draws ``s`` from
  fresh OS entropy (``base_seed`` tells it).
* Autoreset: Gymnasium's ``AutoresetMode.SAME_STEP``, per copy. A copy's episode ends at the
  step where its last robots terminate or are truncated; in that same step it is reset, its
  rows of the returned observations are the new episode's first, its rewards and flags are
  those of the ending step, and ``infos[k]`` holds the reset's infos plus ``"final_obs"``,
  ``"final_info"`` and ``"episode_metrics"``.
* Finished robots (terminated or truncated while their copy goes on) keep their row: the step
  they end returns their final observation with the flag set; on later steps of the episode the
  row is inactive (``active[k, j]`` False): observation zeros, reward 0, both flags False, and
  its action is ignored (not even checked).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from itertools import compress
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from orca_env.core.proximity import fill_neighbor_observations_batch
from orca_env.core.solver import solve_groups
from orca_env.env.metrics import EPISODE_METRICS_KEY, EpisodeAccumulator, optimal_path_lengths
from orca_env.env.observations import (
    ENTITY_FIELDS,
    KIND_PARKED,
    BatchMeasurement,
    Measurement,
    fill_heading,
    push_history,
)
from orca_env.env.parallel import (
    OrcaParallelEnv,
    check_action,
    check_reset_options,
    check_seed,
)
from orca_env.env.rewards import StepOutcome, step_outcome, step_rewards, task_snapshot
from orca_env.scenes import tasks
from orca_env.scenes.spec import Scene
from orca_env.world.batch import BatchedWorld

__all__ = [
    "FINAL_INFO_KEY",
    "FINAL_OBS_KEY",
    "OrcaVectorEnv",
    "orca_on_true_state_batch",
    "vector_env",
]

FINAL_OBS_KEY = "final_obs"
"""``infos[k]`` key, at copy k's autoreset: (N, D) float32 observations of the ending step (the
final observation of each robot that ended in it, zeros for robots that had ended before)."""
FINAL_INFO_KEY = "final_info"
"""``infos[k]`` key, at copy k's autoreset: the ending step's infos (agent -> info dict), as the
single env returned them."""


class OrcaVectorEnv:
    """``num_envs`` copies of a scene stepped together (module docstring: seeds, autoreset,
    finished robots).

    Attributes:
        num_envs: E, the number of copies.
        num_robots: N, robots per copy (every copy has the scene's robots).
        possible_agents: the N agent names; row j of every array is ``possible_agents[j]``.
        entity_names: the names of one copy's measured entities (the single env's).
        scene: the scene every copy runs (options applied).
        world: the copies' true state (:class:`~orca_env.world.batch.BatchedWorld`), for
            policies allowed the true state (the oracle); do not change it.
        single_observation_space, single_action_space: one robot's spaces (the single env's).
        observation_space, action_space: the batch's, shapes (E, N, D) and (E, N, 2).
        active: (E, N) bool, the robots that act on the next step (in their copy's ``agents``).
        num_steps: (E,) int64, steps of each copy's running episode.
        base_seed: ``s`` of the last ``reset`` (drawn when it was None); None before it.
        episode_counts: (E,) int64, episodes started by each copy since the last ``reset``
            (1 right after it).
        episode_seeds: E Python ints, the seed of each copy's running episode.
        last_step: the last step's :class:`~orca_env.env.rewards.StepOutcome`, (E, N) arrays
            (None after ``reset``), for wrappers that shape their own reward.
        ended: (C,) int64, the copies whose episodes ended (and were reset) in the last step.
        final_measurements: their measurements at the end of those episodes (a
            :class:`~orca_env.env.observations.BatchMeasurement` of C copies, in ``ended``
            order), None when no copy ended: for policies that act on a final step too.
        seed_schedule: None (seeds as in the module docstring), or a function giving the seed
            of the c-th episode started since ``reset`` (c = 0, 1, ... counted over the copies
            in the order they start: ``reset`` starts copies 0 to E - 1, autoresets go in copy
            order), which then replaces the seed sequence (``reset``'s seed is not used). When it
            gives None, the copy starting an episode stays idle instead (``idle``): all its rows
            inactive, its infos empty, never reset again until the next ``reset`` (a fixed list of
            episodes spread over the copies).
        idle: (E,) bool, the copies the seed schedule gave no further episode.
        episodes_started: episodes started since the last ``reset`` (over all copies).
        k_nearest, k_static, history, info_format: the single env's options.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        scene: str | Scene = "scene3",
        num_envs: int = 1,
        *,
        seed_schedule: Callable[[int], int | None] | None = None,
        **options: Any,
    ) -> None:
        if (
            not isinstance(num_envs, (int, np.integer))
            or isinstance(num_envs, (bool, np.bool_))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if options.get("render_mode") is not None:
            raise ValueError(
                "render_mode: the batched env does not render; render one copy's episode with "
                "parallel_env(scene, render_mode=...) reset with its seed (episode_seed)"
            )
        template = OrcaParallelEnv(scene, **options)  # every option checked as the single env
        if template.scene.sensing_neighbors is not None:
            raise ValueError(
                "sensing_neighbors: the batched env measures every entity; use parallel_env for "
                "a bounded measurement"
            )
        self.num_envs = e = int(num_envs)
        self.scene = template.scene
        self.k_nearest, self.k_static = template.k_nearest, template.k_static
        self.history, self.info_format = template.history, template.info_format
        self.max_cycles = template.max_cycles
        self.render_mode = None
        self.world = BatchedWorld(self.scene, e)
        self.possible_agents: list[str] = list(template.possible_agents)
        self.num_robots = n = len(self.possible_agents)
        self.single_observation_space = template.observation_space(self.possible_agents[0])
        self.single_action_space = template.action_space(self.possible_agents[0])
        self.obs_dim = int(self.single_observation_space.shape[0])
        s = float(self.scene.max_speed)
        self.observation_space = spaces.Box(-np.inf, np.inf, (e, n, self.obs_dim), np.float32)
        self.action_space = spaces.Box(-s, s, (e, n, 2), np.float32)
        self.entity_names: tuple[str, ...] = tuple(template.entity_names)
        self._entity_kinds = template.entity_kinds
        self._radii = np.concatenate([self.world.radius, self.world.dynamic_radii])
        self._speed_list = self.world.max_speed.tolist()
        self._radius_list = self.world.radius.tolist()
        self._rows = np.arange(n)
        self.active = np.zeros((e, n), dtype=bool)
        self.num_steps = np.zeros(e, dtype=np.int64)
        self.base_seed: int | None = None
        self.episode_counts = np.zeros(e, dtype=np.int64)
        self.episode_seeds: list[int] = [0] * e
        self.last_step: StepOutcome | None = None
        self.ended = np.zeros(0, dtype=np.int64)
        self.final_measurements: BatchMeasurement | None = None
        self.seed_schedule = seed_schedule
        self.episodes_started = 0
        self.idle = np.zeros(e, dtype=bool)
        self._rngs: list[np.random.Generator] = [np.random.default_rng(0)] * e

    # -- episodes ---------------------------------------------------------------------------

    def episode_seed(self, copy: int, episode: int) -> int:
        """The seed of copy ``copy``'s episode ``episode`` (0 = the one ``reset`` starts):
        ``base_seed + copy + episode * num_envs``.

        Raises:
            RuntimeError: before the first ``reset()``.
        """
        if self.base_seed is None:
            raise RuntimeError("episode_seed() before reset(): there is no base seed yet")
        return self.base_seed + int(copy) + int(episode) * self.num_envs

    def _start_episode(self, k: int) -> bool:
        """Reset copy k's world, clock, rows and sums with its next episode's seed (its
        measurement and observation are the caller's); False, with the copy idle, when the
        seed schedule has no further episode."""
        if self.seed_schedule is None:
            seed = self.episode_seed(k, int(self.episode_counts[k]))
        else:
            scheduled = self.seed_schedule(self.episodes_started)
            if scheduled is None:
                self.idle[k], self.active[k] = True, False
                return False
            seed = int(scheduled)
        self.episodes_started += 1
        self.episode_counts[k] += 1
        self.episode_seeds[k] = seed
        self._rngs[k], _ = seeding.np_random(seed)
        self.world.reset_copy(k, self._rngs[k])
        self.num_steps[k] = 0
        self.active[k] = True
        self._history[k] = 0.0
        rows = self.world.rows(k)
        self._metrics.rows(rows.start, rows.stop).clear()
        return True

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[NDArray[np.float32], list[dict[str, dict[str, Any]]]]:
        """Start every copy: copy k with seed ``seed + k`` (``seed`` an int >= 0, or None to
        draw one).

        Returns:
            observations (E, N, D) float32, and infos: a list of E dicts, copy k's reset infos
            (agent -> info dict, as :class:`OrcaParallelEnv` gives them).

        Raises:
            TypeError, ValueError: a bad ``seed`` or any ``options`` key (the single env's
                checks; no reset options are read).
        """
        checked = check_seed(seed)
        check_reset_options(options)
        if checked is None:
            checked = int(np.random.default_rng().integers(2**62))
        self.base_seed = checked
        self.episode_counts[:] = 0
        self.episodes_started = 0
        self.idle[:] = False
        self.ended, self.final_measurements = np.zeros(0, dtype=np.int64), None
        e, n = self.num_envs, self.num_robots
        self._history = np.zeros((e, n, self.history, 2))
        self._metrics = EpisodeAccumulator(e * n, self.scene.time_step)
        self.last_step = None
        for k in range(e):
            self._start_episode(k)  # a copy the schedule gives no episode is idle
        copies = np.arange(e)
        self._measured, self._visible = self._measure(copies)
        self._previous, self._previous_visible = self._measured, self._visible
        self._kinds = np.empty((e, len(self._radii)), dtype=np.int64)
        self._target, self._pref = np.empty((e, n, 2)), np.empty((e, n, 2))
        obs = self._observe(copies)
        obs[self.idle] = 0.0
        return obs, self._step_infos(self.active)

    # -- one step ---------------------------------------------------------------------------

    def _check_actions(self, actions: Any) -> NDArray[np.float64]:
        """``actions`` as an (E, N, 2) float64 array; ValueError naming the argument (and the
        copy and robot of a bad command) unless finite real numbers of that shape. Rows of
        inactive robots are not checked."""
        expected = (self.num_envs, self.num_robots, 2)
        try:
            arr = np.asarray(actions)
        except (TypeError, ValueError):
            raise ValueError(
                f"actions must be an array of shape {expected} (copies, robots, 2), "
                f"got {type(actions).__name__}"
            ) from None
        if arr.dtype.kind not in "fiu":
            raise ValueError(
                f"actions must be real numbers (ints or floats, not bools, strings or complex), "
                f"got dtype {arr.dtype}"
            )
        if arr.shape != expected:
            raise ValueError(
                f"actions must have shape {expected} (copies, robots, 2), got {arr.shape}"
            )
        arr = arr.astype(np.float64, copy=False)
        if not math.isfinite(arr.sum()):  # a sum that overflows only sends finite ones here
            bad = ~np.isfinite(arr).all(axis=2) & self.active
            if bad.any():
                k, j = (int(x) for x in np.argwhere(bad)[0])
                check_action(
                    f"{self.possible_agents[j]} of copy {k} (actions[{k}, {j}])", arr[k, j]
                )
        return arr

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        list[dict[str, Any]],
    ]:
        """One step of every copy; ``actions`` (E, N, 2) velocity commands, m/s (rows of
        inactive robots ignored).

        Returns:
            observations (E, N, D) float32, rewards (E, N) float64, terminations and
            truncations (E, N) bool, and infos: a list of E dicts, copy k's step infos (agent ->
            info dict, for the robots that acted), or at its autoreset its reset infos plus
            ``"final_obs"``, ``"final_info"`` and ``"episode_metrics"``.

        Raises:
            RuntimeError: before the first ``reset()``.
            ValueError: ``actions`` not of shape (E, N, 2), not real numbers, or not finite for
                an active robot (the message names the copy and robot).
        """
        if self.base_seed is None:
            raise RuntimeError("step() before reset(): reset() was never called")
        acting = self.active
        commands = np.where(acting[:, :, None], self._check_actions(actions), 0.0)
        world, scene = self.world, self.scene
        e, n = self.num_envs, self.num_robots
        state = world.task_state
        before = task_snapshot(
            scene.task,
            state,
            world.positions.reshape(e * n, 2),
            world.starts_rows,
            world.goals_rows,
        )
        result = world.step(commands, self._rngs)
        self.num_steps += 1
        # (E, N, H, 2) made by np.zeros: the reshape is a view.
        push_history(
            self._history.reshape(e * n, self.history, 2), world.commands.reshape(e * n, 2)
        )
        self._previous, self._previous_visible = self._measured, self._visible
        everyone = np.arange(e)
        self._measured, self._visible = self._measure(everyone)
        outcome, moved, on_task = step_outcome(
            before, world.positions.reshape(e * n, 2), state, scene.task.orbit_ring, result
        )
        reward = step_rewards(outcome)
        self.last_step = StepOutcome(
            outcome.progress.reshape(e, n),
            {kind: c.reshape(e, n) for kind, c in outcome.contacts.items()},
            result.clearance.reshape(e, n),
            result.finished.reshape(e, n),
        )
        self._metrics.update(result.contacts, result.clearance, moved, on_task)
        obs = self._observe(everyone)
        done = state.done.reshape(e, n)
        rewards = np.where(acting, reward.reshape(e, n), 0.0)
        terminations = done & acting
        truncations = (self.num_steps >= self.max_cycles)[:, None] & ~done & acting
        obs[~acting] = 0.0
        self.active = acting & ~terminations & ~truncations
        infos = self._step_infos(acting)
        ended = np.flatnonzero(~self.active.any(axis=1) & ~self.idle)
        self.ended, self.final_measurements = ended, None
        if ended.size:
            self.final_measurements = self._batch_measurement(ended)
            self._autoreset(ended, obs, infos)
        return obs, rewards, terminations, truncations, infos

    def _autoreset(
        self, ended: NDArray[np.int64], obs: NDArray[np.float32], infos: list[dict[str, Any]]
    ) -> None:
        """Reset the copies ``ended`` (their episodes ended in this step): their rows of
        ``obs`` become the new episodes' first, their ``infos`` the reset infos plus the final
        observation, infos and metrics."""
        # Infos handed out hold views of this step's arrays: the resets write into copies.
        self._measured, self._visible = self._measured.copy(), self._visible.copy()
        self._previous = self._previous.copy()
        self._previous_visible = self._previous_visible.copy()
        self._kinds, self._target, self._pref = (
            self._kinds.copy(),
            self._target.copy(),
            self._pref.copy(),
        )
        finals = []
        for k in ended.tolist():
            metrics = self.episode_metrics(k)
            if self.info_format != "arrays":
                for info in infos[k].values():
                    info[EPISODE_METRICS_KEY] = metrics
            finals.append((k, obs[k].copy(), metrics))
            if not self._start_episode(k):
                obs[k] = 0.0  # idle from now on: no new episode
        started = ended[~self.idle[ended]]
        if started.size:
            measured, visible = self._measure(started)
            self._measured[started], self._visible[started] = measured, visible
            self._previous[started], self._previous_visible[started] = measured, visible
            obs[started] = self._observe(started)
        for k, final_obs, metrics in finals:
            reset_infos: dict[str, Any] = self._copy_infos(k, self.active[k])
            reset_infos[FINAL_OBS_KEY] = final_obs
            reset_infos[FINAL_INFO_KEY] = infos[k]
            reset_infos[EPISODE_METRICS_KEY] = metrics
            infos[k] = reset_infos

    # -- sensing and observations -----------------------------------------------------------

    def _measure(self, copies: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(C, N, Ent, 2) measured positions and (C, N, Ent) visibility of the copies
        ``copies`` (:func:`orca_env.world.sensing.measure`, copy k drawing from its own
        generator: the same numbers and sums)."""
        true = self.world.entity_positions()
        if copies.size != self.num_envs:
            true = true[copies]
        n, scene = self.num_robots, self.scene
        c, ent = true.shape[0], true.shape[1]
        if scene.noise_std > 0.0:
            measured = np.empty((c, n, ent, 2))
            rngs = self._rngs
            for j, k in enumerate(copies.tolist()):
                rngs[k].standard_normal(out=measured[j])
            measured *= scene.noise_std
            measured += true[:, None]
        else:
            measured = np.broadcast_to(true[:, None], (c, n, ent, 2)).copy()
        if math.isfinite(scene.sensing_range):
            diff = true[:, None, :, :] - true[:, :n, None, :]
            visible = np.einsum("eijk,eijk->eij", diff, diff) <= scene.sensing_range**2
            measured[~visible] = 0.0
        else:
            visible = np.ones((c, n, ent), dtype=bool)
        return measured, visible

    def _observe(self, copies: NDArray[np.int64]) -> NDArray[np.float32]:
        """(C, N, D) observations of every robot of the copies ``copies`` from the current
        measurements (:func:`~orca_env.env.observations.build_observations`, the same
        operations); their kinds, targets and preferred velocities are kept for the infos."""
        world, scene = self.world, self.scene
        n, rows = self.num_robots, self._rows
        whole = copies.size == self.num_envs
        pick = (lambda a: a) if whole else (lambda a: a[copies])
        measured, visible = pick(self._measured), pick(self._visible)
        previous, previous_visible = pick(self._previous), pick(self._previous_visible)
        c = measured.shape[0]
        state = world.task_state
        starts, goals = world.starts, world.goals
        if not whole:
            index = (copies[:, None] * n + rows).reshape(-1)
            state = tasks.TaskState(*(getattr(state, f)[index] for f in _TASK_FIELDS))
            starts, goals = starts[copies], None if goals is None else goals[copies]
        own = measured[:, rows, rows]  # (C, N, 2): robot i's measurement of itself
        target, pref = tasks.targets_and_preferred(
            scene.task,
            state,
            own.reshape(c * n, 2),
            np.tile(world.max_speed, c),
            starts.reshape(c * n, 2),
            None if goals is None else goals.reshape(c * n, 2),
        )
        target, pref = target.reshape(c, n, 2), pref.reshape(c, n, 2)
        kinds = np.tile(self._entity_kinds, (c, 1))
        if scene.finished_robots == "parked":
            kinds[:, :n][state.done.reshape(c, n)] = KIND_PARKED
        h = self.history
        out = np.zeros((c, n, self.obs_dim))
        out[:, :, 0:2] = target - own
        out[:, :, 2:4] = pref
        out[:, :, 4 : 4 + 2 * h] = pick(self._history).reshape(c, n, -1)
        out[:, :, 4 + 2 * h] = world.max_speed
        out[:, :, 5 + 2 * h] = self._radii[:n]
        entity_offset = 6 + 2 * h
        static = world.static_map
        fill_neighbor_observations_batch(
            measured,
            previous,
            visible,
            previous_visible,
            kinds,
            self._radii,
            static.starts,
            static.ends,
            self.k_nearest,
            self.k_static,
            entity_offset,
            entity_offset + ENTITY_FIELDS * self.k_nearest,
            out,
        )
        if scene.has_heading:
            fill_heading(out, pick(world.headings))
        if whole:
            self._kinds, self._target, self._pref = kinds, target, pref
        else:
            self._kinds[copies], self._target[copies], self._pref[copies] = kinds, target, pref
        return out.astype(np.float32)

    def _step_infos(self, acting: NDArray[np.bool_]) -> list[dict[str, Any]]:
        """Every copy's infos (:meth:`_copy_infos`) for its ``acting`` (E, N) robots."""
        if self.info_format == "none":  # one pass over the flags, an empty dict per robot
            agents = self.possible_agents
            return [{agent: {} for agent in compress(agents, row)} for row in acting.tolist()]
        return [self._copy_infos(k, acting[k]) for k in range(self.num_envs)]

    def _copy_infos(self, k: int, acting: NDArray[np.bool_]) -> dict[str, Any]:
        """Copy k's infos (agent -> info dict) for its ``acting`` (N,) robots, in the single
        env's ``info_format``."""
        agents = self.possible_agents
        index = np.flatnonzero(acting).tolist()
        if self.info_format == "none":
            return {agents[i]: {} for i in index}
        n, world = self.num_robots, self.world
        t, dt = float(world.time[k]), float(self.scene.time_step)
        kinds, radii = self._kinds[k], self._radii.copy()
        full = len(index) == n
        headings: list[float | None] = (
            [float(world.headings[k, i]) for i in index]
            if self.scene.has_heading
            else [None] * len(index)
        )
        rows = zip(
            index,
            self._measured[k] if full else self._measured[k, index],
            self._visible[k] if full else self._visible[k, index],
            world.commands[k] if full else world.commands[k, index],
            self._pref[k] if full else self._pref[k, index],
            self._target[k] if full else self._target[k, index],
            headings,
            strict=True,
        )
        speeds, sizes = self._speed_list, self._radius_list
        new = tuple.__new__  # Measurement._make without its length check; fields in order
        measurements = [
            new(
                Measurement,
                (t, i, n, pos, vis, kinds, radii, cmd, pr, tg, speeds[i], sizes[i], dt, None, hd),
            )
            for i, pos, vis, cmd, pr, tg, hd in rows
        ]
        if self.info_format == "arrays":
            return {agents[m.robot]: m.as_arrays() for m in measurements}
        return {agents[m.robot]: {"measurement": m} for m in measurements}

    @property
    def measurements(self) -> BatchMeasurement:
        """Every robot's measurement of the current step (after ``reset`` / ``step``, autoresets
        included) as stacked arrays (:class:`~orca_env.env.observations.BatchMeasurement`);
        rows of inactive robots hold their last measurement. Views of the env's arrays: read,
        do not change.

        Raises:
            RuntimeError: before the first ``reset()``.
        """
        if self.base_seed is None:
            raise RuntimeError("measurements before reset(): there is no step yet")
        return self._batch_measurement(None)

    def _batch_measurement(self, copies: NDArray[np.int64] | None) -> BatchMeasurement:
        """The current measurements of every copy (views), or of ``copies`` (copies)."""
        world = self.world

        def pick(a: NDArray[Any]) -> NDArray[Any]:
            return a if copies is None else a[copies]

        return BatchMeasurement(
            time=world.time.copy() if copies is None else world.time[copies],
            positions=pick(self._measured),
            visible=pick(self._visible),
            kinds=pick(self._kinds),
            radii=self._radii,
            command=pick(world.commands),
            pref_velocity=pick(self._pref),
            target=pick(self._target),
            max_speed=world.max_speed,
            radius=world.radius,
            time_step=float(self.scene.time_step),
            heading=pick(world.headings) if self.scene.has_heading else None,
        )

    def episode_metrics(self, copy: int) -> dict[str, Any]:
        """The metrics of copy ``copy``'s running episode so far (the single env's
        :meth:`~orca_env.env.parallel.OrcaParallelEnv.episode_metrics`).

        Raises:
            RuntimeError: before the first ``reset()``.
        """
        if self.base_seed is None:
            raise RuntimeError("episode_metrics() before reset(): there is no episode yet")
        world = self.world
        rows = world.rows(copy)
        state = tasks.TaskState(*(getattr(world.task_state, f)[rows] for f in _TASK_FIELDS))
        goals = None if world.goals is None else world.goals[copy]
        optimal = optimal_path_lengths(self.scene.task, world.starts[copy], goals)
        sums = self._metrics.rows(rows.start, rows.stop)
        return sums.episode_metrics(state, float(world.time[copy]), optimal)

    def close(self) -> None:
        """Nothing to release (the batched env holds no renderer or process)."""


_TASK_FIELDS = ("phase", "swept", "last_angle", "done", "done_time")
"""The fields of :class:`~orca_env.scenes.tasks.TaskState`, in order."""


def orca_on_true_state_batch(env: OrcaVectorEnv) -> NDArray[np.float64]:
    """(E, N, 2) plain-ORCA commands for every robot of every copy from the true state, in one
    solver call (:func:`~orca_env.core.solver.solve_groups`); copy k's rows are
    :func:`~orca_env.env.single_agent.orca_on_true_state` of copy k, bit for bit."""
    world = env.world
    return solve_groups(world.orca_inputs(world.preferred_velocities()))[:, : env.num_robots]


def vector_env(
    scene: str | Scene = "scene3",
    num_envs: int = 1,
    *,
    seed_schedule: Callable[[int], int | None] | None = None,
    **options: Any,
) -> OrcaVectorEnv:
    """``num_envs`` copies of ``scene`` (a name, TOML path or Scene) as one batched env; every
    option of :func:`~orca_env.env.parallel.parallel_env` is accepted and given to each copy.
    See :class:`OrcaVectorEnv`.

    Raises:
        ValueError: ``num_envs`` not an int >= 1; TypeError / ValueError: a bad option (the
            single env's messages).
    """
    return OrcaVectorEnv(scene, num_envs, seed_schedule=seed_schedule, **options)
