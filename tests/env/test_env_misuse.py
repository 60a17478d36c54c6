"""Misuse of the environments gets a clear error, and nothing leaks.

Step before reset, actions that are not a dict, seeds and reset options, non-real actions, the
AEC form's per-turn action check, environments being freed, and the bounded trajectory record
(``record_trajectory``); then a hypothesis fuzz of the reset/step/options contract.
"""

from __future__ import annotations

import gc
import itertools
import re
import warnings
import weakref
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import orca_env
from orca_env.env.parallel import OPTIONS, OrcaParallelEnv
from orca_env.env.single_agent import SingleAgentOrcaEnv, orca_on_true_state


def zeros(env: OrcaParallelEnv) -> dict[str, np.ndarray]:
    return {a: np.zeros(2) for a in env.agents}


def small(**options: Any) -> OrcaParallelEnv:
    """scene1 (12 robots, no obstacles), short episodes."""
    return orca_env.parallel_env("scene1", **({"max_cycles": 4} | options))


# -- order of calls -------------------------------------------------------------------------


def test_step_before_reset_says_reset_was_never_called() -> None:
    env = small()
    with pytest.raises(RuntimeError, match="reset\\(\\) was never called"):
        env.step({})
    with pytest.raises(RuntimeError, match="never called"):
        SingleAgentOrcaEnv("scene1").step(np.zeros(2))
    env.reset(seed=0)
    for _ in range(4):
        env.step(zeros(env))
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step({})


def test_episode_metrics_before_reset() -> None:
    env = small()
    with pytest.raises(RuntimeError, match="before reset"):
        env.episode_metrics()
    env.reset(seed=0)
    assert env.episode_metrics()["time"] == 0.0


@pytest.mark.parametrize("actions", [None, [np.zeros(2)] * 12, (0.0, 0.0), np.zeros((12, 2)), 3])
def test_actions_must_be_a_dict(actions: Any) -> None:
    env = small()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="actions must be a dict agent -> action"):
        env.step(actions)
    assert env.trajectory.shape[0] == 1


# -- seeds and reset options ----------------------------------------------------------------


def test_numpy_integer_seeds_are_accepted() -> None:
    a, b = small(), small()
    obs_a, _ = a.reset(seed=np.int64(5))
    obs_b, _ = b.reset(seed=5)
    for agent in obs_a:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
    small().reset(seed=np.uint8(3))
    single = SingleAgentOrcaEnv("scene1")
    obs, _ = single.reset(seed=np.int32(5))
    np.testing.assert_array_equal(obs, obs_b["robot_0"])


@pytest.mark.parametrize(
    ("seed", "error"),
    [
        (True, TypeError),
        (False, TypeError),
        (np.bool_(True), TypeError),
        (5.0, TypeError),
        ("5", TypeError),
        ([5], TypeError),
        (-1, ValueError),
        (np.int64(-3), ValueError),
    ],
)
def test_bad_seeds(seed: Any, error: type) -> None:
    for env in (small(), SingleAgentOrcaEnv("scene1")):
        with pytest.raises(error, match="seed"):
            env.reset(seed=seed)


@pytest.mark.parametrize("options", [None, {}, {"options": 1}])
def test_accepted_reset_options(options: Any) -> None:
    """None and {} (nothing to read), and PettingZoo's API-test probe {"options": 1}."""
    small().reset(seed=0, options=options)
    SingleAgentOrcaEnv("scene1").reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("options", "error", "pattern"),
    [
        ({"noise_std": 0.0}, ValueError, "'noise_std'.*at creation"),
        ({"max_cycles": 3, "options": 1}, ValueError, "'max_cycles'"),
        ({"seed": 3}, ValueError, "reset\\(seed=...\\)"),
        ({"foo": 1}, ValueError, "'foo'.*valid reset options: \\[\\]"),
        ([("foo", 1)], TypeError, "options must be None or a dict"),
        ("foo", TypeError, "options"),
    ],
)
def test_unknown_reset_options_are_refused(options: Any, error: type, pattern: str) -> None:
    for env in (small(), SingleAgentOrcaEnv("scene1")):
        with pytest.raises(error, match=pattern):
            env.reset(seed=0, options=options)


# -- actions ------------------------------------------------------------------------------

NOT_REAL = {
    "bool array": np.array([True, False]),
    "bool list": [True, 0.5],
    "numpy bools": [np.bool_(False), 0.5],
    "numeric strings": ["0.3", "0.1"],
    "string array": np.array(["0.3", "0.1"]),
    "complex": [1 + 0j, 0.0],
    "complex array": np.array([0.5 + 0j, 0.0]),
    "object array": np.array([0.1, 0.2], dtype=object),
}


@pytest.mark.parametrize("bad", NOT_REAL.values(), ids=NOT_REAL.keys())
@pytest.mark.parametrize("everyone", [False, True], ids=["one", "all"])
def test_non_real_actions_name_the_robot(bad: Any, everyone: bool) -> None:
    """Bools, strings and complex numbers are refused, one robot's or everyone's (the fast
    path) alike; nothing moves."""
    env = small()
    env.reset(seed=0)
    actions: dict[str, Any] = zeros(env)
    for agent in env.agents if everyone else ["robot_4"]:
        actions[agent] = bad
    with pytest.raises(ValueError, match="robot_0" if everyone else "robot_4"):
        env.step(actions)
    assert env.trajectory.shape[0] == 1


def test_real_numbers_of_any_kind_are_fine() -> None:
    env = small(noise_std=0.0)
    env.reset(seed=0)
    kinds = [np.zeros(2, np.float32), np.zeros(2, np.int64), [0, 0], (0.0, 0), np.zeros(2)]
    env.step({a: kinds[i % len(kinds)] for i, a in enumerate(env.agents)})


@pytest.mark.parametrize("dtype", ["float16", "float32", ">f8", "int8", "uint8", "int64"])
def test_every_robot_with_one_real_dtype_steps_as_float64(dtype: str) -> None:
    """Actions that are all arrays of one int or float dtype (the fast path; another byte
    order takes the checked path) step exactly as the same values in float64."""
    twins = [small(noise_std=0.0) for _ in range(2)]
    for env in twins:
        env.reset(seed=0)
    values = np.array([[1, 0], [0, 1], [2, 1]] * 4)[: len(twins[0].agents)]
    twins[0].step({a: v.astype(dtype) for a, v in zip(twins[0].agents, values, strict=True)})
    twins[1].step({a: v.astype(np.float64) for a, v in zip(twins[1].agents, values, strict=True)})
    assert twins[0].world.positions.tobytes() == twins[1].world.positions.tobytes()


def test_finished_robots_actions_are_ignored() -> None:
    """Passing the last step's agents' actions (robots that finished since included, as a
    policy acting on the last observations does) steps exactly as passing env.agents' only;
    an unknown agent is still refused."""
    twins = [orca_env.parallel_env("random", num_robots=8) for _ in range(2)]
    for env in twins:
        env.reset(seed=0)
    extra_steps = 0
    while twins[0].agents:
        commands = orca_on_true_state(twins[0])
        everyone = {a: commands[i] for i, a in enumerate(twins[0].possible_agents)}
        extra_steps += len(twins[0].agents) < len(everyone)
        twins[0].step(everyone)
        twins[1].step({a: everyone[a] for a in twins[1].agents})
        assert np.array_equal(twins[0].world.positions, twins[1].world.positions)
        assert twins[0].agents == twins[1].agents
    assert extra_steps > 0
    env = small()
    env.reset(seed=0)
    env.step(zeros(env))
    with pytest.raises(ValueError, match=r"unknown agents.*robot_99"):
        env.step(zeros(env) | {"robot_99": np.zeros(2)})


@pytest.mark.parametrize("huge", [1e154, 1e300, 1.7e308])
def test_huge_actions_move_at_max_speed(huge: float) -> None:
    """[1e300, 0] is max speed along x (it was [0, 0] with an overflow warning)."""
    env = small(noise_std=0.0)
    env.reset(seed=0)
    actions = zeros(env)
    actions["robot_0"] = np.array([huge, 0.0])
    actions["robot_1"] = np.array([-huge, huge])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(actions)
    speed = env.scene.max_speed
    np.testing.assert_allclose(env.world.commands[0], [speed, 0.0], rtol=1e-12)
    np.testing.assert_allclose(env.world.commands[1], [-speed, speed] / np.sqrt(2), rtol=1e-12)


def test_aec_checks_each_action_at_its_own_turn() -> None:
    """A NaN of robot_0 is reported at robot_0's step, not at the last robot's."""
    aec = orca_env.env("scene1", max_cycles=4)
    aec.reset(seed=0)
    assert aec.agent_selection == "robot_0"
    with pytest.raises(ValueError, match="robot_0"):
        aec.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="robot_0"):
        aec.step(np.array([True, False]))
    assert aec.agent_selection == "robot_0"
    aec.step(np.zeros(2))  # the turn is still robot_0's, and a good action goes through
    assert aec.agent_selection == "robot_1"
    for agent in aec.agent_iter():
        _, _, term, trunc, _ = aec.last()
        aec.step(None if term or trunc else np.zeros(2))
        assert agent.startswith("robot_")


def test_aec_action_for_a_finished_agent_is_pettingzoo_s_error_and_changes_nothing() -> None:
    aec = orca_env.env("scene1", max_cycles=2)
    aec.reset(seed=0)
    while not any(aec.last()[2:4]):
        aec.step(np.zeros(2))
    done = aec.agent_selection
    with pytest.raises(ValueError, match="when an agent is dead, the only valid action is None"):
        aec.step(np.zeros(2))
    assert aec.agent_selection == done
    aec.step(None)  # the right dead step still goes through
    for _ in aec.agent_iter():
        aec.step(None if any(aec.last()[2:4]) else np.zeros(2))
    assert aec.agents == []


# -- nothing leaks --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: small(), id="parallel"),
        pytest.param(lambda: orca_env.env("scene1", max_cycles=4), id="aec"),
        pytest.param(lambda: SingleAgentOrcaEnv("scene1", max_cycles=4), id="single"),
        pytest.param(lambda: small(render_mode="rgb_array"), id="rendered"),
    ],
)
def test_deleted_env_is_freed(make: Any) -> None:
    """The spaces are per-instance dicts, not a functools.cache that kept every env alive."""
    env = make()
    env.reset(seed=0)
    par = env.parallel if isinstance(env, SingleAgentOrcaEnv) else env.unwrapped
    assert isinstance(par, OrcaParallelEnv)
    assert par.observation_space("robot_3") is par.observation_space("robot_3")
    assert par.action_space("robot_3") is par.action_space("robot_3")
    if par.render_mode:
        env.render()
    ref = weakref.ref(par)
    del env, par
    gc.collect()
    assert ref() is None


# -- the trajectory record ------------------------------------------------------------------


def run(env: OrcaParallelEnv, steps: int, seed: int = 0) -> None:
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def test_record_trajectory_is_an_option() -> None:
    assert "record_trajectory" in OPTIONS
    env = orca_env.parallel_env("scene3", record_trajectory=5)
    assert env.record_trajectory == 5


@pytest.mark.parametrize("keep", [1, 3, 7, 50])
def test_record_trajectory_keeps_the_last_frames(keep: int) -> None:
    """An int k keeps the last k frames, equal to the tail of the full record."""
    full, bounded = small(max_cycles=20), small(max_cycles=20, record_trajectory=keep)
    for steps in (0, 2, 6, 13):
        run(full, steps)
        run(bounded, steps)
        assert bounded.trajectory.shape == (min(steps + 1, keep), 12, 2)
        np.testing.assert_array_equal(bounded.trajectory, full.trajectory[-keep:])
        np.testing.assert_array_equal(bounded.dynamic_trajectory, full.dynamic_trajectory[-keep:])
    np.testing.assert_array_equal(bounded.trajectory[-1], bounded.world.positions)


def test_record_trajectory_default_and_false() -> None:
    """True (default): the whole episode, max_cycles + 1 frames at most; False: the current
    frame only. Both renderable."""
    env = small(max_cycles=6, render_mode="rgb_array")
    run(env, 6)
    assert env.trajectory.shape == (7, 12, 2)
    off = orca_env.parallel_env(
        "scene3", max_cycles=6, record_trajectory=False, render_mode="rgb_array"
    )
    run(off, 5)
    assert off.trajectory.shape == (1, 12, 2) and off.dynamic_trajectory.shape == (1, 2, 2)
    np.testing.assert_array_equal(off.trajectory[0], off.world.positions)
    assert off.render().shape == (480, 480, 3)
    env.close()
    off.close()


def test_bounded_record_renders_every_step() -> None:
    """The renderer follows the env's step count, not the length of a bounded trajectory."""
    env = orca_env.parallel_env("scene3", record_trajectory=3, render_mode="rgb_array")
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(6):
        env.step({a: np.array([0.9, 0.0]) for a in env.agents})
        frames.append(env.render())
    assert all(not np.array_equal(a, b) for a, b in itertools.pairwise(frames))
    assert env._renderer.dynamic_trajectory().shape == (3, 2, 2)
    env.close()


@pytest.mark.parametrize("value", [0, -1, 1.5, "yes", None, [3]])
def test_bad_record_trajectory(value: Any) -> None:
    with pytest.raises(ValueError, match="record_trajectory"):
        small(record_trajectory=value)


# -- fuzz of the reset / step / options contract --------------------------------------------

ROBOTS = [f"robot_{i}" for i in range(12)]
GOOD_SEEDS = st.none() | st.integers(0, 2**40) | st.integers(0, 99).map(np.int64)
BAD_SEEDS = st.sampled_from([True, False, -1, np.int64(-2), 1.5, "3", [1]])
GOOD_OPTIONS = st.sampled_from([None, {}, {"options": 1}])
BAD_OPTIONS = st.sampled_from([{"noise_std": 0.0}, {"foo": 1}, {"seed": 1}, [1], "x"])
GOOD_ACTION = st.one_of(
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)).map(np.array),
    st.sampled_from([np.array([1e300, -1e300]), [0, 1], (0.5, -0.5), np.ones(2, np.float32)]),
)
BAD_ACTIONS = (
    np.array([np.nan, 0.0]),
    np.array([0.0, np.inf]),
    np.zeros(3),
    np.array([True, False]),
    "0.3",
    ["0.1", "0.2"],
    [1 + 0j, 0.0],
    None,
    0.5,
)
BAD_ACTION = st.sampled_from(BAD_ACTIONS)


@st.composite
def operations(draw: st.DrawFn) -> list[tuple[str, Any, Any]]:
    """A sequence of ``(kind, a, b)``: reset(seed=a, options=b), step(actions=a) where b says
    which agents get a bad action or go missing or unknown, or episode_metrics()."""
    ops = []
    for _ in range(draw(st.integers(1, 10))):
        kind = draw(st.sampled_from(["reset", "step", "step", "step", "metrics"]))
        if kind == "reset":
            ops.append((kind, draw(GOOD_SEEDS | BAD_SEEDS), draw(GOOD_OPTIONS | BAD_OPTIONS)))
        elif kind == "step":
            shape = draw(st.sampled_from(["dict"] * 6 + ["list", "none"]))
            bad = draw(st.dictionaries(st.sampled_from(ROBOTS), BAD_ACTION, max_size=2))
            extra = draw(st.sampled_from([None, None, None, "missing", "ghost"]))
            ops.append((kind, (shape, draw(GOOD_ACTION)), (bad, extra)))
        else:
            ops.append((kind, None, None))
    return ops


def _good_seed(seed: Any) -> bool:
    if seed is None:
        return True
    return isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0


@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(ops=operations())
def test_reset_step_contract(ops: list[tuple[str, Any, Any]]) -> None:
    """Random call sequences: each call either succeeds as documented or raises the documented
    error (naming what is wrong), and a refused call changes nothing."""
    env = orca_env.parallel_env("scene1", max_cycles=3)
    started = False
    for kind, a, b in ops:
        frames = env.trajectory.shape[0]
        if kind == "reset":
            if _good_seed(a) and (b is None or b == {} or b == {"options": 1}):
                obs, infos = env.reset(seed=a, options=b)
                assert set(obs) == set(infos) == set(ROBOTS)
                started = True
            else:
                with pytest.raises((TypeError, ValueError), match=r"seed|option"):
                    env.reset(seed=a, options=b)
                assert env.trajectory.shape[0] == frames
        elif kind == "metrics":
            if started:
                assert env.episode_metrics()["time"] >= 0.0
            else:
                with pytest.raises(RuntimeError, match="reset"):
                    env.episode_metrics()
        else:
            (shape, good), (bad, extra) = a, b
            acting = list(env.agents)
            actions: dict[str, Any] = {agent: good for agent in acting}
            bad_acting = {k: v for k, v in bad.items() if k in acting}
            actions.update(bad_acting)
            if extra == "missing" and acting:
                del actions[acting[-1]]
            elif extra == "ghost":
                actions["robot_99"] = good
            sent: Any = {"dict": actions, "list": list(actions.values()), "none": None}[shape]
            if not started:
                with pytest.raises(RuntimeError, match="never called"):
                    env.step(sent)
            elif not acting:
                with pytest.raises(RuntimeError, match="episode ended"):
                    env.step(sent)
            elif shape != "dict":
                with pytest.raises(TypeError, match="dict"):
                    env.step(sent)
            elif extra == "ghost":
                with pytest.raises(ValueError, match="robot_99"):
                    env.step(sent)
            elif extra == "missing":
                with pytest.raises(ValueError, match=re.escape(acting[-1])):
                    env.step(sent)
            elif bad_acting:
                # The first bad acting robot in the env's order is named.
                first = next(agent for agent in acting if agent in bad_acting)
                with pytest.raises(ValueError, match=re.escape(first) + "\\b"):
                    env.step(sent)
            else:
                obs, rewards, terms, truncs, infos = env.step(sent)
                assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(acting)
                assert set(infos) == set(acting)
                assert all(np.isfinite(o).all() for o in obs.values())
                assert env.trajectory.shape[0] == frames + 1
                continue
            assert env.trajectory.shape[0] == frames  # a refused step moved nothing


@settings(max_examples=30, deadline=None, derandomize=True)
@given(turns=st.lists(st.one_of(GOOD_ACTION, GOOD_ACTION, BAD_ACTION), min_size=1, max_size=40))
def test_aec_turn_contract(turns: list[Any]) -> None:
    """AEC turns with random good and bad actions: a bad one is refused at its own turn,
    naming the agent whose turn it is, and the turn stays with that agent."""
    aec = orca_env.env("scene1", max_cycles=2)
    aec.reset(seed=0)
    for action in turns:
        agent = aec.agent_selection
        _, _, term, trunc, _ = aec.last()
        if term or trunc:
            aec.step(None)
            if not aec.agents:
                aec.reset(seed=1)
            continue
        if not any(action is bad for bad in BAD_ACTIONS):
            aec.step(action)
        else:
            with pytest.raises(ValueError, match=re.escape(agent) + r"\b"):
                aec.step(action)
            assert aec.agent_selection == agent
