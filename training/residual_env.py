"""The residual: a learned correction on top of a baseline's ORCA velocity.

For every robot, a baseline of the ORCA family on measurements (one of :data:`BASES`)
computes the base velocity v_base from that robot's own measurement, exactly as
the baseline would act alone. The learner sees the robot's observation (the environment's
layout, :mod:`orca_env.env.observations`) followed by v_base / max_speed (2 floats), and answers
with an action a in [-1, 1]² (values outside are clipped; NaN, infinite or wrongly shaped
actions raise ValueError naming the robot). The correction is
c = a * ``max_correction`` * max_speed (m/s), and the ``mode`` says where it goes:

* ``output``: the command is v_base + c, scaled onto the max-speed disc. The learner can leave
  ORCA's collision-free set (and must learn when that pays).
* ``preferred``: c shifts the preferred velocity handed to ORCA, so the command is ORCA's answer
  to v_pref + c: it stays inside ORCA's collision-free set for the robot's cooperative
  neighbours, and the learner only chooses where to go within it. Costs a second ORCA solve per
  robot and step (the base velocity in the observation is still the unshifted one).
* ``direct``: no residual: the command is c itself, scaled onto the max-speed disc (use
  ``max_correction`` 1 for the whole disc). The base still runs, for v_base in the
  observation only, so an end-to-end learner sees exactly what a residual sees; it is the
  comparison that tells whether the residual structure is what helps.

The learner's reward per robot and step (:class:`RewardWeights`, documented defaults) is built
from the environment's true-state step outcome (``env.last_step``):

    progress * min(m of progress on the task (arc length while orbiting),
                   the task's preferred speed * time step)
  - time per step while the task is not done
  + done once, when the task is completed
  - collision[kind] per contact event started, kind robot / static / dynamic
  - closeness * max(0, 1 - clearance / close_distance) per step (clearance in m)
  - correction * |a|² per step (the size of the correction, so that a = 0, plain ORCA, is free)

Progress is capped at what the task asks for (its preferred speed, from the robot's measurement
before the step): without the cap, the first model rushed through the task (9.9 s instead of
ORCA's 15.5 s in scene 3) and collided with the other robots twelve times as often. With it,
finishing sooner still pays through the discount and the time penalty (the shipped model orbits
at about 0.67 m/s where the task asks 0.5); docs/training.md, "The shipped model and its result".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from baselines.base import PolicyContext, context_of
from baselines.orca_common import MeasuredOrcaPolicy, OrcaEstimates
from baselines.registry import BUILTIN_POLICIES, make_policy, parse_policy_spec
from orca_env.env.parallel import OrcaParallelEnv, check_action, parallel_env
from orca_env.scenes.spec import Scene
from orca_env.world.collisions import CONTACT_KINDS

MODES = ("output", "preferred", "direct")
"""Where the correction goes (see the module docstring)."""
BASES = tuple(n for n, cls in BUILTIN_POLICIES.items() if issubclass(cls, MeasuredOrcaPolicy))
"""Baselines a residual can sit on: the built-in policies of the measured-state ORCA family
(subclasses of :class:`MeasuredOrcaPolicy`), in the registry's order."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the learner's reward terms (see the module docstring); units per term.

    Attributes:
        progress: per m of task progress (at most the preferred speed times the time step).
        time: per step while not done.
        done: once, at completion.
        collision: per contact event, by kind (robot / static / dynamic).
        closeness: per step at zero clearance (falls linearly to 0 at ``close_distance``).
        close_distance: m.
        correction: per step per unit |a|².
    """

    progress: float = 1.0
    time: float = 0.01
    done: float = 10.0
    collision: dict[str, float] = field(
        default_factory=lambda: {"robot": 10.0, "static": 10.0, "dynamic": 20.0}
    )
    closeness: float = 0.2
    close_distance: float = 0.1
    correction: float = 0.01

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            values = value.values() if isinstance(value, dict) else (value,)
            if not all(np.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f"reward weight {name} must be finite and >= 0, got {value}")
        if set(self.collision) != set(CONTACT_KINDS):
            raise ValueError(
                f"reward weight collision needs kinds {', '.join(CONTACT_KINDS)}; "
                f"got {self.collision}"
            )
        if self.close_distance <= 0:
            raise ValueError(f"close_distance must be > 0 (m), got {self.close_distance}")


@dataclass(frozen=True)
class ResidualConfig:
    """What a residual is: its base, mode and correction size (saved with every model).

    Attributes:
        base: the baseline giving v_base: a policy spec whose name is one of :data:`BASES`,
            with options if any (``orca_kf:reading=random_walk``, ``orca_cvkf:margin=0.02``).
        mode: ``output``, ``preferred`` or ``direct``.
        max_correction: the largest correction per axis, as a fraction of the robot's max speed.
    """

    base: str = "orca_kf"
    mode: str = "output"
    max_correction: float = 0.5

    def __post_init__(self) -> None:
        name, _ = parse_policy_spec(self.base)
        if name not in BASES:
            raise ValueError(
                f"base must be one of {list(BASES)} (with options: NAME:key=value), "
                f"got {self.base!r}"
            )
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {list(MODES)}, got {self.mode!r}")
        if not (np.isfinite(self.max_correction) and 0 < self.max_correction <= 2):
            raise ValueError(f"max_correction must be in (0, 2], got {self.max_correction}")


def learning_space(observation_space: spaces.Box) -> spaces.Box:
    """The learner's Box: the env's ``observation_space`` (its bounds kept: the lidar
    observation's are finite) followed by the two unbounded entries of v_base / max_speed."""
    low = np.concatenate([observation_space.low, [-np.inf, -np.inf]]).astype(np.float32)
    high = np.concatenate([observation_space.high, [np.inf, np.inf]]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


class ResidualController:
    """The base policy plus the residual's observation and action maps, for one episode.

    Call :meth:`reset`, then per step :meth:`observe` (runs the base's filters once and returns
    the learning observations) and :meth:`commands` (turns the learner's actions into velocity
    commands). Both the training wrapper and the evaluation policy use it, so a model sees the
    same inputs in training and in ``bench``.
    """

    def __init__(self, config: ResidualConfig) -> None:
        self.config = config
        base = make_policy(config.base)
        assert isinstance(base, MeasuredOrcaPolicy)
        self.base = base
        self._estimates: OrcaEstimates | None = None
        self._base_velocities: dict[str, NDArray[np.float64]] = {}
        self.last_actions: dict[str, NDArray[np.float64]] = {}
        """The last :meth:`commands` call's actions, checked and clipped to [-1, 1]."""

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Start an episode (the base's filters and perturbation seeded with ``seed``)."""
        self.base.reset(context, seed=seed)
        self._estimates = None
        self._base_velocities = {}

    def observe(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float32]]:
        """Learning observations (D + 2,) float32 per agent: its observation, v_base / max_speed."""
        estimates = self.base.track(observations, infos)
        self._estimates = estimates
        self._base_velocities = self.base.solve(estimates)
        out = {}
        for agent, m in estimates.pairs:
            scaled = self._base_velocities[agent] / m.max_speed
            out[agent] = np.concatenate((observations[agent], scaled.astype(np.float32)))
        return out

    def base_velocities(self) -> dict[str, NDArray[np.float64]]:
        """v_base (2,) m/s per agent of the last :meth:`observe`."""
        return self._base_velocities

    def commands(self, actions: dict[str, Any]) -> dict[str, NDArray[np.float64]]:
        """Velocity commands (2,) m/s for the agents of ``actions`` (all observed last).

        Actions outside [-1, 1]² are clipped; ValueError naming the robot for one that is not 2
        finite numbers.
        """
        if self._estimates is None:
            raise RuntimeError("ResidualController: call observe() before commands()")
        speeds = {agent: m.max_speed for agent, m in self._estimates.pairs}
        unknown = sorted(set(actions) - set(speeds))
        if unknown:
            raise ValueError(f"residual actions for agents not observed this step: {unknown}")
        checked = {
            agent: np.clip(check_action(agent, a, "residual action"), -1.0, 1.0)
            for agent, a in actions.items()
        }
        self.last_actions = checked
        scale = self.config.max_correction
        corrections = {a: checked[a] * (scale * speeds[a]) for a in checked}
        if self.config.mode == "preferred":
            return self.base.solve(self._estimates, pref_shift=corrections)
        direct = self.config.mode == "direct"
        out = {}
        for agent, c in corrections.items():
            v = c if direct else self._base_velocities[agent] + c
            speed = float(np.hypot(v[0], v[1]))
            out[agent] = v * (speeds[agent] / speed) if speed > speeds[agent] else v
        return out


class ResidualParallelEnv(ParallelEnv):
    """A PettingZoo ParallelEnv whose robots learn a residual on a baseline (module docstring).

    Args:
        scene: a scene name or file, as for :func:`orca_env.parallel_env`.
        config: the residual (base, mode, max correction).
        reward: the learner's reward weights.
        **options: the environment's options (``noise_std``, ``max_cycles`` ...).

    Observations: Box(D + 2) per robot; actions: Box(-1, 1, (2,)); rewards: the learner's
    (module docstring); terminations, truncations and infos are the environment's (the
    environment's own reward is in ``infos[agent]["env_reward"]``).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "name": "orca_env_residual_v0",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scene: str | Scene = "scene3",
        config: ResidualConfig | None = None,
        reward: RewardWeights | None = None,
        **options: Any,
    ) -> None:
        self.env: OrcaParallelEnv = parallel_env(scene, **options)
        self.config = config or ResidualConfig()
        self.reward_weights = reward or RewardWeights()
        self.controller = ResidualController(self.config)
        self.possible_agents = list(self.env.possible_agents)
        self.agents: list[str] = []
        self.render_mode = self.env.render_mode
        base_space = self.env.observation_space(self.possible_agents[0])
        self._observation_space = learning_space(base_space)
        self._action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._pref_speeds: dict[str, float] = {}

    def observation_space(self, agent: str) -> spaces.Box:
        self.env._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self.env._check_agent(agent)
        return self._action_space

    @property
    def scene(self) -> Scene:
        """The wrapped environment's scene."""
        return self.env.scene

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict]]:
        observations, infos = self.env.reset(seed=seed, options=options)
        if seed is None:  # an unseeded reset: the base's seed continues the env's generator
            seed = int(self.env.np_random.integers(2**32))
        self.controller.reset(context_of(self.env, self.controller.base), seed=seed)
        self.agents = list(self.env.agents)
        self._remember_preferred_speeds(infos)
        return self.controller.observe(observations, infos), infos

    def _remember_preferred_speeds(self, infos: dict[str, dict]) -> None:
        self._pref_speeds = {
            agent: float(np.hypot(*info["measurement"].pref_velocity))
            for agent, info in infos.items()
        }

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            if not self.env._started:
                raise RuntimeError("step() before reset(): reset() was never called")
            raise RuntimeError("step() after the episode ended: call reset()")
        if not isinstance(actions, Mapping):
            raise TypeError(
                f"actions must be a dict agent -> residual action, got {type(actions).__name__}"
            )
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise ValueError(f"residual actions for unknown agents: {unknown}")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"no residual action for {missing[0]}")
        # Finished robots' actions are ignored.
        commands = self.controller.commands({agent: actions[agent] for agent in self.agents})
        checked = self.controller.last_actions
        acting = self.agents
        observations, env_rewards, terminations, truncations, infos = self.env.step(commands)
        outcome = self.env.last_step
        assert outcome is not None
        w = self.reward_weights
        dt = self.env.scene.time_step
        rewards = {}
        for agent in acting:
            i = self.env.agent_name_mapping[agent]
            progress = min(float(outcome.progress[i]), self._pref_speeds[agent] * dt)
            r = w.progress * progress + w.done * float(outcome.finished[i])
            if not terminations[agent]:
                r -= w.time
            for kind, weight in w.collision.items():
                r -= weight * float(outcome.contacts[kind][i])
            r -= w.closeness * max(0.0, 1.0 - outcome.clearance[i] / w.close_distance)
            r -= w.correction * float(checked[agent] @ checked[agent])
            rewards[agent] = float(r)
            infos[agent]["env_reward"] = env_rewards[agent]
        self.agents = list(self.env.agents)
        self._remember_preferred_speeds(infos)
        learning = self.controller.observe(observations, infos) if observations else {}
        return learning, rewards, terminations, truncations, infos

    def render(self) -> NDArray[np.uint8] | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
