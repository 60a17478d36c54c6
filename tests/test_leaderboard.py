"""The committed leaderboard is what its commands produce.

The fast tests check that LEADERBOARD.md shows the committed JSON rows of its three tables
(main, blocks, learned) under the commands that made them; the slow ones
(``./scripts/test -m slow``) rerun three scene-3 cells and the shipped residual's cell of 200
episodes and compare them with the committed rows exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orca_env.bench import bench, format_markdown

ROOT = Path(__file__).resolve().parent.parent
ROWS = ROOT / "docs" / "leaderboard" / "main.json"
BLOCKS = ROOT / "docs" / "leaderboard" / "blocks.json"
LEARNED = ROOT / "docs" / "leaderboard" / "residual.json"


def test_leaderboard_shows_the_committed_rows() -> None:
    rows = json.loads(ROWS.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    assert text.startswith("# Leaderboard\n\nMade by `orca-env bench")
    assert format_markdown(rows) in text
    assert all(r["episodes"] >= 200 for r in rows)


@pytest.mark.parametrize("path", [BLOCKS, LEARNED], ids=["blocks", "learned"])
def test_leaderboard_sections_show_their_rows_under_their_command(path: Path) -> None:
    rows = json.loads(path.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    table = format_markdown(rows)
    assert table in text
    before = text[: text.index(table)]
    command = before[before.rindex("Made by `") :]
    assert f"--json docs/leaderboard/{path.name}" in command.split("`")[1]
    assert all(r["episodes"] >= 200 for r in rows)


def test_blocks_has_every_builtin_policy_at_1_cm_noise() -> None:
    from baselines.registry import BUILTIN_POLICIES

    rows = json.loads(BLOCKS.read_text())
    assert [r["policy"] for r in rows] == list(BUILTIN_POLICIES)
    assert {r["scene"] for r in rows} == {"blocks"}
    text = (ROOT / "LEADERBOARD.md").read_text()
    assert "--scenes blocks" in text and "--noise 0.01" in text


def test_learned_rows_share_the_episodes_of_the_main_table() -> None:
    learned = {r["policy"]: r for r in json.loads(LEARNED.read_text())}
    main = {(r["scene"], r["policy"]): r for r in json.loads(ROWS.read_text())}
    assert "residual" in learned
    for name, row in learned.items():
        if name != "residual":  # the same seeds, so the baselines' rows are identical
            assert row == main[(row["scene"], name)]


@pytest.mark.slow
def test_scene3_cells_reproduce_exactly() -> None:
    policies = ["orca", "orca_kf", "orca_cvkf"]
    committed = [r for r in json.loads(ROWS.read_text())
                 if r["scene"] == "scene3" and r["policy"] in policies]  # fmt: skip
    rerun = bench(["scene3"], policies, 200, seed=0, workers=2, progress=False)
    assert rerun == committed


@pytest.mark.slow
def test_shipped_residual_cell_reproduces_exactly() -> None:
    committed = [r for r in json.loads(LEARNED.read_text()) if r["policy"] == "residual"]
    assert bench(["scene3"], ["residual"], 200, seed=0, workers=2, progress=False) == committed
