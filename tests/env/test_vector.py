"""The batched environment: every copy is the single env bit for bit, autoreset, finished
robots, seeds and action validation."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

import orca_env
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.observations import BatchMeasurement
from orca_env.env.vector import FINAL_INFO_KEY, FINAL_OBS_KEY, OrcaVectorEnv
from orca_env.scenes.spec import DynamicObstacleSpec, Scene

Actions = NDArray[np.float64]


def _random_actions(env: OrcaVectorEnv, rng: np.random.Generator) -> Actions:
    speed = float(env.single_action_space.high[0])
    return rng.uniform(-1.5 * speed, 1.5 * speed, (env.num_envs, env.num_robots, 2))


def _preferred_actions(env: OrcaVectorEnv, infos: list[dict[str, Any]]) -> Actions:
    """Every active robot's preferred velocity (robots then finish at different steps); NaN in
    the rows of inactive robots, which must be ignored."""
    actions = np.full((env.num_envs, env.num_robots, 2), np.nan)
    for k, copy_infos in enumerate(infos):
        for j, agent in enumerate(env.possible_agents):
            if env.active[k, j]:
                actions[k, j] = copy_infos[agent]["measurement"].pref_velocity
    return actions


def _check_against_single_envs(
    scene: str | Scene,
    num_envs: int,
    seed: int,
    steps: int,
    choose: Any,
    **options: Any,
) -> int:
    """Step a vector env ``steps`` times with ``choose(env, infos)`` actions next to one single
    env per copy (seeded as documented, reset when its episode ends, stepped with the same
    actions of its acting robots); assert every array, flag, metric and inactive row. Returns
    the number of episodes that ended."""
    vec = orca_env.vector_env(scene, num_envs=num_envs, **options)
    singles = [orca_env.parallel_env(scene, **options) for _ in range(num_envs)]
    obs, infos = vec.reset(seed=seed)
    episodes = [0] * num_envs
    for k, single in enumerate(singles):
        ref_obs, _ = single.reset(seed=seed + k)
        np.testing.assert_array_equal(obs[k], np.stack(list(ref_obs.values())))
    assert vec.episode_seeds == [seed + k for k in range(num_envs)]
    ended = 0
    for _ in range(steps):
        actions = choose(vec, infos)
        acting = [list(s.agents) for s in singles]
        obs, rewards, terminations, truncations, infos = vec.step(actions)
        assert obs.dtype == np.float32 and rewards.dtype == np.float64
        assert terminations.dtype == truncations.dtype == np.bool_
        for k, single in enumerate(singles):
            rows = [single.agent_name_mapping[a] for a in acting[k]]
            ref_obs, ref_rewards, ref_terms, ref_truncs, ref_infos = single.step(
                {a: actions[k, single.agent_name_mapping[a]] for a in acting[k]}
            )
            boundary = not single.agents
            step_obs = np.asarray(infos[k][FINAL_OBS_KEY]) if boundary else obs[k]
            inactive = np.setdiff1d(np.arange(vec.num_robots), rows)
            for a, j in zip(acting[k], rows, strict=True):
                np.testing.assert_array_equal(step_obs[j], ref_obs[a])
                assert rewards[k, j] == ref_rewards[a]
                assert terminations[k, j] == ref_terms[a]
                assert truncations[k, j] == ref_truncs[a]
            # Rows of robots that had finished before this step.
            assert not step_obs[inactive].any()
            assert not rewards[k, inactive].any()
            assert not terminations[k, inactive].any() and not truncations[k, inactive].any()
            if not boundary:
                assert set(infos[k]) == set(ref_infos)
                alive = [single.agent_name_mapping[a] for a in single.agents]
                assert vec.active[k].tolist() == [j in alive for j in range(vec.num_robots)]
                continue
            ended += 1
            np.testing.assert_equal(infos[k][EPISODE_METRICS_KEY], single.episode_metrics())
            assert set(infos[k][FINAL_INFO_KEY]) == set(ref_infos)
            episodes[k] += 1
            next_seed = seed + k + episodes[k] * num_envs
            assert vec.episode_seeds[k] == next_seed
            ref_obs, _ = single.reset(seed=next_seed)
            np.testing.assert_array_equal(obs[k], np.stack(list(ref_obs.values())))
            assert vec.active[k].all()
    return ended


@pytest.mark.parametrize("scene", ["scene3", "random"])
def test_copies_reproduce_the_single_env_with_random_actions(scene: str) -> None:
    rng = np.random.default_rng(7)
    cycles = 12
    ended = _check_against_single_envs(
        scene, 3, 20, 2 * cycles + 3, lambda env, _: _random_actions(env, rng), max_cycles=cycles
    )
    assert ended == 2 * 3  # two full episodes per copy, then the third one's first steps


def test_finished_robots_and_early_episode_ends_match_the_single_env() -> None:
    """Robots finish one by one (their later rows inactive, their NaN actions ignored), and
    copies end their episodes at different steps."""
    ended = _check_against_single_envs("random", 2, 3, 140, _preferred_actions)
    assert ended >= 2


def test_inactive_rows_are_zero_and_their_actions_ignored() -> None:
    env = orca_env.vector_env("random", num_envs=2)
    _, infos = env.reset(seed=3)
    seen_inactive = seen_reset = 0
    for _ in range(140):
        before = env.active.copy()
        actions = _preferred_actions(env, infos)
        actions[~before] = 1e300  # ignored: would be a max-speed command if read
        obs, rewards, terminations, truncations, infos = env.step(actions)
        for k in range(env.num_envs):
            idle = ~before[k]
            if FINAL_OBS_KEY in infos[k]:
                seen_reset += 1
                assert not infos[k][FINAL_OBS_KEY][idle].any()
                idle_obs = obs[k][idle]
                assert idle_obs.any(axis=1).all()  # the new episode's first observations
            else:
                seen_inactive += int(idle.sum())
                assert not obs[k][idle].any()
            assert not rewards[k][idle].any()
            assert not terminations[k][idle].any() and not truncations[k][idle].any()
    assert seen_inactive > 0 and seen_reset >= 2


def test_autoreset_mode_and_seed_sequence_are_reproducible() -> None:
    assert OrcaVectorEnv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP

    def run() -> tuple[list[Any], list[list[int]]]:
        env = orca_env.vector_env("scene3", num_envs=2, max_cycles=4)
        out, seeds = [env.reset(seed=11)[0]], [list(env.episode_seeds)]
        for _ in range(9):
            out.append(env.step(np.zeros((2, 12, 2)))[0])
            seeds.append(list(env.episode_seeds))
        assert env.episode_counts.tolist() == [3, 3]
        assert [env.episode_seed(k, 2) for k in range(2)] == [15, 16]
        return out, seeds

    first, second = run(), run()
    assert first[1] == second[1]
    assert first[1][3] == [11, 12] and first[1][4] == [13, 14] and first[1][8] == [15, 16]
    for a, b in zip(first[0], second[0], strict=True):
        np.testing.assert_array_equal(a, b)


def test_its_api_is_its_own_with_a_list_of_infos() -> None:
    """Not a Gymnasium VectorEnv (docs/environment.md, "What API it is"): (E, N) rewards and
    flags, infos a list of E dicts of agent -> info."""
    import gymnasium

    env = orca_env.vector_env("scene1", num_envs=3, max_cycles=2)
    assert not isinstance(env, gymnasium.vector.VectorEnv)
    _, infos = env.reset(seed=0)
    _, rewards, terminations, truncations, infos = env.step(np.zeros((3, env.num_robots, 2)))
    assert rewards.shape == terminations.shape == truncations.shape == (3, env.num_robots)
    assert isinstance(infos, list) and len(infos) == 3
    assert all(set(info) >= set(env.possible_agents) for info in infos)
    _, _, _, truncations, infos = env.step(np.zeros((3, env.num_robots, 2)))
    assert truncations.all()  # max_cycles: every copy ended and was reset in this step
    assert all({FINAL_OBS_KEY, FINAL_INFO_KEY} <= set(info) for info in infos)


def test_reset_without_a_seed_draws_a_base_seed() -> None:
    env = orca_env.vector_env("scene3", num_envs=2)
    obs, _ = env.reset()
    assert isinstance(env.base_seed, int) and env.episode_seeds[1] == env.base_seed + 1
    single = orca_env.parallel_env("scene3")
    ref, _ = single.reset(seed=env.base_seed + 1)
    np.testing.assert_array_equal(obs[1], np.stack(list(ref.values())))


def test_options_go_to_every_copy_and_shapes_follow() -> None:
    env = orca_env.vector_env("scene2", num_envs=3, k_nearest=2, info_format="none")
    obs, infos = env.reset(seed=0)
    n, d = 8, orca_env.parallel_env("scene2", k_nearest=2).observation_space("robot_0").shape[0]
    assert obs.shape == (3, n, d) == env.observation_space.shape
    assert env.action_space.shape == (3, n, 2) and env.single_observation_space.shape == (d,)
    assert env.k_nearest == 2 and env.info_format == "none"
    assert infos == [{a: {} for a in env.possible_agents}] * 3
    values = [info for copy_infos in infos for info in copy_infos.values()]
    assert len({id(info) for info in values}) == 3 * n  # a wrapper may write into one of them
    with pytest.raises(TypeError, match="unknown option"):
        orca_env.vector_env("scene3", num_envs=2, not_an_option=1)


@pytest.mark.parametrize("num_envs", [0, -1, 1.0, True, "2"])
def test_num_envs_must_be_a_positive_int(num_envs: Any) -> None:
    with pytest.raises(ValueError, match="num_envs"):
        orca_env.vector_env("scene3", num_envs=num_envs)


def test_step_before_reset_and_reset_options_are_refused() -> None:
    env = orca_env.vector_env("scene3", num_envs=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros((2, 12, 2)))
    with pytest.raises(ValueError, match="max_cycles"):
        env.reset(seed=0, options={"max_cycles": 3})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 12)), r"actions must have shape \(2, 12, 2\)"),
        (np.zeros((1, 12, 2)), r"actions must have shape \(2, 12, 2\)"),
        (np.zeros((2, 12, 2), dtype=bool), "actions must be real numbers"),
        (np.full((2, 12, 2), "a"), "actions must be real numbers"),
        (np.zeros((2, 12, 2), dtype=complex), "actions must be real numbers"),
        ([[0.0, 0.0]] * 3, "actions must have shape"),
        (object(), "actions must be real numbers"),
    ],
)
def test_malformed_actions_raise_naming_the_argument(actions: Any, message: str) -> None:
    env = orca_env.vector_env("scene3", num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(actions)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_copy_and_robot(bad: float) -> None:
    env = orca_env.vector_env("scene3", num_envs=2)
    env.reset(seed=0)
    actions = np.zeros((2, 12, 2))
    actions[1, 3, 0] = bad
    with pytest.raises(ValueError, match=r"robot_3 of copy 1 \(actions\[1, 3\]\) is not finite"):
        env.step(actions)


@pytest.mark.parametrize(
    ("scene", "options"),
    [
        ("scene3", {"dynamics": "unicycle"}),
        ("scene3", {"dynamics": "holonomic_accel", "sensing_range": 2.5}),
        ("scene3_erratic", {"noise_std": 0.0}),
        ("circle", {"finished_robots": "rvo2"}),
        ("crossing", {"finished_robots": "cooperative", "info_format": "arrays"}),
        ("scene1", {"history": 0, "k_static": 0, "info_format": "none"}),
        ("scene3", {"observation": "lidar", "lidar_beams": 32}),
        ("scene2", {"observation": "lidar", "dynamics": "unicycle", "lidar_fov": 2.0}),
        ("crossing", {"observation": "lidar", "lidar_noise": 0.0, "finished_robots": "rvo2"}),
    ],
)
def test_every_model_and_option_reproduces_the_single_env(
    scene: str, options: dict[str, Any]
) -> None:
    """The batched step against the single env for each dynamics model, a sensing range, no
    noise, each way of finishing and each info format (robots driven by their preferred
    velocities, so they finish and park or keep avoiding); the lidar observation on holonomic
    robots (beams following the velocity) and on unicycles (their heading)."""
    rng = np.random.default_rng(3)

    def choose(env: OrcaVectorEnv, _: Any) -> Actions:
        pref = env.measurements.pref_velocity
        return pref + rng.normal(0.0, 0.05, pref.shape)

    _check_against_single_envs(scene, 2, 5, 60, choose, max_cycles=50, **options)


def test_every_motion_reproduces_the_single_env() -> None:
    """One obstacle of each built-in motion in every copy (the random one drawing from the
    copy's generator, the pursuer reading the copy's robots): the batched world steps them
    all and writes their arrays once, the single env one by one."""
    base = orca_env.scenes.load_scene("scene3")
    area = np.array([-0.5, -0.5, 2.5, 1.5])

    def obstacle(motion: str, start: tuple[float, float], **fields: Any) -> DynamicObstacleSpec:
        values: dict[str, Any] = {k: np.asarray(v, dtype=np.float64) for k, v in fields.items()}
        return DynamicObstacleSpec(
            motion=motion, radius=0.1, max_speed=0.8, start=np.array(start), **values
        )

    obstacles = (
        obstacle("bounce", (0.2, 0.2), velocity=(0.6, 0.4), area=area),
        obstacle("back_and_forth", (0.0, 1.2), points=((0.0, 1.2), (2.0, 1.2))),
        obstacle("waypoints", (1.0, -0.3), points=((1.0, -0.3), (2.0, 0.0), (1.5, 1.0))),
        obstacle("random_waypoints", (1.8, 0.4), area=area),
        obstacle("pursue", (2.4, 1.4)),
    )
    scene = dataclasses.replace(base, dynamic_obstacles=obstacles, max_cycles=40)

    def choose(env: OrcaVectorEnv, _: Any) -> Actions:
        return env.measurements.pref_velocity

    assert _check_against_single_envs(scene, 3, 2, 90, choose) >= 3
    vec = orca_env.vector_env(scene, num_envs=3)
    singles = [orca_env.parallel_env(scene) for _ in range(3)]
    vec.reset(seed=5)
    for k, single in enumerate(singles):
        single.reset(seed=5 + k)
    for _ in range(scene.max_cycles - 1):  # the obstacles' velocities are not observed
        actions = choose(vec, None).copy()
        upcoming = vec.world.next_dynamic_velocities()  # the oracle's preview
        for k, single in enumerate(singles):
            np.testing.assert_array_equal(upcoming[k], single.world.next_dynamic_velocities())
        vec.step(actions)
        for k, single in enumerate(singles):
            single.step({a: actions[k, single.agent_name_mapping[a]] for a in single.agents})
            np.testing.assert_array_equal(
                vec.world.dynamic_velocities[k], single.world.dynamic.velocities
            )
            np.testing.assert_array_equal(
                vec.world.dynamic_positions[k], single.world.dynamic.positions
            )


def test_waypoint_tasks_reproduce_the_single_env() -> None:
    """Per-robot waypoints repeat for every copy."""
    base = orca_env.scenes.load_scene("circle", num_robots=4)
    starts = np.asarray(base.starts)
    waypoints = np.stack([starts * 0.5, -starts], axis=1)
    scene = dataclasses.replace(
        base, task=dataclasses.replace(base.task, kind="waypoints", waypoints=waypoints)
    )
    vec = orca_env.vector_env(scene, num_envs=3)
    single = orca_env.parallel_env(scene)
    obs, _ = vec.reset(seed=1)
    ref, _ = single.reset(seed=3)
    np.testing.assert_array_equal(obs[2], np.stack(list(ref.values())))
    for _ in range(150):
        actions = vec.measurements.pref_velocity.copy()
        acting = list(single.agents)
        obs, rewards, *_ = vec.step(actions)
        ref, ref_rewards, *_ = single.step({a: actions[2, int(a[6:])] for a in acting})
        for a in acting:
            np.testing.assert_array_equal(obs[2, int(a[6:])], ref[a])
            assert rewards[2, int(a[6:])] == ref_rewards[a]
        if not single.agents:
            break
    assert vec.world.task_state.phase.max() >= 1


def test_measurements_are_the_infos_as_arrays() -> None:
    env = orca_env.vector_env("scene3", num_envs=2)
    _, infos = env.reset(seed=0)
    for _ in range(3):
        batch = env.measurements
        for k in range(2):
            for j, agent in enumerate(env.possible_agents):
                expected = infos[k][agent]["measurement"]
                got = batch.measurement(k, j)
                for name, value in zip(expected._fields, expected, strict=True):
                    np.testing.assert_array_equal(getattr(got, name), value, err_msg=name)
        stacked = BatchMeasurement.stack(
            [[infos[k][a]["measurement"] for a in env.possible_agents] for k in range(2)]
        )
        for name, value in zip(batch._fields, batch, strict=True):
            np.testing.assert_array_equal(getattr(stacked, name), value, err_msg=name)
        _, _, _, _, infos = env.step(batch.pref_velocity)


def test_render_mode_is_refused_with_a_way_out() -> None:
    with pytest.raises(ValueError, match=r"render_mode.*parallel_env"):
        orca_env.vector_env("scene3", num_envs=2, render_mode="rgb_array")


def test_a_seed_schedule_replaces_the_seed_sequence() -> None:
    schedule = [100, 7, 55, 3, 12, 9]
    env = orca_env.vector_env(
        "scene3", num_envs=2, max_cycles=3, seed_schedule=schedule.__getitem__
    )
    obs, _ = env.reset(seed=0)
    assert env.episode_seeds == [100, 7] and env.episodes_started == 2
    ref, _ = orca_env.parallel_env("scene3", max_cycles=3).reset(seed=7)
    np.testing.assert_array_equal(obs[1], np.stack(list(ref.values())))
    for _ in range(3):
        obs, *_ = env.step(np.zeros((2, 12, 2)))
    assert env.episode_seeds == [55, 3] and env.ended.tolist() == [0, 1]
    ref, _ = orca_env.parallel_env("scene3", max_cycles=3).reset(seed=55)
    np.testing.assert_array_equal(obs[0], np.stack(list(ref.values())))


def test_final_measurements_are_those_of_the_ending_step() -> None:
    env = orca_env.vector_env("scene3", num_envs=3, max_cycles=4)
    single = orca_env.parallel_env("scene3", max_cycles=4)
    env.reset(seed=0)
    _, ref_infos = single.reset(seed=2)
    for step in range(4):
        actions = env.measurements.pref_velocity.copy()
        _, _, _, _, infos = env.step(actions)
        _, _, _, _, ref_infos = single.step(
            {a: actions[2, j] for j, a in enumerate(single.possible_agents)}
        )
        if step < 3:
            assert env.final_measurements is None and env.ended.size == 0
    final = env.final_measurements
    assert final is not None and env.ended.tolist() == [0, 1, 2]
    for j, agent in enumerate(single.possible_agents):
        expected = ref_infos[agent]["measurement"]
        got = final.measurement(2, j)
        for name, value in zip(expected._fields, expected, strict=True):
            np.testing.assert_array_equal(getattr(got, name), value, err_msg=name)
        final_info = infos[2][FINAL_INFO_KEY][agent]["measurement"]
        np.testing.assert_array_equal(final_info.positions, expected.positions)


@pytest.mark.parametrize("scene", ["scene3", "circle", "blocks"])
def test_orca_on_the_true_state_of_every_copy_is_the_single_envs(scene: str) -> None:
    from orca_env.env.single_agent import orca_on_true_state
    from orca_env.env.vector import orca_on_true_state_batch

    vec = orca_env.vector_env(scene, num_envs=2, info_format="none")
    vec.reset(seed=4)
    singles = [orca_env.parallel_env(scene, info_format="none") for _ in range(2)]
    for k, single in enumerate(singles):
        single.reset(seed=4 + k)
    for _ in range(25):
        commands = orca_on_true_state_batch(vec)
        for k, single in enumerate(singles):
            np.testing.assert_array_equal(commands[k], orca_on_true_state(single))
            single.step({a: commands[k, single.agent_name_mapping[a]] for a in single.agents})
        vec.step(commands)


def test_a_bounded_measurement_is_refused_with_a_way_out() -> None:
    with pytest.raises(ValueError, match=r"sensing_neighbors.*parallel_env"):
        orca_env.vector_env("random", num_envs=2, sensing_neighbors=4)
