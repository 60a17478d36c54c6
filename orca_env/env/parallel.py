"""The PettingZoo ``ParallelEnv`` of every orca-env scene."""

from __future__ import annotations

import inspect
import math
import operator
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from orca_env.env.metrics import (
    DANGER_DISTANCE,
    EPISODE_METRICS_KEY,
    EpisodeAccumulator,
    optimal_path_lengths,
)
from orca_env.env.observations import (
    KIND_DYNAMIC,
    KIND_PARKED,
    KIND_ROBOT,
    Measurement,
    MeasurementRows,
    build_observations,
    observation_size,
    own_slots,
    push_history,
    register_rows,
)
from orca_env.env.rewards import (
    PENALTY_COLLISION,
    PENALTY_TIME,
    REWARD_DONE,
    REWARD_PROGRESS,
    StepOutcome,
    step_outcome,
    step_rewards,
    task_snapshot,
)
from orca_env.scenes import load_scene, tasks
from orca_env.scenes.options import SCENE_OPTIONS
from orca_env.scenes.spec import Scene
from orca_env.world import World
from orca_env.world.sensing import measure, measure_nearest

__all__ = [
    "DANGER_DISTANCE",
    "INFO_FORMATS",
    "OPTIONS",
    "PENALTY_COLLISION",
    "PENALTY_TIME",
    "RESET_OPTIONS",
    "REWARD_DONE",
    "REWARD_PROGRESS",
    "CheckedParallelToAEC",
    "OrcaParallelEnv",
    "StepOutcome",
    "check_action",
    "check_reset_options",
    "check_seed",
    "env",
    "parallel_env",
]


RESET_OPTIONS: tuple[str, ...] = ()
"""Keys ``reset(options=...)`` reads: none (the env's options are set at creation)."""
_API_PROBE_KEYS = frozenset({"options"})
"""Tolerated (and ignored) reset keys: PettingZoo's ``api_test`` and ``parallel_api_test`` call
``reset(seed=0, options={"options": 1})`` to check the signature."""

_NOT_REAL = (bool, np.bool_, str, bytes, complex, np.complexfloating)
_NDARRAY_ONLY = {np.ndarray}
_DTYPE = operator.attrgetter("dtype")
_REAL_DTYPES = frozenset(np.dtype(code) for code in "efdgbhilqpBHILQP")
"""The native-byte-order int and float dtypes, those of actions the fast path stacks."""


def check_action(agent: str, action: Any, what: str = "action") -> NDArray[np.float64]:
    """``action`` as a (2,) float64 array; ValueError naming ``agent`` unless 2 finite numbers.

    The numbers must be real: ints or floats (Python or numpy). Bools, strings and complex
    numbers are refused rather than converted. ``what`` names the kind of action in the message
    (``"residual action"`` for the learner's).
    """
    try:
        a = np.asarray(action)
        if a.dtype.kind not in "fiu" or (
            isinstance(action, (list, tuple)) and any(isinstance(x, _NOT_REAL) for x in action)
        ):
            raise TypeError(a.dtype)
        a = a.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what} of {agent} must be 2 numbers (ints or floats, not bools, strings or "
            f"complex), got {action!r}"
        ) from None
    if a.shape != (2,):
        raise ValueError(f"{what} of {agent} must have shape (2,), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what} of {agent} is not finite: {a.tolist()}")
    return a


def check_seed(seed: Any) -> int | None:
    """``seed`` as a Python int (numpy integers accepted) or None.

    Raises:
        TypeError: a bool, a float or anything else that is not an integer (naming ``seed``).
        ValueError: a negative seed.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be None or an int >= 0, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return int(seed)


def check_reset_options(options: Any) -> None:
    """Refuse ``reset(options=...)`` that would be silently ignored.

    The env reads no reset options (``RESET_OPTIONS`` is empty): its options are set at
    creation. None and ``{}`` are fine; so is PettingZoo's signature probe ``{"options": 1}``.

    Raises:
        TypeError: ``options`` is not None or a dict.
        ValueError: any other key, naming it (and saying where an env option belongs).
    """
    if options is None:
        return
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be None or a dict, got {type(options).__name__}")
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS) - _API_PROBE_KEYS))
    if unknown:
        hint = ""
        env_keys = [k for k in unknown if k in OPTIONS]
        if env_keys:
            hint += f"; {env_keys} are env options: give them at creation, parallel_env(scene, ...)"
        if "seed" in unknown:
            hint += "; give the seed as reset(seed=...)"
        raise ValueError(
            f"unknown reset option(s) {unknown}: reset() reads none "
            f"(valid reset options: {list(RESET_OPTIONS)}){hint}"
        )


ROWS_FROM = 64
"""Robots acting in a step from which the env registers its :class:`MeasurementRows` (below,
stacking the rows costs a policy less than registering them costs every step)."""

INFO_FORMATS: tuple[str, ...] = ("measurement", "arrays", "none")
"""Values of the ``info_format`` option (see :class:`OrcaParallelEnv`, Arguments)."""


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
    Commands outside the max-speed disc are scaled onto it (any finite size: ``[1e300, 0]`` is
    max speed along x); NaN, infinite, wrongly shaped or non-real (bool, string, complex)
    commands raise ValueError naming the robot, and ``actions`` that is not a dict agent ->
    action raises TypeError. The scene's dynamics turn it into motion. With
    ``action_mode = "wheels"`` (``differential_drive`` scenes) an action is instead the (left,
    right) wheel speeds, m/s, each clipped to [-max_speed, max_speed].

    ## Observation Space
    ``Box(-inf, inf, (D,), float32)`` per robot, D from :func:`observation_size` (two more
    columns, the heading's cos and sin, with ``differential_drive``); the layout is in
    :mod:`orca_env.env.observations`. The raw measurements with entity ids and kinds are in
    ``infos[agent]["measurement"]`` (a :class:`Measurement`), which the scripted baselines use;
    the ``info_format`` option gives them as plain arrays instead, or leaves them out.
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
    ``max_cycles`` steps. When the episode ends every robot's ``infos`` carries
    ``"episode_metrics"`` (``EPISODE_METRICS_KEY``; not ``"episode"``, which Gymnasium's and
    SB3's episode statistics reserve): the metrics of the whole episode
    (:meth:`episode_metrics`).

    ## Arguments
    ``scene``: a built-in scene name (``orca_env.scenes.list_scenes()``) or a TOML file path.
    ``**scene_options``: override the scene; every scene option, with its unit and valid values,
    is a row of ``orca_env.scenes.options.SCENE_OPTION_TABLE`` (docs/scenes.md, options); a
    :class:`~orca_env.scenes.spec.Scene` object takes none (ValueError). ``render_mode``: ``None``,
    ``"rgb_array"`` or ``"human"``. ``k_nearest``, ``k_static``, ``history``: observation
    sizes. ``record_trajectory``: ``True`` (default) keeps every step of the episode for
    ``trajectory`` / ``dynamic_trajectory`` (at most ``max_cycles + 1`` frames, 16 bytes per
    entity and step), an int k >= 1 only the last k frames, ``False`` only the current one (the
    renderer then draws no trails). ``info_format``: what ``infos[agent]`` carries of the
    measurement (ValueError for another value):

    * ``"measurement"`` (default): ``infos[agent]["measurement"]``, a :class:`Measurement`, and
      the episode metrics at the end;
    * ``"arrays"``: the measurement's fields as numpy arrays under their own names
      (:meth:`Measurement.as_arrays`: ``positions`` (E, 2), ``visible`` (E,), ``kinds`` (E,),
      ``radii`` (E,), ``command``, ``pref_velocity``, ``target`` (2,), the scalars 0-d; with
      ``sensing_neighbors`` = K, ``positions`` (K + 1, 2), ``visible`` and ``entities`` (K + 1,)
      instead), the same keys, shapes and dtypes at every step, and nothing else: no episode
      metrics (read :meth:`episode_metrics`). For consumers that build a fixed spec of every
      info value from the reset's infos (TorchRL's ``PettingZooWrapper``);
    * ``"none"``: no measurement; ``infos[agent]`` is empty but for the episode metrics at the
      end (the cheapest; TorchRL then reads no infos at all).

    Unknown options raise TypeError.

    ``reset(seed=None, options=None)``: ``seed`` an int >= 0 (numpy integers too; not a bool);
    the env reads no reset ``options``, and any key raises ValueError (PettingZoo's signature
    probe ``{"options": 1}`` aside). ``step`` before the first ``reset`` and
    ``episode_metrics`` before it raise RuntimeError.

    ## Version History
    * v2 (scene1, scene3; scene3_erratic v1): the orbit is paced: a step counts at most the
      angle that orbiting on the ring at ``orbit_speed`` sweeps, so circling faster than
      asked does not finish sooner (:func:`orca_env.scenes.tasks.advance`).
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
        render_mode: str | None = None,
        k_nearest: int = 6,
        k_static: int = 4,
        history: int = 3,
        record_trajectory: bool | int = True,
        info_format: str = "measurement",
        **scene_options: Any,
    ) -> None:
        unknown = sorted(set(scene_options) - set(SCENE_OPTIONS))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown}; valid options: {list(OPTIONS)}")
        if isinstance(scene, Scene):
            if any(v is not None for v in scene_options.values()):
                raise ValueError("scene overrides need a scene name or path, not a Scene")
            self.scene = scene
        else:
            self.scene = load_scene(scene, **scene_options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        for name, value in (("k_nearest", k_nearest), ("k_static", k_static), ("history", history)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be an int >= 0, got {value!r}")
        if not isinstance(record_trajectory, (bool, np.bool_)) and (
            not isinstance(record_trajectory, (int, np.integer)) or record_trajectory < 1
        ):
            raise ValueError(
                f"record_trajectory must be True, False or an int >= 1 (frames kept), "
                f"got {record_trajectory!r}"
            )
        if not isinstance(info_format, str) or info_format not in INFO_FORMATS:
            raise ValueError(
                f"info_format must be one of {list(INFO_FORMATS)}, got {info_format!r}"
            )
        self.info_format = str(info_format)
        self.record_trajectory: bool | int = (
            bool(record_trajectory)
            if isinstance(record_trajectory, (bool, np.bool_))
            else int(record_trajectory)
        )
        self.render_mode = render_mode
        self.k_nearest, self.k_static, self.history = int(k_nearest), int(k_static), int(history)
        # Per-instance metadata (name, render_fps) shadows the class defaults on purpose.
        self.metadata = {  # type: ignore[misc]
            **self.metadata,
            "name": f"orca_env/{self.scene.id}-v{self.scene.version}",
            "render_fps": max(1, round(1.0 / self.scene.time_step)),
        }
        self.world = World(self.scene)
        n = self.scene.num_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self._possible_set = frozenset(self.possible_agents)
        m = len(self.world.dynamic)
        self.entity_names = tuple(self.possible_agents) + tuple(f"dynamic_{k}" for k in range(m))
        self.entity_kinds = np.array([KIND_ROBOT] * n + [KIND_DYNAMIC] * m, dtype=np.int64)
        self._obs_size = observation_size(
            self.k_nearest, self.k_static, self.history, self.scene.has_heading
        )
        self.max_cycles = self.scene.max_cycles
        self.agents: list[str] = []
        self.num_steps = 0
        self._started = False
        self.np_random, _ = seeding.np_random(None)
        self._renderer: Any = None
        self._index_of: list[str] = []
        self._index: list[int] = []
        self._index_rows = np.zeros(0, dtype=np.int64)  # _index as an array
        self._rows: MeasurementRows | None = None  # the last step's, see _observe
        self._all_index = list(range(n))
        # Frames since reset and their ring buffers (T, N, 2) / (T, M, 2), see _record_frame.
        self._frames = 0
        self._frame_bound = 1
        self._trajectory = np.empty((0, n, 2))
        self._dynamic_trajectory = np.empty((0, m, 2))
        # One space object per agent, the same on every call (as PettingZoo expects); built
        # here rather than cached on the method, which kept every env ever made alive.
        s = float(self.scene.max_speed)
        self.observation_spaces = {
            a: spaces.Box(-np.inf, np.inf, (self._obs_size,), np.float32)
            for a in self.possible_agents
        }
        self.action_spaces = {a: spaces.Box(-s, s, (2,), np.float32) for a in self.possible_agents}

    # -- spaces -----------------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        try:
            return self.observation_spaces[agent]
        except (KeyError, TypeError):
            self._check_agent(agent)
            raise

    def action_space(self, agent: str) -> spaces.Box:
        try:
            return self.action_spaces[agent]
        except (KeyError, TypeError):
            self._check_agent(agent)
            raise

    def _check_agent(self, agent: str) -> None:
        try:
            known = agent in self.agent_name_mapping
        except TypeError:  # unhashable
            known = False
        if not known:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    # -- episode ----------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict]]:
        """Start an episode; ``seed`` an int >= 0 or None, ``options`` None (none are read).

        Raises:
            TypeError: a ``seed`` that is not an integer (a bool included), ``options`` not a
                dict.
            ValueError: a negative ``seed``, or any ``options`` key (see
                :func:`check_reset_options`).
        """
        seed = check_seed(seed)
        check_reset_options(options)
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        self._started = True
        self.world.reset(self.np_random)
        n = self.scene.num_robots
        self.agents = list(self.possible_agents)
        self.num_steps = 0
        self.last_step: StepOutcome | None = None
        self._history = np.zeros((n, self.history, 2))
        self._radii = self.world.entity_radii()
        self._speed_list = self.world.max_speed.tolist()
        self._radius_list = self.world.radius.tolist()
        self._measured, self._visible, self._entities = self._measure()
        self._previous, self._previous_visible = self._measured, self._visible
        self._previous_entities = self._entities
        self._metrics = EpisodeAccumulator(n, self.scene.time_step)
        rt = self.record_trajectory
        self._frame_bound = (self.max_cycles + 1) if rt is True else (1 if rt is False else rt)
        self._frames = 0
        self._record_frame()
        obs, infos = self._observe(self.agents)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _record_frame(self) -> None:
        """Keep the true positions of this step: slot ``frames % bound`` of the buffers, which
        grow by doubling up to ``bound`` frames (``record_trajectory``)."""
        bound, slot = self._frame_bound, self._frames % self._frame_bound
        buf, dyn = self._trajectory, self._dynamic_trajectory
        if slot >= buf.shape[0]:
            cap = min(bound, max(2 * buf.shape[0], 64))
            grown = np.empty((cap, *buf.shape[1:]))
            grown_dyn = np.empty((cap, *dyn.shape[1:]))
            grown[: buf.shape[0]] = buf
            grown_dyn[: dyn.shape[0]] = dyn
            self._trajectory, self._dynamic_trajectory = buf, dyn = grown, grown_dyn
        buf[slot] = self.world.positions
        dyn[slot] = self.world.dynamic.positions
        self._frames += 1

    def _recorded(self, buf: NDArray[np.float64]) -> NDArray[np.float64]:
        """The recorded frames of ``buf`` in time order (a fresh array)."""
        frames, bound = self._frames, self._frame_bound
        if frames <= bound:
            return buf[:frames].copy()
        start = frames % bound
        return np.concatenate([buf[start:bound], buf[:start]])

    def _measure(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64] | None]:
        """This step's measurements: positions (N, E, 2), visible (N, E) and no slot entities
        (dense); with ``sensing_neighbors`` (N, S, 2), (N, S) and the (N, S) slot entities."""
        scene = self.scene
        if scene.sensing_neighbors is None:
            measured, visible = measure(
                self.world.entity_positions(),
                scene.num_robots,
                scene.noise_std,
                scene.sensing_range,
                self.np_random,
            )
            return measured, visible, None
        return measure_nearest(
            self.world.entity_positions(),
            scene.num_robots,
            scene.noise_std,
            scene.sensing_range,
            scene.sensing_neighbors,
            self.np_random,
        )

    def current_kinds(self) -> NDArray[np.int64]:
        """(E,) this step's entity kinds: robots, parked robots, dynamic obstacles."""
        kinds = self.entity_kinds.copy()
        if self.scene.finished_robots == "parked":
            kinds[: self.scene.num_robots][self.world.task_state.done] = KIND_PARKED
        return kinds

    def _observe(self, agents: list[str]) -> tuple[dict, dict]:
        world, scene = self.world, self.scene
        n = scene.num_robots
        kinds = self.current_kinds()
        entities = self._entities
        if entities is None:
            own = self._measured.diagonal(axis1=0, axis2=1).T  # (N, 2) measured own positions
        else:
            own = self._measured[np.arange(n), own_slots(entities)]
        target, pref = tasks.targets_and_preferred(
            scene.task, world.task_state, own, world.max_speed, world.starts, world.goals
        )
        radii = self._radii
        obs_all = build_observations(
            measured=self._measured,
            previous=self._previous,
            visible=self._visible,
            previous_visible=self._previous_visible,
            kinds=kinds,
            radii=radii,
            targets=target,
            prefs=pref,
            history=self._history,
            max_speed=world.max_speed,
            static_map=world.static_map,
            k_nearest=self.k_nearest,
            k_static=self.k_static,
            entities=entities,
            previous_entities=self._previous_entities,
            headings=world.headings if scene.has_heading else None,
        )
        info_format = self.info_format
        index = self._agent_index(agents)
        full = len(index) == n
        obs = dict(zip(agents, obs_all if full else obs_all[index], strict=True))
        if info_format == "none":
            return obs, {agent: {} for agent in agents}
        # Fresh arrays per call: infos of different calls must not share memory. Within one
        # call the robots share ``kinds`` and ``radii``; every other array is a row view of
        # an array made for this step (bounded measurements: its slots and their entities).
        radii = radii.copy()
        if full:
            measured, visible, commands = self._measured, self._visible, world.commands
            speeds, sizes, slot_entities = self._speed_list, self._radius_list, entities
        else:
            measured, visible = self._measured[index], self._visible[index]
            commands, pref, target = world.commands[index], pref[index], target[index]
            speeds = [self._speed_list[i] for i in index]
            sizes = [self._radius_list[i] for i in index]
            slot_entities = None if entities is None else entities[index]
        headings: list[float | None] = (
            [world.headings[i] for i in index] if scene.has_heading else [None] * len(index)
        )
        rows = zip(
            index,
            measured,
            visible,
            commands,
            pref,
            target,
            speeds,
            sizes,
            [None] * len(index) if slot_entities is None else slot_entities,
            headings,
            strict=True,
        )
        t, dt = world.time, scene.time_step
        new = tuple.__new__  # Measurement._make without its length check; fields in order
        measurements = [
            new(
                Measurement,
                (t, i, n, pos, vis, kinds, radii, cmd, pr, tg, speed, size, dt, ent, heading),
            )
            for i, pos, vis, cmd, pr, tg, speed, size, ent, heading in rows
        ]
        if info_format == "measurement" and len(index) >= ROWS_FROM:
            # Kept until the next step: policies find these rows of the step's measurements.
            self._rows = MeasurementRows(
                measurements,
                self._index_rows,
                measured,
                visible,
                slot_entities,
                commands,
                pref,
                target,
                world.max_speed if full else world.max_speed[index],
                world.radius if full else world.radius[index],
                kinds,
            )
            register_rows(self._rows)
        else:
            self._rows = None
        return obs, self._infos(agents, measurements)

    def _infos(self, agents: list[str], measurements: list[Measurement]) -> dict[str, dict]:
        """The agents' infos of their measurements, in the ``info_format``."""
        if self.info_format == "arrays":
            return {a: m.as_arrays() for a, m in zip(agents, measurements, strict=True)}
        return {a: {"measurement": m} for a, m in zip(agents, measurements, strict=True)}

    def _agent_index(self, agents: list[str]) -> list[int]:
        """The robot indices of ``agents`` (a list of agent names, in order), cached for the
        current list of live agents."""
        if agents == self._index_of:
            return self._index
        self._index_of, self._index = list(agents), [self.agent_name_mapping[a] for a in agents]
        self._index_rows = np.array(self._index, dtype=np.int64)
        return self._index

    def _commands(self, actions: dict[str, Any]) -> NDArray[np.float64]:
        """(N, 2) commands from the actions of the acting robots (zeros for the others)."""
        if not isinstance(actions, Mapping):
            raise TypeError(
                f"actions must be a dict agent -> action (one for each of env.agents), "
                f"got {type(actions).__name__}"
            )
        acting = self.agents
        try:
            values = list(map(actions.__getitem__, acting))
            # Only float or int arrays take the fast path; anything else is checked one by one.
            # Actions of robots that already finished (the last step's agents) are ignored.
            fast = (
                (len(actions) == len(acting) or actions.keys() <= self._possible_set)
                and set(map(type, values)) == _NDARRAY_ONLY
                and set(map(_DTYPE, values)) <= _REAL_DTYPES
            )
            if fast:
                stacked = np.array(values, dtype=np.float64)
                # A sum that overflows only sends finite actions down the slow path.
                fast = stacked.shape == (len(acting), 2) and math.isfinite(stacked.sum())
        except (KeyError, TypeError, ValueError):
            fast = False
        n = self.scene.num_robots
        if fast:
            index = self._agent_index(acting)
            if len(index) == n and index == self._all_index:  # everyone acts, in order
                return stacked
            commands = np.zeros((n, 2))
            commands[index] = stacked
            return commands
        commands = np.zeros((n, 2))
        # Slow path: find what is wrong, or accept actions of robots that already finished.
        unknown = set(actions) - self._possible_set
        if unknown:
            raise ValueError(f"actions for unknown agents: {sorted(unknown)}")
        missing = [a for a in acting if a not in actions]
        if missing:
            raise ValueError(f"no action for {missing}")
        for agent in acting:
            commands[self.agent_name_mapping[agent]] = check_action(agent, actions[agent])
        return commands

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One step with ``actions``, a dict agent -> (2,) velocity command (m/s), for every
        agent in ``env.agents``.

        Raises:
            RuntimeError: before the first ``reset()``, or after the episode ended.
            TypeError: ``actions`` is not a dict.
            ValueError: a bad action (naming the robot), a missing or unknown agent.
        """
        self.check_can_step()
        commands = self._commands(actions)
        world, scene = self.world, self.scene
        before = task_snapshot(
            scene.task, world.task_state, world.positions, world.starts, world.goals
        )
        result = world.step(commands, self.np_random)
        self.num_steps += 1
        self._sense()
        outcome, moved, on_task = step_outcome(
            before, world.positions, world.task_state, scene.task.orbit_ring, result
        )
        reward = step_rewards(outcome)
        self.last_step = outcome
        self._metrics.update(result.contacts, result.clearance, moved, on_task)
        self._record_frame()
        acting = self.agents
        obs, infos = self._observe(acting)

        done, truncate = world.task_state.done, self.num_steps >= self.max_cycles
        index = self._agent_index(acting)
        reward_list, done_list = reward.tolist(), done.tolist()
        if len(index) != len(reward_list):
            reward_list = [reward_list[i] for i in index]
            done_list = [done_list[i] for i in index]
        rewards = dict(zip(acting, reward_list, strict=True))
        terminations = dict(zip(acting, done_list, strict=True))
        truncations = (
            {a: not d for a, d in terminations.items()}
            if truncate
            else dict.fromkeys(acting, False)
        )
        if truncate or any(done_list):
            self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        else:
            self.agents = list(acting)
        if not self.agents and self.info_format != "arrays":
            summary = self.episode_metrics()
            for a in acting:
                infos[a][EPISODE_METRICS_KEY] = summary
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _sense(self) -> None:
        """After a world step: odometry (the command as executed, newest first) and this
        step's measurements (the last step's become the previous ones)."""
        push_history(self._history, self.world.commands)
        self._previous, self._previous_visible = self._measured, self._visible
        self._previous_entities = self._entities
        self._measured, self._visible, self._entities = self._measure()

    def check_can_step(self) -> None:
        """RuntimeError unless an episode is running (reset() was called and it has not ended)."""
        if not self.agents:
            if not self._started:
                raise RuntimeError("step() before reset(): reset() was never called")
            raise RuntimeError("step() after the episode ended: call reset()")

    def episode_metrics(self) -> dict[str, Any]:
        """Metrics of the episode so far (final once the episode ended); every key, with its
        unit and meaning, is in ``orca_env.env.metrics.METRIC_TABLE`` (docs/environment.md).

        Raises:
            RuntimeError: before the first ``reset()``.
        """
        if not self._started:
            raise RuntimeError("episode_metrics() before reset(): there is no episode yet")
        world = self.world
        optimal = optimal_path_lengths(self.scene.task, world.starts, world.goals)
        return self._metrics.episode_metrics(world.task_state, world.time, optimal)

    # -- rendering ----------------------------------------------------------------------------

    @property
    def trajectory(self) -> NDArray[np.float64]:
        """(T + 1, N, 2) true robot positions since reset, m ((0, N, 2) before any reset); with
        ``record_trajectory`` = k only the last k frames (False: the current one)."""
        return self._recorded(self._trajectory)

    @property
    def dynamic_trajectory(self) -> NDArray[np.float64]:
        """(T + 1, M, 2) true dynamic-obstacle positions since reset, m; bounded like
        :attr:`trajectory`."""
        return self._recorded(self._dynamic_trajectory)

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

    def __getstate__(self) -> dict[str, Any]:
        """Everything but the renderer (matplotlib state does not pickle) and the registered
        measurement rows (:class:`MeasurementRows`), so the env pickles,
        deep-copies and crosses process boundaries at any time; the copy draws anew on its
        first ``render``."""
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_rows"] = None  # registered for this env only (and a step's worth of arrays)
        return state


OPTIONS: tuple[str, ...] = (
    *SCENE_OPTIONS,
    *(
        p.name
        for p in inspect.signature(OrcaParallelEnv.__init__).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ),
)
"""Keyword options every scene accepts: the scene options (``SCENE_OPTION_TABLE``), then the
env's own keyword arguments (``render_mode``, ``k_nearest``, ...; see :class:`OrcaParallelEnv`)."""


def parallel_env(scene: str | Scene = "scene3", **options: Any) -> OrcaParallelEnv:
    """The parallel environment of ``scene`` (a name or a TOML path); see :class:`OrcaParallelEnv`.

    Raises:
        TypeError: an unknown option (the message lists the valid ones).
    """
    return OrcaParallelEnv(scene, **options)


class CheckedParallelToAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec_wrapper`` that checks each action when its agent acts.

    Its class-level ``metadata`` declares the render modes (an instance's is the parallel
    env's).

    PettingZoo's wrapper only collects the actions and hands them to the parallel env at the
    last agent's turn, so a NaN action of ``robot_0`` was reported at the last robot's step.
    Here every live agent's action goes through :func:`check_action` (ValueError naming the
    agent) in its own ``step``; dead steps (None for a finished agent) are PettingZoo's, and
    any other action for a finished agent raises PettingZoo's own ValueError before anything
    changes (PettingZoo's wrapper dropped the agent's entry first and failed an assert, after
    which even the right ``step(None)`` raised KeyError).
    """

    metadata: ClassVar[dict[str, Any]] = dict(OrcaParallelEnv.metadata)

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            action = check_action(agent, action)
        elif action is not None:
            self._was_dead_step(action)  # raises PettingZoo's ValueError, changes nothing
        super().step(action)


def env(scene: str | Scene = "scene3", **options: Any) -> Any:
    """The AEC form of :func:`parallel_env`: PettingZoo's ``parallel_to_aec`` (order enforcing
    included), with each action checked at its agent's turn (:class:`CheckedParallelToAEC`)."""
    return OrderEnforcingWrapper(CheckedParallelToAEC(parallel_env(scene, **options)))
