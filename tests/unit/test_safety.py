"""The safety layer: the discrete barrier constraints n·u >= b, the forward-speed limit of a
differential-drive robot and the projection of a holonomic robot's velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.avoidance import ellipsoidal_distance
from clusterspace.safety import PARALLEL, barrier, forward_speed, project
from helpers import assert_close, central_difference
from helpers import ellipse_point as point_at

Array = NDArray[np.float64]

scale = st.floats(0.5, 2.0)
bearing = st.floats(-math.pi, math.pi)


def constraint(p: Array, center: Array, R: float, r: float, nu: float, xi: float, margin: float,
               rate: float) -> tuple[Array, float, bool]:
    n0, n1, b, inside = barrier(float(p[0]), float(p[1]), float(center[0]), float(center[1]), R, r, nu, xi,
                                margin, rate)
    return np.array([n0, n1]), b, inside


# -- barrier ---------------------------------------------------------------------------------------

@given(bearing, scale, scale, st.floats(1.0, 4.0), st.floats(0.0, 0.3), st.floats(0.1, 5.0))
def test_barrier_normal_is_the_unit_gradient_of_d_and_the_bound_its_exponential_rate(
        angle: float, nu: float, xi: float, k: float, margin: float, rate: float) -> None:
    center = np.array([0.3, 0.2])
    d = 0.5 + 0.2 * k                                            # d in (0.7, 1.3), inside R = 1.5
    p = point_at(d, angle, (0.3, 0.2), nu, xi)
    normal, bound, inside = constraint(p, center, 1.5, 0.5, nu, xi, margin, rate)
    grad = central_difference(
        lambda q: np.array([float(ellipsoidal_distance(q[0], q[1], 0.3, 0.2, nu, xi))]), p, [False], 1e-7)[0]
    assert inside
    assert_close(normal, grad / np.hypot(*grad), atol=1e-6)
    assert math.hypot(*normal) == pytest.approx(1.0, abs=1e-15)
    assert bound == pytest.approx(-rate * (d - 0.5 - margin) / math.hypot(*grad), rel=1e-6, abs=1e-12)


@given(bearing, scale, scale, st.floats(0.0, 3.0))
def test_barrier_is_open_outside_the_detection_radius(angle: float, nu: float, xi: float, k: float) -> None:
    p = point_at(1.5 + 1e-9 + k, angle, (0.3, 0.2), nu, xi)
    normal, bound, inside = constraint(p, np.array([0.3, 0.2]), 1.5, 0.5, nu, xi, 0.1, 2.0)
    assert bound == -math.inf
    assert not inside
    assert np.all(np.isfinite(normal))


@pytest.mark.parametrize("d", [0.55, 0.5, 0.3, 0.0])
def test_barrier_bound_is_positive_inside_the_margin(d: float) -> None:
    p = point_at(d, 0.7, (0.0, 0.0), 1.5, 0.8)
    normal, bound, inside = constraint(p, np.zeros(2), 1.5, 0.5, 1.5, 0.8, 0.1, 2.0)
    assert bound > 0.0
    assert inside
    assert np.all(np.isfinite(normal))
    assert math.hypot(*normal) == pytest.approx(1.0, abs=1e-15)


def test_barrier_bound_is_zero_at_the_margin_and_its_sign_follows_the_side() -> None:
    def bound_at(d: float) -> float:
        p = point_at(d, 0.7, (0.0, 0.0), 1.5, 0.8)
        return constraint(p, np.zeros(2), 1.5, 0.5, 1.5, 0.8, 0.1, 2.0)[1]

    at_margin = bound_at(0.6)
    assert at_margin == pytest.approx(0.0, abs=1e-12)
    assert bound_at(0.7) < 0.0                                  # approach allowed, at a bounded rate


def test_barrier_allows_leaving_and_constrains_only_the_approach() -> None:
    normal, bound, _ = constraint(np.array([1.0, 0.0]), np.zeros(2), 2.0, 0.4, 1.0, 1.0, 0.1, 2.0)
    assert_close(normal, [1.0, 0.0], atol=1e-15)
    assert bound == pytest.approx(-2.0 * (1.0 - 0.5), rel=1e-15)    # approach at most 1 m/s here
    # Moving away or tangentially satisfies n·u >= b; approaching faster than 1 m/s does not.
    assert float(normal @ np.array([0.3, 0.0])) >= bound
    assert float(normal @ np.array([0.0, 5.0])) >= bound
    assert float(normal @ np.array([-1.1, 0.0])) < bound


@given(bearing, scale, scale, st.floats(1.0, 3.0), st.floats(0.5, 5.0))
def test_barrier_keeps_the_margin_on_a_straight_approach(angle: float, nu: float, xi: float, approach: float,
                                                         rate: float) -> None:
    """Drive straight at the obstacle too fast, enforcing ``n·u >= b``: h = d − r − margin decays at most
    geometrically, ``h_{k+1} >= (1 − rate·dt) h_k`` (the discrete form of exp(−rate·t)), and stays > 0."""
    margin, dt = 0.1, 0.02
    p = point_at(1.9, angle, (0.0, 0.0), nu, xi)
    direction = -p / np.hypot(*p)                                # straight at the centre

    def h(q: Array) -> float:
        return float(ellipsoidal_distance(q[0], q[1], 0.0, 0.0, nu, xi)) - 0.4 - margin

    hs, limited = [h(p)], 0
    for _ in range(300):
        u = approach * direction
        normal, bound, _ = constraint(p, np.zeros(2), 2.0, 0.4, nu, xi, margin, rate)
        along = float(normal @ u)
        if along < bound:
            # Slow down along the approach line just enough to meet the bound (the line is radial, so
            # n·direction < 0 and the robot keeps heading at the centre).
            u = u * (bound / along)
            limited += 1
        p = p + dt * u
        hs.append(h(p))
    values = np.array(hs)
    assert limited > 0                                           # the bound did bind
    assert np.all(values > 0.0)
    assert np.all(values[1:] >= (1 - rate * dt) * values[:-1] - 1e-12)
    assert values[-1] < 0.5 * values[0]                          # and the robot did approach


# -- forward_speed: differential drive -------------------------------------------------------------

def forward(v: float, heading: float, normals: list[tuple[float, float]], bounds: list[float]) -> float:
    return float(forward_speed(v, math.cos(heading), math.sin(heading),
                               np.array(normals, dtype=np.float64).reshape(-1, 2),
                               np.array(bounds, dtype=np.float64)))


def test_forward_speed_known_cases() -> None:
    # Facing +x toward an obstacle ahead (normal -x): approach at most 0.3 m/s, i.e. v·(h·n) = -v >= -0.3.
    assert forward(0.5, 0.0, [(-1.0, 0.0)], [-0.3]) == pytest.approx(0.3, rel=1e-15)
    assert forward(0.2, 0.0, [(-1.0, 0.0)], [-0.3]) == 0.2              # already slow enough
    assert forward(-0.5, 0.0, [(-1.0, 0.0)], [-0.3]) == -0.5            # backing away: unconstrained
    # Inside the margin (b > 0) facing away (normal +x): must move out at least b / (h·n).
    assert forward(0.1, 0.0, [(1.0, 0.0)], [0.2]) == pytest.approx(0.2, rel=1e-15)
    # ... at 60° off the normal it needs twice that.
    assert forward(0.0, math.pi / 3, [(1.0, 0.0)], [0.2]) == pytest.approx(0.4, rel=1e-12)
    # Inactive constraints (b = -inf) change nothing; no constraints at all either.
    assert forward(0.7, 1.0, [(1.0, 0.0), (0.0, 1.0)], [-math.inf, -math.inf]) == 0.7
    assert forward(0.7, 1.0, [], []) == 0.7


def test_forward_speed_is_zero_when_blocked_or_conflicting() -> None:
    # Heading along the boundary (h·n = 0) while the bound asks to move out: the robot cannot; it stops.
    assert forward(0.5, math.pi / 2, [(1.0, 0.0)], [0.1]) == 0.0
    # ... a non-positive bound along the boundary is met by any v.
    assert forward(0.5, math.pi / 2, [(1.0, 0.0)], [-0.1]) == 0.5
    # Between two fields, facing one, both asking to move out: v >= 0.2 and v <= -0.2.
    assert forward(0.3, 0.0, [(1.0, 0.0), (-1.0, 0.0)], [0.2, 0.2]) == 0.0


@given(st.floats(-1.0, 1.0), bearing,
       st.lists(st.tuples(bearing, st.floats(-1.0, 0.5)), min_size=1, max_size=4))
def test_forward_speed_is_the_feasible_speed_closest_to_the_command(v: float, heading: float,
                                                                    rows: list[tuple[float, float]]) -> None:
    normals = [(math.cos(a), math.sin(a)) for a, _ in rows]
    bounds = [b for _, b in rows]
    c, s = math.cos(heading), math.sin(heading)
    hn = [c * n0 + s * n1 for n0, n1 in normals]
    assume(all(abs(x) > 1e-3 for x in hn))                       # away from the parallel case
    out = forward(v, heading, normals, bounds)
    lower = max([b / x for b, x in zip(bounds, hn, strict=True) if x > 0], default=-math.inf)
    upper = min([b / x for b, x in zip(bounds, hn, strict=True) if x < 0], default=math.inf)
    if lower > upper:
        assert out == 0.0                                        # no speed meets them all: stop
    else:
        assert out == pytest.approx(min(max(v, lower), upper), rel=1e-12, abs=1e-15)
        for x, b in zip(hn, bounds, strict=True):                # every constraint holds
            assert out * x >= b - 1e-12
        if lower <= v <= upper:
            assert out == v


def test_parallel_threshold_is_tiny() -> None:
    assert 0.0 < PARALLEL <= 1e-6


# -- project: holonomic --------------------------------------------------------------------------

def projected(world: Array, normals: Array, bounds: Array) -> Array:
    out = np.ascontiguousarray(world, dtype=np.float64).copy()
    project(out, np.ascontiguousarray(normals, dtype=np.float64),
            np.ascontiguousarray(bounds, dtype=np.float64))
    return out


@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2), bearing, st.floats(-1.0, 1.0))
def test_project_onto_one_half_plane_is_the_euclidean_projection(ux: float, uy: float, w: float, angle: float,
                                                                 b: float) -> None:
    n = np.array([math.cos(angle), math.sin(angle)])
    out = projected(np.array([[ux, uy, w]]), n.reshape(1, 1, 2), np.array([[b]]))
    u = np.array([ux, uy])
    expected = u + max(b - float(n @ u), 0.0) * n
    assert_close(out[0, :2], expected, atol=1e-12)
    assert out[0, 2] == w                                        # the yaw rate is not touched
    assert float(n @ out[0, :2]) >= b - 1e-12


@given(st.floats(-2, 2), st.floats(-2, 2), bearing, st.floats(0.0, math.pi / 2),
       st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2))
def test_project_satisfies_constraints_whose_normals_are_at_most_a_right_angle_apart(
        ux: float, uy: float, angle: float, spread: float, bounds: list[float]) -> None:
    # With n1·n2 >= 0, adding every violated constraint's shortfall can only overshoot: one pass suffices.
    normals = np.array([[[math.cos(angle), math.sin(angle)],
                         [math.cos(angle + spread), math.sin(angle + spread)]]])
    out = projected(np.array([[ux, uy, 0.0]]), normals, np.array([bounds]))
    for j in range(2):
        assert float(normals[0, j] @ out[0, :2]) >= bounds[j] - 1e-12


def test_project_leaves_a_satisfied_or_inactive_velocity_alone_and_handles_robots_independently() -> None:
    world = np.array([[0.3, 0.1, 0.5], [-0.4, 0.0, -0.2]])
    normals = np.array([[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    bounds = np.array([[0.2, -math.inf], [0.1, -0.5]])
    out = projected(world, normals, bounds)
    assert out[0].tolist() == [0.3, 0.1, 0.5]                   # 0.3 >= 0.2: satisfied
    assert_close(out[1], [0.1, 0.0, -0.2], atol=1e-15)          # -0.4 raised to 0.1 along +x


def test_project_between_two_opposed_walls_meets_the_corner() -> None:
    # Two constraints at 135° (an obtuse pair): the passes move the velocity toward the feasible wedge.
    normals = np.array([[[1.0, 0.0], [-math.sqrt(0.5), math.sqrt(0.5)]]])
    bounds = np.array([[0.2, 0.2]])
    out = projected(np.zeros((1, 3)), normals, bounds)
    shortfall = np.maximum(bounds[0] - normals[0] @ out[0, :2], 0.0)
    before = np.maximum(bounds[0] - normals[0] @ np.zeros(2), 0.0)
    assert np.max(shortfall) < 0.5 * np.max(before)
