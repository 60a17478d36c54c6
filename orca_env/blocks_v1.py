"""The ``blocks`` scene, version 1, PettingZoo style: ``from orca_env import blocks_v1``."""

from functools import partial

from orca_env.env.parallel import env as _env
from orca_env.env.parallel import parallel_env as _parallel_env

parallel_env = partial(_parallel_env, "blocks")
env = partial(_env, "blocks")
