"""E copies of a scene as one batched environment: arrays (E, N, ...) in and out.

:func:`vector_env` builds a :class:`OrcaVectorEnv`. This first form steps the E copies (each an
:class:`~orca_env.env.parallel.OrcaParallelEnv`) one after another in Python, through their
public ``reset`` / ``step``, so every copy is exactly the single env; a compiled step of all
copies at once is to replace the loop without changing what is returned.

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

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.parallel import (
    OrcaParallelEnv,
    check_action,
    check_reset_options,
    check_seed,
    parallel_env,
)
from orca_env.scenes.spec import Scene

__all__ = ["FINAL_INFO_KEY", "FINAL_OBS_KEY", "OrcaVectorEnv", "vector_env"]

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
        envs: the E copies (:class:`OrcaParallelEnv`), for their metrics, trajectories and
            rendering; stepping or resetting them directly breaks the batch's bookkeeping.
        single_observation_space, single_action_space: one robot's spaces (the single env's).
        observation_space, action_space: the batch's, shapes (E, N, D) and (E, N, 2).
        active: (E, N) bool, the robots that act on the next step (in their copy's ``agents``).
        base_seed: ``s`` of the last ``reset`` (drawn when it was None); None before it.
        episode_counts: (E,) int64, episodes started by each copy since the last ``reset``
            (1 right after it).
        episode_seeds: E Python ints, the seed of each copy's running episode.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, scene: str | Scene = "scene3", num_envs: int = 1, **options: Any) -> None:
        if (
            not isinstance(num_envs, (int, np.integer))
            or isinstance(num_envs, (bool, np.bool_))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.envs: list[OrcaParallelEnv] = [
            parallel_env(scene, **options) for _ in range(self.num_envs)
        ]
        first = self.envs[0]
        self.possible_agents: list[str] = list(first.possible_agents)
        self.num_robots = len(self.possible_agents)
        self._row = first.agent_name_mapping
        self.single_observation_space = first.observation_space(self.possible_agents[0])
        self.single_action_space = first.action_space(self.possible_agents[0])
        self.obs_dim = int(self.single_observation_space.shape[0])
        e, n = self.num_envs, self.num_robots
        s = float(first.scene.max_speed)
        self.observation_space = spaces.Box(-np.inf, np.inf, (e, n, self.obs_dim), np.float32)
        self.action_space = spaces.Box(-s, s, (e, n, 2), np.float32)
        self.active = np.zeros((e, n), dtype=bool)
        self.base_seed: int | None = None
        self.episode_counts = np.zeros(e, dtype=np.int64)
        self.episode_seeds: list[int] = [0] * e
        self.render_mode = first.render_mode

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

    def _start_episode(self, k: int, obs: NDArray[np.float32]) -> dict[str, dict[str, Any]]:
        """Reset copy k with its next episode's seed; write its first observations into
        ``obs[k]``; its reset infos."""
        seed = self.episode_seed(k, int(self.episode_counts[k]))
        self.episode_counts[k] += 1
        self.episode_seeds[k] = seed
        env = self.envs[k]
        observations, infos = env.reset(seed=seed)
        rows = [self._row[a] for a in observations]
        obs[k, rows] = np.stack(list(observations.values()))
        self._mark_active(k)
        return infos

    def _mark_active(self, k: int) -> None:
        """``active[k]``: True for the robots copy k still has in its ``agents``."""
        self.active[k] = False
        self.active[k, [self._row[a] for a in self.envs[k].agents]] = True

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
        obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        infos = [self._start_episode(k, obs) for k in range(self.num_envs)]
        return obs, infos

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
        bad = ~np.isfinite(arr).all(axis=2) & self.active
        if bad.any():
            k, j = (int(x) for x in np.argwhere(bad)[0])
            check_action(f"{self.possible_agents[j]} of copy {k} (actions[{k}, {j}])", arr[k, j])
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
        commands = self._check_actions(actions)
        e, n = self.num_envs, self.num_robots
        obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        rewards = np.zeros((e, n))
        terminations = np.zeros((e, n), dtype=bool)
        truncations = np.zeros((e, n), dtype=bool)
        infos: list[dict[str, Any]] = []
        row = self._row
        for k, env in enumerate(self.envs):
            acting = env.agents
            rows: list[int] | slice = [row[a] for a in acting]
            if len(acting) == n:
                rows = slice(None)  # every robot acts: cheaper than fancy indexing
            step_obs, step_rewards, terms, truncs, step_infos = env.step(
                dict(zip(acting, commands[k, rows], strict=True))
            )
            obs[k, rows] = np.stack([step_obs[a] for a in acting])
            count = len(acting)
            rewards[k, rows] = np.fromiter((step_rewards[a] for a in acting), np.float64, count)
            terminations[k, rows] = np.fromiter((terms[a] for a in acting), np.bool_, count)
            truncations[k, rows] = np.fromiter((truncs[a] for a in acting), np.bool_, count)
            self._mark_active(k)
            if env.agents:
                infos.append(step_infos)
                continue
            final_obs = obs[k].copy()
            metrics = env.episode_metrics()
            reset_infos: dict[str, Any] = self._start_episode(k, obs)
            reset_infos[FINAL_OBS_KEY] = final_obs
            reset_infos[FINAL_INFO_KEY] = step_infos
            reset_infos[EPISODE_METRICS_KEY] = metrics
            infos.append(reset_infos)
        return obs, rewards, terminations, truncations, infos

    def close(self) -> None:
        """Close every copy."""
        for env in self.envs:
            env.close()


def vector_env(scene: str | Scene = "scene3", num_envs: int = 1, **options: Any) -> OrcaVectorEnv:
    """``num_envs`` copies of ``scene`` (a name, TOML path or Scene) as one batched env; every
    option of :func:`~orca_env.env.parallel.parallel_env` is accepted and given to each copy.
    See :class:`OrcaVectorEnv`.

    Raises:
        ValueError: ``num_envs`` not an int >= 1; TypeError / ValueError: a bad option (the
            single env's messages).
    """
    return OrcaVectorEnv(scene, num_envs, **options)
