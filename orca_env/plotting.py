"""Trajectory and benchmark figures with matplotlib, headless (an Agg canvas; pyplot untouched).

:func:`plot_trajectories` draws the robots' paths; :func:`plot_scene_trajectories` adds what the
paper's Figs. 5-6 also show: the dynamic obstacles' paths and the orbit ring. :func:`plot_front`
draws the trade-off of one benchmark scene (collision rate against completion time, success rate,
the Pareto front of the fair policies) from bench rows; :func:`front_points` is its data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orca_env.files import atomic_path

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


def plot_scene_trajectories(trajectory: ArrayLike, path: str | Path, **figure: Any) -> Path:
    """Save :func:`scene_figure` of ``trajectory`` (T, N, 2) m with the keyword arguments
    ``figure`` (obstacles, goals, radius, title, dynamic_trajectory, dynamic_radii, orbit,
    contacts, approaches, time_step) to ``path``; the format follows the suffix (png, pdf, svg).
    Returns the path written."""
    return save_figure(scene_figure(trajectory, **figure), path, bbox_inches="tight")


def save_figure(fig: Any, path: str | Path, **savefig: Any) -> Path:
    """Write the matplotlib figure ``fig`` to ``path`` (its folders made; the format follows
    the suffix) through :func:`orca_env.files.atomic_path`, ``savefig`` passed to
    ``Figure.savefig``; returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as temporary:
        fig.savefig(temporary, **savefig)
    return out


CONTACT_STYLES = {
    "robot": ("X", (0.55, 0.0, 0.55), "contact, robot-robot"),
    "static": ("s", (0.0, 0.0, 0.0), "contact, robot-static obstacle"),
    "dynamic": ("*", (0.85, 0.35, 0.0), "contact, robot-dynamic obstacle"),
}
"""Marker, colour and legend label of a contact of each kind (size: its depth)."""


def contact_marker_size(depth: float) -> float:
    """The marker area (points²) of a contact ``depth`` m deep: 30 at a touch, 150 at 2 cm,
    at most 300."""
    return float(min(30.0 + 6000.0 * depth, 300.0))


def scene_figure(
    trajectory: ArrayLike,
    *,
    obstacles: Sequence[ArrayLike] = (),
    goals: ArrayLike | None = None,
    radius: float | ArrayLike | None = None,
    title: str = "",
    dynamic_trajectory: ArrayLike | None = None,
    dynamic_radii: ArrayLike | None = None,
    orbit: tuple[ArrayLike, float] | None = None,
    contacts: Sequence[tuple[str, int, float, float, float]] = (),
    approaches: Sequence[tuple[int, int, int, float]] = (),
    time_step: float | None = None,
) -> Any:
    """The figure :func:`plot_scene_trajectories` saves (a matplotlib ``Figure``): the
    robots' paths, starts, goals and final discs; static polygons; the orbit ring; the
    dynamic obstacles' dashed paths with a tick every 5 s (when ``time_step`` is given) and
    their final discs; a marker per contact (its artists have the gid ``contact-KIND``); a thin
    line per closest approach (gid ``approach``); the axes framed on the robots (obstacle
    paths beyond are clipped) and the legend below them, naming every kind of mark drawn.

    Args:
        trajectory: (T, N, 2) robot positions, m.
        obstacles: static polygons, each (K, 2), m.
        goals: (N, 2) goals, m, drawn as crosses.
        radius: m, robot radius (scalar or (N,)): discs at the final positions.
        title: figure title.
        dynamic_trajectory: (T', M, 2) dynamic obstacle positions, m: dashed red paths, with
            their discs at the final position when ``dynamic_radii`` (M,) m is given.
        orbit: ``(center (2,), ring radius m)``: a dotted circle.
        contacts: ``(kind, step, x, y, depth m)`` per contact event
            (``orca_env.env.rendering.episode_contacts``): a marker each.
        approaches: ``(robot, obstacle, step, clearance m)``
            (``orca_env.env.rendering.closest_approaches``): a thin line each.
        time_step: s per recorded step: time ticks on the dynamic obstacles' paths.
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
    _draw_events(ax, traj, dynamic_trajectory, contacts, approaches, time_step)
    _frame_on_robots(ax, traj, goals, radius)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    _legend(ax, obstacles, orbit, radius, dynamic_trajectory, dynamic_radii)
    return fig


TICK_EVERY_S = 5.0
"""s between the time ticks on a dynamic obstacle's path."""


def _draw_events(
    ax: Any,
    traj: NDArray[np.float64],
    dynamic_trajectory: ArrayLike | None,
    contacts: Sequence[tuple[str, int, float, float, float]],
    approaches: Sequence[tuple[int, int, int, float]],
    time_step: float | None,
) -> None:
    """Contact markers, closest-approach lines and the time ticks of the obstacles' paths."""
    dyn = None if dynamic_trajectory is None else np.asarray(dynamic_trajectory, dtype=float)
    for kind, (marker, colour, label) in CONTACT_STYLES.items():
        mine = [c for c in contacts if c[0] == kind]
        if mine:
            ax.scatter(
                [c[2] for c in mine], [c[3] for c in mine],
                s=[contact_marker_size(c[4]) for c in mine], marker=marker, color=colour,
                edgecolors="white", linewidths=0.4, zorder=7, label=label, gid=f"contact-{kind}",
            )  # fmt: skip
    if dyn is not None and dyn.ndim == 3 and approaches:
        from matplotlib.collections import LineCollection

        segments = [
            [traj[min(step, len(traj) - 1), i], dyn[min(step, len(dyn) - 1), m]]
            for i, m, step, _ in approaches
        ]
        ax.add_collection(
            LineCollection(
                segments, colors="0.35", linewidths=0.5, linestyles=":", zorder=6,
                label="closest approach to a dynamic obstacle", gid="approach",
            )
        )  # fmt: skip
    if dyn is not None and dyn.ndim == 3 and dyn.shape[1] and time_step:
        every = max(1, round(TICK_EVERY_S / time_step))
        ticks = np.arange(every, dyn.shape[0], every)
        for k in ticks:
            ax.scatter(dyn[k, :, 0], dyn[k, :, 1], s=6, color=DYNAMIC_COLOUR, zorder=3)
            for x, y in dyn[k]:
                ax.annotate(
                    f"{k * time_step:.0f} s", (x, y), xytext=(2, 2), textcoords="offset points",
                    fontsize=5, color=DYNAMIC_COLOUR, zorder=3, annotation_clip=True,
                )  # fmt: skip


def _frame_on_robots(
    ax: Any, traj: NDArray[np.float64], goals: ArrayLike | None, radius: float | ArrayLike | None
) -> None:
    """Axis limits around the robots' paths and goals (a margin of the largest radius plus
    0.3 m): long obstacle paths do not shrink the robots' part of the picture."""
    points = traj.reshape(-1, 2)
    if goals is not None:
        points = np.concatenate([points, np.asarray(goals, dtype=float).reshape(-1, 2)])
    pad = 0.3 + (float(np.max(radius)) if radius is not None else 0.0)
    low, high = points.min(axis=0) - pad, points.max(axis=0) + pad
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])


def _legend(
    ax: Any,
    obstacles: Sequence[ArrayLike],
    orbit: tuple[ArrayLike, float] | None,
    radius: float | ArrayLike | None,
    dynamic_trajectory: ArrayLike | None,
    dynamic_radii: ArrayLike | None,
) -> None:
    """A legend below the axes with an entry for every kind of mark in the figure."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    extra: list[tuple[Any, str]] = [(Line2D([], [], color="0.3", lw=0.8), "robot path")]
    if radius is not None:
        disc = Line2D([], [], marker="o", ls="none", mfc="none", mec="0.3", markersize=7)
        extra.append((disc, "robot at the end"))
    if obstacles:
        extra.append((Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE), "static obstacle"))
    if orbit is not None:
        extra.append((Line2D([], [], color="0.4", ls=":", lw=0.8), "orbit ring"))
    if dynamic_trajectory is not None and dynamic_radii is not None:
        disc = Line2D([], [], marker="o", ls="none", color=DYNAMIC_COLOUR, alpha=0.6)
        extra.append((disc, "dynamic obstacle at the end (path dashed, ticks every 5 s)"))
    ax.legend(  # below the axes, clear of the tick labels and the x label
        [*handles, *(h for h, _ in extra)],
        [*labels, *(label for _, label in extra)],
        loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=5.0, ncol=2, fontsize=7,
        frameon=False,
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# The trade-off figure of a benchmark scene: collision rate against completion time.

FRONT_FIGSIZE = (9.6, 5.4)
"""Inches (width, height) of :func:`plot_front`'s figure."""
FRONT_DPI = 120
"""Dots per inch of :func:`plot_front`'s raster output: a PNG is 1152 x 648 pixels."""
SUCCESS_REFERENCE = (0.25, 0.5, 1.0)
"""Success rates shown as reference marker sizes in the legend."""


def _marker_area(success: float) -> float:
    """Scatter marker area, pt², for a success rate in [0, 1] (never zero, so 0 stays visible)."""
    s = success if np.isfinite(success) else 0.0
    return 16.0 + 124.0 * float(np.clip(s, 0.0, 1.0))


def _scene_rows(rows: Sequence[Mapping[str, Any]], scene: str | None) -> list[Mapping[str, Any]]:
    """The rows of one scene: ``scene``, or the rows' only scene when it is None."""
    scenes = list(dict.fromkeys(str(r["scene"]) for r in rows))
    if not scenes:
        raise ValueError("no bench rows: nothing to plot")
    if scene is None:
        if len(scenes) > 1:
            raise ValueError(
                f"the rows hold several scenes ({', '.join(scenes)}); choose one with scene="
            )
        scene = scenes[0]
    if scene not in scenes:
        raise ValueError(f"scene {scene!r} is not in the rows; scenes present: {', '.join(scenes)}")
    mine = [r for r in rows if str(r["scene"]) == scene]
    seen: set[str] = set()
    for r in mine:
        spec = str(r["policy"])
        if spec in seen:
            raise ValueError(f"policy {spec!r} appears twice in scene {scene!r}")
        seen.add(spec)
    return mine


def _finite(value: Any) -> float | None:
    """``value`` as a float, or None when it is None or not finite."""
    if value is None:
        return None
    v = float(value)
    return v if np.isfinite(v) else None


def front_points(
    rows: Sequence[Mapping[str, Any]], scene: str | None = None
) -> list[dict[str, Any]]:
    """The points :func:`plot_front` draws for one scene, in the rows' order.

    Each dict: ``policy`` (spec), ``time`` (mean completion time, s, None when nothing
    completed), ``rate`` (collision rate, overlap > 1 mm), ``low``/``high`` (its Wilson 95 %
    interval), ``success`` (success rate), ``fair`` (False: reads the true state) and
    ``on_front``: a fair point with a time that no other fair point with a time dominates (at
    least as good on both time and rate, better on one; lower is better). Equal points are
    both on the front. ``scene`` picks one among several; ValueError names it and the scenes
    present when it is missing, or when the rows hold several scenes and it is None.
    """
    points: list[dict[str, Any]] = []
    for r in _scene_rows(rows, scene):
        rate = float(r["collision_rate_1mm"])
        ci = r.get("collision_rate_1mm_ci95") or (rate, rate)
        success = _finite(r.get("success_rate"))
        points.append(
            {
                "policy": str(r["policy"]),
                "time": _finite(r.get("mean_completion_time")),
                "rate": rate,
                "low": float(ci[0]),
                "high": float(ci[1]),
                "success": float("nan") if success is None else success,
                "fair": bool(r.get("fair", True)),
                "on_front": False,
            }
        )
    candidates = [p for p in points if p["fair"] and p["time"] is not None]
    for p in candidates:
        p["on_front"] = not any(
            q["time"] <= p["time"]
            and q["rate"] <= p["rate"]
            and (q["time"] < p["time"] or q["rate"] < p["rate"])
            for q in candidates
        )
    return points


def _overlap(a: Any, b: Any) -> float:
    """Area, px², shared by two display bounding boxes (matplotlib ``Bbox``)."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return float(w * h) if w > 0 and h > 0 else 0.0


def _policy_colours(n: int) -> list[Any]:
    """``n`` distinct RGBA colours, strong ones first (tab10; tab20's dark then light halves)."""
    import matplotlib

    if n <= 10:
        return list(matplotlib.colormaps["tab10"](np.arange(n)))
    if n <= 20:
        order = np.r_[np.arange(0, 20, 2), np.arange(1, 20, 2)][:n]
        return list(matplotlib.colormaps["tab20"](order))
    return list(matplotlib.colormaps["hsv"](np.linspace(0.0, 1.0, n, endpoint=False)))


_DIRECTIONS = ((1, 0.7), (1, -0.7), (-1, 0.7), (-1, -0.7), (0, 1), (0, -1), (1, 0), (-1, 0))
"""Label directions around a marker, in order of preference (right, left, above, below)."""


def _label_spots(near: float) -> list[tuple[float, float]]:
    """Label offsets (points) around a marker, nearest (``near``, pt) first: 8 directions on
    7 rings."""
    spots: list[tuple[float, float]] = []
    for ring in range(7):
        d = near + 10.0 * ring
        for ux, uy in _DIRECTIONS:
            spots.append((ux * d, uy * d))
    return spots


def _place_labels(
    ax: Any,
    xy: list[tuple[float, float]],
    texts: list[str],
    areas: list[float],
    colours: list[Any],
    segments: list[tuple[float, float, float, float]],
    fontsize: float = 7.0,
) -> None:
    """Annotate each point ``xy`` (data) with ``texts``: a greedy de-overlap.

    Each label takes the spot of :func:`_label_spots` of least cost: its overlap (px²) with the
    labels already placed, every marker (area ``areas``, pt²), every axis-parallel segment
    ``(x0, y0, x1, y1)`` (data: error bars, the front) and the outside of the axes, a penalty
    when another marker is nearer to it than its own, and its distance. Crowded points go
    first; a label set far from its point gets a thin leader line in the point's colour.
    """
    from matplotlib.transforms import Bbox

    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    px_per_pt = fig.dpi / 72.0
    centres = [np.asarray(ax.transData.transform(p), dtype=float) for p in xy]
    axes_box = ax.get_window_extent(renderer)
    obstacles: list[tuple[Any, float]] = []
    radii = [0.5 * np.sqrt(area) * px_per_pt + 1.0 for area in areas]
    for (cx, cy), r in zip(centres, radii, strict=True):
        obstacles.append((Bbox.from_extents(cx - r, cy - r, cx + r, cy + r), 4.0))
    for x0, y0, x1, y1 in segments:
        (a0, b0), (a1, b1) = ax.transData.transform([(x0, y0), (x1, y1)])
        box = Bbox.from_extents(min(a0, a1) - 2, min(b0, b1) - 2, max(a0, a1) + 2, max(b0, b1) + 2)
        obstacles.append((box, 1.0))
    sizes = []
    for text in texts:
        probe = ax.text(0.0, 0.0, text, fontsize=fontsize)
        extent = probe.get_window_extent(renderer)
        sizes.append((extent.width + 3.0, extent.height + 3.0))
        probe.remove()

    def gap(box: Any, c: NDArray[np.float64]) -> float:
        """Distance, px, from a point to a box (0 inside)."""
        return float(
            np.hypot(max(box.x0 - c[0], 0.0, c[0] - box.x1), max(box.y0 - c[1], 0.0, c[1] - box.y1))
        )

    def crowd(i: int) -> float:
        return -sum(float(np.hypot(*(c - centres[i])) < 60.0) for c in centres)

    placed: list[Any] = []
    for i in sorted(range(len(xy)), key=crowd):
        w, h = sizes[i]
        best: tuple[float, float, float, Any] | None = None
        for dx, dy in _label_spots(0.5 * float(np.sqrt(areas[i])) + 3.5):
            ax_px = centres[i][0] + dx * px_per_pt
            ay_px = centres[i][1] + dy * px_per_pt
            x0 = ax_px if dx > 0 else ax_px - w if dx < 0 else ax_px - 0.5 * w
            y0 = ay_px if dy > 0 else ay_px - h if dy < 0 else ay_px - 0.5 * h
            box = Bbox.from_bounds(x0, y0, w, h)
            cost = 0.05 * float(np.hypot(dx, dy))
            cost += 6.0 * sum(_overlap(box, b) for b in placed)
            cost += sum(wt * _overlap(box, b) for b, wt in obstacles)
            cost += 10.0 * (w * h - _overlap(box, axes_box))
            # Ambiguous: another marker nearer than its own, or touching the label.
            own = gap(box, centres[i])
            others = [(gap(box, centres[k]), radii[k]) for k in range(len(xy)) if k != i]
            if any(g < own - 1.0 or g < r + 4.0 for g, r in others):
                cost += 300.0
            if best is None or cost < best[0]:
                best = (cost, dx, dy, box)
        assert best is not None
        _, dx, dy, box = best
        far = np.hypot(dx, dy) > 0.5 * float(np.sqrt(areas[i])) + 16.0
        # The leader line leaves the label at the corner (or edge middle) facing the point.
        relx = 0.0 if dx > 0 else 1.0 if dx < 0 else 0.5
        rely = 0.0 if dy > 0 else 1.0 if dy < 0 else 0.5
        ann = ax.annotate(
            texts[i],
            xy[i],
            xytext=(dx, dy),
            textcoords="offset points",
            ha={0.0: "left", 0.5: "center", 1.0: "right"}[relx],
            va={0.0: "bottom", 0.5: "center", 1.0: "top"}[rely],
            fontsize=fontsize,
            color="0.1",
            zorder=6,
            arrowprops=(
                {
                    "arrowstyle": "-",
                    "color": colours[i],
                    "lw": 0.6,
                    "shrinkA": 1.0,
                    "shrinkB": 3.0,
                    "relpos": (relx, rely),
                }
                if far
                else None
            ),
        )
        ann.set_in_layout(False)
        placed.append(box)


def plot_front(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    *,
    scene: str | None = None,
    title: str = "",
) -> Path:
    """The trade-off figure of one benchmark scene; save to ``path``.

    Left panel: x = mean completion time (s), y = collision rate with an overlap deeper than
    1 mm, with its Wilson 95 % interval as an error bar; one point per policy spec, labelled
    with the spec; marker area = success rate (three reference sizes in the legend). Policies
    that read the true state (``fair`` False) are hollow diamonds marked "(true state)". A
    step line joins the Pareto front of the fair policies (see :func:`front_points`). Rows
    that completed nothing (time None) sit in a grey "no completion" band at the right edge.
    Right panel: the success rate of each policy, a horizontal bar in the same colour.

    Args:
        rows: bench rows (``orca-env bench --json``), dicts with ``scene``, ``policy``,
            ``fair``, ``collision_rate_1mm``, ``collision_rate_1mm_ci95``, ``success_rate``
            and ``mean_completion_time``.
        path: output file; the format follows the suffix (png, pdf, svg). A PNG is
            ``FRONT_FIGSIZE * FRONT_DPI`` pixels.
        scene: the scene to draw; may be None when the rows hold one scene only.
        title: figure title; the scene name when empty.

    Returns the path written. Raises ValueError naming the scene and the scenes present when
    ``scene`` is not in the rows, or is None while the rows hold several.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    mine = _scene_rows(rows, scene)
    points = front_points(mine)
    scene_name = str(mine[0]["scene"])
    n = len(points)
    colours = _policy_colours(n)

    fig = Figure(figsize=FRONT_FIGSIZE, dpi=FRONT_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax, bars = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3.8, 1.0]})

    # x positions: the times, then a band at the right edge for "no completion".
    times = [p["time"] for p in points if p["time"] is not None]
    if times:
        t0, t1 = min(times), max(times)
        span = max(t1 - t0, 0.05 * max(abs(t1), 1.0), 0.5)
    else:
        t0, t1, span = 0.0, 1.0, 1.0
    left = t0 - 0.08 * span
    missing = [p for p in points if p["time"] is None]
    if missing:
        band0 = t1 + 0.14 * span
        right = band0 + 0.16 * span
        # Spread over the band, so that equal rates stay apart.
        none_xs = iter(np.linspace(band0, right, len(missing) + 2)[1:-1])
        ax.axvspan(band0, right, color="0.92", zorder=0, lw=0)
        ax.text(
            0.5 * (band0 + right),
            0.5,
            "no completion",
            rotation=90,
            ha="center",
            va="center",
            fontsize=8,
            color="0.35",
            zorder=1,
        )
    else:
        right = t1 + 0.08 * span
        none_xs = iter(())
    # Room on the right of the last point for its label.
    right += 0.12 * span
    ax.set_xlim(left, right)
    ax.set_ylim(-0.02, 1.02)

    xy: list[tuple[float, float]] = []
    areas: list[float] = []
    segments: list[tuple[float, float, float, float]] = []
    texts: list[str] = []
    for p, colour in zip(points, colours, strict=True):
        x = float(next(none_xs)) if p["time"] is None else p["time"]
        area = _marker_area(p["success"])
        ax.errorbar(
            [x],
            [p["rate"]],
            yerr=[[max(p["rate"] - p["low"], 0.0)], [max(p["high"] - p["rate"], 0.0)]],
            fmt="none",
            ecolor=colour,
            elinewidth=1.0,
            capsize=2.5,
            alpha=0.8,
            zorder=3,
        )
        if p["fair"]:
            ax.scatter(
                [x],
                [p["rate"]],
                s=area,
                color=colour,
                alpha=0.9,
                marker="o",
                zorder=5 if p["on_front"] else 4,
                edgecolors="black" if p["on_front"] else "0.3",
                linewidths=1.5 if p["on_front"] else 0.5,
            )
        else:
            ax.scatter(
                [x],
                [p["rate"]],
                s=area,
                facecolors="none",
                edgecolors=colour,
                linewidths=1.6,
                marker="D",
                zorder=4,
            )
        xy.append((x, p["rate"]))
        areas.append(area)
        segments.append((x, p["low"], x, p["high"]))
        texts.append(p["policy"] + ("" if p["fair"] else " (true state)"))

    front = sorted((p for p in points if p["on_front"]), key=lambda p: (p["time"], p["rate"]))
    if front:
        fx = [p["time"] for p in front]
        fy = [p["rate"] for p in front]
        ax.step(fx, fy, where="post", color="0.25", lw=1.2, ls="--", zorder=2)
        for k in range(len(front) - 1):
            segments += [(fx[k], fy[k], fx[k + 1], fy[k]), (fx[k + 1], fy[k], fx[k + 1], fy[k + 1])]

    ax.set_xlabel("mean completion time of the robots that completed (s)")
    ax.set_ylabel("collision rate: share of episodes with an overlap > 1 mm")
    ax.grid(alpha=0.25, lw=0.6)
    counts = sorted({int(r["episodes"]) for r in mine if "episodes" in r})
    per = f"; {counts[0]} episodes per policy" if len(counts) == 1 else ""
    ax.set_title(f"collision rate (95 % Wilson interval) vs. completion time{per}", fontsize=9)

    # Success panel: one bar per policy, top to bottom in the rows' order.
    ypos = np.arange(n)[::-1]
    for p, colour, y in zip(points, colours, ypos, strict=True):
        s = 0.0 if not np.isfinite(p["success"]) else p["success"]
        if p["fair"]:
            bars.barh([y], [s], color=colour, edgecolor="0.15", lw=0.5, height=0.55)
        else:
            bars.barh(
                [y], [s], facecolor="none", edgecolor=colour, hatch="////", lw=1.2, height=0.55
            )
        label = "n/a" if not np.isfinite(p["success"]) else f"{p['success']:.3f}"
        inside = s > 0.8
        bars.text(
            s - 0.02 if inside else s + 0.02,
            y,
            label,
            ha="right" if inside else "left",
            va="center",
            fontsize=7,
            color="white" if inside and p["fair"] else "0.1",
            bbox=None if p["fair"] or not inside else {"fc": "white", "ec": "none", "pad": 1.0},
        )
    bars.set_yticks(ypos, texts, fontsize=7)
    bars.set_xlim(0.0, 1.0)
    bars.set_ylim(-0.6, n - 0.4)
    bars.set_xticks([0.0, 0.5, 1.0])
    bars.tick_params(axis="x", labelsize=7)
    bars.set_xlabel("share of episodes in which\nevery robot completed", fontsize=8)
    bars.grid(axis="x", alpha=0.25, lw=0.6)
    bars.set_title("success rate", fontsize=9)

    handles: list[Any] = [
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            color="0.6",
            markeredgecolor="0.3",
            ms=7,
            label="fair policy (sensed state)",
        ),
        Line2D(
            [],
            [],
            ls="none",
            marker="D",
            markerfacecolor="none",
            markeredgecolor="0.3",
            markeredgewidth=1.6,
            ms=6,
            label="reads the true state (oracle)",
        ),
        Line2D(
            [],
            [],
            color="0.25",
            lw=1.2,
            ls="--",
            marker="o",
            markerfacecolor="0.6",
            markeredgecolor="black",
            markeredgewidth=1.5,
            ms=7,
            label="Pareto front of the fair policies",
        ),
    ]
    handles += [
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            color="0.6",
            markeredgecolor="0.15",
            ms=float(np.sqrt(_marker_area(s))),
            label=f"success {s:g}",
        )
        for s in SUCCESS_REFERENCE
    ]
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=len(handles),
        fontsize=7,
        frameon=False,
        handletextpad=0.4,
        columnspacing=1.4,
    )
    fig.suptitle(title or scene_name, fontsize=11)

    # Freeze the layout, then place the labels on the final axes.
    engine = fig.get_layout_engine()
    assert engine is not None
    engine.execute(fig)
    fig.set_layout_engine("none")
    _place_labels(ax, xy, texts, areas, colours, segments)
    return save_figure(fig, path)
