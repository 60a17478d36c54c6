"""Policies by name: the built-in ones, unknown names, entry-point registration."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from baselines import BUILTIN_POLICIES, ENTRY_POINT_GROUP, Policy, make_policy, policy_names

CONTRACT = ["greedy", "orca", "orca_kf", "orca_cvkf", "apf", "orca_oracle"]


def test_builtin_names_are_the_contract() -> None:
    assert list(BUILTIN_POLICIES) == CONTRACT
    assert policy_names()[: len(CONTRACT)] == CONTRACT
    for name, cls in BUILTIN_POLICIES.items():
        policy = make_policy(name)
        assert isinstance(policy, cls) and isinstance(policy, Policy)
        assert cls.name == name
        assert cls.needs_true_state is (name == "orca_oracle")


def test_unknown_name_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="unknown policy 'orcaa'") as err:
        make_policy("orcaa")
    for name in CONTRACT:
        assert repr(name) in str(err.value)


def test_keyword_arguments_reach_the_constructor() -> None:
    assert make_policy("orca_kf", literal=True).literal
    with pytest.raises(TypeError):
        make_policy("greedy", nonsense=1)


def _distribution(tmp_path: Path, module: str, entry_points: str) -> None:
    """A minimal installed distribution in tmp_path: a module and a dist-info folder."""
    (tmp_path / f"{module}.py").write_text(
        textwrap.dedent(
            """
            from baselines.greedy import GreedyPolicy

            class SlowGreedy(GreedyPolicy):
                name = "slow_greedy"

                def __init__(self, factor=0.5):
                    self.factor = factor

            def make_slow():
                return SlowGreedy(0.25)

            def make_nothing():
                return object()
            """
        )
    )
    info = tmp_path / f"{module}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{entry_points}")


def test_entry_point_policies_show_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    module = "orca_env_test_plugin"
    _distribution(
        tmp_path,
        module,
        f"slow_greedy = {module}:SlowGreedy\n"
        f"slow_factory = {module}:make_slow\n"
        f"not_a_policy = {module}:make_nothing\n"
        f"orca = {module}:SlowGreedy\n",
    )
    assert "slow_greedy" not in policy_names()
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, module, raising=False)
    names = policy_names()
    assert names[: len(CONTRACT)] == CONTRACT
    assert names[len(CONTRACT) :] == ["not_a_policy", "slow_factory", "slow_greedy"]
    policy = make_policy("slow_greedy", factor=2.0)
    assert isinstance(policy, Policy) and policy.factor == 2.0
    assert make_policy("slow_factory").factor == 0.25
    assert type(make_policy("orca")).__name__ == "OrcaPolicy"  # a built-in cannot be overridden
    with pytest.raises(TypeError, match="not a Policy"):
        make_policy("not_a_policy")
    with pytest.raises(ValueError, match="slow_greedy"):
        make_policy("missing")
