"""The built wheel works alone: installed (not editable) in a fresh virtual environment, run from
outside the repository. Slow (it installs the pinned dependencies, torch included):
``./scripts/test -m slow tests/test_wheel.py``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], cwd: Path, timeout: float = 1800) -> str:
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.mark.slow
def test_the_wheel_installs_alone_and_runs_the_main_job(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT)], tmp_path)
    (wheel,) = dist.glob("orca_env-*-py3-none-any.whl")
    _run([sys.executable, "-m", "twine", "check", *map(str, dist.iterdir())], tmp_path)
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    python, work = venv / "bin" / "python", tmp_path / "elsewhere"
    work.mkdir()
    constraints = ROOT / "requirements" / "constraints.txt"
    _run(
        [str(python), "-m", "pip", "install", "--quiet", "-c", str(constraints), f"{wheel}[train]"],
        work,
    )
    where = _run([str(python), "-c", "import orca_env; print(orca_env.__file__)"], work)
    assert str(venv) in where and str(ROOT) not in where  # the installed copy, not the checkout
    out = _run([str(venv / "bin" / "orca-env"), "reproduce", "--episodes", "2", "--workers",
                "1", "--out", "out", "--no-progress"], work)  # fmt: skip
    assert "wrote out/reproduce.json" in out and (work / "out" / "scene3_orca.png").is_file()
    check = (
        "import orca_env; from pettingzoo.test import parallel_api_test; "
        "parallel_api_test(orca_env.parallel_env('scene1', max_cycles=30), num_cycles=30)"
    )
    _run([str(python), "-c", check], work)
    rows = _run([str(venv / "bin" / "orca-env"), "bench", "--scenes", "scene1", "--policies",
                 "residual", "orca_cvkf", "--episodes", "1", "--no-progress"], work)  # fmt: skip
    assert "| scene1 | residual |" in rows
