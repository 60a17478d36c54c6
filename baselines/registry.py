"""Policies by name: the built-in ones and those other packages register.

A package adds a policy through the entry-point group ``orca_env.policies``, e.g. in its
``pyproject.toml``::

    [project.entry-points."orca_env.policies"]
    my_policy = "my_package.policies:MyPolicy"

The entry point loads a Policy class (called with the keyword arguments of
:func:`make_policy`) or a zero-argument factory returning a Policy. A built-in name cannot be
overridden: the built-in wins.

Learned residual policies (``training.policy``, needs the ``[train]`` extra) are named
``residual`` (the model the project ships) or ``residual:PATH`` (a saved model; loading one
runs pickle, so only trusted files).
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from typing import Any

from baselines.apf import PotentialFieldPolicy
from baselines.base import Policy
from baselines.greedy import GreedyPolicy
from baselines.oracle import OrcaOraclePolicy
from baselines.orca import OrcaPolicy
from baselines.orca_cvkf import OrcaCVKalmanPolicy
from baselines.orca_kf import OrcaKalmanPolicy

ENTRY_POINT_GROUP = "orca_env.policies"
"""The entry-point group third-party policies register under."""

BUILTIN_POLICIES: dict[str, type] = {
    cls.name: cls
    for cls in (
        GreedyPolicy,
        OrcaPolicy,
        OrcaKalmanPolicy,
        OrcaCVKalmanPolicy,
        PotentialFieldPolicy,
        OrcaOraclePolicy,
    )
}
"""name -> class of every built-in policy (``orca_oracle`` reads the true state)."""


def _registered() -> dict[str, EntryPoint]:
    """Entry points of the group, by name (the first one found wins a duplicate name)."""
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep)
    return found


def policy_names() -> list[str]:
    """Built-in names (in their fixed order), then registered ones, sorted."""
    extra = sorted(set(_registered()) - set(BUILTIN_POLICIES))
    return [*BUILTIN_POLICIES, *extra]


RESIDUAL = "residual"
"""Name of the learned residual family: ``residual`` or ``residual:PATH``."""


def is_residual(name: str) -> bool:
    """Whether ``name`` names a learned residual (``residual`` or ``residual:PATH``)."""
    return name == RESIDUAL or name.startswith(RESIDUAL + ":")


def is_policy_name(name: str) -> bool:
    """Whether ``make_policy(name)`` can find ``name`` (a residual's file is checked later)."""
    return is_residual(name) or name in policy_names()


def make_policy(name: str, **kwargs: Any) -> Policy:
    """A new policy called ``name``; ``kwargs`` go to its constructor.

    ``residual:PATH`` loads the saved residual at PATH, ``residual`` the shipped one.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
        TypeError: an entry point that does not give a Policy.
    """
    if name in BUILTIN_POLICIES:
        return BUILTIN_POLICIES[name](**kwargs)
    if is_residual(name):
        try:
            import stable_baselines3  # noqa: F401  (fail here, not in the middle of a load)

            from training.policy import ResidualPolicy
        except ImportError as err:
            raise ImportError(
                f"policy {name!r} needs the [train] extra (stable-baselines3, torch): {err}"
            ) from err
        path = name.partition(":")[2] or None
        return ResidualPolicy(path, **kwargs)
    registered = _registered()
    if name not in registered:
        raise ValueError(
            f"unknown policy {name!r}; valid policies: {policy_names()} "
            f"(and {RESIDUAL}[:PATH], a trained residual)"
        )
    target = registered[name].load()
    if not callable(target):
        raise TypeError(f"entry point {name!r} ({registered[name].value}) is not callable")
    policy = target(**kwargs)
    if not isinstance(policy, Policy):
        raise TypeError(
            f"entry point {name!r} ({registered[name].value}) gave {type(policy).__name__}, "
            "not a Policy (needs name, needs_true_state, reset, act)"
        )
    return policy
