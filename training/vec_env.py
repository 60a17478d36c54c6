"""An SB3 ``VecEnv`` with one slot per robot of a batch of PettingZoo parallel environments.

Parameter sharing: one policy acts for every robot. Slot ``k * N + j`` is robot
``possible_agents[j]`` of environment ``k`` (N robots per environment, all with the same
spaces). Written here rather than taken from SuperSuit because robots leave an episode one by
one (a robot that completes its task terminates while the others go on) and the learner must see
each robot's own episode end (docs/design.md, SuperSuit). SuperSuit's route works for users with
``black_death_v3`` over :class:`EpisodeEndForSuperSuit` (below), and is tested.

Episode boundaries, per slot, in SB3's conventions:

* When its robot terminates or is truncated, the slot reports ``done=True`` with the robot's last
  observation in ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]`` for a
  truncation (SB3 then bootstraps from the terminal observation), and
  ``info["episode"] = {"r": return, "l": steps, "t": s since the adapter started}`` (what SB3's
  logger reads).
* While the other robots of its environment go on, the slot is *inactive*: its observation is all
  zeros, its action is ignored, its reward is 0 and every step is a one-step episode
  (``done=True``, ``info["inactive"] = True``, zero terminal observation), so nothing is
  bootstrapped across it and no return is credited to it.
* When every robot of an environment is done, every slot of it carries the environment's episode
  metrics in ``info["episode_metrics"]`` (one dict, shared), the environment is reset at once
  and its slots' observations are the first ones of the new episode.

Seeding: ``episode_seeds``, if given, gives the seed of every episode from a running counter
(``episode_seeds(c)`` for the c-th episode started by this adapter, counted over all
environments in the order they reset), so a training run's episodes are exactly known; it takes
precedence over :meth:`seed`. Without it, :meth:`seed` (SB3 calls it with the model's seed)
seeds the next reset of every environment (environment ``k`` gets the seed of its first slot)
and later episodes continue each environment's generator.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.vec_env import VecEnv

from orca_env.env.metrics import EPISODE_METRICS_KEY


class RobotSlotVecEnv(VecEnv):
    """One SB3 slot per robot of ``len(env_fns)`` parallel environments (module docstring).

    Args:
        env_fns: factories of PettingZoo ParallelEnvs with the same agents and spaces.
        episode_seeds: seed of the c-th episode this adapter starts (c = 0, 1, ...), or None
            (:meth:`seed` seeds the next resets, later episodes continue each generator).
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], ParallelEnv]],
        episode_seeds: Callable[[int], int] | None = None,
    ) -> None:
        if not env_fns:
            raise ValueError("env_fns must hold at least one environment factory")
        self.envs = [fn() for fn in env_fns]
        agents = list(self.envs[0].possible_agents)
        if not agents:
            raise ValueError("the environments have no agents")
        for k, env in enumerate(self.envs):
            if list(env.possible_agents) != agents:
                raise ValueError(f"environment {k} has other agents than environment 0")
        self.agent_names = agents
        self.robots = len(agents)
        observation_space = self.envs[0].observation_space(agents[0])
        action_space = self.envs[0].action_space(agents[0])
        for agent in agents:
            if self.envs[0].observation_space(agent) != observation_space or (
                self.envs[0].action_space(agent) != action_space
            ):
                raise ValueError(f"agent {agent} has other spaces than {agents[0]}")
        if not isinstance(observation_space, gymnasium.spaces.Box):
            raise TypeError(f"observations must be a Box space, got {observation_space}")
        super().__init__(len(self.envs) * self.robots, observation_space, action_space)
        self.episode_seeds = episode_seeds
        self.episodes_started = 0
        # Shapes as declared by the environment (self.observation_space's is Optional to mypy).
        self._obs_shape: tuple[int, ...] = observation_space.shape
        self._action_shape: tuple[int, ...] = action_space.shape
        self._zero = np.zeros(observation_space.shape, dtype=observation_space.dtype)
        self._active = np.zeros(self.num_envs, dtype=bool)
        self._returns = np.zeros(self.num_envs)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._actions: NDArray[Any] | None = None
        self._start = time.perf_counter()
        self.render_mode = getattr(self.envs[0], "render_mode", None)

    # -- episodes --------------------------------------------------------------------------

    def _next_seed(self, k: int) -> int | None:
        if self.episode_seeds is not None:
            seed: int | None = int(self.episode_seeds(self.episodes_started))
        else:
            seed = self._seeds[k * self.robots]
        self.episodes_started += 1
        return seed

    def _reset_env(self, k: int, obs: NDArray[Any]) -> None:
        """Reset environment k; write its slots' first observations into ``obs``."""
        options = self._options[k * self.robots] or None
        observations, _ = self.envs[k].reset(seed=self._next_seed(k), options=options)
        for j, agent in enumerate(self.agent_names):
            slot = k * self.robots + j
            self._active[slot] = agent in observations
            obs[slot] = observations.get(agent, self._zero)
            self._returns[slot] = 0.0
            self._lengths[slot] = 0

    def reset(self) -> NDArray[Any]:
        obs = np.zeros((self.num_envs, *self._obs_shape), self.observation_space.dtype)
        for k in range(len(self.envs)):
            self._reset_env(k, obs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: NDArray[Any]) -> None:
        actions = np.asarray(actions)
        expected = (self.num_envs, *self._action_shape)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        self._actions = actions

    def step_wait(self) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        n = self.robots
        obs = np.zeros((self.num_envs, *self._obs_shape), self.observation_space.dtype)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k, env in enumerate(self.envs):
            acting = [
                (j, agent)
                for j, agent in enumerate(self.agent_names)
                if self._active[k * n + j] and agent in env.agents
            ]
            step_actions = {agent: actions[k * n + j] for j, agent in acting}
            observations, step_rewards, terminations, truncations, env_infos = env.step(
                step_actions
            )
            metrics = None
            for j, agent in enumerate(self.agent_names):
                slot = k * n + j
                if not self._active[slot]:
                    dones[slot] = True
                    infos[slot] = {"inactive": True, "terminal_observation": self._zero.copy()}
                    continue
                info = dict(env_infos.get(agent, {}))
                if EPISODE_METRICS_KEY in info:
                    metrics = info[EPISODE_METRICS_KEY]
                rewards[slot] = step_rewards[agent]
                self._returns[slot] += step_rewards[agent]
                self._lengths[slot] += 1
                terminated, truncated = terminations[agent], truncations[agent]
                if terminated or truncated:
                    dones[slot] = True
                    info["terminal_observation"] = observations[agent]
                    info["TimeLimit.truncated"] = bool(truncated and not terminated)
                    info["episode"] = {
                        "r": float(self._returns[slot]),
                        "l": int(self._lengths[slot]),
                        "t": round(time.perf_counter() - self._start, 6),
                    }
                    self._active[slot] = False
                else:
                    obs[slot] = observations[agent]
                infos[slot] = info
            if not env.agents:
                for j in range(n):
                    if EPISODE_METRICS_KEY not in infos[k * n + j] and metrics is not None:
                        infos[k * n + j][EPISODE_METRICS_KEY] = metrics
                self._reset_env(k, obs)
        self._reset_seeds()
        self._reset_options()
        return obs, rewards, dones, infos

    def close(self) -> None:
        for env in self.envs:
            env.close()

    # -- attributes ------------------------------------------------------------------------

    def _env_of(self, indices: Any) -> list[ParallelEnv]:
        return [self.envs[i // self.robots] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._env_of(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for env in self._env_of(indices):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        return [
            getattr(env, method_name)(*method_args, **method_kwargs)
            for env in self._env_of(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: Any = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[NDArray[np.uint8] | None]:
        frames = [env.render() for env in self.envs]
        return [frames[i // self.robots] for i in range(self.num_envs)]


class EpisodeEndForSuperSuit(BaseParallelWrapper):
    """A PettingZoo parallel env whose last step reports every robot still acting as terminated
    *and* truncated, so that SuperSuit 3.11's ``black_death_v3`` sees the episode end.

    SuperSuit 3.11 ends a ``black_death_v3`` episode only when every acting agent is both
    terminated and truncated, which never happens here (a robot is one or the other), so the
    route crashed at the first truncation (the next step went to an episode that had ended). Put
    this wrapper under ``black_death_v3``::

        venv = ss.concat_vec_envs_v1(
            ss.pettingzoo_env_to_vec_env_v1(ss.black_death_v3(EpisodeEndForSuperSuit(env))),
            1, base_class="stable_baselines3")

    Steps before the last are the env's own. SuperSuit reports every slot's end as both
    terminated and truncated anyway (its SB3 vector env does not bootstrap truncations): the
    wrapper loses nothing that route kept. ``info`` of the last step is the env's.
    """

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict, dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if not self.env.agents:
            terminations = dict.fromkeys(terminations, True)
            truncations = dict.fromkeys(truncations, True)
        return observations, rewards, terminations, truncations, infos
