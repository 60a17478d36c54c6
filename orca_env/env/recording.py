"""Animations of episodes: GIF (matplotlib's PillowWriter) or MP4 (FFMpegWriter, needs ffmpeg)."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.policy import Policy as PolicyObject
from orca_env.env.policy import context_of
from orca_env.env.rendering import Renderer
from orca_env.files import atomic_path, publish, temporary_beside

SUFFIXES = (".gif", ".mp4")
"""File suffixes :func:`save_animation` can write."""

Policy = Callable[[dict[str, Any], dict[str, dict]], Mapping[str, Any]]
"""``policy(obs, infos) -> actions``, each a dict keyed by the agents still acting."""


def _check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"cannot write an animation with suffix {path.suffix!r} ({path}); use .gif or .mp4"
        )
    return suffix


def _ffmpeg() -> str:
    """The ffmpeg executable matplotlib will run; RuntimeError if there is none."""
    import matplotlib

    exe = shutil.which(str(matplotlib.rcParams["animation.ffmpeg_path"]))
    if exe is None:
        raise RuntimeError(
            "writing .mp4 needs an ffmpeg executable on PATH (or matplotlib's "
            "rcParams['animation.ffmpeg_path']); install ffmpeg or save as .gif"
        )
    return exe


class _AnimationFile:
    """Streams (H, W, 3) uint8 frames into a GIF or MP4 file; frames all have the first's size.

    The format follows the suffix of ``path``; ``fps`` is frames per second of playback.
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.suffix = _check_suffix(self.path)
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        self.fps = float(fps)
        if self.suffix == ".mp4":
            _ffmpeg()
        self._writer: Any = None
        self._image: Any = None
        self._shape: tuple[int, ...] = ()  # the first frame's, set with the writer
        self.frames = 0
        self._temporary: Path | None = None  # written, then renamed onto ``path`` by close()
        self._gif: list[Any] = []  # a GIF's frames, palette images, written by close()

    def add(self, frame: NDArray[np.uint8]) -> None:
        """Append one frame (H, W, 3) or (H, W, 4) uint8."""
        a = np.asarray(frame)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or a.dtype != np.uint8:
            raise ValueError(f"a frame must be (H, W, 3) uint8, got {a.shape} {a.dtype}")
        if self.suffix == ".gif":
            self._add_gif(a)
            return
        if a.shape[2] == 3:  # RGBA uint8 is what matplotlib composites fastest
            a = np.concatenate([a, np.full((*a.shape[:2], 1), 255, np.uint8)], axis=2)
        if self._writer is None:
            self._open(a)
        elif a.shape != self._shape:
            raise ValueError(
                f"frame {self.frames} has shape {a.shape[:2]}, the first {self._shape[:2]}"
            )
        else:
            self._image.set_data(a)
        self._writer.grab_frame()
        self.frames += 1

    def _open(self, first: NDArray[np.uint8]) -> None:
        from matplotlib import animation
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        h, w = first.shape[:2]
        dpi = 100.0
        fig = Figure(figsize=((w + 1e-3) / dpi, (h + 1e-3) / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        # A figure image is pasted pixel for pixel (no resampling), unlike imshow.
        self._image = fig.figimage(first, xo=0, yo=0, origin="upper", resize=False)
        if self.suffix == ".gif":
            # fps is a float on purpose (1 / time_step); matplotlib's stubs say int, its writers
            # take any positive number (and matplotlib itself passes 1000.0 / interval).
            writer: Any = animation.PillowWriter(fps=self.fps)  # type: ignore[arg-type]
        else:
            writer = animation.FFMpegWriter(
                fps=self.fps,  # type: ignore[arg-type]  # as above
                codec="h264",
                extra_args=["-pix_fmt", "yuv420p"],
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._temporary = temporary_beside(self.path)
        writer.setup(fig, str(self._temporary), dpi=dpi)
        self._writer, self._shape = writer, first.shape

    def _add_gif(self, a: NDArray[np.uint8]) -> None:
        """A GIF frame: quantized to a palette at once (PIL's fast octree), kept until close.
        PIL writes the GIF itself, several times faster than matplotlib's writer around it."""
        from PIL import Image

        if self._gif and a.shape[:2] != self._shape[:2]:
            raise ValueError(
                f"frame {self.frames} has shape {a.shape[:2]}, the first {self._shape[:2]}"
            )
        if not self._gif:
            self._shape = a.shape
        image = Image.fromarray(np.ascontiguousarray(a[..., :3]))
        self._gif.append(image.quantize(colors=255, method=Image.Quantize.FASTOCTREE))
        self.frames += 1

    def _close_gif(self) -> Path:
        if not self._gif:
            raise ValueError("no frames to write")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        first, *rest = self._gif
        self._gif = []
        with atomic_path(self.path) as temporary:
            first.save(
                temporary, format="GIF", save_all=True, append_images=rest,
                duration=round(1000.0 / self.fps), loop=0,
            )  # fmt: skip
        return self.path

    def close(self) -> Path:
        """Finish the file and rename it onto ``path``; ValueError if no frame was added."""
        if self.suffix == ".gif":
            return self._close_gif()
        if self._writer is None or self._temporary is None:
            raise ValueError("no frames to write")
        try:
            self._writer.finish()
            publish(self._temporary, self.path)
        finally:
            self._writer = self._image = None
            self.discard()
        return self.path

    def discard(self) -> None:
        """Drop what was written so far (``path`` is left as it was)."""
        self._gif = []
        if self._temporary is not None:
            self._temporary.unlink(missing_ok=True)
            self._temporary = None


def save_animation(
    frames: Sequence[NDArray[np.uint8]] | Iterable[NDArray[np.uint8]], path: str | Path, fps: float
) -> Path:
    """Write ``frames`` (each (H, W, 3) uint8, same size) to ``path`` at ``fps`` frames per s.

    ``.gif`` uses matplotlib's PillowWriter; ``.mp4`` (H.264) its FFMpegWriter.

    Returns the path written.

    Raises:
        ValueError: another suffix, no frames, or frames of different shapes.
        RuntimeError: ``.mp4`` without an ffmpeg executable.
    """
    out = _AnimationFile(path, fps)
    try:
        for frame in frames:
            out.add(frame)
    except BaseException:
        out.discard()
        raise
    if not out.frames:
        raise ValueError("no frames to write")
    return out.close()


def record_episode(
    env: Any,
    policy: Policy | PolicyObject,
    path: str | Path,
    seed: int | None = None,
    max_steps: int | None = None,
    every: int = 1,
    fps: float | None = None,
    progress: bool = False,
    focus: str = "scene",
) -> dict[str, Any]:
    """Run one episode of ``env`` with ``policy`` and write its animation to ``path``.

    ``env`` (an ``OrcaParallelEnv`` made with ``render_mode="rgb_array"``) is reset with
    ``seed``. ``policy`` is a policy object (:class:`orca_env.env.policy.Policy`, e.g. from
    ``baselines.make_policy``: reset with ``context_of(env, policy)`` and ``seed`` after the
    env, then ``policy.act(obs, infos)`` every step, the episode ``baselines.run_episode``
    runs) or a function ``policy(obs, infos)``; either gets the observations and infos of the
    agents still acting and returns their actions. One frame is rendered at reset, after every
    ``every``-th step and after the last, and played back at ``fps`` frames per second (default
    ``env.metadata["render_fps"] / every``: real time). Robots in contact this step are drawn
    with a red rim. ``focus="robots"`` frames the view on the robots' paths, starts and goals
    (obstacles beyond are clipped); ``"scene"`` (default) on everything the scene holds, as
    ``env.render()`` does. ``progress`` shows a progress bar over the steps. Stops when the
    episode ends or after ``max_steps`` steps.

    Returns the ``"episode_metrics"`` of of the last infos (``{}`` if the episode did not end).

    Raises:
        ValueError: ``env.render_mode`` is not ``"rgb_array"``, or a bad suffix.
        RuntimeError: ``.mp4`` without ffmpeg (checked before the episode runs).
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError(
            f"record_episode needs an env made with render_mode='rgb_array', "
            f"got {getattr(env, 'render_mode', None)!r}"
        )
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"max_steps must be >= 0 or None, got {max_steps!r}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    out = _AnimationFile(
        path, fps if fps is not None else env.metadata.get("render_fps", 20) / every
    )
    renderer = Renderer(env, focus=focus)
    obs, infos = env.reset(seed=seed)
    if isinstance(policy, PolicyObject):
        policy.reset(context_of(env, policy), seed=seed)
        act: Policy = policy.act
    else:
        act = policy
    steps = 0
    from tqdm import tqdm

    total = env.max_cycles if max_steps is None else min(max_steps, env.max_cycles)
    bar = tqdm(total=total, desc="recording", unit="step", disable=not progress, leave=False)
    try:
        out.add(renderer.render("rgb_array"))  # type: ignore[arg-type]
        while env.agents and (max_steps is None or steps < max_steps):
            live = list(env.agents)
            actions = act({a: obs[a] for a in live}, {a: infos[a] for a in live})
            obs, _, _, _, infos = env.step({a: v for a, v in actions.items() if a in live})
            steps += 1
            bar.update()
            last = not env.agents or (max_steps is not None and steps >= max_steps)
            if steps % every == 0 or last:
                out.add(renderer.render("rgb_array"))  # type: ignore[arg-type]
    except BaseException:
        out.discard()
        raise
    finally:
        bar.close()
        renderer.close()
    out.close()
    for info in infos.values():
        if EPISODE_METRICS_KEY in info:
            return dict(info[EPISODE_METRICS_KEY])
    return {}
