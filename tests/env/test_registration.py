"""The versioned names of every scene, generated from the scene files: registry ids and modules."""

from __future__ import annotations

import importlib
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import orca_env
from orca_env.env import scene_modules
from orca_env.env.parallel import OrcaParallelEnv
from orca_env.env.registration import scene_ids, versioned_module_names
from orca_env.scenes import list_scenes, load_scene, loader

VERSION = {name: load_scene(name).version for name in list_scenes()}
VERSIONED = {name: f"{name}_v{version}" for name, version in VERSION.items()}


def test_every_scene_has_its_names() -> None:
    """Each file's id and version make its registry id and its module name."""
    assert scene_ids() == {name: f"orca_env/{name}-v{v}" for name, v in VERSION.items()}
    assert versioned_module_names() == {module: name for name, module in VERSIONED.items()}
    assert set(VERSIONED.values()) <= set(dir(orca_env))


@pytest.mark.parametrize("name", list_scenes())
def test_versioned_module_in_every_import_form(name: str) -> None:
    """``from orca_env import x``, ``import orca_env.x`` and ``from orca_env.x import ...``
    give one module whose ``parallel_env`` and ``env`` are bound to the scene."""
    module_name = VERSIONED[name]
    module = getattr(orca_env, module_name)
    assert importlib.import_module(f"orca_env.{module_name}") is module
    exec(f"from orca_env.{module_name} import env, parallel_env", namespace := {})
    assert namespace["parallel_env"] is module.parallel_env
    env = module.parallel_env(max_cycles=3)
    assert isinstance(env, OrcaParallelEnv) and env.scene.id == name
    assert env.scene.max_cycles == 3
    assert module.env().unwrapped.scene.id == name
    assert name in module.__doc__


def test_a_wrong_version_names_the_current_one() -> None:
    with pytest.raises(
        AttributeError, match=r"scene 'scene3' is at version 2.*orca_env\.scene3_v2"
    ):
        orca_env.scene3_v1  # noqa: B018
    with pytest.raises(ModuleNotFoundError, match=r"its module is orca_env\.scene3_v2"):
        importlib.import_module("orca_env.scene3_v1")
    with pytest.raises(ModuleNotFoundError, match=r"its module is orca_env\.scene3_v2"):
        exec("from orca_env import scene3_v1")
    with pytest.raises(AttributeError, match="has no attribute 'no_such_scene_v1'"):
        orca_env.no_such_scene_v1  # noqa: B018
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("orca_env.no_such_scene_v1")


@pytest.fixture
def new_scene(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A copy of the data folder with one more scene, ``scene9`` version 4, as DATA_DIR."""
    data = tmp_path / "data"
    shutil.copytree(loader.DATA_DIR, data)
    text = (data / "scene1.toml").read_text()
    text = text.replace('id = "scene1"', 'id = "scene9"').replace("version = 2", "version = 4", 1)
    (data / "scene9.toml").write_text(text)
    monkeypatch.setattr(loader, "DATA_DIR", data)
    yield "scene9_v4"
    sys.modules.pop("orca_env.scene9_v4", None)
    orca_env.__dict__.pop("scene9_v4", None)


def test_the_module_files_match_the_scene_files() -> None:
    """``orca_env/{scene}_v{version}.py`` is generated for every scene at its version, and
    there is no other: else run ``python -m orca_env.env.scene_modules``."""
    stale = scene_modules.stale_module_files()
    assert not stale, "run python -m orca_env.env.scene_modules: " + "; ".join(stale)
    for module, scene in versioned_module_names().items():
        path = scene_modules.PACKAGE_DIR / f"{module}.py"
        assert importlib.import_module(f"orca_env.{module}").__file__ == str(path)
        assert f'partial(_parallel_env, "{scene}")' in path.read_text()


def test_a_new_scene_file_needs_its_module_generated(
    new_scene: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Until generated, a new scene's module is reported missing and its import names the
    command; generated (here into a copy of the package folder), the files are in sync."""
    assert load_scene("scene9").version == 4
    assert new_scene in dir(orca_env)
    assert scene_modules.stale_module_files() == ["scene9_v4.py: missing"]
    with pytest.raises(ModuleNotFoundError, match=r"run python -m orca_env\.env\.scene_modules"):
        importlib.import_module("orca_env.scene9_v4")
    with pytest.raises(AttributeError, match=r"scene 'scene9' is at version 4"):
        orca_env.scene9_v1  # noqa: B018
    package = tmp_path / "package"
    package.mkdir()
    for path in scene_modules.PACKAGE_DIR.glob("*_v*.py"):
        shutil.copy(path, package / path.name)
    (package / "scene1_v1.py").write_text("")  # a left-over version
    monkeypatch.setattr(scene_modules, "PACKAGE_DIR", package)
    assert "scene1_v1.py: no scene file at this version" in scene_modules.stale_module_files()
    assert scene_modules.write_module_files() == ["scene1_v1.py", "scene9_v4.py"]
    assert scene_modules.stale_module_files() == []
    assert not (package / "scene1_v1.py").exists()
    text = (package / "scene9_v4.py").read_text()
    assert 'partial(_parallel_env, "scene9")' in text and "version 4" in text
