"""Trajectory figures with matplotlib (headless, Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike


def plot_trajectories(
    trajectory: ArrayLike,
    path: str | Path,
    *,
    obstacles: Sequence[ArrayLike] = (),
    goals: ArrayLike | None = None,
    radius: float | None = None,
    title: str = "",
) -> Path:
    """Draw every agent's path (T, N, 2) with its start, end disc and goal; save to ``path``.

    Returns the path written. The figure format follows the file suffix (png, pdf, svg).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Polygon

    traj = np.asarray(trajectory, dtype=float)
    n = traj.shape[1]
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=120)
    colours = plt.get_cmap("hsv")(np.linspace(0.0, 1.0, n, endpoint=False))
    segments = np.transpose(traj, (1, 0, 2))
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=0.7, alpha=0.8))
    for poly in obstacles:
        ax.add_patch(Polygon(np.asarray(poly), closed=True, facecolor="0.55", edgecolor="0.2"))
    ax.scatter(traj[0, :, 0], traj[0, :, 1], s=6, c=colours, marker="o", label="start")
    if radius is not None:
        for i in range(n):
            ax.add_patch(Circle(traj[-1, i], radius, fill=False, edgecolor=colours[i], lw=0.6))
    if goals is not None:
        g = np.asarray(goals, dtype=float)
        ax.scatter(g[:, 0], g[:, 1], s=10, c=colours, marker="x", label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
