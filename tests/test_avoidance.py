"""Potential-field avoidance (paper Sec. III-B, eqs. 27-30), its sign correction, and the safety layer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clusterspace.avoidance import (
    AvoidanceParams,
    ObstacleField,
    avoidance_velocity,
    barrier_speed_limit,
    ellipsoidal_distance,
    potential,
    potential_gradient,
)
from helpers import assert_close

scale = st.floats(0.5, 2.0)
bearing = st.floats(-math.pi, math.pi)
coordinate = st.floats(-5.0, 5.0)


def point_at(distance: float, angle: float, center: tuple[float, float], nu: float,
             xi: float) -> np.ndarray:
    """The point at ellipsoidal distance ``distance`` (eq. 27) from ``center`` in the direction ``angle``."""
    return np.array([center[0] + distance * nu * math.cos(angle),
                     center[1] + distance * xi * math.sin(angle)])


# -- eqs. 27-28 ------------------------------------------------------------------------------------

def test_ellipsoidal_distance_closed_form() -> None:
    # ((4 − 1)/2)² + ((−1 − 3)/0.5)² = 2.25 + 64
    assert ellipsoidal_distance(np.array([4.0, -1.0]), np.array([1.0, 3.0]), 2.0, 0.5) == pytest.approx(
        math.sqrt(66.25), rel=1e-15)
    # ν = ξ = 1 is the Euclidean distance; broadcasting over robots.
    d = ellipsoidal_distance(np.array([[3.0, 4.0], [0.0, -2.0]]), np.array([0.0, 0.0]), 1.0, 1.0)
    assert_close(d, [5.0, 2.0], atol=1e-15)
    # ν ≠ ξ: the x axis is stretched by ν, the y axis by ξ.
    assert_close(ellipsoidal_distance(np.array([[3.0, 0.0], [0.0, 3.0]]), np.zeros(2), 3.0, 1.5),
                 [1.0, 2.0], atol=1e-15)


@given(st.floats(0.0, 10.0), st.floats(0.1, 1.0), st.floats(1.05, 3.0))
def test_potential_is_eq_28(d: float, r: float, factor: float) -> None:
    R = r * factor
    value = float(potential(np.array(d), R, r))
    if d <= r:
        assert value == math.inf
    elif d >= R:
        assert value == 0.0
    else:
        assert value == pytest.approx(((d * d - R * R) / (d * d - r * r)) ** 2, rel=1e-12)


def test_potential_known_values_and_boundaries() -> None:
    d = np.array([0.0, 0.5, 0.3, 1.0, 2.0, 1.5])
    V = potential(d, 1.0, 0.5)
    # At d = 0.75: ((0.5625 − 1)/(0.5625 − 0.25))² = (−0.4375/0.3125)² = 1.96.
    assert V[:3].tolist() == [math.inf, math.inf, math.inf]
    assert V[3:].tolist() == [0.0, 0.0, 0.0]
    assert float(potential(np.array(0.75), 1.0, 0.5)) == pytest.approx(1.96, rel=1e-14)


# -- gradient --------------------------------------------------------------------------------------

@given(st.floats(0.2, 1.0), st.floats(1.2, 3.0), st.floats(0.02, 0.98), bearing, scale, scale,
       coordinate, coordinate)
def test_potential_gradient_matches_finite_differences(r: float, factor: float, where: float,
                                                       angle: float, nu: float, xi: float, cx: float,
                                                       cy: float) -> None:
    R = r * factor
    field = ObstacleField(detection=R, avoidance=r, nu=nu, xi=xi)
    d = r + where * (R - r)                                      # strictly between r and R
    p = point_at(d, angle, (cx, cy), nu, xi)
    center = np.array([cx, cy])

    def V(q: np.ndarray) -> float:
        return float(potential(ellipsoidal_distance(q, center, nu, xi), R, r))

    h = 1e-6 * r
    fd = np.array([(V(p + h * e) - V(p - h * e)) / (2 * h) for e in np.eye(2)])
    grad = potential_gradient(p, center, field)
    assert_close(grad, fd, atol=1e-5 * max(1.0, float(np.max(np.abs(fd)))), rtol=1e-4)


@given(st.floats(1.0 + 1e-9, 5.0), bearing, scale, scale)
def test_potential_gradient_is_zero_outside_detection(k: float, angle: float, nu: float,
                                                      xi: float) -> None:
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=nu, xi=xi)
    p = point_at(k, angle, (0.5, -0.5), nu, xi)
    assert_close(potential_gradient(p, np.array([0.5, -0.5]), field), [0.0, 0.0], atol=0.0)


def test_potential_gradient_is_zero_exactly_at_detection() -> None:
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=2.0, xi=0.5)
    points = np.array([[2.0, 0.0], [0.0, -0.5]])                  # d = 1 exactly
    assert_close(potential_gradient(points, np.zeros(2), field), np.zeros((2, 2)), atol=0.0)


# -- eqs. 29-30 and the sign correction ------------------------------------------------------------

@given(st.floats(0.05, 0.98), bearing, scale, scale, st.floats(0.01, 2.0), st.floats(0.01, 2.0))
def test_printed_sign_of_eqs_29_30_points_toward_the_obstacle(where: float, angle: float, nu: float,
                                                              xi: float, kx: float, ky: float) -> None:
    """Paper eqs. 29-30 add ``+k ∂V/∂x``; between r and R that points *into* the obstacle.

    The correction used by ``avoidance_velocity`` is ``-k ∇V`` (descent of V), which points away.
    """
    field = ObstacleField(detection=1.0, avoidance=0.4, nu=nu, xi=xi)
    center = np.array([1.0, 2.0])
    p = point_at(0.4 + where * 0.6, angle, (1.0, 2.0), nu, xi)
    outward = p - center
    printed = np.array([kx, ky]) * potential_gradient(p, center, field)   # eqs. 29-30 as printed
    assert float(printed @ outward) < 0.0
    push = avoidance_velocity(p, center, field, (kx, ky), max_speed=1e12)   # no cap
    assert float(push @ outward) > 0.0
    assert_close(push, -printed, atol=1e-12 * max(1.0, float(np.max(np.abs(printed)))), rtol=1e-12)


@given(st.floats(0.001, 0.999), bearing, scale, scale, st.floats(0.1, 2.0))
def test_avoidance_velocity_points_away_and_is_capped(where: float, angle: float, nu: float, xi: float,
                                                      vmax: float) -> None:
    field = ObstacleField(detection=1.2, avoidance=0.5, nu=nu, xi=xi)
    center = np.array([-1.0, 0.5])
    p = point_at(0.5 + where * 0.7, angle, (-1.0, 0.5), nu, xi)
    push = avoidance_velocity(p, center, field, (0.5, 0.8), vmax)
    assert np.all(np.isfinite(push))
    assert float(push @ (p - center)) > 0.0
    speed = math.hypot(*push)
    assert speed <= vmax * (1 + 1e-12)
    uncapped = -np.array([0.5, 0.8]) * potential_gradient(p, center, field)
    if math.hypot(*uncapped) > vmax:
        assert speed == pytest.approx(vmax, rel=1e-12)      # capped keeping its direction
        cross = push[0] * uncapped[1] - push[1] * uncapped[0]
        assert abs(cross) <= 1e-9 * vmax * math.hypot(*uncapped)
    else:
        assert_close(push, uncapped, atol=1e-15)


def test_avoidance_velocity_is_zero_outside_detection() -> None:
    field = ObstacleField(detection=1.0, avoidance=0.5)
    push = avoidance_velocity(np.array([[1.0, 0.0], [0.0, -3.0]]), np.zeros(2), field, (1.0, 1.0), 1.0)
    assert_close(push, np.zeros((2, 2)), atol=0.0)


@pytest.mark.parametrize(("nu", "xi"), [(1.0, 1.0), (2.0, 0.5)])
def test_avoidance_velocity_inside_r_is_max_speed_outward_without_nan(nu: float, xi: float) -> None:
    field = ObstacleField(detection=1.0, avoidance=0.5, nu=nu, xi=xi)
    center = np.array([0.0, 0.0])
    positions = np.array([
        [0.0, 0.0],              # exactly at the centre: +x by convention
        [0.5 * nu, 0.0],         # exactly at r along x (0.5·ν/ν = 0.5 exactly)
        [0.0, -0.5 * xi],        # exactly at r along −y
        [0.1 * nu, 0.1 * xi],    # inside
    ])
    push = avoidance_velocity(positions, center, field, (0.5, 0.5), 0.7)
    # The outward normal of the ellipse at (x, y) is along (x/ν², y/ξ²).
    diagonal = np.array([1 / nu, 1 / xi]) / math.hypot(1 / nu, 1 / xi)
    expected = 0.7 * np.array([[1.0, 0.0], [1.0, 0.0], [0.0, -1.0], diagonal])
    assert_close(push, expected, atol=1e-15)


# -- safety layer ----------------------------------------------------------------------------------

@given(bearing, scale, scale, st.floats(1.0, 4.0))
def test_barrier_normal_is_the_unit_gradient_of_d_and_bound_is_open_outside(
        angle: float, nu: float, xi: float, k: float) -> None:
    field = ObstacleField(detection=1.5, avoidance=0.5, nu=nu, xi=xi)
    center = np.array([0.3, 0.2])
    p = point_at(0.5 + 0.2 * k, angle, (0.3, 0.2), nu, xi)       # d in (0.7, 1.3)
    normal, bound = barrier_speed_limit(p, center, field, margin=0.1, rate=2.0)
    h = 1e-7
    grad = np.array([(ellipsoidal_distance(p + h * e, center, nu, xi)
                      - ellipsoidal_distance(p - h * e, center, nu, xi)) / (2 * h) for e in np.eye(2)])
    assert_close(normal, grad / np.hypot(*grad), atol=1e-6)
    d = 0.5 + 0.2 * k
    assert float(bound) == pytest.approx(-2.0 * (d - 0.5 - 0.1) / math.hypot(*grad), rel=1e-6)
    far = point_at(1.5 + k, angle, (0.3, 0.2), nu, xi)
    _, open_bound = barrier_speed_limit(far, center, field, margin=0.1, rate=2.0)
    assert float(open_bound) == -math.inf


def test_barrier_bound_is_positive_inside_the_margin() -> None:
    field = ObstacleField(detection=1.5, avoidance=0.5, nu=1.5, xi=0.8)
    center = np.zeros(2)
    positions = np.array([point_at(d, 0.7, (0.0, 0.0), 1.5, 0.8) for d in (0.55, 0.5, 0.3, 0.0)])
    normal, bound = barrier_speed_limit(positions, center, field, margin=0.1, rate=2.0)
    assert np.all(bound > 0.0)
    assert np.all(np.isfinite(normal))
    _, at_margin = barrier_speed_limit(point_at(0.6, 0.7, (0.0, 0.0), 1.5, 0.8), center, field, 0.1, 2.0)
    assert float(at_margin) == pytest.approx(0.0, abs=1e-12)


@given(bearing, scale, scale, st.floats(1.0, 3.0), st.floats(0.5, 5.0))
def test_barrier_keeps_the_margin_on_a_straight_approach(angle: float, nu: float, xi: float,
                                                         approach: float, rate: float) -> None:
    """Drive straight at the obstacle too fast, enforcing ``n·u >= b``: h = d − r − margin decays at most
    geometrically, ``h_{k+1} >= (1 − rate·dt) h_k`` (the discrete form of exp(−rate·t)), and stays > 0."""
    field = ObstacleField(detection=2.0, avoidance=0.4, nu=nu, xi=xi)
    margin, dt = 0.1, 0.02
    center = np.array([0.0, 0.0])
    p = point_at(1.9, angle, (0.0, 0.0), nu, xi)
    direction = -p / np.hypot(*p)                                # straight at the centre
    h = [float(ellipsoidal_distance(p, center, nu, xi)) - 0.4 - margin]
    limited = 0
    for _ in range(300):
        u = approach * direction
        normal, bound = barrier_speed_limit(p, center, field, margin, rate)
        along = float(normal @ u)
        if along < bound:
            # Slow down along the approach line just enough to meet the bound (the line is radial, so
            # n·direction < 0 and the robot keeps heading at the centre).
            u = u * (bound / along)
            limited += 1
        p = p + dt * u
        h.append(float(ellipsoidal_distance(p, center, nu, xi)) - 0.4 - margin)
    hs = np.array(h)
    assert limited > 0                                           # the bound did bind
    assert np.all(hs > 0.0)
    assert np.all(hs[1:] >= (1 - rate * dt) * hs[:-1] - 1e-12)
    assert hs[-1] < 0.5 * hs[0]                                  # and the robot did approach


def test_barrier_allows_leaving_and_constrains_only_the_approach() -> None:
    field = ObstacleField(detection=2.0, avoidance=0.4)
    p = np.array([1.0, 0.0])
    normal, bound = barrier_speed_limit(p, np.zeros(2), field, margin=0.1, rate=2.0)
    assert_close(normal, [1.0, 0.0], atol=1e-15)
    assert float(bound) == pytest.approx(-2.0 * (1.0 - 0.5))      # approach at most 1 m/s here
    # Moving away or tangentially satisfies n·u >= b; approaching faster than 1 m/s does not.
    assert float(normal @ np.array([0.3, 0.0])) >= bound
    assert float(normal @ np.array([0.0, 5.0])) >= bound
    assert float(normal @ np.array([-1.1, 0.0])) < bound


# -- validation ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "match"), [
    ({"detection": 0.5, "avoidance": 0.5}, "detection radius R"),
    ({"detection": 0.4, "avoidance": 0.5}, "detection radius R"),
    ({"detection": 1.0, "avoidance": 0.0}, "avoidance radius r"),
    ({"detection": 1.0, "avoidance": -0.2}, "avoidance radius r"),
    ({"detection": math.nan, "avoidance": 0.5}, "detection radius R"),
    ({"detection": 1.0, "avoidance": 0.5, "nu": 0.0}, "nu"),
    ({"detection": 1.0, "avoidance": 0.5, "xi": -1.0}, "xi"),
    ({"detection": 1.0, "avoidance": 0.5, "nu": math.inf}, "nu"),
])
def test_obstacle_field_validation(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ObstacleField(**kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"gain": (0.5,)}, "gain"),
    ({"gain": (0.5, -0.1)}, "gain"),
    ({"gain": (math.nan, 0.5)}, "gain"),
    ({"gain": (0.5, 0.5, 0.5)}, "gain"),
    ({"margin": -0.01}, "margin"),
    ({"barrier_rate": 0.0}, "barrier_rate"),
    ({"barrier_rate": math.inf}, "barrier_rate"),
])
def test_avoidance_params_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AvoidanceParams(**kwargs)  # type: ignore[arg-type]


def test_avoidance_params_defaults_are_valid() -> None:
    params = AvoidanceParams()
    assert params.target is not None
    assert params.target.detection > params.target.avoidance
    assert AvoidanceParams(target=None, gain=(0.0, 0.0), margin=0.0).margin == 0.0
