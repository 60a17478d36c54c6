"""Your own policy, by reference or as an object: what ``bench --policies`` and
:func:`orca_env.evaluate` accept besides the registered names.

A **reference** names a Python object without registering it:

* ``my_package.my_module:MyPolicy`` (an importable module, then the object's name), or
* ``path/to/file.py:make_policy`` (a file, loaded once per process as a module of its own),

optionally followed by the options of the spec grammar, ``my_module:MyPolicy:margin=0.1,k=3``
(the object's keyword arguments). What the object may be (:func:`as_policy`):

* a **policy class** (with ``reset(context, seed)`` and ``act(observations, infos)``, the
  :class:`orca_env.env.policy.Policy` protocol): built with the options, a new one per episode;
* a **factory**, a callable without required positional arguments that returns a policy or
  one of the functions below: called with the options;
* a **plain function** of one positional argument: ``(measurement) -> velocity``, called for
  every acting robot with its :class:`orca_env.env.observations.Measurement` (``infos[agent]
  ["measurement"]``), returning its (2,) command in m/s; or, when its argument is named
  ``observations`` or ``obs``, ``(observations) -> actions``, called once a step with the dict
  of observations and returning the dict of (2,) commands. The options are passed to it as
  keyword arguments on every call.

A reference runs its module's code when it is loaded, in every worker process too: reference
only code you trust. A plain function acts as a fair entry (it sees what the robots measure);
a class or factory says what it reads with ``needs_true_state``.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext

OBSERVATION_ARGUMENTS = ("observations", "obs")
"""Argument names that make a plain function the ``(observations) -> actions`` form."""


def split_reference(spec: str) -> tuple[str, str, str] | None:
    """``(module or file, attribute, options text)`` when ``spec`` is a reference (module
    docstring), else None. ``options text`` is what follows a second colon ('' if none)."""
    where, colon, rest = spec.partition(":")
    if not colon or not where:
        return None
    attribute, _, options = rest.partition(":")
    if not all(part.isidentifier() for part in attribute.split(".")):
        return None
    if where.endswith(".py"):
        return where, attribute, options
    if all(part.isidentifier() for part in where.split(".")):
        return where, attribute, options
    return None


@functools.cache
def _load_file(path: str) -> Any:
    """The module of the Python file ``path`` (resolved), executed once per process."""
    file = Path(path).resolve()
    if not file.is_file():
        raise ValueError(f"policy file {path!r}: not found (from {Path.cwd()})")
    name = "orca_env_user_" + hashlib.sha256(str(file).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise ValueError(f"policy file {path!r}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # so that pickle and dataclasses can find its classes
    try:
        spec.loader.exec_module(module)
    except Exception:
        del sys.modules[name]
        raise
    return module


def load_reference(where: str, attribute: str) -> Any:
    """The object ``attribute`` (dotted names allowed) of the module or file ``where``.

    Raises:
        ValueError: no such file, module or attribute (the message names it).
    """
    if where.endswith(".py"):
        module = _load_file(where)
    else:
        try:
            module = importlib.import_module(where)
        except ModuleNotFoundError as err:
            raise ValueError(
                f"policy reference {where}:{attribute}: no module {where!r} ({err}); give an "
                "importable module or a path/to/file.py"
            ) from None
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ValueError(f"policy reference {where}:{attribute}: {where} has no {attribute!r}")
        target = getattr(target, part)
    return target


def is_policy_object(value: Any) -> bool:
    """Whether ``value`` has the policy interface (``reset`` and ``act``)."""
    return callable(getattr(value, "reset", None)) and callable(getattr(value, "act", None))


def _required_positional(target: Callable[..., Any]) -> list[inspect.Parameter]:
    try:
        parameters = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return []
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return [p for p in parameters if p.kind in kinds and p.default is inspect.Parameter.empty]


def as_policy(target: Any, label: str, options: dict[str, Any] | None = None) -> Any:
    """A policy object from what a user passes (module docstring): a policy object (returned
    as is), a policy class or factory (called with ``options``), or a plain function (wrapped
    in a :class:`FunctionPolicy`). ``label`` names it in messages and rows.

    Raises:
        TypeError: ``target`` is none of these, or a factory that gives none of them.
        ValueError: options for a policy object (it is already built).
    """
    options = dict(options or {})
    if is_policy_object(target) and not inspect.isclass(target):
        if options:
            raise ValueError(f"policy {label}: an object takes no options, got {sorted(options)}")
        return _with_flags(target, label)
    if inspect.isclass(target):
        if not is_policy_object(target):
            raise TypeError(
                f"policy {label}: class {target.__name__} has no reset() and act() methods "
                "(orca_env.env.policy.Policy)"
            )
        return _with_flags(target(**options), label)
    if not callable(target):
        raise TypeError(f"policy {label}: {type(target).__name__} is not a policy or callable")
    required = _required_positional(target)
    if len(required) == 1:
        _check_function_options(target, label, required[0].name, options)
        return FunctionPolicy(target, label, options)
    if required:
        raise TypeError(
            f"policy {label}: a function policy takes one argument (a measurement, or the "
            f"observations), {target.__name__} takes {len(required)}"
        )
    made = target(**options)
    if is_policy_object(made):
        return _with_flags(made, label)
    if callable(made) and len(_required_positional(made)) == 1:
        return FunctionPolicy(made, label)
    raise TypeError(
        f"policy {label}: the factory gave a {type(made).__name__}, not a policy or a function "
        "of one argument"
    )


def is_plain_function(target: Any) -> bool:
    """Whether ``target`` is a plain function policy (a callable, not a class or policy
    object, with exactly one required positional argument)."""
    if inspect.isclass(target) or is_policy_object(target) or not callable(target):
        return False
    return len(_required_positional(target)) == 1


def _check_function_options(
    target: Callable[..., Any], label: str, argument: str, options: dict[str, Any]
) -> None:
    """ValueError for an option the function takes no keyword for (its input excepted)."""
    try:
        parameters = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        return
    keyword = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    accepted = [p.name for p in parameters if p.kind in keyword and p.name != argument]
    for key in options:
        if key not in accepted:
            takes = f"its options: {', '.join(accepted)}" if accepted else "it takes none"
            raise ValueError(f"policy {label}: the function has no option {key!r}; {takes}")


def _with_flags(policy: Any, label: str) -> Any:
    """``policy`` with the protocol's class flags where its class has none: ``name`` (the
    label) and ``needs_true_state`` (False: it is handed measurements only)."""
    for flag, default in (("name", label), ("needs_true_state", False)):
        if not hasattr(policy, flag):
            setattr(policy, flag, default)
    return policy


class FunctionPolicy:
    """A plain function as a policy (module docstring): ``(measurement) -> velocity`` per
    robot, or ``(observations) -> actions`` per step when its argument is named
    ``observations`` or ``obs``."""

    name: ClassVar[str] = "function"
    needs_true_state: ClassVar[bool] = False

    def __init__(
        self, function: Callable[..., Any], label: str, options: dict[str, Any] | None = None
    ) -> None:
        self.function = functools.partial(function, **(options or {}))
        self.label = label
        (argument,) = _required_positional(function)
        self.per_step = argument.name in OBSERVATION_ARGUMENTS

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Nothing to clear: a plain function keeps no state the environment knows of."""

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        if self.per_step:
            actions = self.function(observations)
            if not isinstance(actions, dict):
                raise TypeError(
                    f"policy {self.label}: (observations) -> actions must return a dict of "
                    f"agent -> velocity, got {type(actions).__name__}"
                )
            return {a: np.asarray(v, dtype=np.float64) for a, v in actions.items()}
        out = {}
        for agent in observations:
            measurement = infos.get(agent, {}).get("measurement")
            if measurement is None:
                raise ValueError(
                    f"policy {self.label}: infos[{agent!r}] has no 'measurement' (the env's "
                    "default info_format)"
                )
            out[agent] = np.asarray(self.function(measurement), dtype=np.float64)
        return out
