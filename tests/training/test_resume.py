"""An interrupted training run: its checkpoints load as residuals, ``--resume`` continues it to
its total step count, and a new run in the same folder never selects the old run's checkpoints."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from training import residual
from training.policy import load_residual

ROOT = Path(__file__).resolve().parents[2]
TRAIN = [
    "--scene", "scene1", "--seed", "1", "--timesteps", "24576", "--checkpoint-every", "6144",
    "--val-every", "12288", "--val-episodes", "1", "--eval-episodes", "0", "--no-progress",
    "--out", "R",
]  # fmt: skip


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder whose run was stopped by Ctrl-C after its second checkpoint."""
    folder = tmp_path_factory.mktemp("run")
    proc = subprocess.Popen(
        [sys.executable, "-m", "training.residual", *TRAIN],
        cwd=folder,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # not ignored if inherited
    )
    checkpoints = folder / "R" / "checkpoints"
    deadline = time.monotonic() + 300
    while len(list(checkpoints.glob("residual_*_steps.json"))) < 2:  # not the hidden temporaries
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "interrupted after" in err and "--resume --out R" in err
    assert not (folder / "R" / "model.zip").exists()
    return folder


def test_a_checkpoint_carries_its_metadata_and_loads(interrupted: Path) -> None:
    path = interrupted / "R" / "checkpoints" / "residual_6144_steps"
    metadata = json.loads(path.with_suffix(".json").read_text())
    run = json.loads((interrupted / "R" / "run.json").read_text())
    assert metadata["timesteps"] == 6144 and metadata["run_id"] == run["run_id"]
    assert metadata["residual"]["base"] == "orca_kf" and metadata["curve"] is not None
    model, loaded = load_residual(path)
    assert loaded["timesteps"] == 6144 and model.num_timesteps == 6144


def test_resume_continues_to_the_total_with_new_episodes(
    interrupted: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(interrupted)
    with pytest.raises(SystemExit, match="drop --seed"):
        residual.main(["--resume", "--out", "R", "--seed", "3"])
    before = json.loads(Path("R/checkpoints/residual_12288_steps.json").read_text())
    assert residual.main(["--resume", "--out", "R", "--no-progress"]) == 0
    model = json.loads(Path("R/model.json").read_text())
    assert model["timesteps"] == 24576 and model["resumed_from_timesteps"] == 12288
    assert model["run_id"] == before["run_id"] and model["command"] == before["command"]
    assert model["training_episodes"] > before["training_episodes"]
    assert model["disjoint_from_validation"] and model["disjoint_from_test"]
    assert model["wall_time_s"] > before["wall_time_s"]
    assert model["selected_timesteps"] in (12288, 24576)


def test_a_new_run_in_a_used_folder_selects_only_its_own_checkpoints(
    interrupted: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    old = interrupted / "R" / "checkpoints"
    (tmp_path / "R" / "checkpoints").mkdir(parents=True)
    for path in old.glob("residual_12288_steps.*"):  # the other run's later checkpoint
        (tmp_path / "R" / "checkpoints" / path.name).write_bytes(path.read_bytes())
    monkeypatch.chdir(tmp_path)
    args = TRAIN.copy()
    args[args.index("24576")] = "6144"
    args[args.index("12288")] = "6144"
    assert residual.main(args) == 0
    model = json.loads(Path("R/model.json").read_text())
    assert model["timesteps"] == 6144 and model["selected_timesteps"] == 6144
    assert "resumed_from_timesteps" not in model
    validated = [row["policy"] for row in json.loads(Path("R/validation.json").read_text())]
    assert validated == ["residual:R/model.zip"]  # the other run's checkpoint is no candidate
    with pytest.raises(SystemExit, match="no run to resume"):
        residual.main(["--resume", "--out", str(tmp_path / "elsewhere")])
