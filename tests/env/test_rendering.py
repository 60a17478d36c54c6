"""Rendering, trajectory figures and episode animations (headless, Agg)."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from orca_env.env import rendering
from orca_env.env.parallel import OrcaParallelEnv
from orca_env.env.recording import record_episode, save_animation
from orca_env.env.rendering import Renderer, trajectory_figure
from orca_env.scenes.spec import DynamicObstacleSpec, Scene, TaskSpec


def small_scene() -> Scene:
    """Three robots crossing a 4 m x 4 m area past a square, with one bouncing red disc."""
    starts = np.array([[-1.5, -1.0], [-1.5, 0.0], [-1.5, 1.0]])
    goals = np.array([[1.5, 1.0], [1.5, 0.0], [1.5, -1.0]])
    square = np.array([[-0.2, -0.45], [0.2, -0.45], [0.2, -0.15], [-0.2, -0.15]])
    bouncer = DynamicObstacleSpec(
        motion="bounce",
        radius=0.15,
        max_speed=0.8,
        start=np.array([0.0, 1.2]),
        velocity=np.array([0.6, -0.3]),
        area=np.array([-2.0, -2.0, 2.0, 2.0]),
    )
    return Scene(
        id="render_test",
        version=0,
        description="rendering test scene",
        source="<test>",
        time_step=0.1,
        max_cycles=120,
        starts=starts,
        radius=0.1,
        max_speed=0.94,
        task=TaskSpec(kind="goto", goals=goals, goal_tolerance=0.05),
        obstacles=(square,),
        dynamic_obstacles=(bouncer,),
        noise_std=0.0,
    )


def make_env(render_mode: str | None = "rgb_array") -> OrcaParallelEnv:
    return OrcaParallelEnv(small_scene(), render_mode=render_mode)


def pref_policy(obs: dict[str, Any], infos: dict[str, dict]) -> dict[str, np.ndarray]:
    """Each robot drives at its preferred velocity (no avoidance)."""
    return {a: np.asarray(infos[a]["measurement"].pref_velocity) for a in obs}


def step(env: OrcaParallelEnv, infos: dict[str, dict]) -> dict[str, dict]:
    _, _, _, _, infos = env.step(pref_policy({a: None for a in env.agents}, infos))
    return infos


def to_pixel(renderer: Renderer, xy: np.ndarray) -> tuple[int, int]:
    """(row, column) of the point ``xy`` (m) in the renderer's frame."""
    x0, x1, y0, y1 = renderer._limits
    col = (xy[0] - x0) / (x1 - x0) * renderer.width
    row = (y1 - xy[1]) / (y1 - y0) * renderer.height
    return int(row), int(col)


def test_rgb_array_shape_dtype_and_changes_between_steps() -> None:
    env = make_env()
    _, infos = env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray)
    assert first.shape == (480, 480, 3) and first.dtype == np.uint8
    frames = [first]
    for _ in range(5):
        infos = step(env, infos)
        frames.append(env.render())
    for a, b in itertools.pairwise(frames):
        assert a.shape == b.shape == (480, 480, 3)
        assert (a != b).any()
    env.close()


def test_custom_frame_size() -> None:
    env = make_env()
    env.reset(seed=0)
    frame = Renderer(env, width=321, height=207).render("rgb_array")
    assert frame is not None and frame.shape == (207, 321, 3)


def test_frame_shows_obstacles_robots_and_dynamic_discs() -> None:
    env = make_env()
    env.reset(seed=0)
    renderer = Renderer(env)
    frame = renderer.render("rgb_array").astype(int)
    r, c = to_pixel(renderer, np.array([0.0, -0.3]))  # inside the square
    assert abs(frame[r, c, 0] - frame[r, c, 2]) < 10 and 100 < frame[r, c, 0] < 200  # grey
    r, c = to_pixel(renderer, env.world.dynamic.positions[0])
    red, green, blue = frame[r, c]
    assert red > 150 and green < 100 and blue < 100
    r, c = to_pixel(renderer, env.world.positions[1])
    assert (frame[r, c] < 240).any()  # a coloured disc, not the white background


def test_reset_redraws_the_same_start_frame() -> None:
    env = make_env()
    _, infos = env.reset(seed=3)
    start = env.render()
    for _ in range(8):
        infos = step(env, infos)
        env.render()
    env.reset(seed=3)
    again = env.render()
    assert np.array_equal(start, again)


def test_no_figure_leak() -> None:
    before = plt.get_fignums()
    for _ in range(3):
        env = make_env()
        _, infos = env.reset(seed=0)
        for _ in range(10):
            env.render()
            infos = step(env, infos)
        env.close()
        env.close()  # closing twice is harmless
        assert plt.get_fignums() == before
    renderer = Renderer(env)
    env.reset(seed=1)
    for _ in range(20):
        renderer.render("rgb_array")
    renderer.close()
    assert plt.get_fignums() == before


def test_render_after_close_reopens() -> None:
    env = make_env()
    env.reset(seed=0)
    env.render()
    env.close()
    assert env.render().shape == (480, 480, 3)
    env.close()


def test_bad_render_mode() -> None:
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="render mode"):
        Renderer(env).render("ansi")


def test_save_animation_gif(tmp_path: Path) -> None:
    frames = []
    for k in range(6):
        f = np.full((40, 60, 3), 255, np.uint8)
        f[10:20, 5 * k : 5 * k + 10] = (200, 30, 30)
        frames.append(f)
    out = save_animation(frames, tmp_path / "sub" / "moving.gif", fps=10)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.size == (60, 40) and im.n_frames == 6
        im.seek(3)
        assert np.array_equal(np.asarray(im.convert("RGB")), frames[3])


def test_save_animation_rejects_bad_input(tmp_path: Path) -> None:
    frame = np.zeros((16, 16, 3), np.uint8)
    with pytest.raises(ValueError, match=r"\.avi"):
        save_animation([frame, frame], tmp_path / "clip.avi", fps=10)
    with pytest.raises(ValueError, match="no frames"):
        save_animation([], tmp_path / "empty.gif", fps=10)
    with pytest.raises(ValueError, match="shape"):
        save_animation([frame, np.zeros((8, 8, 3), np.uint8)], tmp_path / "mixed.gif", fps=10)
    with pytest.raises(ValueError, match="uint8"):
        save_animation([frame.astype(float)], tmp_path / "float.gif", fps=10)


def test_mp4_without_ffmpeg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shutil, "which", lambda *_a, **_k: None)
    frame = np.zeros((16, 16, 3), np.uint8)
    with pytest.raises(RuntimeError, match=r"ffmpeg.*\.gif"):
        save_animation([frame, frame], tmp_path / "clip.mp4", fps=10)
    env = make_env()
    with pytest.raises(RuntimeError, match="ffmpeg"):
        record_episode(env, pref_policy, tmp_path / "ep.mp4", seed=0)
    assert not (tmp_path / "clip.mp4").exists()


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="no ffmpeg executable")
def test_save_animation_mp4(tmp_path: Path) -> None:
    frames = [np.full((32, 48, 3), 20 * k, np.uint8) for k in range(5)]
    out = save_animation(frames, tmp_path / "clip.mp4", fps=5)
    assert out.stat().st_size > 0


def test_record_episode_gif(tmp_path: Path) -> None:
    env = make_env()
    metrics = record_episode(env, pref_policy, tmp_path / "episode.gif", seed=0)
    assert metrics and "collisions" in metrics and "success" in metrics
    steps = len(env.trajectory) - 1
    with Image.open(tmp_path / "episode.gif") as im:
        assert im.format == "GIF" and im.size == (480, 480)
        assert 1 < im.n_frames <= steps + 1
    env.close()


def test_record_episode_max_steps_and_render_mode(tmp_path: Path) -> None:
    env = make_env()
    assert record_episode(env, pref_policy, tmp_path / "short.gif", seed=0, max_steps=4) == {}
    assert len(env.trajectory) == 5
    with Image.open(tmp_path / "short.gif") as im:
        assert im.n_frames == 5
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(make_env(None), pref_policy, tmp_path / "none.gif")
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(make_env("human"), pref_policy, tmp_path / "human.gif")


def test_record_episode_takes_a_policy_object(tmp_path: Path) -> None:
    """A policy object is reset and run as ``baselines.run_episode`` does: the same episode."""
    from baselines import make_policy, run_episode
    from orca_env.env.parallel import parallel_env

    options = {"max_cycles": 60, "noise_std": 0.01}
    expected = run_episode(parallel_env("scene1", **options), make_policy("orca"), seed=5)
    env = parallel_env("scene1", render_mode="rgb_array", **options)
    returned = record_episode(env, make_policy("orca"), tmp_path / "orca.gif", seed=5)
    recorded = env.episode_metrics()
    assert recorded == {
        k: v for k, v in expected.items() if k not in ("steps", "robots", "max_speed")
    }
    assert returned == recorded and len(env.trajectory) - 1 == expected["steps"]
    env.close()


def test_trajectory_figure_png(tmp_path: Path) -> None:
    env = make_env()
    _, infos = env.reset(seed=0)
    env.render()
    for _ in range(15):
        infos = step(env, infos)
        env.render()
    renderer = env._renderer
    assert renderer.dynamic_trajectory().shape == (16, 1, 2)
    out = trajectory_figure(env, tmp_path / "figs" / "traj.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(out) as im:
        assert im.size[0] > 100 and im.size[1] > 100
    # Without a renderer (no obstacle history): still a figure.
    env2 = make_env(None)
    _, infos = env2.reset(seed=0)
    for _ in range(3):
        infos = step(env2, infos)
    out2 = trajectory_figure(env2, tmp_path / "plain.png", title="plain")
    assert out2.read_bytes()[:4] == b"\x89PNG"
    assert plt.get_fignums() == []


def test_dynamic_history_complete_when_steps_skipped() -> None:
    """The env records obstacle paths itself, so skipped frames lose nothing."""
    env = make_env()
    _, infos = env.reset(seed=0)
    env.render()
    infos = step(env, infos)
    infos = step(env, infos)
    env.render()
    history = env._renderer.dynamic_trajectory()
    assert history is not None and history.shape[0] == 3
    np.testing.assert_array_equal(history, env.dynamic_trajectory)


def test_human_mode_headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not rendering._interactive_backend()
    before = plt.get_fignums()
    env = make_env("human")
    with pytest.warns(RuntimeWarning, match="display"):
        _, infos = env.reset(seed=0)  # reset() renders in human mode
    assert env.render() is None
    for _ in range(3):
        infos = step(env, infos)  # step() renders in human mode
    assert env.render() is None
    env.close()
    assert plt.get_fignums() == before


@pytest.mark.filterwarnings("ignore:.*non-interactive:UserWarning")
def test_human_mode_window_is_closed(monkeypatch: pytest.MonkeyPatch) -> None:
    """The window path, run on Agg as if it were interactive: one figure, freed by close()."""
    monkeypatch.setattr(rendering, "_interactive_backend", lambda: True)
    before = plt.get_fignums()
    env = make_env("human")
    env.metadata["render_fps"] = 1000  # do not pace the test at real time
    _, infos = env.reset(seed=0)
    assert env.render() is None
    for _ in range(3):
        infos = step(env, infos)
    assert len(plt.get_fignums()) == len(before) + 1
    image = env._renderer._window_image.get_array()
    assert image.shape == (480, 480, 3)
    env.close()
    assert plt.get_fignums() == before


def _marks(figure: object) -> dict[str, int]:
    """Contact markers per kind, and closest-approach lines, in a figure's axes."""
    counts: dict[str, int] = {}
    for artist in figure.axes[0].collections:  # type: ignore[attr-defined]
        gid = artist.get_gid() or ""
        if gid.startswith("contact-"):
            counts[gid.removeprefix("contact-")] = len(artist.get_offsets())
        elif gid == "approach":
            counts["approach"] = len(artist.get_segments())
    return counts


@pytest.mark.parametrize(
    ("scene", "policy", "seed"),
    [("scene3", "greedy", 0), ("scene2", "orca", 2), ("scene3_erratic", "orca_kf", 2)],
)
def test_the_figure_marks_every_contact_the_metrics_count(
    scene: str, policy: str, seed: int
) -> None:
    from baselines import make_policy, run_episode
    from orca_env.env.rendering import episode_figure

    env = OrcaParallelEnv(scene)
    metrics = run_episode(env, make_policy(policy), seed=seed)
    marks = _marks(episode_figure(env))
    expected = {kind: n for kind, n in metrics["collisions"].items() if n}
    assert expected and {k: v for k, v in marks.items() if k != "approach"} == expected
    labels = [t.get_text() for t in episode_figure(env).axes[0].get_legend().get_texts()]
    assert "robot path" in labels and "static obstacle" in labels
    assert all(f"contact, robot-{k}" in " ".join(labels) for k in expected if k != "robot")


def test_a_clean_episode_has_no_contact_marker_and_shows_close_approaches() -> None:
    from baselines import make_policy, run_episode
    from orca_env.env.rendering import episode_figure

    env = OrcaParallelEnv("scene3")
    metrics = run_episode(env, make_policy("orca_cvkf"), seed=0)
    assert not metrics["collided"]
    marks = _marks(episode_figure(env))
    assert set(marks) <= {"approach"} and marks.get("approach", 0) > 0


def test_gif_frames_every_k_steps_at_real_time_and_focused_on_the_robots(tmp_path: Path) -> None:
    from baselines import make_policy

    env = OrcaParallelEnv("scene3", render_mode="rgb_array", max_cycles=21)
    record_episode(env, make_policy("orca"), tmp_path / "e.gif", seed=0, every=2, focus="robots")
    with Image.open(tmp_path / "e.gif") as gif:
        assert gif.n_frames == 1 + 10 + 1  # reset, every 2nd step, the last (21st)
        assert gif.info["duration"] == 100  # 20 Hz scene / 2: 10 frames a second
    record_episode(env, make_policy("orca"), tmp_path / "f.gif", seed=0, every=3, fps=4)
    with Image.open(tmp_path / "f.gif") as gif:
        assert gif.n_frames == 1 + 7 and gif.info["duration"] == 250
    wide, close = rendering.Renderer(env), rendering.Renderer(env, focus="robots")
    wide.render("rgb_array"), close.render("rgb_array")
    span = lambda limits: limits[1] - limits[0]  # noqa: E731
    assert span(close._limits) < 0.8 * span(wide._limits)
    with pytest.raises(ValueError, match="every must be an integer >= 1"):
        record_episode(env, make_policy("orca"), tmp_path / "g.gif", every=0)


def test_frames_rim_the_robots_in_contact_in_red() -> None:
    from baselines import make_policy
    from orca_env.env.policy import context_of

    env = OrcaParallelEnv("scene3", render_mode="rgb_array")
    policy = make_policy("greedy")
    obs, infos = env.reset(seed=0)
    policy.reset(context_of(env, policy), seed=0)
    renderer = rendering.Renderer(env)

    def red_pixels() -> int:
        frame = renderer.render("rgb_array").astype(int)  # type: ignore[union-attr]
        return int(((frame[..., 0] > 200) & (frame[..., 1] < 30) & (frame[..., 2] < 30)).sum())

    assert red_pixels() == 0
    while env.agents and not env.episode_metrics()["collided"]:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    assert env.episode_metrics()["collided"] and red_pixels() > 20
