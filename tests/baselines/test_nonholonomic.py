"""NH-ORCA (``kinematics=nh``) on differential-drive robots: the trackable set, the guarantee
(no overlap of the true discs, noise-free), the batched form and the bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from baselines.registry import make_policy
from baselines.rollout import run_episode, run_episodes
from orca_env.bench import EpisodeJob
from orca_env.bench import run_episode as run_job
from orca_env.core.constants import PAPER_MAX_WHEEL_ACCEL
from orca_env.core.nonholonomic import (
    TURN_SPEED,
    guard_static,
    radial_extent,
    trackable_polygon,
)
from orca_env.core.proximity import edges_clearance, flat_edges
from orca_env.env.parallel import parallel_env
from orca_env.scenes.loader import DATA_DIR
from orca_env.world import dynamics as dyn

MAX_SPEED, AXLE, DT, TRACKING_TIME = 0.94, 0.2, 0.05, 0.1
NH_SPECS = (
    "orca:kinematics=nh",
    "orca_kf:kinematics=nh",
    "orca_cvkf:kinematics=nh",
    "orca_oracle:kinematics=nh",
)


def _inside_polygon(polygon: np.ndarray, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 2) velocities drawn uniformly inside the convex ``polygon`` (rejection)."""
    out: list[np.ndarray] = []
    while len(out) < count:
        v = rng.uniform(-MAX_SPEED, MAX_SPEED, 2)
        reach = radial_extent(polygon, np.array([math.atan2(v[1], v[0])]))[0]
        if np.hypot(*v) <= reach:
            out.append(v)
    return np.array(out)


@pytest.mark.parametrize("epsilon", [0.02, 0.05, 0.1])
def test_trackable_set_holds_what_the_controller_reaches(epsilon: float) -> None:
    """From random headings and wheel speeds, every velocity inside the polygon (turned to the
    robot's heading) is followed by the world's differential-drive step within epsilon."""
    polygon = trackable_polygon(epsilon, MAX_SPEED, AXLE, TRACKING_TIME, DT)
    rng = np.random.default_rng(7)
    count, steps = 300, 60
    local = _inside_polygon(polygon, rng, count)
    headings = rng.uniform(-np.pi, np.pi, count)
    wheels = rng.uniform(-MAX_SPEED, MAX_SPEED, (count, 2))
    c, s = np.cos(headings), np.sin(headings)
    commands = np.column_stack(
        [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]]
    )
    speeds = np.full(count, MAX_SPEED)
    positions = np.zeros((count, 2))
    worst = 0.0
    for k in range(1, steps + 1):
        vel, headings, wheels = dyn.differential_drive(
            commands, headings, wheels, speeds, AXLE, TRACKING_TIME, PAPER_MAX_WHEEL_ACCEL, DT
        )
        assert np.all(np.abs(wheels) <= MAX_SPEED + 1e-12)
        positions = positions + vel * DT
        worst = max(worst, float(np.hypot(*(positions - commands * k * DT).T).max()))
    assert worst <= epsilon + 1e-9
    # The set is not trivially small: straight ahead reaches most of the max speed.
    assert radial_extent(polygon, np.array([0.0]))[0] > 0.8 * MAX_SPEED


def test_outside_the_set_the_error_is_larger() -> None:
    """Just beyond the true boundary (sideways, at 1.2 times the polygon's reach) the error
    exceeds epsilon: the set is not merely a safe under-estimate of everything."""
    epsilon = 0.05
    polygon = trackable_polygon(epsilon, MAX_SPEED, AXLE, TRACKING_TIME, DT)
    reach = radial_extent(polygon, np.array([np.pi / 2]))[0]
    command = np.array([[0.0, 1.5 * reach]])
    headings, wheels = np.zeros(1), np.zeros((1, 2))
    positions, worst = np.zeros((1, 2)), 0.0
    for k in range(1, 80):
        vel, headings, wheels = dyn.differential_drive(
            command, headings, wheels, np.full(1, MAX_SPEED), AXLE, TRACKING_TIME, 1e3, DT
        )
        positions = positions + vel * DT
        worst = max(worst, float(np.hypot(*(positions - command * k * DT)[0])))
    assert worst > epsilon


def _big_circle(tmp_path: Path) -> Path:
    """The circle scene on an 8 m ring (100 robots fit)."""
    text = (DATA_DIR / "circle.toml").read_text()
    path = tmp_path / "circle.toml"
    path.write_text(text.replace("circle_radius = 3.0", "circle_radius = 8.0", 1))
    return path


@pytest.mark.parametrize("spec", NH_SPECS)
@pytest.mark.parametrize("scene", ["circle", "crossing", "scene1"])
def test_no_overlap_noise_free(spec: str, scene: str) -> None:
    """NH-ORCA on differential-drive robots, noise-free: no two true discs ever overlap."""
    for m in run_episodes(scene, spec, [0, 1], dynamics="differential_drive", noise_std=0.0):
        assert m["min_clearance"] >= 0.0, (spec, scene, m["min_clearance"])
        assert m["collisions"]["robot"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["orca:kinematics=nh", "orca_oracle:kinematics=nh"])
def test_no_overlap_circle_100(spec: str, tmp_path: Path) -> None:
    """The same with 100 robots on a circle."""
    with pytest.warns(UserWarning):  # max_neighbors below the robot count
        (m,) = run_episodes(
            _big_circle(tmp_path),
            spec,
            [0],
            dynamics="differential_drive",
            noise_std=0.0,
            num_robots=100,
        )
    assert m["min_clearance"] >= 0.0
    assert m["collisions"]["robot"] == 0


def test_holonomic_planning_overlaps_on_wheels() -> None:
    """What NH-ORCA fixes: plain ORCA on the same differential-drive crossing collides."""
    m = run_episodes("crossing", "orca", [0], dynamics="differential_drive", noise_std=0.0)[0]
    assert m["min_clearance"] < 0.0


@pytest.mark.parametrize("spec", ["orca:kinematics=nh", "orca_cvkf:kinematics=nh,epsilon=0.03"])
def test_batched_is_the_single_policy(spec: str) -> None:
    """The batched form gives the single policy's episodes bit for bit (noise on)."""
    env = parallel_env("crossing", dynamics="differential_drive")
    single = [run_episode(env, make_policy(spec), seed=s) for s in (0, 1)]
    batched = run_episodes("crossing", spec, [0, 1], dynamics="differential_drive")
    for a, b in zip(single, batched, strict=True):
        assert a["completion_time"] == b["completion_time"]
        assert a["min_clearance"] == b["min_clearance"]
        assert a["path_length"] == b["path_length"]


def test_wheel_actions() -> None:
    """With ``action_mode = "wheels"`` NH-ORCA sends wheel speeds, within the limits, and
    still keeps the discs apart."""
    env = parallel_env("crossing", dynamics="differential_drive", action_mode="wheels", noise_std=0)
    policy = make_policy("orca:kinematics=nh")
    m = run_episode(env, policy, seed=0)
    assert m["min_clearance"] >= 0.0
    assert np.all(np.abs(env.world.wheel_speeds) <= env.scene.max_speed + 1e-12)


WALL = np.array([[0.0, -5.0], [1.0, -5.0], [1.0, 5.0], [0.0, 5.0]])
"""A box whose face x = 0 is the wall the robots below drive along (they are at x < 0)."""
RADIUS, EPSILON = 0.1, 0.05


def _guarded(velocities: np.ndarray, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """:func:`guard_static` of these rows against :data:`WALL`, for the paper's robot."""
    count = velocities.shape[0]
    return guard_static(
        velocities,
        positions,
        headings,
        np.full(count, MAX_SPEED),
        np.full(count, RADIUS),
        EPSILON,
        AXLE,
        TRACKING_TIME,
        DT,
        *flat_edges([WALL]),
    )


def test_guard_keeps_the_world_step_out_of_the_band() -> None:
    """From random poses in and near the epsilon band of a wall, with random commands, the
    world's differential-drive step of the guarded command never takes the disc deeper into the
    band (nor into it deeper than epsilon from outside) by more than the creep TURN_SPEED
    allows; the guard only shortens commands, and those that must stop still turn the robot."""
    rng = np.random.default_rng(3)
    count = 2000
    gaps = rng.uniform(0.0, 2.0 * EPSILON, count)  # m between the disc and the wall
    positions = np.column_stack([-(RADIUS + gaps), rng.uniform(-1.0, 1.0, count)])
    headings = rng.uniform(-np.pi, np.pi, count)
    speeds, angles = rng.uniform(0.0, MAX_SPEED, count), rng.uniform(-np.pi, np.pi, count)
    commands = speeds[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    guarded = _guarded(commands, positions, headings)
    shares = np.hypot(*guarded.T) / np.maximum(speeds, 1e-300)
    assert np.all(shares <= 1.0 + 1e-12)
    assert np.allclose(guarded * speeds[:, None], commands * np.hypot(*guarded.T)[:, None])
    wheels, edges = np.zeros((count, 2)), flat_edges([WALL])
    for name, sent in (("guarded", guarded), ("raw", commands)):
        vel, turned, _ = dyn.differential_drive(
            sent, headings, wheels, np.full(count, MAX_SPEED), AXLE, TRACKING_TIME,
            PAPER_MAX_WHEEL_ACCEL, DT,
        )  # fmt: skip
        after = edges_clearance(positions + vel * DT, edges) - RADIUS
        # A stopped command keeps TURN_SPEED: at most TURN_SPEED * DT forward.
        kept = after >= np.minimum(gaps, EPSILON) - TURN_SPEED * DT - 1e-12
        if name == "raw":
            assert not kept.all()  # the test can fail: unguarded, some steps go deeper
        else:
            assert kept.all()
            stopped = shares < 1e-3
            assert stopped.any() and np.all(np.abs(turned - headings)[stopped] > 0.0)
    # Away from the wall (beyond the band and a step's reach) the commands are untouched.
    far = _guarded(commands, positions - [[1.0, 0.0]], headings)
    assert np.array_equal(far, commands)


@pytest.mark.parametrize(
    ("scene", "spec", "seed"),
    [
        ("scene2", "orca_kf:kinematics=nh", 619111638),
        ("scene3", "orca_oracle:kinematics=nh", 2220699211),
    ],
)
def test_no_static_overlap_along_walls(scene: str, spec: str, seed: int) -> None:
    """Benchmark episodes (noise on) whose robots crept into a wall while turning along it
    (one drove 0.66 m into a box): no static overlap deeper than 1 mm."""
    m = run_job(EpisodeJob(scene, spec, seed, {"dynamics": "differential_drive"}))
    assert m["max_penetration"]["static"] < 1e-3, m["max_penetration"]


def test_no_overlap_with_a_robot_that_parks_in_the_way() -> None:
    """A benchmark episode in which a robot parked at its goal right in front of another, whose
    enlarged disc then overlapped it: the escape the hard line against the parked robot asked
    for lay outside the trackable set, and with that hard set infeasible the robot drove on
    through it (0.15 m deep). Now the lines against the parked robot turn soft there."""
    job = EpisodeJob(
        "scene2", "orca_oracle:kinematics=nh", 1520845628, {"dynamics": "differential_drive"}
    )
    m = run_job(job)
    assert m["max_penetration"]["robot"] < 1e-3, m["max_penetration"]


@pytest.mark.parametrize(
    ("spec", "options", "match"),
    [
        ("orca:kinematics=nh", {}, "kinematics=nh plans for differential-drive robots"),
        ("orca:kinematics=wheels", {"dynamics": "differential_drive"}, "kinematics must be"),
        ("orca:kinematics=nh,epsilon=0", {"dynamics": "differential_drive"}, "epsilon must be"),
        ("orca:kinematics=nh,epsilon=0.5", {"dynamics": "differential_drive"}, "epsilon must be"),
        ("orca_kf:epsilon=0.05", {"dynamics": "differential_drive"}, "needs kinematics=nh"),
        ("orca_oracle:kinematics=nh", {"dynamics": "unicycle"}, "kinematics=nh plans"),
        (
            "orca_kf",
            {"dynamics": "differential_drive", "action_mode": "wheels"},
            "use kinematics=nh",
        ),
    ],
)
def test_bad_nh_options(spec: str, options: dict, match: str) -> None:
    """Bad NH options are refused with a message naming the option."""
    with pytest.raises(ValueError, match=match):
        run_episodes("crossing", spec, [0], **options)


def test_perf_env_prints_the_batched_nh_rows(capsys: pytest.CaptureFixture[str]) -> None:
    """``perf-env --dynamics differential_drive --policy ...`` prints each policy single and
    batched (vector_env), each with its ratio to R."""
    from orca_env.cli import main

    args = ["perf-env", "--scene", "crossing", "--dynamics", "differential_drive"]
    assert main([*args, "--policy", "orca:kinematics=nh", "--steps", "40", "--num-envs", "4"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| orca:kinematics=nh")]
    assert len(rows) == 2 and "(vector_env, 4 copies)" in rows[1]
    for row in rows:
        ratio = row.split("|")[4].strip()
        assert ratio == "-" or float(ratio) > 0
