"""Frames and figures of an :class:`~orca_env.env.parallel.OrcaParallelEnv`, from its true state.

:class:`Renderer` draws the current state: static polygons (grey), robots (one colour each,
faded once done), dynamic obstacles (red), starts, goals and the orbit ring (faint), the robots'
trails and the time; with the lidar observation, the beams of the env's ``lidar_robot`` (thin
lines to each reading, a dot where a beam met something). It keeps one Agg figure and only
updates the moving artists over a cached background (blitting), so a frame costs a few
milliseconds. ``"human"`` shows the same frames in a matplotlib window when an interactive
backend is available and is a no-op otherwise.

:func:`trajectory_figure` writes the paper-style figure (Figs. 5-6) of the episode so far.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from orca_env.plotting import (
    DYNAMIC_COLOUR,
    OBSTACLE_EDGE,
    OBSTACLE_FACE,
    robot_colours,
    save_figure,
    scene_figure,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection, LineCollection, PathCollection
    from matplotlib.figure import Figure
    from matplotlib.text import Text

DONE_ALPHA = 0.3
"""Opacity of a robot that has completed its task (1 while active)."""
_NON_INTERACTIVE = frozenset(
    {
        "agg",
        "cairo",
        "pdf",
        "pgf",
        "ps",
        "svg",
        "template",
        "module://matplotlib_inline.backend_inline",
    }
)


def _interactive_backend() -> bool:
    """Whether pyplot can open a window here (an interactive backend and, on Linux, a display)."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return False
    import matplotlib.pyplot as plt

    return plt.get_backend().lower() not in _NON_INTERACTIVE


TOP_BAND = 0.07
"""Fraction of the frame height kept free at the top for the time and scene labels."""


CONTACT_RIM = (0.9, 0.0, 0.0, 1.0)
"""RGBA of the rim of a robot in contact, in the frames."""
LIDAR_COLOUR = (0.0, 0.55, 0.35)
"""RGB of the drawn lidar beams and their hit points."""


def _bounds(points: NDArray[np.float64], aspect: float, margin: float) -> tuple[float, ...]:
    """``(x0, x1, y0, y1)`` in m around ``points`` (P, 2), padded by ``margin`` m, widened to
    the width / height ratio ``aspect``, with a free band of ``TOP_BAND`` at the top."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    (cx, cy), (w, h) = (lo + hi) / 2.0, np.maximum(hi - lo, 1e-3)
    h_full = max(h / (1.0 - TOP_BAND), w / aspect)
    w = h_full * aspect
    y0 = cy - h / 2.0 - (h_full * (1.0 - TOP_BAND) - h) / 2.0
    return cx - w / 2.0, cx + w / 2.0, y0, y0 + h_full


FOCUS = ("scene", "robots")
"""What a frame's view holds: everything the scene has (static map, obstacle paths), or only
the robots' paths, starts, goals and task (the rest clipped)."""


class Renderer:
    """Draws ``env`` (an ``OrcaParallelEnv``) from its true state; a robot in contact (with a
    robot, a static or a dynamic obstacle) this step has a red rim.

    Args:
        env: the environment; read, never modified.
        width: frame width, pixels.
        height: frame height, pixels.
        focus: one of :data:`FOCUS`.
    """

    def __init__(self, env: Any, width: int = 480, height: int = 480, focus: str = "scene") -> None:
        if width < 16 or height < 16:
            raise ValueError(f"frame size must be at least 16x16 pixels, got {width}x{height}")
        if focus not in FOCUS:
            raise ValueError(f"focus must be one of {', '.join(FOCUS)}, got {focus!r}")
        self.env = env
        self.focus = focus
        self.width, self.height = int(width), int(height)
        self._fig: Any = None
        self._episode: tuple[Any, Any] | None = None  # the (starts, goals) arrays drawn
        self._step = -1
        self._limits: tuple[float, ...] = (0.0, 1.0, 0.0, 1.0)
        self._window: Any = None
        self._window_image: Any = None
        self._last_shown = 0.0
        self._warned = False

    # -- public -------------------------------------------------------------------------------

    def render(self, mode: str | None = "rgb_array") -> NDArray[np.uint8] | None:
        """``"rgb_array"``: the (height, width, 3) uint8 frame; ``"human"``: show it, None."""
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render mode must be 'rgb_array' or 'human', got {mode!r}")
        if mode == "human":
            self._show()
            return None
        return self._frame()

    def close(self) -> None:
        """Close the window (if any) and free the figure."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = self._window_image = None
        self._fig = None
        self._episode, self._step = None, -1

    def dynamic_trajectory(self) -> NDArray[np.float64]:
        """(T + 1, M, 2) m, the dynamic obstacles' positions this episode as the env recorded
        them (``env.dynamic_trajectory``, bounded by its ``record_trajectory``)."""
        return np.asarray(self.env.dynamic_trajectory, dtype=np.float64)

    # -- drawing ------------------------------------------------------------------------------

    def _frame(self) -> NDArray[np.uint8]:
        env, world = self.env, self.env.world
        traj = np.asarray(env.trajectory, dtype=np.float64)
        if traj.ndim != 3 or traj.shape[0] == 0:
            traj = np.asarray(world.positions, dtype=np.float64)[None]
        # The env's step count: its trajectory may keep only the last frames (record_trajectory).
        step = int(env.num_steps)
        dyn_pos = np.asarray(world.dynamic.positions, dtype=np.float64).reshape(-1, 2)
        # A new episode: the step count went back, or new starts / goals (random layouts).
        key = (world.starts, world.goals)
        new_episode = (
            self._episode is None
            or step < self._step
            or any(a is not b for a, b in zip(key, self._episode, strict=True))
        )
        if self._fig is None or new_episode or self._escaped(traj[-1], dyn_pos):
            self._build(traj, dyn_pos)
        self._episode, self._step = key, step
        # The obstacles' trails: the env's own record, bounded like the robots' trails.
        self._update(traj, dyn_pos, self.dynamic_trajectory())
        canvas, ax = self._fig.canvas, self._ax
        canvas.restore_region(self._background)
        for artist in self._animated:
            ax.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        return np.array(rgba[: self.height, : self.width, :3], dtype=np.uint8)

    def _escaped(self, robots: NDArray[np.float64], dyn: NDArray[np.float64]) -> bool:
        """Whether something left the view (the view is then rebuilt, larger)."""
        x0, x1, y0, y1 = self._limits
        pts = np.asarray(robots, dtype=np.float64).reshape(-1, 2)
        if self.focus == "scene":
            pts = np.concatenate([pts, dyn])
        if pts.size == 0:
            return False
        return bool(
            ((pts[:, 0] < x0) | (pts[:, 0] > x1) | (pts[:, 1] < y0) | (pts[:, 1] > y1)).any()
        )

    def _scene_points(self, traj: NDArray[np.float64], dyn: NDArray[np.float64]) -> NDArray:
        """(P, 2) m: every point the view must contain."""
        env, world = self.env, self.env.world
        scene, task = env.scene, env.scene.task
        pts = [traj.reshape(-1, 2), np.asarray(world.starts, dtype=np.float64)]
        if world.goals is not None:
            pts.append(np.asarray(world.goals, dtype=np.float64))
        if self.focus == "scene":
            pts.append(dyn)
            pts.extend(np.asarray(p, dtype=np.float64) for p in scene.obstacles)
        if task.kind == "approach_orbit_return":
            c, r = np.asarray(task.center, dtype=np.float64), float(task.orbit_radius)
            pts.append(np.array([c - r, c + r]))
        if task.kind == "waypoints" and task.waypoints is not None:
            pts.append(np.asarray(task.waypoints, dtype=np.float64).reshape(-1, 2))
        if self.focus == "robots":
            return np.concatenate([p for p in pts if p.size])
        for spec in getattr(scene, "dynamic_obstacles", ()):
            pts.append(np.asarray(spec.start, dtype=np.float64).reshape(-1, 2))
            if spec.points is not None:
                pts.append(np.asarray(spec.points, dtype=np.float64).reshape(-1, 2))
            if spec.area is not None:
                x0, y0, x1, y1 = np.asarray(spec.area, dtype=np.float64)
                pts.append(np.array([[x0, y0], [x1, y1]]))
        return np.concatenate([p for p in pts if p.size])

    def _build(self, traj: NDArray[np.float64], dyn: NDArray[np.float64]) -> None:
        """A new figure: the static background, cached, and the moving artists."""
        world = self.env.world
        n = traj.shape[1]
        radius = np.broadcast_to(np.asarray(world.radius, dtype=np.float64), (n,))
        fig, canvas, ax = self._new_axes(traj, dyn, radius)
        self._colours = colours = robot_colours(n)
        # Background (in drawing order), then the animated artists, skipped by canvas.draw().
        self._draw_static_map(ax)
        self._draw_task(ax, colours)
        self._dyn_trail, self._trails = self._trail_artists(colours)
        self._dynamic = self._dynamic_artist(ax, dyn)
        self._robots = self._robot_artist(ax, traj[-1], radius, colours)
        self._text = self._draw_labels(ax)
        self._beams, self._hits = self._lidar_artists(ax)
        for artist in (self._dyn_trail, self._trails, self._beams, self._dynamic, self._robots):
            ax.add_collection(artist)
        self._animated = (
            self._dyn_trail,
            self._trails,
            self._beams,
            self._hits,
            self._dynamic,
            self._robots,
            self._text,
        )
        canvas.draw()  # animated artists are skipped: this is the background
        self._background = canvas.copy_from_bbox(fig.bbox)
        self._fig, self._ax = fig, ax

    def _new_axes(
        self, traj: NDArray[np.float64], dyn: NDArray[np.float64], radius: NDArray[np.float64]
    ) -> tuple[Figure, FigureCanvasAgg, Axes]:
        """A figure of the frame's size, its Agg canvas and its one axes, whose limits
        (``self._limits``) hold every point of the scene with a margin."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100.0
        # A hair over the size, so that the Agg canvas (which truncates) is exactly width x height.
        fig = Figure(
            figsize=((self.width + 1e-3) / dpi, (self.height + 1e-3) / dpi),
            dpi=dpi,
            facecolor="white",
        )
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        points = self._scene_points(traj, dyn)
        span = float(np.ptp(points, axis=0).max())
        margin = max(2.0 * float(radius.max(initial=self.env.scene.radius)) + 0.3, 0.06 * span)
        self._limits = _bounds(points, self.width / self.height, margin)
        x0, x1, y0, y1 = self._limits
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)  # equal scales: the limits have the frame's aspect ratio
        return fig, canvas, ax

    def _draw_static_map(self, ax: Axes) -> None:
        """The static polygons (grey)."""
        from matplotlib.collections import PolyCollection

        obstacles = self.env.scene.obstacles
        if obstacles:
            ax.add_collection(
                PolyCollection(
                    [np.asarray(p) for p in obstacles],
                    facecolors=OBSTACLE_FACE,
                    edgecolors=OBSTACLE_EDGE,
                    linewidths=0.8,
                    zorder=1,
                )
            )

    def _draw_task(self, ax: Axes, colours: NDArray[np.float64]) -> None:
        """The task's marks, faint: orbit ring and region, starts, goals, waypoints."""
        from matplotlib.patches import Circle

        world, task = self.env.world, self.env.scene.task
        if task.kind == "approach_orbit_return":
            c = tuple(np.asarray(task.center, dtype=np.float64))
            ax.add_patch(
                Circle(c, float(task.orbit_ring), fill=False, ls=":", lw=1.0, ec="0.55", zorder=1)
            )
            ax.add_patch(
                Circle(c, float(task.orbit_radius), fill=False, ls="--", lw=0.6, ec="0.8", zorder=1)
            )
        starts = np.asarray(world.starts, dtype=np.float64)
        faint = colours.copy()
        faint[:, 3] = 0.45
        ax.scatter(
            starts[:, 0],
            starts[:, 1],
            s=14,
            facecolors="none",
            edgecolors=faint,  # type: ignore[arg-type]  # (N, 4) RGBA works
            linewidths=0.8,
            zorder=2,
        )
        if world.goals is not None:
            goals = np.asarray(world.goals, dtype=np.float64)
            ax.scatter(
                goals[:, 0],
                goals[:, 1],
                s=22,
                marker="x",
                color=faint[: len(goals)],
                linewidths=1.0,
                zorder=2,
            )
        if task.kind == "waypoints" and task.waypoints is not None:
            wp = np.asarray(task.waypoints, dtype=np.float64)
            ax.scatter(
                wp[..., 0].ravel(),
                wp[..., 1].ravel(),
                s=10,
                marker="+",
                color=np.repeat(faint, wp.shape[1], axis=0),
                zorder=2,
            )

    @staticmethod
    def _trail_artists(colours: NDArray[np.float64]) -> tuple[LineCollection, LineCollection]:
        """The (animated) trails of the dynamic obstacles (red, dashed) and of the robots."""
        from matplotlib.collections import LineCollection

        dyn_trail = LineCollection(
            [],
            colors=[(*DYNAMIC_COLOUR, 0.35)],
            linewidths=0.8,
            linestyles="--",
            zorder=3,
            animated=True,
        )
        trails = LineCollection(
            [], colors=colours, linewidths=1.0, alpha=0.6, zorder=3, animated=True
        )
        return dyn_trail, trails

    @staticmethod
    def _lidar_artists(ax: Axes) -> tuple[LineCollection, PathCollection]:
        """The (animated) lidar beams of the env's ``lidar_robot`` and their hit points (empty
        without the lidar observation)."""
        from matplotlib.collections import LineCollection

        beams = LineCollection(
            [], colors=[(*LIDAR_COLOUR, 0.35)], linewidths=0.5, zorder=3.5, animated=True
        )
        hits = ax.scatter(
            [], [], s=4, color=[(*LIDAR_COLOUR, 0.9)], linewidths=0, zorder=4.5, animated=True
        )
        return beams, hits

    def _lidar_segments(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(B, 2, 2) m, the beams of the env's ``lidar_robot`` from its centre to each reading,
        and (H, 2) m the readings short of the max range; empty without the lidar."""
        env = self.env
        lidar, robot = getattr(env, "lidar", None), getattr(env, "lidar_robot", None)
        ranges = getattr(env, "lidar_ranges", None)
        if lidar is None or robot is None or ranges is None:
            return np.zeros((0, 2, 2)), np.zeros((0, 2))
        origin = np.asarray(env.world.positions, dtype=np.float64)[robot]
        angles = float(env.lidar_headings[robot]) + lidar.offsets
        reach = np.asarray(ranges[robot], dtype=np.float64)
        ends = origin + reach[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        segments = np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1)
        return segments, ends[reach < lidar.spec.max_range]

    def _dynamic_artist(self, ax: Axes, dyn: NDArray[np.float64]) -> EllipseCollection:
        """The (animated) dynamic obstacles, red discs at ``dyn`` (M, 2) m."""
        from matplotlib.collections import EllipseCollection

        m = dyn.shape[0]
        dyn_r = np.asarray(self.env.world.dynamic.radii, dtype=np.float64).reshape(m)
        return EllipseCollection(
            2 * dyn_r,
            2 * dyn_r,
            np.zeros(m),
            units="xy",
            offsets=dyn if m else np.zeros((0, 2)),
            offset_transform=ax.transData,
            facecolors=[(*DYNAMIC_COLOUR, 0.85)],
            edgecolors=[(0.45, 0.0, 0.0, 1.0)],
            linewidths=0.6,
            zorder=4,
            animated=True,
        )

    @staticmethod
    def _robot_artist(
        ax: Axes,
        positions: NDArray[np.float64],
        radius: NDArray[np.float64],
        colours: NDArray[np.float64],
    ) -> EllipseCollection:
        """The (animated) robots, one colour each, at ``positions`` (N, 2) m."""
        from matplotlib.collections import EllipseCollection

        return EllipseCollection(
            2 * radius,
            2 * radius,
            np.zeros(len(radius)),
            units="xy",
            offsets=positions,
            offset_transform=ax.transData,
            facecolors=colours,
            edgecolors="0.15",
            linewidths=0.5,
            zorder=5,
            animated=True,
        )

    def _draw_labels(self, ax: Axes) -> Text:
        """The scene's id (top right) and the (animated) time line (top left), returned."""
        time_text = ax.text(
            0.02,
            0.985,
            "",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=9,
            family="monospace",
            zorder=6,
            animated=True,
        )
        ax.text(
            0.98,
            0.98,
            str(self.env.scene.id),
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="0.4",
            zorder=6,
        )
        return time_text

    def _update(self, traj: NDArray[np.float64], dyn: NDArray[np.float64], dyn_trail: Any) -> None:
        """Move the animated artists to the current state; ``dyn_trail`` (T, M, 2) m, the
        dynamic obstacles' recent positions."""
        world = self.env.world
        # matplotlib's stubs say Sequence; (lines, points, 2) arrays work (and are documented)
        self._trails.set_segments(np.transpose(traj, (1, 0, 2)))  # type: ignore[arg-type]
        self._robots.set_offsets(traj[-1])
        faces = self._colours.copy()
        done = np.asarray(world.task_state.done, dtype=bool)
        faces[done, 3] = DONE_ALPHA
        self._robots.set_facecolor(faces)  # type: ignore[arg-type]  # (N, 4) RGBA works
        touching = self._in_contact(traj[-1], dyn)
        edges = np.where(touching[:, None], CONTACT_RIM, (0.15, 0.15, 0.15, 1.0))
        self._robots.set_edgecolor(edges)  # type: ignore[arg-type]  # (N, 4) RGBA works
        self._robots.set_linewidth(np.where(touching, 2.0, 0.5))  # type: ignore[arg-type]
        if dyn.shape[0]:
            self._dynamic.set_offsets(dyn)
            if len(dyn_trail) > 1:
                segments = np.transpose(np.asarray(dyn_trail), (1, 0, 2))
                self._dyn_trail.set_segments(segments)  # type: ignore[arg-type]  # as above
            else:
                self._dyn_trail.set_segments([])
        segments, hits = self._lidar_segments()
        self._beams.set_segments(segments)  # type: ignore[arg-type]  # as above
        self._hits.set_offsets(hits)
        self._text.set_text(f"t = {float(world.time):6.2f} s   done {int(done.sum())}/{done.size}")

    def _in_contact(self, robots: NDArray[np.float64], dyn: NDArray[np.float64]) -> NDArray:
        """(N,) bool: the robots that overlap a robot, a static or a dynamic obstacle now."""
        world, scene = self.env.world, self.env.scene
        radius = np.broadcast_to(np.asarray(world.radius, dtype=np.float64), robots.shape[:1])
        touching = np.zeros(len(robots), dtype=bool)
        now = dyn[None] if dyn.shape[0] else None
        for kind, depth, a, b in overlaps(
            robots[None], radius, scene.obstacles, now, world.dynamic.radii
        ):
            hit = depth[0] > CONTACT_DEPTH_FLOOR
            touching[a[hit]] = True
            if kind == "robot":
                touching[b[hit]] = True
        return touching

    # -- human --------------------------------------------------------------------------------

    def _show(self) -> None:
        """Show the frame in a window, paced to ``render_fps``; a no-op without a display."""
        if not _interactive_backend():
            if not self._warned:
                warnings.warn(
                    "render_mode='human' needs a display and an interactive matplotlib "
                    "backend; nothing is shown (use 'rgb_array')",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned = True
            return
        import matplotlib.pyplot as plt

        frame = self._frame()
        try:
            if self._window is None or not plt.fignum_exists(self._window.number):
                dpi = 100.0
                self._window = plt.figure(figsize=(self.width / dpi, self.height / dpi), dpi=dpi)
                self._window.canvas.manager.set_window_title(str(self.env.scene.id))
                ax = self._window.add_axes((0.0, 0.0, 1.0, 1.0))
                ax.set_axis_off()
                self._window_image = ax.imshow(frame, interpolation="nearest")
                self._window.show()  # non-blocking, and without pyplot's global plt.ion()
            else:
                self._window_image.set_data(frame)
            # Run this figure's event loop (not plt.pause: it would update whichever figure is
            # active and raise the window) until the frame is due at render_fps.
            canvas = self._window.canvas
            canvas.draw_idle()
            fps = float(self.env.metadata.get("render_fps", 20))
            wait = 1.0 / fps - (time.perf_counter() - self._last_shown)
            canvas.start_event_loop(max(wait, 1e-3))
            self._last_shown = time.perf_counter()
        except Exception as err:  # a backend that cannot open a window here
            if not self._warned:
                warnings.warn(
                    f"render_mode='human' could not open a window ({err}); nothing is shown",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned = True
            if self._window is not None:
                plt.close(self._window)
            self._window = self._window_image = None


CONTACT_DEPTH_FLOOR = 0.0
"""m: an overlap deeper than this is a contact in the figures (the world counts any overlap)."""


def episode_contacts(
    trajectory: NDArray[np.float64],
    radius: NDArray[np.float64],
    obstacles: tuple[NDArray[np.float64], ...] = (),
    dynamic_trajectory: NDArray[np.float64] | None = None,
    dynamic_radii: NDArray[np.float64] | None = None,
) -> list[tuple[str, int, float, float, float]]:
    """Every contact event of a recorded episode, at its deepest step: ``(kind, step, x, y,
    depth)``, kind ``robot`` / ``static`` / ``dynamic``, the point (m) midway between the two
    bodies (on the robot's rim toward a polygon), depth in m. An event is a run of consecutive
    recorded steps in which the same pair overlaps.

    Args:
        trajectory: (T, N, 2) robot positions, m.
        radius: (N,) m.
        obstacles: static polygons, each (K, 2), m.
        dynamic_trajectory: (T, M, 2) dynamic obstacle positions, m, the same steps.
        dynamic_radii: (M,) m.
    """
    traj = np.asarray(trajectory, dtype=np.float64)
    dyn = None if dynamic_trajectory is None else np.asarray(dynamic_trajectory, dtype=np.float64)
    steps = traj.shape[0] if dyn is None else min(traj.shape[0], dyn.shape[0])
    traj, dyn = traj[:steps], None if dyn is None else dyn[:steps]
    found: list[tuple[str, int, float, float, float]] = []
    for kind, depth, a, b in overlaps(traj, radius, obstacles, dyn, dynamic_radii):
        touching = depth > CONTACT_DEPTH_FLOOR
        for k in np.flatnonzero(touching.any(axis=0)).tolist():
            edges = np.diff(np.concatenate(([0], touching[:, k].astype(np.int8), [0])))
            runs = zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
            for start, stop in runs:
                t = int(start + np.argmax(depth[start:stop, k]))
                robot = traj[t, a[k]]
                if kind == "robot":
                    robot = (robot + traj[t, b[k]]) / 2
                elif kind == "dynamic" and dyn is not None:
                    robot = (robot + dyn[t, b[k]]) / 2
                found.append((kind, t, float(robot[0]), float(robot[1]), float(depth[t, k])))
    return sorted(found, key=lambda e: (e[1], e[0]))


def overlaps(
    trajectory: NDArray[np.float64],
    radius: NDArray[np.float64],
    obstacles: tuple[NDArray[np.float64], ...] = (),
    dynamic_trajectory: NDArray[np.float64] | None = None,
    dynamic_radii: Any = None,
) -> list[tuple[str, NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]]:
    """Every pair's overlap depth at every step, per contact kind: ``(kind, depth, a, b)``, depth
    (T, K) m (positive: overlapping), column k robot ``a[k]`` against ``b[k]``: robot ``b[k]``
    (``robot``), polygon ``b[k]`` (``static``) or dynamic obstacle ``b[k]`` (``dynamic``).
    Arguments as for :func:`episode_contacts`, the dynamic trajectory with the same T steps."""
    from orca_env.core.geometry import polygon_signed_distance

    traj = np.asarray(trajectory, dtype=np.float64)
    steps, n = traj.shape[:2]
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    first, second = np.triu_indices(n, 1)
    gaps = np.linalg.norm(traj[:, first] - traj[:, second], axis=2)
    found = [("robot", radii[first] + radii[second] - gaps, first, second)]
    robots = np.arange(n)
    for o, polygon in enumerate(obstacles):
        distance = polygon_signed_distance(traj.reshape(-1, 2), polygon).reshape(steps, n)
        found.append(("static", radii - distance, robots, np.full(n, o)))
    if dynamic_trajectory is not None and dynamic_radii is not None:
        dyn = np.asarray(dynamic_trajectory, dtype=np.float64)
        m = dyn.shape[1]
        if m:
            near = radii[None, :, None] + np.asarray(dynamic_radii, dtype=np.float64).reshape(-1)
            depth = near - np.linalg.norm(traj[:, :, None] - dyn[:, None], axis=3)
            a, b = np.divmod(np.arange(n * m), m)
            found.append(("dynamic", depth.reshape(steps, n * m), a, b))
    return found


def closest_approaches(
    trajectory: NDArray[np.float64],
    radius: NDArray[np.float64],
    dynamic_trajectory: NDArray[np.float64],
    dynamic_radii: NDArray[np.float64],
) -> list[tuple[int, int, int, float]]:
    """For each robot and each dynamic obstacle, their closest approach over the recorded
    steps: ``(robot, obstacle, step, clearance m)`` (negative: overlapping)."""
    traj = np.asarray(trajectory, dtype=np.float64)
    dyn = np.asarray(dynamic_trajectory, dtype=np.float64)
    steps = min(traj.shape[0], dyn.shape[0])
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), traj.shape[1:2])
    gaps = np.linalg.norm(traj[:steps, :, None] - dyn[:steps, None], axis=3)  # (T, N, M)
    clearance = gaps - radii[None, :, None] - np.asarray(dynamic_radii)[None, None]
    at = clearance.argmin(axis=0)  # (N, M)
    return [
        (i, m, int(at[i, m]), float(clearance[at[i, m], i, m]))
        for i in range(traj.shape[1])
        for m in range(dyn.shape[1])
    ]


def trajectory_figure(env: Any, path: str | Path, title: str | None = None) -> Path:
    """Write :func:`episode_figure` of ``env`` to ``path`` (the format follows the suffix: png,
    pdf, svg); returns the path written."""
    return save_figure(episode_figure(env, title), path, bbox_inches="tight")


APPROACH_WITHIN = 0.5
"""m: closest approaches to a dynamic obstacle drawn in a figure are those within this
clearance (farther ones would only clutter it)."""


def episode_figure(env: Any, title: str | None = None) -> Figure:
    """The paper-style figure of the episode so far (Figs. 5-6), a matplotlib ``Figure``.

    Every robot's path (``env.trajectory``), the static polygons, start and goal markers, the
    orbit ring, and the dynamic obstacles' paths (``env.dynamic_trajectory``) with time ticks;
    both as long as the env's ``record_trajectory`` keeps them. Every contact event
    (:func:`episode_contacts`) is marked at its deepest point, its kind by marker and colour,
    its depth by size (gid ``contact-KIND``), and each robot's closest approach to each dynamic
    obstacle within :data:`APPROACH_WITHIN` (:func:`closest_approaches`) by a thin line between
    the two (gid ``approach``). The axes frame the robots; the legend below them names every
    kind of mark (:func:`orca_env.plotting.scene_figure`).
    """
    world, scene = env.world, env.scene
    m = len(np.asarray(world.dynamic.radii).reshape(-1))
    task = scene.task
    orbit = None
    if task.kind == "approach_orbit_return":
        orbit = (np.asarray(task.center, dtype=np.float64), float(task.orbit_ring))
    t = float(world.time)
    trajectory = np.asarray(env.trajectory, dtype=np.float64)
    radius = np.asarray(world.radius, dtype=np.float64)
    dynamic = np.asarray(env.dynamic_trajectory, dtype=np.float64) if m else None
    dynamic_radii = np.asarray(world.dynamic.radii, dtype=np.float64) if m else None
    contacts = episode_contacts(trajectory, radius, scene.obstacles, dynamic, dynamic_radii)
    approaches = []
    if dynamic is not None and dynamic_radii is not None:
        approaches = [
            a
            for a in closest_approaches(trajectory, radius, dynamic, dynamic_radii)
            if a[3] < APPROACH_WITHIN
        ]
    return scene_figure(
        trajectory,
        obstacles=scene.obstacles,
        goals=world.goals,
        radius=radius,
        title=f"{scene.id}, t = {t:.1f} s" if title is None else title,
        dynamic_trajectory=dynamic,
        dynamic_radii=dynamic_radii,
        orbit=orbit,
        contacts=contacts,
        approaches=approaches,
        time_step=scene.time_step,
    )
