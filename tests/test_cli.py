"""The ``orca-env`` argument contract: every bad invocation exits 2 with one line, before work."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

from orca_env.cli import CliError, build_parser, main


@pytest.fixture(autouse=True)
def no_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail any test here that gets as far as running an episode."""
    import orca_env.bench

    def refuse(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt("an episode ran")  # main exits 130, not 2: the test fails

    monkeypatch.setattr(orca_env.bench, "_run_all", refuse)
    monkeypatch.setattr(orca_env.bench, "run_episode", refuse)


def error_lines(args: list[str], capsys: pytest.CaptureFixture[str]) -> list[str]:
    """The stderr lines of ``orca-env ARGS``, which must exit with status 2 and print nothing."""
    with pytest.raises(SystemExit) as err:
        main(args)
    assert err.value.code == 2
    out, text = capsys.readouterr()
    assert out == ""
    return text.splitlines()


ARGPARSE = [
    (["bench", "--episodes", "0"], "--episodes: must be an integer >= 1, got '0'"),
    (["bench", "--episodes", "-3"], "--episodes: must be an integer >= 1"),
    (["bench", "--episodes", "many"], "--episodes: must be an integer, got 'many'"),
    (["bench", "--seed", "-1"], "--seed: must be an integer >= 0, got '-1'"),
    (["bench", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["bench", "--workers", "-2"], "--workers: must be an integer >= 1"),
    (["bench", "--num-robots", "0"], "--num-robots: must be an integer from 1 to 10,000"),
    (["bench", "--num-robots", "9223372036854775807"], "--num-robots: must be an integer from"),
    (["bench", "--max-cycles", "0"], "--max-cycles: must be an integer from 1 to 10,000,000"),
    (["bench", "--noise", "-0.1"], "--noise: must be >= 0, got '-0.1'"),
    (["bench", "--noise", "nan"], "--noise: must be a finite number"),
    (["bench", "--sensing-range", "0"], "--sensing-range: must be > 0"),
    (["bench", "--obstacle-speed", "inf"], "--obstacle-speed: must be a finite number"),
    (["bench", "--time-step", "0"], "--time-step: must be > 0"),
    (["run", "scene1", "--policy", "orca", "--seed", "-5"], "--seed: must be an integer >= 0"),
    (["run", "scene1", "--policy", "orca", "--max-cycles", "1.5"], "--max-cycles: must be an"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--episodes", "0"], "--episodes"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--workers", "0"], "--workers"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--seed", "-1"], "--seed"),
    (["sweep", "--parameter", "noise_std", "--values", "nan"], "--values: must be a finite"),
    (["sweep", "--parameter", "margin", "--values", "inf"], "--values: must be a finite"),
    (["reproduce", "--episodes", "0"], "--episodes: must be an integer >= 1"),
    (["reproduce", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["reproduce", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["example", "circle", "--seeds", "0"], "--seeds: must be an integer >= 1"),
    (["example", "circle", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["perf", "--sizes", "12", "0"], "--sizes: must be an integer >= 1"),
    (["perf", "--repeats", "0"], "--repeats: must be an integer >= 1"),
    (["perf-env", "--steps", "0"], "--steps: must be an integer >= 1"),
    (["perf-env", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["perf-env", "--lidar-beams", "0"], "--lidar-beams: must be an integer >= 1"),
    (["perf-env", "--lidar-range", "0"], "--lidar-range: must be > 0"),
    (["perf-env", "--lidar-fov", "7"], "--lidar-fov: must be <= 6.28319"),
    (["perf-env", "--lidar-noise", "-1"], "--lidar-noise: must be >= 0"),
    (["perf-env", "--lidar-noise", "nan"], "--lidar-noise: must be a finite number"),
    (["perf-env", "--observation", "camera"], "--observation: invalid choice: 'camera'"),
    (["scenes", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["run", "scene1", "--policy", "orca", "--debug"], "unrecognized arguments: --debug"),
    (["bench", "--backend", "dask"], "--backend: invalid choice: 'dask'"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--backend", "x"], "--backend"),
]
"""Usage errors argparse reports (its usage, then ``orca-env CMD: error: argument ...``)."""


@pytest.mark.parametrize(("args", "message"), ARGPARSE)
def test_bad_numbers_are_argparse_usage_errors(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = error_lines(args, capsys)
    assert lines[0].startswith("usage: orca-env")
    assert lines[-1].startswith("orca-env") and ": error: " in lines[-1]
    assert message in lines[-1]


ONE_LINE = [
    (["run", "scene9", "--policy", "orca"], "unknown scene 'scene9'"),
    (["run", "{tmp}/none.toml", "--policy", "orca"], "scene file '{tmp}/none.toml' does not exist"),
    (["run", "{tmp}/folder.toml", "--policy", "orca"], "'{tmp}/folder.toml' is a directory"),
    (["run", "{tmp}/bad.toml", "--policy", "orca"], "bad.toml: invalid TOML"),
    (["bench", "--scenes", "{tmp}/big.toml"], "big.toml: robots.count must be <= 10,000"),
    (["run", "scene1", "--policy", "orca", "--gif", "{tmp}/e.avi"], "--gif {tmp}/e.avi: the"),
    (["run", "scene1", "--policy", "orca", "--plot", "{tmp}/fig"], "--plot {tmp}/fig: the suffix"),
    (["run", "scene1", "--policy", "orca", "--plot", "{tmp}/shot.png"], "png: is a directory"),
    (["bench", "--json", "{tmp}/file.txt/rows.json"], "{tmp}/file.txt is a file, not a folder"),
    (["bench", "--markdown", "{tmp}/folder.toml"], "--markdown {tmp}/folder.toml: is a directory"),
    (["sweep", "--parameter", "margin", "--values", "0", "--json", "{tmp}/file.txt/r.json"],
     "--json {tmp}/file.txt/r.json: {tmp}/file.txt is a file"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--plot", "{tmp}/p.doc"],
     "--plot {tmp}/p.doc: the suffix must be one of"),
    (["sweep", "--scene", "scene1", "--parameter", "noise_std", "--values", "0.01", "-1"],
     "sweep over noise_std, value -1: scene1.toml: option noise_std must be >= 0"),
    (["reproduce", "--out", "{tmp}/file.txt"], "--out {tmp}/file.txt: {tmp}/file.txt is a file"),
    (["scenes", "--out", "{tmp}/file.txt/figs"], "--out {tmp}/file.txt/figs: {tmp}/file.txt is"),
    (["example", "circle", "--plot", "{tmp}/c.txt"], "--plot {tmp}/c.txt: the suffix"),
    (["perf", "--json", "{tmp}/folder.toml"], "--json {tmp}/folder.toml: is a directory"),
    (["perf-env", "--scene", "scene9"], "unknown scene 'scene9'"),
    (["bench", "--scenes", "scene2", "--num-robots", "5"], "has a fixed robot count"),
    (["bench", "--scenes", "scene1", "--address", "auto"], "--address needs --backend ray"),
    (["sweep", "--parameter", "noise_std", "--values", "0", "--address", "auto"],
     "--address needs --backend ray"),
]  # fmt: skip
"""Errors ``orca-env`` reports itself: exactly one line, ``orca-env: ...``. ``{tmp}``: a folder
with ``file.txt`` (a file), ``folder.toml`` and ``shot.png`` (folders), ``bad.toml`` and
``big.toml``."""


@pytest.mark.parametrize(("args", "message"), ONE_LINE)
def test_bad_inputs_are_one_line_errors_before_any_work(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "file.txt").write_text("a file\n")
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "shot.png").mkdir()
    (tmp_path / "bad.toml").write_text("id = \n")
    from orca_env.scenes.loader import DATA_DIR

    scene = (DATA_DIR / "scene1.toml").read_text()
    (tmp_path / "big.toml").write_text(scene.replace("count = 12", "count = 9223372036854775807"))
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    (line,) = error_lines(args, capsys)
    assert line.startswith("orca-env: ")
    assert message.replace("{tmp}", str(tmp_path)) in line


@pytest.mark.parametrize(
    "args",
    [
        ["bench", "--scenes", "scene1", "--policies", "orca", "--backend", "ray"],
        ["sweep", "--parameter", "noise_std", "--values", "0", "--policies", "orca",
         "--backend", "ray", "--address", "auto"],
    ],
)  # fmt: skip
def test_backend_ray_without_ray_names_the_extra(
    args: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    (line,) = error_lines(args, capsys)
    assert line.startswith("orca-env: backend 'ray' needs Ray (")
    assert "pip install 'orca-env[ray]'" in line


def test_missing_output_folders_are_made_before_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import orca_env.bench

    seen: list[bool] = []

    def check(*args: object, **kwargs: object) -> None:
        seen.append((tmp_path / "a" / "b").is_dir() and (tmp_path / "c").is_dir())
        raise KeyboardInterrupt  # stop before any episode

    monkeypatch.setattr(orca_env.bench, "_run_all", check)
    json_out, markdown = tmp_path / "a" / "b" / "rows.json", tmp_path / "c" / "rows.md"
    with pytest.raises(SystemExit) as stopped:  # an interrupt: one line, status 130
        main(["bench", "--scenes", "scene1", "--policies", "orca", "--episodes", "1",
              "--json", str(json_out), "--markdown", str(markdown)])  # fmt: skip
    assert stopped.value.code == 130
    assert seen == [True]
    assert not json_out.exists() and not markdown.exists()  # folders only, no empty files


def test_mp4_without_ffmpeg_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    recording = importlib.import_module("orca_env.env.recording")
    monkeypatch.setattr(recording.shutil, "which", lambda name: None)
    args = ["run", "scene1", "--policy", "orca", "--max-cycles", "2"]
    (line,) = error_lines([*args, "--gif", str(tmp_path / "e.mp4")], capsys)
    assert line.startswith("orca-env: writing .mp4 needs an ffmpeg executable")


def test_debug_shows_the_traceback_instead(tmp_path: Path) -> None:
    with pytest.raises(CliError, match="does not exist") as err:
        main(["--debug", "run", str(tmp_path / "none.toml"), "--policy", "orca"])
    assert isinstance(err.value.__cause__, FileNotFoundError)


def test_an_unexpected_error_is_one_line_that_names_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import orca_env.bench

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyError("oops")

    monkeypatch.setattr(orca_env.bench, "run_bench", broken)
    (line,) = error_lines(["bench", "--scenes", "scene1", "--policies", "orca"], capsys)
    assert line.startswith("orca-env: unexpected KeyError: 'oops'") and "--debug" in line
    with pytest.raises(KeyError):
        main(["--debug", "bench", "--scenes", "scene1", "--policies", "orca"])


def _help(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as err:
        build_parser().parse_args([*args, "--help"])
    assert err.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_help_documents_debug_and_that_model_files_run_code(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert "--debug" in _help([], capsys)
    for command in (["bench"], ["run"], ["sweep"]):
        text = _help(command, capsys)
        assert "residual:PATH" in text and "unpickles code stored in its zip" in text
        assert "only load model files you trust" in text
    assert "strict JSON (null where" in _help(["bench"], capsys)


def test_scene_flags_come_from_the_option_table() -> None:
    from orca_env.cli import scene_options
    from orca_env.scenes.options import SCENE_OPTION_TABLE

    given = {o.name: o.choices[-1] if o.choices else "2" for o in SCENE_OPTION_TABLE}
    for command in (["run", "scene1", "--policy", "orca"], ["bench"]):
        argv = [*command, *(x for o in SCENE_OPTION_TABLE for x in (o.flag, given[o.name]))]
        options = scene_options(build_parser().parse_args(argv))
        assert options == {o.name: o.check(o.kind(given[o.name])) for o in SCENE_OPTION_TABLE}
        assert scene_options(build_parser().parse_args(command)) == {}


def test_scene_flags_check_the_table_bounds(capsys: pytest.CaptureFixture[str]) -> None:
    from orca_env.scenes.options import SCENE_OPTION_TABLE

    for option in SCENE_OPTION_TABLE:
        bad = "nowhere" if option.choices else f"{(option.low or 0) - 1:g}"
        lines = error_lines(["bench", option.flag, bad], capsys)
        assert lines[-1].startswith(f"orca-env bench: error: argument {option.flag}: ")
        assert ("invalid choice" if option.choices else "must be") in lines[-1]


def test_obstacle_prep_table_lists_both_tree_builds() -> None:
    """What ``orca-env perf --obstacle-prep`` prints, on its smallest case."""
    from orca_env.cli import build_parser
    from orca_env.perf import format_obstacle_prep, obstacle_prep_times

    assert build_parser().parse_args(["perf", "--obstacle-prep"]).obstacle_prep
    table = format_obstacle_prep(obstacle_prep_times(cases=("polygon, 100 vertices",)))
    assert "tree=rvo2 s" in table and "tree=fast s" in table
    assert "| polygon, 100 vertices | 100 |" in table


def test_perf_env_prints_each_figure_against_r(capsys: pytest.CaptureFixture[str]) -> None:
    """``perf-env --policy --num-envs`` adds a row per policy and per copy count, with x R."""
    args = ["perf-env", "--scene", "scene1", "--steps", "20", "--policy", "greedy", "orca_oracle"]
    assert main([*args, "--num-envs", "2"]) == 0
    out = capsys.readouterr().out
    assert "| what | robot-steps per second | x R |" in out
    assert "driven by greedy (the bench's rollout)" in out
    assert "vector_env, 2 copies, ORCA on the true state" in out
    assert "vector_env, 2 copies, zero commands" in out
    assert "vector_env, 2 copies, driven by orca_oracle (batched)" in out
    assert "| R: bare Python loop around pyrvo, 12 agents |" in out


def test_perf_env_prints_the_lidar_figures_against_r(capsys: pytest.CaptureFixture[str]) -> None:
    """``perf-env --observation lidar``: the batched env with the lidar and with the default
    observation, and the scan alone, each against R."""
    args = ["perf-env", "--scene", "scene1", "--steps", "20", "--num-envs", "2"]
    assert main([*args, "--observation", "lidar", "--lidar-beams", "8"]) == 0
    out = capsys.readouterr().out
    assert "scene1 (observation=lidar, lidar_beams=8)" in out
    assert "| vector_env, 2 copies, lidar, 8 beams, ORCA on the true state |" in out
    assert "| vector_env, 2 copies, default observation, zero commands |" in out
    assert "| lidar scan alone (8 beams), 2 copies |" in out
    assert "| R: bare Python loop around pyrvo, 12 agents |" in out


def test_perf_env_vmas_without_vmas_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    """VMAS is measured side by side but is not a dependency."""
    monkeypatch.setitem(sys.modules, "vmas", None)  # import vmas raises ImportError
    with pytest.raises(SystemExit, match="pip install vmas"):
        main(["perf-env", "--scene", "scene1", "--steps", "5", "--vmas", "2"])


def test_every_flag_has_help_and_scene_flags_share_their_names() -> None:
    import argparse

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        for action in command._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings[0]} has no help text"
        flags = {s for a in command._actions for s in a.option_strings}
        if flags & {"--scene", "--scenes"}:
            assert {"--scene", "--scenes"} <= flags, name  # either name works everywhere
    bench = sub.choices["bench"].format_help()
    assert "(default: 20)" in bench.replace("\n", " ").replace("  ", " ") or "default: 20" in bench
    assert build_parser().parse_args(["bench", "--scene", "scene1"]).scenes == ["scene1"]
    assert build_parser().parse_args(["sweep", "--scenes", "scene2", "--parameter", "margin",
                                      "--values", "0"]).scene == "scene2"  # fmt: skip
