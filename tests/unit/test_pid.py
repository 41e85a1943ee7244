"""The cluster-space PID (paper Fig. 2), its gains per variable group, the formation-preserving scale, and
the controller's parameter objects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

import clusterspace as cs
from clusterspace.control import ControlParams, Gains
from clusterspace.control.pid import PIDModel, formation_scale, pid, pid_model
from clusterspace.parameters import ParameterError
from helpers import assert_close

Array = NDArray[np.float64]
tri = cs.cluster("triangle")
SIZE = 9
ANGULAR = tri.angular
DT = 0.1


def model(kp: float = 0.0, ki: float = 0.0, kd: float = 0.0, *, integral_limit: float = 0.05,
          derivative_filter: float = 0.5) -> PIDModel:
    """The same gains on every variable."""
    limit = np.full(SIZE, integral_limit / ki if ki > 0 else 0.0)
    return PIDModel(np.full(SIZE, kp), np.full(SIZE, ki), np.full(SIZE, kd), limit, ANGULAR.copy(),
                    DT / (derivative_filter + DT))


class PID:
    """The PID state of one episode, as the controller keeps it."""

    def __init__(self, m: PIDModel) -> None:
        self.model = m
        self.integral, self.previous, self.derivative = np.zeros(SIZE), np.zeros(SIZE), np.zeros(SIZE)
        self.started = False

    def step(self, error: Array | float, feed: Array | float = 0.0, *, active: bool = True,
             integrate: bool = True) -> Array:
        command = np.full(SIZE, np.nan)
        pid(self.model, np.ascontiguousarray(np.broadcast_to(error, SIZE), dtype=np.float64),
            np.ascontiguousarray(np.broadcast_to(feed, SIZE), dtype=np.float64), self.integral, self.previous,
            self.derivative, self.started, active, integrate, DT, command)
        self.started = active            # what the controller does after each tick
        return command


# -- the PID ---------------------------------------------------------------------------------------

@given(st.lists(st.floats(-3, 3), min_size=SIZE, max_size=SIZE),
       st.lists(st.floats(-1, 1), min_size=SIZE, max_size=SIZE), st.floats(0.0, 5.0))
def test_proportional_plus_feed_forward_is_exact(e: list[float], feed: list[float], kp: float) -> None:
    controller = PID(model(kp=kp))
    for _ in range(3):
        out = controller.step(np.array(e), np.array(feed))
    assert_close(out, kp * np.array(e) + np.array(feed), atol=1e-12)


def test_integral_accumulates_error_times_dt_and_is_clamped() -> None:
    controller = PID(model(ki=0.2, integral_limit=0.3))
    error = np.full(SIZE, 0.5)
    error[1] = -0.5
    for k in range(1, 5):
        out = controller.step(error)
        # ki·Σ e dt = 0.2 · 0.5 · 0.1 · k, well under the limit 0.3.
        assert_close(controller.integral, error * DT * k, atol=1e-15)
        assert_close(out, 0.2 * error * DT * k, atol=1e-15)
    for _ in range(200):
        out = controller.step(error)
    # Clamped: |ki ∫e| = 0.3, so |∫e| = 0.3 / 0.2 = 1.5.
    assert_close(controller.integral, np.sign(error) * 1.5, atol=1e-12)
    assert_close(out, np.sign(error) * 0.3, atol=1e-12)


def test_a_frozen_integrator_keeps_its_value_and_the_p_and_d_terms_still_act() -> None:
    m = model(kp=1.0, ki=0.1, kd=0.5, integral_limit=1.0)
    controller = PID(m)
    controller.step(0.2)
    integral = controller.integral.copy()
    out = controller.step(0.7, 0.05, integrate=False)
    np.testing.assert_array_equal(controller.integral, integral)
    derivative = m.alpha * (0.7 - 0.2) / DT
    assert_close(out, np.full(SIZE, 0.05 + 0.7 + 0.1 * 0.2 * DT + 0.5 * derivative), atol=1e-12)
    assert_close(controller.previous, np.full(SIZE, 0.7), atol=0.0)
    # Integrating again resumes from the frozen value.
    controller.step(0.7)
    assert_close(controller.integral, integral + 0.7 * DT, atol=1e-15)


def test_an_inactive_step_commands_zero_and_keeps_the_state() -> None:
    controller = PID(model(kp=1.0, ki=0.1, kd=0.5, integral_limit=1.0))
    controller.step(0.2)
    controller.step(0.3)
    state = (controller.integral.copy(), controller.previous.copy(), controller.derivative.copy())
    out = controller.step(5.0, 1.0, active=False)
    np.testing.assert_array_equal(out, np.zeros(SIZE))
    for before, after in zip(state, (controller.integral, controller.previous, controller.derivative),
                             strict=True):
        np.testing.assert_array_equal(after, before)


def test_no_derivative_kick_after_a_pause() -> None:
    # An error that jumps while the PID is paused (stale or singular) must not be differentiated when it
    # resumes: the first step after an inactive one has a raw derivative of zero.
    m = model(kd=1.0)
    controller = PID(m)
    for _ in range(20):
        controller.step(0.1)
    settled = controller.derivative.copy()
    assert_close(settled, np.zeros(SIZE), atol=1e-12)
    controller.step(0.1, active=False)
    out = controller.step(2.0)                          # resumed with a jump of 1.9
    assert_close(controller.derivative, settled, atol=0.0)      # the filter only decays toward 0
    assert_close(out, np.zeros(SIZE), atol=1e-12)
    # Without the pause the same jump kicks: α · 1.9 / dt.
    kicked = PID(m)
    for _ in range(20):
        kicked.step(0.1)
    out = kicked.step(2.0)
    assert_close(out, np.full(SIZE, m.alpha * 1.9 / DT), atol=1e-12, rtol=1e-12)


def test_the_very_first_step_has_no_derivative() -> None:
    controller = PID(model(kd=1.0))
    assert_close(controller.step(3.0), np.zeros(SIZE), atol=0.0)


def test_derivative_of_a_ramp_error_converges_to_the_slope_through_the_filter() -> None:
    m = model(kd=2.0)
    controller = PID(m)
    slope = 0.3
    linear = ~ANGULAR
    for k in range(60):
        error = np.where(ANGULAR, 0.01 * slope * k * DT, slope * k * DT)   # small angles: no wrapping
        out = controller.step(error)
        # First step has no previous error (raw rate 0); then the raw rate is the slope, low-passed:
        # d_k = slope · (1 − (1 − α)^k).
        expected = slope * (1 - (1 - m.alpha) ** k)
        assert_close(controller.derivative[linear], np.full(int(linear.sum()), expected), atol=1e-12)
        assert_close(out[linear], np.full(int(linear.sum()), 2.0 * expected), atol=1e-12)
    assert controller.derivative[0] == pytest.approx(slope, rel=1e-4)


def test_angular_error_crossing_pi_does_not_spike_the_derivative() -> None:
    m = model(kd=1.0)
    controller = PID(m)
    controller.step(np.where(ANGULAR, math.pi - 0.01, 0.0))
    controller.step(np.where(ANGULAR, -math.pi + 0.01, 0.0))    # moved by +0.02 rad across the cut
    assert_close(controller.derivative, np.where(ANGULAR, m.alpha * 0.02 / DT, 0.0), atol=1e-12)
    # A linear variable making the same jump is a genuine jump.
    linear = PID(m)
    linear.step(np.where(ANGULAR, 0.0, math.pi - 0.01))
    linear.step(np.where(ANGULAR, 0.0, -math.pi + 0.01))
    assert linear.derivative[0] == pytest.approx(m.alpha * (-2 * math.pi + 0.02) / DT, rel=1e-12)


# -- pid_model -------------------------------------------------------------------------------------

PARAMS = ControlParams(position=Gains(1.0, 0.1, 0.01), orientation=Gains(2.0, 0.2, 0.02),
                       shape=Gains(3.0, 0.4, 0.03), integral_limit=0.08, derivative_filter=0.4)


@pytest.mark.parametrize("holonomic", [False, True])
def test_pid_model_spreads_the_group_gains_over_the_variables(holonomic: bool) -> None:
    m = pid_model(PARAMS, tri.variables, tri.shape_variables, tri.n_robots, holonomic, DT, tri.angular)
    phi = 1.0 if holonomic else 0.0
    group = np.array([1.0, 1.0, 2.0, 2.0 * phi, 2.0 * phi, 2.0 * phi, 3.0, 3.0, 3.0])
    # (xc, yc, θc, φ1, φ2, φ3, p, q, β)
    assert_close(m.kp, group, atol=0.0)
    assert_close(m.ki, np.array([0.1, 0.1, 0.2, 0.2 * phi, 0.2 * phi, 0.2 * phi, 0.4, 0.4, 0.4]), atol=0.0)
    assert_close(m.kd, 0.01 * group, atol=1e-15)
    # The bound on |∫e| is integral_limit / ki (0 where ki = 0: nothing to integrate).
    assert_close(m.integral_limit, np.where(m.ki > 0, 0.08 / np.where(m.ki > 0, m.ki, 1.0), 0.0), atol=1e-15)
    assert m.alpha == pytest.approx(DT / (0.4 + DT), rel=1e-15)
    np.testing.assert_array_equal(m.angular, tri.angular)


def test_pid_model_of_a_cluster_with_more_robots() -> None:
    square = cs.cluster("square")
    m = pid_model(PARAMS, square.variables, square.shape_variables, square.n_robots, False, DT,
                  square.angular)
    n = square.n_robots
    assert_close(m.kp[:3], [1.0, 1.0, 2.0], atol=0.0)
    assert_close(m.kp[3:3 + n], np.zeros(n), atol=0.0)
    shape = np.array([v in square.shape_variables for v in square.variables[3 + n:]])
    assert_close(m.kp[3 + n:], np.where(shape, 3.0, 0.0), atol=0.0)


# -- formation_scale -------------------------------------------------------------------------------

component = st.floats(-10.0, 10.0)


@st.composite
def scaling_problem(draw: st.DrawFn) -> tuple[Array, float]:
    """u (n, 2) for 1-4 robots and a top speed."""
    n = draw(st.integers(1, 4))
    return np.array([[draw(component), draw(component)] for _ in range(n)]), draw(st.floats(0.1, 2.0))


def scale_of(u: Array, vmax: float, spin: Array | None = None, max_turn_rate: float = 1.0,
             holonomic: bool = False) -> float:
    rdot = np.zeros(3 * len(u))
    rdot[0::3], rdot[1::3] = u[:, 0], u[:, 1]
    if spin is not None:
        rdot[2::3] = spin
    return float(formation_scale(rdot, vmax, max_turn_rate, holonomic))


@given(scaling_problem())
def test_formation_scale_keeps_every_robot_within_max_speed_and_is_the_largest_such(
        problem: tuple[Array, float]) -> None:
    u, vmax = problem
    s = scale_of(u, vmax)
    assert 0.0 <= s <= 1.0
    speeds = np.hypot(*(s * u).T)
    assert np.all(speeds <= vmax * (1 + 1e-12))
    if s < 1.0:  # largest: the fastest robot is at the limit
        assert np.max(speeds) == pytest.approx(vmax, rel=1e-12)


def test_formation_scale_known_values() -> None:
    assert scale_of(np.array([[3.0, 4.0], [0.5, 0.0]]), 1.0) == pytest.approx(0.2, rel=1e-15)
    assert scale_of(np.array([[0.3, 0.0], [0.0, 0.4]]), 1.0) == 1.0
    assert scale_of(np.array([[-4.0, 0.0]]), 1.0) == pytest.approx(0.25, rel=1e-15)


def test_formation_scale_with_robots_at_rest_is_one() -> None:
    assert scale_of(np.zeros((3, 2)), 0.5) == 1.0


def test_formation_scale_of_holonomic_robots_also_bounds_the_yaw_rates() -> None:
    u = np.array([[0.1, 0.0], [0.0, 0.1]])
    spin = np.array([1.0, -4.0])
    assert scale_of(u, 1.0, spin, 2.0, holonomic=True) == pytest.approx(0.5, rel=1e-15)
    assert scale_of(u, 1.0, spin, 2.0, holonomic=False) == 1.0       # differential drive: yaw ignored
    # The tighter of the two limits wins.
    assert scale_of(np.array([[4.0, 0.0], [0.0, 0.0]]), 1.0, spin, 2.0, holonomic=True) == pytest.approx(
        0.25, rel=1e-15)


# -- validation ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["kp", "ki", "kd"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_gains_reject_negative_and_non_finite(name: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"^{name}: expected a non-negative number") as info:
        Gains(**{"kp": 1.0, name: value})
    assert info.value.field == name


def test_zero_gains_are_allowed_and_kp_is_required() -> None:
    assert Gains(0.0, 0.0, 0.0).kp == 0.0
    with pytest.raises(TypeError, match="kp"):
        Gains()


@pytest.mark.parametrize("name", ["integral_limit", "derivative_filter", "condition_threshold",
                                  "target_process_noise", "manoeuvre_window", "manoeuvre_threshold",
                                  "manoeuvre_speed", "motion_sigmas"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_control_params_reject_non_positive_and_non_finite(name: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"^{name}: expected a positive number") as info:
        ControlParams(**{name: value})  # type: ignore[arg-type]
    assert info.value.field == name


@pytest.mark.parametrize("value", [-0.5, math.nan, math.inf])
def test_control_params_reject_bad_estimator_time_constant(value: float) -> None:
    with pytest.raises(ParameterError, match=r"^estimator_time_constant: expected a non-negative number"):
        ControlParams(estimator_time_constant=value)
    assert ControlParams(estimator_time_constant=0.0).estimator_time_constant == 0.0
