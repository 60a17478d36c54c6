"""The committed leaderboard is what its command produces.

The fast test checks that LEADERBOARD.md shows the committed JSON rows; the slow one
(``./scripts/test -m slow``) reruns three scene-3 cells of 200 episodes and compares them with
the committed rows exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orca_env.bench import bench, format_markdown

ROOT = Path(__file__).resolve().parent.parent
ROWS = ROOT / "docs" / "leaderboard" / "main.json"


def test_leaderboard_shows_the_committed_rows() -> None:
    rows = json.loads(ROWS.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    assert text.startswith("# Leaderboard\n\nMade by `orca-env bench")
    assert format_markdown(rows) in text
    assert all(r["episodes"] >= 200 for r in rows)


@pytest.mark.slow
def test_scene3_cells_reproduce_exactly() -> None:
    policies = ["orca", "orca_kf", "orca_cvkf"]
    committed = [r for r in json.loads(ROWS.read_text())
                 if r["scene"] == "scene3" and r["policy"] in policies]  # fmt: skip
    rerun = bench(["scene3"], policies, 200, seed=0, workers=2, progress=False)
    assert rerun == committed
