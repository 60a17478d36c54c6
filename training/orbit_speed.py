"""How fast and how far out policies orbit (the completion-time finding of docs/training.md).

    python -m training.orbit_speed --scene scene3_erratic --policies orca_kf residual --episodes 3

For each policy and bench episode k of seed 0 (``episode_seed(0, k)``): the median distance from
the orbit centre and the median speed of the robots while they are inside 1.1 m of it, from the
true trajectory.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from baselines.registry import make_policy
from baselines.rollout import run_episode
from orca_env.bench import episode_seed
from orca_env.env.parallel import parallel_env

INSIDE = 1.1
"""m: the orbit region of scenes 1 and 3."""


def orbit_figures(policy: str, seed: int, scene: str = "scene3_erratic") -> tuple[float, float]:
    """(median radius m, median speed m/s) inside the orbit region, one episode of ``scene``
    (an ``approach_orbit_return`` scene; by default the one the shipped residual learned)."""
    env = parallel_env(scene)
    run_episode(env, make_policy(policy), seed=seed)
    trajectory = np.asarray(env.trajectory)  # (T + 1, N, 2)
    centre = np.asarray(env.scene.task.center)
    radius = np.linalg.norm(trajectory - centre, axis=2)
    speed = np.linalg.norm(np.diff(trajectory, axis=0), axis=2) / env.scene.time_step
    inside = radius < INSIDE
    return float(np.median(radius[inside])), float(np.median(speed[inside[1:]]))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.orbit_speed", description=__doc__)
    parser.add_argument("--scene", default="scene3_erratic", help="an orbiting scene")
    parser.add_argument("--policies", nargs="+", default=["orca_kf", "residual"])
    parser.add_argument("--episodes", type=int, default=3, help="bench episodes 0 .. N-1, seed 0")
    args = parser.parse_args(argv)
    for policy in args.policies:
        for k in range(args.episodes):
            radius, speed = orbit_figures(policy, episode_seed(0, k), args.scene)
            print(f"{policy:>10} episode {k}: median radius {radius:.3f} m, speed {speed:.3f} m/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
