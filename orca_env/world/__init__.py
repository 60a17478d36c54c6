"""The true state: robots, static polygons, dynamic obstacles, contacts, sensing."""

from orca_env.world.world import StepResult, World

__all__ = ["StepResult", "World"]
