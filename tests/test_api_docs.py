"""The API reference: MkDocs with mkdocstrings, generated from the docstrings (``mkdocs.yml``).

Public, as the reference and these tests read it:

- a **public module** is every module of ``orca_env``, ``baselines`` and ``training`` none of
  whose dotted name's parts starts with ``_`` (``orca_env.core._cache`` is private), but for
  the generated scene modules ``orca_env/{scene}_v{version}.py`` (one per scene, each two
  names bound to its scene; :mod:`orca_env.env.registration` documents them);
- its **public names** are its ``__all__`` where it has one, and otherwise the names it defines
  itself (not the ones it imports) that do not start with ``_``; dunder names
  (``__version__``) are left out;
- a public class's public members are its own attributes and methods not starting with ``_``.

The fast test checks that every public module has its ``::: module`` block on one page of
``docs/api/`` and that every page is in the site's nav. The slow one builds the site with
warnings as errors (``mkdocs build --strict``, about 25 s; by hand:
``mkdocs build --strict``, the site in ``build/site``) and reads its inventory
(``objects.inv``): every public name has its entry there, under its own path or, for a name
the module re-exports, under the path of the object it names.
"""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
import zlib
from collections.abc import Iterator
from pathlib import Path

import pytest

from orca_env.env.registration import VERSIONED

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("orca_env", "baselines", "training")
API = ROOT / "docs" / "api"
_DIRECTIVE = re.compile(r"^::: ([\w.]+)\s*$", re.MULTILINE)


def _generated(parts: list[str]) -> bool:
    """Whether the module of these name parts is a generated scene module."""
    return len(parts) == 2 and parts[0] == "orca_env" and VERSIONED.fullmatch(parts[1]) is not None


griffe = pytest.importorskip("griffe", reason="the [dev] extra's mkdocstrings brings griffe")


def _public_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            if not any(part.startswith("_") for part in parts) and not _generated(parts):
                names.append(".".join(parts))
    return names


def _directives() -> dict[str, list[str]]:
    """Module -> the API pages that document it."""
    found: dict[str, list[str]] = {}
    for page in sorted(API.glob("*.md")):
        for module in _DIRECTIVE.findall(page.read_text(encoding="utf-8")):
            found.setdefault(module, []).append(page.name)
    return found


def test_every_public_module_has_one_block() -> None:
    directives = _directives()
    modules = _public_modules()
    missing = [m for m in modules if m not in directives]
    assert not missing, f"public modules with no '::: module' block in docs/api/: {missing}"
    twice = {m: pages for m, pages in directives.items() if len(pages) > 1}
    assert not twice, f"modules documented twice: {twice}"
    unknown = sorted(set(directives) - set(modules))
    assert not unknown, f"blocks for modules that are not public modules: {unknown}"


def test_every_page_is_in_the_nav() -> None:
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    nav = set(re.findall(r"^\s+- (?:[^:\n]+: )?(\S+\.md)\s*$", config, re.MULTILINE))
    pages = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").glob("*.md")}
    pages |= {p.relative_to(ROOT / "docs").as_posix() for p in API.glob("*.md")}
    assert pages - nav == set(), f"pages missing from mkdocs.yml's nav: {sorted(pages - nav)}"
    assert nav - pages == set(), f"nav entries with no page: {sorted(nav - pages)}"


def _walk(module: griffe.Module) -> Iterator[griffe.Module]:
    yield module
    for name, sub in module.modules.items():
        if not name.startswith("_") and not sub.is_alias and not _generated(sub.path.split(".")):
            yield from _walk(sub)


def _names(module: griffe.Module) -> list[str]:
    if module.exports is not None:
        names = [e if isinstance(e, str) else e.name for e in module.exports]
    else:
        names = [
            n
            for n, m in module.members.items()
            if not n.startswith("_") and not m.is_alias and not m.is_module
        ]
    return [n for n in names if not n.startswith("__")]


def _runtime_path(module: str, name: str) -> str | None:
    """Where the object ``module.name`` is defined, found by importing it (for the names a
    module serves from ``__getattr__``, which griffe cannot see), or None."""
    obj = getattr(importlib.import_module(module), name, None)
    defined_in, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    return f"{defined_in}.{qualname}" if defined_in and qualname else None


def public_names() -> Iterator[tuple[str, list[str]]]:
    """Each public name as ``(its path, the inventory paths any of which documents it)``."""
    loader = griffe.GriffeLoader(search_paths=[str(ROOT)])
    roots = [loader.load(package) for package in PACKAGES]
    loader.resolve_aliases()  # across the three packages (baselines re-exports orca_env's)
    for root in roots:
        for module in _walk(root):
            for name in _names(module):
                path = f"{module.path}.{name}"
                member = module.members.get(name)
                if member is None:
                    yield path, [path, *filter(None, [_runtime_path(module.path, name)])]
                    continue
                if member.is_alias:
                    yield path, [path, member.final_target.path]
                    continue
                yield path, [path]
                if member.is_class:
                    for child, value in member.members.items():
                        if not child.startswith("_") and not value.is_alias:
                            yield f"{path}.{child}", [f"{path}.{child}"]


def _inventory(site: Path) -> set[str]:
    """The object names of a Sphinx inventory (version 2), as mkdocstrings writes it."""
    raw = (site / "objects.inv").read_bytes()
    header_end = 0
    for _ in range(4):
        header_end = raw.index(b"\n", header_end) + 1
    body = zlib.decompress(raw[header_end:]).decode("utf-8")
    return {line.split(" ", 1)[0] for line in body.splitlines() if line}


def test_public_names_are_read_as_described() -> None:
    """The coverage below would pass on an empty list: check the reading itself."""
    names = dict(public_names())
    assert "orca_env.parallel_env" in names  # __all__, an alias of orca_env.env.parallel
    assert "orca_env.env.parallel.parallel_env" in names["orca_env.parallel_env"]
    assert "orca_env.evaluate" in names  # __all__, served by __getattr__
    assert "orca_env.bench.evaluate" in names["orca_env.evaluate"]
    assert "orca_env.core.solver.SolverInputs.positions" in names  # a class member
    assert not any(".core._cache" in n or n.rsplit(".", 1)[1].startswith("_") for n in names)
    assert len(names) > 1000


@pytest.mark.slow
def test_the_site_builds_strictly_and_covers_every_public_name(tmp_path: Path) -> None:
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-5000:]
    inventory = _inventory(site)
    missing = [path for path, accepted in public_names() if not set(accepted) & inventory]
    assert not missing, f"{len(missing)} public names not in the API reference: {missing[:40]}"
