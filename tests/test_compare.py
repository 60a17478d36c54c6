"""Per-episode records and the paired comparison (``orca-env bench --episodes-json``,
``orca-env compare``; docs/benchmark.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from scipy.stats import binomtest

from orca_env.bench import TEST_SEED, VALIDATION_SEED, bench, episode_seed, run_bench
from orca_env.cli import main
from orca_env.compare import compare, compare_cells, compare_records, format_comparison
from orca_env.records import (
    RECORD_FIELDS,
    episode_record,
    merge_records,
    read_records,
    records_document,
    records_to_json,
)

SMALL = {"num_robots": 4, "max_cycles": 120}
"""Small, short episodes: 4 robots, 6 s."""


def _record(k: int, collided_1mm: bool, collided: bool, success: bool, time: float | None):
    return {
        "episode": k,
        "seed": 1000 + k,
        "collided": collided,
        "collided_1mm": collided_1mm,
        "collisions": {"robot": int(collided), "static": 0, "dynamic": 0},
        "collisions_1mm": {"robot": int(collided_1mm), "static": 0, "dynamic": 0},
        "max_penetration": 0.002 if collided_1mm else 0.0,
        "success": success,
        "safe_success": bool(success and not collided_1mm),
        "completion_time": time,
        "makespan": time,
        "stuck": 0 if success else 1,
        "min_clearance": 0.1,
    }


def test_the_seed_split_is_documented_and_disjoint() -> None:
    assert (VALIDATION_SEED, TEST_SEED) == (1, 2)
    val = {episode_seed(VALIDATION_SEED, k) for k in range(1000)}
    test = {episode_seed(TEST_SEED, k) for k in range(1000)}
    assert not val & test
    text = (Path(__file__).resolve().parent.parent / "docs" / "benchmark.md").read_text()
    assert "bench seed 1" in text and "bench seed 2" in text


def test_records_are_the_episodes_of_the_rows() -> None:
    result = run_bench(["scene1"], ["greedy", "orca"], 3, seed=5, options=SMALL, progress=False)
    assert result.rows == bench(["scene1"], ["greedy", "orca"], 3, 5, options=SMALL, progress=False)
    assert [(c["scene"], c["policy"], c["fair"]) for c in result.cells] == [
        ("scene1", "greedy", True),
        ("scene1", "orca", True),
    ]
    for row, cell in zip(result.rows, result.cells, strict=True):
        records = cell["episodes"]
        assert [r["episode"] for r in records] == [0, 1, 2]
        assert [r["seed"] for r in records] == [episode_seed(5, k) for k in range(3)]
        assert all(list(r) == list(RECORD_FIELDS) for r in records)
        assert row["collision_rate"] == sum(r["collided"] for r in records) / 3
        assert row["collision_rate_1mm"] == sum(r["collided_1mm"] for r in records) / 3
        assert row["success_rate"] == sum(r["success"] for r in records) / 3
        assert row["max_penetration"] == max(r["max_penetration"] for r in records)
        kinds = row["collision_kinds"]
        assert kinds["robot"] == sum(r["collisions"]["robot"] for r in records)


def test_episode_record_from_metrics() -> None:
    metrics = {
        "seed": 7,
        "collided": True,
        "collided_1mm": False,
        "collisions": {"robot": 1, "static": 0, "dynamic": 2},
        "collisions_1mm": {"robot": 0, "static": 0, "dynamic": 0},
        "max_penetration": {"robot": 0.0004, "static": 0.0, "dynamic": 0.0009},
        "completion_time": [3.0, None, 5.0],
        "success": False,
        "stuck": 1,
        "min_clearance": float("inf"),
    }
    record = episode_record(4, metrics)
    assert record["episode"] == 4 and record["seed"] == 7
    assert record["completion_time"] == 4.0 and record["makespan"] is None  # not every robot
    assert record["max_penetration"] == 0.0009 and record["min_clearance"] is None
    done = episode_record(4, {**metrics, "completion_time": [3.0, 6.0], "success": True})
    assert done["makespan"] == 6.0 and done["completion_time"] == 4.5


def test_records_file_is_the_same_bytes_whatever_the_workers(tmp_path: Path) -> None:
    texts = []
    for workers in ("1", "2"):
        out = tmp_path / f"ep{workers}.json"
        args = ["bench", "--scenes", "scene1", "--policies", "greedy", "orca", "--episodes", "3",
                "--num-robots", "4", "--max-cycles", "120", "--workers", workers,
                "--episodes-json", str(out), "--no-progress"]  # fmt: skip
        assert main(args) == 0
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    document = json.loads(texts[0])
    assert document["format"] == "orca-env episodes" and document["seed"] == 0
    assert document["options"] == SMALL and document["episodes"] == 3
    lines = [line.strip() for line in texts[0].splitlines()]
    assert sum(line.startswith('{"episode": ') for line in lines) == 6  # one record a line
    assert read_records(tmp_path / "ep1.json") == document


def test_compare_from_runs_equals_compare_from_records(tmp_path: Path) -> None:
    policies = ["orca", "greedy", "orca_cvkf"]
    result = run_bench(["scene1"], policies, 4, 3, options=SMALL, progress=False)
    path = tmp_path / "ep.json"
    path.write_text(records_to_json(records_document(result.cells, 3, 4, SMALL, "test")))
    ran = compare("scene1", policies, 4, seed=3, options=SMALL, progress=False)
    read = compare_records(read_records(path), "scene1")
    assert ran == read
    assert ran["reference"] == "orca" and [c["policy"] for c in ran["comparisons"]] == [
        "greedy",
        "orca_cvkf",
    ]
    other = compare_records(read_records(path), "scene1", ["greedy", "orca"], reference="orca")
    assert other["comparisons"][0] == ran["comparisons"][0] | {
        "collision_1mm": other["comparisons"][0]["collision_1mm"],
        "collision": other["comparisons"][0]["collision"],
        "success": other["comparisons"][0]["success"],
    }  # the Holm adjustment depends on how many are compared; the rest does not


def test_compare_cells_counts_the_discordant_episodes() -> None:
    # 10 paired episodes: the policy collides (> 1 mm) in 1, 2, 3; the reference in 3..9.
    base = [_record(k, k >= 3, k >= 3, k < 8, 10.0 + k) for k in range(10)]
    mine = [_record(k, k in (1, 2, 3), k in (1, 2, 3), True, 9.0 + k) for k in range(10)]
    cells = [
        {"scene": "s", "policy": "ref", "fair": True, "episodes": base},
        {"scene": "s", "policy": "new", "fair": True, "episodes": mine},
    ]
    result = compare_cells(cells, "s", ["ref", "new"])
    (c,) = result["comparisons"]
    deep = c["collision_1mm"]
    assert (deep["both"], deep["only_a"], deep["only_b"], deep["neither"]) == (1, 2, 6, 1)
    assert deep["difference"] == pytest.approx(0.3 - 0.7)
    assert deep["mcnemar_p"] == pytest.approx(binomtest(2, 8, 0.5).pvalue)
    assert deep["mcnemar_p_holm"] == deep["mcnemar_p"]  # one comparison
    assert c["success"]["difference"] == pytest.approx(1.0 - 0.8)
    events = c["contact_events"]  # one event in each episode with a contact, over all 10
    assert events["n"] == 10 and events["difference"] == pytest.approx(0.3 - 0.7)
    time = c["completion_time"]
    assert time["n"] == 8 and time["difference"] == pytest.approx(-1.0)  # both succeeded: 0..7
    table = format_comparison(result)
    assert "`new`" in table and "(reference)" in table and "-40.0" in table


def test_compare_refuses_what_cannot_be_paired() -> None:
    base = [_record(k, False, False, True, 1.0) for k in range(3)]
    other = [{**r, "seed": r["seed"] + 1} for r in base]
    cells = [
        {"scene": "s", "policy": "a", "fair": True, "episodes": base},
        {"scene": "s", "policy": "b", "fair": True, "episodes": other},
    ]
    with pytest.raises(ValueError, match="same episodes"):
        compare_cells(cells, "s", ["a", "b"])
    with pytest.raises(ValueError, match="at least two"):
        compare("scene1", ["orca"], 2)
    with pytest.raises(ValueError, match="reference 'apf' is not among"):
        compare("scene1", ["orca", "greedy"], 2, reference="apf")


def _write(path: Path, document: Any) -> Path:
    path.write_text(json.dumps(document))
    return path


def test_read_records_names_the_file_and_field(tmp_path: Path) -> None:
    good = records_document(
        [{"scene": "s", "policy": "a", "fair": True, "episodes": [_record(0, 0, 0, 1, 1.0)]}],
        0,
        1,
        {},
        "test",
    )
    (tmp_path / "b.json").write_text("{")
    with pytest.raises(ValueError, match=r"b\.json: not JSON"):
        read_records(tmp_path / "b.json")
    with pytest.raises(ValueError, match="field 'format'"):
        read_records(_write(tmp_path / "c.json", {**good, "format": "rows"}))
    with pytest.raises(ValueError, match="field 'version'"):
        read_records(_write(tmp_path / "d.json", {**good, "version": 99}))
    broken = json.loads(json.dumps(good))
    del broken["cells"][0]["episodes"][0]["makespan"]
    with pytest.raises(ValueError, match=r"cells\[0\]\.episodes\[0\]: field 'makespan'"):
        read_records(_write(tmp_path / "e.json", broken))
    unpaired = json.loads(json.dumps(good))
    twin = json.loads(json.dumps(good["cells"][0]))
    twin["policy"], twin["episodes"][0]["seed"] = "b", 5
    unpaired["cells"].append(twin)
    with pytest.raises(ValueError, match="not pairs"):
        read_records(_write(tmp_path / "f.json", unpaired))


def test_cli_compare_prints_the_paired_table_and_writes_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    records = tmp_path / "ep.json"
    args = ["bench", "--scenes", "scene1", "--policies", "orca", "orca_cvkf", "--episodes", "3",
            "--num-robots", "4", "--max-cycles", "120", "--seed", "4",
            "--episodes-json", str(records), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    capsys.readouterr()
    out = tmp_path / "cmp.json"
    args = ["compare", "--scene", "scene1", "--policies", "orca", "orca_cvkf", "--episodes", "3",
            "--seed", "4", "--num-robots", "4", "--max-cycles", "120", "--json", str(out),
            "--markdown", str(tmp_path / "cmp.md"), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "3 paired episodes (bench seed 4)" in printed and "`orca_cvkf`" in printed
    ran = json.loads(out.read_text())
    args = ["compare", "--scene", "scene1", "--records", str(records), "--json", str(out)]
    assert main(args) == 0
    assert json.loads(out.read_text()) == ran
    assert (tmp_path / "cmp.md").read_text().startswith("Made by `orca-env compare --scene")


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policies", "orca"], "at least two policies"),
        (["--policies", "orca", "nope"], "unknown policy"),
        (["--records", "missing.json"], "missing.json"),
    ],
)
def test_cli_compare_errors_are_one_line(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", "--scene", "scene1", "--episodes", "1", *extra])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("orca-env: ") and message in err and len(err.splitlines()) == 1


def test_records_of_two_benches_merge_into_one_comparison(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Policies benched apart on the same episodes compare as if benched together; files of
    other episodes or a cell given twice are refused, naming the file."""
    both = run_bench(["scene1"], ["orca", "greedy"], 3, 6, options=SMALL, progress=False)
    one = run_bench(["scene1"], ["orca"], 3, 6, options=SMALL, progress=False)
    two = run_bench(["scene1"], ["greedy"], 3, 6, options=SMALL, progress=False)
    paths = []
    for name, result in (("one", one), ("two", two)):
        paths.append(_write(tmp_path / f"{name}.json", records_document(
            result.cells, 6, 3, SMALL, "test")))  # fmt: skip
    together = records_document(both.cells, 6, 3, SMALL, "test")
    assert merge_records(paths)["cells"] == together["cells"]
    out = tmp_path / "cmp.json"
    args = ["compare", "--scene", "scene1", "--records", *map(str, paths), "--json", str(out)]
    assert main(args) == 0
    assert json.loads(out.read_text())[0] == compare_records(together, "scene1")
    capsys.readouterr()
    other = run_bench(["scene1"], ["greedy"], 3, 7, options=SMALL, progress=False)
    seven = _write(tmp_path / "seven.json", records_document(other.cells, 7, 3, SMALL, "test"))
    with pytest.raises(ValueError, match=r"seven\.json: field 'seed' is 7"):
        merge_records([paths[0], seven])
    with pytest.raises(ValueError, match=r"one\.json: scene1 x orca is in an earlier file"):
        merge_records([paths[0], paths[0]])


def test_cli_compare_records_refuses_new_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(
        tmp_path / "ep.json",
        records_document(
            [{"scene": "s", "policy": "a", "fair": True, "episodes": []}], 0, 0, {}, "test"
        ),
    )
    with pytest.raises(SystemExit):
        main(["compare", "--scene", "s", "--records", str(path), "--noise", "0.02"])
    assert "drop the options ['noise_std']" in capsys.readouterr().err


def test_robot_contacts_count_once_per_pair() -> None:
    """greedy in circle: every robot drives through every other, once per pair (66 of 12)."""
    (row,) = bench(["circle"], ["greedy"], 1, progress=False)
    assert row["collision_kinds"]["robot"] == 12 * 11 // 2
    assert row["collisions_per_robot_episode"] == pytest.approx(66 / 12)
