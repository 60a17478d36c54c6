"""The committed leaderboard is what its commands produce.

The fast tests check that LEADERBOARD.md shows the committed JSON rows of its tables and the
paired comparisons under the commands that made them, that every table is on the test seed,
and that the comparisons are what the committed per-episode records give; the slow ones
(``./scripts/test -m slow``) rerun three scene-3 cells, the oracle's cells of every scene but
blocks (and check that it is an upper bound: at most 1 % of episodes with an overlap deeper
than 1 mm) and the shipped residual's cell on its hard case, 200 episodes each, and compare
them with the committed rows exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orca_env.bench import TEST_SEED, bench, format_markdown
from orca_env.compare import compare_records, format_comparison
from orca_env.leaderboard import board_markdown, build_board
from orca_env.records import merge_records, read_records
from orca_env.submission import read_submission

ROOT = Path(__file__).resolve().parent.parent
ROWS = ROOT / "docs" / "leaderboard" / "main.json"
RECORDS = ROWS.with_name("main_episodes.json")
SUBMISSION = ROWS.with_name("main_submission.json")
"""The project's submission of every built-in policy on every scene but blocks."""
BOARD = ROWS.with_name("board.md")
"""The main table of LEADERBOARD.md: ``orca-env leaderboard`` of :data:`SUBMISSION`."""
BLOCKS = ROOT / "docs" / "leaderboard" / "blocks.json"
LEARNED = ROOT / "docs" / "leaderboard" / "generalist_learned.json"
SECTIONS = {
    name: ROOT / "docs" / "leaderboard" / f"{name}.json"
    for name in (
        "ablation",
        "blocks",
        "bounded_fast",
        "bounded_no_crossing",
        "bounded_seed0",
        "bounded_seed1",
        "bounded_seed2",
        "diffdrive",
        "generalist_fast_grid",
        "generalist_fast_learned",
        "generalist_grid",
        "generalist_learned",
        "generalist_others",
        "learned_circle",
        "margins",
        "oracle_before",
        "oracle_lp3",
        "oracle_steps",
        "readings",
    )
}
"""The tables of LEADERBOARD.md below the main one, each under its own command."""
BLOCKS_TIME_STEPS = sorted((ROOT / "docs" / "leaderboard").glob("blocks_time_step_*.json"))
"""The oracle on blocks at three time steps (why it is no upper bound there), 4 episodes each."""
COMPARISONS = sorted((ROOT / "docs" / "leaderboard").glob("*_compare*.json"))
"""The paired comparisons LEADERBOARD.md shows, each made by ``orca-env compare --records``."""


def test_leaderboard_shows_the_committed_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """The main table is the board of the project's own submission, built by ``orca-env
    leaderboard`` as anyone's would be: its rows are the submission's and ``main.json``, and
    the board's markdown (rows, then every policy paired against orca_cvkf) is what the
    submission gives."""
    rows = json.loads(ROWS.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    assert text.startswith("# Leaderboard\n")
    submission = read_submission(SUBMISSION)
    assert submission["rows"] == rows and submission["seed"] == TEST_SEED
    command = submission["command"]
    assert command.startswith("orca-env bench") and "--json docs/leaderboard/main.json" in command
    assert f"--episodes-json docs/leaderboard/{RECORDS.name}" in command
    assert submission["cells"] == read_records(RECORDS)["cells"]
    assert all(r["episodes"] >= 200 for r in rows)
    shown = BOARD.read_text()
    assert shown in text and format_markdown(rows) in shown
    built = shown.splitlines()[0].split("`")[1]
    assert built.startswith(f"orca-env leaderboard docs/leaderboard/{SUBMISSION.name} --verify")
    monkeypatch.chdir(ROOT)  # the board names the submission as the command did
    path = f"docs/leaderboard/{SUBMISSION.name}"
    board = build_board([path])
    assert shown == board_markdown(board, built, verified={path})
    assert json.loads(BOARD.with_suffix(".json").read_text())["rows"] == rows
    assert [c["reference"] for c in board.comparisons] == ["orca_cvkf"] * 7


@pytest.mark.parametrize("path", list(SECTIONS.values()), ids=list(SECTIONS))
def test_leaderboard_sections_show_their_rows_under_their_command(path: Path) -> None:
    rows = json.loads(path.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    table = format_markdown(rows)
    assert table in text
    before = text[: text.index(table)]
    command = before[before.rindex("Made by `") :]
    assert f"--json docs/leaderboard/{path.name}" in command.split("`")[1]
    assert all(r["episodes"] >= (50 if path.stem == "blocks" else 200) for r in rows)


@pytest.mark.parametrize("path", BLOCKS_TIME_STEPS, ids=[p.stem for p in BLOCKS_TIME_STEPS])
def test_blocks_time_step_tables_show_their_rows_under_their_command(path: Path) -> None:
    (row,) = json.loads(path.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    command = _command_of(text, format_markdown([row]))
    assert f"--json docs/leaderboard/{path.name}" in command and f"--seed {TEST_SEED} " in command
    assert row["policy"] == "orca_oracle" and row["collision_rate_1mm"] == 1.0


def _command_of(text: str, table: str) -> str:
    before = text[: text.index(table)]
    return before[before.rindex("Made by `") :].split("`")[1]


def test_every_table_is_on_the_test_seed_with_its_records() -> None:
    text = (ROOT / "LEADERBOARD.md").read_text()
    for path in [ROWS, *SECTIONS.values()]:
        if path == ROWS:
            command = read_submission(SUBMISSION)["command"]
        else:
            command = _command_of(text, format_markdown(json.loads(path.read_text())))
        assert f"--seed {TEST_SEED} " in command, command
        records = path.with_name(path.stem + "_episodes.json")
        assert f"--episodes-json docs/leaderboard/{records.name}" in command
        document = read_records(records)
        assert document["seed"] == TEST_SEED
        rows = json.loads(path.read_text())
        assert [(c["scene"], c["policy"]) for c in document["cells"]] == [
            (r["scene"], r["policy"]) for r in rows
        ]
        for row, cell in zip(rows, document["cells"], strict=True):
            n = len(cell["episodes"])
            assert row["collision_rate_1mm"] == sum(e["collided_1mm"] for e in cell["episodes"]) / n


@pytest.mark.parametrize("path", COMPARISONS, ids=[p.stem for p in COMPARISONS])
def test_comparisons_are_what_the_records_give_and_are_shown(path: Path) -> None:
    """Each comparison is ``orca-env compare --records`` of a committed records file: the JSON
    is recomputed from the records, and its tables are in LEADERBOARD.md under the command."""
    results = json.loads(path.read_text())
    text = (ROOT / "LEADERBOARD.md").read_text()
    tables = "\n\n".join(format_comparison(r) for r in results)
    assert tables in text
    command = _command_of(text, tables)
    assert f"--json docs/leaderboard/{path.name}" in command
    after = command.split("--records ")[1].split()
    records = after[: next((i for i, a in enumerate(after) if a.startswith("--")), len(after))]
    document = merge_records([ROOT / r for r in records])
    for result in results:
        policies = [p["policy"] for p in result["policies"]]
        again = compare_records(document, result["scene"], policies, result["reference"])
        assert json.loads(json.dumps(again)) == result


def test_blocks_has_every_builtin_policy_at_1_cm_noise() -> None:
    from baselines.registry import BUILTIN_POLICIES

    rows = json.loads(BLOCKS.read_text())
    assert [r["policy"] for r in rows] == list(BUILTIN_POLICIES)
    assert {r["scene"] for r in rows} == {"blocks"}
    text = (ROOT / "LEADERBOARD.md").read_text()
    assert "--scenes blocks" in text and "--noise 0.01" in text


@pytest.mark.parametrize("name", ["readings", "oracle_steps", "generalist_grid"])
def test_section_rows_share_the_episodes_of_the_main_table(name: str) -> None:
    """The same seeds and options, so a policy that is also in the main table has the identical
    row (the learned sections run their scenes with other options)."""
    section = json.loads(SECTIONS[name].read_text())
    main = {(r["scene"], r["policy"]): r for r in json.loads(ROWS.read_text())}
    shared = [r for r in section if (r["scene"], r["policy"]) in main]
    assert shared or name == "oracle_steps"
    for row in shared:
        assert row == main[(row["scene"], row["policy"])]


def test_main_table_has_every_scene_but_blocks_and_every_builtin_policy() -> None:
    from baselines.registry import BUILTIN_POLICIES
    from orca_env.scenes import list_scenes

    rows = json.loads(ROWS.read_text())
    # warehouse: not benched yet (100 robots, up to 1,500 steps an episode); its command is in
    # docs/benchmark.md
    assert {r["scene"] for r in rows} == set(list_scenes()) - {"blocks", "warehouse"}
    assert {r["policy"] for r in rows} == set(BUILTIN_POLICIES)
    for r in rows:  # both rates and the depth are there
        assert {"collision_rate_1mm", "collision_rate_1mm_ci95", "max_penetration"} <= set(r)


def test_oracle_is_an_upper_bound_on_every_scene_but_blocks() -> None:
    rows = [r for r in json.loads(ROWS.read_text()) if r["policy"] == "orca_oracle"]
    assert len(rows) == len({r["scene"] for r in rows}) >= 7
    for r in rows:
        assert r["collision_rate_1mm"] <= 0.01, r
        assert not r["fair"]


@pytest.mark.slow
def test_scene3_cells_reproduce_exactly() -> None:
    policies = ["orca", "orca_kf", "orca_cvkf"]
    committed = [r for r in json.loads(ROWS.read_text())
                 if r["scene"] == "scene3" and r["policy"] in policies]  # fmt: skip
    rerun = bench(["scene3"], policies, 200, seed=TEST_SEED, workers=2, progress=False)
    assert rerun == committed


@pytest.mark.slow
def test_oracle_cells_reproduce_exactly() -> None:
    committed = [r for r in json.loads(ROWS.read_text()) if r["policy"] == "orca_oracle"]
    scenes = [r["scene"] for r in committed]
    rerun = bench(scenes, ["orca_oracle"], 200, seed=TEST_SEED, workers=2, progress=False)
    assert rerun == committed


def test_learned_tables_have_every_model_and_the_whole_grid_on_every_cell() -> None:
    """The generalist of 0.4.0 and its other seeds, the hard-case model and
    the end-to-end learner meet the scripted grid and the oracle on the same test episodes of
    every leaderboard cell."""
    from training.policy import GENERALIST_MODEL, GENERALIST_SEEDS, model_paths
    from training.residual import LEADERBOARD_CELLS
    from training.study import SCRIPTED_GRID

    meta = json.loads(model_paths(GENERALIST_MODEL)[1].read_text())
    seeds = [f"residual:training/models/generalist/seed{s}" for s in (0, 1, 2)]
    chosen = GENERALIST_SEEDS / f"seed{meta['seed']}.zip"  # the tables name the chosen one so
    assert chosen.read_bytes() == model_paths(GENERALIST_MODEL)[0].read_bytes()
    learned = ["residual:training/models/erratic_fast_residual",
               "residual:training/models/end_to_end_residual"]  # fmt: skip
    scenes = [scene for scene, options in LEADERBOARD_CELLS if not options]
    tables = {
        "": (seeds, learned, [*SCRIPTED_GRID, "orca_oracle"]),
        "fast_": (seeds, [], [*SCRIPTED_GRID, "orca_oracle", *learned]),
    }
    for prefix, (generalist, extra, grid) in tables.items():
        files = {"learned": generalist, "grid": grid, **({"others": extra} if extra else {})}
        for name, policies in files.items():
            rows = json.loads(SECTIONS[f"generalist_{prefix}{name}"].read_text())
            want = scenes if not prefix else ["scene3_erratic"]
            assert [(r["scene"], r["policy"]) for r in rows] == [
                (scene, p) for scene in want for p in policies
            ], name
            document = read_records(SECTIONS[f"generalist_{prefix}{name}"].with_name(
                f"generalist_{prefix}{name}_episodes.json"))  # fmt: skip
            assert document["options"] == ({"obstacle_speed": 1.41} if prefix else {})


@pytest.mark.slow
def test_shipped_residual_cell_reproduces_exactly() -> None:
    from training.policy import SHIPPED_MODEL, model_paths

    seed = json.loads(model_paths(SHIPPED_MODEL)[1].read_text())["seed"]
    spec = f"residual:training/models/generalist_bounded/seed{seed}"  # the shipped model's bytes
    table = LEARNED.with_name(f"bounded_seed{seed}.json")
    committed = [r for r in json.loads(table.read_text())
                 if r["policy"] == spec and r["scene"] in ("scene2", "scene3")]  # fmt: skip
    rerun = bench(["scene2", "scene3"], [spec], 200, seed=TEST_SEED, workers=2, progress=False)
    assert rerun == committed


def test_the_shipped_residual_is_on_every_cell_with_its_seeds() -> None:
    """The default ``residual`` (the bounded generalist) is one of the three seeds whose tables
    cover every leaderboard cell of the test seed, named by its seed's file."""
    from training.policy import SHIPPED_MODEL, SHIPPED_SEEDS, model_paths
    from training.residual import LEADERBOARD_CELLS

    meta = json.loads(model_paths(SHIPPED_MODEL)[1].read_text())
    chosen = SHIPPED_SEEDS / f"seed{meta['seed']}.zip"
    assert chosen.read_bytes() == model_paths(SHIPPED_MODEL)[0].read_bytes()
    scenes = [scene for scene, options in LEADERBOARD_CELLS if not options]
    specs = [f"residual:training/models/generalist_bounded/seed{s}" for s in (0, 1, 2)]
    for seed, spec in enumerate(specs):
        rows = json.loads(SECTIONS[f"bounded_seed{seed}"].read_text())
        assert [(r["scene"], r["policy"]) for r in rows] == [(s, spec) for s in scenes]
    fast = json.loads(SECTIONS["bounded_fast"].read_text())
    assert [(r["scene"], r["policy"]) for r in fast] == [("scene3_erratic", s) for s in specs]
    document = read_records(SECTIONS["bounded_fast"].with_name("bounded_fast_episodes.json"))
    assert document["options"] == {"obstacle_speed": 1.41}
