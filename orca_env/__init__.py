"""orca-env: ORCA collision avoidance as a reproducible multi-agent benchmark."""

from orca_env.core import PreparedObstacles, orca_velocities, prepare_obstacles

__version__ = "0.1.0"

__all__ = ["PreparedObstacles", "__version__", "orca_velocities", "prepare_obstacles"]
