"""The bench machinery and the ``orca-env run`` / ``bench`` commands (issue 4 contracts)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from PIL import Image

from orca_env.bench import bench, episode_seed, wilson_interval
from orca_env.cli import main

SMALL = {"num_robots": 4, "max_cycles": 120}
"""Small, short episodes: scene1 with 4 robots, 6 s."""

ROW_KEYS = {
    "scene", "policy", "episodes", "collision_rate", "collision_rate_ci95",
    "collisions_per_robot_episode", "collision_kinds", "success_rate", "mean_completion_time",
    "min_separation", "stuck_rate",
}  # fmt: skip
"""The keys the issue names for every bench row (more are allowed)."""


def _bench_json(tmp_path: Path, name: str, *extra: str) -> list[dict]:
    out = tmp_path / name
    args = ["bench", "--scenes", "scene1", "--policies", "greedy", "orca", "--episodes", "3",
            "--num-robots", "4", "--max-cycles", "120", "--json", str(out), "--no-progress",
            *extra]  # fmt: skip
    assert main(args) == 0
    return json.loads(out.read_text())


def test_bench_rows_have_the_schema(tmp_path: Path) -> None:
    rows = _bench_json(tmp_path, "a.json")
    assert [(r["scene"], r["policy"]) for r in rows] == [("scene1", "greedy"), ("scene1", "orca")]
    for row in rows:
        assert set(row) >= ROW_KEYS
        assert row["episodes"] == 3
        low, high = row["collision_rate_ci95"]
        assert 0.0 <= low <= row["collision_rate"] <= high <= 1.0
        assert set(row["collision_kinds"]) == {"robot", "static", "dynamic"}
        assert 0.0 <= row["success_rate"] <= 1.0 and 0.0 <= row["stuck_rate"] <= 1.0


def test_same_seed_same_json_and_workers_do_not_matter(tmp_path: Path) -> None:
    one = _bench_json(tmp_path, "one.json", "--seed", "7", "--workers", "1")
    two = _bench_json(tmp_path, "two.json", "--seed", "7", "--workers", "2")
    again = _bench_json(tmp_path, "again.json", "--seed", "7")
    assert one == two == again
    other = _bench_json(tmp_path, "other.json", "--seed", "8")
    assert other != one


def test_markdown_output(tmp_path: Path) -> None:
    out = tmp_path / "table.md"
    _bench_json(tmp_path, "m.json", "--markdown", str(out))
    text = out.read_text()
    assert text.startswith("Made by `orca-env bench --scenes scene1 --policies greedy orca")
    assert "\n| scene | policy |" in text and "| scene1 | orca |" in text


def test_episode_seeds_derive_from_the_bench_seed() -> None:
    seeds = [episode_seed(0, k) for k in range(5)]
    assert len(set(seeds)) == 5 and seeds == [episode_seed(0, k) for k in range(5)]
    assert episode_seed(1, 0) != episode_seed(0, 0)


@pytest.mark.parametrize(("successes", "trials"), [(0, 10), (5, 10), (10, 10), (37, 200)])
def test_wilson_interval(successes: int, trials: int) -> None:
    low, high = wilson_interval(successes, trials)
    assert 0.0 <= low <= successes / trials <= high <= 1.0
    if 0 < successes < trials:
        assert low > 0.0 and high < 1.0


def test_wilson_interval_known_value() -> None:
    # 5 of 10: the Wilson 95 % interval is [0.2366, 0.7634].
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)


@pytest.mark.parametrize(
    ("args", "listed"),
    [
        (["bench", "--scenes", "scene9", "--episodes", "1"], "scene1"),
        (["bench", "--policies", "orcaa", "--episodes", "1"], "orca_kf"),
        (["run", "scene9", "--policy", "orca"], "scene3"),
        (["run", "scene1", "--policy", "nope"], "orca_cvkf"),
    ],
)
def test_unknown_names_are_clear_errors(args: list[str], listed: str) -> None:
    with pytest.raises(SystemExit, match=listed):
        main(args)


def test_bench_function_rejects_unknown_policy_before_work() -> None:
    with pytest.raises(ValueError, match="valid policies"):
        bench(["scene1"], ["nope"], 1, options=SMALL, progress=False)


def test_run_prints_metrics_and_writes_plot_and_gif(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot, gif = tmp_path / "t.png", tmp_path / "e.gif"
    base = ["run", "scene1", "--policy", "orca_cvkf", "--num-robots", "4", "--max-cycles", "40"]
    assert main([*base, "--plot", str(plot)]) == 0
    printed = capsys.readouterr().out
    metrics = json.loads(printed[printed.index("{") :])
    assert {"collisions", "success", "completion_time", "min_clearance"} <= set(metrics)
    assert Image.open(plot).format == "PNG"
    assert main([*base, "--max-cycles", "10", "--gif", str(gif)]) == 0
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 1


def test_entry_point_policy_appears_in_bench(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    module = "orca_env_bench_plugin"
    (tmp_path / f"{module}.py").write_text(
        textwrap.dedent(
            """
            from baselines.greedy import GreedyPolicy

            class Still(GreedyPolicy):
                name = "still"

                def act(self, observations, infos):
                    return {a: [0.0, 0.0] for a in observations}
            """
        )
    )
    info = tmp_path / f"{module}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[orca_env.policies]\nstill = {module}:Still\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    rows = bench(["scene1"], ["still"], 2, options=SMALL, progress=False)
    assert rows[0]["policy"] == "still"
    assert rows[0]["success_rate"] == 0.0 and rows[0]["stuck_rate"] == 1.0


def test_sweep_rows_and_plot(tmp_path: Path) -> None:
    from orca_env.bench import plot_sweep, sweep

    rows = sweep("scene3", ["greedy", "orca_cvkf"], "obstacle_speed_ratio", [0.5, 2.0], 1,
                 progress=False)  # fmt: skip
    assert [(r["value"], r["policy"]) for r in rows] == [
        (0.5, "greedy"), (0.5, "orca_cvkf"), (2.0, "greedy"), (2.0, "orca_cvkf"),
    ]  # fmt: skip
    assert all(r["parameter"] == "obstacle_speed_ratio" and r["episodes"] == 1 for r in rows)
    path = plot_sweep(rows, str(tmp_path / "sweep.png"))
    assert Image.open(path).format == "PNG"
    dynamic = plot_sweep(rows, str(tmp_path / "dyn.png"), metric="dynamic_collision_rate")
    assert Image.open(dynamic).format == "PNG"
    with pytest.raises(ValueError, match="metric must be one of"):
        plot_sweep(rows, str(tmp_path / "x.png"), metric="speed")
    with pytest.raises(ValueError, match="parameter must be one of"):
        sweep("scene3", ["greedy"], "speed", [1.0], 1, progress=False)
