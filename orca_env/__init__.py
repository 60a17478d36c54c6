"""orca-env: ORCA collision avoidance as a reproducible multi-agent benchmark.

``orca_velocities`` is the RVO2-exact solver; ``parallel_env(scene, **options)`` and
``env(...)`` build the PettingZoo environments. Importing the package registers every built-in
scene as ``orca_env/{scene}-v{version}`` in PettingZoo's registry (parallel and AEC) and, as a
single-agent view, in Gymnasium's.
"""

from orca_env.core import PreparedObstacles, orca_velocities, prepare_obstacles
from orca_env.env import OrcaParallelEnv, SingleAgentOrcaEnv, env, parallel_env
from orca_env.env.registration import register_all
from orca_env.scenes import list_scenes, load_scene

__version__ = "0.1.0"

register_all()

__all__ = [
    "OrcaParallelEnv",
    "PreparedObstacles",
    "SingleAgentOrcaEnv",
    "__version__",
    "env",
    "list_scenes",
    "load_scene",
    "orca_velocities",
    "parallel_env",
    "prepare_obstacles",
]
