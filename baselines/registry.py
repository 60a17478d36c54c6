"""Policies by name: the built-in ones and those other packages register.

A policy is named by a SPEC: ``NAME`` or ``NAME:key=value[,key=value...]``, e.g. ``orca``,
``orca:margin=0.05``, ``orca_kf:literal=true`` or ``orca_cvkf:margin_sigmas=0,margin=0.02``.
The options are keyword arguments of the policy's constructor (:func:`parse_policy_spec`:
``true`` / ``false`` become bools, then ints, floats, else the string); one the constructor
does not take is an error that lists the ones it does. Every place that takes a policy name
(:func:`make_policy`, the bench, the ``orca-env`` commands) takes a spec.

Your own policy needs no registration: a spec can be a reference, ``my_module:MyPolicy`` or
``path/to/file.py:make_policy`` (with options after a second colon,
``my_module:MyPolicy:margin=0.1``), to a policy class, a factory or a plain function
(:mod:`baselines.user`); :func:`orca_env.evaluate` also takes the object itself.

A package adds a policy through the entry-point group ``orca_env.policies``, e.g. in its
``pyproject.toml``::

    [project.entry-points."orca_env.policies"]
    my_policy = "my_package.policies:MyPolicy"

The entry point loads a Policy class (called with the keyword arguments of
:func:`make_policy` and the spec's options) or a factory returning a Policy. A built-in name
cannot be overridden: the built-in wins.

The project's own learned policies are registered that way too, in its ``pyproject.toml``:
``residual = "training.policy:ResidualPolicy"`` (the ``[train]`` extra): ``residual`` is the
model the project ships, ``residual:PATH`` a saved model; ``rllib =
"training.rllib_policy:RLlibPolicy"`` (the ``[ray]`` extra): ``rllib:PATH`` an RLlib checkpoint
(loading either runs pickle, so only trusted files). These are the policies of
:data:`PATH_POLICIES`: everything after the colon is the path (their option ``path``), and they
take no other options. They are not among :func:`policy_names`, the policies of a run over
"every policy", since they need their extra and a model file.
"""

from __future__ import annotations

import inspect
import numbers
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from baselines.apf import PotentialFieldPolicy
from baselines.base import Policy
from baselines.greedy import GreedyPolicy
from baselines.oracle import OrcaOraclePolicy
from baselines.orca import OrcaPolicy
from baselines.orca_cvkf import OrcaCVKalmanPolicy
from baselines.orca_kf import OrcaKalmanPolicy
from baselines.user import as_policy, is_plain_function, load_reference, split_reference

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


_OBJECTS: dict[str, Any] = {}
"""Policies passed as Python objects (:func:`register_object`), by label, in this process."""


def register_object(label: str, target: Any) -> str:
    """Make ``target`` (a policy object, class, factory or plain function,
    :func:`baselines.user.as_policy`) the policy of spec ``label`` in this process (and in
    worker processes forked from it); returns ``label``.

    Raises:
        ValueError: ``label`` is not a plain name, or names a built-in or registered policy.
    """
    if not label.isidentifier():
        raise ValueError(f"policy label {label!r} must be a name (letters, digits, _)")
    if _is_named_policy(label):
        raise ValueError(f"policy label {label!r} is a registered policy's name: choose another")
    _OBJECTS[label] = target
    return label


def _registered() -> dict[str, EntryPoint]:
    """Entry points of the group, by name (the first one found wins a duplicate name)."""
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep)
    return found


RESIDUAL = "residual"
"""Name of the learned residual family: ``residual`` or ``residual:PATH``."""

PATH_POLICIES: dict[str, str] = {RESIDUAL: "[train]", "rllib": "[ray]"}
"""name -> the extra it needs, of the policies whose spec is ``NAME:PATH`` (everything after
the colon is a model path, the option ``path``): the learned ones, registered by the
project's entry points and left out of :func:`policy_names`."""


def policy_names() -> list[str]:
    """Built-in names (in their fixed order), then registered ones, sorted: the policies of a
    run over every policy. The policies of :data:`PATH_POLICIES` are left out (they need an
    extra and a model); they are found by name like any registered policy."""
    extra = sorted(set(_registered()) - set(BUILTIN_POLICIES) - set(PATH_POLICIES))
    return [*BUILTIN_POLICIES, *extra]


SPEC_FORM = "NAME or NAME:key=value[,key=value...]"
"""The form of a policy spec, for messages."""


def is_residual(name: str) -> bool:
    """Whether ``name`` names a learned residual (``residual`` or ``residual:PATH``)."""
    return name == RESIDUAL or name.startswith(RESIDUAL + ":")


def takes_path(spec: str) -> bool:
    """Whether ``spec`` names a policy of :data:`PATH_POLICIES` (``NAME`` or ``NAME:PATH``)."""
    return spec.partition(":")[0] in PATH_POLICIES


def _parse_value(text: str) -> Any:
    """``true`` / ``false`` (any case) -> bool, then int, then float, else the string."""
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_policy_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``(NAME, options)`` of a spec ``NAME`` or ``NAME:key=value[,key=value...]``.

    Values: ``true`` / ``false`` (any case) -> bool, else an int, else a float, else the
    string (spaces around keys and values are dropped). For a policy of :data:`PATH_POLICIES`
    everything after the colon is a model path: ``residual:PATH`` -> ``("residual", {"path":
    "PATH"})``, ``rllib:PATH`` -> ``("rllib", {"path": "PATH"})``. Whether
    NAME is a known policy is not checked here.

    Raises:
        ValueError: no name, an empty option list, a part that is not ``key=value``, an empty
            key or value, or a key given twice (the message names the spec and the part).
    """
    name, colon, rest = spec.partition(":")
    if not name:
        raise ValueError(f"policy spec {spec!r}: no policy name (the form is {SPEC_FORM})")
    if name in PATH_POLICIES:
        return name, ({"path": rest} if rest else {})
    if not colon:
        return name, {}
    reference = _reference(spec)
    if reference is not None:
        where, attribute, text = reference
        return f"{where}:{attribute}", (_parse_options(spec, text) if text else {})
    return name, _parse_options(spec, rest)


def _reference(spec: str) -> tuple[str, str, str] | None:
    """:func:`baselines.user.split_reference` of ``spec`` unless its NAME is a built-in or a
    registered policy (a name wins over a module of the same name)."""
    name = spec.partition(":")[0]
    if name in _OBJECTS or _is_named_policy(name):
        return None
    return split_reference(spec)


def _is_named_policy(name: str) -> bool:
    """Whether ``name`` is a built-in policy, a model-path policy or a registered entry point."""
    return name in BUILTIN_POLICIES or name in PATH_POLICIES or name in _registered()


def _parse_options(spec: str, rest: str) -> dict[str, Any]:
    """The ``key=value[,...]`` options text ``rest`` of ``spec`` (see :func:`parse_policy_spec`)."""
    if not rest:
        raise ValueError(f"policy spec {spec!r}: no options after ':' (the form is {SPEC_FORM})")
    options: dict[str, Any] = {}
    for part in rest.split(","):
        key, equals, text = (s.strip() for s in part.partition("="))
        if not equals or not key or not text:
            raise ValueError(
                f"policy spec {spec!r}: part {part!r} is not key=value (the form is {SPEC_FORM})"
            )
        if not key.isidentifier():
            raise ValueError(f"policy spec {spec!r}: part {part!r}: {key!r} is not an option name")
        if key in options:
            raise ValueError(f"policy spec {spec!r}: part {part!r}: option {key!r} given twice")
        options[key] = _parse_value(text)
    return options


def _format_value(key: str, value: Any) -> str:
    """``value`` as a spec writes it, such that :func:`parse_policy_spec` reads it back."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if (
        isinstance(value, str)
        and value.strip() == value
        and not set(value) & {",", "=", ":"}
        and _parse_value(value) == value
    ):
        return value
    raise ValueError(f"option {key}={value!r} cannot be written in a policy spec")


def format_policy_spec(name: str, options: dict[str, Any] | None = None) -> str:
    """The spec of policy ``name`` with ``options``: the inverse of :func:`parse_policy_spec`.

    Raises:
        ValueError: a value a spec cannot hold (e.g. a string with ``,``), or an option other
            than ``path`` of a policy of :data:`PATH_POLICIES`.
    """
    options = dict(options or {})
    if name in PATH_POLICIES:
        if set(options) - {"path"}:
            raise ValueError(
                f"policy {name!r} takes no options in a spec (only {name}:PATH), got "
                f"{sorted(set(options) - {'path'})}"
            )
        return f"{name}:{options['path']}" if options.get("path") else name
    if not options:
        return name
    return name + ":" + ",".join(f"{k}={_format_value(k, v)}" for k, v in options.items())


def with_policy_options(spec: str, **options: Any) -> str:
    """``spec`` with ``options`` added (or replacing those it has), e.g.
    ``with_policy_options("orca:margin=0.1", margin=0.2) == "orca:margin=0.2"``.

    Raises:
        ValueError: an unknown policy, or an option its constructor does not take (the
            message lists those it does; a policy of :data:`PATH_POLICIES` takes none).
    """
    name, current = parse_policy_spec(spec)
    if name in PATH_POLICIES and options:
        raise ValueError(
            f"policy spec {spec!r}: {name!r} takes no option {sorted(options)[0]!r} "
            f"(everything after '{name}:' is a model path)"
        )
    merged = {**current, **options}
    result = format_policy_spec(name, merged)
    _check_options(result, name, policy_class(spec), merged)
    return result


def is_policy_name(name: str) -> bool:
    """Whether ``make_policy(name)`` can find the policy: ``name`` is a spec whose NAME is
    known (a model file and the spec's options are checked by :func:`make_policy`)."""
    if takes_path(name) or _reference(name) is not None or name.partition(":")[0] in _OBJECTS:
        return True
    return name.partition(":")[0] in policy_names()


def _unknown(name: str, spec: str) -> ValueError:
    where = "" if spec == name else f" (in spec {spec!r})"
    return ValueError(
        f"unknown policy {name!r}{where}; valid policies: {policy_names()} "
        f"(and the trained models {', '.join(f'{n}:PATH' for n in PATH_POLICIES)})"
    )


def _entry_point(name: str, spec: str) -> EntryPoint:
    """The registered entry point of ``name``.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
        ImportError: a policy of :data:`PATH_POLICIES` when the distribution that registers
            it is not installed (the message names its extra).
    """
    registered = _registered()
    if name in registered:
        return registered[name]
    if name in PATH_POLICIES:
        extra = PATH_POLICIES[name]
        raise ImportError(
            f"policy {spec!r}: no entry point {name!r} in group {ENTRY_POINT_GROUP!r}; "
            f"install orca-env with its {extra} extra (pip install -e '.{extra}')"
        )
    raise _unknown(name, spec)


def policy_class(spec: str) -> Any:
    """What builds the policy of ``spec``, not called: the class of a built-in, or the loaded
    target of an entry point (a class or a factory; for ``residual[:PATH]``,
    ``training.policy.ResidualPolicy``, for ``rllib:PATH``, ``training.rllib_policy.RLlibPolicy``).
    Nothing is built and no model is loaded.

    Raises:
        ValueError: a malformed spec or an unknown name (the message lists the valid ones).
        ImportError: an entry point whose module cannot be imported.
    """
    name, _ = parse_policy_spec(spec)
    if name in BUILTIN_POLICIES:
        return BUILTIN_POLICIES[name]
    if name in _OBJECTS:
        return _OBJECTS[name]
    reference = _reference(spec)
    if reference is not None:
        return load_reference(reference[0], reference[1])
    return _entry_point(name, spec).load()


def _accepted_options(target: Any) -> list[str] | None:
    """The keyword arguments ``target`` takes, or None when it takes any (``**kwargs``) or its
    signature cannot be read."""
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):
        return None
    names = []
    for p in signature.parameters.values():
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            return None
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY):
            names.append(p.name)
    return names


def policy_options(spec: str) -> list[str] | None:
    """The option names the policy of ``spec`` takes (its constructor's keyword arguments),
    or None when it takes any; nothing is built."""
    return _accepted_options(policy_class(spec))


def _check_options(spec: str, name: str, target: Any, options: dict[str, Any]) -> None:
    accepted = _accepted_options(target)
    if accepted is None:
        return
    for key in options:
        if key not in accepted:
            takes = f"its options: {', '.join(accepted)}" if accepted else "it takes none"
            raise ValueError(f"policy spec {spec!r}: {name!r} has no option {key!r}; {takes}")


def reads_true_state(spec: str) -> bool:
    """The ``needs_true_state`` flag of the policy of ``spec``, read from its class without
    building it (only an entry-point factory, which has no such flag, is called)."""
    flag = getattr(policy_class(spec), "needs_true_state", None)
    if isinstance(flag, bool):
        return flag
    return bool(make_policy(spec).needs_true_state)


def _build(spec: str, target: Any, options: dict[str, Any], kwargs: dict[str, Any]) -> Any:
    """``target(**options, **kwargs)``; a ValueError names the spec when it has key=value
    options (a ``NAME:PATH``'s errors name the file themselves)."""
    try:
        return target(**options, **kwargs)
    except ValueError as err:
        if not options or takes_path(spec):
            raise
        raise ValueError(f"policy spec {spec!r}: {err}") from err


def make_policy(spec: str, **kwargs: Any) -> Policy:
    """A new policy of ``spec`` (``NAME`` or ``NAME:key=value[,...]``): the spec's options and
    ``kwargs`` go to its constructor as keyword arguments.

    ``residual:PATH`` loads the saved residual at PATH, ``residual`` the shipped one,
    ``rllib:PATH`` the RLlib checkpoint at PATH.

    Raises:
        ImportError: a policy whose extra is missing (``residual`` without ``[train]``,
            ``rllib`` without ``[ray]``).
        ValueError: a malformed spec, an unknown name (the message lists the valid ones), a
            spec option the constructor does not take (the message lists those it does), a
            value it rejects, or an option given both in the spec and in ``kwargs``.
        TypeError: an entry point that does not give a Policy.
    """
    name, options = parse_policy_spec(spec)
    both = sorted(options.keys() & kwargs.keys())
    if both:
        raise ValueError(
            f"policy spec {spec!r}: option {both[0]!r} given both in the spec and as a keyword"
        )
    if name in BUILTIN_POLICIES:
        cls = BUILTIN_POLICIES[name]
        _check_options(spec, name, cls, options)
        return _build(spec, cls, options, kwargs)
    if name in _OBJECTS:
        return as_policy(_OBJECTS[name], name, {**options, **kwargs})
    reference = _reference(spec)
    if reference is not None:
        target = load_reference(reference[0], reference[1])
        if not is_plain_function(target):  # as_policy checks a function's own options
            _check_options(spec, name, target, options)
        return as_policy(target, name, {**options, **kwargs})
    entry_point = _entry_point(name, spec)
    target = entry_point.load()
    if not callable(target):
        raise TypeError(f"entry point {name!r} ({entry_point.value}) is not callable")
    _check_options(spec, name, target, options)
    policy = _build(spec, target, options, kwargs)
    if not isinstance(policy, Policy):
        raise TypeError(
            f"entry point {name!r} ({entry_point.value}) gave {type(policy).__name__}, "
            "not a Policy (needs name, needs_true_state, reset, act)"
        )
    return policy
