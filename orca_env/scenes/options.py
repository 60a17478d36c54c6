"""The options a scene takes when it is loaded: one table, read by everything that offers them.

:func:`orca_env.scenes.load_scene`, ``parallel_env(scene, **options)``, the bench and the
``orca-env`` command-line flags all take their scene options from :data:`SCENE_OPTION_TABLE`.
Adding an option is one row here; an option named like a field of
:class:`~orca_env.scenes.spec.Scene` replaces that field, any other needs the loader's lines
that apply it (as ``num_robots``, ``obstacle_speed`` and ``time_step`` have).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, get_args

import numpy as np

from orca_env.core.constants import MAX_RADIUS, MAX_SPEED, TIME_RANGE
from orca_env.scenes.spec import ActionMode, DynamicsKind, FinishedKind

MAX_ROBOTS = 10_000
"""The most robots a scene may have (file fields and the ``num_robots`` option)."""
MAX_CYCLES = 10_000_000
"""The most steps an episode may last (``max_cycles``, given or rescaled by ``time_step``)."""
MAX_CLEARANCE = 1e3
"""m: the largest ``clearance`` option."""
MAX_NOISE = 1e3
"""m: the largest position-noise standard deviation (``noise_std``, file field and option): far
beyond any scene's size, and small enough that measured positions stay inside the solver's
coordinate range (``MAX_COORDINATE``, 1e7 m)."""


@dataclass(frozen=True)
class SceneOption:
    """One scene option: its keyword, its command-line flag, its type and its valid values.

    Attributes:
        name: the keyword of ``load_scene`` and ``parallel_env``, e.g. ``"noise_std"``.
        flag: the ``orca-env`` flag, e.g. ``"--noise"``.
        kind: ``int``, ``float`` or ``str`` (a string option has ``choices``).
        help: what it sets, with its unit.
        low: the lower bound of a number (None: unbounded).
        low_inclusive: whether ``low`` itself is valid.
        high: the upper bound of a number, inclusive (None: unbounded).
        allow_inf: a float may be ``inf`` (NaN never is).
        choices: the valid strings of a ``str`` option.
    """

    name: str
    flag: str
    kind: type
    help: str
    low: float | None = None
    low_inclusive: bool = True
    high: float | None = None
    allow_inf: bool = False
    choices: tuple[str, ...] = ()

    def bounds(self) -> str:
        """The valid values in words, e.g. ``> 0`` or ``from 1 to 10,000``."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind is int and self.low is not None and self.high is not None:
            return f"from {self.low:g} to {self.high:,.0f}"
        low = "" if self.low is None else f"{'>=' if self.low_inclusive else '>'} {self.low:g}"
        high = "" if self.high is None else f"<= {self.high:g}"
        return " and ".join(b for b in (low, high) if b) + (" or inf" if self.allow_inf else "")

    def check(self, value: Any) -> Any:
        """``value`` as the option's type (a Python int, float or str); ValueError with the
        reason (``must be ...``) when it is not a valid value."""
        if self.choices:
            if value not in self.choices:
                raise ValueError(f"must be one of {', '.join(self.choices)}")
            return str(value)
        if self.kind is int:
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError("must be a positive integer")
            if self.low is not None and value < self.low:
                raise ValueError("must be a positive integer")
            if self.high is not None and value > self.high:
                raise ValueError(f"must be <= {self.high:,.0f} (the maximum)")
            return int(value)
        if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)
        ):
            raise ValueError("must be a number")
        if math.isnan(value) or (math.isinf(value) and not self.allow_inf):
            raise ValueError("must be finite")
        if self.low is not None and (value < self.low if self.low_inclusive else value <= self.low):
            raise ValueError(f"must be {'>=' if self.low_inclusive else '>'} {self.low:g}")
        if self.high is not None and value > self.high:
            raise ValueError(f"must be <= {self.high:g}")
        return float(value)


SCENE_OPTION_TABLE: tuple[SceneOption, ...] = (
    SceneOption(
        "num_robots", "--num-robots", int,
        "robot count of a generated layout (circle, groups, random); a fixed layout takes "
        "only its own count", low=1, high=MAX_ROBOTS,
    ),
    SceneOption(
        "clearance", "--clearance", float,
        "free gap between a drawn robot disc and every static obstacle, dynamic obstacle start "
        "and other drawn disc, m (random layouts; replaces robots.min_gap)", low=0.0,
        high=MAX_CLEARANCE,
    ),
    SceneOption(
        "noise_std", "--noise", float,
        "position measurement noise, standard deviation per axis, m (0.01: 1 cm^2)", low=0.0,
        high=MAX_NOISE,
    ),
    SceneOption(
        "sensing_range", "--sensing-range", float,
        "measurement range, m (inf: everything)", low=0.0, low_inclusive=False, allow_inf=True,
    ),
    SceneOption(
        "sensing_neighbors", "--sensing-neighbors", int,
        "bounded measurement: each robot measures only the K nearest other entities in range "
        "(unset: every entity, the dense measurement)", low=1,
    ),
    SceneOption(
        "dynamics", "--dynamics", str, "the robots' motion model",
        choices=get_args(DynamicsKind),
    ),
    SceneOption(
        "axle_length", "--axle-length", float,
        "distance between the wheels of differential_drive, m (unset: the robot's diameter)",
        low=0.0, low_inclusive=False, high=MAX_RADIUS,
    ),
    SceneOption(
        "action_mode", "--action-mode", str,
        "what an action is: velocity (desired velocity, m/s; default) or wheels (left and "
        "right wheel speeds, m/s; differential_drive only)", choices=get_args(ActionMode),
    ),
    SceneOption(
        "obstacle_speed", "--obstacle-speed", float,
        "max speed of every dynamic obstacle, m/s (a bounce obstacle's initial velocity is "
        "rescaled to it)", low=0.0, low_inclusive=False, high=MAX_SPEED,
    ),
    SceneOption(
        "time_step", "--time-step", float,
        "simulation step, s; unless max_cycles is given too, the step budget is rescaled so "
        "that the episode keeps its duration", low=0.0, low_inclusive=False, high=TIME_RANGE[1],
    ),
    SceneOption(
        "max_cycles", "--max-cycles", int, "steps before truncation", low=1, high=MAX_CYCLES,
    ),
    SceneOption(
        "finished_robots", "--finished-robots", str,
        "what a robot does once done: parked (default), cooperative (the old behaviour), "
        "rvo2 (keeps avoiding)", choices=get_args(FinishedKind),
    ),
)  # fmt: skip
"""Every scene option, in the order the command line lists them."""

SCENE_OPTIONS: tuple[str, ...] = tuple(o.name for o in SCENE_OPTION_TABLE)
"""The names of the scene options (the keyword arguments of :func:`load_scene`)."""

SCENE_OPTION_BY_NAME: dict[str, SceneOption] = {o.name: o for o in SCENE_OPTION_TABLE}


def check_scene_options(label: str, options: dict[str, Any]) -> dict[str, Any]:
    """The given options (None values dropped), each checked and converted.

    Raises:
        TypeError: an unknown option name (the message lists the valid ones).
        ValueError: an invalid value: ``{label}: option {name} must be ..., got {value!r}``.
    """
    unknown = sorted(set(options) - set(SCENE_OPTIONS))
    if unknown:
        raise TypeError(
            f"{label}: unknown scene option {unknown[0]!r}; "
            f"scene options: {', '.join(SCENE_OPTIONS)}"
        )
    checked = {}
    for name, value in options.items():
        if value is None:
            continue
        try:
            checked[name] = SCENE_OPTION_BY_NAME[name].check(value)
        except ValueError as err:
            raise ValueError(f"{label}: option {name} {err}, got {value!r}") from None
    return checked
