"""The bench machinery and the ``orca-env run`` / ``bench`` commands (docs/benchmark.md)."""

from __future__ import annotations

import json
import math
import re
import textwrap
from pathlib import Path

import pytest
from PIL import Image

from orca_env.bench import (
    bench,
    episode_seed,
    format_markdown,
    summarize,
    to_json,
    wilson_interval,
)
from orca_env.cli import main
from orca_env.env.metrics import ROW_VALUES

SMALL = {"num_robots": 4, "max_cycles": 120}
"""Small, short episodes: scene1 with 4 robots, 6 s."""

ROW_KEYS = {
    "scene", "policy", "episodes", "collision_rate", "collision_rate_ci95",
    "collisions_per_robot_episode", "collision_kinds", "success_rate", "mean_completion_time",
    "min_separation", "stuck_rate",
}  # fmt: skip
"""The keys every bench row must have (more are allowed; docs/benchmark.md)."""
DEPTH_KEYS = {
    "collision_rate_1mm", "collision_rate_1mm_ci95", "max_penetration",
    "dynamic_collision_rate_1mm", "dynamic_collision_rate_1mm_ci95",
}  # fmt: skip
"""The keys of contact depth (overlaps deeper than 1 mm, deepest overlap) in every row."""
KIND_KEYS = {
    "robot", "static", "dynamic", "robot_1mm", "static_1mm", "dynamic_1mm",
    "robot_max_penetration", "static_max_penetration", "dynamic_max_penetration",
}  # fmt: skip
"""The keys of a row's ``collision_kinds``."""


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
        assert set(row) >= ROW_KEYS | DEPTH_KEYS
        assert row["episodes"] == 3
        low, high = row["collision_rate_ci95"]
        assert 0.0 <= low <= row["collision_rate"] <= high <= 1.0
        low, high = row["collision_rate_1mm_ci95"]
        assert 0.0 <= low <= row["collision_rate_1mm"] <= high <= 1.0
        assert row["collision_rate_1mm"] <= row["collision_rate"]
        kinds = row["collision_kinds"]
        assert set(kinds) == KIND_KEYS
        assert all(0 <= kinds[f"{k}_1mm"] <= kinds[k] for k in ("robot", "static", "dynamic"))
        assert row["max_penetration"] == max(
            kinds[f"{k}_max_penetration"] for k in ("robot", "static", "dynamic")
        )
        assert row["max_penetration"] >= max(0.0, -row["min_separation"]) - 1e-12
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


def hand_episode(
    collisions: tuple[int, int, int] = (0, 0, 0),
    deep: tuple[int, int, int] = (0, 0, 0),
    depth: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> dict:
    """Metrics of a hand-made episode of 2 robots (both done); tuples: robot, static, dynamic."""
    kinds = ("robot", "static", "dynamic")
    return {
        "collisions": dict(zip(kinds, collisions, strict=True)),
        "collided": sum(collisions) > 0,
        "collisions_per_robot": {k: [c, 0] for k, c in zip(kinds, collisions, strict=True)},
        "collisions_1mm": dict(zip(kinds, deep, strict=True)),
        "collided_1mm": sum(deep) > 0,
        "max_penetration": dict(zip(kinds, depth, strict=True)),
        "completion_time": [10.0, 10.0],
        "success": True,
        "stuck": 0,
        "time": 10.0,
        "path_length": [5.0, 5.0],
        "optimal_path_length": [5.0, 5.0],
        "min_clearance": -max(depth) if max(depth) > 0 else 0.1,
        "danger_time": [0.0, 0.0],
        "seed": 0,
        "robots": 2,
        "max_speed": 1.0,
    }


def test_summarize_counts_contact_depth() -> None:
    episodes = [
        hand_episode((1, 0, 0), depth=(0.0005, 0.0, 0.0)),  # touching by 0.5 mm only
        hand_episode((0, 1, 2), deep=(0, 1, 1), depth=(0.0, 0.002, 0.004)),
        hand_episode((0, 0, 1), depth=(0.0, 0.0, 0.0008)),
        hand_episode(),
    ]
    row = summarize("scene1", "orca", episodes)
    assert row["collision_rate"] == 0.75 and row["dynamic_collision_rate"] == 0.5
    assert row["collision_rate_1mm"] == 0.25
    assert row["collision_rate_1mm_ci95"] == wilson_interval(1, 4)
    assert row["dynamic_collision_rate_1mm"] == 0.25
    assert row["dynamic_collision_rate_1mm_ci95"] == wilson_interval(1, 4)
    assert row["max_penetration"] == 0.004
    assert row["collisions_per_robot_episode"] == 5 / 8  # events deeper than 1 mm not again
    assert row["collision_kinds"] == {
        "robot": 1, "static": 1, "dynamic": 3,
        "robot_1mm": 0, "static_1mm": 1, "dynamic_1mm": 1,
        "robot_max_penetration": 0.0005, "static_max_penetration": 0.002,
        "dynamic_max_penetration": 0.004,
    }  # fmt: skip
    assert isinstance(row["collision_kinds"]["robot_1mm"], int)
    table = format_markdown([row])
    assert "| collision rate [95 % CI] | collision rate > 1 mm [95 % CI] |" in table
    assert "| min separation (m) | max depth (mm) |" in table
    low, high = wilson_interval(1, 4)
    assert "| 0.750 [" in table and f"| 0.250 [{low:.3f}, {high:.3f}] |" in table
    assert "| -0.004 | 4.0 |" in table
    header, rule, line = table.splitlines()[:3]
    assert header.count("|") == rule.count("|") == line.count("|")


def test_summarize_row_has_the_table_keys_in_order() -> None:
    """A row is ``scene``, ``policy``, ``fair``, then the row values of ``METRIC_TABLE``."""
    row = summarize("scene1", "orca_oracle", [hand_episode()])
    assert tuple(row) == ROW_VALUES
    assert (row["scene"], row["policy"], row["fair"]) == ("scene1", "orca_oracle", False)


def test_summarize_without_contacts_has_zero_depth() -> None:
    row = summarize("scene1", "orca", [hand_episode(), hand_episode()])
    assert row["collision_rate_1mm"] == 0.0 and row["max_penetration"] == 0.0
    assert row["collision_rate_1mm_ci95"] == wilson_interval(0, 2)
    assert all(v == 0 for v in row["collision_kinds"].values())


def strict_json(text: str) -> object:
    """``text`` parsed as strict JSON: Infinity, -Infinity and NaN are errors."""

    def reject(name: str) -> None:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=reject)


def test_strict_json_helper_rejects_what_python_writes_by_default() -> None:
    with pytest.raises(ValueError, match="Infinity"):
        strict_json(json.dumps({"min_separation": float("inf")}))


def test_a_lone_robot_has_no_separation_and_rows_are_strict_json() -> None:
    lone = {**hand_episode(), "min_clearance": float("inf")}  # nothing else in the scene
    row = summarize("scene1", "orca", [lone, lone])
    assert row["min_separation"] is None and row["mean_min_separation"] is None
    assert strict_json(to_json([row])) == [row]
    assert "| - | 0.0 |" in format_markdown([row])  # min separation, max depth
    mixed = summarize("scene1", "orca", [lone, hand_episode()])  # the finite one counts
    assert mixed["min_separation"] == mixed["mean_min_separation"] == 0.1


def test_to_json_writes_infinity_as_null_and_refuses_nan() -> None:
    assert strict_json(to_json({"a": [float("inf"), -float("inf"), 1.5]})) == {
        "a": [None, None, 1.5]
    }
    with pytest.raises(ValueError):
        to_json({"a": float("nan")})


def test_bench_json_with_one_robot_is_strict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "lone.json"
    one = ["--num-robots", "1", "--max-cycles", "3"]
    args = ["bench", "--scenes", "scene1", "--policies", "orca", "--episodes", "1", *one]
    assert main([*args, "--json", str(out), "--no-progress"]) == 0
    (row,) = strict_json(out.read_text())  # type: ignore[misc]
    assert row["min_separation"] is None and row["mean_min_separation"] is None
    capsys.readouterr()
    assert main(["run", "scene1", "--policy", "orca", *one, "--json", "-"]) == 0
    metrics = strict_json(capsys.readouterr().out)
    assert metrics["min_clearance"] is None  # type: ignore[index]
    assert main(["run", "scene1", "--policy", "orca", *one]) == 0
    assert "closest clearance: -" in capsys.readouterr().out


def test_summarize_needs_episodes() -> None:
    with pytest.raises(ValueError, match="no episodes"):
        summarize("scene1", "orca", [])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"episodes": 0}, "episodes must be an integer >= 1, got 0"),
        ({"episodes": -3}, "episodes must be an integer >= 1, got -3"),
        ({"workers": 0}, "workers must be an integer >= 1, got 0"),
        ({"seed": -1}, "seed must be an integer >= 0, got -1"),
    ],
)
def test_bench_and_sweep_reject_bad_counts_before_work(
    kwargs: dict, message: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from orca_env.bench import sweep

    _no_episodes(monkeypatch)
    call = {"episodes": 1, **kwargs}
    with pytest.raises(ValueError, match=message):
        bench(["scene1"], ["orca"], call.pop("episodes"), options=TINY, progress=False, **call)
    call = {"episodes": 1, **kwargs}
    with pytest.raises(ValueError, match=message):
        sweep("scene1", ["orca"], "noise_std", [0.0], progress=False, options=TINY, **call)


def test_sweep_checks_every_value_before_the_first_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    from orca_env.bench import sweep

    _no_episodes(monkeypatch)
    with pytest.raises(ValueError, match=r"noise_std, value -1: scene1\.toml: option noise_std"):
        sweep("scene1", ["orca"], "noise_std", [0.0, -1.0], 1, progress=False, options=TINY)
    with pytest.raises(ValueError, match=r"value 0: scene1\.toml: option obstacle_speed"):
        sweep("scene1", ["orca"], "obstacle_speed_ratio", [1.0, 0.0], 1, progress=False)
    with pytest.raises(ValueError, match="values must be finite"):
        sweep("scene1", ["orca"], "noise_std", [math.inf], 1, progress=False)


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
def test_unknown_names_are_clear_errors(
    args: list[str], listed: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as err:
        main(args)
    assert err.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("orca-env: ") and listed in line


def test_bench_function_rejects_unknown_policy_before_work() -> None:
    with pytest.raises(ValueError, match="valid policies"):
        bench(["scene1"], ["nope"], 1, options=SMALL, progress=False)


def test_run_prints_metrics_and_writes_plot_and_gif(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot, gif = tmp_path / "t.png", tmp_path / "e.gif"
    base = ["run", "scene1", "--policy", "orca_cvkf", "--num-robots", "4", "--max-cycles", "40"]
    assert main([*base, "--plot", str(plot), "--json", str(tmp_path / "m.json")]) == 0
    printed = capsys.readouterr().out
    assert len(printed.splitlines()) <= 6 and "success: " in printed and "contacts: " in printed
    metrics = json.loads((tmp_path / "m.json").read_text())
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


TINY = {"num_robots": 4, "max_cycles": 20}
"""Tinier episodes than SMALL (1 s) for the policy-spec tests."""


def test_two_variants_of_one_policy_are_two_rows() -> None:
    rows = bench(["scene1"], ["orca", "orca:margin=0.05"], 1, options=TINY, progress=False)
    assert [r["policy"] for r in rows] == ["orca", "orca:margin=0.05"]
    assert all(r["fair"] and r["episodes"] == 1 for r in rows)


def test_fair_comes_from_the_class_flag(monkeypatch: pytest.MonkeyPatch) -> None:
    from baselines.oracle import OrcaOraclePolicy
    from orca_env.bench import EpisodeJob, run_episode

    episode = run_episode(EpisodeJob("scene1", "orca_oracle", 0, TINY))

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("summarize built the policy")

    monkeypatch.setattr(OrcaOraclePolicy, "__init__", refuse)
    assert summarize("scene1", "orca_oracle", [episode])["fair"] is False
    assert summarize("scene1", "orca:margin=0.05", [episode])["fair"] is True


def _no_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    import orca_env.bench

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("an episode ran before the specs were checked")

    monkeypatch.setattr(orca_env.bench, "_run_all", refuse)


def test_bad_policy_options_fail_before_any_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    from orca_env.bench import sweep

    _no_episodes(monkeypatch)
    with pytest.raises(ValueError, match="'orca' has no option 'margn'"):
        bench(["scene1"], ["orca", "orca:margn=0.05"], 1, options=TINY, progress=False)
    with pytest.raises(ValueError, match="not key=value"):
        bench(["scene1"], ["orca:margin"], 1, options=TINY, progress=False)
    with pytest.raises(ValueError, match="'greedy' has no option 'margin'"):
        sweep("scene1", ["orca", "greedy"], "margin", [0.0], 1, progress=False, options=TINY)
    with pytest.raises(ValueError, match="margin must be"):  # the second value is bad
        sweep("scene1", ["orca"], "margin", [0.0, -1.0], 1, progress=False, options=TINY)


def test_sweep_over_margin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import orca_env.bench
    from orca_env.bench import plot_sweep, sweep

    ran: list[list[str]] = []
    real_bench = orca_env.bench.bench

    def spy(scenes: list[str], policies: list[str], *args: object, **kwargs: object) -> list:
        ran.append(list(policies))
        return real_bench(scenes, policies, *args, **kwargs)

    monkeypatch.setattr(orca_env.bench, "bench", spy)
    policies = ["orca", "orca_kf:literal=true,margin=0.3"]
    rows = sweep("scene1", policies, "margin", [0.0, 0.05], 1, progress=False, options=TINY)
    assert ran == [
        ["orca:margin=0.0", "orca_kf:literal=true,margin=0.0"],
        ["orca:margin=0.05", "orca_kf:literal=true,margin=0.05"],
    ]
    assert [(r["value"], r["policy"]) for r in rows] == [
        (0.0, "orca"), (0.0, "orca_kf:literal=true,margin=0.3"),
        (0.05, "orca"), (0.05, "orca_kf:literal=true,margin=0.3"),
    ]  # fmt: skip
    assert all(r["parameter"] == "margin" and r["episodes"] == 1 and r["fair"] for r in rows)
    assert Image.open(plot_sweep(rows, str(tmp_path / "margin.png"))).format == "PNG"


def test_cli_bench_takes_policy_specs(tmp_path: Path) -> None:
    out = tmp_path / "specs.json"
    args = ["bench", "--scenes", "scene1", "--policies", "orca", "orca:margin=0.02",
            "--episodes", "1", "--num-robots", "4", "--max-cycles", "20", "--json", str(out),
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert [r["policy"] for r in json.loads(out.read_text())] == ["orca", "orca:margin=0.02"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["bench", "--policies", "orca:margn=0.02", "--episodes", "1"], "no option 'margn'"),
        (["bench", "--policies", "orca:margin", "--episodes", "1"], "not key=value"),
        (["bench", "--policies", "orca:margin=-1", "--episodes", "1"], "margin must be"),
        (["run", "scene1", "--policy", "greedy:margin=0.1"], "'greedy' has no option"),
        (["bench", "--policies", "orcaa:margin=0.1", "--episodes", "1"], "unknown policy"),
        (["sweep", "--parameter", "margin", "--values", "0", "--policies", "orca", "greedy"],
         "'greedy' has no option 'margin'"),
    ],
)  # fmt: skip
def test_cli_bad_specs_are_one_line_errors(
    args: list[str], message: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    _no_episodes(monkeypatch)
    with pytest.raises(SystemExit) as err:
        main(args)
    assert err.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("orca-env: ") and message in line


def test_cli_bad_spec_exit_status() -> None:
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "orca_env.cli", "bench", "--policies", "orca:margn=1"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 2 and result.stdout == ""
    (line,) = result.stderr.splitlines()  # one line, no traceback
    assert line.startswith("orca-env: policy spec 'orca:margn=1'") and "margin" in line


def test_cli_sweep_parameters_and_reproduce_policies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import orca_env.bench
    from baselines.registry import BUILTIN_POLICIES
    from orca_env.bench import SWEEP_PARAMETERS
    from orca_env.cli import build_parser

    for parameter in SWEEP_PARAMETERS:
        parsed = build_parser().parse_args(["sweep", "--parameter", parameter, "--values", "0"])
        assert parsed.parameter == parameter
    seen: list[list[str]] = []

    def stop(scenes: list[str], policies: list[str], *args: object, **kwargs: object) -> None:
        seen.append(list(policies))
        raise KeyboardInterrupt  # stop reproduce before any episode

    monkeypatch.setattr(orca_env.bench, "bench", stop)
    with pytest.raises(SystemExit) as stopped:  # an interrupt: one line, status 130
        main(["reproduce", "--episodes", "1", "--out", str(tmp_path / "out")])
    assert stopped.value.code == 130
    assert seen == [list(BUILTIN_POLICIES)]


def test_cli_sweep_over_margin_defaults_to_policies_with_a_margin(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import orca_env.bench

    seen: list[list[str]] = []

    def fake_sweep(scene: str, policies: list[str], *args: object, **kwargs: object) -> list:
        seen.append(list(policies))
        return []

    monkeypatch.setattr(orca_env.bench, "sweep", fake_sweep)
    assert main(["sweep", "--scene", "scene1", "--parameter", "margin", "--values", "0"]) == 0
    (policies,) = seen
    assert {"orca", "orca_kf", "orca_cvkf"} <= set(policies)
    assert "greedy" not in policies and "apf" not in policies


@pytest.mark.parametrize(
    ("backend", "address", "message"),
    [
        ("dask", None, "backend must be one of ['local', 'ray'], got 'dask'"),
        ("local", "auto", "an address ('auto') needs backend 'ray'"),
    ],
)
def test_a_bad_backend_fails_before_any_episode(
    backend: str, address: str | None, message: str
) -> None:
    from orca_env.bench import sweep

    with pytest.raises(ValueError, match=re.escape(message)):
        bench(["scene1"], ["orca"], 1, options=SMALL, backend=backend, address=address)
    with pytest.raises(ValueError, match=re.escape(message)):
        sweep("scene1", ["orca"], "noise_std", [0.0], 1, backend=backend, address=address)


def test_the_local_bench_does_not_import_ray() -> None:
    """Ray is imported only when ``backend="ray"`` asks for it."""
    import subprocess
    import sys

    code = (
        "import sys; from orca_env.bench import bench, sweep; "
        "bench(['scene1'], ['orca'], 1, options={'num_robots': 2, 'max_cycles': 5}, "
        "progress=False); assert 'ray' not in sys.modules, 'ray was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


@pytest.mark.parametrize("workers", [1, 2])
def test_batched_episodes_equal_one_episode_at_a_time(workers: int) -> None:
    """A pair's episodes run in batches (a batched env, a batched policy or one per copy)
    give, episode for episode, what each episode run alone gives, whatever the workers."""
    import orca_env.bench as bench_module

    scenes, policies = ["scene3", "random"], ["orca_kf", "apf", "orca_oracle", "greedy"]
    options = {"max_cycles": 60}
    jobs = [
        bench_module.EpisodeJob(s, p, bench_module.episode_seed(4, k), options)
        for s in scenes
        for p in policies
        for k in range(5)
    ]
    tasks = bench_module._tasks(jobs, workers)
    assert all(isinstance(t, bench_module.EpisodeBatch) for t in tasks)
    alone = [bench_module.run_episode(job) for job in jobs]
    batched = bench_module._run_all(jobs, workers, progress=False)
    assert bench_module.to_json(batched) == bench_module.to_json(alone)


def test_a_residual_runs_in_batches_and_another_file_policy_one_episode_a_task() -> None:
    """A learned residual's policy has a batched form (training.policy.ResidualPolicy.batched),
    so its episodes run in batches; an RLlib checkpoint's run one a task."""
    import orca_env.bench as bench_module

    pytest.importorskip("stable_baselines3")
    jobs = [bench_module.EpisodeJob("scene1", "residual:model.zip", s) for s in range(3)]
    (task,) = bench_module._tasks(jobs, 1)
    assert isinstance(task, bench_module.EpisodeBatch) and task.seeds == (0, 1, 2)
    rllib = [bench_module.EpisodeJob("scene1", "rllib:checkpoint", s) for s in range(3)]
    assert bench_module._tasks(rllib, 2) == rllib


def test_bench_prints_a_compact_table_and_the_whole_one_with_wide(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = ["bench", "--scenes", "scene3_erratic", "--policies", "orca_cvkf:accel_std_dynamic=8"]
    assert main([*args, "--episodes", "1", "--max-cycles", "5", "--no-progress"]) == 0
    compact = capsys.readouterr().out
    assert max(len(line) for line in compact.splitlines()) <= 120  # a 120-column terminal
    assert "| > 1 mm [95 % CI] | contact | success | safe | time (s) | stuck |" in compact
    assert main([*args, "--episodes", "1", "--max-cycles", "5", "--no-progress", "--wide"]) == 0
    assert "| robot / static / dynamic |" in capsys.readouterr().out
