"""``orca-env perf-env`` with scene options: the scale table (figures, not timed)."""

from __future__ import annotations

import pytest

from orca_env.cli import main


def test_perf_env_with_scene_options_prints_the_scale_figures(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["perf-env", "--scene", "random", "--num-robots", "30", "--sensing-neighbors", "4"]
    assert main([*argv, "--steps", "3", "--policy", "orca", "greedy"]) == 0
    out = capsys.readouterr().out
    assert "random (num_robots=30, sensing_neighbors=4)" in out
    assert "| policy | robots | robot-steps per second | x R | steps per second |" in out
    assert "| orca | 30 |" in out and "| greedy | 30 |" in out
    assert "| R: bare Python loop around pyrvo, 12 agents | 12 |" in out
