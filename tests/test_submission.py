"""Submissions: ``bench --submission`` writes what ran and what it gave, ``verify`` reruns it
and finds the first difference, and a submission reads as a records file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orca_env.cli import main
from orca_env.compare import compare_records
from orca_env.records import read_records
from orca_env.submission import (
    SUBMISSION_FIELDS,
    policy_files,
    read_submission,
    submission_to_json,
    verify,
)

POLICY = """
import numpy as np


def cautious(measurement, share=0.8):
    return share * np.asarray(measurement.pref_velocity)
"""

BENCH = [
    "bench", "--scenes", "scene1", "--policies", "mine.py:cautious", "orca", "--episodes", "2",
    "--seed", "2", "--max-cycles", "40", "--no-progress", "--submission", "sub.json",
]  # fmt: skip


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a policy file and the submission of a short bench of it and orca."""
    folder = tmp_path_factory.mktemp("submission")
    (folder / "mine.py").write_text(POLICY)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        assert main(BENCH) == 0
    return folder


@pytest.fixture()
def inside(made: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(made)
    return made


def test_a_submission_holds_what_ran_and_what_it_gave(inside: Path) -> None:
    document = read_submission("sub.json")
    assert list(document) == list(SUBMISSION_FIELDS)
    assert document["command"] == "orca-env " + " ".join(BENCH)
    assert document["scenes"] == ["scene1"] and document["policies"] == ["mine.py:cautious", "orca"]
    digest = document["files"]["mine.py:cautious"]["mine.py"]
    assert len(digest) == 64 and document["files"]["orca"] == {}
    assert [r["policy"] for r in document["rows"]] == ["mine.py:cautious", "orca"]
    assert all(len(c["episodes"]) == 2 for c in document["cells"])
    assert all("safe_success" in e for c in document["cells"] for e in c["episodes"])
    assert Path("sub.json").read_text() == submission_to_json(document)


def test_a_submission_is_a_records_file(inside: Path) -> None:
    result = compare_records(read_records("sub.json"), "scene1", reference="orca")
    assert result["episodes"] == 2 and result["comparisons"][0]["policy"] == "mine.py:cautious"


def test_verify_reruns_to_the_same_bytes(inside: Path, capsys: pytest.CaptureFixture[str]) -> None:
    verdict = verify(read_submission("sub.json"), workers=2)
    assert verdict.identical and verdict.difference is None
    assert (verdict.cells, verdict.episodes) == (2, 4)
    assert main(["verify", "sub.json", "--no-progress"]) == 0
    assert "sub.json: verified, byte-identical (2 cells, 4 episodes)" in capsys.readouterr().out


def test_verify_names_the_first_differing_record_and_row(
    inside: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    document = read_submission("sub.json")
    record = document["cells"][1]["episodes"][1]
    record["min_clearance"] += 1e-12
    verdict = verify(document)
    assert not verdict.identical
    assert verdict.difference is not None
    assert verdict.difference.startswith("scene1 x orca, episode 1: field 'min_clearance' was ")
    document = read_submission("sub.json")
    rate = document["rows"][0]["success_rate"]
    document["rows"][0]["success_rate"] = 0.5
    verdict = verify(document)
    assert verdict.difference == (
        f"row scene1 x mine.py:cautious: field 'success_rate' was 0.5, the rerun gives {rate}"
    )
    Path("tampered.json").write_text(submission_to_json(document))
    assert main(["verify", "tampered.json", "--no-progress"]) == 1
    assert "tampered.json: differs: row scene1 x mine.py:cautious" in capsys.readouterr().out


def test_verify_refuses_a_changed_policy_file_before_running(
    made: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in ("mine.py", "sub.json"):
        (tmp_path / name).write_bytes((made / name).read_bytes())
    monkeypatch.chdir(tmp_path)
    Path("mine.py").write_text(POLICY.replace("0.8", "0.7"))
    verdict = verify(read_submission("sub.json"))
    assert verdict.difference == "policy 'mine.py:cautious': file mine.py changed (SHA-256 differs)"
    Path("mine.py").unlink()
    assert "file mine.py is missing" in str(verify(read_submission("sub.json")).difference)


def test_read_submission_names_the_file_and_field(inside: Path, tmp_path: Path) -> None:
    good = json.loads(Path("sub.json").read_text())
    cases = {
        "format": ({**good, "format": "orca-env episodes", "version": 2}, "not a submission"),
        "version": ({**good, "version": 7}, "field 'version' is 7"),
        "files": ({k: v for k, v in good.items() if k != "files"}, "field 'files' missing"),
        "rows": ({**good, "rows": good["rows"][:1]}, "field 'rows' holds the pairs"),
        "records": ({**good, "records_version": 9}, "field 'records_version' is 9"),
    }
    for name, (document, message) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(document))
        with pytest.raises(ValueError, match=message) as err:
            read_submission(path)
        assert str(path) in str(err.value)


def test_policy_files_of_each_kind_of_policy(tmp_path: Path) -> None:
    from training.policy import SHIPPED_MODEL

    assert policy_files("orca_cvkf:margin=0.1") == []
    assert policy_files(f"{tmp_path}/p.py:act") == [tmp_path / "p.py"]
    assert policy_files("baselines.user:FunctionPolicy") == [
        Path(__file__).resolve().parents[1] / "baselines" / "user.py"
    ]
    zipped, metadata = policy_files("residual")
    assert (zipped.suffix, metadata.suffix) == (".zip", ".json")
    assert zipped.with_suffix("") == Path(SHIPPED_MODEL).with_suffix("")


def test_bench_submission_refuses_a_missing_model_before_running(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("stable_baselines3")
    monkeypatch.chdir(tmp_path)
    args = ["bench", "--scenes", "scene1", "--policies", "orca", "--episodes", "1"]
    with pytest.raises(SystemExit):
        main([*args, "--policies", "residual:nothing/here", "--submission", "s.json"])
    assert "nothing/here" in capsys.readouterr().err
    assert not Path("s.json").exists()


def test_the_readme_takes_a_policy_file_to_a_verified_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """README's "Your policy on the leaderboard": its file and its two commands, as written but
    with 2 episodes (and the project's submission made here with 2 episodes too)."""
    import shlex

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("## Your policy on the leaderboard")[1].split("\n## ")[0]
    code = section.split("```python\n")[1].split("```")[0]
    commands = section.split("```bash\n")[1].split("```")[0].strip().splitlines()
    assert len(commands) == 2 and code.startswith("# my_policy.py\n")
    monkeypatch.chdir(tmp_path)
    Path("my_policy.py").write_text(code)
    bench, board = (shlex.split(c)[1:] for c in commands)
    bench[bench.index("--episodes") + 1] = "2"
    assert main(bench) == 0
    ours = ["bench", "--scenes", "scene1", "scene2", "scene3", "--policies", "orca", "orca_cvkf"]
    assert main([*ours, "--episodes", "2", "--seed", "2", "--no-progress",
                 "--submission", "docs/leaderboard/main_submission.json"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(board) == 0
    printed = capsys.readouterr().out
    assert "mine.json: verified (3 cells, 6 episodes)" in printed
    assert "main_submission.json: verified" not in printed
    assert "my_policy.py:cautious" in Path("board.html").read_text()


def test_the_docs_list_every_field_of_a_submission() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "benchmark.md").read_text()
    for key, meaning in SUBMISSION_FIELDS.items():
        assert f"| `{key}` | {meaning} |" in text
