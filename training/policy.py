"""Saved residual models: writing them, loading them, and acting with them as a policy.

A saved residual is two files side by side: ``NAME.zip``, the Stable-Baselines3 model, and
``NAME.json``, what it is (algorithm, residual config, scene and options it was trained on) and
how it was made (command, seeds, wall time, machine). ``orca-env bench --policies
residual:PATH`` (PATH with or without ``.zip``) evaluates one; ``residual`` alone loads the model
this project ships (``training/models/``), from the package's own path.

**Only load files you trust.** SB3's ``load`` unpickles parts of the zip (cloudpickle), which
can run arbitrary code; a model file is a program, not data. What can be checked without
running it is checked first: the ``.json`` (an object with a known ``algo`` and a valid
``residual``) and the zip (intact, with SB3's ``data`` member); every failure, then and in
SB3's load, is a one-line ValueError naming the file.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import zipfile
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from baselines.base import PolicyContext
from orca_env.files import atomic_path, write_atomic
from training.residual_env import ResidualConfig, ResidualController

MODELS = Path(__file__).resolve().parent / "models"
SHIPPED_MODEL = MODELS / "generalist_bounded_residual"
"""The model this project ships, the policy ``residual``: the bounded generalist, one residual
for every leaderboard scene with a small correction (the median of three training seeds on
validation; see its ``.json``)."""
SHIPPED_SEEDS = MODELS / "generalist_bounded"
"""Every training seed of the shipped recipe (``seed0`` ... ``seed2``), for the spread."""
GENERALIST_MODEL = MODELS / "generalist_residual"
"""The generalist of orca-env 0.4.0 (the default ``residual`` then): the same mixture with the
full correction and the first reward, 10 M robot-steps."""
GENERALIST_SEEDS = MODELS / "generalist"
"""Every training seed of that generalist's recipe (``seed0`` ... ``seed2``)."""
HARD_CASE_MODEL = MODELS / "erratic_fast_residual"
"""The hard-case model: trained on ``scene3_erratic`` with obstacles at 1.41 m/s only."""
END_TO_END_MODEL = MODELS / "end_to_end_residual"
"""The end-to-end learner (``direct`` mode): the generalist's PPO, observation, mixture and
budget, acting without a base."""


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
    if metadata.get("algo") not in _ALGOS:
        raise ValueError(f"metadata['algo'] must be one of {list(_algorithms())}")
    ResidualConfig(**metadata["residual"])
    zip_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(zip_path) as temporary:
        model.save(temporary)
    write_atomic(json_path, json.dumps(metadata, indent=2) + "\n")
    return zip_path


_ALGOS = ("ppo", "sac")
"""The algorithms a saved residual may name (field ``algo``)."""


def read_metadata(json_path: str | Path) -> dict[str, Any]:
    """The metadata of a saved residual (its ``.json``), checked: a JSON object whose
    ``algo`` is known and whose ``residual`` makes a :class:`ResidualConfig`.

    Raises:
        ValueError: anything else, on one line that names the file and what is wrong.
    """
    json_path = Path(json_path)
    try:
        metadata = json.loads(json_path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{json_path}: not UTF-8 text (a residual's metadata is JSON)") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{json_path}: invalid JSON: {err}") from None
    if not isinstance(metadata, dict):
        raise ValueError(
            f"{json_path}: must be a JSON object (the model's metadata), "
            f"got {type(metadata).__name__}"
        )
    algos = list(_ALGOS)
    if "algo" not in metadata:
        raise ValueError(f"{json_path}: field 'algo' is missing (one of {algos})")
    if metadata["algo"] not in algos:
        raise ValueError(
            f"{json_path}: field 'algo' must be one of {algos}, got {metadata['algo']!r}"
        )
    _residual_config(json_path, metadata)
    return metadata


def _residual_config(json_path: Path, metadata: dict[str, Any]) -> ResidualConfig:
    keys = [f.name for f in dataclasses.fields(ResidualConfig)]
    if "residual" not in metadata:
        raise ValueError(f"{json_path}: field 'residual' is missing (an object with {keys})")
    value = metadata["residual"]
    if not isinstance(value, dict):
        raise ValueError(
            f"{json_path}: field 'residual' must be an object with {keys}, "
            f"got {type(value).__name__}"
        )
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise ValueError(f"{json_path}: field 'residual' has unknown key {unknown[0]!r} ({keys})")
    for key, kind in (("base", str), ("mode", str), ("max_correction", (int, float))):
        if key in value and (isinstance(value[key], bool) or not isinstance(value[key], kind)):
            what = "a string" if kind is str else "a number"
            raise ValueError(
                f"{json_path}: field 'residual.{key}' must be {what}, got {value[key]!r}"
            )
    try:
        return ResidualConfig(**value)
    except (TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{json_path}: field 'residual': {err}") from None


def _check_zip(zip_path: Path) -> None:
    """ValueError unless ``zip_path`` is an intact zip holding SB3's ``data`` member."""
    try:
        with zipfile.ZipFile(zip_path) as archive:
            broken = archive.testzip()
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError, EOFError) as err:
        raise ValueError(
            f"{zip_path}: not a readable zip file ({err}); truncated, or not a saved model?"
        ) from None
    if broken is not None:
        raise ValueError(f"{zip_path}: member {broken!r} is corrupt (a damaged copy?)")
    if "data" not in names:
        raise ValueError(
            f"{zip_path}: no Stable-Baselines3 'data' member (a truncated file, or not a saved "
            "model?)"
        )


@functools.lru_cache(maxsize=8)
def _load(zip_path: Path, json_path: Path, mtime: float) -> tuple[Any, dict[str, Any]]:
    metadata = read_metadata(json_path)
    _check_zip(zip_path)
    import torch

    # A 12 x 68 batch through a small MLP: threads cost more than they give, and bench
    # workers would oversubscribe the cores.
    torch.set_num_threads(1)
    algo = metadata["algo"]
    try:
        model = _algorithms()[algo].load(zip_path, device="cpu")
        model.policy.set_training_mode(False)  # as predict() sets it, once
    except Exception as err:  # SB3 asserts, KeyErrors, unpickling errors: a bad file
        detail = " ".join(f"{type(err).__name__}: {err}".split())
        raise ValueError(
            f"{zip_path}: cannot be loaded as a {algo.upper()} model ({json_path.name} says "
            f"algo {algo!r}; a model of another algorithm, or a damaged file?): {detail}"
        ) from err
    return model, metadata


def deterministic_actions(model: Any, rows: NDArray[np.float32]) -> NDArray[np.float32]:
    """(B, 2) the deterministic actions of ``model`` (an SB3 algorithm) for the (B, D) float32
    observation ``rows``: ``model.predict(rows, deterministic=True)[0]`` bit for bit. For PPO's
    Gaussian policy (every model this project trains) the same torch operations are called
    directly: ``predict`` spends most of its time, with a batch this small, on switching the
    network's mode and building the action distribution; any other model goes through
    ``predict``."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy

    policy = model.policy
    if not (
        isinstance(policy, ActorCriticPolicy)
        and isinstance(policy.action_dist, DiagGaussianDistribution)
        and not policy.squash_output
        and not policy.training
    ):
        return model.predict(rows, deterministic=True)[0]
    import torch

    with torch.no_grad():
        obs = torch.as_tensor(rows, device=policy.device)
        features = BasePolicy.extract_features(policy, obs, policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
    space = policy.action_space
    assert isinstance(space, spaces.Box)  # a residual's action is a Box
    actions = mean.cpu().numpy().reshape((-1, *space.shape))
    return np.clip(actions, space.low, space.high)


def load_residual(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """The SB3 model and metadata saved at ``path`` (cached per process). Trusted files only.

    Raises:
        FileNotFoundError: NAME.zip or NAME.json is missing.
        ValueError: either is not a file, the metadata is malformed, or the zip is damaged,
            not an SB3 model, or a model of another algorithm than the metadata's; the
            message names the file.
    """
    zip_path, json_path = model_paths(path)
    for p in (zip_path, json_path):
        if p.exists() and not p.is_file():
            raise ValueError(f"residual model file {p} is a directory, not a file")
        if not p.is_file():
            raise FileNotFoundError(f"residual model file {p} does not exist")
    mtime = max(zip_path.stat().st_mtime, json_path.stat().st_mtime)
    return _load(zip_path.resolve(), json_path.resolve(), mtime)


class ResidualPolicy:
    """A trained residual acting for every robot (deterministic actions).

    Registered as the policy ``residual`` (entry-point group ``orca_env.policies``): the spec
    ``residual:PATH`` builds ``ResidualPolicy(path=PATH)``.

    Args:
        path: a saved residual (NAME or NAME.zip); None: the shipped model.

    Raises:
        ImportError: without the ``[train]`` extra (stable-baselines3, torch).
    """

    name: ClassVar[str] = "residual"
    needs_true_state: ClassVar[bool] = False

    @staticmethod
    def files(path: str | Path | None = None) -> list[Path]:
        """The files the policy of ``residual:PATH`` reads: NAME.zip and NAME.json (the
        shipped model's without a path), for a leaderboard submission's hashes."""
        return list(model_paths(SHIPPED_MODEL if path is None or not str(path) else path))

    def __init__(self, path: str | Path | None = None) -> None:
        try:
            import stable_baselines3  # noqa: F401  (fail here, not in the middle of a load)
        except ImportError as err:
            raise ImportError(
                f"policy {self.name!r} needs the [train] extra (stable-baselines3, torch): {err}"
            ) from err
        self.path = Path(path) if path is not None else SHIPPED_MODEL
        self.model, self.metadata = load_residual(self.path)
        self.config = _residual_config(model_paths(self.path)[1], self.metadata)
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
        actions = deterministic_actions(self.model, batch)
        return self.controller.commands(dict(zip(agents, actions, strict=True)))

    def batched(self) -> BatchedResidualPolicy:
        """This model acting for every robot of E copies at once (the batched env's episodes
        of ``orca_env.bench``), bit for bit as one :class:`ResidualPolicy` per copy."""
        return BatchedResidualPolicy(self)


class BatchedResidualPolicy:
    """A trained residual for every active robot of E copies of a scene in one call per step.

    The base runs batched (:class:`~baselines.batched.BatchedOrcaPolicy`: its filters on every
    track, one solver call), the commands are :func:`~training.residual_vec_env.residual_commands`,
    and the network is asked once per copy for that copy's acting robots, in robot order. The
    single policy asks it for every robot of its observation dict, which holds, the step after
    a robot finished, that robot too: a copy's rows are padded to that many (zero rows, their
    answers dropped), because a float32 matrix product may round differently with another
    number of rows, and with the same number the actions are the single policy's bit for bit.

    Args:
        policy: the single policy whose model, metadata and residual config this one uses.
    """

    takes_observations: ClassVar[bool] = True
    """Its ``act`` needs the (E, N, D) learning observations as well as the measurements."""

    def __init__(self, policy: ResidualPolicy) -> None:
        from baselines.batched import make_batched_policy

        self.policy = policy
        self.config = policy.config
        self.base = make_batched_policy(self.config.base)
        self.needs_true_state = False

    @property
    def name(self) -> str:
        return self.policy.name

    def reset(self, context: PolicyContext, num_envs: int, seed: int | None = None) -> None:
        self.base.reset(context, num_envs, seed=seed)
        self._robots = context.num_robots
        self._observed = np.full(num_envs, self._robots, dtype=np.int64)

    def reset_copy(self, copy: int, seed: int | None = None) -> None:
        self.base.reset_copy(copy, seed)
        self._observed[copy] = self._robots  # a new episode's dict holds every robot

    def act(
        self,
        batch: Any,
        active: NDArray[np.bool_],
        observations: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float64]:
        """(E, N, 2) m/s: the command of every active robot (zero rows for the others), from
        the step's measurements ``batch`` and the env's (E, N, D) ``observations``."""
        from training.residual_vec_env import learning_observations, residual_commands

        if observations is None:
            raise ValueError("BatchedResidualPolicy.act needs the observations")
        estimates = self.base.track(batch, active)
        base_velocity = self.base.solve(estimates)
        max_speed = np.asarray(batch.max_speed, dtype=np.float64)
        learning = learning_observations(observations, base_velocity, max_speed)
        if learning.shape[-1] != self.policy.size:
            raise ValueError(
                f"residual model {self.policy.path} takes observations of {self.policy.size} "
                f"floats, this environment gives {learning.shape[-1]} (another k_nearest, "
                "k_static or history?)"
            )
        actions = np.zeros((*active.shape, 2))
        acting = active.any(axis=1)
        for k in np.flatnonzero(acting).tolist():
            rows = np.flatnonzero(active[k])
            x = np.zeros((max(int(self._observed[k]), rows.size), learning.shape[-1]), np.float32)
            x[: rows.size] = learning[k, rows]
            predicted = deterministic_actions(self.policy.model, x)
            actions[k, rows] = predicted[: rows.size]
        self._observed = np.where(acting, active.sum(axis=1), self._observed)
        if not np.isfinite(actions).all():
            k, j = (int(x) for x in np.argwhere(~np.isfinite(actions).all(axis=2))[0])
            raise ValueError(
                f"residual model {self.policy.path} gave a non-finite action "
                f"for robot {j} of copy {k}"
            )
        commands, _ = residual_commands(
            self.config, self.base, estimates, base_velocity, actions, active
        )
        return commands
