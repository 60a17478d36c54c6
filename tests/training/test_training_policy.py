"""Training script end to end, save / load / evaluate round trip, the shipped model, SuperSuit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from baselines.registry import is_policy_name, make_policy
from orca_env.bench import TEST_SEED, VALIDATION_SEED, bench, episode_seed
from orca_env.cli import main as cli_main
from training import residual
from training.mixture import MIXTURES
from training.policy import (
    END_TO_END_MODEL,
    GENERALIST_MODEL,
    GENERALIST_SEEDS,
    HARD_CASE_MODEL,
    SHIPPED_MODEL,
    SHIPPED_SEEDS,
    ResidualPolicy,
    load_residual,
    model_paths,
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A few hundred steps of PPO through the training script, with a 2-episode evaluation."""
    out = tmp_path_factory.mktemp("residual")
    args = ["--timesteps", "480", "--envs", "1", "--n-steps", "20", "--checkpoint-every", "240"]
    args += ["--max-cycles", "15", "--val-episodes", "2", "--val-every", "240"]
    args += ["--eval-episodes", "2", "--eval-workers", "1", "--out", str(out), "--no-progress"]
    assert residual.main(args) == 0
    return out


def test_training_script_writes_model_curve_checkpoints_and_evaluation(trained: Path) -> None:
    for name in ("model.zip", "model.json", "curve.csv", "curve.png", "eval.json", "eval.md"):
        assert (trained / name).is_file(), name
    assert list((trained / "checkpoints").glob("residual_*_steps.zip"))
    assert list((trained / "tb").rglob("events.out.tfevents.*"))
    meta = json.loads((trained / "model.json").read_text())
    assert meta["algo"] == "ppo" and meta["seed"] == 0 and meta["timesteps"] >= 480
    assert meta["residual"] == {"base": "orca_kf", "mode": "output", "max_correction": 0.5}
    assert meta["command"].startswith("python -m training.residual --timesteps 480")
    assert meta["disjoint_from_eval"] is True and meta["wall_time_s"] > 0
    assert meta["disjoint_from_validation"] is True
    validation = json.loads((trained / "validation.json").read_text())
    assert len(validation) == len(meta["validation"]["candidates"]) >= 2
    best = min(r["collision_rate"] for r in validation)
    assert meta["validation"]["collision_rate"] == best
    assert str(meta["selected_timesteps"]) in meta["validation"]["candidates"]
    assert meta["machine"]["cpus"] >= 1 and "torch" in meta["machine"]
    rows = json.loads((trained / "eval.json").read_text())
    assert [r["policy"] for r in rows] == [
        f"residual:{trained / 'model.zip'}",
        "orca",
        "orca_kf",
        "orca_cvkf",
    ]
    assert all(r["episodes"] == 2 for r in rows)
    curve = (trained / "curve.csv").read_text().splitlines()
    assert curve[0] == "timesteps,mean_robot_return,collision_rate,dynamic_collision_rate,episodes"
    assert len(curve) >= 2


def test_a_reused_out_never_selects_an_earlier_runs_checkpoint(tmp_path: Path) -> None:
    """An earlier run's checkpoint left in OUT/checkpoints (here one of 61,440 robot-steps, more
    than this run trains) is not a candidate: the selected model is one this run made."""
    import os

    stale = tmp_path / "checkpoints" / "residual_61440_steps.zip"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"an earlier run's checkpoint")
    os.utime(stale, (0, 0))
    args = ["--timesteps", "240", "--envs", "1", "--n-steps", "20", "--checkpoint-every", "120"]
    args += ["--max-cycles", "15", "--val-episodes", "1", "--val-every", "120"]
    args += ["--eval-episodes", "0", "--eval-workers", "1", "--out", str(tmp_path), "--no-progress"]
    assert residual.main(args) == 0
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["selected_timesteps"] <= meta["timesteps"] < 61440
    assert "61440" not in meta["validation"]["candidates"]
    assert stale.read_bytes() == b"an earlier run's checkpoint"  # left as it was


def test_training_seeds_skip_the_evaluation_seeds() -> None:
    first = [residual.training_seed(0, c) for c in range(5)]
    seeds = residual.training_seeds(0, exclude={first[1], first[3]})
    assert [seeds(c) for c in range(3)] == [first[0], first[2], first[4]]
    evaluation = {episode_seed(TEST_SEED, k) for k in range(200)}
    assert not evaluation & {residual.training_seed(0, c) for c in range(5000)}


def test_save_load_evaluate_round_trip(trained: Path) -> None:
    model, meta = load_residual(trained / "model")
    assert load_residual(trained / "model.zip")[0] is model  # cached per process
    policy = make_policy(f"residual:{trained / 'model'}")
    assert isinstance(policy, ResidualPolicy) and policy.metadata == meta
    assert meta["disjoint_from_test"] and meta["disjoint_from_validation"]
    assert is_policy_name(f"residual:{trained}") and is_policy_name("residual")
    spec = f"residual:{trained / 'model.zip'}"
    short = {"max_cycles": 15}
    seed = TEST_SEED  # the script evaluates on the test seed by default
    one = bench(["scene3"], [spec], 2, seed=seed, workers=1, options=short, progress=False)
    two = bench(["scene3"], [spec], 2, seed=seed, workers=2, options=short, progress=False)
    assert one == two
    saved = json.loads((trained / "eval.json").read_text())[0]
    assert one[0] == saved  # the script's evaluation is the bench's, seed for seed


def test_bench_command_takes_a_residual(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "rows.json"
    spec = f"residual:{trained / 'model'}"
    args = ["bench", "--scenes", "scene3", "--policies", spec, "orca", "--episodes", "1"]
    assert cli_main([*args, "--no-progress", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [r["policy"] for r in rows] == [spec, "orca"]


def test_missing_or_malformed_model_files_are_clear_errors(trained: Path, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nothing\.zip does not exist"):
        make_policy(f"residual:{tmp_path / 'nothing'}")
    zip_path, json_path = model_paths(tmp_path / "bad")
    zip_path.write_bytes((trained / "model.zip").read_bytes())
    json_path.write_text(json.dumps({"algo": "dqn"}))
    with pytest.raises(ValueError, match="field 'algo'"):
        load_residual(tmp_path / "bad")
    json_path.write_text(json.dumps({"algo": "ppo"}))
    with pytest.raises(ValueError, match="field 'residual'"):
        ResidualPolicy(tmp_path / "bad")


def _broken_zip(data: bytes) -> bytes:
    """The shipped zip with 64 bytes of its middle zeroed (a member fails its CRC check)."""
    middle = len(data) // 3
    return data[:middle] + bytes(64) + data[middle + 64 :]


_META = json.loads(model_paths(SHIPPED_MODEL)[1].read_text())
_ZIP = model_paths(SHIPPED_MODEL)[0].read_bytes()
_CUT = json.dumps(_META)[: json.dumps(_META).index('"scene": "') + 12]  # inside a string


@pytest.mark.parametrize(
    ("zip_bytes", "meta_text", "file", "message"),
    [
        (_ZIP[: len(_ZIP) // 2], None, "zip", "no Stable-Baselines3 'data' member (a truncated"),
        (_ZIP[:1000], None, "zip", "not a readable zip file"),
        (b"", None, "zip", "not a readable zip file"),
        (_broken_zip(_ZIP), None, "zip", "is corrupt"),
        (None, _CUT, "json", "invalid JSON: Unterminated string"),
        (None, "[1, 2]", "json", "must be a JSON object (the model's metadata), got list"),
        (None, json.dumps({**_META, "algo": "sac"}), "zip", "cannot be loaded as a SAC model"),
        (None, json.dumps({**_META, "algo": "dqn"}), "json", "field 'algo' must be one of"),
        (None, json.dumps({"residual": _META["residual"]}), "json", "field 'algo' is missing"),
        (None, json.dumps({"algo": "ppo"}), "json", "field 'residual' is missing"),
        (None, json.dumps({**_META, "residual": [1]}), "json", "'residual' must be an object"),
        (None, json.dumps({**_META, "residual": {"bse": "orca"}}), "json", "unknown key 'bse'"),
        (None, json.dumps({**_META, "residual": {"base": 3}}), "json", "'residual.base' must be"),
        (None, json.dumps({**_META, "residual": {"mode": "x"}}), "json", "mode must be one of"),
    ],
)  # fmt: skip
def test_broken_model_files_are_one_line_errors_naming_the_file(
    tmp_path: Path, zip_bytes: bytes | None, meta_text: str | None, file: str, message: str
) -> None:
    zip_path, json_path = model_paths(tmp_path / "m")
    zip_path.write_bytes(_ZIP if zip_bytes is None else zip_bytes)
    json_path.write_text(json.dumps(_META) if meta_text is None else meta_text)
    with pytest.raises(ValueError) as err:
        ResidualPolicy(tmp_path / "m")
    text = str(err.value)
    named = zip_path if file == "zip" else json_path
    assert text.startswith(f"{named}: ") and message in text and "\n" not in text


def test_model_path_that_is_a_folder(tmp_path: Path) -> None:
    zip_path, json_path = model_paths(tmp_path / "m")
    zip_path.mkdir()
    json_path.write_text(json.dumps(_META))
    with pytest.raises(ValueError, match=r"m\.zip is a directory, not a file"):
        load_residual(zip_path)


def test_broken_model_through_the_cli_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    zip_path, json_path = model_paths(tmp_path / "m")
    zip_path.write_bytes(_ZIP[: len(_ZIP) // 2])
    json_path.write_text(json.dumps(_META))
    args = ["bench", "--scenes", "scene3", "--policies", f"residual:{zip_path}", "--episodes", "1"]
    with pytest.raises(SystemExit) as err:
        cli_main(args)
    assert err.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"orca-env: {zip_path}: no Stable-Baselines3 'data' member")


def test_a_model_for_other_observations_is_a_clear_error(trained: Path) -> None:
    policy = ResidualPolicy(trained / "model")
    from baselines.rollout import run_episode
    from orca_env.env.parallel import parallel_env

    with pytest.raises(ValueError, match="takes observations of 68 floats"):
        run_episode(parallel_env("scene3", k_nearest=2), policy, seed=0)


def test_shipped_model_loads_from_the_package_and_says_how_it_was_made() -> None:
    zip_path, json_path = model_paths(SHIPPED_MODEL)
    assert zip_path.is_file() and json_path.is_file()
    assert zip_path.stat().st_size < 1_000_000  # small
    meta = json.loads(json_path.read_text())
    for key in ("command", "seed", "wall_time_s", "machine", "timesteps", "training_episodes"):
        assert key in meta, key
    assert meta["scene"] == "mixture:generalist"
    assert meta["mixture"] == MIXTURES["generalist"].as_dict()
    assert meta["residual"]["base"] == "orca_cvkf" and meta["disjoint_from_test"] is True
    assert meta["wall_time_with_selection_s"] <= 60 * 60  # the bound per seed
    assert meta["validation"]["seed"] == VALIDATION_SEED
    study = meta["study"]
    assert study["case"] == "generalist_bounded" and study["selection_seed"] == VALIDATION_SEED
    assert study["seeds"] == [0, 1, 2] and study["chosen_seed"] == meta["seed"]
    assert set(study["selection"]) == {"0", "1", "2"}
    scores = {int(s): v["score"] for s, v in study["selection"].items()}
    assert meta["seed"] == sorted(scores, key=scores.get)[1]  # the median on validation
    for seed in (0, 1, 2):  # every seed ships, for the spread
        other = json.loads(model_paths(SHIPPED_SEEDS / f"seed{seed}")[1].read_text())
        assert other["seed"] == seed and other["mixture"] == meta["mixture"]
        assert {k: v for k, v in other["residual"].items()} == meta["residual"]
    policy = make_policy("residual")
    assert isinstance(policy, ResidualPolicy) and policy.path == SHIPPED_MODEL
    row = bench(["scene2"], ["residual"], 1, seed=0, workers=1, progress=False)[0]
    assert row["episodes"] == 1 and row["fair"] is True


def test_the_hard_case_model_stays_under_its_path() -> None:
    meta = json.loads(model_paths(HARD_CASE_MODEL)[1].read_text())
    assert meta["scene"] == "scene3_erratic" and meta["options"] == {"obstacle_speed": 1.41}
    assert meta["residual"]["base"] == "orca_cvkf" and meta["study"]["case"] == "erratic_fast"
    policy = make_policy(f"residual:{HARD_CASE_MODEL}")
    assert isinstance(policy, ResidualPolicy) and policy.metadata == meta


def test_batched_residual_gives_the_single_policys_episodes() -> None:
    """bench runs a residual's episodes in a batched env (its ``batched()`` form): every episode
    bit for bit what one ResidualPolicy per episode gives, also after robots finished at
    different steps (their rows leave the network's batch)."""
    from orca_env.bench import EpisodeBatch, EpisodeJob, run_batch, run_episode

    seeds = tuple(episode_seed(5, k) for k in range(3))
    batched = run_batch(EpisodeBatch("scene2", "residual", seeds))
    singles = [run_episode(EpisodeJob("scene2", "residual", s)) for s in seeds]
    assert [e["success"] for e in singles] == [e["success"] for e in batched]
    finish = [e["completion_time"] for e in singles]
    assert all(len({t for t in times if t is not None}) > 1 for times in finish)  # apart
    for single, many in zip(singles, batched, strict=True):
        np.testing.assert_equal(many, single)


def test_direct_mode_commands_are_the_actions() -> None:
    from baselines.base import context_of
    from orca_env.env.parallel import parallel_env
    from training.residual_env import ResidualConfig, ResidualController

    env = parallel_env("scene1")
    observations, infos = env.reset(seed=3)
    controller = ResidualController(ResidualConfig("orca_cvkf", "direct", 1.0))
    controller.reset(context_of(env, controller.base), seed=3)
    controller.observe(observations, infos)
    speed = env.scene.max_speed
    commands = controller.commands({"robot_0": [0.5, -0.25], "robot_1": [1.0, 1.0]})
    np.testing.assert_array_equal(commands["robot_0"], [0.5 * speed, -0.25 * speed])
    np.testing.assert_allclose(commands["robot_1"], [speed / np.sqrt(2)] * 2)


def test_supersuit_tutorial_path_trains() -> None:
    """The route users take from the PettingZoo + SB3 tutorial (docs/design.md, SuperSuit)."""
    import supersuit as ss
    from stable_baselines3 import PPO

    from orca_env.env.parallel import parallel_env

    env = ss.black_death_v3(parallel_env("scene1", max_cycles=40))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    # No seed=: SuperSuit 3.11's ConcatVecEnv has no seed(), which PPO(seed=...) calls.
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, device="cpu")
    model.learn(300)
    assert model.num_timesteps >= 300
    obs = venv.reset()
    assert obs.shape == (12, 66) and np.isfinite(obs).all()


def test_same_seed_trains_the_same_model(tmp_path: Path) -> None:
    def train(out: Path) -> dict:
        args = ["--timesteps", "240", "--envs", "1", "--n-steps", "20", "--max-cycles", "15"]
        residual.main([*args, "--eval-episodes", "0", "--out", str(out), "--no-progress"])
        model, _ = load_residual(out / "model")
        return {k: v.numpy().copy() for k, v in model.policy.state_dict().items()}

    first, second = train(tmp_path / "a"), train(tmp_path / "b")
    assert first.keys() == second.keys()
    for key in first:
        np.testing.assert_array_equal(first[key], second[key])


def test_scripts_train_repeats_the_shipped_models_recipe() -> None:
    """The default of scripts/train is the study that chose the shipped model (its case and
    seeds), without --ship."""
    import shlex

    from training import study

    root = Path(__file__).resolve().parents[2]
    script = (root / "scripts" / "train").read_text()
    line = script[script.index("exec python -m training.study") : script.index("\nfi")]
    ours = study.build_parser().parse_args(shlex.split(line.replace("\\\n", " "))[4:])
    meta = json.loads(model_paths(SHIPPED_MODEL)[1].read_text())
    shipped = study.build_parser().parse_args(shlex.split(meta["study"]["command"])[3:])
    assert (ours.case, ours.seeds) == (shipped.case, shipped.seeds)
    assert (ours.case, ours.seeds) == ("generalist_bounded", [0, 1, 2])
    for key in ("val_episodes", "val_every", "select_episodes"):
        assert getattr(ours, key) == getattr(shipped, key), key
    assert not ours.ship and shipped.ship


def test_training_never_plays_the_held_out_episodes() -> None:
    """The first 1,000 episodes of the test and validation seeds are skipped by every run, also
    one with ``--eval-episodes 0`` (the study's); the shipped models never met them."""
    held = residual.held_out_seeds()
    assert len(held) == 2 * residual.HELD_OUT_EPISODES
    assert episode_seed(TEST_SEED, 999) in held and episode_seed(1, 0) in held
    for name in ("erratic_fast_residual", "circle_residual"):
        meta = json.loads((Path(residual.__file__).parent / "models" / f"{name}.json").read_text())
        played = {residual.training_seed(meta["seed"], c) for c in range(meta["training_episodes"])}
        assert not played & held  # so skipping them changes no shipped model
    seeds = [*sorted(GENERALIST_SEEDS.glob("*.json")), *sorted(SHIPPED_SEEDS.glob("*.json"))]
    for path in (SHIPPED_MODEL, GENERALIST_MODEL, END_TO_END_MODEL, *seeds):
        assert json.loads(model_paths(path)[1].read_text())["disjoint_from_test"] is True
