"""The trade-off figure of a bench scene: its data (the Pareto front), its errors and its files."""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from orca_env.plotting import FRONT_DPI, FRONT_FIGSIZE, front_points, plot_front

ROOT = Path(__file__).resolve().parents[1]
LEADERBOARD = ROOT / "docs" / "leaderboard" / "main.json"


def row(
    policy: str,
    time: float | None,
    rate: float,
    *,
    success: float = 1.0,
    fair: bool = True,
    scene: str = "s",
) -> dict[str, Any]:
    """A bench row with the keys the figure reads."""
    return {
        "scene": scene,
        "policy": policy,
        "fair": fair,
        "episodes": 20,
        "collision_rate": rate,
        "collision_rate_1mm": rate,
        "collision_rate_1mm_ci95": [max(rate - 0.1, 0.0), min(rate + 0.1, 1.0)],
        "success_rate": success,
        "mean_completion_time": time,
        "stuck_rate": 0.0,
    }


HAND = [
    row("a", 10.0, 0.5),
    row("b", 12.0, 0.2),
    row("c", 13.0, 0.5),  # dominated by a and b
    row("a_twin", 10.0, 0.5),  # ties a exactly: neither dominates, both on the front
    row("e", 11.0, 0.5),  # same rate as a, slower: dominated
    row("f", 12.0, 0.3),  # same time as b, more collisions: dominated
    row("oracle", 5.0, 0.0, fair=False),  # dominates every fair point, but is not fair
    row("stuck:margin=0.5", None, 0.0, success=0.0),  # nothing completed: no time
    row("slow_safe", 20.0, 0.0, success=0.25),
]


def leaderboard_rows() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = json.loads(LEADERBOARD.read_text(encoding="utf-8"))
    return rows


def test_front_on_hand_made_rows() -> None:
    points = front_points(HAND)
    assert [p["policy"] for p in points] == [r["policy"] for r in HAND]
    on = {p["policy"] for p in points if p["on_front"]}
    assert on == {"a", "a_twin", "b", "slow_safe"}
    by = {p["policy"]: p for p in points}
    assert by["stuck:margin=0.5"]["time"] is None
    assert by["oracle"]["fair"] is False and by["oracle"]["on_front"] is False
    assert by["slow_safe"]["success"] == 0.25
    assert (by["b"]["rate"], by["b"]["low"], by["b"]["high"]) == pytest.approx((0.2, 0.1, 0.3))
    assert set(by["a"]) == {"policy", "time", "rate", "low", "high", "success", "fair", "on_front"}


def test_front_ignores_unfair_and_timeless_rows_as_dominators() -> None:
    # Without the oracle and the no-completion row the front is the same: neither dominates.
    fair_timed = [r for r in HAND if r["fair"] and r["mean_completion_time"] is not None]
    on = {p["policy"] for p in front_points(fair_timed) if p["on_front"]}
    assert on == {"a", "a_twin", "b", "slow_safe"}
    # An unfair row alone, or a row without a time alone, is never on the front.
    assert not front_points([row("o", 1.0, 0.0, fair=False)])[0]["on_front"]
    assert not front_points([row("n", None, 0.0)])[0]["on_front"]
    assert front_points([row("only", 3.0, 1.0)])[0]["on_front"]


def test_front_of_the_committed_scene3_rows() -> None:
    points = front_points(leaderboard_rows(), "scene3")
    fair = [p for p in points if p["fair"] and p["time"] is not None]

    def dominated(p: dict[str, Any]) -> bool:  # brute force, the definition
        return any(
            q["time"] <= p["time"]
            and q["rate"] <= p["rate"]
            and (q["time"], q["rate"])
            != (
                p["time"],
                p["rate"],
            )
            for q in fair
        )

    assert [p["on_front"] for p in points] == [p in fair and not dominated(p) for p in points]
    assert any(p["on_front"] for p in points)
    assert not next(p for p in points if p["policy"] == "orca_oracle")["on_front"]
    assert {p["policy"] for p in points} == {
        "greedy",
        "orca",
        "orca_kf",
        "orca_cvkf",
        "apf",
        "orca_oracle",
    }


def test_scene_errors_name_the_scenes(tmp_path: Path) -> None:
    rows = [*HAND, row("a", 4.0, 0.1, scene="other")]
    with pytest.raises(ValueError, match=r"several scenes \(s, other\)"):
        front_points(rows)
    with pytest.raises(ValueError, match=r"several scenes \(s, other\)"):
        plot_front(rows, tmp_path / "x.png")
    with pytest.raises(ValueError, match=r"'nowhere'.*scenes present: s, other"):
        plot_front(rows, tmp_path / "x.png", scene="nowhere")
    with pytest.raises(ValueError, match="no bench rows"):
        front_points([])
    with pytest.raises(ValueError, match="'a' appears twice in scene 's'"):
        front_points([*HAND, row("a", 9.0, 0.0)])
    assert not (tmp_path / "x.png").exists()
    # Choosing a scene among several works.
    assert [p["policy"] for p in front_points(rows, "other")] == ["a"]


def test_png_of_scene3_is_a_real_image(tmp_path: Path) -> None:
    from matplotlib.image import imread

    pyplot_before = "matplotlib.pyplot" in sys.modules
    out = plot_front(leaderboard_rows(), tmp_path / "fig" / "scene3.png", scene="scene3")
    assert out == tmp_path / "fig" / "scene3.png"
    image = imread(out)
    height, width = round(FRONT_FIGSIZE[1] * FRONT_DPI), round(FRONT_FIGSIZE[0] * FRONT_DPI)
    assert image.shape == (height, width, 4)
    rgb = image[..., :3]
    drawn = np.any(rgb < 0.9, axis=-1)
    assert 0.02 < drawn.mean() < 0.6  # not blank, not a solid fill
    # Every policy of the scene has its colour (tab10, in row order) in the image somewhere.
    from matplotlib import colormaps

    for colour in colormaps["tab10"](np.arange(6))[:, :3]:
        assert np.any(np.all(np.abs(rgb - colour) < 0.03, axis=-1)), colour
    if not pyplot_before:
        assert "matplotlib.pyplot" not in sys.modules


def test_svg_and_rows_without_completion(tmp_path: Path) -> None:
    svg = plot_front(HAND, str(tmp_path / "hand.svg"), title="hand-made rows")
    assert isinstance(svg, Path)
    assert ET.parse(svg).getroot().tag.endswith("svg")
    # A scene in which nothing completed at all still draws (the no-completion band only).
    nothing = [row("x", None, 0.2, success=0.0), row("y", None, 0.0, success=0.0, fair=False)]
    assert all(not p["on_front"] for p in front_points(nothing))
    assert plot_front(nothing, tmp_path / "nothing.png").stat().st_size > 0


def test_labels_do_not_overlap_in_a_cluster() -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.text import Annotation, Text

    from orca_env.plotting import _place_labels

    fig = Figure(figsize=(6.0, 4.0), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(0.0, 10.0)
    ax.set_ylim(-0.02, 1.02)
    xy = [(5.0 + 0.05 * k, 0.5 + 0.01 * k) for k in range(6)]
    texts = [f"orca_cvkf:margin=0.{k}" for k in range(6)]
    _place_labels(ax, xy, texts, [100.0] * 6, ["k"] * 6, [])
    canvas.draw()
    renderer = canvas.get_renderer()
    # The text alone (an annotation's own extent includes its leader line).
    boxes = [Text.get_window_extent(a, renderer) for a in ax.texts if isinstance(a, Annotation)]
    assert len(boxes) == 6
    inside = ax.get_window_extent(renderer)
    radius = 0.5 * np.sqrt(100.0) * fig.dpi / 72.0  # px
    for i, box in enumerate(boxes):
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1, texts[i]
        assert inside.y0 <= box.y0 and box.y1 <= inside.y1, texts[i]
        for j in range(i):
            assert not box.overlaps(boxes[j]), (texts[i], texts[j])
        for x, y in ax.transData.transform(xy):
            gap_x = max(box.x0 - x, 0.0, x - box.x1)
            gap_y = max(box.y0 - y, 0.0, y - box.y1)
            assert np.hypot(gap_x, gap_y) > radius, texts[i]


def test_cli_plot_front_draws_each_scene_of_the_rows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from orca_env.cli import main

    rows = tmp_path / "rows.json"
    rows.write_text(json.dumps(HAND + [{**r, "scene": "other"} for r in HAND]))
    assert main(["plot-front", str(rows), "--out", str(tmp_path / "fig")]) == 0
    written = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert written == ["front_other.png", "front_s.png"]
    args = ["plot-front", str(rows), "--out", str(tmp_path), "--scenes", "s", "--format", "svg"]
    assert main(args) == 0
    assert (tmp_path / "front_s.svg").is_file()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["plot-front", str(rows), "--out", str(tmp_path), "--scenes", "nope"])
    assert "'nope' has no rows here" in capsys.readouterr().err
