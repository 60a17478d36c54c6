"""Symmetry breaking for the ORCA family: a small random turn of the preferred velocity.

Perfectly symmetric states deadlock ORCA (docs/design.md, symmetric deadlock: 12 robots
swapping on a circle form a touching ring that never opens, in RVO2 too), and breaking that is
the policy's business, not the solver's. Every ORCA-family policy turns each robot's preferred
velocity by an angle drawn uniformly from ``[-max_angle, max_angle]``, independently per robot
and per step, from a generator seeded in ``reset``. The default ``PERTURBATION_ANGLE`` =
0.05 rad (2.9 degrees) moves a 0.94 m/s preference by at most 0.047 m/s sideways and shortens
its component toward the target by at most 0.12 %; it is far above the float rounding that lets
exact symmetry survive, and well below the task's own steering (the orbit ring is 0.8 m). It is
a preventive nudge: docs/design.md reports that nudges of up to 0.3 m/s did not free a ring once
it had formed, and a stuck run is a result to report, not to hide.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

PERTURBATION_ANGLE = 0.05
"""rad: largest turn of a preferred velocity (0.047 m/s sideways at 0.94 m/s)."""


def draw_angles(rng: np.random.Generator, num_robots: int, max_angle: float) -> NDArray[np.float64]:
    """(N,) angles in rad, uniform in ``[-max_angle, max_angle]``; zeros when max_angle is 0.

    Always draws N numbers when ``max_angle > 0``, whichever robots act, so the stream (and the
    result) does not depend on which robots have finished.
    """
    if max_angle <= 0.0:
        return np.zeros(num_robots)
    return rng.uniform(-max_angle, max_angle, num_robots)


def rotate(vectors: NDArray[np.float64], angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 2) vectors turned counter-clockwise by (...,) angles (rad); a new array."""
    c, s = np.cos(angles), np.sin(angles)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)
