"""PettingZoo's and Gymnasium's own API checks over every built-in scene and option set."""

from __future__ import annotations

import functools
import importlib
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # "human" rendering is then a no-op, as on a headless machine

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
)

import orca_env
from orca_env.env.parallel import OrcaParallelEnv
from orca_env.env.registration import scene_ids
from orca_env.scenes import list_scenes, load_scene

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENES = list_scenes()


def _fixed_count(name: str) -> bool:
    """Whether the scene's layout (``list`` / ``grid``) fixes its robot count."""
    try:
        with warnings.catch_warnings():  # more robots than the scene's max_neighbors covers
            warnings.simplefilter("ignore")
            load_scene(name, num_robots=load_scene(name).num_robots + 1)
    except ValueError:
        return True
    return False


FIXED_COUNT = {name for name in SCENES if _fixed_count(name)}
"""Scenes whose layout fixes the robot count (another ``num_robots`` is refused)."""
CROWDS = {name for name in SCENES if load_scene(name).num_robots > 50}
"""Scenes with so many robots that the API checks run few cycles."""
WITH_DYNAMIC = {name for name in SCENES if load_scene(name).dynamic_obstacles}

OPTION_SETS: dict[str, dict[str, Any]] = {
    "default": {},
    "noise0": {"noise_std": 0.0},
    "noise0.05": {"noise_std": 0.05},
    "range1.5": {"sensing_range": 1.5},
    "accel": {"dynamics": "holonomic_accel"},
    "unicycle": {"dynamics": "unicycle"},
    "obstacle_speed1.5": {"obstacle_speed": 1.5},
    "dt0.1": {"time_step": 0.1},
    "n4": {"num_robots": 4},
    "small_obs": {"k_nearest": 2, "k_static": 0, "history": 0},
    "finished_cooperative": {"finished_robots": "cooperative"},
    "finished_rvo2": {"finished_robots": "rvo2"},
    "lidar": {"observation": "lidar", "lidar_beams": 16, "lidar_fov": 3.0},
}


def _applies(scene: str, option_set: str) -> bool:
    """Whether the option set makes sense for the scene."""
    if option_set == "obstacle_speed1.5":
        return scene in WITH_DYNAMIC
    if option_set == "n4":
        return scene not in FIXED_COUNT
    return True


CASES = [
    pytest.param(scene, opts, id=f"{scene}-{name}")
    for scene in SCENES
    for name, opts in OPTION_SETS.items()
    if _applies(scene, name)
]


def _cycles(scene: str) -> int:
    """Few cycles for the crowds, more for the small scenes."""
    return 6 if scene in CROWDS else 40


def test_option_grid_covers_the_scenes() -> None:
    """The grid includes a scene with dynamic obstacles, fixed and resizable scenes."""
    assert "scene3" in WITH_DYNAMIC
    assert set(SCENES) >= {"scene1", "scene2", "scene3", "blocks", "random"}
    assert {"blocks", "scene2"} <= FIXED_COUNT and "scene1" not in FIXED_COUNT


@pytest.mark.parametrize("scene", sorted(FIXED_COUNT))
def test_fixed_layouts_reject_num_robots(scene: str) -> None:
    """The scenes left out of the ``num_robots`` grid cannot change their count in the env."""
    with pytest.raises(ValueError, match="num_robots"):
        orca_env.parallel_env(scene, num_robots=4 if load_scene(scene).num_robots != 4 else 5)


@pytest.mark.parametrize(("scene", "options"), CASES)
def test_parallel_api(scene: str, options: dict[str, Any]) -> None:
    """PettingZoo's parallel_api_test, with no API warning raised."""
    env = orca_env.parallel_env(scene, **options)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=_cycles(scene))
    if "num_robots" in options:
        assert len(env.possible_agents) == options["num_robots"]


@pytest.mark.parametrize(("scene", "options"), CASES)
def test_parallel_seed(scene: str, options: dict[str, Any]) -> None:
    """PettingZoo's parallel_seed_test."""
    parallel_seed_test(
        functools.partial(orca_env.parallel_env, scene, **options), num_cycles=_cycles(scene)
    )


@pytest.mark.filterwarnings("ignore:Agent's m:UserWarning")  # inf observation bounds
@pytest.mark.parametrize(("scene", "options"), CASES)
def test_aec_api(scene: str, options: dict[str, Any]) -> None:
    """PettingZoo's api_test on the AEC form."""
    api_test(orca_env.env(scene, **options), num_cycles=_cycles(scene))


@pytest.mark.parametrize("scene", SCENES)
def test_max_cycles_of_versioned_module(scene: str) -> None:
    """PettingZoo's max_cycles_test on ``orca_env.{scene}_v{version}``."""
    module = importlib.import_module(f"orca_env.{scene}_v{load_scene(scene).version}")
    max_cycles_test(module)
    assert module.parallel_env().metadata["name"] == scene_ids()[scene]


def _frame_ok(frame: Any) -> bool:
    """An RGB frame that is not a single flat colour."""
    return (
        isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.reshape(-1, 3).std(0).max() > 0
    )


@pytest.mark.filterwarnings("ignore:render_mode='human':RuntimeWarning")
@pytest.mark.parametrize(
    ("scene", "options"),
    [pytest.param(s, {}, id=s) for s in SCENES]
    + [
        pytest.param("scene3", {"dynamics": "unicycle", "sensing_range": 1.5}, id="scene3-uni"),
        pytest.param("random", {"num_robots": 4, "time_step": 0.1}, id="random-n4"),
    ],
)
def test_render(scene: str, options: dict[str, Any]) -> None:
    """PettingZoo's render_test; the rgb_array frames are real images."""
    render_test(
        functools.partial(orca_env.env, scene, **options), custom_tests={"rgb_array": _frame_ok}
    )
    env = orca_env.parallel_env(scene, render_mode="rgb_array", **options)
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.shape[2] == 3
    env.close()


@pytest.mark.parametrize("scene", SCENES)
def test_registered_ids_make(scene: str) -> None:
    """pettingzoo.make builds the parallel and AEC forms of every registered id."""
    env_id = scene_ids()[scene]
    assert env_id == f"orca_env/{scene}-v{load_scene(scene).version}"
    assert env_id in pettingzoo.parallel_registry
    assert env_id in pettingzoo.aec_registry
    assert env_id in gymnasium.registry
    par = pettingzoo.make("parallel", env_id, max_cycles=3)
    assert isinstance(par, OrcaParallelEnv)
    assert par.scene.id == scene and par.max_cycles == 3
    par.reset(seed=0)
    for _ in range(3):
        _, _, _, truncations, _ = par.step({a: np.zeros(2) for a in par.agents})
    assert not par.agents and all(truncations.values())
    aec = pettingzoo.make("aec", env_id, noise_std=0.0)
    assert isinstance(aec.unwrapped, OrcaParallelEnv) and aec.unwrapped.scene.id == scene
    assert aec.unwrapped.scene.noise_std == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        api_test(aec, num_cycles=3)


def test_make_scene3_forms() -> None:
    """The ids given in the docs: parallel, AEC and the single-agent Gymnasium view."""
    par = pettingzoo.make("parallel", "orca_env/scene3-v2")
    assert isinstance(par, OrcaParallelEnv) and len(par.possible_agents) == 12
    aec = pettingzoo.make("aec", "orca_env/scene3-v2")
    aec.reset(seed=1)
    assert aec.agent_selection == "robot_0"
    single = gymnasium.make("orca_env/scene3-v2", learner=2)
    assert single.unwrapped.learner == "robot_2"
    obs, _ = single.reset(seed=0)
    assert single.observation_space.contains(obs)
    single.close()


@pytest.mark.parametrize("option", ["foo", "noise"])
def test_make_rejects_unknown_options(option: str) -> None:
    """Unknown keyword options through the registry are a TypeError, not silence."""
    with pytest.raises(TypeError, match="valid options"):
        pettingzoo.make("parallel", "orca_env/scene1-v2", **{option: 1})
    with pytest.raises(TypeError, match="valid options"):
        pettingzoo.make("aec", "orca_env/scene1-v2", **{option: 1})
    with pytest.raises(TypeError, match="valid options"):
        gymnasium.make("orca_env/scene1-v2", **{option: 1})


def test_gymnasium_module_id_form_in_fresh_interpreter() -> None:
    """``gymnasium.make("orca_env:orca_env/scene3-v2")`` works without importing orca_env first."""
    code = textwrap.dedent(
        """
        import sys
        import gymnasium
        assert "orca_env" not in sys.modules
        env = gymnasium.make("orca_env:orca_env/scene3-v2")
        assert "orca_env" in sys.modules
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs), obs
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert not terminated and not truncated
        print("OK", env.unwrapped.parallel.scene.id)
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("OK scene3")
