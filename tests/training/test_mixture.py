"""The mixture of worlds: slot for slot its components' residual VecEnvs, its file format, and a
short mixture training run's metadata and validation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orca_env.env.metrics import EPISODE_METRICS_KEY
from training import residual
from training.mixture import (
    MIXTURES,
    Component,
    Mixture,
    MixtureVecEnv,
    load_mixture,
    parse_mixture,
)
from training.residual_env import ResidualConfig
from training.residual_vec_env import ResidualVecEnv


def _seeds(i: int, c: int) -> int:
    return 900 + 31 * i + 7 * c


def test_slots_are_the_components_residual_envs() -> None:
    mixture = Mixture(
        "two",
        (
            Component("scene3", {"obstacle_speed": 1.41, "max_cycles": 30}, 2),
            Component("random", {"num_robots": 5, "max_cycles": 22}, 3),
        ),
    )
    config = ResidualConfig(base="orca_cvkf")
    mixed = MixtureVecEnv(mixture, config, episode_seeds=_seeds)
    parts = [
        ResidualVecEnv(c.scene, c.copies, config, episode_seeds=lambda k, i=i: _seeds(i, k),
                       **c.options)
        for i, c in enumerate(mixture.components)
    ]  # fmt: skip
    assert mixed.num_envs == 2 * 12 + 3 * 5
    assert [mixed.slots(i) for i in range(2)] == [slice(0, 24), slice(24, 39)]
    np.testing.assert_array_equal(mixed.reset(), np.concatenate([p.reset() for p in parts]))
    rng = np.random.default_rng(3)
    ended = 0
    for _ in range(70):
        actions = rng.uniform(-1.2, 1.2, (mixed.num_envs, 2)).astype(np.float32)
        mixed.step_async(actions)
        obs, rewards, dones, infos = mixed.step_wait()
        for i, part in enumerate(parts):
            part.step_async(actions[mixed.slots(i)])
            ref_obs, ref_rewards, ref_dones, ref_infos = part.step_wait()
            np.testing.assert_array_equal(obs[mixed.slots(i)], ref_obs)
            np.testing.assert_array_equal(rewards[mixed.slots(i)], ref_rewards)
            np.testing.assert_array_equal(dones[mixed.slots(i)], ref_dones)
            for info, ref in zip(infos[mixed.slots(i)], ref_infos, strict=True):
                assert info.keys() == ref.keys()
                if "terminal_observation" in ref:
                    np.testing.assert_array_equal(
                        info["terminal_observation"], ref["terminal_observation"]
                    )
                if EPISODE_METRICS_KEY in ref:
                    np.testing.assert_equal(info[EPISODE_METRICS_KEY], ref[EPISODE_METRICS_KEY])
        ended += sum(EPISODE_METRICS_KEY in i for i in infos)
    assert ended >= 2 * 12 + 3 * 5  # every copy of both components ended an episode
    assert mixed.episodes_started == sum(p.episodes_started for p in parts) >= 2 * 5
    assert mixed.get_attr("num_robots", [0, 30]) == [12, 5]
    with pytest.raises(ValueError, match=r"actions must have shape \(39, 2\)"):
        mixed.step_async(np.zeros((24, 2)))


def test_mixture_files_and_their_errors(tmp_path: Path) -> None:
    path = tmp_path / "mix.toml"
    path.write_text(
        'name = "mine"\n[[component]]\nscene = "scene3_erratic"\ncopies = 2\n'
        "options = { obstacle_speed = [0.5, 1.0], noise_std = [0.0, 0.02] }\n"
        '[[component]]\nscene = "circle"\n'
    )
    mixture = load_mixture(path)
    assert mixture.name == "mine"
    assert [c.label for c in mixture.components] == [
        "scene3_erratic(obstacle_speed=0.5, noise_std=0)",
        "scene3_erratic(obstacle_speed=0.5, noise_std=0.02)",
        "scene3_erratic(obstacle_speed=1, noise_std=0)",
        "scene3_erratic(obstacle_speed=1, noise_std=0.02)",
        "circle",
    ]
    recorded = mixture.as_dict()
    assert recorded["weights"] == [0.222222] * 4 + [0.111111]
    assert recorded["curriculum"] is None and recorded["components"][4]["copies"] == 1
    assert load_mixture("generalist") is MIXTURES["generalist"]
    for table, message in (
        ({"component": []}, "at least one"),
        ({"components": [{}]}, "unknown field 'components'"),
        ({"component": [{"copies": 1}]}, r"component\[0\]\.scene must be"),
        ({"component": [{"scene": "scene1", "copies": 0}]}, r"component\[0\]\.copies must be"),
        ({"component": [{"scene": "scene1", "weight": 2}]}, "unknown field 'weight'"),
        (
            {"component": [{"scene": "scene1", "options": {"speed": 1}}]},
            "unknown scene option 'speed'",
        ),
        (
            {"component": [{"scene": "scene1", "options": {"noise_std": [0.01, -1.0]}}]},
            "noise_std must be >= 0",
        ),
        ({"component": [{"scene": "scene1", "options": {"noise_std": []}}]}, "an empty list"),
    ):
        with pytest.raises(ValueError, match=message):
            parse_mixture(table, "mix.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[component]\n")
    with pytest.raises(ValueError, match=r"bad\.toml: not a valid TOML mixture"):
        load_mixture(bad)
    with pytest.raises(ValueError, match="not a mixture name"):
        load_mixture("nowhere")


def test_the_generalist_covers_every_leaderboard_scene() -> None:
    scenes = {scene for scene, _ in residual.LEADERBOARD_CELLS}
    general = MIXTURES["generalist"].components
    assert {c.scene for c in general} == scenes
    speeds = {c.options.get("obstacle_speed") for c in general if c.scene == "scene3_erratic"}
    assert speeds == {0.47, 0.94, 1.41}
    assert {c.options.get("noise_std", 0.01) for c in general} == {0.0, 0.01, 0.02}
    left_out = MIXTURES["generalist_no_crossing"].components
    assert {c.scene for c in left_out} == scenes - {"crossing"}
    assert set(residual.MIXTURE_NAMES) == set(MIXTURES)


def test_a_mixture_run_records_its_mixture_and_validates_on_every_cell(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cells = (("scene1", {}), ("scene3_erratic", {"obstacle_speed": 1.41}))
    monkeypatch.setattr(residual, "LEADERBOARD_CELLS", cells)
    path = tmp_path / "mix.toml"
    path.write_text(
        '[[component]]\nscene = "scene1"\n'
        '[[component]]\nscene = "scene3_erratic"\noptions = { obstacle_speed = [0.5, 1.41] }\n'
    )
    out = tmp_path / "run"
    args = ["--mixture", str(path), "--timesteps", "720", "--n-steps", "10"]
    args += ["--checkpoint-every", "360", "--val-every", "360", "--val-episodes", "1"]
    args += ["--max-cycles", "12", "--eval-episodes", "0", "--eval-workers", "1"]
    assert residual.main([*args, "--base", "orca_cvkf", "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["scene"] == "mixture:mix"
    assert meta["mixture"]["name"] == "mix" and len(meta["mixture"]["components"]) == 3
    assert meta["mixture"]["weights"] == [0.333333] * 3
    assert meta["disjoint_from_test"] is True
    validation = meta["validation"]
    assert set(validation["cells"]) == {"scene1", "scene3_erratic@obstacle_speed=1.41"}
    assert validation["score"] == min(validation["candidates"].values())
    assert len(validation["candidates"]) >= 2
    rows = json.loads((out / "validation.json").read_text())
    chosen = [r for r in rows if r["policy"].endswith(
        "model.zip" if str(meta["selected_timesteps"]) == str(meta["timesteps"])
        else f"residual_{meta['selected_timesteps']}_steps.zip"
    )]  # fmt: skip
    assert residual.selection_score(chosen) == pytest.approx(validation["score"])
