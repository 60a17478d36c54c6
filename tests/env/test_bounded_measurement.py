"""The env with bounded measurements (``sensing_neighbors``): the slots' measurement, its
observations, and the dense env reproduced when K covers every entity."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import orca_env
from orca_env.env.observations import KIND_PARKED, Measurement


def _env(scene: str, **options: object) -> orca_env.OrcaParallelEnv:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the random scene's max_neighbors warning
        return orca_env.parallel_env(scene, **options)


def test_a_bounded_measurement_holds_the_robot_and_its_k_nearest() -> None:
    env = _env("random", num_robots=40, sensing_neighbors=5, sensing_range=2.0)
    _, infos = env.reset(seed=2)
    truth = env.world.entity_positions()
    for agent, info in infos.items():
        m: Measurement = info["measurement"]
        assert m.entities is not None and m.positions.shape == (6, 2)
        assert m.robot == env.agent_name_mapping[agent]
        ids = m.entities[m.visible]
        assert (np.diff(ids) > 0).all() and m.robot in ids
        assert (m.entities[~m.visible] == -1).all()
        np.testing.assert_array_equal(m.own_position, m.positions[m.own_slot])
        assert m.entities[m.own_slot] == m.robot
        # Measured = truth + about 1 cm of noise; kinds and radii are the (E,) tables.
        assert np.abs(m.positions[m.visible] - truth[ids]).max() < 0.06
        assert m.kinds.shape == m.radii.shape == (40,)
        d = np.hypot(*(truth[ids] - truth[m.robot]).T)
        assert d.max() <= 2.0
    infos = env.step({a: np.zeros(2) for a in env.agents})[4]
    first, second = (info["measurement"] for info in list(infos.values())[:2])
    assert first.kinds is second.kinds  # one table per step, as in the dense form


def test_arrays_info_format_carries_the_slot_entities() -> None:
    env = _env("random", num_robots=20, sensing_neighbors=3, info_format="arrays")
    _, infos = env.reset(seed=0)
    info = infos["robot_0"]
    assert info["positions"].shape == (4, 2) and info["entities"].dtype == np.int64
    dense = _env("random", num_robots=20, info_format="arrays")
    assert "entities" not in dense.reset(seed=0)[1]["robot_0"]


def test_parked_robots_are_measured_as_parked() -> None:
    env = _env("scene1", sensing_neighbors=2)
    env.reset(seed=0)
    env.world.task_state.done[1] = True
    kinds = env.current_kinds()
    assert kinds[1] == KIND_PARKED
    _, infos = env._observe(env.agents)
    m = infos["robot_0"]["measurement"]
    assert 1 in m.entities and m.kinds[1] == KIND_PARKED


@pytest.mark.parametrize(("scene", "options"), [("scene3", {}), ("blocks", {"max_cycles": 40})])
def test_k_of_every_entity_gives_the_dense_observations(scene: str, options: dict) -> None:
    """K >= E - 1, no range: the same measurements and observations, step for step."""
    dense = _env(scene, **options)
    k = len(dense.entity_names) - 1
    bounded = _env(scene, sensing_neighbors=k, **options)
    obs_d, info_d = dense.reset(seed=4)
    obs_b, info_b = bounded.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        for agent in obs_d:
            np.testing.assert_array_equal(obs_b[agent], obs_d[agent])
            md, mb = info_d[agent]["measurement"], info_b[agent]["measurement"]
            np.testing.assert_array_equal(mb.positions, md.positions)
            np.testing.assert_array_equal(mb.kinds, md.kinds)
            assert (mb.entities == np.arange(k + 1)).all()
        if not dense.agents:
            break
        actions = {a: rng.uniform(-0.5, 0.5, 2) for a in dense.agents}
        obs_d, _, _, _, info_d = dense.step(actions)
        obs_b, _, _, _, info_b = bounded.step(actions)


def test_sensing_neighbors_is_checked() -> None:
    with pytest.raises(ValueError, match="sensing_neighbors"):
        _env("scene3", sensing_neighbors=0)
