"""The ``orca-env`` command line.

Every error is one line on stderr, ``orca-env: MESSAGE``, with exit status 2 (argparse's usage
errors exit 2 too); ``orca-env --debug COMMAND ...`` shows the traceback instead. Counts,
seeds and other numbers are checked as they are parsed, and output paths (their folders made)
before any episode runs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shlex
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from baselines.batched import has_batched_form
from baselines.registry import (
    BUILTIN_POLICIES,
    make_policy,
    policy_class,
    policy_names,
    policy_options,
    takes_path,
    with_policy_options,
)
from orca_env import __version__, reporting
from orca_env import bench as benchmark  # runs go through the module: one place to patch them
from orca_env.bench import (
    BACKENDS,
    SWEEP_METRICS,
    SWEEP_PARAMETERS,
    EpisodeJob,
    episode_seed,
    plot_sweep,
    to_json,
)
from orca_env.compare import (
    BOOTSTRAP_SEED,
    check_policies,
    compare_cells,
    compare_records,
    format_comparison,
)
from orca_env.env.observations import OBSERVATIONS
from orca_env.env.parallel import parallel_env
from orca_env.env.recording import SUFFIXES, record_episode
from orca_env.env.rendering import trajectory_figure
from orca_env.env.single_agent import orca_on_true_state
from orca_env.files import atomic_path, check_writable, write_atomic
from orca_env.journal import Interrupted, Journal, JournalError
from orca_env.leaderboard import Board, board_html, board_json, board_markdown, build_board
from orca_env.perf import (
    BATCHED_SCALE_COPIES,
    VMAS_INSTALL,
    batched_scale_row,
    env_steps_per_second,
    format_observation_figures,
    format_scale,
    observation_figures,
    obstacle_prep_report,
    policy_steps_per_second,
    pyrvo_loop_steps_per_second,
    rows_as_dicts,
    run_perf,
    scale_steps_per_second,
    startup_seconds,
    vector_steps_per_second,
    vmas_steps_per_second,
)
from orca_env.plotting import plot_front, plot_trajectories
from orca_env.records import merge_records, records_document, records_to_json
from orca_env.reference.rvo2_examples import EXAMPLES, RunResult, SolverName, run_example
from orca_env.scenes import list_scenes, load_scene
from orca_env.scenes.loader import NeighborCountWarning
from orca_env.scenes.options import SCENE_OPTION_TABLE, SCENE_OPTIONS, SceneOption
from orca_env.submission import (
    file_hashes,
    read_submission,
    submission_document,
    submission_to_json,
    verify,
)


class CliError(Exception):
    """An error ``orca-env`` reports as one line, ``orca-env: MESSAGE`` (exit status 2)."""


_USER_ERRORS = (CliError, ValueError, OSError, ImportError, RuntimeError)
"""What bad input or a missing tool raises; anything else is reported as unexpected."""

RESIDUAL_HELP = (
    "residual (the shipped model) or residual:PATH (a saved one, PATH.zip + PATH.json). "
    "Loading a model unpickles code stored in its zip and runs it, as Stable-Baselines3's "
    "load does: only load model files you trust"
)


def _integer(low: int | None, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer from ``low`` (to ``high``; None: unbounded)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            if low is None:
                bound = f"<= {high:,}"
            else:
                bound = f">= {low}" if high is None else f"from {low} to {high:,}"
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {text!r}")
        return value

    return parse


def _number(
    low: float | None = None,
    *,
    strict: bool = False,
    allow_inf: bool = False,
    high: float | None = None,
) -> Callable[[str], float]:
    """An argparse type: a float, finite (or ``inf`` where allowed), above ``low`` (``strict``:
    not equal to it) and up to ``high``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if math.isnan(value) or (math.isinf(value) and not (allow_inf and value > 0)):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if low is not None and (value <= low if strict else value < low):
            raise argparse.ArgumentTypeError(
                f"must be {'>' if strict else '>='} {low:g}, got {text!r}"
            )
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high:g}, got {text!r}")
        return value

    return parse


_POSITIVE = _integer(1)
_SEED = _integer(0)


def _seed_argument(parser: argparse.ArgumentParser, what: str = "seed") -> None:
    parser.add_argument("--seed", type=_SEED, default=0, help=f"{what} (an integer >= 0)")


def _output_file(path: str | None, option: str, suffixes: Sequence[str] = ()) -> Path | None:
    """Check an output file before any work: a suffix among ``suffixes`` (when given), not a
    folder, its folder made if missing and writable. CliError naming ``option`` otherwise."""
    if path is None:
        return None
    out = Path(path)
    if suffixes and out.suffix.lower() not in suffixes:
        raise CliError(
            f"{option} {path}: the suffix must be one of {', '.join(suffixes)}, "
            f"got {repr(out.suffix) if out.suffix else 'none'}"
        )
    if out.is_dir():
        raise CliError(f"{option} {path}: is a directory; give a file path")
    _output_folder(out.parent, option, shown=path)
    if out.exists() and not os.access(out, os.W_OK):
        raise CliError(f"{option} {path}: the file is not writable")
    try:
        check_writable(out)
    except OSError as err:
        raise CliError(f"{option} {err}") from None
    return out


def _output_folder(path: str | Path, option: str, shown: str | None = None) -> Path:
    """Make the folder ``path`` (and its parents) if missing; CliError naming ``option`` when
    it cannot be made or written into."""
    folder = Path(path)
    label = f"{option} {shown if shown is not None else path}"
    blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise CliError(f"{label}: {blocker} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError(f"{label}: cannot make the folder {folder}: {err.strerror or err}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CliError(f"{label}: the folder {folder} is not writable")
    return folder


def _figure_suffixes() -> tuple[str, ...]:
    """The suffixes matplotlib can save a figure as (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{s}" for s in sorted(FigureCanvasBase.get_supported_filetypes()))


def _cmd_perf(args: argparse.Namespace) -> int:
    if args.obstacle_prep:
        print(obstacle_prep_report())
        return 0
    json_out = _output_file(args.json, "--json")
    use_pyrvo = not args.no_pyrvo
    if use_pyrvo:
        try:
            import pyrvo  # noqa: F401
        except ImportError:
            print("pyrvo not installed (pip install --no-deps pyrvo==0.4.3): timing ours only")
            use_pyrvo = False
    warm_inner, warm_wall = startup_seconds(cold=False)
    rows = run_perf(
        sizes=tuple(args.sizes),
        layouts=tuple(args.layouts),
        obstacle_modes=(False, True) if args.obstacles == "both" else (args.obstacles == "yes",),
        repeats=args.repeats,
        use_pyrvo=use_pyrvo,
    )
    figures = rows_as_dicts(rows)
    print(reporting.format_perf(figures))
    for line in reporting.perf_growth(figures):
        print(line)
    print(
        f"fresh process, warm on-disk cache: first solve {warm_inner:.2f} s after start of "
        f"imports, {warm_wall:.2f} s for the whole process"
    )
    report = {"rows": figures, "startup_warm_s": warm_inner}
    if args.cold:
        cold_inner, cold_wall = startup_seconds(cold=True)
        print(f"cold compile (empty cache): {cold_inner:.2f} s ({cold_wall:.2f} s process)")
        report["startup_cold_s"] = cold_inner
    if json_out is not None:
        write_atomic(json_out, to_json(report))
    return 0


def _cmd_example(args: argparse.Namespace) -> int:
    if args.plot is not None:
        _output_file(args.plot, "--plot", _figure_suffixes())
    example = EXAMPLES[args.name]()
    solvers: list[SolverName] = ["orca_env", "pyrvo"] if args.compare else [args.solver]
    print(reporting.EXAMPLE_RUNS_HEADER)
    results: dict[SolverName, list[RunResult]] = {s: [] for s in solvers}
    for solver in solvers:
        for seed in range(args.seed, args.seed + args.seeds):
            record = args.plot is not None and seed == args.seed and solver == solvers[0]
            result = run_example(example, seed, solver, record=record)
            results[solver].append(result)
            print(reporting.example_run_row(example, result))
            if record and result.trajectory is not None:  # recorded: never None
                out = plot_trajectories(
                    result.trajectory,
                    args.plot,
                    obstacles=example.obstacles,
                    goals=example.goals,
                    title=f"RVO2 {example.name} example, {solver}, seed {seed}",
                )
                print(f"wrote {out}")
    print("\n" + reporting.format_example_summary(results))
    return 0


def _cmd_perf_env(args: argparse.Namespace) -> int:
    _check_names([args.scene], args.policy or [])
    options = scene_options(args)
    observation = observation_options(args)
    if observation:
        copies = args.num_envs or [8]
        rows = observation_figures(args.scene, copies, args.steps, args.seed, options, observation)
        try:
            r: float | None = pyrvo_loop_steps_per_second(12)
        except ImportError:
            r = None
        print(format_observation_figures(args.scene, options, observation, rows, r))
        return 0
    if options:
        return _perf_env_scale(args, options)
    figures = env_steps_per_second(args.scene, steps=args.steps, seed=args.seed)
    extra = [
        (
            f"{args.scene} parallel env driven by {spec} (the bench's rollout)",
            policy_steps_per_second(args.scene, spec, steps=args.steps, seed=args.seed),
        )
        for spec in args.policy or []
    ]
    for copies in args.num_envs or []:
        steps = max(100, args.steps // copies)
        drives = [("orca", "ORCA on the true state"), ("zero", "zero commands")]
        drives += [
            (s, f"driven by {s} (batched)") for s in args.policy or [] if has_batched_form(s)
        ]
        for drive, what in drives:
            label = f"{args.scene} vector_env, {copies} copies, {what}"
            rate = vector_steps_per_second(args.scene, copies, steps, args.seed, drive)
            extra.append((label, rate))
    for copies in args.vmas or []:
        label = f"VMAS navigation, 12 agents, {copies} envs (torch CPU, 1 thread, zero actions)"
        try:
            extra.append(
                (label, vmas_steps_per_second(copies, steps=max(20, args.steps // copies)))
            )
        except ImportError as error:
            raise SystemExit(f"orca-env perf-env: {error}") from None
    try:
        loop: float | None = pyrvo_loop_steps_per_second(int(figures["robots"]), steps=args.steps)
    except ImportError:
        loop = None
    print(reporting.format_perf_env(args.scene, figures, loop, extra))
    return 0


def _perf_env_scale(args: argparse.Namespace, options: dict[str, Any]) -> int:
    """``perf-env`` with scene options: each ``--policy`` (default orca) driving the scene with
    those options for ``--steps`` steps, and each one with a batched form driving
    ``vector_env`` with them (``--num-envs`` copies, default 64, ``--steps // E`` batched
    steps, at least 20; not with ``sensing_neighbors``, which the batched env does not take),
    against R (pyrvo, 12 agents) timed in the same run."""
    specs = args.policy or ["orca"]
    rows = [
        scale_steps_per_second(args.scene, spec, args.steps, args.seed, **options) for spec in specs
    ]
    if "sensing_neighbors" not in options:
        for copies in args.num_envs or [BATCHED_SCALE_COPIES]:
            rows += [
                batched_scale_row(
                    args.scene, spec, copies, max(20, args.steps // copies), args.seed, **options
                )
                for spec in specs
                if has_batched_form(spec)
            ]
    try:
        loop: float | None = pyrvo_loop_steps_per_second(12)
    except ImportError:
        loop = None
    print(format_scale(args.scene, options, rows, loop))
    return 0


def _cmd_scenes(args: argparse.Namespace) -> int:
    out_dir = _output_folder(args.out, "--out") if args.out else Path()
    print(reporting.SCENES_HEADER)
    for name in list_scenes():
        env = parallel_env(name)
        env.reset(seed=args.seed)
        picture = "-"
        if args.out:
            while env.agents:
                commands = orca_on_true_state(env)
                env.step({a: commands[env.agent_name_mapping[a]] for a in env.agents})
            picture = str(
                trajectory_figure(
                    env,
                    out_dir / f"{name}.png",
                    title=f"{name}: plain ORCA on the true state, seed {args.seed}",
                )
            )
        scene = env.scene
        print(
            reporting.scene_row(
                name,
                env.metadata["name"],
                scene.num_robots,
                len(scene.obstacles),
                len(scene.dynamic_obstacles),
                env.num_steps,
                picture,
            )
        )
        env.close()
    return 0


def _dest(option: SceneOption) -> str:
    """The argparse attribute of a scene option's flag (``--noise`` -> ``noise``)."""
    return option.flag.removeprefix("--").replace("-", "_")


def scene_options(args: argparse.Namespace) -> dict[str, Any]:
    """The scene options given on the command line, by keyword (unset ones are left out): for
    any parser :func:`add_scene_options` filled (the training scripts' too)."""
    given = {o.name: getattr(args, _dest(o)) for o in SCENE_OPTION_TABLE}
    return {name: value for name, value in given.items() if value is not None}


def _scene_option_type(option: SceneOption) -> Callable[[str], int | float]:
    """The argparse type of a number option: its bounds checked as the command line is read."""
    if option.kind is int:
        low = None if option.low is None else int(option.low)
        return _integer(low, None if option.high is None else int(option.high))
    return _number(
        option.low,
        strict=not option.low_inclusive,
        allow_inf=option.allow_inf,
        high=option.high,
    )


def add_scene_options(parser: argparse.ArgumentParser) -> None:
    """One flag per row of :data:`orca_env.scenes.options.SCENE_OPTION_TABLE`, default None."""
    for option in SCENE_OPTION_TABLE:
        if option.choices:
            parser.add_argument(
                option.flag, choices=list(option.choices), default=None, help=option.help
            )
        else:
            parser.add_argument(
                option.flag,
                type=_scene_option_type(option),
                default=None,
                help=f"{option.help}; {option.bounds()}",
            )


OBSERVATION_FLAGS: tuple[tuple[str, str], ...] = (
    ("--observation", "observation"),
    ("--lidar-beams", "lidar_beams"),
    ("--lidar-range", "lidar_range"),
    ("--lidar-fov", "lidar_fov"),
    ("--lidar-noise", "lidar_noise"),
)
"""The env's observation options as command-line flags (flag, keyword of ``parallel_env``)."""


def add_observation_options(parser: argparse.ArgumentParser) -> None:
    """The flags of :data:`OBSERVATION_FLAGS`, default None (the env's defaults)."""
    parser.add_argument(
        "--observation",
        choices=list(OBSERVATIONS),
        default=None,
        help="the robots' observation: default (nearest entities and edges) or lidar",
    )
    parser.add_argument(
        "--lidar-beams", type=_POSITIVE, default=None, help="lidar beams per robot (>= 1)"
    )
    parser.add_argument(
        "--lidar-range", type=_number(0.0, strict=True), default=None, help="lidar range, m (> 0)"
    )
    parser.add_argument(
        "--lidar-fov",
        type=_number(0.0, strict=True, high=2.0 * math.pi),
        default=None,
        help="lidar field of view, rad (in (0, 2 pi])",
    )
    parser.add_argument(
        "--lidar-noise",
        type=_number(0.0),
        default=None,
        help="lidar range noise (standard deviation), m (>= 0)",
    )


def observation_options(args: argparse.Namespace) -> dict[str, Any]:
    """The observation options given on the command line, by keyword (unset ones left out):
    for any parser :func:`add_observation_options` filled."""
    given = {name: getattr(args, flag[2:].replace("-", "_")) for flag, name in OBSERVATION_FLAGS}
    return {name: value for name, value in given.items() if value is not None}


def _add_backend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="local",
        help="where episodes run: local (this process, or --workers processes) or ray (one Ray "
        "task per episode, same JSON; needs the [ray] extra)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the Ray cluster (auto, HOST:PORT, ray://HOST:10001); without "
        "it a local Ray instance of --workers CPUs starts",
    )


def _check_backend(args: argparse.Namespace) -> None:
    if args.address is not None and args.backend != "ray":
        raise CliError("--address needs --backend ray")


def _command_line(args: argparse.Namespace) -> str:
    """The ``orca-env ...`` command that was run, shell-quoted (for the files it writes)."""
    return "orca-env " + " ".join(shlex.quote(a) for a in args.argv)


def _add_wide_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--wide",
        action="store_true",
        help="print the whole table (14 columns, as in the markdown files) instead of the "
        "compact one (9 columns: > 1 mm rate, any contact, success, safe success, time, stuck)",
    )


def _add_journal_options(parser: argparse.ArgumentParser, beside: str) -> None:
    parser.add_argument(
        "--journal",
        default=None,
        metavar="DIR",
        help="keep every finished episode batch in this folder while the run goes on, so that "
        f"an interrupted run can resume (default: {beside}; without one, no journal); the "
        "folder is removed once the results are written",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run of the same command from its journal: the finished "
        "batches are taken from it, the rest run, and the results are byte-identical to an "
        "uninterrupted run's",
    )


def _journal(args: argparse.Namespace, outputs: Sequence[Path | None]) -> Journal | None:
    """The run's journal: ``--journal``, else ``FILE.journal`` beside the first output file
    given (None when there is none). CliError when it cannot be used as asked."""
    folder: Path | None = None if args.journal is None else Path(args.journal)
    if folder is None:
        first = next((p for p in outputs if p is not None), None)
        if first is None:
            if args.resume:
                raise CliError("--resume: no journal to resume from; give --journal DIR")
            return None
        folder = first.with_name(first.name + ".journal")
    try:
        return Journal(folder, resume=args.resume)
    except (JournalError, OSError) as err:
        raise CliError(f"--journal: {err}") from None


def _check_names(scenes: list[str], policies: list[str], options: dict | None = None) -> None:
    """CliError on a scene that does not load (an unknown name, a missing file or folder, a bad
    field, or a bad option in ``options``), or an unknown policy, a malformed policy spec or an
    option (or value) the policy does not take."""
    scene_options = {k: v for k, v in (options or {}).items() if k in SCENE_OPTIONS}
    for scene in scenes:
        with warnings.catch_warnings():  # the run warns, once
            warnings.simplefilter("ignore", NeighborCountWarning)
            try:
                load_scene(scene, **scene_options)
            except (ValueError, OSError) as err:
                raise CliError(str(err)) from err
    for policy in policies:
        try:
            if takes_path(policy):
                policy_class(policy)  # found; its model is loaded once, later
            else:
                make_policy(policy)  # the spec's options and their values
        except (ValueError, TypeError) as err:
            raise CliError(str(err)) from err


PAPER_SCENES = ("scene1", "scene2", "scene3")
"""The paper's scenes: what ``bench`` runs by default and ``reproduce`` runs."""

REPRODUCE_FIGURES = ("orca", "orca_kf")
"""The policies ``reproduce`` draws an episode of per scene (the paper's comparison)."""


def _cmd_run(args: argparse.Namespace) -> int:
    options = {**scene_options(args), **observation_options(args)}
    _check_names([args.scene], [args.policy], options)
    _output_file(args.gif, "--gif", SUFFIXES)
    if args.plot is not None:
        _output_file(args.plot, "--plot", _figure_suffixes())
    json_out = None if args.json in (None, "-") else _output_file(args.json, "--json")
    if args.gif:
        env = parallel_env(args.scene, render_mode="rgb_array", **options)
        record_episode(
            env, make_policy(args.policy), args.gif, seed=args.seed, every=args.every,
            fps=args.fps, progress=True, focus="robots",
        )  # fmt: skip
        metrics = dict(env.episode_metrics())
        print(f"wrote {args.gif}")
    else:
        metrics = benchmark.run_episode(
            EpisodeJob(args.scene, args.policy, args.seed, options), record=args.plot is not None
        )
        env = metrics.pop("env", None)
    if args.plot:
        title = f"{args.scene}, {args.policy}, seed {args.seed}"
        print(f"wrote {trajectory_figure(env, args.plot, title=title)}")
    if args.json == "-":
        print(to_json(metrics), end="")
        return 0
    print(reporting.episode_summary(args.scene, args.policy, args.seed, metrics))
    if json_out is not None:
        write_atomic(json_out, to_json(metrics))
        print(f"wrote {json_out} (every metric)")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    scenes = args.scenes or list(PAPER_SCENES)
    policies = args.policies or policy_names()
    options = {**scene_options(args), **observation_options(args)}
    _check_backend(args)
    _check_names(scenes, policies, options)
    _warn_workers(args.workers)
    json_out = _output_file(args.json, "--json")
    markdown_out = _output_file(args.markdown, "--markdown")
    episodes_out = _output_file(args.episodes_json, "--episodes-json")
    submission_out = _output_file(args.submission, "--submission")
    hashes = None
    if submission_out is not None:
        try:
            hashes = file_hashes(policies)  # of the files as they run; each must be there
        except ValueError as err:
            raise CliError(f"--submission: {err}") from None
    journal = _journal(args, (json_out, episodes_out, markdown_out, submission_out))
    result = _run_bench(args, scenes, policies, options, journal)
    rows = result.rows
    table = reporting.format_markdown(rows)
    print(table if args.wide else reporting.format_compact(rows))
    if json_out is not None:
        write_atomic(json_out, to_json(rows))
    if episodes_out is not None:
        document = records_document(result.cells, args.seed, args.episodes, options, __version__)
        write_atomic(episodes_out, records_to_json(document))
    if markdown_out is not None:
        command = _command_line(args)
        header = f"Made by `{command}` (orca-env {__version__}).\n\n"
        write_atomic(markdown_out, header + table + "\n")
    if submission_out is not None:
        submission = submission_document(
            rows, result.cells, scenes=scenes, policies=policies, seed=args.seed,
            episodes=args.episodes, options=options, command=_command_line(args),
            version=__version__, files=hashes,
        )  # fmt: skip
        write_atomic(submission_out, submission_to_json(submission))
        print(f"wrote {submission_out} (check it with: orca-env verify {submission_out})")
    if journal is not None:
        journal.remove()
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    failed = 0
    for path in args.submissions:
        document = _read_submission(path)
        verdict = verify(document, workers=args.workers, progress=not args.no_progress)
        if verdict.identical:
            print(
                f"{path}: verified, byte-identical ({verdict.cells} cells, "
                f"{verdict.episodes} episodes)"
            )
        else:
            failed += 1
            print(f"{path}: differs: {verdict.difference}")
    return 1 if failed else 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    outputs = {
        "--markdown": _output_file(args.markdown, "--markdown"),
        "--html": _output_file(args.html, "--html", (".html", ".htm")),
        "--json": _output_file(args.json, "--json"),
    }
    for picture in args.pictures:
        if not Path(picture).is_file():
            raise CliError(f"--pictures: {picture} is not a file")
    try:
        board = build_board(args.submissions, reference=args.reference)
    except (ValueError, OSError) as err:
        raise CliError(str(err)) from None
    verified = _verify_board(board, args)
    command = _command_line(args)
    markdown = board_markdown(board, command, verified)
    print(reporting.format_compact(board.rows))
    if outputs["--markdown"] is not None:
        write_atomic(outputs["--markdown"], markdown)
        print(f"wrote {outputs['--markdown']}")
    if outputs["--html"] is not None:
        page = board_html(board, command, verified, args.pictures, fronts=not args.no_fronts)
        write_atomic(outputs["--html"], page)
        print(f"wrote {outputs['--html']}")
    if outputs["--json"] is not None:
        write_atomic(outputs["--json"], board_json(board))
        print(f"wrote {outputs['--json']}")
    return 0


def _verify_board(board: Board, args: argparse.Namespace) -> set[str]:
    """Rerun the submissions ``--verify`` names (all of them when it names none); the paths
    verified. CliError on one that is not among the submissions or that differs."""
    if args.verify is None:
        return set()
    paths = [path for path, _ in board.sources]
    chosen = list(args.verify) or paths
    for name in chosen:
        if name not in paths:
            raise CliError(f"--verify: {name} is not among the submissions {paths}")
    for path, document in board.sources:
        if path not in chosen:
            continue
        verdict = verify(document, workers=args.workers, progress=not args.no_progress)
        if not verdict.identical:
            raise CliError(f"{path}: differs: {verdict.difference}")
        print(f"{path}: verified ({verdict.cells} cells, {verdict.episodes} episodes)")
    return set(chosen)


def _read_submission(path: str) -> dict[str, Any]:
    try:
        return read_submission(path)
    except (ValueError, OSError) as err:
        raise CliError(str(err)) from None


def _run_bench(
    args: argparse.Namespace,
    scenes: list[str],
    policies: list[str],
    options: dict[str, Any],
    journal: Journal | None,
) -> benchmark.BenchResult:
    """``run_bench`` of every scene x policy with the command's episodes, seed, workers,
    progress and backend flags, and ``journal``."""
    return benchmark.run_bench(
        scenes,
        policies,
        args.episodes,
        seed=args.seed,
        workers=args.workers,
        options=options,
        progress=not args.no_progress,
        backend=args.backend,
        address=args.address,
        journal=journal,
    )


def _cmd_compare(args: argparse.Namespace) -> int:
    options = scene_options(args)
    json_out = _output_file(args.json, "--json")
    markdown_out = _output_file(args.markdown, "--markdown")
    journal = None
    if args.records is not None:
        if args.resume or args.journal is not None:
            raise CliError("compare --records runs no episodes: drop --journal and --resume")
        document = merge_records(args.records)
        if options:
            raise CliError(
                "compare --records: the episodes ran with the file's options "
                f"({document['options']}); drop the options {sorted(options)}"
            )
        results = [
            compare_records(document, scene, args.policies, args.reference, args.bootstrap_seed)
            for scene in args.scene
        ]
    else:
        if args.policies is None:
            raise CliError("compare: give --policies (two or more specs), or --records PATH")
        check_policies(args.policies, args.reference)
        _check_backend(args)
        _check_names(args.scene, args.policies, options)
        _warn_workers(args.workers)
        journal = _journal(args, (json_out, markdown_out))
        ran = _run_bench(args, args.scene, args.policies, options, journal)  # one pool
        results = [
            compare_cells(
                ran.cells,
                scene,
                args.policies,
                args.reference,
                args.bootstrap_seed,
                seed=args.seed,
                options=options,
            )
            for scene in args.scene
        ]
    text = "\n\n".join(format_comparison(r) for r in results)
    print(text)
    if json_out is not None:
        write_atomic(json_out, to_json(results))
    if markdown_out is not None:
        command = _command_line(args)
        write_atomic(markdown_out, f"Made by `{command}` (orca-env {__version__}).\n\n{text}\n")
    if journal is not None:
        journal.remove()
    return 0


def _cmd_plot_front(args: argparse.Namespace) -> int:
    rows: list[dict[str, Any]] = []
    for path in args.rows:
        try:
            found = json.loads(Path(path).read_text())
        except json.JSONDecodeError as err:
            raise CliError(f"{path}: not JSON ({err})") from None
        if not isinstance(found, list) or not all(isinstance(r, dict) for r in found):
            raise CliError(f"{path}: not bench rows (orca-env bench --json writes a list of rows)")
        rows += found
    present = list(dict.fromkeys(r.get("scene") for r in rows))
    scenes = args.scenes or present
    for scene in scenes:
        if scene not in present:
            raise CliError(f"--scenes: {scene!r} has no rows here; the rows have {present}")
    out = _output_folder(args.out, "--out")
    for scene in scenes:
        mine = [r for r in rows if r.get("scene") == scene]
        path = out / f"front_{scene}.{args.format}"
        print(f"wrote {plot_front(mine, path, scene=scene, title=str(args.title or scene))}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    scenes = list(PAPER_SCENES)
    policies = list(BUILTIN_POLICIES)  # every built-in, in the registry's order
    out = _output_folder(args.out, "--out")
    tables = [out / name for name in ("reproduce.json", "reproduce.md", "reproduce_run.json")]
    figures = {(s, p): out / f"{s}_{p}.png" for s in scenes for p in REPRODUCE_FIGURES}
    for path in (*tables, *figures.values()):
        _output_file(str(path), "--out")
    journal = _journal(args, [out / "reproduce"])
    _warn_workers(args.workers)
    print(
        f"The paper's scenes under every built-in policy ({', '.join(policies)}): "
        f"{args.episodes} episodes per pair, seed {args.seed}, position noise 1 cm^2, "
        f"{args.workers} worker(s)."
    )
    rows = benchmark.bench(
        scenes,
        policies,
        args.episodes,
        seed=args.seed,
        workers=args.workers,
        progress=not args.no_progress,
        journal=journal,
    )
    table = reporting.format_markdown(rows)
    print(table if args.wide else reporting.format_compact(rows))
    run = {
        "command": _command_line(args),
        "orca_env": __version__,
        "seed": args.seed,
        "episodes": args.episodes,
        "figures": {
            str(path.name): f"{s}, {p}, episode 0 (seed {episode_seed(args.seed, 0)})"
            for (s, p), path in figures.items()
        },
    }
    # Everything is written to temporary files first and renamed into place together at the
    # end, so that an interrupted run never leaves new tables beside old figures.
    with contextlib.ExitStack() as stack:
        temporary = {path: stack.enter_context(atomic_path(path)) for path in tables}
        for (scene, policy), path in figures.items():
            job = EpisodeJob(scene, policy, episode_seed(args.seed, 0))
            env = benchmark.run_episode(job, record=True)["env"]
            title = f"{scene}, {policy}, episode 0 of seed {args.seed}"
            trajectory_figure(env, stack.enter_context(atomic_path(path)), title=title)
            env.close()
        write_atomic(temporary[tables[0]], to_json(rows))
        write_atomic(temporary[tables[1]], table + "\n")
        write_atomic(temporary[tables[2]], json.dumps(run, indent=2) + "\n")
    for path in figures.values():
        print(f"wrote {path}")
    print(f"wrote {tables[0]}, {tables[1]} and {tables[2]} (seed and command)")
    if journal is not None:
        journal.remove()
    return 0


def _warn_workers(workers: int) -> None:
    """A warning on stderr when ``workers`` exceeds the cores this process may use."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if cores and workers > cores:
        print(
            f"orca-env: warning: --workers {workers} on {cores} core(s): the processes will "
            f"share the cores (each holds its own copy of the env and policy); --workers "
            f"{cores} is as fast",
            file=sys.stderr,
        )


def _cmd_sweep(args: argparse.Namespace) -> int:
    policies = args.policies
    if not policies and args.parameter == "margin":  # those that take a margin
        takes = {p: policy_options(p) for p in policy_names()}  # None: takes any option
        policies = [p for p, options in takes.items() if options is None or "margin" in options]
    policies = policies or policy_names()
    _check_backend(args)
    _check_names([args.scene], policies)
    _warn_workers(args.workers)
    if args.parameter == "margin":
        for policy in policies:
            try:
                with_policy_options(policy, margin=0.0)
            except (ValueError, ImportError) as err:
                raise CliError(f"sweep --parameter margin: {err}") from err
    json_out = _output_file(args.json, "--json")
    plot_out = None if args.plot is None else _output_file(args.plot, "--plot", _figure_suffixes())
    journal = _journal(args, (json_out, plot_out))
    rows = benchmark.sweep(
        args.scene,
        policies,
        args.parameter,
        args.values,
        args.episodes,
        seed=args.seed,
        workers=args.workers,
        progress=not args.no_progress,
        backend=args.backend,
        address=args.address,
        journal=journal,
    )
    print(reporting.format_sweep(rows, args.parameter))
    if json_out is not None:
        write_atomic(json_out, to_json(rows))
    if plot_out is not None:
        title = f"{args.scene}: {args.episodes} episodes per point, seed {args.seed}"
        print(f"wrote {plot_sweep(rows, args.plot, title, metric=args.metric)}")
    if journal is not None:
        journal.remove()
    return 0


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's help, with each option's default appended where it has one that its text
    does not already give (not for flags, nor for options whose default is None)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        shown = (
            default not in (None, False, argparse.SUPPRESS)
            and action.option_strings
            and "default" not in text
            and "%(default)" not in text
        )
        return f"{text} (default: %(default)s)" if shown else text


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``orca-env``."""
    parser = argparse.ArgumentParser(
        formatter_class=_HelpFormatter,
        prog="orca-env",
        description="The orca-env benchmark's commands. An error is one line, 'orca-env: "
        "MESSAGE', with exit status 2; --debug (before the command) shows its traceback.",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="on an error, show the Python traceback instead of the one-line message (give it "
        "before the command: orca-env --debug bench ...)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_parser = sub.add_parser

    def add_parser(name: str, **kwargs: Any) -> argparse.ArgumentParser:
        return _add_parser(name, formatter_class=_HelpFormatter, **kwargs)

    sub.add_parser = add_parser  # type: ignore[method-assign]

    run = sub.add_parser("run", help="one episode of a scene under a policy, its metrics printed")
    run.add_argument("scene", help="a built-in scene name or a scene file")
    run.add_argument(
        "--policy",
        required=True,
        help="a policy spec: NAME or NAME:key=value[,key=value...] (constructor options, e.g. "
        f"orca:margin=0.05); {RESIDUAL_HELP}",
    )
    _seed_argument(run, "the episode's seed")
    run.add_argument(
        "--gif",
        default=None,
        help="record the episode to this .gif or .mp4 (.mp4 needs ffmpeg), framed on the robots, "
        "with a progress bar; missing folders are made before the episode runs",
    )
    run.add_argument(
        "--every",
        type=_POSITIVE,
        default=2,
        help="with --gif: one frame every N steps (and the last; default 2: 10 frames a second "
        "of a 20 Hz scene)",
    )
    run.add_argument(
        "--fps",
        type=_number(0.0, strict=True),
        default=None,
        help="with --gif: frames per second of playback (default: real time, the scene's rate "
        "divided by --every)",
    )
    run.add_argument(
        "--plot", default=None, help="write the trajectory figure here (.png, .pdf, .svg, ...)"
    )
    run.add_argument(
        "--json",
        default=None,
        metavar="FILE",
        help="write every episode metric here as strict JSON ('-': print the JSON instead of "
        "the summary)",
    )
    add_scene_options(run)
    add_observation_options(run)
    run.set_defaults(func=_cmd_run)

    bench_cmd = sub.add_parser("bench", help="every scene x policy pair over N episodes")
    bench_cmd.add_argument(
        "--scenes", "--scene", dest="scenes", nargs="+", default=None,
        help="scene names or files (default: the paper's three)",
    )  # fmt: skip
    bench_cmd.add_argument(
        "--policies",
        nargs="+",
        default=None,
        help="policy specs, NAME or NAME:key=value[,key=value...] (constructor options, e.g. "
        "orca:margin=0.05 orca_kf:literal=true; one row each); default: every built-in and "
        f"registered one; {RESIDUAL_HELP}",
    )
    bench_cmd.add_argument(
        "--episodes", type=_POSITIVE, default=20, help="episodes per pair (>= 1)"
    )
    _seed_argument(bench_cmd, "bench seed; episode seeds derive from it")
    bench_cmd.add_argument("--workers", type=_POSITIVE, default=1, help="worker processes (>= 1)")
    bench_cmd.add_argument(
        "--json",
        default=None,
        help="write the rows here as strict JSON (null where a value does not exist, e.g. "
        "min_separation with a single robot); missing folders are made before the run",
    )
    bench_cmd.add_argument(
        "--markdown",
        default=None,
        help="write the table as markdown here; missing folders are made before the run",
    )
    bench_cmd.add_argument(
        "--episodes-json",
        default=None,
        help="write every episode's record here (strict JSON, one record a line: the input "
        "of 'orca-env compare --records'); missing folders are made before the run",
    )
    bench_cmd.add_argument(
        "--submission",
        default=None,
        metavar="FILE",
        help="write a leaderboard submission here: the rows, every episode's record, the "
        "command, and the SHA-256 of the files the policies depend on (checked by 'orca-env "
        "verify FILE', read by 'orca-env leaderboard' and 'compare --records')",
    )
    bench_cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_wide_option(bench_cmd)
    _add_journal_options(
        bench_cmd, "FILE.journal beside the first of --json, --episodes-json, --markdown"
    )
    _add_backend_options(bench_cmd)
    add_scene_options(bench_cmd)
    add_observation_options(bench_cmd)
    bench_cmd.set_defaults(func=_cmd_bench)

    verify_cmd = sub.add_parser(
        "verify",
        help="rerun submissions (orca-env bench --submission) and check that they give the "
        "same bytes",
    )
    verify_cmd.add_argument("submissions", nargs="+", metavar="SUBMISSION", help="submission files")
    verify_cmd.add_argument(
        "--workers", type=_POSITIVE, default=1, help="worker processes (>= 1; same result)"
    )
    verify_cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    verify_cmd.set_defaults(func=_cmd_verify)

    board = sub.add_parser(
        "leaderboard",
        help="the leaderboard's tables (markdown, one HTML page, JSON) from submissions",
    )
    board.add_argument("submissions", nargs="+", metavar="SUBMISSION", help="submission files")
    board.add_argument(
        "--verify",
        nargs="*",
        default=None,
        metavar="SUBMISSION",
        help="rerun these submissions first (all of them when none is named) and refuse any "
        "that does not give the same bytes",
    )
    board.add_argument(
        "--reference",
        default=None,
        help="the policy the paired comparisons are against (default: orca_cvkf where a "
        "scene has it, else the scene's first policy)",
    )
    board.add_argument("--markdown", default=None, help="write the board as markdown here")
    board.add_argument("--html", default=None, help="write the board as one static HTML page here")
    board.add_argument("--json", default=None, help="write the rows and comparisons here")
    board.add_argument(
        "--pictures", nargs="+", default=[], metavar="PNG", help="PNG files the page shows"
    )
    board.add_argument("--no-fronts", action="store_true", help="no trade-off figures on the page")
    board.add_argument(
        "--workers", type=_POSITIVE, default=1, help="worker processes of --verify (>= 1)"
    )
    board.add_argument("--no-progress", action="store_true", help="no progress bar")
    board.set_defaults(func=_cmd_leaderboard)

    compare_cmd = sub.add_parser(
        "compare",
        help="paired comparison of policies on the same episodes: differences of collision "
        "and success rates (Newcombe 95 %% CI, exact McNemar p) and of completion time "
        "(bootstrap CI, Wilcoxon p) against a reference",
    )
    compare_cmd.add_argument(
        "--scene", "--scenes", dest="scene", nargs="+", required=True,
        help="scene(s); one table each",
    )  # fmt: skip
    compare_cmd.add_argument(
        "--policies",
        nargs="+",
        default=None,
        help="two or more policy specs (with --records: default every policy of the file); "
        f"{RESIDUAL_HELP}",
    )
    compare_cmd.add_argument(
        "--reference",
        default=None,
        help="the policy the others are compared with (default: the first of --policies)",
    )
    compare_cmd.add_argument(
        "--records",
        nargs="+",
        default=None,
        metavar="PATH",
        help="read the episodes from these files of 'orca-env bench --episodes-json' instead "
        "of running them (several: benches of the same seed, episodes and options)",
    )
    compare_cmd.add_argument(
        "--episodes", type=_POSITIVE, default=200, help="episodes per policy (>= 1)"
    )
    _seed_argument(compare_cmd, "bench seed; episode seeds derive from it")
    compare_cmd.add_argument(
        "--bootstrap-seed",
        type=_SEED,
        default=BOOTSTRAP_SEED,
        help="seed of the completion-time bootstrap",
    )
    compare_cmd.add_argument("--workers", type=_POSITIVE, default=1, help="worker processes")
    compare_cmd.add_argument("--json", default=None, help="write the comparison here as JSON")
    compare_cmd.add_argument("--markdown", default=None, help="write the tables here")
    compare_cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_journal_options(compare_cmd, "FILE.journal beside the first of --json, --markdown")
    _add_backend_options(compare_cmd)
    add_scene_options(compare_cmd)
    compare_cmd.set_defaults(func=_cmd_compare)

    front = sub.add_parser(
        "plot-front",
        help="the trade-off figure of each scene from bench rows: collision rate (> 1 mm, with "
        "its interval) against mean completion time, success as the marker size and in a panel, "
        "the Pareto front of the fair policies",
    )
    front.add_argument("rows", nargs="+", help="bench rows (orca-env bench --json files)")
    front.add_argument(
        "--out", required=True, help="folder for the figures, front_SCENE.FORMAT each"
    )
    front.add_argument(
        "--scenes", "--scene", dest="scenes", nargs="+", default=None,
        help="the scenes drawn (default: every scene of the rows)",
    )  # fmt: skip
    front.add_argument(
        "--format", default="png", choices=["png", "svg", "pdf"], help="figure format"
    )
    front.add_argument("--title", default="", help="figure title (default: the scene)")
    front.set_defaults(func=_cmd_plot_front)

    reproduce = sub.add_parser(
        "reproduce", help="the paper's three scenes under every baseline: table and figures"
    )
    reproduce.add_argument(
        "--episodes", type=_POSITIVE, default=20, help="episodes per pair (>= 1)"
    )
    _seed_argument(reproduce, "bench seed")
    reproduce.add_argument("--workers", type=_POSITIVE, default=2, help="worker processes (>= 1)")
    reproduce.add_argument("--out", default="out", help="folder for the table and figures")
    reproduce.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_wide_option(reproduce)
    _add_journal_options(reproduce, "OUT/reproduce.journal")
    reproduce.set_defaults(func=_cmd_reproduce)

    sweep_cmd = sub.add_parser(
        "sweep", help="collision rate against obstacle speed, noise or the policies' margin"
    )
    sweep_cmd.add_argument(
        "--scene", "--scenes", dest="scene", default="scene3", help="the scene (name or file)"
    )
    sweep_cmd.add_argument(
        "--parameter",
        choices=list(SWEEP_PARAMETERS),
        required=True,
        help="; ".join(f"{k}: {v}" for k, v in SWEEP_PARAMETERS.items())
        + " (margin=VALUE is set in every policy spec)",
    )
    sweep_cmd.add_argument(
        "--values", type=_number(), nargs="+", required=True, help="finite numbers"
    )
    sweep_cmd.add_argument(
        "--policies",
        nargs="+",
        default=None,
        help="policy specs as for bench (NAME or NAME:key=value[,...]); default: all (with "
        f"--parameter margin: all that take a margin); {RESIDUAL_HELP}",
    )
    sweep_cmd.add_argument(
        "--episodes", type=_POSITIVE, default=50, help="episodes per point (>= 1)"
    )
    _seed_argument(sweep_cmd, "bench seed")
    sweep_cmd.add_argument("--workers", type=_POSITIVE, default=1, help="worker processes (>= 1)")
    sweep_cmd.add_argument("--json", default=None, help="write the rows here as strict JSON")
    sweep_cmd.add_argument("--plot", default=None, help="figure path (png, pdf, svg)")
    sweep_cmd.add_argument(
        "--metric",
        choices=list(SWEEP_METRICS),
        default="collision_rate",
        help="the rate the figure draws",
    )
    sweep_cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_journal_options(sweep_cmd, "FILE.journal beside the first of --json, --plot")
    _add_backend_options(sweep_cmd)
    sweep_cmd.set_defaults(func=_cmd_sweep)

    perf = sub.add_parser("perf", help="solver milliseconds per step against pyrvo (RVO2)")
    perf.add_argument(
        "--sizes", type=_POSITIVE, nargs="+", default=[12, 100, 1000, 5000], help="agent counts"
    )
    perf.add_argument(
        "--layouts",
        nargs="+",
        choices=["random", "circle"],
        default=["random", "circle"],
        help="agent layouts timed",
    )
    perf.add_argument(
        "--obstacles",
        choices=["both", "yes", "no"],
        default="both",
        help="time with a grid of square obstacles (one per 50 agents, at least 4), without, "
        "or both",
    )
    perf.add_argument("--repeats", type=_POSITIVE, default=None, help="timed steps per case")
    perf.add_argument("--no-pyrvo", action="store_true", help="time orca_env only")
    perf.add_argument("--cold", action="store_true", help="also time a compile from scratch")
    perf.add_argument(
        "--obstacle-prep",
        action="store_true",
        help="instead: time obstacle preparation (large polygons, 10,000 segments) with RVO2's "
        "tree and the fast one, and how often their answers differ",
    )
    perf.add_argument("--json", type=str, default=None, help="write the figures to this file")
    perf.set_defaults(func=_cmd_perf)

    perf_env = sub.add_parser(
        "perf-env",
        help="environment robot-steps per second (with scene options: the scale figures of "
        "--policy, default orca)",
    )
    perf_env.add_argument(
        "--scene", "--scenes", dest="scene", default="scene3", help="the scene (name or file)"
    )
    perf_env.add_argument("--steps", type=_POSITIVE, default=3000, help="steps timed (>= 1)")
    perf_env.add_argument(
        "--policy",
        nargs="+",
        default=None,
        help="also time the env driven by these policy specs through the bench's rollout",
    )
    perf_env.add_argument(
        "--num-envs",
        type=_POSITIVE,
        nargs="+",
        default=None,
        help="also time vector_env with these copy counts, with ORCA on the true state and with "
        "zero commands (--steps // E batched steps each, at least 100)",
    )
    perf_env.add_argument(
        "--vmas",
        type=_POSITIVE,
        nargs="+",
        default=None,
        help="also time VMAS's navigation scenario (12 agents) with these env counts, side by "
        f"side (needs VMAS, not a dependency: {VMAS_INSTALL})",
    )
    _seed_argument(perf_env)
    add_scene_options(perf_env)
    add_observation_options(perf_env)
    perf_env.set_defaults(func=_cmd_perf_env)

    scenes = sub.add_parser("scenes", help="list the built-in scenes and draw each one")
    scenes.add_argument("--out", default="", help="folder for one trajectory figure per scene")
    _seed_argument(scenes)
    scenes.set_defaults(func=_cmd_scenes)

    example = sub.add_parser("example", help="run RVO2's Circle or Blocks example")
    example.add_argument("name", choices=["circle", "blocks"])
    example.add_argument(
        "--solver",
        choices=["orca_env", "pyrvo"],
        default="orca_env",
        help="whose solver runs the example (pyrvo: RVO2's own, needs pyrvo)",
    )
    _seed_argument(example, "first seed")
    example.add_argument(
        "--seeds", type=_POSITIVE, default=1, help="number of consecutive seeds (>= 1)"
    )
    example.add_argument("--plot", type=str, default=None, help="trajectory figure path")
    example.add_argument(
        "--compare", action="store_true", help="run both orca_env and pyrvo on the same seeds"
    )
    example.set_defaults(func=_cmd_example)
    return parser


def _one_line(err: BaseException) -> str:
    """The message of ``err`` on one line; an unexpected kind is named, with the --debug hint."""
    if isinstance(err, OSError) and err.strerror and err.filename is not None:
        text = f"{err.filename}: {err.strerror}"  # e.g. open(): no "[Errno 13]"
    else:
        text = str(err) or type(err).__name__
    if not isinstance(err, _USER_ERRORS):
        text = f"unexpected {type(err).__name__}: {text} (orca-env --debug ... shows the traceback)"
    return " ".join(text.split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``orca-env`` script.

    Raises:
        SystemExit: status 2 on a usage error (argparse's message) or on any error of the
            command, printed as one line ``orca-env: MESSAGE`` on stderr (with ``--debug``
            the exception propagates instead).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return int(args.func(args))
    except KeyboardInterrupt as err:  # Ctrl-C or SIGTERM during a bench: one line, status 130
        if args.debug:
            raise
        text = str(err) if isinstance(err, Interrupted) else "interrupted"
        print(f"orca-env: {text}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as err:
        if args.debug:
            raise
        print(f"orca-env: {_one_line(err)}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    sys.exit(main())
