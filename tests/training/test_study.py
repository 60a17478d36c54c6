"""training.study: seeds trained, evaluated beside the base, the median seed chosen."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from training import study


def test_median_seed_and_the_targets() -> None:
    figures = {
        0: {"collision_rate": 0.7, "collision_rate_1mm": 0.6},
        1: {"collision_rate": 0.5, "collision_rate_1mm": 0.5},
        2: {"collision_rate": 0.7, "collision_rate_1mm": 0.5},
    }
    assert study.median_seed(figures) == 2  # 0.5 < (0.7, 0.5) < (0.7, 0.6)
    base = {
        "collision_rate": 0.8,
        "collision_rate_ci95": [0.74, 0.85],
        "collision_rate_1mm": 0.8,
        "collision_rate_1mm_ci95": [0.74, 0.85],
        "mean_completion_time": 16.0,
    }
    row = {
        "collision_rate": 0.6,
        "collision_rate_ci95": [0.53, 0.66],
        "collision_rate_1mm": 0.6,
        "collision_rate_1mm_ci95": [0.53, 0.66],
        "success_rate": 1.0,
        "mean_completion_time": 17.9,
    }
    lower = {"collision_1mm": {"difference": -0.2, "mcnemar_p": 0.001}}
    got = study.seed_figures(row, base, lower)
    assert got["beats_base_1mm"] and got["paired"] is lower
    assert not got["within_completion_slack"]  # 17.9 / 16 > 1.1
    assert study.seed_figures({**row, "mean_completion_time": 17.0}, base, lower)[
        "within_completion_slack"
    ]
    # Lower but not significant, or significant but higher: no.
    for paired in (
        {"difference": -0.05, "mcnemar_p": 0.2},
        {"difference": 0.2, "mcnemar_p": 0.001},
    ):
        assert not study.seed_figures(row, base, {"collision_1mm": paired})["beats_base_1mm"]


def test_a_tiny_study_trains_evaluates_and_ships(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(study, "GENERALISATION_SCENES", ("crossing",))
    monkeypatch.setattr(study, "MODELS", tmp_path / "models")
    args = ["--case", "circle", "--seeds", "0", "1", "--timesteps", "768", "--envs", "1"]
    args += ["--eval-episodes", "2", "--val-episodes", "0", "--select-episodes", "1"]
    args += ["--workers", "1"]
    assert study.main([*args, "--out", str(tmp_path), "--ship"]) == 0
    result = json.loads((tmp_path / "circle" / "study.json").read_text())
    assert result["seeds"] == [0, 1] and result["chosen_seed"] in (0, 1)
    assert [r["policy"] for r in result["rows"]][-1] == study.CASES["circle"].base
    assert {r["scene"] for r in result["generalisation"]} == {"crossing"}
    assert set(result["per_seed"]) == {"0", "1"} == set(result["selection"])
    assert result["selection_seed"] == 1 and result["test_seed"] == 2  # the seed split
    shipped = json.loads((tmp_path / "models" / "circle_residual.json").read_text())
    assert shipped["scene"] == "circle" and shipped["residual"]["base"] == "orca:perturbation=0"
    assert shipped["study"]["chosen_seed"] == result["chosen_seed"]
    assert (tmp_path / "circle" / "validation_curves.png").is_file()


def test_cell_verdicts() -> None:
    def paired(deep: tuple, success: tuple, relative: float | None, wilcoxon: float | None):
        return {
            "collision_1mm": {"difference": deep[0], "mcnemar_p": deep[1]},
            "success": {"difference": success[0], "mcnemar_p": success[1]},
            "completion_time": {"relative": relative, "wilcoxon_p": wilcoxon},
        }

    assert study.cell_verdict(paired((0.0, 1.0), (0.0, 1.0), 0.01, 0.3)) == {
        "worse": [],
        "better": [],
    }
    got = study.cell_verdict(paired((0.1, 0.01), (-0.2, 0.001), 0.06, 0.0))
    assert got == {"worse": ["collisions", "success", "time"], "better": []}
    got = study.cell_verdict(paired((-0.1, 0.005), (0.5, 1e-6), -0.02, 0.001))
    assert got == {"worse": [], "better": ["collisions", "success", "time"]}
    # lower at p = 0.03: not better at 0.01; 5 % longer exactly is not worse
    assert study.cell_verdict(paired((-0.1, 0.03), (0.0, 1.0), 0.05, 0.2))["better"] == []
    assert study.cell_verdict(paired((-0.1, 0.03), (0.0, 1.0), 0.05, 0.2))["worse"] == []


def test_a_tiny_mixture_study_selects_on_every_cell_and_ships(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from training import mixture, residual

    tiny = mixture.parse_mixture(
        {"component": [{"scene": "scene1"}, {"scene": "random", "options": {"num_robots": 4}}]},
        "tiny",
    )
    monkeypatch.setitem(mixture.MIXTURES, "tiny", tiny)
    cells = (("random", {}), ("scene1", {"noise_std": 0.02}))
    monkeypatch.setattr(residual, "LEADERBOARD_CELLS", cells)
    monkeypatch.setitem(study.CASES, "tiny", study.Case("mixture", mixture="tiny", timesteps=640))
    monkeypatch.setattr(study, "MODELS", tmp_path / "models")
    args = ["--case", "tiny", "--seeds", "0", "1", "2", "--eval-episodes", "2"]
    args += ["--val-episodes", "0", "--select-episodes", "1", "--workers", "1"]
    assert study.main([*args, "--out", str(tmp_path), "--ship"]) == 0
    result = json.loads((tmp_path / "tiny" / "study.json").read_text())
    scores = {int(s): v["score"] for s, v in result["selection"].items()}
    assert result["chosen_seed"] == sorted(scores, key=scores.get)[1]  # the median
    assert set(result["per_seed"]["0"]["cells"]) == {"random", "scene1@noise_std=0.02"}
    for seed in ("0", "1", "2"):
        entry = result["per_seed"][seed]
        assert isinstance(entry["never_worse"], bool)
        assert set(entry["better_cells"]) <= set(entry["cells"])
    shipped = json.loads((tmp_path / "models" / "tiny_residual.json").read_text())
    assert shipped["mixture"]["name"] == "tiny" and shipped["study"]["chosen_seed"] in (0, 1, 2)
    assert "training.residual --mixture tiny" in shipped["command"]
    assert (tmp_path / "tiny" / "study.md").read_text().count("| seed ") == 3
    for seed in (0, 1, 2):
        assert (
            json.loads((tmp_path / "models" / "tiny" / f"seed{seed}.json").read_text())["seed"]
            == seed
        )
