"""Imports point one way: down the layer list of docs/design.md, with no cycle.

The layers are read from the table of docs/design.md, section "Layers and what each owns": one
row per layer, lowest first, its first column the files of the layer in code spans (a folder
``orca_env/core/`` holds every module under it; a file may be a pattern, ``orca_env/*_v*.py``).
Every module of ``orca_env``, ``baselines`` and ``training`` is parsed with ``ast``: each import
(at module level or inside a function, relative ones resolved) of a project module must be of
the module's own layer or a lower one, and the imports between project modules must form no
cycle. A failure names the module, the line and the import.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("orca_env", "baselines", "training")
DESIGN = ROOT / "docs" / "design.md"
SECTION = "## Layers and what each owns"


@dataclass(frozen=True)
class Layer:
    """One row of the layer table: its rank (0 is the lowest) and its file patterns."""

    rank: int
    label: str
    patterns: tuple[str, ...]

    def holds(self, path: str) -> bool:
        """Whether the module file ``path`` (relative to the repository, POSIX) is in it."""
        for pattern in self.patterns:
            if pattern.endswith("/"):
                if path.startswith(pattern):
                    return True
            elif len(PurePosixPath(pattern).parts) == len(PurePosixPath(path).parts) and (
                PurePosixPath(path).match(pattern)
            ):
                return True
        return False


@dataclass(frozen=True)
class Import:
    """An import of a project module: who imports what, where."""

    source: str
    target: str
    line: int

    def __str__(self) -> str:
        return f"{self.source} (line {self.line}) imports {self.target}"


def _layers() -> list[Layer]:
    text = DESIGN.read_text(encoding="utf-8")
    assert SECTION in text, f"{DESIGN} has no section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    assert rows, f"{DESIGN}, {SECTION!r}: no layer table"
    layers = []
    for rank, row in enumerate(rows):
        first = row.split("|")[1]
        patterns = tuple(re.findall(r"`([^`]+)`", first))
        layers.append(Layer(rank, first.strip(), patterns))
    return layers


def _module_files() -> dict[str, Path]:
    """Module name -> file, for every module of the project's packages."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute module a relative import ``from .{name}`` of ``module`` names."""
    if level == 0:
        return name or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _imports(module: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    """Every import of a project module in ``module``'s file, at any depth."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, path.name == "__init__.py", node.level, node.module)
            # ``from package import submodule`` imports the submodule; a name, the package.
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            if target.split(".")[0] in PACKAGES:
                found.append(Import(module, target, node.lineno))
    return found


def _layer_of(path: Path, layers: list[Layer]) -> Layer:
    relative = path.relative_to(ROOT).as_posix()
    holding = [layer for layer in layers if layer.holds(relative)]
    assert len(holding) == 1, (
        f"{relative} is in {len(holding)} layers of {DESIGN.name} "
        f"({[layer.label for layer in holding]}); it must be in exactly one"
    )
    return holding[0]


def _project_graph() -> tuple[dict[str, Path], list[Import]]:
    modules = _module_files()
    imports = [i for m, p in modules.items() for i in _imports(m, p, modules)]
    return modules, imports


def test_the_layer_table_covers_the_packages() -> None:
    layers = _layers()
    assert len(layers) >= 5
    for path in _module_files().values():
        _layer_of(path, layers)


def test_imports_point_down_the_layers() -> None:
    layers = _layers()
    modules, imports = _project_graph()
    upward = []
    for i in imports:
        assert i.target in modules, f"{i}: no such module in the project"
        own, other = _layer_of(modules[i.source], layers), _layer_of(modules[i.target], layers)
        if other.rank > own.rank:
            upward.append(f"{i}: layer {own.label} imports the higher layer {other.label}")
    assert not upward, "\n".join(upward)


def _cycle(imports: list[Import]) -> list[Import] | None:
    """One import cycle among ``imports`` (each import of the cycle in order), or None."""
    edges: dict[str, list[Import]] = {}
    for i in imports:
        if i.source != i.target:
            edges.setdefault(i.source, []).append(i)
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[Import] = []

    def visit(module: str) -> list[Import] | None:
        state[module] = 1
        for i in edges.get(module, []):
            if state.get(i.target) == 1:
                start = next(k for k, p in enumerate(path) if p.source == i.target)
                return [*path[start:], i]
            if i.target not in state:
                path.append(i)
                found = visit(i.target)
                if found:
                    return found
                path.pop()
        state[module] = 2
        return None

    for module in sorted(edges):
        if module not in state:
            found = visit(module)
            if found:
                return found
    return None


def test_no_import_cycle() -> None:
    _, imports = _project_graph()
    cycle = _cycle(imports)
    assert cycle is None, "import cycle:\n" + "\n".join(str(i) for i in cycle)


def test_the_checks_can_fail() -> None:
    """The cycle finder finds a cycle, and the resolver reads relative imports."""
    a_b, b_c, c_a = Import("a", "b", 1), Import("b", "c", 2), Import("c", "a", 3)
    assert _cycle([a_b, b_c, c_a]) == [a_b, b_c, c_a]
    assert _cycle([a_b, b_c]) is None
    assert _resolve("orca_env.env.parallel", False, 2, "core") == "orca_env.core"
    assert _resolve("orca_env.env", True, 1, "parallel") == "orca_env.env.parallel"
    layers = [Layer(0, "low", ("orca_env/core/",)), Layer(1, "root", ("orca_env/*_v*.py",))]
    assert layers[0].holds("orca_env/core/solver.py")
    assert layers[1].holds("orca_env/scene1_v2.py")
    assert not layers[1].holds("orca_env/core/x_v1.py")


# Loaded on first use, not by ``import orca_env`` (docs/environment.md, import time):
# numba's CPU target (``numba.np.arraymath``) loads when the first compiled kernel is called or
# read from the cache, and brings ``scipy.linalg`` with it.
NOT_AT_IMPORT = ("numba.np.arraymath", "scipy.linalg", "matplotlib", "tqdm", "orca_env.bench")


def test_import_loads_no_kernel_and_no_plotting() -> None:
    """``import orca_env`` registers every scene without calling a compiled kernel; the first
    env step calls them."""
    code = (
        "import sys, orca_env\n"
        f"print(sorted(m for m in {NOT_AT_IMPORT!r} if m in sys.modules))\n"
        "env = orca_env.parallel_env('scene1')\n"
        "env.reset(seed=0)\n"
        "env.step({a: env.action_space(a).sample() for a in env.agents})\n"
        "print('numba.np.arraymath' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:2] == ["[]", "True"], done.stdout
