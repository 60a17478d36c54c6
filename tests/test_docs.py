"""The documentation holds together: every relative link resolves, and the README stays short.

Checks the Markdown links ``[text](target)`` and images ``![alt](target)`` of README.md,
LEADERBOARD.md and docs/*.md: a relative target must be an existing file or folder, and a
``#fragment`` on a Markdown target must name one of its headings (GitHub's anchors). Links in
code blocks and code spans are not links and are skipped; so are absolute URLs.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", ROOT / "LEADERBOARD.md", *(ROOT / "docs").glob("*.md")])
README_MAX_BYTES = 9000
_NOT_SOURCES = {"out", "runs", "build", "dist", "__pycache__", "node_modules"}

_FENCE = re.compile(r"^[ \t]*(```|~~~).*?^[ \t]*\1[^\n]*$", re.MULTILINE | re.DOTALL)
_CODE_SPAN = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.MULTILINE)


def _prose(text: str) -> str:
    """The text with its fenced code blocks blanked (their line breaks kept)."""
    return _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


def _links(text: str) -> list[str]:
    prose = _prose(text)
    # A code span inside link text (``[`x`](y)``) is fine; a link inside a code span is not one.
    spans = [m.span() for m in _CODE_SPAN.finditer(prose)]
    found = []
    for m in _LINK.finditer(prose):
        if any(a <= m.start() < b for a, b in spans):
            continue
        found.append(m.group(1))
    return found


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens, numbered."""
    seen: dict[str, int] = {}
    anchors = set()
    for m in _HEADING.finditer(_prose(text)):
        title = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", m.group(1))  # a link keeps its text
        slug = re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def _is_external(target: str) -> bool:
    return re.match(r"^[a-z][a-z0-9+.-]*:", target) is not None


def test_pages_exist() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    for page in ("design", "solver", "scenes", "environment", "baselines", "benchmark"):
        assert f"docs/{page}.md" in names
    assert {"docs/training.md", "docs/index.md", "docs/REPRODUCTION.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in _links(text):
        if _is_external(target):
            continue
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif (
            fragment
            and dest.suffix == ".md"
            and fragment not in _anchors(dest.read_text(encoding="utf-8"))
        ):
            broken.append(f"{target}: no heading #{fragment} in {dest.name}")
    assert not broken, f"{page.name}: " + "; ".join(broken)


def test_every_docs_page_is_in_the_contents() -> None:
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    listed = {t for t in _links(index) if not _is_external(t)}
    for page in (ROOT / "docs").glob("*.md"):
        if page.name != "index.md":
            assert page.name in listed, f"docs/index.md does not link {page.name}"


def test_readme_is_short() -> None:
    size = len((ROOT / "README.md").read_bytes())
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes (at most {README_MAX_BYTES})"


def test_readme_keeps_the_two_commands() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "./scripts/main    # the main job" in text
    assert "./scripts/test    # the whole test suite (ruff, mypy, then pytest)" in text
    assert "-c requirements/constraints.txt" in text


def test_no_citation_of_a_missing_design_document() -> None:
    """Code and docs point to docs/*.md pages, not to a design file the repository lacks."""
    name = "DESIGN" + ".md"
    if (ROOT / name).exists():
        pytest.skip(f"{name} exists")
    citing = []
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if not d.startswith(".") and d not in _NOT_SOURCES]
        for file in files:
            if file.endswith((".py", ".toml", ".md")):
                path = Path(folder) / file
                if name in path.read_text(encoding="utf-8", errors="replace"):
                    citing.append(path.relative_to(ROOT).as_posix())
    assert not citing, f"these cite {name}, which is not in the repository: {citing}"


@pytest.mark.parametrize("page", ["README.md", "docs/scenes.md"])
def test_scene_tables_list_every_scene(page: str) -> None:
    """The table of ``page`` whose header starts ``| scene |`` has one row per built-in scene."""
    from orca_env.scenes import list_scenes

    lines = (ROOT / page).read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| scene |"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append(line.split("|")[1].strip().strip("`"))
    assert sorted(rows) == list_scenes()


def test_readme_python_examples_run() -> None:
    """Each of the README's Python blocks runs as written on its own (a fresh namespace: a
    block copied alone must work)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 3, "the PettingZoo, baseline and solver examples"
    found: dict = {}
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)
        found.update(namespace)
    assert found["new_velocities"].shape == (2, 2)
    assert set(found["metrics"]) >= {"collisions", "success"}
