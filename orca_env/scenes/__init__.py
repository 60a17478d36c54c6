"""Scenes as validated data files: the paper's three scenes and the benchmark's own.

``load_scene(name_or_path, **options)`` returns a :class:`Scene`; ``list_scenes()`` names the
built-in ones; :mod:`orca_env.scenes.layouts` holds the layout generators (including the
per-reset draw of ``random_layout`` scenes), :mod:`orca_env.scenes.motions` the dynamic
obstacles' motions (``MOTIONS``, ``register_motion``), :mod:`orca_env.scenes.tasks` the task
logic. The file format is documented in docs/scenes.md.
"""

from orca_env.scenes import layouts
from orca_env.scenes.loader import list_scenes, load_scene
from orca_env.scenes.motions import MOTIONS, Motion, register_motion
from orca_env.scenes.spec import DynamicObstacleSpec, OrcaParams, Scene, TaskSpec

__all__ = [
    "MOTIONS",
    "DynamicObstacleSpec",
    "Motion",
    "OrcaParams",
    "Scene",
    "TaskSpec",
    "layouts",
    "list_scenes",
    "load_scene",
    "register_motion",
]
