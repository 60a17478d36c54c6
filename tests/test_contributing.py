"""The walks of docs/contributing.md, done on a copy of the repository.

A throw-away motion, scene, policy and metric are added to a copy exactly as the guide says;
each walk must touch only files its **Files** line names, and the copy must then run them: the
scene through the registry, its generated module, the bench and the command line, the metric in
the episode metrics and in the regenerated docs, and the copy's own motion and metrics tests.
"""

from __future__ import annotations

import fnmatch
import hashlib
import os
import re
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "contributing.md"
COPIED = (
    "orca_env",
    "baselines",
    "docs",
    "README.md",
    "pyproject.toml",
    "tests/env",
    "tests/scenes",
)


def guide_files(heading: str) -> list[str]:
    """The paths on the **Files** line of the guide's section ``heading``, placeholders such as
    ``<id>`` turned into ``*``."""
    text = GUIDE.read_text()
    section = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    line = next(x for x in section.splitlines() if x.startswith("**Files:**"))
    return [re.sub(r"<[a-z]+>", "*", p) for p in re.findall(r"`([^`]+)`", line)]


def snapshot(root: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``root`` (caches left out)."""
    found = {}
    for path in root.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts:
            found[path.relative_to(root).as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def edit(path: Path, old: str, new: str) -> None:
    """Replace the one occurrence of ``old`` in ``path`` with ``new``."""
    text = path.read_text()
    assert text.count(old) == 1, f"{path}: {old!r} occurs {text.count(old)} times"
    path.write_text(text.replace(old, new))


def add_motion(repo: Path) -> None:
    motions = repo / "orca_env/scenes/motions.py"
    motions.write_text(
        motions.read_text()
        + textwrap.dedent('''

            @register_motion
            class SteadyHeading(Motion):
                """Straight on at max_speed along ``direction_deg`` from +x (a guide's example)."""

                name = "steady_heading"
                fields = ("direction_deg",)

                @classmethod
                def read(cls, t: Table, radius: float, max_speed: float) -> dict[str, Any]:
                    heading = t.number("direction_deg")
                    return {"start": t.point("start"), "params": {"direction_deg": heading}}

                def next_position(
                    self, position: Position, dt: float, robot_positions: NDArray[np.float64]
                ) -> Position:
                    heading = math.radians(self.spec.params["direction_deg"])
                    reach = self.spec.max_speed * dt
                    return (
                        position[0] + reach * math.cos(heading),
                        position[1] + reach * math.sin(heading),
                    )
            ''')
    )
    edit(
        repo / "docs/scenes.md",
        "| `pursue` |",
        "| `steady_heading` | `direction_deg` | float | deg | its heading from +x |\n| `pursue` |",
    )


SCENE = """\
id = "walk_scene"
version = 0
description = "Four robots cross a square while a disc drifts through (a guide's example)."
time_step = 0.1  # s
max_cycles = 80  # steps

[robots]
radius = 0.2  # m
max_speed = 1.0  # m/s
layout = "circle"
count = 4  # robots
circle_radius = 2.0  # m

[task]
kind = "goto"
goals = "layout"  # the antipodes
goal_tolerance = 0.1  # m

[orca]
neighbor_dist = 4.0  # m, >= 2 x 1.0 m/s x 2 s
max_neighbors = 4  # every other robot and the disc
time_horizon = 2.0  # s
time_horizon_obst = 2.0  # s

[[dynamic_obstacles]]
motion = "steady_heading"
radius = 0.2  # m
max_speed = 0.5  # m/s
start = [-3.0, 3.0]  # m
direction_deg = -45.0  # deg, toward the centre
"""


def add_scene(repo: Path) -> None:
    (repo / "orca_env/scenes/data/walk_scene.toml").write_text(SCENE)
    assert "wrote walk_scene_v0.py" in run_in(repo, "-m", "orca_env.env.scene_modules")
    edit(
        repo / "docs/scenes.md",
        "| `blocks` |",
        "| `walk_scene` | the guide's example | 4 | 0 / 1 | - |\n| `blocks` |",
    )
    edit(
        repo / "README.md",
        "| `blocks` |",
        "| `walk_scene` | the guide's example | 4 | - |\n| `blocks` |",
    )


def add_policy(repo: Path) -> None:
    (repo / "baselines/still.py").write_text(
        textwrap.dedent('''\
            """``still``: every robot commands zero velocity (a guide's example)."""

            from __future__ import annotations

            import numpy as np
            from numpy.typing import NDArray

            from baselines.base import PolicyContext


            class StillPolicy:
                """Zero velocity for every robot."""

                name = "still"
                needs_true_state = False

                def reset(self, context: PolicyContext, seed: int | None = None) -> None:
                    """Nothing to clear."""

                def act(
                    self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
                ) -> dict[str, NDArray[np.float64]]:
                    """(2,) zeros, m/s, per agent."""
                    return {agent: np.zeros(2) for agent in observations}
            ''')
    )
    registry = repo / "baselines/registry.py"
    edit(
        registry,
        "from baselines.orca_kf import OrcaKalmanPolicy\n",
        "from baselines.orca_kf import OrcaKalmanPolicy\nfrom baselines.still import StillPolicy\n",
    )
    edit(
        registry, "        OrcaOraclePolicy,\n", "        OrcaOraclePolicy,\n        StillPolicy,\n"
    )
    edit(
        repo / "docs/baselines.md",
        "| `apf` |",
        "| `still` | zero velocity (the guide's example) | none |\n| `apf` |",
    )


def add_metric(repo: Path) -> None:
    metrics = repo / "orca_env/env/metrics.py"
    edit(
        metrics,
        '    _row("scene",',
        '    _episode("worst_danger_time", "s", "the most time one robot spent in danger"),\n'
        '    _row("scene",',
    )
    edit(
        metrics,
        '            "danger_time": self.danger_time.tolist(),\n',
        '            "danger_time": self.danger_time.tolist(),\n'
        '            "worst_danger_time": float(self.danger_time.max(initial=0.0)),\n',
    )
    run_in(repo, "-m", "orca_env.env.metrics_docs", "docs")


def run_in(repo: Path, *args: str) -> str:
    """Run ``python ARGS`` in the copy (which comes first on the path); its stdout."""
    env = {**os.environ, "PYTHONPATH": str(repo), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, *args], cwd=repo, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"python {' '.join(args)} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


WALKS: dict[str, Callable[[Path], None]] = {
    "Adding a motion of dynamic obstacles": add_motion,
    "Adding a scene": add_scene,
    "Adding a policy": add_policy,
    "Adding a metric": add_metric,
}

CHECK = """\
import orca_env
from baselines.registry import make_policy, policy_names
from baselines.rollout import run_episode
from orca_env.bench import bench
from orca_env.cli import main

assert "walk_scene" in orca_env.list_scenes()
from orca_env import walk_scene_v0

env = walk_scene_v0.parallel_env()
assert env.metadata["name"] == "orca_env/walk_scene-v0"
metrics = run_episode(env, make_policy("orca"), seed=1)
assert metrics["worst_danger_time"] == max(metrics["danger_time"]), metrics
assert abs(env.world.dynamic.positions[0, 0] + 3.0) > 1.0  # the disc drifted
assert "still" in policy_names()
rows = bench(["walk_scene"], ["still", "orca"], 2, progress=False)
assert [r["policy"] for r in rows] == ["still", "orca"]
assert rows[0]["success_rate"] == 0.0 and rows[1]["success_rate"] == 1.0, rows
assert main(["run", "walk_scene", "--policy", "still", "--max-cycles", "5"]) == 0
print("walked")
"""


@pytest.fixture(scope="module")
def walked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, set[str]]]:
    """A copy of the repository after every walk, and the files each walk changed."""
    repo = tmp_path_factory.mktemp("walk") / "repo"
    for name in COPIED:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, repo / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            repo.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, repo / name)
    changed = {}
    for heading, walk in WALKS.items():
        before = snapshot(repo)
        walk(repo)
        after = snapshot(repo)
        changed[heading] = {
            p for p in before.keys() | after.keys() if before.get(p) != after.get(p)
        }
    return repo, changed


@pytest.mark.parametrize("heading", list(WALKS))
def test_walk_touches_only_the_files_the_guide_names(
    walked: tuple[Path, dict[str, set[str]]], heading: str
) -> None:
    _, changed = walked
    named = guide_files(heading)
    assert changed[heading], f"{heading}: the walk changed nothing"
    for path in sorted(changed[heading]):
        assert any(fnmatch.fnmatch(path, p) for p in named), f"{heading}: {path} not in {named}"


def test_the_walked_copy_runs_what_was_added(walked: tuple[Path, dict[str, set[str]]]) -> None:
    repo, _ = walked
    assert "walked" in run_in(repo, "-c", CHECK)
    assert "worst_danger_time" in (repo / "docs/environment.md").read_text()
    tests = ["tests/scenes/test_motions.py", "tests/env/test_metrics.py"]
    run_in(repo, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests)


def test_every_section_has_a_files_line() -> None:
    headings = re.findall(r"^## (.+)$", GUIDE.read_text(), flags=re.M)
    assert set(WALKS) <= set(headings)
    for heading in headings:
        for pattern in guide_files(heading):
            path = pattern.replace("*", "x")
            assert "*" in pattern or (ROOT / path).exists(), f"{heading}: {pattern} does not exist"
