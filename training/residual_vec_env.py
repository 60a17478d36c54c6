"""The residual learner's SB3 ``VecEnv`` over the batched environment: E copies, one slot a robot.

:class:`ResidualVecEnv` is what :class:`~training.vec_env.RobotSlotVecEnv` over E
:class:`~training.residual_env.ResidualParallelEnv` gives, computed for every robot of every
copy at once: the environment is :func:`orca_env.vector_env` (one batched step), the base one
batched policy (:func:`baselines.batched.make_batched_policy`: the filters and one solver call
for every robot), the corrections, commands and rewards array operations. The same inputs give
the same observations, rewards, episode ends and metrics, slot for slot (tested against the
per-environment form); only the infos are leaner (below).

Slot ``k * N + j`` is robot ``possible_agents[j]`` of copy k. Per slot, SB3's conventions, as
:class:`~training.vec_env.RobotSlotVecEnv` documents them: the step a robot terminates or is
truncated reports ``done=True`` with ``info["terminal_observation"]`` (its final learning
observation, the base velocity of its final measurement included),
``info["TimeLimit.truncated"]`` and ``info["episode"]`` (return, length, time); while the other
robots of its copy go on the slot is inactive (zero observation, action ignored, reward 0,
``done=True``, ``info["inactive"] = True``); when a copy's episode ends every slot of it carries
``info["episode_metrics"]`` and the copy restarts at once (the batched env's autoreset). Every
active slot's info holds ``"env_reward"``, the environment's own reward; the measurements are
not in the infos (the base reads them from the batched env).

Seeds: ``episode_seeds(c)`` gives the seed of the c-th episode started (over all copies, in the
order they start), which also seeds the base's perturbation for that episode, as the
per-environment form does; without it, SB3's ``seed()`` seeds the next reset (copy k gets seed
``s + k``) and later episodes follow the batched env's sequence.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv

from baselines.base import PolicyContext
from baselines.batched import BatchedEstimates, BatchedOrcaPolicy, make_batched_orca_policy
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.observations import BatchMeasurement
from orca_env.env.parallel import check_action
from orca_env.env.vector import FINAL_OBS_KEY, OrcaVectorEnv, vector_env
from orca_env.scenes.spec import Scene
from training.residual_env import ResidualConfig, RewardWeights, learning_space

__all__ = ["ResidualVecEnv", "learning_observations", "residual_commands"]


class ResidualVecEnv(VecEnv):
    """One SB3 slot per robot of ``num_copies`` copies of ``scene`` learning a residual
    (module docstring).

    Args:
        scene: a scene name or file, as for :func:`orca_env.vector_env`.
        num_copies: E.
        config: the residual (base, mode, max correction).
        reward: the learner's reward weights.
        episode_seeds: seed of the c-th episode started (c = 0, 1, ...), or None.
        **options: the environment's options (``noise_std``, ``max_cycles`` ...; not
            ``info_format``, which is ``"none"``).
    """

    def __init__(
        self,
        scene: str | Scene = "scene3",
        num_copies: int = 16,
        config: ResidualConfig | None = None,
        reward: RewardWeights | None = None,
        episode_seeds: Callable[[int], int] | None = None,
        **options: Any,
    ) -> None:
        if "info_format" in options:
            raise ValueError("info_format: the residual's batched env always uses 'none'")
        self.env: OrcaVectorEnv = vector_env(
            scene, num_copies, seed_schedule=episode_seeds, info_format="none", **options
        )
        self.config = config or ResidualConfig()
        self.reward_weights = reward or RewardWeights()
        self.base = make_batched_orca_policy(self.config.base)
        self.episode_seeds = episode_seeds
        env = self.env
        self.robots = env.num_robots
        self.agent_names = list(env.possible_agents)
        size = env.obs_dim + 2
        observation_space = learning_space(env.single_observation_space)
        action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        super().__init__(env.num_envs * self.robots, observation_space, action_space)
        self._context = PolicyContext(env.scene, env.entity_names, env.num_robots)
        self._max_speed = env.world.max_speed  # (N,) m/s
        self._zero_obs = np.zeros(size, dtype=np.float32)
        self._returns = np.zeros((env.num_envs, self.robots))
        self._lengths = np.zeros((env.num_envs, self.robots), dtype=np.int64)
        self._actions: NDArray[Any] | None = None
        self._clipped = np.zeros((env.num_envs, self.robots, 2))
        self._estimates: BatchedEstimates | None = None
        self._base_velocity = np.zeros((env.num_envs, self.robots, 2))
        self._pref_speed = np.zeros((env.num_envs, self.robots))
        self._start = time.perf_counter()
        self.render_mode = None

    @property
    def episodes_started(self) -> int:
        """Episodes started since the last reset, over all copies."""
        return self.env.episodes_started

    # -- observations -----------------------------------------------------------------------

    def _learning(
        self, observations: NDArray[np.float32], base_velocity: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """(..., N, D + 2) float32: each observation, then v_base / max_speed."""
        return learning_observations(observations, base_velocity, self._max_speed)

    def _observe(self, acted: NDArray[np.bool_]) -> None:
        """Run the base on this step's measurements for the ``acted`` (E, N) robots: its
        estimates (for the next commands), base velocities and the preferred speeds."""
        batch = self.env.measurements
        self._estimates = self.base.track(batch, acted)
        self._base_velocity = self.base.solve(self._estimates)
        self._pref_speed = np.hypot(batch.pref_velocity[..., 0], batch.pref_velocity[..., 1])

    def _final_base_velocity(
        self, acted: NDArray[np.bool_], ended: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """(E, N, 2) m/s: the base velocities of the final measurements of the ``ended`` (E,)
        copies, whose episodes ended in the last step (their rows; zeros elsewhere), the other
        copies' filters left as they are."""
        env, final = self.env, self.env.final_measurements
        assert final is not None
        current = env.measurements._asdict()
        for name in _PER_COPY_FIELDS:
            rows = current[name].copy()
            rows[env.ended] = getattr(final, name)
            current[name] = rows
        batch = BatchMeasurement(**current)
        estimates = self.base.track(batch, acted & ended[:, None], untouched=~ended)
        return self.base.solve(estimates)

    # -- VecEnv -----------------------------------------------------------------------------

    def reset(self) -> NDArray[Any]:
        seed = None if self.episode_seeds is not None else self._seeds[0]
        observations, _ = self.env.reset(seed=seed)
        env = self.env
        self.base.reset(self._context, env.num_envs)
        for k in range(env.num_envs):
            self.base.reset_copy(k, env.episode_seeds[k])
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._observe(env.active)
        self._reset_seeds()
        self._reset_options()
        return self._learning(observations, self._base_velocity).reshape(self.num_envs, -1)

    def step_async(self, actions: NDArray[Any]) -> None:
        actions = np.asarray(actions)
        expected = (self.num_envs, 2)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        self._actions = actions

    def _commands(self, actions: NDArray[Any], active: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(E, N, 2) m/s velocity commands from the (E, N, 2) residual actions of the active
        robots (:func:`residual_commands`); the clipped actions are kept in ``self._clipped``
        for the reward."""
        a = np.asarray(actions, dtype=np.float64)
        if not np.isfinite(a[active]).all():
            k, j = (int(x) for x in np.argwhere(active & ~np.isfinite(a).all(axis=2))[0])
            check_action(f"{self.agent_names[j]} of copy {k}", a[k, j], "residual action")
        assert self._estimates is not None
        commands, self._clipped = residual_commands(
            self.config, self.base, self._estimates, self._base_velocity, a, active
        )
        return commands

    def step_wait(self) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        env = self.env
        e, n = env.num_envs, self.robots
        actions = np.asarray(self._actions).reshape(e, n, 2)
        self._actions = None
        acted = env.active.copy()
        commands = self._commands(actions, acted)
        pref_speed = self._pref_speed
        observations, env_rewards, terminations, truncations, env_infos = env.step(commands)
        rewards = self._rewards(pref_speed, terminations, acted)
        ended = env.ended
        ended_copy = np.zeros(e, dtype=bool)
        ended_copy[ended] = True
        final_obs, final_base = observations, None
        if ended.size:  # their final step, before they restart
            final_base = self._final_base_velocity(acted, ended_copy)
            final_obs = observations.copy()
            for k in ended.tolist():
                final_obs[k] = env_infos[k][FINAL_OBS_KEY]
                self.base.reset_copy(k, env.episode_seeds[k])
        self._observe(np.where(ended_copy[:, None], env.active, acted))
        learning = self._learning(observations, self._base_velocity)
        if final_base is not None:
            final_base = np.where(ended_copy[:, None, None], final_base, self._base_velocity)
            terminal = self._learning(final_obs, final_base)
        else:
            terminal = learning
        return self._slots(
            learning, terminal, rewards, env_rewards, terminations, truncations, acted, env_infos
        )

    def _rewards(
        self,
        pref_speed: NDArray[np.float64],
        terminations: NDArray[np.bool_],
        acted: NDArray[np.bool_],
    ) -> NDArray[np.float64]:
        """(E, N) the learner's reward of every robot that acted (zeros else): the terms of
        :class:`~training.residual_env.ResidualParallelEnv`, in its order."""
        outcome = self.env.last_step
        assert outcome is not None
        w = self.reward_weights
        dt = self.env.scene.time_step
        progress = np.minimum(outcome.progress, pref_speed * dt)
        r = w.progress * progress + w.done * outcome.finished
        r = np.where(terminations, r, r - w.time)
        for kind, weight in w.collision.items():
            r = r - weight * outcome.contacts[kind]
        r = r - w.closeness * np.maximum(0.0, 1.0 - outcome.clearance / w.close_distance)
        a = self._clipped
        r = r - w.correction * (a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1])
        return np.where(acted, r, 0.0)

    def _slots(
        self,
        learning: NDArray[np.float32],
        terminal: NDArray[np.float32],
        rewards: NDArray[np.float64],
        env_rewards: NDArray[np.float64],
        terminations: NDArray[np.bool_],
        truncations: NDArray[np.bool_],
        acted: NDArray[np.bool_],
        env_infos: list[dict[str, Any]],
    ) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list]:
        """The slots' observations, rewards, dones and infos (module docstring)."""
        env = self.env
        e, n = env.num_envs, self.robots
        ending = terminations | truncations
        obs = np.where((acted & ~ending)[..., None], learning, 0.0).astype(np.float32)
        obs[env.ended] = learning[env.ended]  # the new episodes' first observations
        self._returns += rewards
        self._lengths += acted
        dones = ending | ~acted
        infos: list[dict[str, Any]] = []
        now = round(time.perf_counter() - self._start, 6)
        ended = set(env.ended.tolist())
        for k in range(e):
            metrics = env_infos[k].get(EPISODE_METRICS_KEY) if k in ended else None
            for j in range(n):
                if not acted[k, j]:
                    info: dict[str, Any] = {
                        "inactive": True,
                        "terminal_observation": self._zero_obs.copy(),
                    }
                else:
                    info = {"env_reward": float(env_rewards[k, j])}
                    if ending[k, j]:
                        info["terminal_observation"] = terminal[k, j]
                        info["TimeLimit.truncated"] = bool(
                            truncations[k, j] and not terminations[k, j]
                        )
                        info["episode"] = {
                            "r": float(self._returns[k, j]),
                            "l": int(self._lengths[k, j]),
                            "t": now,
                        }
                if metrics is not None:
                    info[EPISODE_METRICS_KEY] = metrics
                infos.append(info)
        finished = ending | ~acted
        self._returns[finished] = 0.0
        self._lengths[finished] = 0
        return (
            obs.reshape(e * n, -1),
            rewards.reshape(-1).astype(np.float32),
            dones.reshape(-1),
            infos,
        )

    def close(self) -> None:
        self.env.close()

    # -- attributes: of the batched env, the same for every slot -----------------------------

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: Any = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[NDArray[np.uint8] | None]:
        return [None for _ in range(self.num_envs)]


def learning_observations(
    observations: NDArray[np.float32],
    base_velocity: NDArray[np.float64],
    max_speed: NDArray[np.float64],
) -> NDArray[np.float32]:
    """(..., N, D + 2) float32: each (..., N, D) observation, then its robot's v_base (..., N,
    2) m/s divided by its max speed (N,) m/s, as ``ResidualController.observe`` builds them."""
    scaled = (base_velocity / max_speed[:, None]).astype(np.float32)
    return np.concatenate((np.asarray(observations, dtype=np.float32), scaled), axis=-1)


def residual_commands(
    config: ResidualConfig,
    base: BatchedOrcaPolicy,
    estimates: BatchedEstimates,
    base_velocity: NDArray[np.float64],
    actions: NDArray[np.float64],
    active: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The (E, N, 2) m/s commands of the (E, N, 2) finite ``actions`` of the ``active`` (E, N)
    robots, and the actions clipped to [-1, 1] (zeros for the others): what
    ``ResidualController.commands`` gives, every robot of every copy at once.

    ``base_velocity`` (E, N, 2) m/s is ``base.solve(estimates)``; the base's own max speeds
    (m/s, per robot) scale the corrections and bound the commands.
    """
    max_speed = np.asarray(estimates.batch.max_speed, dtype=np.float64)  # (N,) m/s
    a = np.where(active[:, :, None], np.clip(actions, -1.0, 1.0), 0.0)
    corrections = a * (config.max_correction * max_speed)[:, None]
    if config.mode == "preferred":
        return base.solve(estimates, pref_shift=corrections), a
    v = corrections if config.mode == "direct" else base_velocity + corrections
    speed = np.hypot(v[..., 0], v[..., 1])
    too_fast = speed > max_speed
    scale = np.where(too_fast, max_speed / np.where(too_fast, speed, 1.0), 1.0)
    return np.where(too_fast[..., None], v * scale[..., None], v), a


_PER_COPY_FIELDS = ("time", "positions", "visible", "kinds", "command", "pref_velocity", "target")
"""The fields of a :class:`BatchMeasurement` with a row per copy (the others are shared)."""
