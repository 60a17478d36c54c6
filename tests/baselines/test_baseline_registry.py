"""Policies by name: the built-in ones, unknown names, entry-point registration."""

from __future__ import annotations

import re
import sys
import textwrap
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from baselines import (
    BUILTIN_POLICIES,
    ENTRY_POINT_GROUP,
    Policy,
    make_policy,
    policy_names,
    registry,
)
from baselines.orca import OrcaPolicy
from baselines.registry import (
    PATH_POLICIES,
    format_policy_spec,
    is_policy_name,
    parse_policy_spec,
    policy_class,
    policy_options,
    reads_true_state,
    with_policy_options,
)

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
    # The project's own path-taking policies (residual, rllib) are registered, but not listed.
    assert set(PATH_POLICIES) <= {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)}
    assert names[len(CONTRACT) :] == ["not_a_policy", "slow_factory", "slow_greedy"]
    policy = make_policy("slow_greedy", factor=2.0)
    assert isinstance(policy, Policy) and policy.factor == 2.0
    assert make_policy("slow_factory").factor == 0.25
    assert type(make_policy("orca")).__name__ == "OrcaPolicy"  # a built-in cannot be overridden
    with pytest.raises(TypeError, match="not a Policy"):
        make_policy("not_a_policy")
    with pytest.raises(ValueError, match="slow_greedy"):
        make_policy("missing")


@pytest.mark.parametrize(
    ("name", "target", "extra"),
    [
        ("residual", "training.policy:ResidualPolicy", "[train]"),
        ("rllib", "training.rllib_policy:RLlibPolicy", "[ray]"),
    ],
)
def test_path_policies_come_through_their_entry_points(
    monkeypatch: pytest.MonkeyPatch, name: str, target: str, extra: str
) -> None:
    """``residual`` and ``rllib`` are registered by the project's own entry points, not named
    in the registry; a run over every policy leaves them out (they need an extra and a model
    file)."""
    assert PATH_POLICIES[name] == extra
    registered = {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}
    assert registered.get(name) == target
    assert name not in policy_names() and is_policy_name(f"{name}:some/model")
    monkeypatch.setattr(registry, "_registered", dict)  # as if orca-env were not installed
    for spec in (name, f"{name}:some/model"):
        with pytest.raises(ImportError, match=re.escape(f"{extra} extra")):
            make_policy(spec)
        with pytest.raises(ImportError, match=re.escape(f"{extra} extra")):
            policy_class(spec)


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("orca", ("orca", {})),
        ("orca:margin=0.05", ("orca", {"margin": 0.05})),
        ("orca_kf:literal=true", ("orca_kf", {"literal": True})),
        ("orca_kf:literal=FALSE", ("orca_kf", {"literal": False})),
        ("orca_cvkf:margin_sigmas=0,margin=0.02",
         ("orca_cvkf", {"margin_sigmas": 0, "margin": 0.02})),
        ("x:a=-3,b=1e-3,c=abc, d = two words ",
         ("x", {"a": -3, "b": 0.001, "c": "abc", "d": "two words"})),
        ("residual", ("residual", {})),
        ("residual:models/a,b=c:d.zip", ("residual", {"path": "models/a,b=c:d.zip"})),
        ("rllib:runs/a,b=c:d/checkpoint", ("rllib", {"path": "runs/a,b=c:d/checkpoint"})),
    ],
)  # fmt: skip
def test_parse_policy_spec(spec: str, expected: tuple) -> None:
    assert parse_policy_spec(spec) == expected
    _, options = parse_policy_spec(spec)
    for key, value in options.items():
        assert type(value) is type(expected[1][key])  # 0 stays an int, true a bool


@pytest.mark.parametrize(
    ("spec", "part"),
    [
        ("orca:", "no options"),
        (":margin=1", "no policy name"),
        ("orca:margin", "'margin'"),
        ("orca:=0.1", "'=0.1'"),
        ("orca:margin=", "'margin='"),
        ("orca:margin=0.1,", "part ''"),
        ("orca:margin=0.1,,literal=true", "part ''"),
        ("orca:margin=0.1,margin=0.2", "given twice"),
        ("orca:bad key=1", "not an option name"),
    ],
)
def test_malformed_specs_name_the_spec_and_the_part(spec: str, part: str) -> None:
    for call in (parse_policy_spec, make_policy):
        with pytest.raises(ValueError, match=re.escape(part)) as err:
            call(spec)
        assert repr(spec) in str(err.value)


def test_spec_options_reach_the_constructor() -> None:
    orca = make_policy("orca:margin=0.05,perturbation=0")
    assert isinstance(orca, OrcaPolicy) and orca.margin == 0.05 and orca.perturbation == 0.0
    assert make_policy("orca_kf:literal=true").literal
    assert not make_policy("orca_kf:literal=False").literal
    cvkf = make_policy("orca_cvkf:margin_sigmas=0,margin=0.02")
    assert cvkf.margin_sigmas == 0.0 and cvkf.margin == 0.02
    assert make_policy("orca:margin=0.05", perturbation=0.0).perturbation == 0.0
    with pytest.raises(ValueError, match="'margin' given both"):
        make_policy("orca:margin=0.05", margin=0.1)
    with pytest.raises(ValueError, match=r"'orca:margin=-1'.*margin must be"):
        make_policy("orca:margin=-1")


def test_unknown_option_lists_the_accepted_ones() -> None:
    with pytest.raises(ValueError, match="'orca' has no option 'margn'") as err:
        make_policy("orca:margn=0.05")
    assert "'orca:margn=0.05'" in str(err.value)
    listed = str(err.value).partition("its options: ")[2].split(", ")
    assert {"perturbation", "margin"} <= set(listed)
    with pytest.raises(ValueError, match="'orca_kf' has no option 'literl'") as err:
        make_policy("orca_kf:literl=true")
    for name in ("literal", "process_var", "perturbation", "margin"):
        assert name in str(err.value)
    with pytest.raises(ValueError, match="'greedy' has no option 'margin'; it takes none"):
        make_policy("greedy:margin=0.1")
    with pytest.raises(ValueError, match=r"unknown policy 'orcaa'.*'orcaa:margin=1'"):
        make_policy("orcaa:margin=1")


def test_is_policy_name_takes_specs() -> None:
    assert is_policy_name("orca:margin=0.05") and is_policy_name("orca_kf:literal=true")
    assert is_policy_name("residual") and is_policy_name("residual:some/model")
    assert not is_policy_name("orcaa:margin=0.05") and not is_policy_name("orcaa")


def test_policy_class_does_not_build(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("policy_class built a policy")

    for name, cls in BUILTIN_POLICIES.items():
        monkeypatch.setattr(cls, "__init__", refuse)
        assert policy_class(name) is cls
        assert policy_class(f"{name}:anything=1") is cls  # options are not checked either
    pytest.importorskip("training.policy")
    from training.policy import ResidualPolicy

    monkeypatch.setattr(ResidualPolicy, "__init__", refuse)
    # No model is loaded: neither the shipped one nor a missing file.
    assert policy_class("residual") is ResidualPolicy
    assert policy_class("residual:/no/such/model.zip") is ResidualPolicy
    assert reads_true_state("orca_oracle") and not reads_true_state("orca:margin=0.1")
    assert not reads_true_state("residual:/no/such/model.zip")
    with pytest.raises(ValueError, match="unknown policy 'nope'"):
        policy_class("nope")


def test_options_and_with_policy_options() -> None:
    assert {"perturbation", "margin"} <= set(policy_options("orca") or ())
    assert policy_options("greedy") == []
    assert with_policy_options("orca", margin=0.1) == "orca:margin=0.1"
    assert with_policy_options("orca:perturbation=0,margin=0.5", margin=0.0) == (
        "orca:perturbation=0,margin=0.0"
    )
    assert with_policy_options("orca_kf:literal=true", margin=2) == "orca_kf:literal=true,margin=2"
    spec = "orca_cvkf:margin_sigmas=0.5,margin=0.02"
    assert format_policy_spec(*parse_policy_spec(spec)) == spec
    assert format_policy_spec("residual", {"path": "a/b"}) == "residual:a/b"
    assert format_policy_spec("rllib", {"path": "a/b"}) == "rllib:a/b"
    with pytest.raises(ValueError, match="'greedy' has no option 'margin'"):
        with_policy_options("greedy", margin=0.1)
    with pytest.raises(ValueError, match="'residual' takes no option 'margin'"):
        with_policy_options("residual:some/model", margin=0.1)
    with pytest.raises(ValueError, match="'rllib' takes no option 'margin'"):
        with_policy_options("rllib:some/checkpoint", margin=0.1)
    with pytest.raises(ValueError, match="'rllib' takes no options in a spec"):
        format_policy_spec("rllib", {"path": "a", "margin": 1})
    with pytest.raises(ValueError, match="cannot be written"):
        format_policy_spec("orca", {"margin": "a,b"})
