"""Every built-in scene under its versioned names, generated from the scene files.

Registries: ids are ``orca_env/{scene}-v{version}``: ``pettingzoo.make("parallel",
"orca_env/scene3-v2")``, ``pettingzoo.make("aec", ...)``, and the single-agent view with
``gymnasium.make("orca_env:orca_env/scene3-v2")`` (Gymnasium's ``module:id`` form imports
``orca_env`` first, which registers everything).

Modules, PettingZoo style: ``orca_env.{scene}_v{version}`` (``from orca_env import scene3_v2``,
``import orca_env.scene3_v2``), with ``parallel_env`` and ``env`` bound to the scene. They are
files, ``orca_env/{scene}_v{version}.py``, generated from :func:`list_scenes` and each scene
file's ``version`` by ``python -m orca_env.env.scene_modules`` (so mypy and editors see them);
``tests/env/test_registration.py`` fails, naming that command, when they are out of date. A
wrong version (``orca_env.scene3_v1``) fails naming the current module
(:class:`WrongVersionFinder`).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import re
import sys
from collections.abc import Sequence
from types import ModuleType

import gymnasium
import pettingzoo

from orca_env.scenes import list_scenes
from orca_env.scenes.loader import scene_header

PACKAGE = "orca_env"
VERSIONED = re.compile(r"(?P<scene>[a-z][a-z0-9_]*)_v(?P<version>[0-9]+)")


def _scene_id(name: str, version: int) -> str:
    return f"orca_env/{name}-v{version}"


def scene_ids() -> dict[str, str]:
    """Built-in scene name -> registered id."""
    return {name: _scene_id(name, scene_header(name).version) for name in list_scenes()}


def versioned_module_names() -> dict[str, str]:
    """``{scene}_v{version}`` -> scene name, for every built-in scene at its current version."""
    return {f"{name}_v{scene_header(name).version}": name for name in list_scenes()}


def register_all() -> None:
    """Register every built-in scene (parallel, AEC and single-agent); safe to call again. Reads
    each file's header only (:func:`~orca_env.scenes.loader.scene_header`): a map scene's map is
    converted when the scene is first loaded, not on ``import orca_env``."""
    for name in list_scenes():
        header = scene_header(name)  # not load_scene: it would load the compiled kernels
        env_id = _scene_id(name, header.version)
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
                max_episode_steps=header.max_cycles,
            )


def _scene_of(module_name: str) -> str | None:
    """The built-in scene that ``module_name`` (``{scene}_v{version}``) names, or None when it
    names none; ModuleNotFoundError naming the current version when the version is wrong."""
    match = VERSIONED.fullmatch(module_name)
    if match is None or match["scene"] not in list_scenes():
        return None
    scene = match["scene"]
    current = scene_header(scene).version
    if match["version"] != str(current):
        raise ModuleNotFoundError(
            f"No module named '{PACKAGE}.{module_name}': scene {scene!r} is at version "
            f"{current}, its module is {PACKAGE}.{scene}_v{current}"
        )  # no ``name``: ``from orca_env import ...`` would replace this message with its own
    return scene


class WrongVersionFinder(importlib.abc.MetaPathFinder):
    """Last on ``sys.meta_path``: for ``orca_env.{scene}_v{version}`` that no file provides,
    a ModuleNotFoundError naming the scene's current module (or the command that generates
    it). It makes no module: the files do."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        package, _, name = fullname.rpartition(".")
        scene = _scene_of(name) if package == PACKAGE else None  # raises for a wrong version
        if scene is not None:
            raise ModuleNotFoundError(
                f"No module named {fullname!r}: the module of scene {scene!r} is not "
                "generated; run python -m orca_env.env.scene_modules"
            )
        return None


def install_version_check() -> None:
    """Put :class:`WrongVersionFinder` last on ``sys.meta_path`` (once): after every finder
    of files, so that it only ever answers for a name no file has."""
    if not any(isinstance(f, WrongVersionFinder) for f in sys.meta_path):
        sys.meta_path.append(WrongVersionFinder())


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
