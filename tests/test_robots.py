"""Robot models (paper Sec. II-C): exact unicycle integration, command limits, the inner heading loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from clusterspace.robots import RobotParams, heading_control, integrate, limit_commands
from helpers import assert_close

ANGULAR = np.array([False, False, True])

speed = st.floats(-2.0, 2.0)
turn = st.floats(-6.0, 6.0)
pose_coordinate = st.floats(-10.0, 10.0)
any_yaw = st.floats(-4 * math.pi, 4 * math.pi)
step = st.floats(0.0, 1.5)


def unicycle_rk4(pose: np.ndarray, body: np.ndarray, dt: float, steps: int = 200) -> np.ndarray:
    """Classical RK4 of ẋ = v cosθ − v_lat sinθ, ẏ = v sinθ + v_lat cosθ, θ̇ = ω (unwrapped yaw)."""
    vf, vl, w = body[..., 0], body[..., 1], body[..., 2]

    def f(state: np.ndarray) -> np.ndarray:
        th = state[..., 2]
        return np.stack([vf * np.cos(th) - vl * np.sin(th), vf * np.sin(th) + vl * np.cos(th),
                         np.broadcast_to(w, th.shape)], axis=-1)

    h = dt / steps
    state = np.array(pose, dtype=float)
    for _ in range(steps):
        k1 = f(state)
        k2 = f(state + 0.5 * h * k1)
        k3 = f(state + 0.5 * h * k2)
        k4 = f(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


# -- integrate -------------------------------------------------------------------------------------

@given(pose_coordinate, pose_coordinate, any_yaw, speed, speed, st.one_of(turn, st.sampled_from(
    [0.0, 1e-12, -1e-12])), step)
def test_integrate_matches_fine_rk4_of_the_unicycle_ode(x: float, y: float, th: float, vf: float,
                                                        vl: float, w: float, dt: float) -> None:
    pose = np.array([x, y, th])
    body = np.array([vf, vl, w])
    expected = unicycle_rk4(pose, body, dt)
    assert_close(integrate(pose, body, dt), expected, atol=1e-9, angular=ANGULAR)


@given(any_yaw, speed, speed, step)
def test_integrate_without_turning_is_a_straight_line(th: float, vf: float, vl: float, dt: float) -> None:
    start = np.array([1.0, -2.0, th])
    for w, atol in ((0.0, 1e-12), (1e-12, 1e-11)):    # ω = 1e-12 bends the path by ~|v| ω dt²/2
        out = integrate(start, np.array([vf, vl, w]), dt)
        # Straight line along the body axes rotated by θ (closed form).
        expected = np.array([1.0 + dt * (vf * math.cos(th) - vl * math.sin(th)),
                             -2.0 + dt * (vf * math.sin(th) + vl * math.cos(th)),
                             th + w * dt])
        assert_close(out, expected, atol=atol, angular=ANGULAR)


@pytest.mark.parametrize(("v", "radius"), [(0.5, 1.0), (-0.3, 2.0), (1.2, 0.25)])
def test_full_circle_returns_to_start_and_half_circle_is_a_diameter_away(v: float, radius: float) -> None:
    start = np.array([0.7, -1.3, 0.4])
    w = v / radius
    period = 2 * math.pi / abs(w)
    assert_close(integrate(start, np.array([v, 0.0, w]), period), start, atol=1e-12, angular=ANGULAR)
    # Half a circle: the centre of curvature is v/ω = ρ to the robot's left, so it ends 2ρ to the left,
    # heading reversed.
    half = integrate(start, np.array([v, 0.0, w]), period / 2)
    left = np.array([-math.sin(0.4), math.cos(0.4)])
    assert_close(half[:2], start[:2] + 2 * radius * left, atol=1e-12)
    assert_close(half[2], 0.4 + math.pi, atol=1e-12, angular=True)


@given(any_yaw, turn, step)
def test_integrate_wraps_yaw_into_half_open_interval(th: float, w: float, dt: float) -> None:
    out = integrate(np.array([0.0, 0.0, th]), np.array([0.1, 0.0, w]), dt)
    assert -math.pi <= out[2] < math.pi
    assert_close(out[2], th + w * dt, atol=1e-9, angular=True)


def test_integrate_broadcasts_over_batch_and_robots() -> None:
    rng = np.random.default_rng(11)
    poses = rng.uniform(-3, 3, (4, 3, 3))
    body = np.concatenate([rng.uniform(-1, 1, (4, 3, 2)), rng.uniform(-4, 4, (4, 3, 1))], axis=-1)
    body[0, 0, 2] = 0.0
    out = integrate(poses, body, 0.4)
    assert out.shape == (4, 3, 3)
    assert_close(out, unicycle_rk4(poses, body, 0.4), atol=1e-9,
                 angular=np.broadcast_to(ANGULAR, (4, 3, 3)))


# -- limit_commands --------------------------------------------------------------------------------

UNLIMITED_ACCELERATION = RobotParams(model="holonomic", max_speed=1.0, max_turn_rate=2.0,
                                     max_acceleration=1e9, max_angular_acceleration=1e9)


def test_speed_limit_keeps_direction_and_clips_turn_rate() -> None:
    out = limit_commands(np.array([3.0, -4.0, 5.0]), np.zeros(3), UNLIMITED_ACCELERATION, 0.1)
    assert_close(out, [0.6, -0.8, 2.0], atol=1e-15)
    out = limit_commands(np.array([0.0, 0.0, -7.0]), np.zeros(3), UNLIMITED_ACCELERATION, 0.1)
    assert_close(out, [0.0, 0.0, -2.0], atol=1e-15)


def test_acceleration_limits_linear_as_a_vector_and_angular() -> None:
    params = RobotParams(model="holonomic", max_speed=10.0, max_turn_rate=10.0, max_acceleration=0.5,
                         max_angular_acceleration=2.0)
    previous = np.array([0.2, 0.1, 0.3])
    out = limit_commands(np.array([1.4, 1.7, -3.0]), previous, params, 0.2)
    # Change (1.2, 1.6) has length 2 > 0.5·0.2 = 0.1: scaled to length 0.1 along (0.6, 0.8).
    # ω may change by at most 2·0.2 = 0.4 from 0.3.
    assert_close(out, [0.2 + 0.06, 0.1 + 0.08, 0.3 - 0.4], atol=1e-15)


def test_speed_limit_applies_before_the_acceleration_limit() -> None:
    params = RobotParams(model="holonomic", max_speed=1.0, max_acceleration=2.0)
    # Command (3, 0) is first cut to (1, 0); the change from (0.9, 0) is then 0.1 < 2·0.1.
    out = limit_commands(np.array([3.0, 0.0, 0.0]), np.array([0.9, 0.0, 0.0]), params, 0.1)
    assert_close(out, [1.0, 0.0, 0.0], atol=1e-15)


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1))
def test_a_command_within_limits_passes_unchanged(a: float, b: float, w: float, da: float, db: float,
                                                   dw: float) -> None:
    params = RobotParams(model="holonomic", max_speed=2.0, max_turn_rate=2.0, max_acceleration=20.0,
                         max_angular_acceleration=20.0)
    previous = np.array([a, b, w])
    # |previous| ≤ √2 and |Δ| ≤ 0.1: every limit has slack (speed 2, |ω| 2, accelerations 20·0.1).
    command = previous + 0.1 * np.array([da, db, dw]) / math.sqrt(2)
    out = limit_commands(command, previous, params, 0.1)
    assert_close(out, command, atol=1e-15)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-10, 10), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1), st.floats(0.01, 0.5))
def test_limited_commands_respect_every_limit(a: float, b: float, w: float, pa: float, pb: float,
                                              pw: float, dt: float) -> None:
    params = RobotParams(model="holonomic", max_speed=1.5, max_turn_rate=3.0, max_acceleration=0.8,
                         max_angular_acceleration=4.0)
    previous = np.array([pa, pb, pw])
    out = limit_commands(np.array([a, b, w]), previous, params, dt)
    assert math.hypot(out[0], out[1]) <= 1.5 + 1e-12
    assert abs(out[2]) <= 3.0 + 1e-12
    assert math.hypot(out[0] - pa, out[1] - pb) <= 0.8 * dt + 1e-12
    assert abs(out[2] - pw) <= 4.0 * dt + 1e-12


def test_limit_commands_broadcasts_and_does_not_modify_its_input() -> None:
    command = np.array([[[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    keep = command.copy()
    out = limit_commands(command, np.zeros((1, 2, 3)), RobotParams(), 1.0)
    np.testing.assert_array_equal(command, keep)
    assert_close(out, [[[0.3, 0.0, 0.0], [0.0, 0.0, 0.0]]], atol=1e-15)


# -- heading_control -------------------------------------------------------------------------------

DIFF = RobotParams(heading_gain=2.0)
FORWARD_ONLY = RobotParams(heading_gain=2.0, allow_reverse=False)
HOLONOMIC = RobotParams(model="holonomic")


@given(any_yaw, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3, 3), st.booleans())
def test_differential_drive_projection_and_turn_toward_the_desired_direction(
        th: float, vx: float, vy: float, thdot: float, reverse: bool) -> None:
    params = DIFF if reverse else FORWARD_ONLY
    speed_ = math.hypot(vx, vy)
    assume(speed_ > 1e-3)
    h = np.array([math.cos(th), math.sin(th)])
    d = np.array([vx, vy]) / speed_
    cross, dot = h[0] * d[1] - h[1] * d[0], float(h @ d)
    assume(abs(cross) > 1e-6 and abs(dot) > 1e-6)      # away from the exact ties
    out = heading_control(np.array([[0.3, -0.2, th]]), np.array([[vx, vy, thdot]]), params)[0]
    assert out[1] == 0.0                                 # never a lateral velocity
    projection = vx * math.cos(th) + vy * math.sin(th)
    if reverse and dot < 0:
        # Faces ψ + π: turn the rear toward the desired direction and back up.
        assert out[0] == pytest.approx(projection, abs=1e-12)
        assert out[0] < 0
        assert math.copysign(1.0, out[2]) == -math.copysign(1.0, cross)
        assert abs(out[2]) == pytest.approx(2.0 * math.atan2(abs(cross), -dot), abs=1e-9)
    else:
        assert out[0] == pytest.approx(max(projection, 0.0) if not reverse else projection, abs=1e-12)
        assert math.copysign(1.0, out[2]) == math.copysign(1.0, cross)
        assert abs(out[2]) == pytest.approx(2.0 * math.atan2(abs(cross), dot), abs=1e-9)
    if not reverse:
        assert out[0] >= 0.0


def test_heading_control_known_values() -> None:
    # Facing +x, asked to go +y at 0.5 m/s: no forward speed yet, turn left at k·π/2.
    out = heading_control(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.5, 0.0]]), DIFF)
    assert_close(out, [[0.0, 0.0, 2.0 * math.pi / 2]], atol=1e-12)
    # Facing +x, asked to go at 135° (behind-left): with reverse, back up and turn right by 45°.
    v = 0.4 * np.array([math.cos(3 * math.pi / 4), math.sin(3 * math.pi / 4), 0.0])
    out = heading_control(np.array([[0.0, 0.0, 0.0]]), v[None], DIFF)
    assert_close(out, [[-0.4 / math.sqrt(2), 0.0, -2.0 * math.pi / 4]], atol=1e-12)
    # Forward only: stand (v = 0) and turn left by 135°.
    out = heading_control(np.array([[0.0, 0.0, 0.0]]), v[None], FORWARD_ONLY)
    assert_close(out, [[0.0, 0.0, 2.0 * 3 * math.pi / 4]], atol=1e-12)


@given(any_yaw, st.floats(-3, 3), st.booleans())
def test_zero_desired_velocity_gives_zero_command(th: float, thdot: float, reverse: bool) -> None:
    params = DIFF if reverse else FORWARD_ONLY
    out = heading_control(np.array([[1.0, 2.0, th]]), np.array([[0.0, 0.0, thdot]]), params)
    np.testing.assert_array_equal(out, np.zeros((1, 3)))


@given(any_yaw, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3, 3))
def test_holonomic_command_is_the_world_velocity_in_the_body_frame(th: float, vx: float, vy: float,
                                                                   thdot: float) -> None:
    out = heading_control(np.array([[0.0, 0.0, th]]), np.array([[vx, vy, thdot]]), HOLONOMIC)[0]
    c, s = math.cos(th), math.sin(th)
    world = np.array([c * out[0] - s * out[1], s * out[0] + c * out[1], out[2]])   # rotate back
    assert_close(world, [vx, vy, thdot], atol=1e-12)


def test_heading_control_broadcasts_over_batch_and_robots() -> None:
    poses = np.zeros((2, 3, 3))
    poses[1, :, 2] = math.pi / 2                        # episode 1 faces +y
    velocity = np.zeros((2, 3, 3))
    velocity[..., 1] = 0.3                               # everyone asked to go +y
    out = heading_control(poses, velocity, DIFF)
    assert out.shape == (2, 3, 3)
    assert_close(out[0], np.tile([0.0, 0.0, math.pi], (3, 1)), atol=1e-12)
    assert_close(out[1], np.tile([0.3, 0.0, 0.0], (3, 1)), atol=1e-12)


# -- RobotParams -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["max_speed", "max_turn_rate", "max_acceleration",
                                  "max_angular_acceleration", "heading_gain"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_robot_params_reject_non_positive_limits(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        RobotParams(**{name: value})  # type: ignore[arg-type]


def test_robot_params_reject_unknown_model() -> None:
    with pytest.raises(ValueError, match="differential_drive, holonomic"):
        RobotParams(model="omnidirectional")  # type: ignore[arg-type]
