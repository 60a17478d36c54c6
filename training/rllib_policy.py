"""RLlib checkpoints as a policy: ``rllib:PATH`` in ``orca-env bench`` and ``make_policy``.

PATH is the checkpoint folder :mod:`training.rllib_train` saves (``OUT/checkpoint``), with its
metadata ``PATH.json`` beside it (scene, options, residual config or null, iterations, seed,
orca-env version). The policy loads the shared RLModule of the learner's state (torch, on the
CPU) and acts for every robot in one batched forward pass, deterministically (the mode of the
module's action distribution, its mean for PPO's Gaussian), then maps the actions onto the
action space as RLlib's env runners did in training (``normalize_actions`` / ``clip_actions``
of the metadata). A residual checkpoint's actions go through
:class:`training.residual_env.ResidualController`, as in its training env.

**Only load files you trust**: an RLlib checkpoint is unpickled (cloudpickle), which can run
arbitrary code.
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

ALGO = "rllib_ppo"
"""The ``algo`` field of an RLlib checkpoint's metadata."""


def _require_ray(what: str) -> None:
    try:
        import ray.rllib  # noqa: F401
        import torch  # noqa: F401
    except ImportError as err:
        raise ImportError(f"{what} needs the [ray] extra (pip install -e '.[ray]'): {err}") from err


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata ``PATH.json`` of the checkpoint folder ``path``, checked.

    Raises:
        FileNotFoundError: the folder or its JSON is missing.
        ValueError: the JSON is not an object with ``algo`` ``rllib_ppo``, a ``module_id``,
            ``normalize_actions`` and ``clip_actions`` (bools) and a ``residual`` (null or a
            residual config); the message names the file.
    """
    path = Path(path)
    json_path = path.with_name(path.name + ".json")
    for p in (path, json_path):
        if not p.exists():
            raise FileNotFoundError(f"RLlib checkpoint file {p} does not exist")
    try:
        metadata = json.loads(json_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{json_path}: not a JSON file ({err})") from None
    if not isinstance(metadata, dict) or metadata.get("algo") != ALGO:
        raise ValueError(f"{json_path}: not the metadata of an RLlib checkpoint (algo {ALGO!r})")
    if not isinstance(metadata.get("module_id"), str):
        raise ValueError(f"{json_path}: field 'module_id' must be a string")
    for key in ("normalize_actions", "clip_actions"):
        if not isinstance(metadata.get(key), bool):
            raise ValueError(f"{json_path}: field {key!r} must be true or false")
    residual = metadata.get("residual")
    if residual is not None:
        try:
            ResidualConfig(**residual)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{json_path}: field 'residual': {err}") from None
    return metadata


@functools.lru_cache(maxsize=8)
def _load(path: Path, mtime: float) -> tuple[Any, dict[str, Any]]:
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE
    from ray.rllib.core.rl_module.rl_module import RLModule

    metadata = read_metadata(path)
    import torch

    torch.set_num_threads(1)  # a robots x D batch through a small MLP: threads cost more
    folder = path / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE
    folder = folder / metadata["module_id"]
    if not folder.is_dir():
        raise ValueError(f"{path}: no RLModule {metadata['module_id']!r} at {folder}")
    module = RLModule.from_checkpoint(folder)
    return module, metadata


def load_rllib(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """The RLModule and metadata of the checkpoint folder ``path`` (cached per process).

    Raises:
        ImportError: without the ``[ray]`` extra.
        FileNotFoundError, ValueError: as :func:`read_metadata`, or no module in the folder.
    """
    _require_ray("loading an RLlib checkpoint")
    path = Path(path).resolve()
    json_path = path.with_name(path.name + ".json")
    read_metadata(path)  # missing files fail here, before a stat
    return _load(path, max(path.stat().st_mtime, json_path.stat().st_mtime))


class RLlibPolicy:
    """An RLlib checkpoint acting for every robot (module docstring).

    Registered as the policy ``rllib`` (entry-point group ``orca_env.policies``): the spec
    ``rllib:PATH`` builds ``RLlibPolicy(path=PATH)``.

    Args:
        path: the checkpoint folder (``OUT/checkpoint`` of :mod:`training.rllib_train`).

    Raises:
        ImportError: without the ``[ray]`` extra (ray[rllib], torch).
    """

    name: ClassVar[str] = "rllib"
    needs_true_state: ClassVar[bool] = False

    @staticmethod
    def files(path: str | Path) -> list[Path]:
        """The files the policy of ``rllib:PATH`` reads: the checkpoint folder and PATH.json,
        for a leaderboard submission's hashes."""
        folder = Path(path)
        return [folder, folder.with_name(folder.name + ".json")]

    def __init__(self, path: str | Path | None = None) -> None:
        if path is None or not str(path):
            raise ValueError(
                "policy 'rllib' needs a checkpoint: rllib:PATH (OUT/checkpoint, written by "
                "python -m training.rllib_train --out OUT)"
            )
        self.path = Path(path)
        self.module, self.metadata = load_rllib(self.path)
        residual = self.metadata["residual"]
        self.controller = (
            None if residual is None else ResidualController(ResidualConfig(**residual))
        )
        self.size = int(self.module.observation_space.shape[0])

    def reset(self, context: PolicyContext, seed: int | None = None) -> None:
        if self.controller is not None:
            self.controller.reset(context, seed=seed)

    def act(
        self, observations: dict[str, NDArray[np.float32]], infos: dict[str, dict]
    ) -> dict[str, NDArray[np.float64]]:
        import torch
        from ray.rllib.core.columns import Columns
        from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action

        learning = observations if self.controller is None else self.controller.observe(
            observations, infos
        )  # fmt: skip
        if not learning:
            return {}
        agents = list(learning)
        batch = np.stack([learning[a] for a in agents]).astype(np.float32)
        if batch.shape[1] != self.size:
            raise ValueError(
                f"RLlib checkpoint {self.path} takes observations of {self.size} floats, this "
                f"environment gives {batch.shape[1]} (another k_nearest, k_static or history?)"
            )
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: torch.from_numpy(batch)})
            dist = self.module.get_inference_action_dist_cls().from_logits(
                out[Columns.ACTION_DIST_INPUTS]
            )
            actions = dist.to_deterministic().sample().numpy()
        space = self.module.action_space
        if self.metadata["normalize_actions"]:
            actions = unsquash_action(actions, space)
        elif self.metadata["clip_actions"]:
            actions = clip_action(actions, space)
        chosen = {a: np.asarray(actions[i], dtype=np.float64) for i, a in enumerate(agents)}
        return chosen if self.controller is None else self.controller.commands(chosen)
