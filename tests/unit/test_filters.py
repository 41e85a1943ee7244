"""The controller's estimators: the target (and obstacle) Kalman filter with its manoeuvre detector, and
the robots' pose observer with latency compensation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.robots import RobotParams, integrate, limit_commands
from clusterspace.sensing.filters import (
    ObserverModel,
    TargetModel,
    observe,
    observer_model,
    target_model,
    target_moving,
    target_predict,
    target_update,
)
from helpers import assert_close, robot_angular

Array = NDArray[np.float64]
RATE_DT = 0.1
SIGMA = 0.05


def model(threshold: float = 1.0, *, q: float = 1e-6, sigma: float = SIGMA) -> TargetModel:
    """The filter of the controller's defaults (ControlParams) at 10 Hz."""
    return target_model(q, sigma, 0.5, threshold, 0.2, 2.0, RATE_DT)


class Target:
    """One body's filter state, as the controller keeps it."""

    def __init__(self, m: TargetModel) -> None:
        self.model = m
        self.x, self.P, self.bias = np.zeros(4), np.zeros((4, 4)), np.zeros(2)
        self.initialised = False

    def tick(self, z: tuple[float, float] | None) -> None:
        """Predict by one period, then fuse ``z`` (None: lost)."""
        target_predict(self.x, self.P, RATE_DT, self.model.q)
        if z is not None:
            self.initialised = target_update(self.x, self.P, self.bias, self.initialised, float(z[0]),
                                             float(z[1]), self.model)

    @property
    def moving(self) -> bool:
        return bool(target_moving(self.x, self.P, self.initialised, self.model.motion_sigmas))


def test_target_model_constants() -> None:
    m = target_model(1e-6, 0.05, 0.5, 1.0, 0.2, 2.0, 0.1, gate_speed=10.0, stale=0.5)
    assert_close(np.array(m), [1e-6, 0.0025, 0.04, 1.0, 0.2, 2.0, 10.0, 0.5], atol=0.0, rtol=1e-15)
    floor = target_model(1e-6, 0.0, 0.5, 1.0, 0.2, 2.0, 0.1)          # σ floored at 1e-4
    assert floor.r == pytest.approx(1e-8, rel=1e-12)
    assert target_model(1e-6, 0.05, 0.05, 1.0, 0.2, 2.0, 0.1).beta == 1.0                   # window < dt


# -- one step against the textbook equations -------------------------------------------------------

def reference_step(x: Array, P: Array, bias: Array, z: Array, m: TargetModel) -> tuple[Array, Array, Array]:
    """Predict (F, Q of white acceleration) and update (K = P Hᵀ S⁻¹) in matrix form, with the manoeuvre
    detector of the module docstring."""
    dt = RATE_DT
    F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    Q1 = m.q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    Q = np.zeros((4, 4))
    Q[np.ix_([0, 2], [0, 2])] = Q1
    Q[np.ix_([1, 3], [1, 3])] = Q1
    x, P = F @ x, F @ P @ F.T + Q
    innovation = z - x[:2]
    S = P[:2, :2] + m.r * np.eye(2)
    bias = (1 - m.beta) * bias + m.beta * innovation / np.sqrt(np.diag(S))
    for axis in range(2):
        if abs(bias[axis]) > m.threshold:
            P[2 + axis, 2 + axis] += m.boost
            bias[axis] = 0.0
    K = P[:, :2] @ np.linalg.inv(S)
    return x + K @ innovation, P - K @ P[:2, :], bias


@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=2, max_size=30),
       st.sampled_from([1.0, 0.3, math.inf]))
def test_predict_and_update_are_the_kalman_equations(track: list[tuple[float, float]],
                                                      threshold: float) -> None:
    m = model(threshold, q=1e-3)
    f = Target(m)
    f.tick(track[0])
    x, P, bias = f.x.copy(), f.P.copy(), f.bias.copy()
    assert_close(x, [*track[0], 0.0, 0.0], atol=0.0)                 # the first measurement starts at rest
    assert_close(P, np.diag([m.r, m.r, m.boost, m.boost]), atol=0.0)
    for z in track[1:]:
        f.tick(z)
        x, P, bias = reference_step(x, P, bias, np.array(z), m)
        assert_close(f.x, x, atol=1e-9, rtol=1e-9)
        assert_close(f.P, P, atol=1e-12, rtol=1e-9)
        assert_close(f.bias, bias, atol=1e-9, rtol=1e-9)
    assert_close(f.P, f.P.T, atol=1e-15, rtol=1e-12)                  # stays symmetric


# -- behaviour on noisy tracks ---------------------------------------------------------------------

def run_target(velocity: Array, seeds: range, *, threshold: float = 1.0) -> tuple[NDArray[Any], ...]:
    """Track targets with velocity ``velocity (T, 2)`` from noisy positions, one filter per seed.

    Returns times ``(T,)``, true and estimated velocities ``(T, B, 2)`` and ``moving`` ``(T, B)``.
    """
    est_v = np.zeros((len(velocity), len(seeds), 2))
    moving = np.zeros((len(velocity), len(seeds)), dtype=bool)
    for b, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        f = Target(model(threshold))
        position = np.zeros(2)
        for k, v in enumerate(velocity):
            if k > 0:
                position = position + v * RATE_DT
            z = position + SIGMA * rng.standard_normal(2)
            f.tick((z[0], z[1]))
            est_v[k, b] = f.x[2:]
            moving[k, b] = f.moving
    true_v = np.broadcast_to(velocity[:, None], est_v.shape)
    return np.arange(len(velocity)) * RATE_DT, true_v, est_v, moving


def test_target_filter_converges_on_a_constant_velocity_target() -> None:
    _, true_v, est_v, moving = run_target(np.tile([0.1, -0.05], (601, 1)), range(20))    # 60 s at 10 Hz
    error = np.hypot(*np.moveaxis(est_v[-1] - true_v[-1], -1, 0))   # (B,)
    # A false manoeuvre alarm briefly unsettles an estimate, so not every episode need be converged at
    # the very last tick, but nearly all are.
    assert np.mean(error < 0.01) >= 0.9
    assert np.median(error) < 0.005
    assert moving[-100:].mean() > 0.95


def test_target_filter_without_manoeuvre_detection_is_a_plain_kalman_filter() -> None:
    _, true_v, est_v, _ = run_target(np.tile([0.1, -0.05], (601, 1)), range(20), threshold=math.inf)
    error = np.hypot(*np.moveaxis(est_v[-300:] - true_v[-300:], -1, 0))   # last 30 s
    assert error.max() < 0.01


def time_to_converge(velocity: Array, change: float, threshold: float) -> Array:
    """Per episode, how long after ``change`` (s) the velocity estimate is first within 0.02 m/s."""
    t, true_v, est_v, _ = run_target(velocity, range(20), threshold=threshold)
    close = np.hypot(*np.moveaxis(est_v - true_v, -1, 0)) < 0.02      # (T, B)
    close[t < change] = False
    first = np.argmax(close, axis=0)
    return np.where(close.any(axis=0), t[first] - change, np.inf)


def test_manoeuvre_detector_relearns_the_velocity_after_a_start_within_five_seconds() -> None:
    velocity = np.zeros((401, 2))                       # at rest for 20 s, then 0.1 m/s along +x
    velocity[200:, 0] = 0.1
    with_detector = time_to_converge(velocity, 20.0, 1.0)
    assert np.mean(with_detector <= 5.0) >= 0.8
    assert np.all(with_detector <= 8.0)
    assert np.all(time_to_converge(velocity, 20.0, math.inf) > 8.0)    # the detector is what makes it fast


def test_manoeuvre_detector_relearns_the_velocity_after_a_turn() -> None:
    velocity = np.tile([0.1, 0.0], (501, 1))            # 0.1 m/s along +x for 30 s, then along +y
    velocity[300:] = [0.0, 0.1]
    with_detector = time_to_converge(velocity, 30.0, 1.0)
    without = time_to_converge(velocity, 30.0, math.inf)
    # Both axes change (by 0.14 m/s as a vector): a little slower than a start, and still twice as fast
    # as the plain filter.
    assert np.median(with_detector) <= 5.5
    assert np.all(with_detector <= 8.0)
    assert np.all(without > 9.0)


def test_moving_is_false_for_a_static_target_and_true_for_a_moving_one() -> None:
    t, _, _, static = run_target(np.zeros((1201, 2)), range(10))
    assert np.all(static[t >= 5.0].mean(axis=0) < 0.05)            # per episode, over 115 s
    t, _, _, moving = run_target(np.tile([0.1, 0.0], (601, 1)), range(10))
    assert np.all(moving[t >= 5.0].mean(axis=0) > 0.95)


def test_lost_measurements_only_predict() -> None:
    f = Target(model())
    assert not f.moving                                  # not initialised
    f.tick(None)
    assert not f.initialised
    assert_close(f.x, np.zeros(4), atol=0.0)
    f.tick((1.0, 2.0))
    assert f.initialised
    for k in range(1, 100):                              # an exact constant-velocity track
        f.tick((1.0 + 0.2 * k * RATE_DT, 2.0))
    x0, P0 = f.x.copy(), f.P.copy()
    for _ in range(3):                                   # three lost measurements
        f.tick(None)
    assert_close(f.x, [x0[0] + 3 * RATE_DT * x0[2], x0[1] + 3 * RATE_DT * x0[3], x0[2], x0[3]], atol=1e-12)
    assert f.P[0, 0] > P0[0, 0]                          # the covariance grows
    assert f.P[2, 2] > P0[2, 2]
    assert_close(f.x[2:], [0.2, 0.0], atol=0.01)


# -- the pose observer -----------------------------------------------------------------------------

ROBOTS = RobotParams()
LIMITS = ROBOTS.limits()


def test_observer_model() -> None:
    assert observer_model(0.0, 0.1, 0.0) == ObserverModel(1.0, 0)       # no gate
    gain, lag, speed, settle, sigma, stale = observer_model(0.5, 0.1, 0.3, max_speed=1.5, noise=0.05,
                                                            stale=0.5)
    assert gain == pytest.approx(1 - math.exp(-0.2), rel=1e-15)
    assert (lag, speed, settle, sigma, stale) == (3, 3.0, 0.5, 0.05, 0.5)   # the gate: twice the top speed


class Observer:
    """The observer state of ``n`` robots, as the controller keeps it."""

    def __init__(self, n: int, time_constant: float, latency: float, dt: float = 0.1) -> None:
        self.model, self.dt = observer_model(time_constant, dt, latency), dt
        self.estimate, self.velocity = np.zeros((n, 3)), np.zeros((n, 3))
        self.history = np.zeros((self.model.lag + 1, n, 3))
        self.initialised = np.zeros(n, dtype=bool)
        self.fresh, self.update = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.age = np.full(n, np.inf)
        self.newest = 0

    def tick(self, measured: Array, sent: Array) -> Array:
        """One tick: predict with the commands ``sent`` at the last tick, fuse ``measured`` (NaN: lost)."""
        self.newest = observe(self.estimate, self.velocity, self.history, self.initialised, self.newest,
                              np.ascontiguousarray(measured, dtype=np.float64),
                              np.ascontiguousarray(sent, dtype=np.float64), self.fresh, self.update, LIMITS,
                              self.model, self.dt, self.age)
        self.age = np.where(self.fresh, 0.0, self.age + self.dt)
        return self.estimate.copy()


def simulate_observer(time_constant: float, latency: float, sigma: float, ticks: int, seed: int = 0,
                      kick: tuple[int, float] | None = None) -> tuple[Array, Array, Array]:
    """A robot driving a constant arc seen through late, noisy measurements.

    ``kick`` ``(tick, dx)`` displaces the true robot by ``dx`` along x at that tick, unknown to the command
    model. Returns the true, measured and estimated poses ``(ticks, 3)``.
    """
    dt = 0.1
    lag = round(latency / dt)
    rng = np.random.default_rng(seed)
    f = Observer(1, time_constant, latency, dt)
    command = np.array([[0.3, 0.0, 0.2]])
    pose, velocity = np.array([[0.5, -0.5, 0.1]]), np.zeros((1, 3))
    truth, measured, estimates = [pose.copy()], [], []
    for k in range(ticks):
        if k > 0:
            limit_commands(command, velocity, LIMITS, dt)
            integrate(pose, velocity, dt)
            if kick is not None and k == kick[0]:
                pose[0, 0] += kick[1]
            truth.append(pose.copy())
        late = truth[max(len(truth) - 1 - lag, 0)]
        z = late + rng.standard_normal(3) * np.array([sigma, sigma, sigma / 2])
        measured.append(z)
        estimates.append(f.tick(z, command if k > 0 else np.zeros((1, 3))))
    return np.concatenate(truth), np.concatenate(measured), np.concatenate(estimates)


def test_observer_with_zero_time_constant_and_no_latency_is_the_measurement() -> None:
    _, measured, estimates = simulate_observer(0.0, 0.0, 0.05, 40)
    assert_close(estimates, measured, atol=1e-12, angular=robot_angular(1)[None])


def test_observer_with_zero_time_constant_compensates_latency_with_the_commands() -> None:
    # τ = 0 with latency L: the measurement of L ago plus the motion commanded since (here exact).
    truth, measured, estimates = simulate_observer(0.0, 0.3, 0.0, 40)
    assert_close(estimates[5:], truth[5:], atol=1e-12, angular=robot_angular(1)[None])
    # ... where the raw measurement lags by 3 ticks of 0.03 m each, once up to speed.
    assert np.min(np.hypot(*(measured[20:, :2] - truth[20:, :2]).T)) > 0.05


@pytest.mark.parametrize("latency", [0.0, 0.1, 0.3])
def test_observer_corrects_a_disturbance_once(latency: float) -> None:
    # τ = 0: once the kick is measured (latency later), the estimate is the truth again, and it stays so:
    # the correction is not applied again at each of the following ticks.
    truth, _, estimates = simulate_observer(0.0, latency, 0.0, 40, kick=(10, 0.2))
    lag = round(latency / 0.1)
    assert_close(estimates[10 + lag:], truth[10 + lag:], atol=1e-12, angular=robot_angular(1)[None])
    if lag:
        assert estimates[10, 0] == pytest.approx(truth[10, 0] - 0.2, abs=1e-12)     # not yet seen


@pytest.mark.parametrize("latency", [0.0, 0.1, 0.2])
def test_observer_beats_the_raw_measurement_noise(latency: float) -> None:
    sigma = 0.05
    truth, measured, estimates = simulate_observer(1.0, latency, sigma, 400)
    settle = 50
    estimate_rms = np.sqrt(np.mean(np.sum((estimates[settle:, :2] - truth[settle:, :2]) ** 2, axis=1)))
    raw_rms = np.sqrt(np.mean(np.sum((measured[settle:, :2] - truth[settle:, :2]) ** 2, axis=1)))
    # Raw: noise (2-D, rms σ√2) plus, with latency, the lag. The observer: well below σ.
    assert estimate_rms < 0.5 * sigma
    assert raw_rms > sigma * math.sqrt(2) * 0.9
    if latency:
        assert estimate_rms < 0.5 * raw_rms


def test_observer_keeps_predicting_without_measurements() -> None:
    # One measurement, then none: dead reckoning along the heading with the commanded speed ramp.
    f = Observer(2, 1.0, 0.1)
    start = np.array([[1.0, 2.0, 0.6], [-1.0, 0.0, -2.0]])
    f.tick(start, np.zeros((2, 3)))
    assert f.fresh.tolist() == [True, True]
    assert f.update.tolist() == [False, False]          # initialised, not corrected
    command = np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for _ in range(30):
        estimate = f.tick(np.full((2, 3), np.nan), command)
        assert f.fresh.tolist() == [False, False]
    # Speed ramps 0.03 m/s per tick (0.3 m/s² · 0.1 s) up to 0.5 m/s: closed-form distance.
    distance = sum(0.1 * min(0.03 * k, 0.5) for k in range(1, 31))
    heading = np.array([math.cos(0.6), math.sin(0.6)])
    assert_close(estimate[0], [*(start[0, :2] + distance * heading), 0.6], atol=1e-12)
    assert_close(estimate[1], start[1], atol=1e-12)


def test_observer_corrects_only_the_fresh_robots_and_a_first_measurement_initialises() -> None:
    f = Observer(3, 0.5, 0.0)
    first = np.zeros((3, 3))
    first[2] = np.nan                                    # robot 3 not seen yet
    f.tick(first, np.zeros((3, 3)))
    assert f.initialised.tolist() == [True, True, False]
    out = f.tick(np.array([[1.0, 1.0, 1.0], [np.nan, 1.0, 1.0], [4.0, 5.0, 0.5]]), np.zeros((3, 3)))
    gain = 1 - math.exp(-0.1 / 0.5)
    assert f.fresh.tolist() == [True, False, True]     # a NaN anywhere in the pose: lost
    assert f.update.tolist() == [True, False, False]   # robot 3's first measurement initialises it
    assert_close(out, [[gain, gain, gain], [0.0, 0.0, 0.0], [4.0, 5.0, 0.5]], atol=1e-15)
    assert np.all(f.history[:, 2] == [4.0, 5.0, 0.5])  # ... and fills its whole history


def test_observer_innovation_in_yaw_takes_the_short_way_across_pi() -> None:
    f = Observer(1, 0.5, 0.0)
    f.tick(np.array([[0.0, 0.0, math.pi - 0.05]]), np.zeros((1, 3)))
    out = f.tick(np.array([[0.0, 0.0, -math.pi + 0.05]]), np.zeros((1, 3)))     # +0.1 rad across the cut
    gain = 1 - math.exp(-0.1 / 0.5)
    assert_close(out[0, 2], math.pi - 0.05 + gain * 0.1, atol=1e-12, angular=True)
    assert -math.pi <= out[0, 2] < math.pi
