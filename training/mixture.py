"""Training over a distribution of worlds: one SB3 ``VecEnv`` over several batched residual envs.

A mixture is a list of components, each a scene with its options and a number of copies (its
weight: the copies of a component step together in one :class:`ResidualVecEnv`, and every
copy gives one SB3 slot per robot). :class:`MixtureVecEnv` puts the components' slots side by
side: slots ``[o_i, o_i + E_i * N_i)`` are component i's, in its own slot order (copy-major),
and each component's slots are exactly what a :class:`ResidualVecEnv` of that scene, those
options, copies and episode seeds gives (tested slot for slot). Observation and action layouts
are the same in every scene (the environment's observation pads to K neighbours and L static
edges), so one policy serves them all; a component whose observation differs is refused.

A mixture is written as a TOML file (or one of :data:`MIXTURES`, by name)::

    name = "my_mixture"            # optional, recorded in the model's metadata

    [[component]]
    scene = "scene3_erratic"       # a scene name or file
    copies = 2                     # copies of every expansion below (default 1)
    options = { obstacle_speed = [0.47, 0.94, 1.41], noise_std = 0.01 }

An option given as a list expands the entry into one component per value (the product over
every listed option, in the order written), each with ``copies`` copies: a range of obstacle
speeds or noise levels is a few levels side by side, all present in every rollout. There is no
curriculum: the mixture is the same from the first step to the last (recorded as
``"curriculum": null``).
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv

from orca_env.scenes.options import SCENE_OPTIONS, check_scene_options
from training.residual_env import ResidualConfig, RewardWeights
from training.residual_vec_env import ResidualVecEnv

__all__ = [
    "MIXTURES",
    "Component",
    "Mixture",
    "MixtureVecEnv",
    "load_mixture",
    "parse_mixture",
]


@dataclass(frozen=True)
class Component:
    """One world of a mixture: ``copies`` copies of ``scene`` with scene ``options``."""

    scene: str
    options: dict[str, Any] = field(default_factory=dict)
    copies: int = 1

    @property
    def label(self) -> str:
        """``scene`` or ``scene(key=value, ...)``, for messages and tables."""
        if not self.options:
            return self.scene
        inner = ", ".join(
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.options.items()
        )
        return f"{self.scene}({inner})"


@dataclass(frozen=True)
class Mixture:
    """A named list of components (module docstring)."""

    name: str
    components: tuple[Component, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able: name, components (scene, options, copies), each one's share of the
        copies (``weights``) and ``curriculum`` (None: the mixture is fixed)."""
        total = sum(c.copies for c in self.components)
        return {
            "name": self.name,
            "components": [
                {"scene": c.scene, "options": dict(c.options), "copies": c.copies}
                for c in self.components
            ],
            "weights": [round(c.copies / total, 6) for c in self.components],
            "curriculum": None,
        }


def parse_mixture(data: Mapping[str, Any], source: str = "mixture") -> Mixture:
    """A :class:`Mixture` from the TOML table ``data`` (module docstring), every field checked.

    Raises:
        ValueError: a missing or malformed field, named with ``source`` and the entry's index,
            e.g. ``mix.toml: component[2].copies must be a positive integer, got 0``.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: a mixture is a table with [[component]] entries")
    unknown = sorted(set(data) - {"name", "component"})
    if unknown:
        raise ValueError(f"{source}: unknown field {unknown[0]!r} (fields: name, component)")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{source}: name must be a non-empty string, got {name!r}")
    entries = data.get("component")
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{source}: needs at least one [[component]] entry")
    components: list[Component] = []
    for i, entry in enumerate(entries):
        where = f"{source}: component[{i}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where} must be a table")
        extra = sorted(set(entry) - {"scene", "options", "copies"})
        if extra:
            raise ValueError(
                f"{where}: unknown field {extra[0]!r} (fields: scene, options, copies)"
            )
        scene = entry.get("scene")
        if not isinstance(scene, str) or not scene:
            raise ValueError(f"{where}.scene must be a scene name or file, got {scene!r}")
        copies = entry.get("copies", 1)
        if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
            raise ValueError(f"{where}.copies must be a positive integer, got {copies!r}")
        options = entry.get("options", {})
        if not isinstance(options, Mapping):
            raise ValueError(f"{where}.options must be a table of scene options")
        bad = sorted(set(options) - set(SCENE_OPTIONS))
        if bad:
            raise ValueError(
                f"{where}.options: unknown scene option {bad[0]!r}; scene options: "
                f"{', '.join(SCENE_OPTIONS)}"
            )
        levels = []
        for key, value in options.items():
            values = value if isinstance(value, list) else [value]
            if not values:
                raise ValueError(f"{where}.options.{key}: an empty list")
            levels.append([(key, v) for v in values])
        for combination in itertools.product(*levels):
            chosen = dict(combination)
            try:
                chosen = check_scene_options(f"{where}.options", chosen)
            except (TypeError, ValueError) as err:
                raise ValueError(str(err)) from None
            components.append(Component(scene, chosen, copies))
    return Mixture(name, tuple(components))


MIXTURE_TABLES: dict[str, dict[str, Any]] = {
    "generalist": {
        "component": [
            {"scene": "scene1", "options": {"noise_std": [0.0, 0.02]}, "copies": 2},
            {"scene": "scene2", "options": {"noise_std": [0.01, 0.02]}, "copies": 3},
            {"scene": "scene3", "options": {"obstacle_speed": [0.94, 1.41]}, "copies": 3},
            {
                "scene": "scene3_erratic",
                "options": {"obstacle_speed": [0.47, 0.94, 1.41]},
                "copies": 3,
            },
            {"scene": "circle", "options": {"num_robots": 16}, "copies": 2},
            {"scene": "crossing", "options": {"num_robots": 8}, "copies": 3},
            {"scene": "random", "options": {"num_robots": [8, 16]}, "copies": 2},
        ],
    },
}
MIXTURE_TABLES["generalist_no_crossing"] = {
    "component": [c for c in MIXTURE_TABLES["generalist"]["component"] if c["scene"] != "crossing"],
}
MIXTURES: dict[str, Mixture] = {
    name: parse_mixture(table, name) for name, table in MIXTURE_TABLES.items()
}
"""The mixtures shipped by name: ``generalist`` (every leaderboard scene, 13 components, 34
copies, 380 slots; obstacles at 0.5, 1 and 1.5 times the robots' 0.94 m/s in scene3_erratic, 1
and 1.5 times in scene3; measurement noise 0 and 2 cm in scene1, 1 and 2 cm in scene2, 1 cm
elsewhere; 16 robots in circle, 8 in crossing, 8 and 16 in random, where the leaderboard has
12) and ``generalist_no_crossing`` (the same without ``crossing``, to measure generalisation
to a scene left out). Few components with several copies each: every component costs one
batched env step and one base call per step, so levels are chosen, not crossed."""


def load_mixture(spec: str | Path) -> Mixture:
    """The mixture named ``spec`` (:data:`MIXTURES`) or written in the TOML file ``spec``.

    Raises:
        ValueError: neither a known name nor a readable TOML file, or a malformed field.
    """
    if str(spec) in MIXTURES:
        return MIXTURES[str(spec)]
    path = Path(spec)
    if not path.is_file():
        raise ValueError(
            f"mixture {str(spec)!r}: not a mixture name ({', '.join(MIXTURES)}) nor a TOML file"
        )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not a valid TOML mixture: {err}") from None
    return parse_mixture(data, str(path))


class MixtureVecEnv(VecEnv):
    """One SB3 slot per robot of every copy of every component (module docstring).

    Args:
        mixture: the components.
        config: the residual (base, mode, max correction), the same in every component.
        reward: the learner's reward weights.
        episode_seeds: ``episode_seeds(i, c)`` is the seed of the c-th episode component i
            starts (None: SB3's ``seed()`` seeds the next reset, component i's copies from
            ``s + offset_i``).
        **options: scene options for every component, below each component's own.
    """

    def __init__(
        self,
        mixture: Mixture,
        config: ResidualConfig | None = None,
        reward: RewardWeights | None = None,
        episode_seeds: Callable[[int, int], int] | None = None,
        **options: Any,
    ) -> None:
        self.mixture = mixture
        self.parts: list[ResidualVecEnv] = []
        for i, component in enumerate(mixture.components):
            seeds = None if episode_seeds is None else _component_seeds(episode_seeds, i)
            self.parts.append(
                ResidualVecEnv(
                    component.scene,
                    component.copies,
                    config,
                    reward,
                    episode_seeds=seeds,
                    **{**options, **component.options},
                )
            )
        first = self.parts[0]
        for component, part in zip(mixture.components, self.parts, strict=True):
            if part.observation_space != first.observation_space:
                raise ValueError(
                    f"mixture {mixture.name!r}: component {component.label} has observations "
                    f"of shape {part.observation_space.shape}, the first "
                    f"{first.observation_space.shape} (one policy needs one layout)"
                )
        sizes = [part.num_envs for part in self.parts]
        self.offsets = np.concatenate(([0], np.cumsum(sizes))).astype(int)
        self.config = first.config
        self.render_mode = None
        super().__init__(int(self.offsets[-1]), first.observation_space, first.action_space)
        self._actions: NDArray[Any] | None = None

    @property
    def episodes_started(self) -> int:
        """Episodes started since the last reset, over every component."""
        return sum(part.episodes_started for part in self.parts)

    def slots(self, index: int) -> slice:
        """The slots of component ``index``."""
        return slice(int(self.offsets[index]), int(self.offsets[index + 1]))

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        for part, offset in zip(self.parts, self.offsets, strict=False):
            part.seed(None if seed is None else seed + int(offset))
        return [seed] * self.num_envs

    def reset(self) -> NDArray[Any]:
        return np.concatenate([part.reset() for part in self.parts])

    def step_async(self, actions: NDArray[Any]) -> None:
        actions = np.asarray(actions)
        expected = (self.num_envs, 2)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {actions.shape}")
        self._actions = actions

    def step_wait(self) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list]:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        observations, rewards, dones, infos = [], [], [], []
        for i, part in enumerate(self.parts):
            part.step_async(actions[self.slots(i)])
            obs, reward, done, info = part.step_wait()
            observations.append(obs)
            rewards.append(reward)
            dones.append(done)
            infos.extend(info)
        return (
            np.concatenate(observations),
            np.concatenate(rewards),
            np.concatenate(dones),
            infos,
        )

    def close(self) -> None:
        for part in self.parts:
            part.close()

    def _part_of(self, slot: int) -> int:
        return int(np.searchsorted(self.offsets, slot, side="right") - 1)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [
            getattr(self.parts[self._part_of(i)].env, attr_name) for i in self._get_indices(indices)
        ]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for k in sorted({self._part_of(i) for i in self._get_indices(indices)}):
            setattr(self.parts[k].env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        results = {}
        out = []
        for i in self._get_indices(indices):
            k = self._part_of(i)
            if k not in results:
                env = self.parts[k].env
                results[k] = getattr(env, method_name)(*method_args, **method_kwargs)
            out.append(results[k])
        return out

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: Any = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[NDArray[np.uint8] | None]:
        return [None for _ in range(self.num_envs)]


def _component_seeds(seeds: Callable[[int, int], int], index: int) -> Callable[[int], int]:
    """Component ``index``'s episode seeds: c -> ``seeds(index, c)``."""
    return lambda c: seeds(index, c)
