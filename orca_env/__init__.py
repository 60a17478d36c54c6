"""orca-env: ORCA collision avoidance as a reproducible multi-agent benchmark.

``orca_velocities`` is the RVO2-exact solver; ``parallel_env(scene, **options)`` and
``env(...)`` build the PettingZoo environments, ``vector_env(scene, num_envs, **options)`` E
copies of a scene as one batched environment of (E, N, ...) arrays. Importing the package
registers every built-in scene as ``orca_env/{scene}-v{version}`` in PettingZoo's registry
(parallel and AEC) and, as a single-agent view, in Gymnasium's, and provides the
PettingZoo-style modules ``orca_env.{scene}_v{version}`` (``from orca_env import scene3_v2``),
generated from the scene files (:mod:`orca_env.env.registration`). ``evaluate(policy,
scenes=..., episodes=..., seed=...)`` benches your own policy (:func:`orca_env.bench.evaluate`,
imported when first used).
"""

import importlib
from types import ModuleType
from typing import Any

from orca_env.core import PreparedObstacles, orca_velocities, prepare_obstacles
from orca_env.env import (
    OrcaParallelEnv,
    OrcaVectorEnv,
    SingleAgentOrcaEnv,
    env,
    parallel_env,
    vector_env,
)
from orca_env.env import registration as _registration
from orca_env.scenes import list_scenes, load_scene

__version__ = "0.5.0"

_registration.register_all()
_registration.install_versioned_modules()

__all__ = [
    "OrcaParallelEnv",
    "OrcaVectorEnv",
    "PreparedObstacles",
    "SingleAgentOrcaEnv",
    "__version__",
    "env",
    "evaluate",
    "list_scenes",
    "load_scene",
    "orca_velocities",
    "parallel_env",
    "prepare_obstacles",
    "vector_env",
]


def __getattr__(name: str) -> ModuleType | Any:
    """``orca_env.evaluate`` (imported on first use: the bench needs the baselines, which
    ``import orca_env`` does not load) and ``orca_env.{scene}_v{version}``, the versioned scene
    modules (PEP 562)."""
    if name == "evaluate":
        return importlib.import_module("orca_env.bench").evaluate
    return _registration.versioned_module(name)


def __dir__() -> list[str]:
    return sorted({*globals(), "evaluate", *_registration.versioned_module_names()})
