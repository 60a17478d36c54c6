"""Saved residual models: writing them, loading them, and acting with them as a policy.

A saved residual is two files side by side: ``NAME.zip``, the Stable-Baselines3 model, and
``NAME.json``, what it is (algorithm, residual config, scene and options it was trained on) and
how it was made (command, seeds, wall time, machine). ``orca-env bench --policies
residual:PATH`` (PATH with or without ``.zip``) evaluates one; ``residual`` alone loads the model
this project ships (``training/models/``), from the package's own path.

**Only load files you trust.** SB3's ``load`` unpickles parts of the zip (cloudpickle), which
can run arbitrary code; a model file is a program, not data.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from baselines.base import PolicyContext
from training.residual_env import ResidualConfig, ResidualController

SHIPPED_MODEL = Path(__file__).resolve().parent / "models" / "scene3_residual"
"""The model this project ships (trained on scene3, noise 1 cm²; see its ``.json``)."""


def _algorithms() -> dict[str, Any]:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}


def model_paths(path: str | Path) -> tuple[Path, Path]:
    """(``NAME.zip``, ``NAME.json``) of a saved residual given either name or the zip."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".zip", ".json") else path
    return stem.with_name(stem.name + ".zip"), stem.with_name(stem.name + ".json")


def save_residual(model: Any, path: str | Path, metadata: dict[str, Any]) -> Path:
    """Write ``model`` (an SB3 algorithm) and ``metadata`` (JSON-able) as NAME.zip + NAME.json.

    ``metadata`` must hold ``algo`` and ``residual`` (a :class:`ResidualConfig` as a dict).
    Returns the zip's path.
    """
    zip_path, json_path = model_paths(path)
    if metadata.get("algo") not in _algorithms():
        raise ValueError(f"metadata['algo'] must be one of {list(_algorithms())}")
    ResidualConfig(**metadata["residual"])
    zip_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(zip_path)
    json_path.write_text(json.dumps(metadata, indent=2) + "\n")
    return zip_path


@functools.lru_cache(maxsize=8)
def _load(zip_path: Path, json_path: Path, mtime: float) -> tuple[Any, dict[str, Any]]:
    import torch

    # A 12 x 68 batch through a small MLP: threads cost more than they give, and bench
    # workers would oversubscribe the cores.
    torch.set_num_threads(1)
    metadata = json.loads(json_path.read_text())
    algo = metadata.get("algo")
    if algo not in _algorithms():
        raise ValueError(f"{json_path}: field 'algo' must be one of {list(_algorithms())}")
    model = _algorithms()[algo].load(zip_path, device="cpu")
    return model, metadata


def load_residual(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """The SB3 model and metadata saved at ``path`` (cached per process). Trusted files only.

    Raises:
        FileNotFoundError: NAME.zip or NAME.json is missing.
        ValueError: the metadata is malformed.
    """
    zip_path, json_path = model_paths(path)
    for p in (zip_path, json_path):
        if not p.is_file():
            raise FileNotFoundError(f"residual model file {p} does not exist")
    mtime = max(zip_path.stat().st_mtime, json_path.stat().st_mtime)
    return _load(zip_path.resolve(), json_path.resolve(), mtime)


class ResidualPolicy:
    """A trained residual acting for every robot (deterministic actions).

    Args:
        path: a saved residual (NAME or NAME.zip); None: the shipped model.
    """

    name: ClassVar[str] = "residual"
    needs_true_state: ClassVar[bool] = False

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else SHIPPED_MODEL
        self.model, self.metadata = load_residual(self.path)
        try:
            self.config = ResidualConfig(**self.metadata["residual"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{model_paths(self.path)[1]}: field 'residual': {err}") from None
        self.controller = ResidualController(self.config)
        self.size = int(self.model.observation_space.shape[0])

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        self.controller.reset(context, seed=seed)

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        learning = self.controller.observe(observations, infos)
        if not learning:
            return {}
        agents = list(learning)
        batch = np.stack([learning[a] for a in agents])
        if batch.shape[1] != self.size:
            raise ValueError(
                f"residual model {self.path} takes observations of {self.size} floats, this "
                f"environment gives {batch.shape[1]} (another k_nearest, k_static or history?)"
            )
        actions, _ = self.model.predict(batch, deterministic=True)
        return self.controller.commands(dict(zip(agents, actions, strict=True)))
