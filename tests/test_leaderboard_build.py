"""``orca-env leaderboard``: the board from submissions (rows, paired comparisons), its
refusals, and its HTML page, opened in a real headless browser."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from orca_env.cli import main
from orca_env.compare import format_comparison
from orca_env.leaderboard import board_html, board_markdown, build_board
from orca_env.reporting import format_markdown

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--episodes", "3", "--seed", "2", "--no-progress"]
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two submissions of the same episodes (orca and orca_cvkf; greedy) and one on another
    seed."""
    out = tmp_path_factory.mktemp("board")
    runs = {
        "a.json": ["scene1", "scene3", "--policies", "orca", "orca_cvkf"],
        "b.json": ["scene3", "--policies", "greedy"],
    }
    for name, args in runs.items():
        assert main(["bench", "--scenes", *args, *SHORT, "--submission", str(out / name)]) == 0
    other = [*SHORT[:2], "--seed", "5", "--no-progress"]
    assert main(["bench", "--scenes", "scene1", "--policies", "apf", *other, "--submission",
                 str(out / "other_seed.json")]) == 0  # fmt: skip
    return out


def test_the_board_groups_rows_by_scene_and_pairs_against_the_reference(folder: Path) -> None:
    board = build_board([folder / "a.json", folder / "b.json"])
    assert [(r["scene"], r["policy"]) for r in board.rows] == [
        ("scene1", "orca"), ("scene1", "orca_cvkf"),
        ("scene3", "orca"), ("scene3", "orca_cvkf"), ("scene3", "greedy"),
    ]  # fmt: skip
    assert [(c["scene"], c["reference"]) for c in board.comparisons] == [
        ("scene1", "orca_cvkf"),
        ("scene3", "orca_cvkf"),
    ]
    assert [c["policy"] for c in board.comparisons[1]["comparisons"]] == ["orca", "greedy"]
    text = board_markdown(board, "orca-env leaderboard ...", verified={str(folder / "b.json")})
    assert format_markdown(board.rows) in text
    assert all(format_comparison(c) in text for c in board.comparisons)
    assert f"`{folder / 'a.json'}`: made by `orca-env bench --scenes scene1 scene3" in text
    assert text.count("not rerun by this build") == 1
    assert text.count("verified by a byte-identical rerun") == 1
    chosen = build_board([folder / "a.json", folder / "b.json"], reference="greedy")
    assert [c["reference"] for c in chosen.comparisons] == ["orca_cvkf", "greedy"]


def test_the_board_refuses_what_is_not_one_leaderboard(folder: Path) -> None:
    with pytest.raises(ValueError, match=r"other_seed\.json: field 'seed' is 5"):
        build_board([folder / "a.json", folder / "other_seed.json"])
    with pytest.raises(ValueError, match=r"b\.json: scene3 x greedy is in an earlier file too"):
        build_board([folder / "b.json", folder / "b.json"])
    with pytest.raises(ValueError, match="no submission has this policy"):
        build_board([folder / "a.json"], reference="apf")


def test_leaderboard_command_verifies_and_writes_three_files(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = [
        "--markdown", str(tmp_path / "board.md"), "--html", str(tmp_path / "board.html"),
        "--json", str(tmp_path / "board.json"), "--no-progress", "--no-fronts",
    ]  # fmt: skip
    a, b = str(folder / "a.json"), str(folder / "b.json")
    assert main(["leaderboard", a, b, "--verify", b, *out]) == 0
    printed = capsys.readouterr().out
    assert f"{b}: verified (1 cells, 3 episodes)" in printed and f"{a}: verified" not in printed
    assert main(["leaderboard", a, "--verify", *out]) == 0
    assert f"{a}: verified (4 cells, 12 episodes)" in capsys.readouterr().out
    assert "verified by a byte-identical rerun" in (tmp_path / "board.md").read_text()
    assert len(json.loads((tmp_path / "board.json").read_text())["rows"]) == 4
    tampered = json.loads((folder / "a.json").read_text())
    tampered["cells"][0]["episodes"][2]["stuck"] += 1
    (tmp_path / "t.json").write_text(json.dumps(tampered))
    with pytest.raises(SystemExit):
        main(["leaderboard", str(tmp_path / "t.json"), "--verify", *out])
    error = capsys.readouterr().err
    assert "t.json: differs: scene1 x orca, episode 2: field 'stuck'" in error
    with pytest.raises(SystemExit):
        main(["leaderboard", a, "--verify", b, *out])
    assert "--verify: " in capsys.readouterr().err


def _browser() -> str:
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip(
        f"no headless browser ({', '.join(BROWSERS)}) on PATH: apt-get install "
        "chromium-headless-shell (Debian) to run the HTML page in one"
    )


def _open_in_browser(page: Path) -> dict:
    """The page's self-check report (``#selftest``), after a headless browser ran it."""
    done = subprocess.run(
        [_browser(), "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000",
         "--dump-dom", page.resolve().as_uri() + "#selftest"],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    found = re.search(r'<pre id="selftest">(.*?)</pre>', done.stdout, re.S)
    assert found and found.group(1), "the page's self-check did not run"
    return json.loads(html.unescape(found.group(1)))


def test_the_html_page_sorts_and_shows_its_figures_in_a_headless_browser(
    folder: Path, tmp_path: Path
) -> None:
    board = build_board([folder / "a.json", folder / "b.json"])
    picture = ROOT / "docs" / "scenes" / "scene1.png"
    page = tmp_path / "board.html"
    page.write_text(board_html(board, "orca-env leaderboard ...", (), [picture]))
    report = _open_in_browser(page)
    assert report["errors"] == []
    assert report["tables"] == 1 + len(board.comparisons)
    assert [i["alt"] for i in report["images"]] == ["front scene1", "front scene3", "scene1"]
    assert all(i["width"] > 0 for i in report["images"])  # decoded
    rows = {f"{r['scene']}|{r['policy']}": r for r in board.rows}
    by_column = {s["column"]: s for s in report["sorted"] if s["table"] == "rows"}
    assert all(s["ascending"] and s["state"] == "ascending" for s in by_column.values())
    timed = by_column["mean completion (s)"]["order"]
    times = [rows[key]["mean_completion_time"] for key in timed]
    assert None not in times and times == sorted(times)
    assert sorted(timed) == sorted(rows)
    safe = by_column["safe success"]["order"]
    assert [rows[k]["safe_success_rate"] for k in safe] == sorted(
        r["safe_success_rate"] for r in board.rows
    )


def test_the_html_page_refuses_a_picture_that_is_not_png(folder: Path, tmp_path: Path) -> None:
    (tmp_path / "x.png").write_text("not an image")
    with pytest.raises(ValueError, match=r"x\.png is not a PNG file"):
        board_html(build_board([folder / "a.json"]), "c", (), [tmp_path / "x.png"])


def test_the_committed_leaderboard_page_opens_sorts_and_shows_every_figure() -> None:
    report = _open_in_browser(ROOT / "docs" / "leaderboard" / "index.html")
    assert report["errors"] == []
    assert report["tables"] == 1 + 7  # every row, and the comparison of each scene
    assert len(report["images"]) == 14 and all(i["width"] > 0 for i in report["images"])
    rows = [s for s in report["sorted"] if s["table"] == "rows"]
    assert rows and all(s["ascending"] for s in rows) and len(rows[0]["order"]) == 42
