"""A TOML table with typed, validated accessors: the generic half of the scene loader.

:class:`Table` wraps one parsed table (a ``dict``); every accessor checks the type and the
bounds of one field and fails with a ``ValueError`` that names the file and the dotted field,
e.g. ``scene1.toml: robots.radius must be > 0, got -0.1``. Nothing here knows about scenes.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Collection, Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orca_env.core.constants import MAX_COORDINATE

MISSING: Any = object()
"""The default of a required field: its absence is an error."""


def closest(word: str, candidates: Iterable[str], cutoff: float = 0.6) -> str | None:
    """The candidate closest to ``word`` (difflib's ratio >= ``cutoff``), or None."""
    hit = difflib.get_close_matches(word, list(candidates), n=1, cutoff=cutoff)
    return hit[0] if hit else None


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or an empty string."""
    hint = closest(word, candidates)
    return f" (did you mean {hint!r}?)" if hint else ""


def is_bool(value: Any) -> bool:
    """A Python or numpy boolean (which ``isinstance(value, int)`` would also accept)."""
    return isinstance(value, (bool, np.bool_))


def _all_numbers(value: Any) -> bool:
    if isinstance(value, list):
        return all(_all_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not is_bool(value)


_TOML_TYPES = {str: "string", bool: "boolean", int: "integer", float: "float", list: "array",
               dict: "table"}  # fmt: skip


def type_name(value: Any) -> str:
    """The TOML name of a parsed value's type (``string``, ``integer``, ``table``, ...)."""
    return _TOML_TYPES.get(type(value), type(value).__name__)


def describe(value: Any) -> str:
    """The type and a short repr of a value, for messages: ``string 'abc'``."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type_name(value)} {text}"


class Table:
    """One TOML table with typed, validated accessors; errors name ``label`` and the field."""

    def __init__(self, label: str, data: Any, path: str) -> None:
        self.label = label
        self.path = path
        if not isinstance(data, dict):
            raise ValueError(f"{label}: {path} must be a table, got {type_name(data)}")
        self.data: dict[str, Any] = data

    def name(self, key: str) -> str:
        """The dotted field name of ``key``."""
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, what: str) -> ValueError:
        """``<file>: <field> <what>``."""
        return ValueError(f"{self.label}: {self.name(key)} {what}")

    def reject_unknown(self, allowed: Collection[str]) -> None:
        """Fail on the first key outside ``allowed``, suggesting the closest allowed one."""
        for key in self.data:
            if key not in allowed:
                hint = closest(key, sorted(allowed), cutoff=0.6)
                tail = f"did you mean {hint!r}?" if hint else f"known: {', '.join(sorted(allowed))}"
                raise ValueError(f"{self.label}: unknown field {self.name(key)!r} ({tail})")

    def reject_unused(self, allowed: Collection[str], by: str) -> None:
        """Fail on a known key that ``by`` (e.g. ``layout 'grid'``) does not use."""
        for key in self.data:
            if key not in allowed:
                raise self.error(key, f"is not used by {by} (its fields: {', '.join(allowed)})")

    def has(self, key: str) -> bool:
        """Whether the field is given."""
        return key in self.data

    def raw(self, key: str, default: Any = MISSING) -> Any:
        """The value as parsed (no type check); ``default`` when absent (required: MISSING)."""
        if key in self.data:
            return self.data[key]
        if default is MISSING:
            raise ValueError(f"{self.label}: {self.name(key)} is required")
        return default

    def number(
        self,
        key: str,
        default: Any = MISSING,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        allow_inf: bool = False,
    ) -> float:
        """A float (TOML int or float, not a boolean), finite unless ``allow_inf``; without an
        upper bound (``lt``, ``le``) and unless ``allow_inf``, within +-``MAX_COORDINATE``
        (1e7, the solver's range of a coordinate), so that no product the world forms of it
        overflows."""
        value = self.raw(key, default)
        if key not in self.data:
            return float(value)
        if is_bool(value) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {describe(value)}")
        v = float(value)
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise self.error(key, f"must be finite, got {value!r}")
        for bound, ok, sign in (
            (gt, lambda b: v > b, ">"),
            (ge, lambda b: v >= b, ">="),
            (lt, lambda b: v < b, "<"),
            (le, lambda b: v <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                raise self.error(key, f"must be {sign} {bound:g}, got {value!r}")
        if lt is None and le is None and not allow_inf and abs(v) > MAX_COORDINATE:
            raise self.error(key, f"must be within +-{MAX_COORDINATE:g}, got {value!r}")
        return v

    def integer(
        self, key: str, default: Any = MISSING, *, ge: int | None = None, le: int | None = None
    ) -> int:
        """An integer (not a boolean, not a float), ``ge <= value <= le`` when given."""
        value = self.raw(key, default)
        if key not in self.data:
            return int(value)
        if is_bool(value) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {describe(value)}")
        if ge is not None and value < ge:
            raise self.error(key, f"must be >= {ge}, got {value!r}")
        if le is not None and value > le:
            raise self.error(key, f"must be <= {le:,} (the maximum), got {value!r}")
        return value

    def boolean(self, key: str, default: Any = MISSING) -> bool:
        """A TOML boolean (``true`` / ``false``)."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {describe(value)}")
        return value

    def string(
        self, key: str, default: Any = MISSING, *, choices: Iterable[str] | None = None
    ) -> str:
        """A string, one of ``choices`` when given."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {describe(value)}")
        if choices is not None:
            options = list(choices)
            if value not in options:
                maybe = did_you_mean(value, options)
                raise self.error(key, f"must be one of {', '.join(options)}, got {value!r}{maybe}")
        return value

    def array(self, key: str, default: Any = MISSING, *, what: str) -> NDArray[np.float64]:
        """A rectangular nested array of numbers (``what`` describes the expected shape)."""
        value = self.raw(key, default)
        if key not in self.data:
            return np.asarray(value, dtype=np.float64)
        if not isinstance(value, list) or not _all_numbers(value):
            raise self.error(key, f"must be {what} (numbers), got {describe(value)}")
        try:
            arr = np.array(value, dtype=np.float64)
        except ValueError:
            raise self.error(key, f"must be {what}; its rows have different lengths") from None
        if not np.isfinite(arr).all():
            raise self.error(key, "must contain finite numbers only")
        if arr.size and np.abs(arr).max() > MAX_COORDINATE:
            raise self.error(
                key,
                f"must hold numbers within +-{MAX_COORDINATE:g} m (the solver's range of a "
                f"coordinate), got {np.abs(arr).max():g}",
            )
        return arr

    def point(self, key: str, default: Any = MISSING) -> NDArray[np.float64]:
        """A (2,) array from ``[x, y]``."""
        arr = self.array(key, default, what="[x, y]")
        if arr.shape != (2,):
            raise self.error(key, f"must be [x, y] (2 numbers), got shape {arr.shape}")
        return arr

    def points(self, key: str, default: Any = MISSING, *, min_count: int = 1) -> NDArray:
        """A (K, 2) array from ``[[x, y], ...]`` with K >= ``min_count``."""
        arr = self.array(key, default, what="a list of [x, y] points")
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise self.error(key, f"must be a list of [x, y] points, got shape {arr.shape}")
        if arr.shape[0] < min_count:
            raise self.error(key, f"needs at least {min_count} points, got {arr.shape[0]}")
        return arr

    def area(self, key: str, default: Any = MISSING) -> NDArray[np.float64]:
        """A (4,) array ``[x_min, y_min, x_max, y_max]`` with positive width and height."""
        arr = self.array(key, default, what="[x_min, y_min, x_max, y_max]")
        if arr.shape != (4,):
            raise self.error(key, f"must be [x_min, y_min, x_max, y_max], got shape {arr.shape}")
        if not (arr[0] < arr[2] and arr[1] < arr[3]):
            raise self.error(key, f"needs x_min < x_max and y_min < y_max, got {arr.tolist()}")
        return arr

    def table(self, key: str) -> Table:
        """A required sub-table (``[key]``)."""
        if key not in self.data:
            raise ValueError(f"{self.label}: {self.name(key)} is required (a [{key}] table)")
        return Table(self.label, self.data[key], self.name(key))

    def optional_table(self, key: str) -> Table:
        """A sub-table (``[key]``); an empty one when absent, so every default applies."""
        return Table(self.label, self.data.get(key, {}), self.name(key))

    def tables(self, key: str) -> list[Table]:
        """An array of tables (``[[key]]``), empty when absent."""
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, f"must be an array of tables ([[{key}]]), got {describe(value)}")
        return [Table(self.label, v, f"{self.name(key)}[{k}]") for k, v in enumerate(value)]
