"""PettingZoo and Gymnasium environments over the world and scenes."""

from orca_env.env.observations import Measurement, observation_size
from orca_env.env.parallel import OrcaParallelEnv, env, parallel_env
from orca_env.env.single_agent import SingleAgentOrcaEnv
from orca_env.env.vector import OrcaVectorEnv, vector_env

__all__ = [
    "Measurement",
    "OrcaParallelEnv",
    "OrcaVectorEnv",
    "SingleAgentOrcaEnv",
    "env",
    "observation_size",
    "parallel_env",
    "vector_env",
]
