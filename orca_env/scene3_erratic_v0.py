"""The ``scene3_erratic`` scene, version 0, PettingZoo style.

``from orca_env import scene3_erratic_v0``.
"""

from functools import partial

from orca_env.env.parallel import env as _env
from orca_env.env.parallel import parallel_env as _parallel_env

parallel_env = partial(_parallel_env, "scene3_erratic")
env = partial(_env, "scene3_erratic")
