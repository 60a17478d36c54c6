"""The trackers of baselines.filters: Eq. 8 literally freezes, the default tracks, the
constant-velocity filter's velocity beats the finite difference."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.filters import ConstantVelocityKalman, FiniteDifference, PositionKalman
from baselines.orca_cvkf import ACCEL_STD_DYNAMIC, ACCEL_STD_ROBOT

DT = 0.05  # s
NOISE = 0.01  # m per axis
SPEED = 0.5  # m/s
STEPS = 100
TRACKS = 64  # independent noise draws, one per track


def _moving_target(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """True (STEPS, 2) positions at 0.5 m/s along x, and noisy (STEPS, TRACKS, 2) measurements."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS) * DT
    truth = np.stack([SPEED * t, 0.2 * np.ones_like(t)], axis=1)
    return truth, truth[:, None, :] + rng.normal(0.0, NOISE, (STEPS, TRACKS, 2))


def _track(filt: PositionKalman, z: np.ndarray) -> np.ndarray:
    """(STEPS, TRACKS, 2) estimates."""
    mask = np.ones(TRACKS, dtype=bool)
    return np.array([filt.step(z[k], mask)[0] for k in range(STEPS)])


def test_literal_eq8_freezes_into_the_running_mean() -> None:
    truth, z = _moving_target()
    est = _track(PositionKalman(TRACKS, NOISE**2, process_var=0.0), z)
    error = np.linalg.norm(est - truth[:, None], axis=2).mean(axis=1)
    assert error[-1] > 1.0  # 2.5 m travelled, the running mean is 1.25 m behind
    assert np.all(np.diff(error[10:]) > 0)  # and it keeps growing
    np.testing.assert_allclose(est[-1], z.mean(axis=0), atol=1e-9)  # exactly the running mean


def test_default_process_noise_tracks_within_a_few_cm() -> None:
    truth, z = _moving_target()
    q = (0.94 * DT) ** 2  # the orca_kf default: (max_speed * dt)²
    est = _track(PositionKalman(TRACKS, NOISE**2, process_var=q), z)
    error = np.linalg.norm(est - truth[:, None], axis=2)
    assert error.mean(axis=1).max() < 0.03
    assert np.sqrt((error[10:] ** 2).mean()) < 0.02


def test_orca_kf_uses_these_process_variances() -> None:
    from baseline_helpers import open_context

    from baselines import OrcaKalmanPolicy
    from baselines.orca_kf import OTHER_PROCESS_FRACTION, OWN_PROCESS_FRACTION

    context = open_context()
    default, literal = OrcaKalmanPolicy(), OrcaKalmanPolicy(literal=True)
    walk = OrcaKalmanPolicy(reading="random_walk")
    for policy in (default, literal, walk):
        policy.reset(context, seed=0)
    scene = context.scene
    n, e = context.num_robots, len(context.entity_names)
    step = scene.max_speed * scene.time_step
    assert default.reading == "predicted" and walk.reading == "random_walk"
    assert literal.reading == "literal" and OrcaKalmanPolicy(reading="literal").literal
    q = default.filter.process_var.reshape(n, e)
    own = np.eye(n, e, dtype=bool)
    np.testing.assert_allclose(q[own], (OWN_PROCESS_FRACTION * step) ** 2)
    np.testing.assert_allclose(q[~own], (OTHER_PROCESS_FRACTION * step) ** 2)
    np.testing.assert_allclose(walk.filter.process_var, step**2)
    assert not literal.filter.process_var.any() and literal.filter.literal
    assert default.filter.measurement_var == pytest.approx(scene.noise_std**2)
    with pytest.raises(ValueError, match="reading"):
        OrcaKalmanPolicy(reading="nope")


def test_position_kalman_displacement_moves_the_prediction() -> None:
    """With the true displacement and no process noise the estimate converges on a moving
    target (the running mean of prediction-corrected measurements), where Eq. 8 freezes."""
    rng = np.random.default_rng(0)
    steps, velocity, dt = 200, np.array([0.5, -0.2]), 0.05
    truth = np.arange(steps)[:, None, None] * velocity * dt + np.zeros((1, TRACKS, 2))
    z = truth + rng.normal(0.0, NOISE, truth.shape)
    moving = PositionKalman(TRACKS, NOISE**2, process_var=0.0)
    frozen = PositionKalman(TRACKS, NOISE**2, process_var=0.0)
    mask = np.ones(TRACKS, dtype=bool)
    for k in range(steps):
        est, _ = moving.step(z[k], mask, np.broadcast_to(velocity * dt, (TRACKS, 2)))
        stale, _ = frozen.step(z[k], mask)
    assert np.sqrt(np.mean((est - truth[-1]) ** 2)) < 0.2 * NOISE
    assert np.sqrt(np.mean((stale - truth[-1]) ** 2)) > 100 * NOISE


def test_predicted_reading_cuts_the_own_position_error() -> None:
    """Odometry predicts the robot's own track: its error falls far below the sensor's."""
    import orca_env
    from baselines.base import context_of
    from baselines.registry import make_policy

    errors: dict[str, list[float]] = {"orca_kf": [], "orca_kf:reading=random_walk": []}
    for spec, errs in errors.items():
        env = orca_env.parallel_env("scene1")
        policy = make_policy(spec)
        observations, infos = env.reset(seed=3)
        policy.reset(context_of(env, policy), seed=3)
        n = env.scene.num_robots
        for step in range(120):
            actions = policy.act(observations, infos)
            own = policy.filter.estimates.reshape(n, -1, 2)[np.arange(n), np.arange(n)]
            if step >= 20:  # past the start-up of the filters
                errs.extend(np.linalg.norm(own - env.world.positions, axis=1).tolist())
            observations, _, _, _, infos = env.step(actions)
    predicted = np.sqrt(np.mean(np.square(errors["orca_kf"])))
    walk = np.sqrt(np.mean(np.square(errors["orca_kf:reading=random_walk"])))
    assert predicted < 0.3 * NOISE < walk


@pytest.mark.parametrize(
    ("accel_std", "ratio"),
    [(2.0, 1 / 3), (ACCEL_STD_DYNAMIC, 1 / 2), (ACCEL_STD_ROBOT, 0.7)],
    ids=["2 m/s2", "orca_cvkf obstacles", "orca_cvkf robots"],
)
def test_constant_velocity_filter_velocity_beats_finite_difference(
    accel_std: float, ratio: float
) -> None:
    truth, z = _moving_target(1)
    mask = np.ones(TRACKS, dtype=bool)
    cv = ConstantVelocityKalman(TRACKS, DT, NOISE**2, accel_std=accel_std, init_speed_std=1.0)
    fd = FiniteDifference(TRACKS, DT)
    cv_err, fd_err, pos_err = [], [], []
    for k in range(STEPS):
        pos, vel, _ = cv.step(z[k], mask)
        _, fd_vel, _ = fd.step(z[k], mask)
        if k >= 40:  # after the filter settled
            cv_err.append(vel - [SPEED, 0.0])
            fd_err.append(fd_vel - [SPEED, 0.0])
            pos_err.append(pos - truth[k])
    cv_rms = np.sqrt(np.mean(np.square(cv_err)))  # per axis
    fd_rms = np.sqrt(np.mean(np.square(fd_err)))
    assert fd_rms == pytest.approx(np.sqrt(2) * NOISE / DT, rel=0.1)  # DESIGN: about 0.28 m/s
    assert cv_rms < fd_rms * ratio
    assert np.sqrt(np.mean(np.square(pos_err))) < NOISE  # and positions better than raw


def test_constant_velocity_filter_is_exact_without_noise() -> None:
    cv = ConstantVelocityKalman(1, DT, 0.0, accel_std=2.0, init_speed_std=1.0)
    for k in range(20):
        pos, vel, fresh = cv.step(np.array([[0.3 * k * DT, -0.1 * k * DT]]), np.array([True]))
        assert fresh[0] == (k == 0)
    # The 1e-12 m² variance floor makes the covariance ill-conditioned: exact to ~1e-4 m/s.
    np.testing.assert_allclose(vel[0], [0.3, -0.1], atol=1e-3)
    np.testing.assert_allclose(pos[0], [0.3 * 19 * DT, -0.1 * 19 * DT], atol=1e-9)


def test_constant_velocity_filter_equals_the_textbook_4x4_filter() -> None:
    rng = np.random.default_rng(0)
    z = np.cumsum(rng.normal(0.0, 0.05, (50, 2)), axis=0)
    r, accel = NOISE**2, 3.0
    cv = ConstantVelocityKalman(1, DT, r, accel, init_speed_std=1.0)
    f = np.eye(4)
    f[0, 2] = f[1, 3] = DT
    g = np.array([[DT**2, 0], [0, DT**2], [DT, 0], [0, DT]])  # v += a dt, then x += v dt
    q = accel**2 * g @ g.T
    h = np.eye(2, 4)
    x, p = np.array([*z[0], 0.0, 0.0]), np.diag([r, r, 1.0, 1.0])
    cv.step(z[:1], np.array([True]))
    for k in range(1, 50):
        x, p = f @ x, f @ p @ f.T + q
        gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r * np.eye(2))
        x, p = x + gain @ (z[k] - h @ x), (np.eye(4) - gain @ h) @ p
        pos, vel, _ = cv.step(z[k : k + 1], np.array([True]))
        np.testing.assert_allclose(pos[0], x[:2], atol=1e-12)
        np.testing.assert_allclose(vel[0], x[2:], atol=1e-12)
        np.testing.assert_allclose(cv.covariance[0], p[np.ix_([0, 2], [0, 2])], atol=1e-14)
        np.testing.assert_allclose(cv.position_std()[0], np.sqrt(p[0, 0]))


def test_mask_drops_and_restarts_tracks() -> None:
    fd = FiniteDifference(2, DT)
    fd.step(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([True, True]))
    _, vel, fresh = fd.step(np.array([[0.1, 0.0], [9.0, 9.0]]), np.array([True, False]))
    np.testing.assert_allclose(vel[0], [2.0, 0.0])
    assert fresh.tolist() == [False, False]
    _, vel, fresh = fd.step(np.array([[0.2, 0.0], [1.2, 1.0]]), np.array([True, True]))
    assert fresh.tolist() == [False, True]  # unseen for a step: starts afresh, velocity zero
    np.testing.assert_array_equal(vel[1], [0.0, 0.0])
    for filt in (
        PositionKalman(2, NOISE**2, 1e-3),
        ConstantVelocityKalman(2, DT, NOISE**2, np.array([2.0, 8.0]), 1.0),
    ):
        out = filt.step(np.ones((2, 2)), np.array([True, False]))
        assert out[-1].tolist() == [True, False]
        filt.reset()
        assert filt.step(np.ones((2, 2)), np.array([True, True]))[-1].tolist() == [True, True]


def test_bad_shapes_raise() -> None:
    with pytest.raises(ValueError, match="expected z"):
        PositionKalman(3, 1e-4).step(np.zeros((2, 2)), np.ones(2, bool))
    with pytest.raises(ValueError):
        ConstantVelocityKalman(3, 0.0, 1e-4, 2.0, 1.0)
