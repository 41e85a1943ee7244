"""Cluster-space PID (paper Fig. 2), its gains, and saturation that preserves the formation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import clusterspace as cs
from clusterspace.control import ControlParams, Gains, PIDState, formation_scale, gain_vector, pid_step
from helpers import assert_close

tri = cs.cluster("triangle")

# -- formation_scale -------------------------------------------------------------------------------

component = st.floats(-10.0, 10.0)


@st.composite
def scaling_problem(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float]:
    """u (n, 2) and a (n, 2) with |a_i| <= vmax, for 1-4 robots."""
    n = draw(st.integers(1, 4))
    vmax = draw(st.floats(0.1, 2.0))
    u = np.array([[draw(component), draw(component)] for _ in range(n)])
    a = []
    for _ in range(n):
        angle = draw(st.floats(-math.pi, math.pi))
        size = draw(st.one_of(st.floats(0.0, 1.0), st.just(1.0), st.just(0.0))) * vmax
        a.append([size * math.cos(angle), size * math.sin(angle)])
    return u, np.array(a), vmax


@given(scaling_problem())
def test_formation_scale_is_feasible_and_maximal(problem: tuple[np.ndarray, np.ndarray, float]) -> None:
    u, a, vmax = problem
    s = float(formation_scale(u[None], a[None], vmax)[0])
    assert 0.0 <= s <= 1.0
    speeds = np.hypot(*(s * u + a).T)
    assert np.all(speeds <= vmax + 1e-9)
    # Maximal: either unscaled, or some robot is at the limit (a larger s would break it).
    assert s == 1.0 or np.max(speeds) >= vmax - 1e-9
    if s < 1.0:
        # ... and at a robot on the limit the speed is not falling with s: d|s·u + a|²/ds = 2 u·(s·u + a) ≥ 0,
        # so no larger s is feasible.
        binding = speeds >= vmax - 1e-9
        assert np.any(binding & (np.sum(u * (s * u + a), axis=-1) >= -1e-12))


def test_formation_scale_known_values_and_batch() -> None:
    u = np.array([[[3.0, 4.0], [0.5, 0.0]],       # robot 1 asks for 5 m/s: s = 1/5
                  [[0.3, 0.0], [0.0, 0.4]],       # within limits: s = 1
                  [[2.0, 0.0], [0.0, 0.0]]])      # with a = (0.6, 0): |2s + 0.6| = 1 at s = 0.2
    a = np.zeros_like(u)
    a[2, 0] = [0.6, 0.0]
    a[1, 1] = [0.0, -0.5]
    assert_close(formation_scale(u, a, 1.0), [0.2, 1.0, 0.2], atol=1e-15)
    # Perpendicular extra: |(2s, 0.6)| = 1 → s = 0.4.
    assert_close(formation_scale(np.array([[[2.0, 0.0]]]), np.array([[[0.0, 0.6]]]), 1.0), [0.4],
                 atol=1e-15)
    # An extra at the limit pointing along u leaves no room: s = 0; against u it leaves 2·vmax.
    assert_close(formation_scale(np.array([[[1.0, 0.0]], [[-4.0, 0.0]]]),
                                 np.array([[[1.0, 0.0]], [[1.0, 0.0]]]), 1.0), [0.0, 0.5], atol=1e-15)


def test_formation_scale_with_robots_at_rest_is_one() -> None:
    assert_close(formation_scale(np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), 0.5), [1.0, 1.0], atol=0.0)


# -- pid_step --------------------------------------------------------------------------------------

SIZE = 9
ANGULAR = tri.angular
DT = 0.1


def gains(kp: float = 0.0, ki: float = 0.0, kd: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.full(SIZE, kp), np.full(SIZE, ki), np.full(SIZE, kd)


def step(state: PIDState, error: np.ndarray, feed: np.ndarray, g: tuple[np.ndarray, np.ndarray, np.ndarray],
         params: ControlParams, active: list[bool] | None = None,
         frozen: list[bool] | None = None) -> np.ndarray:
    batch = error.shape[0]
    act = np.ones(batch, dtype=bool) if active is None else np.array(active)
    frz = np.zeros(batch, dtype=bool) if frozen is None else np.array(frozen)
    return pid_step(state, error, feed, g, ANGULAR, DT, params, act, frz)


@given(st.lists(st.floats(-3, 3), min_size=SIZE, max_size=SIZE),
       st.lists(st.floats(-1, 1), min_size=SIZE, max_size=SIZE), st.floats(0.0, 5.0))
def test_proportional_plus_feed_forward_is_exact(e: list[float], feed: list[float], kp: float) -> None:
    state = PIDState.zeros(1, SIZE)
    error, velocity = np.array([e]), np.array([feed])
    out = None
    for _ in range(3):
        out = step(state, error, velocity, gains(kp=kp), ControlParams())
    assert out is not None
    assert_close(out, kp * error + velocity, atol=1e-12)


def test_integral_accumulates_error_times_dt_and_is_clamped() -> None:
    params = ControlParams(integral_limit=0.3)
    state = PIDState.zeros(1, SIZE)
    error = np.full((1, SIZE), 0.5)
    error[0, 1] = -0.5
    for k in range(1, 5):
        out = step(state, error, np.zeros((1, SIZE)), gains(ki=0.2), params)
        # ki·Σ e dt = 0.2 · 0.5 · 0.1 · k, well under the limit 0.3.
        assert_close(state.integral, error * DT * k, atol=1e-15)
        assert_close(out, 0.2 * error * DT * k, atol=1e-15)
    for _ in range(200):
        out = step(state, error, np.zeros((1, SIZE)), gains(ki=0.2), params)
    # Clamped: |ki ∫e| = 0.3, so |∫e| = 0.3 / 0.2 = 1.5.
    assert_close(state.integral, np.sign(error) * 1.5, atol=1e-12)
    assert_close(out, np.sign(error) * 0.3, atol=1e-12)


def test_frozen_episodes_do_not_integrate_and_inactive_ones_keep_state() -> None:
    params = ControlParams(integral_limit=1.0, derivative_filter=0.5)
    state = PIDState.zeros(3, SIZE)
    error = np.full((3, SIZE), 0.2)
    g = gains(kp=1.0, ki=0.1, kd=0.5)
    step(state, error, np.zeros((3, SIZE)), g, params)
    before = PIDState(state.integral.copy(), state.previous_error.copy(), state.derivative.copy(),
                      state.started.copy())
    feed = np.full((3, SIZE), 0.05)
    new_error = np.full((3, SIZE), 0.7)
    out = step(state, new_error, feed, g, params, active=[True, True, False], frozen=[False, True, False])
    # Episode 0 integrates, episode 1 (frozen) does not, episode 2 (inactive) keeps everything.
    assert_close(state.integral[0], before.integral[0] + 0.7 * DT, atol=1e-15)
    assert_close(state.integral[1], before.integral[1], atol=0.0)
    np.testing.assert_array_equal(state.integral[2], before.integral[2])
    np.testing.assert_array_equal(state.previous_error[2], before.previous_error[2])
    np.testing.assert_array_equal(state.derivative[2], before.derivative[2])
    np.testing.assert_array_equal(out[2], np.zeros(SIZE))
    # The frozen episode still gets its P and D terms and its feed-forward.
    alpha = DT / (params.derivative_filter + DT)
    derivative = alpha * (0.7 - 0.2) / DT
    assert_close(out[1], np.full(SIZE, 0.05 + 0.7 + 0.1 * 0.2 * DT + 0.5 * derivative), atol=1e-12)
    assert_close(state.previous_error[:2], new_error[:2], atol=0.0)


def test_inactive_from_the_start_gets_zero_and_is_not_started() -> None:
    state = PIDState.zeros(2, SIZE)
    out = step(state, np.ones((2, SIZE)), np.ones((2, SIZE)), gains(kp=1.0, ki=1.0),
               ControlParams(integral_limit=1.0), active=[False, True])
    np.testing.assert_array_equal(out[0], np.zeros(SIZE))
    assert state.started.tolist() == [False, True]
    np.testing.assert_array_equal(state.integral[0], np.zeros(SIZE))


def test_derivative_of_a_ramp_error_converges_to_the_slope_through_the_filter() -> None:
    params = ControlParams(derivative_filter=0.5)
    slope = 0.3
    state = PIDState.zeros(1, SIZE)
    alpha = DT / (0.5 + DT)
    for k in range(60):
        error = np.full((1, SIZE), slope * k * DT)
        error[0, ANGULAR] = 0.01 * slope * k * DT        # small angles: no wrapping
        out = step(state, error, np.zeros((1, SIZE)), gains(kd=2.0), params)
        # First step has no previous error (raw rate 0); then the raw rate is the slope, low-passed:
        # d_k = slope · (1 − (1 − α)^k).
        expected = slope * (1 - (1 - alpha) ** k)
        assert_close(state.derivative[0, ~ANGULAR], np.full(int((~ANGULAR).sum()), expected), atol=1e-12)
        assert_close(out[0, ~ANGULAR], np.full(int((~ANGULAR).sum()), 2.0 * expected), atol=1e-12)
    assert state.derivative[0, 0] == pytest.approx(slope, rel=1e-4)


def test_angular_error_crossing_pi_does_not_spike_the_derivative() -> None:
    params = ControlParams(derivative_filter=0.5)
    state = PIDState.zeros(1, SIZE)
    g = gains(kd=1.0)
    first = np.zeros((1, SIZE))
    first[0, ANGULAR] = math.pi - 0.01
    step(state, first, np.zeros((1, SIZE)), g, params)
    second = np.zeros((1, SIZE))
    second[0, ANGULAR] = -math.pi + 0.01                 # moved by +0.02 rad across the cut
    step(state, second, np.zeros((1, SIZE)), g, params)
    alpha = DT / (0.5 + DT)
    expected = np.where(ANGULAR, alpha * 0.02 / DT, 0.0)
    assert_close(state.derivative[0], expected, atol=1e-12)
    # A linear variable making the same jump is a genuine jump.
    linear = np.zeros((1, SIZE))
    linear[0, 0] = math.pi - 0.01
    other = PIDState.zeros(1, SIZE)
    step(other, linear, np.zeros((1, SIZE)), g, params)
    linear[0, 0] = -math.pi + 0.01
    step(other, linear, np.zeros((1, SIZE)), g, params)
    assert other.derivative[0, 0] == pytest.approx(alpha * (-2 * math.pi + 0.02) / DT)


# -- gain_vector -----------------------------------------------------------------------------------

PARAMS = ControlParams(position=Gains(1.0, 0.1, 0.01), orientation=Gains(2.0, 0.2, 0.02),
                       shape=Gains(3.0, 0.3, 0.03))


@pytest.mark.parametrize("holonomic", [False, True])
def test_gain_vector_spreads_group_gains(holonomic: bool) -> None:
    kp, ki, kd = gain_vector(PARAMS, tri.variables, tri.shape_variables, tri.n_robots, holonomic)
    phi = 2.0 if holonomic else 0.0
    # (xc, yc, θc, φ1, φ2, φ3, p, q, β)
    assert_close(kp, [1.0, 1.0, 2.0, phi, phi, phi, 3.0, 3.0, 3.0], atol=0.0)
    assert_close(ki, 0.1 * np.array([1.0, 1.0, 2.0, phi, phi, phi, 3.0, 3.0, 3.0]), atol=1e-15)
    assert_close(kd, 0.01 * np.array([1.0, 1.0, 2.0, phi, phi, phi, 3.0, 3.0, 3.0]), atol=1e-15)


# -- validation ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["kp", "ki", "kd"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_gains_reject_negative_and_nan(name: str, value: float) -> None:
    values = {"kp": 1.0, name: value}
    with pytest.raises(ValueError, match=f"gain {name}"):
        Gains(**values)


def test_zero_gains_are_allowed() -> None:
    assert Gains(0.0, 0.0, 0.0).kp == 0.0


@pytest.mark.parametrize("name", ["integral_limit", "derivative_filter", "condition_threshold",
                                  "target_process_noise"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_control_params_reject_non_positive(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        ControlParams(**{name: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [-0.5, math.nan, math.inf])
def test_control_params_reject_bad_estimator_time_constant(value: float) -> None:
    with pytest.raises(ValueError, match="estimator_time_constant"):
        ControlParams(estimator_time_constant=value)
    assert ControlParams(estimator_time_constant=0.0).estimator_time_constant == 0.0
