"""The PettingZoo ``ParallelEnv`` of every orca-env scene."""

from __future__ import annotations

import functools
import math
from typing import Any, ClassVar, NamedTuple

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from orca_env.env.observations import (
    KIND_DYNAMIC,
    KIND_PARKED,
    KIND_ROBOT,
    Measurement,
    build_observations,
    observation_size,
)
from orca_env.scenes import load_scene, tasks
from orca_env.scenes.loader import SCENE_OPTIONS
from orca_env.scenes.spec import Scene
from orca_env.world import World
from orca_env.world.sensing import measure

REWARD_PROGRESS = 1.0
"""Reward per metre of progress toward the current target (or of arc swept while orbiting)."""
REWARD_DONE = 10.0
"""Reward once, when the robot completes its task."""
PENALTY_COLLISION = {"robot": 5.0, "static": 5.0, "dynamic": 5.0}
"""Penalty per contact event (the start of a contact), by kind."""
PENALTY_TIME = 0.01
"""Penalty per step while the task is not done."""
DANGER_DISTANCE = 0.1
"""m: clearance below which time counts as 'in danger' in the episode metrics."""


class StepOutcome(NamedTuple):
    """What the last step did to every robot, from the true state (for reward shaping).

    Attributes:
        progress: (N,) m toward the current target (arc length while orbiting).
        contacts: kind (``robot``, ``static``, ``dynamic``) -> (N,) contact events started.
        clearance: (N,) m, distance to the nearest thing after the step (negative: overlap).
        finished: (N,) bool, completed the task in this step.
    """

    progress: NDArray[np.float64]
    contacts: dict[str, NDArray[np.int64]]
    clearance: NDArray[np.float64]
    finished: NDArray[np.bool_]


OPTIONS = (*SCENE_OPTIONS, "render_mode", "k_nearest", "k_static", "history")
"""Keyword options every scene accepts (see :class:`OrcaParallelEnv`)."""


def check_action(agent: str, action: Any, what: str = "action") -> NDArray[np.float64]:
    """``action`` as a (2,) float64 array; ValueError naming ``agent`` unless 2 finite numbers.

    ``what`` names the kind of action in the message (``"residual action"`` for the learner's).
    """
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} of {agent} must be 2 numbers, got {action!r}") from None
    if a.shape != (2,):
        raise ValueError(f"{what} of {agent} must have shape (2,), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what} of {agent} is not finite: {a.tolist()}")
    return a


class OrcaParallelEnv(ParallelEnv):
    """Robots on a scene of "An Active Obstacle Avoidance Method", or a classic ORCA benchmark.

    ## Description
    Disc robots (the paper's max speed 0.94 m/s by default) are driven by velocity commands
    among static polygons and non-cooperative dynamic obstacles. Each robot has a task given by
    the scene (approach / orbit / return, go to a goal, waypoints) that sets its preferred
    velocity every step. The step is two-phase: all commands are read from one snapshot, then
    everything is integrated. Robots measure positions with Gaussian noise; the static map is
    known.

    ## Action Space
    ``Box(-max_speed, max_speed, (2,), float32)`` per robot: the commanded velocity, m/s.
    Commands outside the max-speed disc are scaled onto it; NaN, infinite or wrongly shaped
    commands raise ValueError naming the robot. The scene's dynamics turn it into motion.

    ## Observation Space
    ``Box(-inf, inf, (D,), float32)`` per robot, D from :func:`observation_size`; the layout is in
    :mod:`orca_env.env.observations`. The raw measurements with entity ids and kinds are in
    ``infos[agent]["measurement"]`` (a :class:`Measurement`), which the scripted baselines use.
    Actions for robots that already finished are ignored.

    ## Rewards
    Per robot and step: ``REWARD_PROGRESS`` per metre of progress toward its current target
    (arc length while orbiting), minus ``PENALTY_TIME``, minus ``PENALTY_COLLISION[kind]`` per
    contact event, plus ``REWARD_DONE`` when it completes its task. The terms of the last step
    are in ``env.last_step`` (a :class:`StepOutcome`; None after reset), for wrappers that
    shape their own reward (the residual learner's, ``training.residual_env``).

    ## Starting State
    The scene's start positions (random scenes draw starts and goals from the episode's
    generator), at rest, headings toward the first target; dynamic obstacles at their starts.

    ## Episode End
    A robot terminates when it completes its task. By default it is then parked: motionless
    from that step on, and measured by the others as kind 2 (parked), which the ORCA baselines
    avoid with full responsibility (``finished_robots``: ``parked``, ``cooperative`` or
    ``rvo2``, see :class:`~orca_env.scenes.spec.Scene`). All robots are truncated after
    ``max_cycles`` steps. When the episode ends every robot's ``infos`` carries ``"episode"``:
    the metrics of the whole episode (collisions by kind, collisions deeper than 1 mm and the
    deepest overlap by kind, completion times, path lengths, minimum clearance, stuck robots,
    time in danger).

    ## Arguments
    ``scene``: a built-in scene name (``orca_env.scenes.list_scenes()``) or a TOML file path.
    ``num_robots``, ``noise_std`` (m), ``sensing_range`` (m), ``dynamics`` (``holonomic``,
    ``holonomic_accel``, ``unicycle``), ``obstacle_speed`` (m/s), ``time_step`` (s),
    ``max_cycles``, ``finished_robots``: override the scene. ``render_mode``: ``None``,
    ``"rgb_array"`` or ``"human"``. ``k_nearest``, ``k_static``, ``history``: observation
    sizes. Unknown options raise TypeError.

    ## Version History
    * v1: finished robots are parked and measured as such; ``max_neighbors`` covers every
      other entity in every scene file; scene3 has constant-velocity obstacles (its v0 is
      ``scene3_erratic`` v0).
    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "name": "orca_env_v0",
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scene: str | Scene = "scene3",
        *,
        num_robots: int | None = None,
        noise_std: float | None = None,
        sensing_range: float | None = None,
        dynamics: str | None = None,
        obstacle_speed: float | None = None,
        time_step: float | None = None,
        max_cycles: int | None = None,
        finished_robots: str | None = None,
        render_mode: str | None = None,
        k_nearest: int = 6,
        k_static: int = 4,
        history: int = 3,
    ) -> None:
        if isinstance(scene, Scene):
            if any(
                v is not None
                for v in (
                    num_robots,
                    noise_std,
                    sensing_range,
                    dynamics,
                    obstacle_speed,
                    time_step,
                    max_cycles,
                    finished_robots,
                )
            ):
                raise ValueError("scene overrides need a scene name or path, not a Scene")
            self.scene = scene
        else:
            self.scene = load_scene(
                scene,
                num_robots=num_robots,
                noise_std=noise_std,
                sensing_range=sensing_range,
                dynamics=dynamics,
                obstacle_speed=obstacle_speed,
                time_step=time_step,
                max_cycles=max_cycles,
                finished_robots=finished_robots,
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        for name, value in (("k_nearest", k_nearest), ("k_static", k_static), ("history", history)):
            if not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an int >= 0, got {value!r}")
        self.render_mode = render_mode
        self.k_nearest, self.k_static, self.history = int(k_nearest), int(k_static), int(history)
        self.metadata = {
            **self.metadata,
            "name": f"orca_env/{self.scene.id}-v{self.scene.version}",
            "render_fps": max(1, round(1.0 / self.scene.time_step)),
        }
        self.world = World(self.scene)
        n = self.scene.num_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        m = len(self.world.dynamic)
        self.entity_names = tuple(self.possible_agents) + tuple(f"dynamic_{k}" for k in range(m))
        self.entity_kinds = np.array([KIND_ROBOT] * n + [KIND_DYNAMIC] * m, dtype=np.int64)
        self._obs_size = observation_size(self.k_nearest, self.k_static, self.history)
        self.max_cycles = self.scene.max_cycles
        self.agents: list[str] = []
        self.np_random, self._seed = seeding.np_random(None)
        self._renderer: Any = None
        self._trajectory: list[NDArray[np.float64]] = []
        self._dynamic_trajectory: list[NDArray[np.float64]] = []

    # -- spaces -----------------------------------------------------------------------------

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo expects
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return spaces.Box(-np.inf, np.inf, (self._obs_size,), np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        s = float(self.scene.max_speed)
        return spaces.Box(-s, s, (2,), np.float32)

    def _check_agent(self, agent: str) -> None:
        if agent not in self.agent_name_mapping:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    # -- episode ----------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict]]:
        if seed is not None:
            self.np_random, self._seed = seeding.np_random(seed)
        self.world.reset(self.np_random)
        n = self.scene.num_robots
        self.agents = list(self.possible_agents)
        self.num_steps = 0
        self.last_step: StepOutcome | None = None
        self._history = np.zeros((n, self.history, 2))
        self._radii = self.world.entity_radii()
        self._speed_list = self.world.max_speed.tolist()
        self._radius_list = self.world.radius.tolist()
        self._measured, self._visible = self._measure()
        self._previous, self._previous_visible = self._measured, self._visible
        self._collisions = {k: np.zeros(n, dtype=np.int64) for k in PENALTY_COLLISION}
        self._collisions_1mm = {k: np.zeros(n, dtype=np.int64) for k in PENALTY_COLLISION}
        self._max_penetration = {k: np.zeros(n) for k in PENALTY_COLLISION}
        self._path_length = np.zeros(n)
        self._min_clearance = np.full(n, np.inf)
        self._danger_time = np.zeros(n)
        self._trajectory = [self.world.positions.copy()]
        self._dynamic_trajectory = [self.world.dynamic.positions.copy()]
        obs, infos = self._observe(self.agents)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _measure(self) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        return measure(
            self.world.entity_positions(),
            self.scene.num_robots,
            self.scene.noise_std,
            self.scene.sensing_range,
            self.np_random,
        )

    def current_kinds(self) -> NDArray[np.int64]:
        """(E,) this step's entity kinds: robots, parked robots, dynamic obstacles."""
        kinds = self.entity_kinds.copy()
        kinds[: self.scene.num_robots][self.world.parked] = KIND_PARKED
        return kinds

    def _observe(self, agents: list[str]) -> tuple[dict, dict]:
        world, scene = self.world, self.scene
        n = scene.num_robots
        kinds = self.current_kinds()
        idx = np.arange(n)
        own = self._measured[idx, idx]
        target, pref = tasks.targets_and_preferred(
            scene.task, world.task_state, own, world.max_speed, world.starts, world.goals
        )
        radii = self._radii
        obs_all = build_observations(
            self._measured,
            self._previous,
            self._visible,
            self._previous_visible,
            kinds,
            radii,
            target,
            pref,
            self._history,
            world.max_speed,
            world.static_map,
            self.k_nearest,
            self.k_static,
        )
        obs, infos = {}, {}
        measured, visible, commands = self._measured, self._visible, world.commands
        speeds, sizes = self._speed_list, self._radius_list
        # Fresh arrays per call: infos of different calls must not share memory.
        radii = radii.copy()
        t, dt = world.time, scene.time_step
        for agent in agents:
            i = self.agent_name_mapping[agent]
            obs[agent] = obs_all[i]
            # Positional, in Measurement's field order (this runs for every robot every step).
            infos[agent] = {
                "measurement": Measurement(
                    t,
                    i,
                    n,
                    measured[i],
                    visible[i],
                    kinds,
                    radii,
                    commands[i],
                    pref[i],
                    target[i],
                    speeds[i],
                    sizes[i],
                    dt,
                )
            }
        return obs, infos

    def _commands(self, actions: dict[str, Any]) -> NDArray[np.float64]:
        """(N, 2) commands from the actions of the acting robots (zeros for the others)."""
        commands = np.zeros((self.scene.num_robots, 2))
        acting = self.agents
        try:
            stacked = np.array([actions[a] for a in acting], dtype=np.float64)
            fast = stacked.shape == (len(acting), 2) and bool(np.isfinite(stacked).all())
        except (KeyError, TypeError, ValueError):
            fast = False
        if fast and len(actions) == len(acting):
            commands[[self.agent_name_mapping[a] for a in acting]] = stacked
            return commands
        # Slow path: find what is wrong, or accept actions of robots that already finished.
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"actions for unknown agents: {sorted(unknown)}")
        missing = [a for a in acting if a not in actions]
        if missing:
            raise ValueError(f"no action for {missing}")
        for agent in acting:
            commands[self.agent_name_mapping[agent]] = check_action(agent, actions[agent])
        return commands

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        commands = self._commands(actions)
        world, scene = self.world, self.scene
        old_positions = world.positions
        old_target = tasks.targets(
            scene.task, world.task_state, old_positions, world.starts, world.goals
        )
        old_phase = world.task_state.phase.copy()
        old_swept = world.task_state.swept.copy()
        result = world.step(commands, self.np_random)
        self.num_steps += 1
        # Odometry: the command as executed (clipped to the disc), newest first.
        if self.history:
            self._history[:, 1:] = self._history[:, :-1].copy()
            self._history[:, 0] = world.commands
        self._previous, self._previous_visible = self._measured, self._visible
        self._measured, self._visible = self._measure()
        # Rewards from the true state (rewards are not observations).
        moved = np.sqrt(
            np.einsum("ij,ij->i", world.positions - old_positions, world.positions - old_positions)
        )
        dist_before = np.linalg.norm(old_target - old_positions, axis=1)
        dist_after = np.linalg.norm(old_target - world.positions, axis=1)
        progress = dist_before - dist_after
        orbiting = (old_phase == tasks.ORBIT) & (world.task_state.phase == tasks.ORBIT)
        arc = (world.task_state.swept - old_swept) * scene.task.orbit_ring
        progress = np.where(orbiting, arc, progress)
        reward = REWARD_PROGRESS * progress - PENALTY_TIME
        contacts = {}
        for kind, penalty in PENALTY_COLLISION.items():
            contacts[kind] = events = getattr(result.contacts, kind)
            self._collisions[kind] += events
            self._collisions_1mm[kind] += getattr(result.contacts, f"{kind}_1mm")
            np.maximum(
                self._max_penetration[kind],
                result.contacts.penetration(kind),
                out=self._max_penetration[kind],
            )
            reward -= penalty * events
        self.last_step = StepOutcome(progress, contacts, result.clearance, result.finished)
        reward += REWARD_DONE * result.finished
        active = ~world.task_state.done | result.finished
        self._path_length += moved * active
        self._min_clearance = np.minimum(self._min_clearance, result.clearance)
        self._danger_time += scene.time_step * (result.clearance < DANGER_DISTANCE)
        self._trajectory.append(world.positions.copy())
        self._dynamic_trajectory.append(world.dynamic.positions.copy())

        truncate = self.num_steps >= self.max_cycles
        acting = self.agents
        obs, infos = self._observe(acting)
        rewards = {a: float(reward[self.agent_name_mapping[a]]) for a in acting}
        terminations = {a: bool(world.task_state.done[self.agent_name_mapping[a]]) for a in acting}
        truncations = {a: truncate and not terminations[a] for a in acting}
        self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        if not self.agents:
            summary = self.episode_metrics()
            for a in acting:
                infos[a]["episode"] = summary
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def episode_metrics(self) -> dict[str, Any]:
        """Metrics of the episode so far (final once the episode ended).

        Keys: ``collisions`` (events by kind, summed over robots), ``collided`` (any event),
        ``collisions_per_robot`` (by kind, (N,) lists), ``collisions_1mm`` (events of overlaps
        deeper than 1 mm, ``DEEP_CONTACT_DEPTH``, by kind, summed over robots),
        ``collided_1mm`` (any such event), ``max_penetration`` (m by kind, the deepest overlap
        of the episode, 0.0 if none), ``completion_time`` (s per robot, None
        if not done), ``success`` (every robot done), ``stuck`` (robots not done), ``time``
        (s), ``path_length`` (m per robot), ``optimal_path_length`` (m, straight lines through
        the task's points; for approach/orbit/return: in, one ring turn, out),
        ``min_clearance`` (m, smallest gap to anything), ``danger_time`` (s per robot with
        clearance below ``DANGER_DISTANCE``).
        """
        state = self.world.task_state
        done_time = [None if not math.isfinite(t) else float(t) for t in state.done_time]
        return {
            "collisions": {k: int(v.sum()) for k, v in self._collisions.items()},
            "collided": bool(sum(int(v.sum()) for v in self._collisions.values()) > 0),
            "collisions_per_robot": {k: v.tolist() for k, v in self._collisions.items()},
            "collisions_1mm": {k: int(v.sum()) for k, v in self._collisions_1mm.items()},
            "collided_1mm": bool(sum(int(v.sum()) for v in self._collisions_1mm.values()) > 0),
            "max_penetration": {
                k: float(v.max(initial=0.0)) for k, v in self._max_penetration.items()
            },
            "completion_time": done_time,
            "success": bool(state.done.all()),
            "stuck": int((~state.done).sum()),
            "time": float(self.world.time),
            "path_length": self._path_length.tolist(),
            "optimal_path_length": self._optimal_lengths().tolist(),
            "min_clearance": float(self._min_clearance.min()),
            "danger_time": self._danger_time.tolist(),
        }

    def _optimal_lengths(self) -> NDArray[np.float64]:
        task, world = self.scene.task, self.world
        starts = world.starts
        if task.kind == "goto":
            return np.linalg.norm(world.goals - starts, axis=1)
        if task.kind == "waypoints":
            pts = np.concatenate([starts[:, None], np.asarray(task.waypoints)], axis=1)
            return np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
        inward = np.maximum(np.linalg.norm(starts - task.center, axis=1) - task.orbit_ring, 0.0)
        return 2 * inward + 2 * np.pi * task.orbit_ring * task.orbit_turns

    # -- rendering ----------------------------------------------------------------------------

    @property
    def trajectory(self) -> NDArray[np.float64]:
        """(T + 1, N, 2) true robot positions since reset, m ((0, N, 2) before any reset)."""
        return np.array(self._trajectory).reshape(len(self._trajectory), self.scene.num_robots, 2)

    @property
    def dynamic_trajectory(self) -> NDArray[np.float64]:
        """(T + 1, M, 2) true dynamic-obstacle positions since reset, m."""
        steps = len(self._dynamic_trajectory)
        return np.array(self._dynamic_trajectory).reshape(steps, len(self.world.dynamic), 2)

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() without render_mode: pass render_mode at creation")
            return None
        from orca_env.env.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(scene: str | Scene = "scene3", **options: Any) -> OrcaParallelEnv:
    """The parallel environment of ``scene`` (a name or a TOML path); see :class:`OrcaParallelEnv`.

    Raises:
        TypeError: an unknown option (the message lists the valid ones).
    """
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise TypeError(f"unknown option(s) {unknown}; valid options: {list(OPTIONS)}")
    return OrcaParallelEnv(scene, **options)


def env(scene: str | Scene = "scene3", **options: Any) -> Any:
    """The AEC form of :func:`parallel_env` (PettingZoo's ``parallel_to_aec``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(scene, **options))
