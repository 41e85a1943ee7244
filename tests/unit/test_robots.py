"""Robot models (paper Sec. II-C): exact integration of a constant body twist, the speed and acceleration
limits, the inner heading loop, and RobotParams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.parameters import ParameterError
from clusterspace.robots import (
    SWEEP,
    Limits,
    RobotParams,
    heading_loop,
    integrate,
    limit_commands,
    limit_speed,
)
from helpers import assert_close, robot_angular

Array = NDArray[np.float64]
ANGULAR = robot_angular(1)

speed = st.floats(-2.0, 2.0)
turn = st.floats(-6.0, 6.0)
pose_coordinate = st.floats(-10.0, 10.0)
any_yaw = st.floats(-4 * math.pi, 4 * math.pi)
step = st.floats(0.0, 1.5)


def moved(pose: Array, body: Array, dt: float) -> Array:
    """``integrate`` on copies of ``pose (n, 3)`` (the kernel works in place)."""
    out = np.ascontiguousarray(pose, dtype=np.float64).copy()
    integrate(out, np.ascontiguousarray(body, dtype=np.float64), dt)
    return out


def arc(pose: Array, body: Array, dt: float) -> Array:
    """The closed form of a constant twist ``(vf, vl, ω)``, ω ≠ 0, for one robot: the world velocity
    R(θ(t)) (vf, vl) integrated with θ(t) = θ0 + ω t (yaw unwrapped)."""
    x, y, th0 = pose
    vf, vl, w = body
    th1 = th0 + w * dt
    ds, dc = math.sin(th1) - math.sin(th0), math.cos(th1) - math.cos(th0)
    return np.array([x + (vf * ds + vl * dc) / w, y + (-vf * dc + vl * ds) / w, th1])


def unicycle_rk4(pose: Array, body: Array, dt: float, steps: int = 200) -> Array:
    """Classical RK4 of ẋ = v cosθ − v_lat sinθ, ẏ = v sinθ + v_lat cosθ, θ̇ = ω (unwrapped yaw), rows
    ``(n, 3)``."""
    vf, vl, w = body[:, 0], body[:, 1], body[:, 2]

    def f(state: Array) -> Array:
        th = state[:, 2]
        return np.stack([vf * np.cos(th) - vl * np.sin(th), vf * np.sin(th) + vl * np.cos(th), w], axis=-1)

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

@given(pose_coordinate, pose_coordinate, any_yaw, speed, speed,
       st.one_of(st.floats(-6.0, -1e-2), st.floats(1e-2, 6.0)), step)
def test_integrate_is_the_closed_form_arc_of_a_constant_twist(x: float, y: float, th: float, vf: float,
                                                               vl: float, w: float, dt: float) -> None:
    pose, body = np.array([x, y, th]), np.array([vf, vl, w])
    assert_close(moved(pose[None], body[None], dt)[0], arc(pose, body, dt), atol=1e-11, angular=ANGULAR)


@given(pose_coordinate, pose_coordinate, any_yaw, speed, speed,
       st.one_of(turn, st.sampled_from([0.0, 1e-12, -1e-12])), step)
def test_integrate_matches_fine_rk4_of_the_unicycle_ode(x: float, y: float, th: float, vf: float,
                                                        vl: float, w: float, dt: float) -> None:
    pose, body = np.array([[x, y, th]]), np.array([[vf, vl, w]])
    assert_close(moved(pose, body, dt), unicycle_rk4(pose, body, dt), atol=1e-9,
                 angular=ANGULAR[None])


@given(pose_coordinate, pose_coordinate, any_yaw, speed, speed, turn, step)
def test_two_half_steps_are_one_step(x: float, y: float, th: float, vf: float, vl: float, w: float,
                                     dt: float) -> None:
    # Exact for a constant twist: the flow property φ(dt/2) ∘ φ(dt/2) = φ(dt), which no truncated
    # integrator (Euler, RK4 at a finite step) has.
    pose, body = np.array([[x, y, th]]), np.array([[vf, vl, w]])
    assert_close(moved(moved(pose, body, dt / 2), body, dt / 2), moved(pose, body, dt), atol=1e-12,
                 angular=ANGULAR[None])


@given(any_yaw, speed, speed, step)
def test_integrate_without_turning_is_a_straight_line(th: float, vf: float, vl: float, dt: float) -> None:
    start = np.array([[1.0, -2.0, th]])
    for w, atol in ((0.0, 1e-12), (1e-12, 1e-11)):    # ω = 1e-12 bends the path by ~|v| ω dt²/2
        # Straight line along the body axes rotated by θ (closed form).
        expected = np.array([[1.0 + dt * (vf * math.cos(th) - vl * math.sin(th)),
                              -2.0 + dt * (vf * math.sin(th) + vl * math.cos(th)), th + w * dt]])
        assert_close(moved(start, np.array([[vf, vl, w]]), dt), expected, atol=atol, angular=ANGULAR[None])


@pytest.mark.parametrize(("v", "radius"), [(0.5, 1.0), (-0.3, 2.0), (1.2, 0.25)])
def test_full_circle_returns_to_start_and_half_circle_is_a_diameter_away(v: float, radius: float) -> None:
    start = np.array([[0.7, -1.3, 0.4]])
    body = np.array([[v, 0.0, v / radius]])
    period = 2 * math.pi / abs(v / radius)
    assert_close(moved(start, body, period), start, atol=1e-12, angular=ANGULAR[None])
    # Half a circle: the centre of curvature is v/ω = ρ to the robot's left, so it ends 2ρ to the left,
    # heading reversed.
    half = moved(start, body, period / 2)[0]
    left = np.array([-math.sin(0.4), math.cos(0.4)])
    assert_close(half[:2], start[0, :2] + 2 * radius * left, atol=1e-12)
    assert_close(half[2], 0.4 + math.pi, atol=1e-12, angular=True)


@given(any_yaw, turn, step)
def test_integrate_wraps_yaw_into_half_open_interval(th: float, w: float, dt: float) -> None:
    out = moved(np.array([[0.0, 0.0, th]]), np.array([[0.1, 0.0, w]]), dt)
    assert -math.pi <= out[0, 2] < math.pi
    assert_close(out[0, 2], th + w * dt, atol=1e-9, angular=True)


def test_integrate_moves_every_robot_of_an_episode_independently() -> None:
    rng = np.random.default_rng(11)
    poses = rng.uniform(-3, 3, (5, 3))
    body = np.concatenate([rng.uniform(-1, 1, (5, 2)), rng.uniform(-4, 4, (5, 1))], axis=-1)
    body[0, 2] = 0.0
    out = moved(poses, body, 0.4)
    assert_close(out, unicycle_rk4(poses, body, 0.4), atol=1e-9, angular=robot_angular(5).reshape(5, 3))
    for i in range(5):                                   # the same as one robot at a time
        np.testing.assert_array_equal(out[i], moved(poses[i:i + 1], body[i:i + 1], 0.4)[0])


# -- limit_speed, limit_commands -------------------------------------------------------------------

# Beyond RobotParams' ranges (the kernels' view of the limits), to test the speed limits alone.
UNLIMITED_ACCELERATION = RobotParams(model="holonomic", max_speed=1.0, max_turn_rate=2.0).limits()._replace(
    max_acceleration=1e9, max_angular_acceleration=1e9)


def limited(command: Array, previous: Array, limits: Limits, dt: float) -> Array:
    """``limit_commands`` on a copy of ``previous (n, 3)``, the velocities now."""
    velocity = np.ascontiguousarray(previous, dtype=np.float64).copy()
    limit_commands(np.ascontiguousarray(command, dtype=np.float64), velocity, limits, dt)
    return velocity


def test_limit_speed_keeps_the_direction_and_clips_the_turn_rate() -> None:
    assert_close(limit_speed(3.0, -4.0, 5.0, UNLIMITED_ACCELERATION), [0.6, -0.8, 2.0], atol=1e-15)
    assert_close(limit_speed(0.0, 0.0, -7.0, UNLIMITED_ACCELERATION), [0.0, 0.0, -2.0], atol=0.0)
    assert limit_speed(0.3, 0.4, 1.0, UNLIMITED_ACCELERATION) == (0.3, 0.4, 1.0)


def test_speed_limit_keeps_direction_and_clips_turn_rate() -> None:
    command = np.array([[3.0, -4.0, 5.0], [0.0, 0.0, -7.0]])
    out = limited(command, np.zeros((2, 3)), UNLIMITED_ACCELERATION, 0.1)
    assert_close(out, [[0.6, -0.8, 2.0], [0.0, 0.0, -2.0]], atol=1e-15)


def test_acceleration_limits_linear_as_a_vector_and_angular() -> None:
    limits = RobotParams(model="holonomic", max_speed=10.0, max_turn_rate=10.0, max_acceleration=0.5,
                         max_angular_acceleration=2.0).limits()
    out = limited(np.array([[1.4, 1.7, -3.0]]), np.array([[0.2, 0.1, 0.3]]), limits, 0.2)
    # Change (1.2, 1.6) has length 2 > 0.5·0.2 = 0.1: scaled to length 0.1 along (0.6, 0.8).
    # ω may change by at most 2·0.2 = 0.4 from 0.3.
    assert_close(out, [[0.2 + 0.06, 0.1 + 0.08, 0.3 - 0.4]], atol=1e-15)


def test_speed_limit_applies_before_the_acceleration_limit() -> None:
    limits = RobotParams(model="holonomic", max_speed=1.0, max_acceleration=2.0).limits()
    # Command (3, 0) is first cut to (1, 0); the change from (0.9, 0) is then 0.1 < 2·0.1.
    out = limited(np.array([[3.0, 0.0, 0.0]]), np.array([[0.9, 0.0, 0.0]]), limits, 0.1)
    assert_close(out, [[1.0, 0.0, 0.0]], atol=1e-15)


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1))
def test_a_command_within_limits_passes_unchanged(a: float, b: float, w: float, da: float, db: float,
                                                   dw: float) -> None:
    limits = RobotParams(model="holonomic", max_speed=2.0, max_turn_rate=2.0, max_acceleration=20.0,
                         max_angular_acceleration=20.0).limits()
    previous = np.array([[a, b, w]])
    # |previous| ≤ √2 and |Δ| ≤ 0.1: every limit has slack (speed 2, |ω| 2, accelerations 20·0.1).
    command = previous + 0.1 * np.array([[da, db, dw]]) / math.sqrt(2)
    assert_close(limited(command, previous, limits, 0.1), command, atol=1e-15)


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-10, 10), st.floats(-1, 1),
                          st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=4),
       st.floats(0.01, 0.5), st.booleans())
def test_limited_commands_respect_every_limit(rows: list[tuple[float, ...]], dt: float,
                                              holonomic: bool) -> None:
    limits = RobotParams(model="holonomic" if holonomic else "differential_drive", max_speed=1.5,
                         max_turn_rate=3.0, max_acceleration=0.8, max_angular_acceleration=4.0).limits()
    data = np.array(rows)
    command, previous = np.ascontiguousarray(data[:, :3]), np.ascontiguousarray(data[:, 3:])
    keep = command.copy()
    out = limited(command, previous, limits, dt)
    np.testing.assert_array_equal(command, keep)        # the command is read, not written
    # Every limit, with one rounding of slack. A velocity that starts above the speed limit (|previous|
    # up to √2 < 1.5 here) is never pushed above it.
    assert np.all(np.hypot(out[:, 0], out[:, 1]) <= 1.5 * (1 + 1e-12))
    assert np.all(np.abs(out[:, 2]) <= 3.0 + 1e-12)
    assert np.all(np.hypot(out[:, 0] - previous[:, 0], out[:, 1] - previous[:, 1]) <= 0.8 * dt * (1 + 1e-12))
    assert np.all(np.abs(out[:, 2] - previous[:, 2]) <= 4.0 * dt * (1 + 1e-12))
    # ... and it moves all the way to the (speed-limited) command when the acceleration allows.
    for i in range(len(rows)):
        target = np.array(limit_speed(command[i, 0], command[i, 1], command[i, 2], limits))
        if math.hypot(*(target[:2] - previous[i, :2])) <= 0.8 * dt:
            assert_close(out[i, :2], target[:2], atol=1e-12)


def test_limit_commands_ramps_up_to_the_speed_limit_at_the_acceleration_limit() -> None:
    limits = RobotParams().limits()                      # 1.2 m/s, 0.3 m/s²
    velocity = np.zeros((1, 3))
    for k in range(1, 60):
        limit_commands(np.array([[2.0, 0.0, 0.0]]), velocity, limits, 0.1)
        assert velocity[0, 0] == pytest.approx(min(0.03 * k, 1.2), abs=1e-12)


# -- heading_loop ----------------------------------------------------------------------------------

DIFF = RobotParams(heading_gain=2.0).limits()
FORWARD_ONLY = RobotParams(heading_gain=2.0, allow_reverse=False).limits()
HOLONOMIC = RobotParams(model="holonomic").limits()


@given(any_yaw, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3, 3), st.booleans())
def test_differential_drive_projection_and_turn_toward_the_desired_direction(
        th: float, vx: float, vy: float, thdot: float, reverse: bool) -> None:
    limits = DIFF if reverse else FORWARD_ONLY
    size = math.hypot(vx, vy)
    assume(size > 1e-3)
    h = np.array([math.cos(th), math.sin(th)])
    d = np.array([vx, vy]) / size
    cross, dot = h[0] * d[1] - h[1] * d[0], float(h @ d)
    assume(abs(cross) > 1e-6 and abs(dot) > 1e-6)      # away from the exact ties
    v, lateral, omega = heading_loop(th, vx, vy, thdot, limits)
    assert lateral == 0.0                                # never a lateral velocity
    projection = vx * math.cos(th) + vy * math.sin(th)
    if reverse and dot < 0:
        # Faces ψ + π: turn the rear toward the desired direction and back up.
        assert v == pytest.approx(projection, abs=1e-12)
        assert v < 0
        assert math.copysign(1.0, omega) == -math.copysign(1.0, cross)
        assert abs(omega) == pytest.approx(2.0 * math.atan2(abs(cross), -dot), abs=1e-9)
        assert abs(omega) <= 2.0 * math.pi / 2 + 1e-12      # never more than a quarter turn of error
    else:
        assert v == pytest.approx(max(projection, 0.0) if not reverse else projection, abs=1e-12)
        assert math.copysign(1.0, omega) == math.copysign(1.0, cross)
        assert abs(omega) == pytest.approx(2.0 * math.atan2(abs(cross), dot), abs=1e-9)
    if not reverse:
        assert v >= 0.0


def test_heading_loop_known_values() -> None:
    # Facing +x, asked to go +y at 0.5 m/s: no forward speed yet, turn left at k·π/2.
    assert_close(heading_loop(0.0, 0.0, 0.5, 0.0, DIFF), [0.0, 0.0, 2.0 * math.pi / 2], atol=1e-12)
    # Facing +x, asked to go at 135° (behind-left): with reverse, back up and turn right by 45°.
    vx, vy = 0.4 * math.cos(3 * math.pi / 4), 0.4 * math.sin(3 * math.pi / 4)
    assert_close(heading_loop(0.0, vx, vy, 0.0, DIFF), [-0.4 / math.sqrt(2), 0.0, -2.0 * math.pi / 4],
                 atol=1e-12)
    # Forward only: stand (v = 0) and turn left by 135°.
    assert_close(heading_loop(0.0, vx, vy, 0.0, FORWARD_ONLY), [0.0, 0.0, 2.0 * 3 * math.pi / 4], atol=1e-12)
    # Facing +y, asked to go +y: drive, no turn.
    assert_close(heading_loop(math.pi / 2, 0.0, 0.3, 0.0, DIFF), [0.3, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("behind", [math.pi / 2 + 0.1, math.pi - 0.01, -math.pi / 2 - 0.1])
def test_reverse_is_chosen_exactly_when_it_needs_the_smaller_turn(behind: float) -> None:
    # Asked to go at an angle ``behind`` from the heading, beyond a quarter turn: with reverse the robot
    # backs up turning by π - |behind| the other way; forward only, it turns the long way and stands.
    vx, vy = math.cos(behind), math.sin(behind)
    v, _, omega = heading_loop(0.0, vx, vy, 0.0, DIFF)
    assert v < 0.0
    assert omega == pytest.approx(-2.0 * math.copysign(math.pi - abs(behind), behind), abs=1e-12)
    v, _, omega = heading_loop(0.0, vx, vy, 0.0, FORWARD_ONLY)
    assert v == 0.0
    assert omega == pytest.approx(2.0 * behind, abs=1e-12)
    # Just inside a quarter turn, forward wins either way.
    inside = math.copysign(math.pi / 2 - 0.1, behind)
    for limits in (DIFF, FORWARD_ONLY):
        v, _, omega = heading_loop(0.0, math.cos(inside), math.sin(inside), 0.0, limits)
        assert v > 0.0
        assert omega == pytest.approx(2.0 * inside, abs=1e-12)


@given(any_yaw, st.floats(-math.pi, math.pi), st.booleans(), st.sampled_from([1.0, -1.0]))
def test_a_kept_turning_way_is_the_way_every_large_turn_goes(th: float, bearing: float, reverse: bool,
                                                             turn: float) -> None:
    # turn = ±1: a turn of more than SWEEP goes that way (the long way round if need be) toward ψ or, with
    # reverse, ψ + π; the projection is the same; smaller corrections go the shorter way as without it.
    limits = DIFF if reverse else FORWARD_ONLY
    vx, vy = 0.3 * math.cos(th + bearing), 0.3 * math.sin(th + bearing)
    free = heading_loop(th, vx, vy, 0.0, limits)
    v, lateral, omega = heading_loop(th, vx, vy, 0.0, limits, turn)
    assert (v, lateral) == (free[0], free[1])
    error = omega / 2.0                                 # heading_gain 2
    if abs(free[2]) / 2.0 <= SWEEP or free[2] * turn >= 0.0:
        assert omega == free[2]
        return
    assert error * turn > 0.0
    assert abs(error) <= (math.pi if reverse else 2.0 * math.pi)
    ends = math.cos(th + error - (th + bearing))        # facing ψ (1) or ψ + π (-1)
    assert ends == pytest.approx(1.0, abs=1e-9) or (reverse and ends == pytest.approx(-1.0, abs=1e-9))


def test_a_kept_turning_way_known_values() -> None:
    # Facing +x, asked to go at -100°: forward only, the shorter turn is 100° clockwise; kept
    # counterclockwise it is 260° the other way. With reverse, facing ψ + π = 80° counterclockwise.
    vx, vy = math.cos(math.radians(-100)), math.sin(math.radians(-100))
    assert heading_loop(0.0, vx, vy, 0.0, FORWARD_ONLY, 1.0)[2] == pytest.approx(2.0 * math.radians(260))
    assert heading_loop(0.0, vx, vy, 0.0, FORWARD_ONLY, -1.0)[2] == pytest.approx(2.0 * math.radians(-100))
    assert heading_loop(0.0, vx, vy, 0.0, DIFF, 1.0)[2] == pytest.approx(2.0 * math.radians(80))
    assert heading_loop(0.0, vx, vy, 0.0, DIFF, -1.0)[2] == pytest.approx(2.0 * math.radians(-100))
    # A correction of 30° the other way goes the shorter way.
    vx, vy = math.cos(math.radians(-30)), math.sin(math.radians(-30))
    assert heading_loop(0.0, vx, vy, 0.0, DIFF, 1.0)[2] == pytest.approx(2.0 * math.radians(-30))


@given(any_yaw, st.floats(-3, 3), st.booleans())
def test_zero_desired_velocity_gives_zero_command(th: float, thdot: float, reverse: bool) -> None:
    assert heading_loop(th, 0.0, 0.0, thdot, DIFF if reverse else FORWARD_ONLY) == (0.0, 0.0, 0.0)


@given(any_yaw, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3, 3))
def test_holonomic_command_is_the_world_velocity_in_the_body_frame(th: float, vx: float, vy: float,
                                                                   thdot: float) -> None:
    v, lateral, omega = heading_loop(th, vx, vy, thdot, HOLONOMIC)
    c, s = math.cos(th), math.sin(th)
    back = [c * v - s * lateral, s * v + c * lateral, omega]          # rotated back to the world
    assert_close(back, [vx, vy, thdot], atol=1e-12)


# -- RobotParams -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["max_speed", "max_turn_rate", "max_acceleration",
                                  "max_angular_acceleration", "heading_gain"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_robot_params_reject_non_positive_limits(name: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"^{name}: expected a positive") as info:
        RobotParams(**{name: value})  # type: ignore[arg-type]
    assert info.value.field == name
    assert info.value.value is value


def test_robot_params_reject_unknown_model_and_non_flag_reverse() -> None:
    with pytest.raises(ParameterError, match="differential_drive, holonomic") as info:
        RobotParams(model="omnidirectional")  # type: ignore[arg-type]
    assert info.value.field == "model"
    with pytest.raises(ParameterError, match="allow_reverse: expected true or false"):
        RobotParams(allow_reverse=1)  # type: ignore[arg-type]


def test_limits_are_what_the_kernels_read() -> None:
    params = RobotParams(model="holonomic", max_speed=0.5, max_turn_rate=2.0, max_acceleration=0.4,
                         max_angular_acceleration=3.0, heading_gain=1.5, allow_reverse=False)
    assert params.limits() == Limits(0.5, 2.0, 0.4, 3.0, 1.5, True, False)
    default = RobotParams()
    assert default.limits().holonomic is False
    assert default.limits().max_speed == 1.2
    assert default.limits().max_turn_rate == pytest.approx(math.radians(300.0), rel=1e-15)
    assert default.limits().max_angular_acceleration == pytest.approx(math.radians(100.0), rel=1e-15)
