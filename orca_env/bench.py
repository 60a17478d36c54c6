"""Episodes of scenes under policies, and their aggregation into benchmark rows.

Episode seeds derive from the bench seed S and the episode index k only (``SeedSequence([S,
k])``), so every policy meets the same episodes (a paired comparison) and the rows do not depend
on how many worker processes ran them: results are put back in submission order. A built-in
policy's episodes of a scene run in batches (:class:`EpisodeBatch`: a batched env of up to
:data:`BATCH_COPIES` copies, the same results as one episode at a time); the tasks run in this
process, in worker processes (``workers``), or as Ray tasks on a local Ray instance or a
cluster (``backend="ray"``, docs/benchmark.md), with the same rows.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.registry import (
    BUILTIN_POLICIES,
    is_policy_name,
    is_residual,
    make_policy,
    parse_policy_spec,
    policy_class,
    reads_true_state,
    with_policy_options,
)
from baselines.rollout import run_episode as rollout
from baselines.rollout import run_episodes
from orca_env.env.metrics import row_values
from orca_env.env.metrics import wilson_interval as wilson_interval  # re-exported
from orca_env.env.parallel import parallel_env
from orca_env.files import atomic_path
from orca_env.journal import Interrupted, Journal
from orca_env.records import episode_record
from orca_env.reporting import format_markdown as format_markdown  # re-exported
from orca_env.scenes import load_scene
from orca_env.scenes.options import SCENE_OPTIONS  # the environment options a bench may set

BACKENDS = ("local", "ray")
"""Where :func:`bench` and :func:`sweep` run episodes: ``local`` (this process, or ``workers``
processes) or ``ray`` (one Ray task per episode, on a local Ray instance or a cluster)."""


def episode_seed(seed: int, episode: int) -> int:
    """The seed of episode ``episode`` of a bench seeded with ``seed``."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run: scene, policy and options by name, so it pickles to a worker.

    ``policy`` is a policy spec: ``NAME`` or ``NAME:key=value[,key=value...]`` (see
    :mod:`baselines.registry`), e.g. ``orca:margin=0.05``.
    """

    scene: str
    policy: str
    seed: int
    options: dict[str, Any] = field(default_factory=dict)


def run_episode(job: EpisodeJob, record: bool = False) -> dict[str, Any]:
    """Run one episode to its end; returns the env's episode metrics plus ``seed``, ``robots``.

    The policy is built from the job's spec (its options go to the constructor). With
    ``record`` the result also holds the env (key ``"env"``) for plots and recordings.
    """
    env = parallel_env(job.scene, **job.options)
    metrics = rollout(env, make_policy(job.policy), seed=job.seed)
    metrics["seed"] = job.seed
    if record:
        metrics["env"] = env
    else:
        env.close()
    return metrics


@dataclass(frozen=True)
class EpisodeBatch:
    """Episodes of one scene x policy pair run together in a batched env
    (:func:`baselines.rollout.run_episodes`): one worker task, the same results as one
    :class:`EpisodeJob` per seed."""

    scene: str
    policy: str
    seeds: tuple[int, ...]
    options: dict[str, Any] = field(default_factory=dict)


BATCH_COPIES = 64
"""Most copies of a batched env a bench task runs at once (a pair's longer run of episodes
streams through them)."""


def run_batch(batch: EpisodeBatch) -> list[dict[str, Any]]:
    """Every episode of ``batch``, in seed order: what :func:`run_episode` returns for each."""
    episodes = run_episodes(
        batch.scene, batch.policy, batch.seeds, num_envs=BATCH_COPIES, **batch.options
    )
    for metrics, seed in zip(episodes, batch.seeds, strict=True):
        metrics["seed"] = seed
    return episodes


def _tasks(jobs: list[EpisodeJob], workers: int) -> list[EpisodeJob | EpisodeBatch]:
    """The jobs as worker tasks, in order: the episodes of a built-in policy's pair in batches
    (enough of them to keep ``workers`` busy, at most :data:`BATCH_COPIES` x 4 episodes each),
    a learned residual's (``residual[:PATH]``, whose policy has a batched form) in batches too,
    any other policy loaded from a file or an entry point one episode a task, and so every
    episode of bounded measurements (the ``sensing_neighbors`` option: the batched env
    measures every entity)."""
    pairs: dict[tuple[str, str], list[EpisodeJob]] = {}
    for job in jobs:
        pairs.setdefault((job.scene, job.policy), []).append(job)
    parts = max(1, math.ceil(workers / len(pairs))) if pairs else 1
    tasks: list[EpisodeJob | EpisodeBatch] = []
    for (scene, policy), pair in pairs.items():
        bounded = pair[0].options.get("sensing_neighbors") is not None
        if bounded or not _runs_batched(policy):  # the batched env measures every entity
            tasks.extend(pair)
            continue
        size = min(math.ceil(len(pair) / parts), 4 * BATCH_COPIES)
        for start in range(0, len(pair), size):
            chunk = pair[start : start + size]
            seeds = tuple(j.seed for j in chunk)
            tasks.append(EpisodeBatch(scene, policy, seeds, chunk[0].options))
    return tasks


def _runs_batched(spec: str) -> bool:
    """Whether the episodes of ``spec`` run in batches: a built-in policy, or one whose class
    has a batched form (a ``batched`` method, as ``training.policy.ResidualPolicy``)."""
    name = parse_policy_spec(spec)[0]
    if name in BUILTIN_POLICIES:
        return True
    if not is_residual(spec):
        return False
    return callable(getattr(policy_class(spec), "batched", None))


def _run_task(task: EpisodeJob | EpisodeBatch) -> list[dict[str, Any]]:
    """The episodes of one worker task, in order."""
    return run_batch(task) if isinstance(task, EpisodeBatch) else [run_episode(task)]


def summarize(
    scene: str, policy: str, episodes: list[dict[str, Any]], fair: bool | None = None
) -> dict[str, Any]:
    """One benchmark row from a scene x policy pair's episode metrics (what
    :func:`baselines.rollout.run_episode` or :func:`run_episode` returns).

    ``policy`` is the row's label: a policy spec (its ``fair`` is read from the policy's
    ``needs_true_state``) or any name (``fair`` True unless given). Keys: ``scene``,
    ``policy``, ``fair`` (False for policies that read the true state), then
    the row values of :func:`orca_env.env.metrics.row_values`: every key of the row, in order,
    is in ``orca_env.env.metrics.ROW_VALUES``, and its unit, meaning and aggregation over the
    episodes in ``METRIC_TABLE`` (docs/benchmark.md, the JSON rows). Every value is finite or
    None, so rows are strict JSON.

    Raises:
        ValueError: no episodes.
    """
    if not episodes:
        raise ValueError(f"summarize {scene!r} x {policy!r}: no episodes to summarize")
    if fair is None:
        fair = not reads_true_state(policy) if is_policy_name(policy) else True
    return {"scene": scene, "policy": policy, "fair": fair, **row_values(episodes)}


VALIDATION_SEED = 1
"""The bench seed of every choice: checkpoints, which training seed is shipped, tuned options."""
TEST_SEED = 2
"""The bench seed of the reported figures (the leaderboard): nothing is chosen on it."""


@dataclass(frozen=True)
class BenchResult:
    """What :func:`run_bench` gives: one row per scene x policy pair, in order, and the same
    pairs' per-episode records (``cells``: ``scene``, ``policy``, ``fair``, ``episodes``, a
    list of :func:`orca_env.records.episode_record` in episode order)."""

    rows: list[dict[str, Any]]
    cells: list[dict[str, Any]]


def bench(
    scenes: Sequence[str],
    policies: Sequence[str],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    options: dict[str, Any] | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    journal: Journal | None = None,
) -> list[dict[str, Any]]:
    """Every scene x policy pair over ``episodes`` episodes; one row per pair (see summarize).

    ``policies`` are specs (``NAME`` or ``NAME:key=value[,...]``); a row's ``policy`` is the
    whole spec, so two variants of one policy are two rows. :func:`run_bench` also gives
    every episode's record.

    ``backend="ray"`` runs every episode as a Ray task, with the same rows as ``"local"``
    whatever the number of Ray workers. An already initialised Ray is used as is; else
    ``ray.init(address=address)`` connects to a cluster (``"auto"``, ``"ray://HOST:10001"``,
    ``"HOST:PORT"``), or without ``address`` a local Ray instance of ``workers`` CPUs starts,
    and is shut down when the bench ends.

    With a ``journal`` (:class:`orca_env.journal.Journal`) every finished episode batch is
    kept in its folder, and a journal opened with ``resume=True`` gives back the batches an
    interrupted run finished: the rows are those of an uninterrupted run. Ctrl-C or SIGTERM
    stops the worker processes at once and raises :class:`orca_env.journal.Interrupted` (a
    ``KeyboardInterrupt``); a worker process that dies is replaced and its batches rerun.
    Removing the journal once the results are safe is the caller's (the CLI does).

    Raises:
        ValueError: ``episodes`` or ``workers`` below 1, a negative ``seed``, an unknown scene
            or policy, a malformed spec or an option the policy does not take, an unknown
            backend or an ``address`` without ``backend="ray"``, before any episode runs.
        ImportError: ``backend="ray"`` without Ray installed (the ``[ray]`` extra).
        ConnectionError: no Ray cluster answers at ``address``.
    """
    return run_bench(
        scenes, policies, episodes, seed, workers, options, progress, backend, address, journal
    ).rows


def run_bench(
    scenes: Sequence[str],
    policies: Sequence[str],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    options: dict[str, Any] | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    journal: Journal | None = None,
) -> BenchResult:
    """:func:`bench`'s rows and every episode's record (arguments and errors as there)."""
    check_counts(episodes=episodes, workers=workers, seed=seed)
    check_backend(backend, address)
    opts = dict(options or {})
    for spec in policies:
        make_policy(spec)  # unknown names and bad options fail here, before any work
    for name in scenes:
        load_scene(name, **{k: v for k, v in opts.items() if k in SCENE_OPTIONS})
    if opts.get("sensing_neighbors") is not None:
        _check_bounded(scenes[0] if scenes else None, policies, opts)
    jobs = [
        EpisodeJob(s, p, episode_seed(seed, k), opts)
        for s in scenes
        for p in policies
        for k in range(episodes)
    ]
    with ray_session(backend, address, workers):
        results = _run_all(jobs, workers, progress, backend, journal)
    rows, cells, i = [], [], 0
    for s in scenes:
        for p in policies:
            mine = results[i : i + episodes]
            row = summarize(s, p, mine)
            rows.append(row)
            records = [episode_record(k, m) for k, m in enumerate(mine)]
            cells.append({"scene": s, "policy": p, "fair": row["fair"], "episodes": records})
            i += episodes
    return BenchResult(rows, cells)


def _check_bounded(scene: str | None, policies: Sequence[str], options: dict[str, Any]) -> None:
    """ValueError, before any episode runs, for a policy that does not read bounded
    measurements (``sensing_neighbors``): each is reset once on ``scene`` with ``options``."""
    if scene is None:
        return
    from orca_env.env.policy import context_of

    env = parallel_env(scene, **options)
    try:
        env.reset(seed=0)
        for spec in policies:
            policy = make_policy(spec)
            try:
                policy.reset(context_of(env, policy), seed=0)
            except ValueError as err:
                raise ValueError(
                    f"sensing_neighbors={options['sensing_neighbors']}: {err}"
                ) from None
    finally:
        env.close()


def evaluate(
    policy: Any,
    scenes: Sequence[str] = ("scene1", "scene2", "scene3"),
    episodes: int = 20,
    seed: int = 0,
    workers: int = 1,
    options: dict[str, Any] | None = None,
    progress: bool = False,
    name: str | None = None,
) -> list[dict[str, Any]]:
    """Bench rows of your own policy (or several) on ``scenes``: what ``orca-env bench`` gives
    for a registered one, on the same episodes (seeds from ``seed``), so the rows compare with
    the leaderboard's.

    ``policy`` is a policy spec (a registered name, ``module:Name`` or ``path/file.py:name``,
    with options), a policy object, a policy class, a factory, or a plain function
    ``(measurement) -> velocity`` / ``(observations) -> actions`` (:mod:`baselines.user`), or
    a list of any of these (one row each per scene). An object's row is labelled ``name`` or
    its ``__name__`` (its class's name for an instance). Specs run in ``workers`` processes;
    objects too where worker processes are forked from this one (Linux), else give a spec.
    The other arguments are :func:`bench`'s.

    Raises:
        ValueError: as :func:`bench`; a label that is a registered policy's name; objects
            with ``workers`` > 1 where processes are not forked.
    """
    import multiprocessing

    from baselines.registry import register_object

    given = list(policy) if isinstance(policy, (list, tuple)) else [policy]
    specs = []
    for item in given:
        if isinstance(item, str):
            specs.append(item)
            continue
        label = name if name is not None and len(given) == 1 else None
        label = label or getattr(item, "__name__", None) or type(item).__name__
        label = "".join(c for c in label if c.isalnum() or c == "_") or "policy"  # <lambda>
        base, k = label, 1
        while label in specs:  # two objects of one name in a call: two rows
            k += 1
            label = f"{base}_{k}"
        if workers > 1 and multiprocessing.get_start_method() != "fork":
            raise ValueError(
                f"evaluate: {label} is a Python object, and worker processes here are not forked "
                "from this one: pass workers=1, or a spec ('module:Name' or 'file.py:name')"
            )
        specs.append(register_object(label, item))
    return run_bench(
        scenes, specs, episodes, seed=seed, workers=workers, options=options, progress=progress
    ).rows


def check_counts(**counts: int) -> None:
    """ValueError naming the first bad one: ``seed`` must be an integer >= 0, any other
    count (``episodes``, ``workers``) an integer >= 1."""
    for name, value in counts.items():
        low = 0 if name == "seed" else 1
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def check_backend(backend: str, address: str | None) -> None:
    """ValueError on a backend not in :data:`BACKENDS`, or an ``address`` without ``ray``."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"an address ({address!r}) needs backend 'ray'")


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            f"backend 'ray' needs Ray ({err}): pip install 'orca-env[ray]' "
            "(with -c requirements/constraints.txt for the tested versions)"
        ) from None
    return ray


@contextlib.contextmanager
def ray_session(backend: str, address: str | None, workers: int) -> Iterator[None]:
    """Ray initialised for the block when ``backend`` is ``"ray"`` (else nothing happens).

    An initialised Ray is used as is. Otherwise ``ray.init(address=address)`` (a cluster) or,
    with no ``address``, a local instance of ``workers`` CPUs; what the block started it shuts
    down at the end.

    Raises:
        ImportError: Ray is not installed.
        ConnectionError: no Ray cluster answers at ``address``.
    """
    if backend != "ray":
        yield
        return
    ray = _import_ray()
    if ray.is_initialized():
        yield
        return
    import logging

    if address is not None:
        _check_reachable(address)
    try:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, logging_level=logging.WARNING)
        else:
            ray.init(address=address, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as err:
        where = "a local Ray instance" if address is None else f"the Ray cluster at {address!r}"
        raise ConnectionError(f"cannot start or reach {where}: {err}") from None
    try:
        yield
    finally:
        ray.shutdown()


def _check_reachable(address: str) -> None:
    """ConnectionError, within seconds, when nothing listens at a ``[ray://]HOST:PORT`` address
    (Ray itself retries for minutes); ``auto`` and other forms are left to Ray."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5).close()
    except OSError as err:
        raise ConnectionError(f"cannot reach the Ray cluster at {address!r}: {err}") from None


def to_json(value: Any) -> str:
    """Strict JSON text (RFC 8259, indented, newline-terminated) of bench rows, sweep rows or
    episode metrics: an infinite float (a clearance with nothing to be near) is written as
    ``null``; NaN raises ValueError."""
    return json.dumps(_no_infinities(value), indent=2, allow_nan=False) + "\n"


def _no_infinities(value: Any) -> Any:
    if isinstance(value, (float, np.floating)) and math.isinf(value):
        return None
    if isinstance(value, dict):
        return {k: _no_infinities(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_no_infinities(v) for v in value]
    return value


def _run_all(
    jobs: list[EpisodeJob],
    workers: int,
    progress: bool,
    backend: str = "local",
    journal: Journal | None = None,
) -> list[dict[str, Any]]:
    """The results of ``jobs``, in order: run as worker tasks (:func:`_tasks`) in this process,
    ``workers`` processes or Ray tasks; with a ``journal`` the tasks it holds are taken from
    it and every task finished here is written to it.

    Raises:
        Interrupted: on Ctrl-C or SIGTERM, after the workers are stopped (what finished is in
            the journal).
    """
    from tqdm import tqdm

    tasks = _tasks(jobs, workers)
    results: list[list[dict[str, Any]] | None] = [None] * len(tasks)
    if journal is not None:
        results = [journal.get(task) for task in tasks]
    todo = [i for i, found in enumerate(results) if found is None]
    kept = sum(len(found) for found in results if found is not None)
    bar = tqdm(
        total=len(jobs), initial=kept, desc="episodes", unit="ep", disable=not progress, leave=False
    )

    def finished(i: int, episodes: list[dict[str, Any]]) -> None:
        results[i] = episodes
        if journal is not None:
            journal.put(tasks[i], episodes)
        bar.update(len(episodes))

    try:
        with _sigterm_interrupts():
            if backend == "ray":
                _run_on_ray(tasks, todo, finished)
            elif min(workers, len(todo)) <= 1:
                for i in todo:
                    finished(i, _run_task(tasks[i]))
            else:
                _run_in_pool(tasks, todo, min(workers, len(todo)), finished)
    except KeyboardInterrupt:
        done = sum(found is not None for found in results)
        raise Interrupted(done, len(tasks), journal) from None
    finally:
        bar.close()
    return [episode for found in results if found is not None for episode in found]


MAX_POOL_RESTARTS = 3
"""How often a local bench replaces its worker processes after one died (killed, out of
memory) before it gives up; the dead workers' unfinished tasks are run again each time."""


def _run_in_pool(
    tasks: list[EpisodeJob | EpisodeBatch],
    todo: list[int],
    workers: int,
    finished: Callable[[int, list[dict[str, Any]]], None],
) -> None:
    """Run ``tasks[i]`` for every i in ``todo`` in ``workers`` processes, calling ``finished(i,
    episodes)`` as each completes; a pool whose worker died is replaced and its unfinished
    tasks rerun (at most :data:`MAX_POOL_RESTARTS` times). Any other error, or an interrupt,
    stops the workers at once and is raised."""
    left = set(todo)
    restarts = 0
    while left:
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(left)),
            initializer=_worker_start,
            initargs=(os.getpid(),),
        )
        futures = {pool.submit(_run_task, tasks[i]): i for i in sorted(left)}
        try:
            for future in as_completed(futures):
                i = futures[future]
                finished(i, future.result())
                left.discard(i)
        except BrokenProcessPool:
            for future, i in futures.items():  # what finished before the worker died
                done = i in left and future.done() and not future.cancelled()
                if done and future.exception() is None:
                    finished(i, future.result())
                    left.discard(i)
            _stop_pool(pool)
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                raise RuntimeError(
                    f"bench: a worker process died {restarts} times (killed, or out of memory?); "
                    f"{len(left)} episode batch(es) not run"
                ) from None
            print(
                f"orca-env: a worker process died; rerunning {len(left)} unfinished episode "
                f"batch(es) in new workers (restart {restarts} of {MAX_POOL_RESTARTS})",
                file=sys.stderr,
            )
            continue
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)


def _worker_start(parent: int) -> None:
    """Set up a bench worker process: Ctrl-C is left to the main process (which stops the
    workers), and on Linux the worker is killed when the main process dies, however it dies
    (``PR_SET_PDEATHSIG``), so that no worker outlives it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() != parent:  # the main process died before the prctl
        os._exit(1)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel ``pool``'s queued tasks and end its processes now (terminate, then kill)."""
    # Python 3.11's executor has no terminate_workers(): its process table is private.
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():
            process.kill()
            process.join(timeout=5)


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt in the block (so that it stops the workers and keeps
    the journal, as Ctrl-C does), where this is the main thread and SIGTERM has its default
    action; the handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_on_ray(
    tasks: list[EpisodeJob | EpisodeBatch],
    todo: list[int],
    finished: Callable[[int, list[dict[str, Any]]], None],
) -> None:
    """One Ray task per ``tasks[i]``, i in ``todo`` (Ray initialised), ``finished(i,
    episodes)`` called as each completes; an interrupt cancels the pending ones."""
    ray = _import_ray()
    remote = ray.remote(num_cpus=1)(_run_task)
    position = {remote.remote(tasks[i]): i for i in todo}
    pending = list(position)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                finished(position[ref], ray.get(ref))
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


SWEEP_PARAMETERS = {
    "obstacle_speed_ratio": "dynamic obstacles' max speed / robots' max speed",
    "noise_std": "position noise standard deviation per axis (m)",
    "margin": "safety margin added to each robot's own radius by the policy (m)",
}
"""Parameters :func:`sweep` can vary, with their axis labels."""


def sweep(
    scene: str,
    policies: Sequence[str],
    parameter: str,
    values: Sequence[float],
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    options: dict[str, Any] | None = None,
    backend: str = "local",
    address: str | None = None,
    journal: Journal | None = None,
) -> list[dict[str, Any]]:
    """Bench rows of ``scene`` for every value of ``parameter`` (each row gains ``parameter``
    and ``value``). ``obstacle_speed_ratio`` is the dynamic obstacles' speed in units of the
    robots' max speed; ``noise_std`` is in metres; ``margin`` (m) is set (or replaced) in
    every policy spec's options (``orca`` runs as ``orca:margin=VALUE``), and the rows keep
    the spec as given, one line per policy in :func:`plot_sweep`. ``options`` are environment
    options for every run (the swept one wins). ``backend`` and ``address`` are as for
    :func:`bench` (one Ray session serves every value), and so is ``journal`` (one journal
    serves every value).

    Raises:
        ValueError: an unknown parameter, scene or policy, a bad count or backend (see
            :func:`bench`), a value the parameter cannot take (e.g. a negative noise), or
            (``margin``) a policy that takes no ``margin`` option, before any episode runs.
        ImportError, ConnectionError: as for :func:`bench`.
    """
    if parameter not in SWEEP_PARAMETERS:
        raise ValueError(f"parameter must be one of {sorted(SWEEP_PARAMETERS)}, got {parameter!r}")
    check_counts(episodes=episodes, workers=workers, seed=seed)
    check_backend(backend, address)
    if not values:
        raise ValueError(f"sweep over {parameter}: no values")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"sweep over {parameter}: values must be numbers, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"sweep over {parameter}: values must be finite, got {value!r}")
    opts = dict(options or {})
    given = list(policies)
    if parameter == "margin":
        variants = [[with_policy_options(p, margin=float(v)) for p in given] for v in values]
        for spec in dict.fromkeys(s for specs in variants for s in specs):
            make_policy(spec)  # a bad margin value fails here, before any work
    else:
        variants = [given for _ in values]
    scene_options = {k: v for k, v in opts.items() if k in SCENE_OPTIONS}
    robot_speed = load_scene(scene, **scene_options).max_speed
    runs = []
    for value in values:
        run_options = dict(opts)
        if parameter == "obstacle_speed_ratio":
            run_options["obstacle_speed"] = float(value) * robot_speed
        elif parameter == "noise_std":
            run_options["noise_std"] = float(value)
        try:  # every value is checked before the first runs
            load_scene(scene, **{k: v for k, v in run_options.items() if k in SCENE_OPTIONS})
        except ValueError as err:
            raise ValueError(f"sweep over {parameter}, value {value:g}: {err}") from None
        runs.append(run_options)
    rows = []
    with ray_session(backend, address, workers):
        for value, specs, run_options in zip(values, variants, runs, strict=True):
            found = bench(
                [scene], specs, episodes, seed, workers, run_options, progress,
                backend=backend, journal=journal,
            )  # fmt: skip
            for spec, row in zip(given, found, strict=True):
                rows.append({**row, "policy": spec, "parameter": parameter, "value": float(value)})
    return rows


SWEEP_METRICS = {
    "collision_rate": "collision rate (episodes with any collision)",
    "dynamic_collision_rate": "episodes with a collision with a dynamic obstacle",
    "collision_rate_1mm": "collision rate, overlaps deeper than 1 mm",
    "dynamic_collision_rate_1mm": "episodes with a dynamic obstacle overlap deeper than 1 mm",
}
"""Rates :func:`plot_sweep` can draw (each has a ``_ci95`` interval in the rows)."""


def plot_sweep(
    rows: list[dict[str, Any]], path: str, title: str = "", metric: str = "collision_rate"
) -> str:
    """``metric`` (with its Wilson 95 % interval) against the swept value, one line per
    policy; writes ``path`` and returns it."""
    if metric not in SWEEP_METRICS:
        raise ValueError(f"metric must be one of {sorted(SWEEP_METRICS)}, got {metric!r}")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), dpi=120)
    ax = fig.subplots()
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = sorted((r for r in rows if r["policy"] == policy), key=lambda r: r["value"])
        x = [r["value"] for r in mine]
        y = [r[metric] for r in mine]
        low = [r[metric] - r[f"{metric}_ci95"][0] for r in mine]
        high = [r[f"{metric}_ci95"][1] - r[metric] for r in mine]
        label = policy + ("" if mine[0]["fair"] else " (true state)")
        ax.errorbar(x, y, yerr=[low, high], marker="o", capsize=3, label=label)
    ax.set_xlabel(SWEEP_PARAMETERS[rows[0]["parameter"]])
    ax.set_ylabel(SWEEP_METRICS[metric])
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=7)
    with atomic_path(path) as temporary:
        fig.savefig(temporary, bbox_inches="tight")
    return path
