"""The tracker model (latency, noise, dropouts) and the target and pose filters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clusterspace.angles import wrap
from clusterspace.robots import RobotParams, integrate, limit_commands
from clusterspace.sensing import (
    NOISE_BLOCK,
    MeasurementNoise,
    PoseFilter,
    TargetFilter,
    TrackerParams,
    TruthHistory,
)
from helpers import assert_close

# -- TruthHistory ----------------------------------------------------------------------------------

PHYSICS_DT = 0.01


@pytest.mark.parametrize("latency", [0.0, 0.01, 0.03, 0.1, 0.3, 0.005, 0.035, 0.0123, 0.257])
def test_delayed_returns_the_pose_one_latency_before_the_newest_sample(latency: float) -> None:
    # Two episodes, two bodies, each moving x = v t, y = -2 v t from rest at t = 0 (at rest before).
    speeds = np.array([[1.0, 0.5], [-0.25, 2.0]])

    def truth(t: float) -> np.ndarray:
        tt = max(t, 0.0)
        return np.stack([speeds * tt, -2 * speeds * tt, np.full_like(speeds, 0.3)], axis=-1)

    history = TruthHistory(truth(0.0), PHYSICS_DT, latency)
    assert_close(history.delayed(), truth(0.0), atol=1e-15)
    for k in range(1, 60):
        history.push(truth(k * PHYSICS_DT))
        t_newest = k * PHYSICS_DT
        # Before t = latency the delayed pose is the initial one (x(t < 0) = x(0)).
        assert_close(history.delayed(), truth(t_newest - latency), atol=1e-12)


def test_delayed_interpolates_yaw_along_the_short_arc_across_pi() -> None:
    # Yaw θ(t) = π − 0.05 + 2 t (wrapped): crosses +π at t = 0.025.
    def truth(t: float) -> np.ndarray:
        return np.array([[[0.0, 0.0, wrap(math.pi - 0.05 + 2.0 * max(t, 0.0))]]])

    latency = 0.035
    history = TruthHistory(truth(0.0), PHYSICS_DT, latency)
    for k in range(1, 12):
        history.push(truth(k * PHYSICS_DT))
        out = history.delayed()
        expected = math.pi - 0.05 + 2.0 * max(k * PHYSICS_DT - latency, 0.0)
        assert_close(out[0, 0, 2], expected, atol=1e-12, angular=True)
        assert -math.pi <= out[0, 0, 2] < math.pi


# -- MeasurementNoise ------------------------------------------------------------------------------

def draw(noise: MeasurementNoise, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    normals, lost = zip(*(noise.next() for _ in range(ticks)), strict=True)
    return np.stack(normals), np.stack(lost)


def test_an_episodes_noise_does_not_depend_on_the_rest_of_the_batch() -> None:
    params = TrackerParams(position_noise=0.05, heading_noise=0.02, dropout=0.3)
    ticks = 2 * NOISE_BLOCK + 17
    alone_n, alone_l = draw(MeasurementNoise([np.random.default_rng(5)], 4, params), ticks)
    batch_n, batch_l = draw(MeasurementNoise([np.random.default_rng(s) for s in (3, 5, 7)], 4, params), ticks)
    assert alone_n.shape == (ticks, 1, 4, 3)
    assert batch_n.shape == (ticks, 3, 4, 3)
    assert batch_l.shape == (ticks, 3, 4)
    np.testing.assert_array_equal(batch_n[:, 1], alone_n[:, 0])
    np.testing.assert_array_equal(batch_l[:, 1], alone_l[:, 0])
    assert not np.array_equal(batch_n[:, 0], batch_n[:, 1])     # and the episodes do differ


def test_noise_spread_and_dropout_rate_match_the_configuration() -> None:
    params = TrackerParams(position_noise=0.07, heading_noise=0.015, dropout=0.2)
    normals, lost = draw(MeasurementNoise([np.random.default_rng(s) for s in range(4)], 5, params), 2000)
    samples = normals.reshape(-1, 3)                              # 40 000 per component
    assert_close(samples.std(axis=0), [0.07, 0.07, 0.015], atol=0.0, rtol=0.05)
    assert_close(samples.mean(axis=0) / np.array([0.07, 0.07, 0.015]), [0.0, 0.0, 0.0], atol=0.05)
    assert lost.mean() == pytest.approx(0.2, rel=0.05)


def test_no_dropouts_when_dropout_is_zero() -> None:
    _, lost = draw(MeasurementNoise([np.random.default_rng(1)], 3, TrackerParams(dropout=0.0)), 300)
    assert not lost.any()


@pytest.mark.parametrize(("field", "value"), [
    ("rate", 0.0), ("rate", math.nan), ("position_noise", -0.1), ("heading_noise", math.inf),
    ("latency", -0.01), ("dropout", 1.0), ("dropout", -0.1), ("stale_timeout", 0.0)])
def test_tracker_params_reject_bad_values(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        TrackerParams(**{field: value})


# -- TargetFilter ----------------------------------------------------------------------------------

RATE_DT = 0.1
SIGMA = 0.05


def run_target(velocity: np.ndarray, seeds: range, *, threshold: float = 1.0) -> tuple[np.ndarray, ...]:
    """Track a batch of targets with velocity ``velocity(t)`` ``(2,)`` from noisy positions.

    Returns times ``(T,)``, true and estimated velocities ``(T, B, 2)`` and ``moving()`` ``(T, B)``.
    """
    batch = len(seeds)
    rngs = [np.random.default_rng(s) for s in seeds]
    f = TargetFilter(batch, 1e-6, SIGMA, threshold=threshold)
    position = np.zeros((batch, 2))
    true_v, est_v, moving = [], [], []
    for k, v in enumerate(velocity):
        if k > 0:
            position = position + v * RATE_DT
        z = position + SIGMA * np.stack([g.standard_normal(2) for g in rngs])
        f.predict(RATE_DT)
        f.update(z, np.ones(batch, dtype=bool))
        true_v.append(np.broadcast_to(v, (batch, 2)))
        est_v.append(f.estimate(0.0)[1])
        moving.append(f.moving())
    return np.arange(len(velocity)) * RATE_DT, np.stack(true_v), np.stack(est_v), np.stack(moving)


def test_target_filter_converges_on_a_constant_velocity_target() -> None:
    ticks = 601                                                   # 60 s at 10 Hz
    _, true_v, est_v, moving = run_target(np.tile([0.1, -0.05], (ticks, 1)), range(20))
    error = np.hypot(*np.moveaxis(est_v[-1] - true_v[-1], -1, 0))   # (B,)
    # A false manoeuvre alarm briefly unsettles the estimate (see test below), so not every episode
    # need be converged at the very last tick, but nearly all are.
    assert np.mean(error < 0.01) >= 0.9
    assert np.median(error) < 0.005
    assert moving[-100:].mean() > 0.95


def test_target_filter_without_manoeuvre_detection_is_a_plain_kalman_filter() -> None:
    ticks = 601
    _, true_v, est_v, _ = run_target(np.tile([0.1, -0.05], (ticks, 1)), range(20), threshold=math.inf)
    error = np.hypot(*np.moveaxis(est_v[-300:] - true_v[-300:], -1, 0))   # last 30 s
    assert error.max() < 0.01


def test_manoeuvre_detector_relearns_the_velocity_within_five_seconds() -> None:
    # At rest for 20 s, then 0.1 m/s along +x.
    velocity = np.zeros((401, 2))
    velocity[200:, 0] = 0.1
    seeds = range(20)

    def time_to_converge(threshold: float) -> np.ndarray:
        t, true_v, est_v, _ = run_target(velocity, seeds, threshold=threshold)
        close = np.hypot(*np.moveaxis(est_v - true_v, -1, 0)) < 0.02      # (T, B)
        close[t < 20.0] = False
        first = np.argmax(close, axis=0)
        return np.where(close.any(axis=0), t[first] - 20.0, np.inf)

    with_detector = time_to_converge(1.0)
    without = time_to_converge(math.inf)
    assert np.mean(with_detector <= 5.0) >= 0.8
    assert np.all(with_detector <= 8.0)
    assert np.all(without > 8.0)                        # the detector is what makes it fast


def test_moving_is_false_for_a_static_target_and_true_for_a_moving_one() -> None:
    t, _, _, static = run_target(np.zeros((1201, 2)), range(10))
    false_positive = static[t >= 5.0].mean(axis=0)          # per episode, over 115 s
    assert np.all(false_positive < 0.05)
    t, _, _, moving = run_target(np.tile([0.1, 0.0], (601, 1)), range(10))
    assert np.all(moving[t >= 5.0].mean(axis=0) > 0.95)


def test_target_filter_invalid_ticks_only_predict() -> None:
    f = TargetFilter(2, 1e-6, SIGMA)
    assert not f.moving().any()
    f.predict(RATE_DT)
    f.update(np.array([[1.0, 2.0], [5.0, 5.0]]), np.array([True, False]))
    assert f.initialised.tolist() == [True, False]
    assert_close(f.x, [[1.0, 2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]], atol=0.0)
    # Feed episode 0 an exact constant-velocity track for a while.
    for k in range(1, 100):
        f.predict(RATE_DT)
        f.update(np.array([[1.0 + 0.2 * k * RATE_DT, 2.0], [9.0, 9.0]]), np.array([True, False]))
    assert not f.initialised[1]
    assert_close(f.x[1], np.zeros(4), atol=0.0)
    x0, P0 = f.x[0].copy(), f.P[0].copy()
    # Three lost measurements: pure constant-velocity prediction, covariance grows.
    for _ in range(3):
        f.predict(RATE_DT)
        f.update(np.array([[100.0, 100.0], [100.0, 100.0]]), np.array([False, False]))
    assert_close(f.x[0], [x0[0] + 3 * RATE_DT * x0[2], x0[1] + 3 * RATE_DT * x0[3], x0[2], x0[3]],
                 atol=1e-12)
    assert f.P[0, 0, 0] > P0[0, 0]
    assert f.P[0, 2, 2] > P0[2, 2]
    # estimate() extrapolates ``ahead`` seconds along the velocity.
    position, velocity = f.estimate(0.25)
    assert_close(position[0], f.x[0, :2] + 0.25 * f.x[0, 2:], atol=1e-15)
    assert_close(velocity[0], [0.2, 0.0], atol=0.01)


# -- PoseFilter ------------------------------------------------------------------------------------

ROBOTS = RobotParams()


def simulate_pose_filter(time_constant: float, latency: float, sigma: float, ticks: int,
                         seed: int = 0, kick: tuple[int, float] | None = None,
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A robot driving a constant arc seen by the filter through late, noisy measurements.

    ``kick`` ``(tick, dx)`` displaces the true robot by ``dx`` along x at that tick, unknown to the command
    model. Returns the true, measured and estimated poses ``(ticks, 3)``.
    """
    dt = 0.1
    lag = round(latency / dt)
    rng = np.random.default_rng(seed)
    f = PoseFilter(1, 1, ROBOTS, dt, latency, time_constant)
    command = np.array([[[0.3, 0.0, 0.2]]])
    pose, velocity = np.array([[[0.5, -0.5, 0.1]]]), np.zeros((1, 1, 3))
    truth, measured, estimates = [pose], [], []
    for k in range(ticks):
        f.predict(command if k > 0 else np.zeros((1, 1, 3)))
        if k > 0:
            velocity = limit_commands(command, velocity, ROBOTS, dt)
            pose = integrate(pose, velocity, dt)
            if kick is not None and k == kick[0]:
                pose = pose + np.array([kick[1], 0.0, 0.0])
            truth.append(pose)
        late = truth[max(len(truth) - 1 - lag, 0)]
        z = late + rng.standard_normal(3) * np.array([sigma, sigma, sigma / 2])
        measured.append(z)
        estimates.append(f.correct(z, np.array([[True]])).copy())
    return (np.concatenate(truth).reshape(-1, 3), np.concatenate(measured).reshape(-1, 3),
            np.concatenate(estimates).reshape(-1, 3))


def test_pose_filter_with_zero_time_constant_and_no_latency_is_the_measurement() -> None:
    _, measured, estimates = simulate_pose_filter(0.0, 0.0, 0.05, 40)
    assert_close(estimates, measured, atol=1e-12, angular=np.array([False, False, True]))


def test_pose_filter_with_zero_time_constant_compensates_latency_with_the_commands() -> None:
    # τ = 0 with latency L: the measurement of L ago plus the motion commanded since (here exact).
    truth, _, estimates = simulate_pose_filter(0.0, 0.3, 0.0, 40)
    assert_close(estimates[5:], truth[5:], atol=1e-12, angular=np.array([False, False, True]))


@pytest.mark.parametrize("latency", [0.0, 0.1, 0.3])
def test_pose_filter_corrects_a_disturbance_once(latency: float) -> None:
    # τ = 0: once the kick is measured (latency later), the estimate is the truth again, and it stays so:
    # the correction is not applied again at each of the following ticks.
    truth, _, estimates = simulate_pose_filter(0.0, latency, 0.0, 40, kick=(10, 0.2))
    lag = round(latency / 0.1)
    assert_close(estimates[10 + lag:], truth[10 + lag:], atol=1e-12, angular=np.array([False, False, True]))
    if lag:
        assert estimates[10, 0] == pytest.approx(truth[10, 0] - 0.2)     # not yet seen


@pytest.mark.parametrize("latency", [0.0, 0.1, 0.2])
def test_pose_filter_beats_the_raw_measurement_noise(latency: float) -> None:
    sigma = 0.05
    truth, measured, estimates = simulate_pose_filter(1.0, latency, sigma, 400)
    lag = round(latency / 0.1)
    settle = 50
    estimate_error = np.hypot(*(estimates[settle:, :2] - truth[settle:, :2]).T)
    raw_error = np.hypot(*(measured[settle:, :2] - truth[settle:, :2]).T)
    # Raw: noise (2-D, rms σ√2) plus, with latency, the lag. The observer: well below σ.
    assert np.sqrt(np.mean(estimate_error**2)) < 0.5 * sigma
    assert np.sqrt(np.mean(raw_error**2)) > sigma * math.sqrt(2) * 0.9
    if lag:
        assert np.sqrt(np.mean(estimate_error**2)) < 0.5 * np.sqrt(np.mean(raw_error**2))


def test_pose_filter_keeps_predicting_without_measurements() -> None:
    # One measurement, then none: dead reckoning along the heading with the commanded speed ramp.
    dt = 0.1
    f = PoseFilter(1, 2, ROBOTS, dt, 0.1, 1.0)
    start = np.array([[[1.0, 2.0, 0.6], [-1.0, 0.0, -2.0]]])
    f.predict(np.zeros((1, 2, 3)))
    f.correct(start, np.array([[True, True]]))
    command = np.array([[[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    for _ in range(30):
        f.predict(command)
        estimate = f.correct(np.full((1, 2, 3), 99.0), np.array([[False, False]]))
    # Speed ramps 0.03 m/s per tick (0.3 m/s² · 0.1 s) up to 0.5 m/s: closed-form distance.
    distance = sum(dt * min(0.03 * k, 0.5) for k in range(1, 31))
    heading = np.array([math.cos(0.6), math.sin(0.6)])
    assert_close(estimate[0, 0], [*(start[0, 0, :2] + distance * heading), 0.6], atol=1e-12)
    assert_close(estimate[0, 1], start[0, 1], atol=1e-12)


def test_pose_filter_corrects_only_the_fresh_robots() -> None:
    f = PoseFilter(1, 2, ROBOTS, 0.1, 0.0, 0.5)
    f.predict(np.zeros((1, 2, 3)))
    f.correct(np.zeros((1, 2, 3)), np.array([[True, True]]))
    f.predict(np.zeros((1, 2, 3)))
    out = f.correct(np.ones((1, 2, 3)), np.array([[True, False]]))
    gain = 1 - math.exp(-0.1 / 0.5)
    assert_close(out[0], [[gain, gain, gain], [0.0, 0.0, 0.0]], atol=1e-15)
