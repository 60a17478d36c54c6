"""``orca`` on bounded measurements (baselines/orca_sparse.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import orca_env
from baselines.registry import make_policy
from baselines.rollout import run_episode
from orca_env.bench import to_json
from orca_env.env.parallel import ROWS_FROM
from orca_env.env.policy import context_of


def _env(scene: str, **options: object) -> orca_env.OrcaParallelEnv:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the random scene's max_neighbors warning
        return orca_env.parallel_env(scene, **options)


@pytest.mark.parametrize(
    ("scene", "options"),
    [("scene3", {"max_cycles": 150}), ("random", {"num_robots": 20, "max_cycles": 150})],
)
def test_k_of_every_entity_is_the_dense_policy(scene: str, options: dict) -> None:
    """K >= E - 1 and no range: the views hold every entity in index order, the same
    finite differences and draws: the same trajectories and metrics, bit for bit."""
    dense = _env(scene, **options)
    bounded = _env(scene, sensing_neighbors=len(dense.entity_names) - 1, **options)
    want = run_episode(dense, make_policy("orca"), seed=3)
    got = run_episode(bounded, make_policy("orca"), seed=3)
    np.testing.assert_array_equal(bounded.trajectory, dense.trajectory)
    assert to_json(got) == to_json(want)


def test_orca_on_bounded_measurements_crosses_200_random_robots() -> None:
    """Every robot arrives, with about as many (shallow) contacts as the dense policy's on the
    same episode (plain ORCA on 1 cm noise touches often either way). On some seeds a robot or
    two deadlock until truncation, with the dense measurement as with the bounded one."""
    bounded = run_episode(
        _env("random", num_robots=200, sensing_neighbors=12), make_policy("orca"), seed=0
    )
    dense = run_episode(_env("random", num_robots=200), make_policy("orca"), seed=0)
    assert bounded["success"] and bounded["steps"] < 800
    assert bounded["collisions"]["robot"] <= 1.5 * dense["collisions"]["robot"] + 20
    assert bounded["min_clearance"] > -0.05  # never a quarter of a radius deep


def test_a_robot_that_did_not_act_restarts_its_tracks() -> None:
    """Velocities are zero for entities newly in a robot's slots (and after a skipped step)."""
    from baselines.orca_sparse import SlotTracks

    tracks = SlotTracks(2, 3, 0.5)
    ids = np.array([[0, 1, -1], [0, 1, -1]])
    first = tracks.step(np.array([0, 1]), np.zeros((2, 3, 2)), ids)
    assert (first == 0.0).all()
    moved = np.ones((1, 3, 2))
    second = tracks.step(np.array([0]), moved, np.array([[0, 2, -1]]))
    assert second[0, 0].tolist() == [2.0, 2.0] and (second[0, 1:] == 0.0).all()
    third = tracks.step(np.array([0, 1]), np.ones((2, 3, 2)), ids)
    assert (third[1] == 0.0).all()  # robot 1 skipped a step: its tracks restarted
    assert third[0, 0].tolist() == [0.0, 0.0] and (third[0, 1] == 0.0).all()


def test_measurements_with_their_own_tables_give_the_same_commands() -> None:
    """Measurements built by hand, each with its own kinds and radii arrays, take the general
    path: the same commands as the env's shared tables."""
    env = _env("scene3", sensing_neighbors=4)
    observations, infos = env.reset(seed=1)
    copies = {
        a: {"measurement": i["measurement"]._replace(kinds=i["measurement"].kinds.copy())}
        for a, i in infos.items()
    }
    shared, own = make_policy("orca"), make_policy("orca")
    for policy in (shared, own):
        policy.reset(context_of(env, policy), seed=2)
    want = shared.act(observations, infos)
    got = own.act(observations, copies)
    for agent in want:
        np.testing.assert_array_equal(got[agent], want[agent])


@pytest.mark.parametrize("spec", ["orca_kf", "orca_cvkf", "apf"])
def test_policies_that_need_every_entity_refuse_bounded_measurements(spec: str) -> None:
    env = _env("scene1", sensing_neighbors=2)
    with pytest.raises(ValueError, match="sensing_neighbors"):
        run_episode(env, make_policy(spec), seed=0)


def test_greedy_and_the_oracle_take_bounded_measurements() -> None:
    for spec in ("greedy", "orca_oracle"):
        metrics = run_episode(_env("scene1", sensing_neighbors=2, max_cycles=20), make_policy(spec))
        assert metrics["steps"] == 20


def test_the_env_rows_give_the_commands_of_stacked_measurements() -> None:
    """From ``ROWS_FROM`` robots the policy reads the env's rows of the measurements instead of
    stacking them: the same commands, step after step, as from rebuilt measurements (which
    have no rows)."""
    env = _env("random", num_robots=ROWS_FROM, sensing_neighbors=6, max_cycles=40)
    observations, infos = env.reset(seed=3)
    with_rows, stacked = make_policy("orca"), make_policy("orca")
    for policy in (with_rows, stacked):
        policy.reset(context_of(env, policy), seed=4)
    while env.agents:
        rebuilt = {a: {"measurement": i["measurement"]._replace()} for a, i in infos.items()}
        rows_of = env.step_rows.rows_of
        assert rows_of([i["measurement"] for i in infos.values()]) is not None
        assert rows_of([i["measurement"] for i in rebuilt.values()]) is None
        want = stacked.act(observations, rebuilt)
        got = with_rows.act(observations, infos)
        for agent in want:
            assert got[agent].tobytes() == want[agent].tobytes()
        observations, _, _, _, infos = env.step(got)
