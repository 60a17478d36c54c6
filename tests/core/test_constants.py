"""The core's constants live in ``orca_env.core.constants`` and stay importable where they were."""

from __future__ import annotations

import importlib

import pytest

from orca_env.core import constants

FORMER_HOMES = {
    "orca_env.core.obstacles": ("RVO_EPSILON", "MAX_COORDINATE", "MIN_EDGE_LENGTH"),
    "orca_env.core.linear_programs": ("RVO_EPSILON",),
    "orca_env.core.orca_lines": ("RVO_EPSILON",),
    "orca_env.core.solver": (
        "MAX_COORDINATE",
        "MAX_SPEED",
        "MAX_RADIUS",
        "TIME_RANGE",
        "OBSTACLE_SLACK",
    ),
}


@pytest.mark.parametrize("module", list(FORMER_HOMES))
def test_former_names_are_the_constants(module: str) -> None:
    """Each old name is the very object of the constants module."""
    old = importlib.import_module(module)
    for name in FORMER_HOMES[module]:
        assert getattr(old, name) is getattr(constants, name)
