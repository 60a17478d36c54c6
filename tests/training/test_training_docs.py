"""The training examples of docs/training.md run as written (the RLlib section has its own test).

Each Python block runs in a namespace of its own; the quick ``./scripts/train`` line runs through
``training.residual.main`` (the script passes its arguments there) with its output folder moved
to a temporary one. Each takes well under a minute on the project's 2-core machine.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from training import residual

ROOT = Path(__file__).resolve().parents[2]


def _page() -> str:
    """docs/training.md up to its RLlib section, if any."""
    text = (ROOT / "docs" / "training.md").read_text(encoding="utf-8")
    return re.split(r"^## RLlib", text, flags=re.M)[0]


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", _page(), flags=re.S)


def test_the_page_has_the_sb3_and_supersuit_examples() -> None:
    blocks = _python_blocks()
    assert len(blocks) == 2
    assert "RobotSlotVecEnv" in blocks[0] and "black_death_v3" in blocks[1]


@pytest.mark.parametrize("index", [0, 1], ids=["sb3", "supersuit"])
def test_python_example_trains_as_written(index: int) -> None:
    block = _python_blocks()[index]
    if "supersuit" in block:
        pytest.importorskip("supersuit", reason="SuperSuit is not installed ([dev] extra)")
    namespace: dict = {}
    exec(compile(block, "docs/training.md", "exec"), namespace)
    total = int(re.search(r"total_timesteps=([\d_]+)", block).group(1))  # type: ignore[union-attr]
    assert namespace["model"].num_timesteps >= total


def test_quick_training_command_runs_as_written(tmp_path: Path) -> None:
    lines = [line for line in _page().splitlines() if line.startswith("./scripts/train --")]
    assert len(lines) == 1
    args = shlex.split(lines[0])[1:]
    out = args.index("--out") + 1
    args[out] = str(tmp_path / Path(args[out]).name)
    residual.main(args)
    for name in ("model.zip", "model.json", "eval.json"):
        assert (Path(args[out]) / name).is_file()
