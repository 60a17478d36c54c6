"""The observation's own fields, the odometry history, and the rows of a step's measurements."""

from __future__ import annotations

import operator
import pickle
import warnings

import numpy as np
import pytest

import orca_env
from orca_env.env import parallel
from orca_env.env.observations import build_observations, push_history
from orca_env.env.policy import context_of
from orca_env.env.single_agent import orca_on_true_state


def _env(**options: object) -> orca_env.OrcaParallelEnv:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the random scene's max_neighbors warning
        return orca_env.parallel_env(**options)  # type: ignore[arg-type]


@pytest.mark.parametrize("history", [0, 1, 3])
def test_push_history_shifts_and_puts_the_command_first(history: int) -> None:
    rng = np.random.default_rng(0)
    past = rng.normal(size=(4, history, 2))
    commands = rng.normal(size=(4, 2))
    want = np.concatenate([commands[:, None], past[:, :-1]], axis=1)[:, :history]
    push_history(past, commands)
    assert past.tobytes() == want.tobytes()


def test_own_fields_are_the_layout_columns() -> None:
    """Target minus own position, preference, history (newest first), max speed, radius."""
    env = orca_env.parallel_env("scene3", history=2)
    env.reset(seed=0)
    for _ in range(3):
        env.step(dict(zip(env.agents, orca_on_true_state(env), strict=False)))
    rng = np.random.default_rng(1)
    n, e = env.scene.num_robots, len(env.entity_names)
    targets, prefs = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    history = rng.normal(size=(n, 2, 2))
    radii = rng.uniform(0.1, 0.3, e)
    obs = build_observations(
        measured=env._measured,
        previous=env._previous,
        visible=env._visible,
        previous_visible=env._previous_visible,
        kinds=env.current_kinds(),
        radii=radii,
        targets=targets,
        prefs=prefs,
        history=history,
        max_speed=env.world.max_speed,
        static_map=env.world.static_map,
        k_nearest=env.k_nearest,
        k_static=env.k_static,
    )
    own = env._measured.diagonal(axis1=0, axis2=1).T
    want = np.column_stack(
        [targets - own, prefs, history.reshape(n, -1), env.world.max_speed, radii[:n]]
    ).astype(np.float32)
    assert obs[:, :10].tobytes() == want.tobytes()


def test_env_rows_are_the_measurements_stacked() -> None:
    """From ``ROWS_FROM`` acting robots the env keeps its step's rows: each field of the
    infos' measurements, in order, is a row of them."""
    env = _env(scene="random", num_robots=parallel.ROWS_FROM, sensing_neighbors=4)
    _, infos = env.reset(seed=0)
    measurements = [infos[a]["measurement"] for a in env.agents]
    rows = env.step_rows.rows_of(measurements)
    assert rows is not None
    assert all(map(operator.is_, rows.measurements, measurements))
    assert rows.robots.tolist() == [m.robot for m in measurements]
    assert rows.entities is not None
    for field, got in (
        ("positions", rows.positions),
        ("visible", rows.visible),
        ("entities", rows.entities),
        ("command", rows.command),
        ("pref_velocity", rows.pref_velocity),
        ("target", rows.target),
        ("max_speed", rows.max_speed),
        ("radius", rows.radius),
    ):
        np.testing.assert_array_equal(got, np.array([getattr(m, field) for m in measurements]))
    assert all(m.kinds is rows.kinds for m in measurements)


def test_rows_only_for_exactly_one_steps_measurements() -> None:
    env = _env(scene="random", num_robots=parallel.ROWS_FROM, sensing_neighbors=4)
    _, infos = env.reset(seed=0)
    first = [infos[a]["measurement"] for a in env.agents]
    rows_of = env.step_rows.rows_of
    assert rows_of(first) is not None
    assert rows_of(first[::-1]) is None  # reordered
    assert rows_of(first[:-1]) is None  # filtered
    assert rows_of([m._replace() for m in first]) is None  # rebuilt elsewhere
    assert rows_of([]) is None
    _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert rows_of(first) is None  # an earlier step's
    assert rows_of([infos[a]["measurement"] for a in env.agents]) is not None
    copy = pickle.loads(pickle.dumps(env))  # the rows stay with the env
    assert env.step_rows.rows is not None and copy.step_rows.rows is None
    assert copy.step_rows.rows_of([infos[a]["measurement"] for a in env.agents]) is None


class _Reader:
    name = "reader"
    needs_true_state = False


def test_a_policy_reaches_the_rows_through_its_context_only() -> None:
    """``context_of`` hands a policy the env's ``StepRows``, not the env; a second env's rows
    are its own, and fewer than ``ROWS_FROM`` robots keep none."""
    env = _env(scene="random", num_robots=parallel.ROWS_FROM, sensing_neighbors=4)
    other = _env(scene="random", num_robots=parallel.ROWS_FROM, sensing_neighbors=4)
    _, infos = env.reset(seed=0)
    _, other_infos = other.reset(seed=0)
    context = context_of(env, _Reader())
    assert context.step_rows is env.step_rows and context.world is None
    mine = [infos[a]["measurement"] for a in env.agents]
    theirs = [other_infos[a]["measurement"] for a in other.agents]
    assert context.step_rows.rows_of(mine) is env.step_rows.rows
    assert context.step_rows.rows_of(theirs) is None


@pytest.mark.parametrize(
    "options",
    [
        {"scene": "random", "num_robots": parallel.ROWS_FROM - 1},
        {"scene": "random", "num_robots": parallel.ROWS_FROM, "info_format": "arrays"},
    ],
)
def test_no_rows_below_the_threshold_or_without_measurements(options: dict) -> None:
    env = _env(**options)
    env.reset(seed=0)
    assert env.step_rows.rows is None
