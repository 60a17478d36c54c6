"""Every built-in scene under its versioned names, generated from the scene files.

Registries: ids are ``orca_env/{scene}-v{version}``: ``pettingzoo.make("parallel",
"orca_env/scene3-v2")``, ``pettingzoo.make("aec", ...)``, and the single-agent view with
``gymnasium.make("orca_env:orca_env/scene3-v2")`` (Gymnasium's ``module:id`` form imports
``orca_env`` first, which registers everything).

Modules, PettingZoo style: ``orca_env.{scene}_v{version}`` (``from orca_env import scene3_v2``,
``import orca_env.scene3_v2``), with ``parallel_env`` and ``env`` bound to the scene. They are
not files: :class:`VersionedSceneFinder` makes them on import from :func:`list_scenes` and
each file's ``version``, so a scene file dropped into ``orca_env/scenes/data/`` has its module.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import re
import sys
from collections.abc import Sequence
from functools import partial
from types import ModuleType

import gymnasium
import pettingzoo

from orca_env.scenes import list_scenes
from orca_env.scenes.loader import SceneHeader, read_header

PACKAGE = "orca_env"
_VERSIONED = re.compile(r"(?P<scene>[a-z][a-z0-9_]*)_v(?P<version>[0-9]+)")


def _scene_id(scene: SceneHeader) -> str:
    return f"orca_env/{scene.id}-v{scene.version}"


def scene_ids() -> dict[str, str]:
    """Built-in scene name -> registered id."""
    return {name: _scene_id(read_header(name)) for name in list_scenes()}


def versioned_module_names() -> dict[str, str]:
    """``{scene}_v{version}`` -> scene name, for every built-in scene at its current version."""
    return {f"{name}_v{read_header(name).version}": name for name in list_scenes()}


def register_all() -> None:
    """Register every built-in scene (parallel, AEC and single-agent); safe to call again. Reads
    each file's header only (:func:`~orca_env.scenes.loader.read_header`): a map scene's map is
    converted when the scene is first loaded, not on ``import orca_env``."""
    for name in list_scenes():
        scene = read_header(name)
        env_id = _scene_id(scene)
        if env_id not in pettingzoo.parallel_registry:
            pettingzoo.register(
                "parallel", env_id, "orca_env.env.parallel:parallel_env", kwargs={"scene": name}
            )
        if env_id not in pettingzoo.aec_registry:
            pettingzoo.register("aec", env_id, "orca_env.env.parallel:env", kwargs={"scene": name})
        if env_id not in gymnasium.registry:
            # max_episode_steps: the scene's own step budget, which the env truncates at itself;
            # Gymnasium's TimeLimit then agrees with it (give both when changing max_cycles).
            gymnasium.register(
                env_id,
                entry_point="orca_env.env.single_agent:SingleAgentOrcaEnv",
                kwargs={"scene": name},
                max_episode_steps=scene.max_cycles,
            )


def _scene_of(module_name: str) -> str | None:
    """The built-in scene that ``module_name`` (``{scene}_v{version}``) names, or None when it
    names none; ModuleNotFoundError naming the current version when the version is wrong."""
    match = _VERSIONED.fullmatch(module_name)
    if match is None or match["scene"] not in list_scenes():
        return None
    scene = match["scene"]
    current = read_header(scene).version
    if match["version"] != str(current):
        raise ModuleNotFoundError(
            f"No module named '{PACKAGE}.{module_name}': scene {scene!r} is at version "
            f"{current}, its module is {PACKAGE}.{scene}_v{current}"
        )  # no ``name``: ``from orca_env import ...`` would replace this message with its own
    return scene


class VersionedSceneFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds and makes the modules ``orca_env.{scene}_v{version}`` (on ``sys.meta_path``)."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        package, _, name = fullname.rpartition(".")
        if package != PACKAGE or _scene_of(name) is None:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return None  # the default module

    def exec_module(self, module: ModuleType) -> None:
        from orca_env.env.parallel import env, parallel_env

        name = module.__name__.rpartition(".")[2]
        scene = _scene_of(name)
        assert scene is not None  # find_spec checked it
        version = name.rpartition("_v")[2]
        module.__doc__ = (
            f"The ``{scene}`` scene, version {version}, PettingZoo style: "
            f"``from orca_env import {name}``."
        )
        module.parallel_env = partial(parallel_env, scene)  # type: ignore[attr-defined]
        module.env = partial(env, scene)  # type: ignore[attr-defined]
        module.__all__ = ["env", "parallel_env"]  # type: ignore[attr-defined]


def install_versioned_modules() -> None:
    """Put :class:`VersionedSceneFinder` first on ``sys.meta_path`` (once): the scene files
    decide these names, ahead of any file a stale install may still have."""
    if not any(isinstance(f, VersionedSceneFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, VersionedSceneFinder())


def versioned_module(name: str) -> ModuleType:
    """The module ``orca_env.{name}`` for ``orca_env``'s ``__getattr__``; AttributeError when
    ``name`` is no versioned scene module (naming the current version when only it differs)."""
    try:
        scene = _scene_of(name)
    except ModuleNotFoundError as exc:
        raise AttributeError(f"module {PACKAGE!r} has no attribute {name!r}: {exc}") from None
    if scene is None:
        raise AttributeError(f"module {PACKAGE!r} has no attribute {name!r}")
    return importlib.import_module(f"{PACKAGE}.{name}")
