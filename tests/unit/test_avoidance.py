"""Potential-field avoidance (paper Sec. III-B, eqs. 27-30): the field, its gradient and the sign
correction, the capped push, the controller's field stage and the local-minimum (stall) detector."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.avoidance import (
    AvoidanceParams,
    FieldModel,
    ObstacleField,
    avoidance_velocities,
    ellipsoidal_distance,
    field_rows,
    fields,
    potential,
    push,
    stall,
)
from clusterspace.parameters import ParameterError
from helpers import assert_close, central_difference
from helpers import ellipse_point as point_at

Array = NDArray[np.float64]

scale = st.floats(0.5, 2.0)
bearing = st.floats(-math.pi, math.pi)
coordinate = st.floats(-5.0, 5.0)
UNCAPPED = 1e12


def gradient(p: Array, center: Array, R: float, r: float, nu: float, xi: float, h: float) -> Array:
    """∇V of eq. 28 ∘ eq. 27 at ``p`` by central differences (step ``h``)."""
    def V(q: Array) -> Array:
        d = ellipsoidal_distance(q[0], q[1], center[0], center[1], nu, xi)
        return np.array([float(potential(d, R, r))])

    out: Array = central_difference(V, p, [False], h)[0]
    return out


def push_at(p: Array, center: Array, field: ObstacleField, gain: tuple[float, float], vmax: float) -> Array:
    return np.array(push(float(p[0]), float(p[1]), float(center[0]), float(center[1]), field.detection,
                         field.avoidance, field.nu, field.xi, gain[0], gain[1], vmax))


# -- eqs. 27-28 ------------------------------------------------------------------------------------

def test_ellipsoidal_distance_closed_form_and_broadcasting() -> None:
    # ((4 − 1)/2)² + ((−1 − 3)/0.5)² = 2.25 + 64
    d = float(ellipsoidal_distance(4.0, -1.0, 1.0, 3.0, 2.0, 0.5))
    assert d == pytest.approx(math.sqrt(66.25), rel=1e-15)
    # ν = ξ = 1 is the Euclidean distance; a ufunc over robots.
    d = ellipsoidal_distance(np.array([3.0, 0.0]), np.array([4.0, -2.0]), 0.0, 0.0, 1.0, 1.0)
    assert_close(d, [5.0, 2.0], atol=1e-15)
    # ν ≠ ξ: the x axis is stretched by ν, the y axis by ξ.
    assert_close(ellipsoidal_distance(np.array([3.0, 0.0]), np.array([0.0, 3.0]), 0.0, 0.0, 3.0, 1.5),
                 [1.0, 2.0], atol=1e-15)


@given(st.floats(0.0, 10.0), st.floats(0.1, 1.0), st.floats(1.05, 3.0))
def test_potential_is_eq_28(d: float, r: float, factor: float) -> None:
    R = r * factor
    value = float(potential(d, R, r))
    if d <= r:
        assert value == math.inf
    elif d >= R:
        assert value == 0.0
    else:
        assert value == pytest.approx(((d * d - R * R) / (d * d - r * r)) ** 2, rel=1e-12)
        assert value > 0.0


def test_potential_known_values_and_boundaries() -> None:
    V = potential(np.array([0.0, 0.5, 0.3, 1.0, 2.0, 1.5]), 1.0, 0.5)
    assert V.tolist() == [math.inf, math.inf, math.inf, 0.0, 0.0, 0.0]
    # At d = 0.75: ((0.5625 − 1)/(0.5625 − 0.25))² = (−0.4375/0.3125)² = 1.96.
    assert float(potential(0.75, 1.0, 0.5)) == pytest.approx(1.96, rel=1e-14)


@given(st.floats(0.1, 1.0), st.floats(1.2, 3.0), st.floats(0.01, 0.99), st.floats(0.01, 0.99))
def test_potential_falls_with_distance_between_r_and_R(r: float, factor: float, a: float, b: float) -> None:
    R = r * factor
    near, far = sorted((r + a * (R - r), r + b * (R - r)))
    if near < far:
        assert float(potential(near, R, r)) > float(potential(far, R, r))


# -- push: eqs. 29-30, the gradient and the sign correction ----------------------------------------

@given(st.floats(0.2, 1.0), st.floats(1.2, 3.0), st.floats(0.02, 0.98), bearing, scale, scale, coordinate,
       coordinate, st.floats(0.01, 2.0), st.floats(0.01, 2.0))
def test_push_is_minus_the_gain_times_the_finite_difference_gradient(
        r: float, factor: float, where: float, angle: float, nu: float, xi: float, cx: float, cy: float,
        kx: float, ky: float) -> None:
    R = r * factor
    field = ObstacleField(detection=R, avoidance=r, nu=nu, xi=xi)
    center = np.array([cx, cy])
    p = point_at(r + where * (R - r), angle, (cx, cy), nu, xi)     # strictly between r and R
    fd = gradient(p, center, R, r, nu, xi, 1e-6 * r)
    expected = -np.array([kx, ky]) * fd
    # Uncapped (a huge top speed): -(k_ax ∂V/∂x, k_ay ∂V/∂y) itself.
    assert_close(push_at(p, center, field, (kx, ky), UNCAPPED), expected,
                 atol=1e-5 * max(1.0, float(np.max(np.abs(expected)))), rtol=1e-4)


@given(st.floats(0.001, 0.999), bearing, scale, scale, st.floats(0.1, 2.0), st.floats(0.01, 2.0),
       st.floats(0.01, 2.0))
def test_push_is_the_uncapped_push_capped_keeping_its_direction(
        where: float, angle: float, nu: float, xi: float, vmax: float, kx: float, ky: float) -> None:
    field = ObstacleField(detection=1.2, avoidance=0.5, nu=nu, xi=xi)
    center = np.array([-1.0, 0.5])
    p = point_at(0.5 + where * 0.7, angle, (-1.0, 0.5), nu, xi)
    uncapped = push_at(p, center, field, (kx, ky), UNCAPPED)
    capped = push_at(p, center, field, (kx, ky), vmax)
    size = math.hypot(*uncapped)
    assert math.hypot(*capped) == pytest.approx(min(size, vmax), rel=1e-12)
    assert abs(capped[0] * uncapped[1] - capped[1] * uncapped[0]) <= 1e-12 * vmax * size   # parallel
    assert float(capped @ uncapped) > 0.0                                                  # same way


@given(st.floats(0.05, 0.98), bearing, scale, scale, st.floats(0.01, 2.0), st.floats(0.01, 2.0))
def test_printed_sign_of_eqs_29_30_points_toward_the_obstacle_and_push_away(
        where: float, angle: float, nu: float, xi: float, kx: float, ky: float) -> None:
    """Paper eqs. 29-30 add ``+k ∂V/∂x``; between r and R that points *into* the obstacle. The push is
    ``-k ∇V`` (descent of V), which points away."""
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=nu, xi=xi)
    center = np.array([1.0, 2.0])
    p = point_at(0.4 + where * 0.6, angle, (1.0, 2.0), nu, xi)
    outward = p - center
    printed = np.array([kx, ky]) * gradient(p, center, 1.0, 0.4, nu, xi, 1e-7)
    assert float(printed @ outward) < 0.0
    assert float(push_at(p, center, field, (kx, ky), UNCAPPED) @ outward) > 0.0
    assert float(push_at(p, center, field, (kx, ky), 0.3) @ outward) > 0.0


@given(st.floats(1.0 + 1e-9, 5.0), bearing, scale, scale)
def test_push_is_zero_at_and_outside_detection(k: float, angle: float, nu: float, xi: float) -> None:
    # (Within an ulp of d = R the push may be ~1e-16 rather than 0: it squares (x - xa)/ν differently
    # from eq. 27; see the field stage's test below.)
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=nu, xi=xi)
    p = point_at(k, angle, (0.5, -0.5), nu, xi)
    assert push_at(p, np.array([0.5, -0.5]), field, (0.5, 0.5), 1.0).tolist() == [0.0, 0.0]
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=2.0, xi=0.5)
    for q in ([2.0, 0.0], [0.0, -0.5]):                               # d = 1 exactly
        assert push_at(np.array(q), np.zeros(2), field, (0.5, 0.5), 1.0).tolist() == [0.0, 0.0]


@pytest.mark.parametrize(("nu", "xi"), [(1.0, 1.0), (2.0, 0.5)])
def test_push_inside_r_is_max_speed_outward_without_nan(nu: float, xi: float) -> None:
    field = ObstacleField(detection=1.0, avoidance=0.5, nu=nu, xi=xi)
    positions = np.array([
        [0.0, 0.0],              # exactly at the centre: +x by convention
        [0.5 * nu, 0.0],         # exactly at r along x (0.5·ν/ν = 0.5 exactly)
        [0.0, -0.5 * xi],        # exactly at r along −y
        [0.1 * nu, 0.1 * xi],    # inside
    ])
    out = avoidance_velocities(positions, (0.0, 0.0), field, (0.5, 0.5), 0.7)
    # The outward normal of the ellipse at (x, y) is along (x/ν², y/ξ²).
    diagonal = np.array([1 / nu, 1 / xi]) / math.hypot(1 / nu, 1 / xi)
    assert_close(out, 0.7 * np.array([[1.0, 0.0], [1.0, 0.0], [0.0, -1.0], diagonal]), atol=1e-15)


def test_avoidance_velocities_is_push_at_every_point_of_any_shape() -> None:
    field = ObstacleField(detection=1.5, avoidance=0.5, nu=1.5, xi=0.8)
    rng = np.random.default_rng(3)
    points = rng.uniform(-2, 2, (4, 5, 2))
    out = avoidance_velocities(points, (0.2, -0.1), field, (0.4, 0.6), 0.5)
    assert out.shape == (4, 5, 2)
    for index in np.ndindex(4, 5):
        single = push_at(points[index], np.array([0.2, -0.1]), field, (0.4, 0.6), 0.5)
        assert out[index].tolist() == single.tolist()
    assert np.any(out != 0.0)                                          # some points are inside R


def test_field_rows() -> None:
    rows = field_rows([ObstacleField(1.0, 0.4), ObstacleField(2.0, 0.5, nu=1.5, xi=0.5)])
    assert_close(rows, [[1.0, 0.4, 1.0, 1.0], [2.0, 0.5, 1.5, 0.5]], atol=0.0)
    assert field_rows([]).shape == (0, 4)


# -- fields: the controller's avoidance stage ------------------------------------------------------

def field_model(rows: list[ObstacleField], robot: ObstacleField | None = None, *, gain: float = 0.5,
                escape: bool = True, crowd: float = 0.0) -> FieldModel:
    return FieldModel(fields=field_rows(rows), robot_field=field_rows([robot])[0] if robot else np.zeros(4),
                      has_robot_field=robot is not None, gain_x=gain, gain_y=gain, escape=escape,
                      stall_fraction=0.4, stall_distance=0.5, escape_speed=0.5, crowd=crowd)


class Fields:
    """The outputs of :func:`fields` for ``n`` robots."""

    def __init__(self, model: FieldModel, poses: Array, centers: Array) -> None:
        n = poses.shape[0]
        self.push, self.near = np.full((n, 2), np.nan), np.zeros(n, dtype=bool)
        self.crowd = np.full((n, 2), np.nan)
        self.any = fields(model, 0.5, np.ascontiguousarray(poses, dtype=np.float64),
                          np.ascontiguousarray(centers, dtype=np.float64), self.push, self.near, self.crowd)


def test_fields_sum_the_pushes_cap_the_sum_and_ignore_unseen_centres() -> None:
    a, b = ObstacleField(1.5, 0.5), ObstacleField(1.0, 0.3, nu=1.5, xi=0.7)
    model = field_model([a, b, a])
    poses = np.array([[0.9, 0.0, 0.0], [5.0, 5.0, 0.0], [0.3, 0.6, 1.0]])
    centers = np.array([[0.0, 0.0], [1.2, 0.5], [np.nan, np.nan]])    # the third not yet measured
    out = Fields(model, poses, centers)
    for i in range(3):
        total = push_at(poses[i, :2], centers[0], a, (0.5, 0.5), 0.5) + push_at(poses[i, :2], centers[1], b,
                                                                               (0.5, 0.5), 0.5)
        size = math.hypot(*total)
        assert_close(out.push[i], total * min(1.0, 0.5 / max(size, 1e-300)), atol=1e-15, rtol=1e-12)
    assert out.near.tolist() == [True, False, True]
    assert out.any
    assert out.push[1].tolist() == [0.0, 0.0]
    # A capped robot: robot 3 is inside both fields.
    assert math.hypot(*out.push[2]) == pytest.approx(0.5, rel=1e-12)


def test_fields_at_the_detection_radius_push_as_push_does_and_are_not_near() -> None:
    # Here eq. 27 gives d = R exactly, while push's own d² is an ulp below R² (a push of ~1e-16): the stage
    # sums push's value (as the engine always did) but the robot is not near.
    f = ObstacleField(detection=1.0, avoidance=0.4, nu=1.75, xi=1.0)
    p = point_at(1.0, 0.0, (0.5, -0.5), 1.75, 1.0)
    assert float(ellipsoidal_distance(p[0], p[1], 0.5, -0.5, 1.75, 1.0)) == 1.0
    single = push_at(p, np.array([0.5, -0.5]), f, (0.5, 0.5), 0.5)
    assert 0.0 < abs(single[0]) < 1e-15
    out = Fields(field_model([f]), np.array([[p[0], p[1], 0.0]]), np.array([[0.5, -0.5]]))
    assert out.push.tolist() == [single.tolist()]
    assert (out.near.tolist(), out.any) == ([False], False)


def test_fields_robot_field_acts_on_the_other_robots_only() -> None:
    robot_field = ObstacleField(1.0, 0.3)
    model = field_model([], robot_field)
    poses = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [5.0, 0.0, 0.0]])
    out = Fields(model, poses, np.zeros((0, 2)))
    expected = push_at(poses[0, :2], poses[1, :2], robot_field, (0.5, 0.5), 0.5)
    assert_close(out.push[0], expected, atol=0.0)
    assert_close(out.push[1], -expected, atol=1e-15)                  # equal and opposite
    assert out.push[2].tolist() == [0.0, 0.0]
    assert expected[0] < 0.0                                          # robot 1 pushed away from robot 2
    # Robot-robot fields do not count as "near" (the integrator and the stall detector look at obstacles).
    assert out.near.tolist() == [False, False, False]
    assert not out.any


# -- stall: local-minimum detection and escape -----------------------------------------------------

class Stall:
    """:func:`stall` of ``n`` robots over successive ticks (its trail, sides and times kept)."""

    def __init__(self, model: FieldModel, n: int, window: int = 30, fill: float = 0.0) -> None:
        self.model, self.index = model, 0
        self.trail = np.full((window, n, 2), fill)
        self.escaping, self.escape_time, self.turning = np.zeros(n), np.zeros(n), np.zeros(n)

    def __call__(self, poses: Array, goal: Array, push_in: Array, near: NDArray[np.bool_],
                 world: Array | None = None, crowd: Array | None = None) -> tuple[bool, Array, Array]:
        n = poses.shape[0]
        world = np.zeros((n, 3)) if world is None else np.array(world, dtype=np.float64)
        stalled = np.zeros(n, dtype=bool)
        crowd = np.zeros((n, 2)) if crowd is None else crowd
        result = stall(self.model, 0.5, 0.1, poses, goal, push_in, near, crowd, self.trail, self.index, world,
                       stalled, self.escaping, self.escape_time, self.turning)
        self.index = (self.index + 1) % self.trail.shape[0]
        return result, stalled, world


def test_stall_detects_a_slow_robot_far_from_its_place_and_escapes_toward_it() -> None:
    model = field_model([ObstacleField(1.5, 0.5)])
    run = Stall(model, 3)                               # 3 s at 10 Hz: slow is < 0.4 · 0.5 m/s · 3 s = 0.6 m
    run.trail[:, 0] = [0.0, 0.1]                        # robot 1 hardly moved
    run.trail[:, 1] = [0.0, 0.0]                        # robot 2 hardly moved, but is at its place
    run.trail[:, 2] = [-8.0, 0.0]                       # robot 3 moved 8 m
    run.index = 4
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    goal = np.array([3.0, 1.0, 0.0, 0.2, 0.0, 0.0, 3.0, 0.0, 0.0])
    push_in = np.array([[-0.3, 0.0], [-0.3, 0.0], [-0.3, 0.0]])      # pushed along -x
    near = np.array([True, True, True])
    result, stalled, world = run(poses, goal, push_in, near)
    assert result
    assert stalled.tolist() == [True, False, False]
    # The push turned by ±90° is ±y; the place is at +y of robot 1: escape along +y at 0.5 · 0.5 m/s.
    assert_close(world, [[0.0, 0.25, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-15)
    assert run.escaping.tolist() == [-1.0, 0.0, 0.0]                  # the side it goes round is kept
    assert_close(run.trail[4], poses[:, :2], atol=0.0)                # the newest positions stored


def test_an_escaping_robot_loses_its_velocity_into_the_obstacle() -> None:
    run = Stall(field_model([ObstacleField(1.5, 0.5)]), 1)
    poses, goal, push_in = np.zeros((1, 3)), np.array([3.0, 1.0, 0.0]), np.array([[-0.3, 0.0]])
    _, stalled, world = run(poses, goal, push_in, np.array([True]), world=np.array([[0.4, 0.1, 0.2]]))
    assert stalled.tolist() == [True]
    # +x (into the obstacle, against the push) is removed; +y gains the escape speed; ω is kept.
    assert_close(world, [[0.0, 0.35, 0.2]], atol=1e-15)


def test_the_escape_keeps_its_side_turns_when_it_gets_nowhere_and_ends_when_the_way_is_clear() -> None:
    run = Stall(field_model([ObstacleField(1.5, 0.5)]), 1, window=5)
    poses, goal, push_in = np.zeros((1, 3)), np.array([3.0, 1.0, 0.0]), np.array([[-0.3, 0.0]])
    run(poses, goal, push_in, np.array([True]))
    assert run.escaping.tolist() == [-1.0]
    # Its place moves to the other side: the side is kept while it still makes no ground ...
    goal_below = np.array([3.0, -1.0, 0.0])
    for _ in range(4):
        run(poses, goal_below, push_in, np.array([True]))
        assert run.escaping.tolist() == [-1.0]
    # ... until a whole window of escaping made less than half its escape speed's ground: the other way.
    run(poses, goal_below, push_in, np.array([True]))
    assert run.escaping.tolist() == [1.0]
    # The way to its place no longer runs against the push: the escape goes on while the robot is still
    # stalled (ending and starting it tick by tick at a region's edge would turn the robot on the spot) ...
    way_clear = np.array([-3.0, 0.0, 0.0])
    _, stalled, world = run(poses, way_clear, push_in, np.array([True]))
    assert stalled.tolist() == [True]
    assert run.escaping.tolist() == [1.0]
    # ... and ends once it makes ground again.
    run.trail[:] = [[-2.0, 0.0]]
    _, stalled, world = run(poses, way_clear, push_in, np.array([True]))
    assert stalled.tolist() == [False]
    assert run.escaping.tolist() == [0.0]
    assert world.tolist() == [[0.0, 0.0, 0.0]]


def test_robots_that_crowd_each_other_stall_and_slide_round_each_other() -> None:
    model = field_model([], crowd=1.0)
    poses = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [5.0, 0.0, 0.0]])
    out = Fields(model, poses, np.zeros((0, 2)))
    assert_close(out.crowd[0], [-0.4 / 0.6 * 0.6, 0.0], atol=1e-15)   # (1 - 0.6)/1 along -x
    assert_close(out.crowd[1], [0.4, 0.0], atol=1e-15)
    assert out.crowd[2].tolist() == [0.0, 0.0]
    assert out.near.tolist() == [False, False, False]                  # crowding is not a field
    run = Stall(model, 3)
    goal = np.array([1.5, 0.2, 0.0, -1.0, -0.2, 0.0, 5.0, 0.0, 0.0])  # robots 1 and 2 must pass each other
    result, stalled, world = run(poses, goal, np.zeros((3, 2)), out.near, crowd=out.crowd)
    assert result
    assert stalled.tolist() == [True, True, False]
    # Held by robots, each turns its push by +90°: the two circle each other (each keeps to its right),
    # whichever side their places are on.
    assert world[0, 1] < 0.0 < world[1, 1]
    mirrored = goal.copy()
    mirrored[1::3] *= -1.0
    result, stalled, world = Stall(model, 3)(poses, mirrored, np.zeros((3, 2)), out.near, crowd=out.crowd)
    assert stalled.tolist() == [True, True, False]
    assert world[0, 1] < 0.0 < world[1, 1]


def test_a_stalled_robot_keeps_the_turning_way_that_swings_its_point_away_from_what_holds_it() -> None:
    # Pushed along -x (an obstacle at +x): facing +y, turning counterclockwise swings the point ahead of
    # the axle toward -x, away; facing -y it is clockwise. The way is kept while the robot is stalled,
    # whatever its heading does, and forgotten once it makes ground.
    push_in, goal = np.array([[-0.3, 0.0]]), np.array([3.0, 0.5, 0.0])
    for heading, way in ((math.pi / 2, 1.0), (-math.pi / 2, -1.0)):
        run = Stall(field_model([ObstacleField(1.5, 0.5)]), 1)
        poses = np.array([[0.0, 0.0, heading]])
        _, stalled, _ = run(poses, goal, push_in, np.array([True]))
        assert stalled.tolist() == [True]
        assert run.turning.tolist() == [way]
        _, _, _ = run(np.array([[0.0, 0.0, -heading]]), goal, push_in, np.array([True]))
        assert run.turning.tolist() == [way]
        run.trail[:] = [[-2.0, 0.0]]
        _, stalled, _ = run(poses, goal, push_in, np.array([True]))
        assert stalled.tolist() == [False]
        assert run.turning.tolist() == [0.0]


def test_stall_needs_a_field_and_reports_without_escaping_when_escape_is_off() -> None:
    poses, goal, push_in = np.zeros((1, 3)), np.array([-1.0, -2.0, 0.0]), np.array([[0.4, 0.0]])
    result, stalled, _ = Stall(field_model([ObstacleField(1.5, 0.5)]), 1)(poses, goal, push_in,
                                                                          np.array([False]))
    assert (result, stalled.tolist()) == (False, [False])             # not near any field
    result, stalled, world = Stall(field_model([ObstacleField(1.5, 0.5)], escape=False), 1)(
        poses, goal, push_in, np.array([True]))
    assert (result, stalled.tolist()) == (True, [True])
    assert world.tolist() == [[0.0, 0.0, 0.0]]
    # With escape: the push (+x) turned toward the place (-y).
    _, _, world = Stall(field_model([ObstacleField(1.5, 0.5)]), 1)(poses, goal, push_in, np.array([True]))
    assert_close(world, [[0.0, -0.25, 0.0]], atol=1e-15)


def test_stall_is_never_reported_before_the_trail_is_filled() -> None:
    run = Stall(field_model([ObstacleField(1.5, 0.5)]), 1, fill=np.nan)  # NaN until filled: not slow
    result, stalled, world = run(np.zeros((1, 3)), np.array([3.0, 0.0, 0.0]), np.array([[-0.4, 0.0]]),
                                 np.array([True]))
    assert (result, stalled.tolist(), world.tolist()) == (False, [False], [[0.0, 0.0, 0.0]])


# -- validation ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "field"), [
    ({"detection": 0.5, "avoidance": 0.5}, "detection"),
    ({"detection": 0.4, "avoidance": 0.5}, "detection"),
    ({"detection": 1.0, "avoidance": 0.0}, "avoidance"),
    ({"detection": 1.0, "avoidance": -0.2}, "avoidance"),
    ({"detection": math.nan, "avoidance": 0.5}, "detection"),
    ({"detection": 1.0, "avoidance": 0.5, "nu": 0.0}, "nu"),
    ({"detection": 1.0, "avoidance": 0.5, "xi": -1.0}, "xi"),
    ({"detection": 1.0, "avoidance": 0.5, "nu": math.inf}, "nu"),
])
def test_obstacle_field_validation(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ParameterError, match=f"^{field}: expected") as info:
        ObstacleField(**kwargs)
    assert info.value.field == field


def test_obstacle_field_detection_must_exceed_avoidance_and_says_so() -> None:
    with pytest.raises(ParameterError, match=r"greater than the avoidance radius r = 0\.5"):
        ObstacleField(detection=0.5, avoidance=0.5)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"gain": (0.5,)}, "gain"),
    ({"gain": (0.5, -0.1)}, "gain[1]"),
    ({"gain": (math.nan, 0.5)}, "gain[0]"),
    ({"gain": (0.5, 0.5, 0.5)}, "gain"),
    ({"stall_fraction": 1.5}, "stall_fraction"),
    ({"escape_speed": 0.0}, "escape_speed"),
    ({"escape": "yes"}, "escape"),
])
def test_avoidance_params_validation(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ParameterError, match=f"^{re.escape(field)}: expected") as info:
        AvoidanceParams(**kwargs)  # type: ignore[arg-type]
    assert info.value.field == field


def test_avoidance_params_defaults_are_valid() -> None:
    params = AvoidanceParams()
    assert params.target is not None
    assert params.target.detection > params.target.avoidance
    assert AvoidanceParams(target=None, gain=(0.0, 0.0)).gain == (0.0, 0.0)
