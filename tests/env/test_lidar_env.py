"""The env's lidar observation: layout, spaces, noise determinism, headings, rendering and the
errors of bad options."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import orca_env
from orca_env.cli import main
from orca_env.env.observations import lidar_observation_size

LIDAR = {"observation": "lidar", "lidar_beams": 24}


def _run(scene: str, seed: int, steps: int, **options: Any) -> list[dict[str, np.ndarray]]:
    """Every step's observations of an episode driven by the preferred velocities."""
    env = orca_env.parallel_env(scene, **options)
    obs, infos = env.reset(seed=seed)
    frames = [obs]
    for _ in range(steps):
        if not env.agents:
            break
        obs, _, _, _, infos = env.step(
            {a: infos[a]["measurement"].pref_velocity for a in env.agents}
        )
        frames.append(obs)
    return frames


@pytest.mark.parametrize(
    ("scene", "options"),
    [
        ("scene3", {}),
        ("random", {"num_robots": 12}),
        ("scene2", {"dynamics": "unicycle", "lidar_fov": math.pi, "lidar_range": 1.5}),
    ],
)
def test_observations_lie_in_their_space(scene: str, options: dict[str, Any]) -> None:
    env = orca_env.parallel_env(scene, **LIDAR, **options)
    space = env.observation_space("robot_0")
    assert space.shape == (lidar_observation_size(env.history, 24),)
    own = 6 + 2 * env.history
    assert space.low[own + 2 :].min() == 0.0
    assert space.high[own + 2 :].max() == np.float32(env.lidar_spec.max_range)
    seen_hit = False
    for obs in _run(scene, 1, 80, **LIDAR, **options):
        for o in obs.values():
            assert space.contains(o)
            seen_hit |= bool((o[own + 2 :] < env.lidar_spec.max_range).any())
    assert seen_hit


def test_the_own_fields_are_the_default_observations() -> None:
    """The lidar observation starts with the default one's own fields, value for value; the
    default observation is the same whether ``observation="default"`` is given or not."""
    default = _run("scene3", 4, 30)
    given = _run("scene3", 4, 30, observation="default")
    lidar = _run("scene3", 4, 30, observation="lidar", lidar_noise=0.0)
    own = 6 + 2 * 3
    for d, g, li in zip(default, given, lidar, strict=True):
        for agent in d:
            np.testing.assert_array_equal(d[agent], g[agent])
            np.testing.assert_array_equal(d[agent][:own], li[agent][:own])


def test_noise_is_seeded_and_has_the_asked_size() -> None:
    noisy = {"observation": "lidar", "lidar_beams": 180, "lidar_noise": 0.05}
    first, again = _run("scene2", 7, 20, **noisy), _run("scene2", 7, 20, **noisy)
    other = _run("scene2", 8, 20, **noisy)
    for a, b in zip(first, again, strict=True):
        for agent in a:
            np.testing.assert_array_equal(a[agent], b[agent])
    assert not np.array_equal(first[5]["robot_0"], other[5]["robot_0"])
    # Against the same state without noise: only the hits move, by about lidar_noise.
    env = orca_env.parallel_env("scene2", **noisy)
    env.reset(seed=7)
    lidar = env.lidar
    assert lidar is not None
    true, _ = lidar.true_ranges(
        env.world.positions[None], env.lidar_headings[None], env.world.entity_positions()[None],
        env._radii,
    )  # fmt: skip
    readings = env.lidar_ranges
    assert readings is not None
    hit = true[0] < lidar.spec.max_range
    np.testing.assert_array_equal(readings[~hit], lidar.spec.max_range)
    error = (readings - true[0])[hit & (true[0] > 0.3)]
    assert error.size > 200
    assert 0.04 < error.std() < 0.06 and abs(error.mean()) < 0.01


def test_holonomic_beams_follow_the_velocity_and_unicycles_their_heading() -> None:
    env = orca_env.parallel_env("scene3", **LIDAR)
    env.reset(seed=0)
    start = env.world.headings.copy()
    np.testing.assert_array_equal(env.lidar_headings, start)  # toward the first target
    env.step({a: np.array([0.0, 0.5]) for a in env.agents})
    np.testing.assert_allclose(env.lidar_headings, math.pi / 2)
    env.step({a: np.zeros(2) for a in env.agents})  # standing still: kept
    np.testing.assert_allclose(env.lidar_headings, math.pi / 2)
    cos_sin = next(iter(env.step({a: np.zeros(2) for a in env.agents})[0].values()))[12:14]
    np.testing.assert_allclose(cos_sin, [0.0, 1.0], atol=1e-7)
    uni = orca_env.parallel_env("scene3", dynamics="unicycle", **LIDAR)
    uni.reset(seed=0)
    uni.step({a: np.array([0.0, 0.5]) for a in uni.agents})
    np.testing.assert_array_equal(uni.lidar_headings, uni.world.headings)


def test_the_chosen_robots_beams_are_drawn() -> None:
    frames = []
    for robot in (0, None):
        env = orca_env.parallel_env("scene2", render_mode="rgb_array", lidar_robot=robot, **LIDAR)
        env.reset(seed=0)
        frames.append(env.render())
    assert frames[0].shape == frames[1].shape and (frames[0] != frames[1]).any()


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"lidar_beams": 0}, "lidar_beams"),
        ({"lidar_beams": -8}, "lidar_beams"),
        ({"lidar_beams": 8.0}, "lidar_beams"),
        ({"lidar_range": 0.0}, "lidar_range"),
        ({"lidar_range": -2.0}, "lidar_range"),
        ({"lidar_range": math.nan}, "lidar_range"),
        ({"lidar_fov": 0.0}, "lidar_fov"),
        ({"lidar_fov": 2 * math.pi + 1e-9}, "lidar_fov"),
        ({"lidar_fov": math.nan}, "lidar_fov"),
        ({"lidar_noise": -1e-3}, "lidar_noise"),
        ({"lidar_noise": math.nan}, "lidar_noise"),
        ({"observation": "camera"}, "observation"),
        ({"lidar_robot": 12}, "lidar_robot"),
        ({"lidar_robot": -1}, "lidar_robot"),
    ],
)
@pytest.mark.parametrize("make", [orca_env.parallel_env, orca_env.vector_env])
def test_bad_options_name_the_field(options: dict[str, Any], name: str, make: Any) -> None:
    with pytest.raises(ValueError, match=name):
        make("scene3", **{"observation": "lidar", **options})


def test_run_and_bench_take_the_observation_flags(capsys: pytest.CaptureFixture[str]) -> None:
    lidar = ["--observation", "lidar", "--lidar-beams", "8", "--max-cycles", "5"]
    assert main(["run", "scene1", "--policy", "orca", *lidar]) == 0
    assert main(["bench", "--scenes", "scene1", "--policies", "orca", "--episodes", "1",
                 "--no-progress", *lidar]) == 0  # fmt: skip
    assert "| scene1 | orca | 1 |" in capsys.readouterr().out


def test_a_lidar_env_pickles_mid_episode_and_goes_on_the_same() -> None:
    import copy
    import pickle

    env = orca_env.parallel_env("scene3", **LIDAR)
    env.reset(seed=2)
    env.step({a: np.array([0.3, 0.1]) for a in env.agents})
    twins = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    actions = {a: np.array([0.1, 0.3]) for a in env.agents}
    expected = env.step(actions)[0]
    for twin in twins:
        got = twin.step(actions)[0]
        for agent, obs in expected.items():
            np.testing.assert_array_equal(got[agent], obs)


def test_the_single_agent_view_passes_gymnasiums_checks() -> None:
    from gymnasium.utils.env_checker import check_env

    from orca_env.env.single_agent import SingleAgentOrcaEnv

    env = SingleAgentOrcaEnv("scene3", **LIDAR)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (lidar_observation_size(3, 24),)
