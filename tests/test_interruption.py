"""Long runs that are interrupted or fail to write: results are written whole or not at all, the
bench keeps a journal and resumes to the same bytes, and no worker outlives its bench."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orca_env import bench as benchmark
from orca_env.cli import main
from orca_env.files import atomic_path, check_writable, write_atomic
from orca_env.journal import Journal, JournalError

ROOT = Path(__file__).resolve().parents[1]
# Nine scene x policy pairs: nine batches, enough to interrupt a run between two of them.
BENCH = [
    "bench", "--scenes", "scene1", "scene3", "circle", "--policies", "orca", "orca_kf",
    "orca_cvkf", "--episodes", "6", "--seed", "5", "--workers", "2", "--no-progress",
]  # fmt: skip


def _cli(args: list[str], cwd: Path, **popen: object) -> subprocess.Popen[str]:
    """``orca-env ARGS`` in a new process (its own SIGINT handling, as from a terminal)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = "import sys; from orca_env.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
        **popen,  # type: ignore[call-overload]
    )


def _default_sigint() -> None:
    """In the child: SIGINT back to its default, which Python turns into KeyboardInterrupt. A
    shell without job control starts background commands with SIGINT ignored, and an ignored
    signal stays ignored across exec."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(condition: object, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def _batches(folder: Path) -> int:
    return len(list(folder.glob("*.batch.pkl"))) if folder.is_dir() else 0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The bench's JSON from a run nobody interrupted."""
    folder = tmp_path_factory.mktemp("full")
    proc = _cli([*BENCH, "--json", "r.json"], folder)
    assert proc.wait() == 0, proc.stderr.read() if proc.stderr else ""
    return (folder / "r.json").read_bytes()


# ---------------------------------------------------------------- atomic writes


def test_a_failed_write_names_the_file_and_keeps_the_old_one(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    target.write_text("[1]\n")

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    code = "from orca_env.files import write_atomic; write_atomic('r.json', 'x' * 100_000)"
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        preexec_fn=small_files,
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "cannot write r.json: File too large" in done.stderr
    assert target.read_text() == "[1]\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left


def test_bench_json_to_a_device_is_refused_before_the_run(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(benchmark, "run_bench", lambda *a, **k: pytest.fail("the bench ran"))
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--scenes", "scene1", "--policies", "orca", "--json", "/dev/full"])
    assert exit_info.value.code == 2
    assert "--json cannot write /dev/full: it is not a regular file" in capsys.readouterr().err


def test_atomic_path_leaves_the_target_on_an_error(tmp_path: Path) -> None:
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        temporary.write_bytes(b"half")
        raise RuntimeError("the figure failed")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]
    write_atomic(target, b"new")
    assert target.read_bytes() == b"new"


def test_check_writable_names_a_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(OSError, match=r"cannot write .*nowhere/r\.json"):
        check_writable(tmp_path / "nowhere" / "r.json")
    assert check_writable(tmp_path / "r.json") == tmp_path / "r.json"


# ---------------------------------------------------------------- journal and resume


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_bench_resumes_to_the_same_bytes(
    tmp_path: Path, uninterrupted: bytes, how: signal.Signals
) -> None:
    journal = tmp_path / "r.json.journal"
    proc = _cli([*BENCH, "--json", "r.json"], tmp_path)
    _wait_for(lambda: _batches(journal) >= 3)
    proc.send_signal(how)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    kept = _batches(journal)
    assert 3 <= kept < 9
    assert err.strip().splitlines() == [
        f"orca-env: interrupted after {kept} of 9 episode batches: kept in r.json.journal; "
        "rerun the same command with --resume to continue"
    ]
    assert not (tmp_path / "r.json").exists()

    again = _cli([*BENCH, "--json", "r.json"], tmp_path)  # without --resume: refused
    assert again.wait() == 2 and "--resume" in (again.stderr.read() if again.stderr else "")

    resumed = _cli([*BENCH, "--json", "r.json", "--resume"], tmp_path)
    assert resumed.wait(timeout=300) == 0
    assert (tmp_path / "r.json").read_bytes() == uninterrupted
    assert not journal.exists()  # removed once the results are written


def test_a_killed_worker_is_replaced_and_the_result_unchanged(
    tmp_path: Path, uninterrupted: bytes
) -> None:
    proc = _cli([*BENCH, "--json", "r.json"], tmp_path)
    _wait_for(lambda: len(_children(proc.pid)) == 2)
    os.kill(_children(proc.pid)[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "a worker process died; rerunning" in err
    assert (tmp_path / "r.json").read_bytes() == uninterrupted


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_killing_the_bench_takes_its_workers_with_it(tmp_path: Path) -> None:
    proc = _cli([*BENCH, "--json", "r.json"], tmp_path)
    _wait_for(lambda: len(_children(proc.pid)) == 2)
    workers = _children(proc.pid)
    proc.kill()
    proc.wait()
    _wait_for(lambda: not any(_alive(pid) for pid in workers), timeout=10)


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] not in "ZX":
                found.append(int(entry.name))
    return sorted(found)


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in "ZX"


def test_journal_refuses_an_interrupted_run_without_resume(tmp_path: Path) -> None:
    job = benchmark.EpisodeJob("scene1", "orca", 1)
    Journal(tmp_path / "j").put(job, [{"seed": 1}])
    with pytest.raises(JournalError, match="holds 1 finished batch"):
        Journal(tmp_path / "j")
    journal = Journal(tmp_path / "j", resume=True)
    assert journal.get(job) == [{"seed": 1}]
    assert journal.get(benchmark.EpisodeJob("scene1", "orca", 2)) is None


def test_sweep_and_compare_take_the_journal_flags(tmp_path: Path) -> None:
    args = [
        "sweep", "--scene", "scene1", "--parameter", "noise_std", "--values", "0", "0.02",
        "--policies", "orca", "--episodes", "2", "--no-progress", "--json",
        str(tmp_path / "s.json"),
    ]  # fmt: skip
    assert main(args) == 0
    assert not (tmp_path / "s.json.journal").exists()
    assert json.loads((tmp_path / "s.json").read_text())[0]["value"] == 0.0
    with pytest.raises(SystemExit):
        main(["compare", "--scene", "scene1", "--records", "x.json", "--resume"])


# ---------------------------------------------------------------- the rest of the checks


def test_bench_runs_bounded_measurement_cells_one_episode_at_a_time(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rows = benchmark.bench(
        ["scene1"], ["orca", "greedy"], 2, options={"sensing_neighbors": 4}, progress=False
    )
    assert [r["policy"] for r in rows] == ["orca", "greedy"]
    with pytest.raises(ValueError, match="sensing_neighbors=4: orca_kf does not take bounded"):
        benchmark.bench(["scene1"], ["orca_kf"], 2, options={"sensing_neighbors": 4})


def test_more_workers_than_cores_warns(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(benchmark, "run_bench", lambda *a, **k: benchmark.BenchResult([], []))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    main(["bench", "--scenes", "scene1", "--policies", "orca", "--workers", "16"])
    assert "warning: --workers 16 on 2 core(s)" in capsys.readouterr().err


def test_reproduce_writes_its_seed_and_command(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["reproduce", "--episodes", "1", "--seed", "3", "--workers", "1", "--out", str(out)]
    assert main([*args, "--no-progress"]) == 0
    run = json.loads((out / "reproduce_run.json").read_text())
    assert run["seed"] == 3 and run["episodes"] == 1
    assert run["command"].startswith("orca-env reproduce --episodes 1 --seed 3")
    assert set(run["figures"]) == {p.name for p in out.glob("*.png")}
    assert not (out / "reproduce.journal").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files
