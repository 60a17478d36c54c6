"""Scripted policies: map what each robot measures (plus the known map) to velocity commands.

Built-in: ``greedy`` (no avoidance), ``orca`` (pure ORCA on raw measurements, the paper's
comparison), ``orca_kf`` (the paper's method: Eq. 5 full responsibility + Eq. 8 filter),
``orca_cvkf`` (ours: constant-velocity Kalman filter), ``apf`` (potential field) and
``orca_oracle`` (ORCA on the true state: the upper bound, not a fair entry). Others register
through the entry-point group ``orca_env.policies`` (see :mod:`baselines.registry`).
"""

from baselines.apf import PotentialFieldPolicy
from baselines.base import Policy, PolicyContext, context_of
from baselines.greedy import GreedyPolicy
from baselines.oracle import OrcaOraclePolicy
from baselines.orca import OrcaPolicy
from baselines.orca_cvkf import OrcaCVKalmanPolicy
from baselines.orca_kf import OrcaKalmanPolicy
from baselines.registry import (
    BUILTIN_POLICIES,
    ENTRY_POINT_GROUP,
    PATH_POLICIES,
    make_policy,
    policy_names,
)
from baselines.rollout import run_episode

__all__ = [
    "BUILTIN_POLICIES",
    "ENTRY_POINT_GROUP",
    "PATH_POLICIES",
    "GreedyPolicy",
    "OrcaCVKalmanPolicy",
    "OrcaKalmanPolicy",
    "OrcaOraclePolicy",
    "OrcaPolicy",
    "Policy",
    "PolicyContext",
    "PotentialFieldPolicy",
    "context_of",
    "make_policy",
    "policy_names",
    "run_episode",
]
