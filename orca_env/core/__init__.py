"""Pure array functions: ORCA half-planes, linear programs, neighbour search, obstacles."""

from orca_env.core._cache import drop_stale_cache

drop_stale_cache()

# The compiled modules must load after the stale-cache check above.
from orca_env.core.obstacles import PreparedObstacles, prepare_obstacles, validate_polygon
from orca_env.core.solver import (
    SolverInputs,
    orca_lines,
    orca_velocities,
    solve,
    solve_agent,
    solve_groups,
    solve_views,
    validate_inputs,
)

__all__ = [
    "PreparedObstacles",
    "SolverInputs",
    "orca_lines",
    "orca_velocities",
    "prepare_obstacles",
    "solve",
    "solve_agent",
    "solve_groups",
    "solve_views",
    "validate_inputs",
    "validate_polygon",
]
