"""The ``scene1`` scene, version 2, PettingZoo style:
``from orca_env import scene1_v2``.

Generated from ``orca_env/scenes/data/scene1.toml`` by
``python -m orca_env.env.scene_modules`` (``tests/env/test_registration.py`` checks that the
files match the scene files): do not edit.
"""

from functools import partial

from orca_env.env.parallel import env as _env
from orca_env.env.parallel import parallel_env as _parallel_env

__all__ = ["env", "parallel_env"]

parallel_env = partial(_parallel_env, "scene1")
env = partial(_env, "scene1")
