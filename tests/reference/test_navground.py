"""NH-ORCA beside navground's ORCA on two-wheeled robots (an independent implementation), on
the same noise-free circle and crossing starts: closest approaches and completion times."""

from __future__ import annotations

import pytest

from baselines.registry import make_policy
from baselines.rollout import run_episode
from orca_env.env.parallel import parallel_env

pytest.importorskip(
    "navground", reason="navground is not installed (pip install navground==0.7.0, in [dev])"
)

from orca_env.reference.navground_adapter import navground_episode


def _ours(scene: str, spec: str) -> dict:
    env = parallel_env(scene, dynamics="differential_drive", noise_std=0.0)
    return run_episode(env, make_policy(spec), seed=0)


def test_crossing_both_finish_and_ours_never_overlaps() -> None:
    theirs = navground_episode("crossing")
    ours = _ours("crossing", "orca:kinematics=nh")
    assert all(t is not None for t in theirs["completion_time"])
    assert all(t is not None for t in ours["completion_time"])
    assert ours["min_clearance"] >= 0.0
    assert theirs["min_clearance"] > -0.01  # navground: at most grazes
    # NH-ORCA plans with radius + epsilon inside the trackable set: slower, within 2x.
    assert max(ours["completion_time"]) <= 2.0 * max(theirs["completion_time"])


def test_circle_closest_approach() -> None:
    theirs = navground_episode("circle")
    ours = _ours("circle", "orca_oracle:kinematics=nh")
    assert ours["min_clearance"] >= 0.0
    assert all(t is not None for t in ours["completion_time"])
    assert theirs["min_clearance"] > -0.01
