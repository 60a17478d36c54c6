"""The versioned scene modules' files, ``orca_env/{scene}_v{version}.py``, from the scene files.

``python -m orca_env.env.scene_modules`` writes the missing and changed ones and deletes the
left-over ones (a scene removed, or at another version); :func:`stale_module_files` says what
differs, which ``tests/env/test_registration.py`` checks. Each file binds ``parallel_env`` and
``env`` to its scene (:mod:`orca_env.env.registration` has the names and the registries).
"""

from __future__ import annotations

from pathlib import Path

from orca_env.env.registration import VERSIONED, versioned_module_names
from orca_env.scenes.loader import scene_header

PACKAGE_DIR = Path(__file__).resolve().parent.parent
"""The folder of the package, where the versioned module files are."""


def versioned_module_source(scene: str, version: int) -> str:
    """The text of the generated file ``orca_env/{scene}_v{version}.py``."""
    return f'''"""The ``{scene}`` scene, version {version}, PettingZoo style:
``from orca_env import {scene}_v{version}``.

Generated from ``orca_env/scenes/data/{scene}.toml`` by
``python -m orca_env.env.scene_modules`` (``tests/env/test_registration.py`` checks that the
files match the scene files): do not edit.
"""

from functools import partial

from orca_env.env.parallel import env as _env
from orca_env.env.parallel import parallel_env as _parallel_env

__all__ = ["env", "parallel_env"]

parallel_env = partial(_parallel_env, "{scene}")
env = partial(_env, "{scene}")
'''


def module_files() -> dict[Path, str]:
    """Every versioned module file there should be (its path -> its text), from the scene
    files."""
    return {
        PACKAGE_DIR / f"{module}.py": versioned_module_source(scene, scene_header(scene).version)
        for module, scene in versioned_module_names().items()
    }


def stale_module_files() -> list[str]:
    """What differs between the versioned module files in ``orca_env/`` and the scene files:
    one line per missing, changed or left-over file (empty when in sync)."""
    want = module_files()
    found = {p for p in PACKAGE_DIR.glob("*_v*.py") if VERSIONED.fullmatch(p.stem)}
    problems = [
        f"{p.name}: missing" if not p.exists() else f"{p.name}: not as generated"
        for p, text in sorted(want.items())
        if not p.exists() or p.read_text(encoding="utf-8") != text
    ]
    problems += [f"{p.name}: no scene file at this version" for p in sorted(found - set(want))]
    return problems


def write_module_files() -> list[str]:
    """Make the versioned module files match the scene files (write the missing and changed
    ones, delete the left-over ones); the names of the files changed."""
    want = module_files()
    changed = []
    for path in sorted(PACKAGE_DIR.glob("*_v*.py")):
        if VERSIONED.fullmatch(path.stem) and path not in want:
            path.unlink()
            changed.append(path.name)
    for path, text in sorted(want.items()):
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            changed.append(path.name)
    return changed


def main() -> None:
    """Write the files (``python -m orca_env.env.scene_modules``) and say which changed."""
    changed = write_module_files()
    print("\n".join(f"wrote {name}" for name in changed) or "versioned modules up to date")


if __name__ == "__main__":
    main()
