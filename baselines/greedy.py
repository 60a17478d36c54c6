"""``greedy``: the task's preferred velocity, no avoidance at all (the lower bound).

Each robot commands ``measurement.pref_velocity`` (m/s, computed by the task from its measured
position), scaled onto the max-speed disc. It avoids nothing and does nothing about symmetric
deadlocks (it cannot deadlock: it never reacts to anyone).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from baselines.helpers import clip_speed, measurements_of


class GreedyPolicy:
    """The preferred velocity as the command; see the module docstring."""

    name: ClassVar[str] = "greedy"
    needs_true_state: ClassVar[bool] = False

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        """Nothing to clear; ``seed`` is unused (the policy is deterministic)."""
        self.context = context

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        """``pref_velocity`` (2,) m/s per agent in ``observations``."""
        return {
            agent: clip_speed(np.array(m.pref_velocity, dtype=np.float64), float(m.max_speed))
            for agent, m in measurements_of(observations, infos)
        }
