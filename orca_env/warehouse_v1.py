"""The ``warehouse`` scene, version 1, PettingZoo style:
``from orca_env import warehouse_v1``.

Generated from ``orca_env/scenes/data/warehouse.toml`` by
``python -m orca_env.env.scene_modules`` (``tests/env/test_registration.py`` checks that the
files match the scene files): do not edit.
"""

from functools import partial

from orca_env.env.parallel import env as _env
from orca_env.env.parallel import parallel_env as _parallel_env

__all__ = ["env", "parallel_env"]

parallel_env = partial(_parallel_env, "warehouse")
env = partial(_env, "warehouse")
