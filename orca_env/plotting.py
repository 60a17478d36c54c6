"""Trajectory figures with matplotlib, headless (an Agg canvas; the pyplot backend is untouched).

:func:`plot_trajectories` draws the robots' paths; :func:`plot_scene_trajectories` adds what the
paper's Figs. 5-6 also show: the dynamic obstacles' paths and the orbit ring.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

DYNAMIC_COLOUR = (0.85, 0.12, 0.12)
"""RGB of dynamic obstacles, in the figures and in the renderer."""
OBSTACLE_FACE, OBSTACLE_EDGE = "0.55", "0.2"
"""Grey levels of static polygons."""


def robot_colours(n: int) -> NDArray[np.float64]:
    """(n, 4) RGBA, one distinct colour per robot (the same in figures and frames)."""
    import matplotlib

    if n <= 10:
        return np.asarray(matplotlib.colormaps["tab10"](np.arange(n)), dtype=np.float64)
    if n <= 20:
        return np.asarray(matplotlib.colormaps["tab20"](np.arange(n)), dtype=np.float64)
    cmap = matplotlib.colormaps["hsv"]
    return np.asarray(cmap(np.linspace(0.0, 1.0, n, endpoint=False)), dtype=np.float64)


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
    return plot_scene_trajectories(
        trajectory, path, obstacles=obstacles, goals=goals, radius=radius, title=title
    )


def plot_scene_trajectories(
    trajectory: ArrayLike,
    path: str | Path,
    *,
    obstacles: Sequence[ArrayLike] = (),
    goals: ArrayLike | None = None,
    radius: float | ArrayLike | None = None,
    title: str = "",
    dynamic_trajectory: ArrayLike | None = None,
    dynamic_radii: ArrayLike | None = None,
    orbit: tuple[ArrayLike, float] | None = None,
) -> Path:
    """Like :func:`plot_trajectories`, plus moving obstacles and the orbit ring.

    Args:
        trajectory: (T, N, 2) robot positions, m.
        path: output file; the format follows the suffix (png, pdf, svg).
        obstacles: static polygons, each (K, 2), m.
        goals: (N, 2) goals, m, drawn as crosses.
        radius: m, robot radius (scalar or (N,)): discs at the final positions.
        title: figure title.
        dynamic_trajectory: (T', M, 2) dynamic obstacle positions, m: dashed red paths, with
            their discs at the final position when ``dynamic_radii`` (M,) m is given.
        orbit: ``(center (2,), ring radius m)``: a dotted circle.

    Returns the path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    traj = np.asarray(trajectory, dtype=float)
    if traj.ndim != 3 or traj.shape[2] != 2 or traj.shape[0] == 0:
        raise ValueError(f"trajectory must have shape (T>0, N, 2), got {traj.shape}")
    n = traj.shape[1]
    fig = Figure(figsize=(6.4, 6.4), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    colours = robot_colours(n)
    for poly in obstacles:
        ax.add_patch(
            Polygon(
                np.asarray(poly),
                closed=True,
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                zorder=1,
            )
        )
    if orbit is not None:
        centre, ring = orbit
        ax.add_patch(
            Circle(
                tuple(np.asarray(centre, dtype=float)),
                float(ring),
                fill=False,
                linestyle=":",
                edgecolor="0.4",
                lw=0.8,
                zorder=1,
            )
        )
    if dynamic_trajectory is not None:
        dyn = np.asarray(dynamic_trajectory, dtype=float)
        if dyn.ndim == 3 and dyn.shape[1] > 0 and dyn.shape[0] > 0:
            ax.add_collection(
                LineCollection(
                    # matplotlib's stubs say Sequence; it documents (lines, points, 2) arrays too
                    np.transpose(dyn, (1, 0, 2)),  # type: ignore[arg-type]
                    colors=DYNAMIC_COLOUR,
                    linewidths=0.8,
                    linestyles="--",
                    alpha=0.7,
                    zorder=2,
                    label="dynamic obstacle",
                )
            )
            if dynamic_radii is not None:
                radii = np.broadcast_to(np.asarray(dynamic_radii, dtype=float), dyn.shape[1])
                for p, r in zip(dyn[-1], radii, strict=True):
                    ax.add_patch(
                        Circle(
                            tuple(p),
                            float(r),
                            facecolor=DYNAMIC_COLOUR,
                            edgecolor="none",
                            alpha=0.6,
                            zorder=3,
                        )
                    )
    ax.add_collection(
        LineCollection(
            # matplotlib's stubs say Sequence; it documents (lines, points, 2) arrays too
            np.transpose(traj, (1, 0, 2)),  # type: ignore[arg-type]
            colors=colours,
            linewidths=0.8,
            alpha=0.85,
            zorder=4,
        )
    )
    ax.scatter(
        traj[0, :, 0], traj[0, :, 1], s=8, color=colours, marker="o", label="start", zorder=5
    )
    if radius is not None:
        radii = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
        for i in range(n):
            ax.add_patch(
                Circle(
                    tuple(traj[-1, i]),
                    float(radii[i]),
                    fill=False,
                    edgecolor=colours[i],
                    lw=0.7,
                    zorder=5,
                )
            )
    if goals is not None:
        g = np.asarray(goals, dtype=float)
        ax.scatter(
            g[:, 0], g[:, 1], s=14, color=colours[: len(g)], marker="x", label="goal", zorder=5
        )
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    return out
