"""A 2-D lidar on every robot: B beams over a field of view, with range noise and a max range.

The sensor sits at the robot's true centre (its pose is what it is; the noise is on the
ranges). What a beam meets and the beam layout: :mod:`orca_env.core.lidar`. The reading of a
beam that met something is its true range plus zero-mean Gaussian noise of standard deviation
``noise`` (m), clipped to [0, ``max_range``]; a beam that meets nothing within ``max_range``
reads exactly ``max_range`` (no return). Every step draws one standard normal from the
episode's generator for each beam that met something (robot by robot, beam by beam); none
when ``noise`` is 0.

Where the field of view points (:func:`lidar_headings`) is one separate choice: a robot model
with a heading (the scene's ``dynamics`` not in :data:`HEADINGLESS_DYNAMICS`, e.g. the
unicycle) points it along that heading; a holonomic robot has none, so its lidar points along
the direction it last moved (its true velocity), keeping the last direction while it stands
still, and at reset along the direction to its first target (the world's initial heading).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orca_env.core.lidar import add_range_noise, beam_offsets, cast_beams, follow_velocity
from orca_env.core.obstacles import PreparedObstacles

HEADINGLESS_DYNAMICS = ("holonomic", "holonomic_accel")
"""Robot models without a heading of their own: their lidar follows the velocity direction."""
MAX_BEAMS = 100_000
"""The most beams a lidar may have (``lidar_beams``)."""


def _number(name: str, value: Any, unit: str) -> float:
    """``value`` as a float; ValueError naming the option ``name`` unless a real number."""
    real = (int, float, np.integer, np.floating)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, real):
        raise ValueError(f"{name} must be a number ({unit}), got {value!r}")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must be a number ({unit}), got NaN")
    return value


@dataclass(frozen=True)
class LidarSpec:
    """A lidar's settings, validated (ValueError naming the option).

    Attributes:
        beams: B, an int from 1 to :data:`MAX_BEAMS` (``lidar_beams``).
        max_range: m, finite and > 0 (``lidar_range``).
        fov: rad, in (0, 2 pi] (``lidar_fov``).
        noise: m, the standard deviation of the range noise, finite and >= 0 (``lidar_noise``).
    """

    beams: int = 64
    max_range: float = 5.0
    fov: float = 2.0 * math.pi
    noise: float = 0.01

    def __post_init__(self) -> None:
        beams = self.beams
        if isinstance(beams, (bool, np.bool_)) or not isinstance(beams, (int, np.integer)):
            raise ValueError(f"lidar_beams must be an int from 1 to {MAX_BEAMS:,}, got {beams!r}")
        if not 1 <= beams <= MAX_BEAMS:
            raise ValueError(f"lidar_beams must be an int from 1 to {MAX_BEAMS:,}, got {beams}")
        max_range = _number("lidar_range", self.max_range, "m")
        if not (math.isfinite(max_range) and max_range > 0.0):
            raise ValueError(f"lidar_range must be finite and > 0 (m), got {max_range}")
        fov = _number("lidar_fov", self.fov, "rad")
        if not 0.0 < fov <= 2.0 * math.pi:
            raise ValueError(f"lidar_fov must be in (0, 2 pi] (rad), got {fov}")
        noise = _number("lidar_noise", self.noise, "m")
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"lidar_noise must be finite and >= 0 (m), got {noise}")
        object.__setattr__(self, "beams", int(beams))
        object.__setattr__(self, "max_range", max_range)
        object.__setattr__(self, "fov", fov)
        object.__setattr__(self, "noise", noise)


class Lidar:
    """The lidar of every robot of a scene: its beam layout and the static map it sees.

    Args:
        spec: the settings.
        obstacles: the world's prepared static obstacles (their tree is walked).
    """

    def __init__(self, spec: LidarSpec, obstacles: PreparedObstacles) -> None:
        self.spec = spec
        self.obstacles = obstacles
        self.offsets = beam_offsets(spec.beams, spec.fov)
        """(B,) rad, each beam's angle from the heading."""
        self._cos, self._sin = np.cos(self.offsets), np.sin(self.offsets)
        self._stack = np.empty(obstacles.tree_vertex.shape[0] + 1, dtype=np.int64)
        self._directions = np.empty((spec.beams, 2))

    def true_ranges(
        self,
        origins: NDArray[np.float64],
        headings: NDArray[np.float64],
        entity_positions: NDArray[np.float64],
        entity_radii: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(C, N, B) m, every beam's range without noise (``max_range`` where it meets
        nothing), and (C, N, 2) the (cos, sin) of each heading.

        Args:
            origins: (C, N, 2) m, the robots' true centres of C copies.
            headings: (C, N) rad, the centre of each field of view.
            entity_positions: (C, E, 2) m, robots first, then dynamic obstacles.
            entity_radii: (E,) m.
        """
        c, n = headings.shape
        out = np.empty((c, n, self.spec.beams))
        vectors = np.empty((c, n, 2))
        obst = self.obstacles
        cast_beams(
            np.ascontiguousarray(origins, dtype=np.float64),
            np.ascontiguousarray(headings, dtype=np.float64),
            np.ascontiguousarray(entity_positions, dtype=np.float64),
            np.ascontiguousarray(entity_radii, dtype=np.float64),
            self._cos,
            self._sin,
            self.spec.fov,
            self.spec.max_range,
            obst.points,
            obst.next_vertex,
            obst.tree_vertex,
            obst.tree_left,
            obst.tree_right,
            obst.tree_bounds,
            self._stack,
            self._directions,
            out,
            vectors,
        )
        return out, vectors

    def readings(
        self, true_ranges: NDArray[np.float64], generators: Sequence[np.random.Generator]
    ) -> NDArray[np.float64]:
        """Noisy readings (module docstring) of ``true_ranges`` (C, N, B) m, copy k's noise
        drawn from ``generators[k]`` (one standard normal per beam that met something, in
        robot then beam order; nothing when ``noise`` is 0); a new array."""
        spec = self.spec
        readings = true_ranges.copy()
        if spec.noise == 0.0:
            return readings
        hits = np.count_nonzero(readings < spec.max_range, axis=(1, 2)).tolist()
        for copy, rng, count in zip(readings, generators, hits, strict=True):
            add_range_noise(copy, rng.standard_normal(count), spec.noise, spec.max_range)
        return readings


def follows_velocity(dynamics: str) -> bool:
    """Whether a lidar on a robot of this ``dynamics`` points along its velocity (no heading)."""
    return dynamics in HEADINGLESS_DYNAMICS


def lidar_headings(
    dynamics: str,
    world_headings: NDArray[np.float64],
    velocities: NDArray[np.float64],
    motion_headings: NDArray[np.float64],
) -> NDArray[np.float64]:
    """(...,) rad, where each robot's field of view points this step (module docstring).

    With a heading model this is ``world_headings``; without one, ``motion_headings`` (the
    caller's (...,) state) is first turned in place to the direction of each nonzero (..., 2)
    ``velocities`` and returned.
    """
    if not follows_velocity(dynamics):
        return world_headings
    follow_velocity(velocities.reshape(-1, 2), motion_headings.reshape(-1))
    return motion_headings
