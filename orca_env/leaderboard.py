"""The leaderboard built from submissions (``orca-env leaderboard``).

Every table of the board comes from submission files (:mod:`orca_env.submission`), the
project's own baselines as much as anyone's: the rows as submitted (the bench table of
:func:`orca_env.reporting.format_markdown`), and per scene the paired comparison of every
policy with a reference policy on the same episodes (:func:`orca_env.compare.compare_cells`),
which is what "A beats B" rests on. The submissions must share the bench seed, the episode
count and the environment options, so that every policy of a scene met the same episodes.

:func:`board_markdown` writes the board as markdown; :func:`board_html` as one static HTML
file (sortable tables, the paired comparisons, the trade-off figure of each scene and any
pictures given, all inside the file).
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orca_env.compare import compare_cells, format_comparison
from orca_env.records import merge_documents
from orca_env.reporting import format_markdown
from orca_env.submission import read_submission

DEFAULT_REFERENCE = "orca_cvkf"
"""The reference of the paired comparisons where a scene has it: the best fair scripted policy
of the committed leaderboard; elsewhere the scene's first policy."""


@dataclass(frozen=True)
class Board:
    """The leaderboard of some submissions.

    Attributes:
        sources: per submission, its path and its document (:func:`read_submission`).
        rows: every row, grouped by scene (scenes in order of first appearance), each scene's
            rows in submission order.
        comparisons: per scene with at least two policies, :func:`compare_cells`' result of
            every policy against the scene's reference.
    """

    sources: list[tuple[str, dict[str, Any]]]
    rows: list[dict[str, Any]]
    comparisons: list[dict[str, Any]]


def build_board(paths: Sequence[str | Path], reference: str | None = None) -> Board:
    """The board of the submissions in ``paths``; ``reference``: the policy every other is
    compared with (default :data:`DEFAULT_REFERENCE` where a scene has it, else the scene's
    first policy).

    Raises:
        ValueError: no file, a file that is not a submission, submissions with another seed,
            episode count or options than the first (not the same episodes), a scene x policy
            in two submissions, or a ``reference`` that no scene has; the message names the
            file.
    """
    if not paths:
        raise ValueError("leaderboard: no submission files")
    sources = [(str(p), read_submission(p)) for p in paths]
    merged = merge_documents(sources)  # the same episodes, no scene x policy twice
    first = sources[0][1]
    scenes = list(dict.fromkeys(s for _, d in sources for s in d["scenes"]))
    rows = [r for s in scenes for _, d in sources for r in d["rows"] if r["scene"] == s]
    cells = merged["cells"]
    if reference is not None and not any(c["policy"] == reference for c in cells):
        raise ValueError(f"--reference {reference!r}: no submission has this policy")
    comparisons = []
    for scene in scenes:
        policies = [c["policy"] for c in cells if c["scene"] == scene]
        if len(policies) < 2:
            continue
        mine = reference if reference in policies else None
        if mine is None:
            mine = DEFAULT_REFERENCE if DEFAULT_REFERENCE in policies else policies[0]
        comparisons.append(
            compare_cells(
                cells, scene, policies, mine, seed=first["seed"], options=first["options"]
            )
        )
    return Board(sources, rows, comparisons)


def _provenance(board: Board, verified: Collection[str]) -> list[str]:
    """One markdown bullet per submission: its file, orca-env version, command, files, and
    whether this build reran it (its path in ``verified``)."""
    lines = []
    for path, document in board.sources:
        check = (
            "verified by a byte-identical rerun"
            if path in verified
            else "not rerun by this build (orca-env verify checks it)"
        )
        files = [
            f"`{name}` (SHA-256 {digest[:12]}...)"
            for spec_files in document["files"].values()
            for name, digest in spec_files.items()
        ]
        lines.append(
            f"- `{path}`: made by `{document['command']}` (orca-env {document['orca_env']})"
            + (f"; policy files {', '.join(files)}" if files else "")
            + f"; {check}"
        )
    return lines


def board_markdown(board: Board, command: str, verified: Collection[str] = ()) -> str:
    """The board as markdown: where it comes from (the command, each submission, whether this
    build reran it: its path in ``verified``), the bench table of every row, and the paired
    comparisons."""
    first = board.sources[0][1]
    lines = [
        f"Built by `{command}` from {len(board.sources)} submission(s), bench seed "
        f"{first['seed']}, {first['episodes']} episodes a cell:",
        "",
        *_provenance(board, verified),
        "",
        format_markdown(board.rows),
    ]
    if board.comparisons:
        lines += ["", "\n\n".join(format_comparison(r) for r in board.comparisons)]
    return "\n".join(lines) + "\n"


HTML_COLUMNS: tuple[tuple[str, str], ...] = (
    ("scene", "text"),
    ("policy", "text"),
    ("episodes", "number"),
    ("> 1 mm", "number"),
    ("> 1 mm 95 % CI", "text"),
    ("any contact", "number"),
    ("dynamic", "number"),
    ("success", "number"),
    ("safe success", "number"),
    ("safe success 95 % CI", "text"),
    ("mean completion (s)", "number"),
    ("min separation (m)", "number"),
    ("max depth (mm)", "number"),
    ("stuck", "number"),
)
"""The columns of the HTML page's table: title and how it sorts."""


def _html_cells(row: Mapping[str, Any]) -> list[tuple[str, float | None]]:
    """A row's cells for the HTML table: (shown text, sort value)."""

    def rate(key: str) -> tuple[str, float]:
        return f"{row[key]:.3f}", float(row[key])

    def interval(key: str) -> tuple[str, None]:
        low, high = row[f"{key}_ci95"]
        return f"[{low:.3f}, {high:.3f}]", None

    def maybe(value: float | None, spec: str, scale: float = 1.0) -> tuple[str, float | None]:
        if value is None:
            return "-", None
        return format(scale * value, spec), scale * float(value)

    policy = str(row["policy"]) + ("" if row["fair"] else " *")
    return [
        (str(row["scene"]), None),
        (policy, None),
        (str(row["episodes"]), float(row["episodes"])),
        rate("collision_rate_1mm"),
        interval("collision_rate_1mm"),
        rate("collision_rate"),
        rate("dynamic_collision_rate"),
        rate("success_rate"),
        rate("safe_success_rate"),
        interval("safe_success_rate"),
        maybe(row["mean_completion_time"], ".2f"),
        maybe(row["min_separation"], ".3f"),
        maybe(row["max_penetration"], ".1f", 1000.0),
        rate("stuck_rate"),
    ]


def _table_html(rows: Sequence[Mapping[str, Any]]) -> str:
    head = "".join(
        f'<th data-type="{kind}" tabindex="0">{html.escape(title)}</th>'
        for title, kind in HTML_COLUMNS
    )
    body = []
    for row in rows:
        cells = []
        for text, value in _html_cells(row):
            sort = "" if value is None else f' data-value="{value!r}"'
            cells.append(f"<td{sort}>{html.escape(text)}</td>")
        scene, key = html.escape(str(row["scene"])), html.escape(f"{row['scene']}|{row['policy']}")
        body.append(f'<tr data-scene="{scene}" data-key="{key}">{"".join(cells)}</tr>')
    return (
        f'<table class="sortable" id="rows"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table>"
    )


def _markdown_table_html(text: str) -> str:
    """A markdown table (a comparison's) as an HTML table, sortable as text; the lines around
    it as paragraphs."""
    out, rows = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if not all(set(c) <= set("-:") for c in cells):
                rows.append(cells)
            continue
        if rows:
            out.append(_simple_table(rows))
            rows = []
        if line.strip():
            out.append(f"<p>{html.escape(line.replace('`', ''))}</p>")
    if rows:
        out.append(_simple_table(rows))
    return "\n".join(out)


def _simple_table(rows: list[list[str]]) -> str:
    head = "".join(f'<th data-type="text" tabindex="0">{html.escape(c)}</th>' for c in rows[0])
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c.replace('`', ''))}</td>" for c in r) + "</tr>"
        for r in rows[1:]
    )
    return f'<table class="sortable"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _png_data(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _front_png(board: Board, scene: str) -> bytes | None:
    """The trade-off figure of ``scene`` as PNG bytes (None with fewer than two rows)."""
    from orca_env.plotting import plot_front

    mine = [r for r in board.rows if r["scene"] == scene]
    if len(mine) < 2:
        return None
    with tempfile.TemporaryDirectory() as folder:
        return plot_front(mine, Path(folder) / "front.png", scene=scene).read_bytes()


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
td:first-child, td:nth-child(2), th { text-align: left; }
th { background: #f2f2f2; cursor: pointer; user-select: none; }
th[aria-sort="ascending"]::after { content: " \\25B2"; }
th[aria-sort="descending"]::after { content: " \\25BC"; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
code { background: #f5f5f5; padding: 0 0.2em; }
"""

_SCRIPT = """
function sortTable(table, column, descending) {
  const body = table.tBodies[0];
  const kind = table.tHead.rows[0].cells[column].dataset.type;
  const key = (row) => {
    const cell = row.cells[column];
    if (kind === "number") {
      const v = cell.dataset.value;
      return v === undefined ? (descending ? -Infinity : Infinity) : parseFloat(v);
    }
    return cell.textContent;
  };
  const rows = Array.from(body.rows).map((row, i) => [key(row), i, row]);
  rows.sort((a, b) => {
    const order = a[0] < b[0] ? -1 : a[0] > b[0] ? 1 : a[1] - b[1];
    return descending && a[0] !== b[0] ? -order : order;
  });
  rows.forEach((entry) => body.appendChild(entry[2]));
  const state = descending ? "descending" : "ascending";
  Array.from(table.tHead.rows[0].cells).forEach((th, i) =>
    th.setAttribute("aria-sort", i === column ? state : "none"));
}
document.querySelectorAll("table.sortable").forEach((table) => {
  Array.from(table.tHead.rows[0].cells).forEach((th, column) => {
    const sort = () => sortTable(table, column, th.getAttribute("aria-sort") === "ascending");
    th.addEventListener("click", sort);
    th.addEventListener("keydown", (e) => { if (e.key === "Enter") sort(); });
  });
});
const filter = document.getElementById("scene-filter");
filter.addEventListener("change", () => {
  document.querySelectorAll("#rows tbody tr").forEach((row) => {
    row.hidden = filter.value !== "" && row.dataset.scene !== filter.value;
  });
});
"""
"""The page's own script: click (or Enter on) a column title to sort by it, again to reverse;
a scene menu that filters the rows. A self-check, run when the page's address ends in
``#selftest``, sorts every column and writes what it found into ``#selftest`` (the tests read
it with a headless browser)."""

_SELFTEST = """
window.addEventListener("load", () => {
  if (location.hash !== "#selftest") return;
  const report = { errors: window.__errors || [], tables: 0, sorted: [], images: [] };
  document.querySelectorAll("table.sortable").forEach((table) => {
    report.tables += 1;
    const heads = table.tHead.rows[0].cells;
    for (let c = 0; c < heads.length; c++) {
      heads[c].click();
      const values = Array.from(table.tBodies[0].rows).map((r) =>
        heads[c].dataset.type === "number" && r.cells[c].dataset.value !== undefined
          ? parseFloat(r.cells[c].dataset.value) : null);
      const numbers = values.filter((v) => v !== null);
      const ascending = numbers.every((v, i) => i === 0 || numbers[i - 1] <= v);
      const order = Array.from(table.tBodies[0].rows).map((r) =>
        r.dataset.key || r.cells[0].textContent);
      report.sorted.push({ table: table.id, column: heads[c].textContent,
                           ascending: ascending, state: heads[c].getAttribute("aria-sort"),
                           order: order });
    }
  });
  document.querySelectorAll("img").forEach((img) =>
    report.images.push({ alt: img.alt, width: img.naturalWidth }));
  document.getElementById("selftest").textContent = JSON.stringify(report);
});
"""


def board_html(
    board: Board,
    command: str,
    verified: Collection[str] = (),
    pictures: Sequence[str | Path] = (),
    fronts: bool = True,
) -> str:
    """The board as one static HTML page: provenance, the sortable table of every row (a scene
    menu filters it), the paired comparisons, the trade-off figure of each scene (``fronts``)
    and the ``pictures`` (PNG files), every image inside the file.

    Raises:
        OSError: a picture cannot be read.
        ValueError: a picture is not a PNG file.
    """
    scenes = list(dict.fromkeys(str(r["scene"]) for r in board.rows))
    markdown = board_markdown(board, command, verified)
    provenance = "".join(
        f"<li>{html.escape(line[2:].replace('`', ''))}</li>"
        for line in _provenance(board, verified)
    )
    options = "".join(f'<option value="{html.escape(s)}">{html.escape(s)}</option>' for s in scenes)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        "<title>orca-env leaderboard</title>",
        f"<style>{_STYLE}</style>",
        "<script>window.__errors = []; window.addEventListener('error', "
        "(e) => window.__errors.push(String(e.message)));</script>",
        "</head><body>",
        "<h1>orca-env leaderboard</h1>",
        f"<p>{html.escape(markdown.splitlines()[0].replace('`', ''))}</p>",
        f"<ul>{provenance}</ul>",
        "<h2>Every row</h2>",
        "<p>Click a column title to sort by it (again to reverse). * reads the true state: an "
        "upper bound, not a fair entry. Safe success: every robot reached its goal in time "
        "and no overlap went deeper than 1 mm.</p>",
        f'<label>Scene <select id="scene-filter"><option value="">all</option>{options}'
        "</select></label>",
        _table_html(board.rows),
    ]
    if board.comparisons:
        parts.append("<h2>Paired comparisons</h2>")
        parts += [_markdown_table_html(format_comparison(r)) for r in board.comparisons]
    if fronts:
        parts.append("<h2>Trade-off figures</h2>")
        for scene in scenes:
            png = _front_png(board, scene)
            if png is not None:
                parts.append(f'<img alt="front {html.escape(scene)}" src="{_png_data(png)}">')
    if pictures:
        parts.append("<h2>Pictures</h2>")
        for picture in pictures:
            path = Path(picture)
            data = path.read_bytes()
            if not data.startswith(b"\x89PNG"):
                raise ValueError(f"--pictures: {path} is not a PNG file")
            parts.append(f'<figure><img alt="{html.escape(path.stem)}" src="{_png_data(data)}">')
            parts.append(f"<figcaption>{html.escape(path.name)}</figcaption></figure>")
    parts += [
        '<pre id="selftest"></pre>',
        f"<script>{_SCRIPT}</script>",
        f"<script>{_SELFTEST}</script>",
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


def board_json(board: Board) -> str:
    """The board's rows and comparisons as strict JSON (for other tools)."""
    content = {
        "submissions": [path for path, _ in board.sources],
        "rows": board.rows,
        "comparisons": board.comparisons,
    }
    return json.dumps(content, indent=1, allow_nan=False) + "\n"
