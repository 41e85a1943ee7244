"""Properties of the n-robot polygon cluster: transforms, Jacobians, invariances, singularities."""

from __future__ import annotations

import math

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.clusters import polygon
from helpers import assert_close, central_difference, rigid_motion, robot_angular

SIZES = (3, 4, 6, 12, 24)
SAMPLES = 8


def random_poses(n: int, rng: np.random.Generator, count: int, min_radius: float = 0.3) -> np.ndarray:
    """``count`` robot-space vectors (count, 3n), robots 1..n-1 at least ``min_radius`` from the centroid."""
    out: list[np.ndarray] = []
    while len(out) < count:
        R = np.empty(3 * n)
        R[0::3] = rng.uniform(-10, 10, n)
        R[1::3] = rng.uniform(-10, 10, n)
        R[2::3] = rng.uniform(-4 * math.pi, 4 * math.pi, n)
        P = R.reshape(n, 3)[:, :2]
        if np.min(np.linalg.norm(P - P.mean(axis=0), axis=1)[:-1]) > min_radius:
            out.append(R)
    return np.array(out)


def random_states(n: int, rng: np.random.Generator, count: int, min_radius: float = 0.3) -> np.ndarray:
    """``count`` cluster states (count, 3n), angles unwrapped, every radius above ``min_radius``."""
    d = polygon.definition(n)
    C = rng.uniform(-2 * math.pi, 2 * math.pi, (count, 3 * n))
    C[:, :2] = rng.uniform(-10, 10, (count, 2))
    radius = np.array([d.index(f"r{i}") for i in range(1, n)])
    C[:, radius] = rng.uniform(min_radius, 10, (count, n - 1))
    return C




@pytest.fixture(params=SIZES, ids=lambda n: f"n={n}")
def n(request: pytest.FixtureRequest) -> int:
    value: int = request.param
    return value


def test_variables_units_and_shape(n: int) -> None:
    d = polygon.definition(n)
    assert d.name == "polygon"
    assert str(n) in d.description
    assert d.n_robots == n
    assert len(d.variables) == 3 * n
    assert d.variables[:3] == ("xc", "yc", "thetac")
    assert d.heading_variables == tuple(f"phi{i}" for i in range(1, n + 1))
    assert d.shape_variables == ("r1", *(f"{v}{i}" for i in range(2, n) for v in ("r", "a")))
    assert len(d.shape_variables) == 2 * n - 3
    assert d.variables[3 + n:] == d.shape_variables
    for var, unit in zip(d.variables, d.units, strict=True):
        assert unit == ("m" if var in ("xc", "yc") or var.startswith("r") else "rad"), var


def test_definition_is_cached() -> None:
    assert polygon.definition(5) is polygon.definition(5)


@pytest.mark.parametrize("bad", [2, 1, 0, -3])
def test_fewer_than_three_robots_rejected(bad: int) -> None:
    with pytest.raises(ValueError, match="n >= 3"):
        polygon.definition(bad)
    with pytest.raises(ValueError, match="n >= 3"):
        polygon.regular_shape(bad, 1.0)


def test_non_integer_n_rejected() -> None:
    with pytest.raises(ValueError, match="integer"):
        polygon.definition(4.0)


def test_known_values_theta_c_clockwise_from_plus_y() -> None:
    # Square of circumradius 1, robot 1 due +x of the centroid, numbered counter-clockwise.
    R = np.array([1, 0, 0.5, 0, 1, 0, -1, 0, 0, 0, -1, 0], dtype=float) + np.array([3, 4, 0] * 4)
    C = polygon.definition(4).forward(R)
    assert_close(C, [3, 4, math.pi / 2, 0.5 + math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2,
                     1, 1, math.pi / 2, 1, -math.pi], atol=1e-12, angular=polygon.definition(4).angular)


def test_round_trips(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(n)
    R = random_poses(n, rng, SAMPLES, min_radius=0.05)
    assert_close(d.inverse(d.forward(R)), R, atol=1e-9, angular=robot_angular(n))
    C = random_states(n, rng, SAMPLES, min_radius=0.05)
    assert_close(d.forward(d.inverse(C)), C, atol=1e-9, angular=d.angular)


def test_jacobian_times_inverse_jacobian_is_identity(n: int) -> None:
    d = polygon.definition(n)
    R = random_poses(n, np.random.default_rng(100 + n), SAMPLES)
    product = d.jacobian(R) @ d.inverse_jacobian(d.forward(R))
    assert_close(product, np.broadcast_to(np.eye(3 * n), product.shape), atol=1e-8)


def test_jacobians_match_finite_differences(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(200 + n)
    for R in random_poses(n, rng, 3):
        assert_close(d.jacobian(R), central_difference(d.forward, R, d.angular), atol=1e-6, rtol=1e-6)
    for C in random_states(n, rng, 3):
        numeric = central_difference(d.inverse, C, robot_angular(n))
        assert_close(d.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


def test_rigid_motion_moves_pose_and_keeps_shape_and_relative_yaws(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(300 + n)
    for R in random_poses(n, rng, SAMPLES):
        alpha, dx, dy = rng.uniform(-math.pi, math.pi), *rng.uniform(-20, 20, 2)
        C, Cm = d.forward(R), d.forward(rigid_motion(R, alpha, (dx, dy)))
        assert_close(Cm[3:], C[3:], atol=1e-8, angular=d.angular[3:])   # φi and the shape
        c, s = math.cos(alpha), math.sin(alpha)
        assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
        assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)      # θc is clockwise


def test_batch_equals_loop_for_every_function(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(400 + n)
    R = random_poses(n, rng, 6).reshape(2, 3, 3 * n)
    C = d.forward(R)
    for fn, x in ((d.forward, R), (d.inverse, C), (d.jacobian, R), (d.inverse_jacobian, C)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(3)] for i in range(2)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-12, rtol=1e-12)


def test_regular_shape_is_a_regular_polygon(n: int) -> None:
    d = polygon.definition(n)
    radius = 1.7
    shape = polygon.regular_shape(n, radius)
    assert len(shape) == 2 * n - 3
    C = np.array([2.0, -1.0, 0.4, *np.zeros(n), *shape])
    R = d.inverse(C)
    P = R.reshape(n, 3)[:, :2]
    assert_close(np.linalg.norm(P - [2.0, -1.0], axis=1), np.full(n, radius), atol=1e-12)
    sides = np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1)
    assert_close(sides, np.full(n, 2 * radius * math.sin(math.pi / n)), atol=1e-12)
    # ... and the formula: ai = (i - 1)·2π/n (compared modulo 2π).
    angles = [shape[2 * (i - 1)] for i in range(2, n)]
    assert_close(angles, [(i - 1) * 2 * math.pi / n for i in range(2, n)], atol=1e-12, angular=True)
    assert_close(d.forward(R), C, atol=1e-12, angular=d.angular)


@pytest.mark.parametrize("radius", [0.0, -1.0, float("nan")])
def test_regular_shape_rejects_bad_radius(radius: float) -> None:
    with pytest.raises(ValueError, match="positive"):
        polygon.regular_shape(5, radius)


@pytest.mark.parametrize("robot", [1, 2, 5])
def test_singular_robot_configurations_raise(robot: int) -> None:
    n = 6
    d = polygon.definition(n)
    R = random_poses(n, np.random.default_rng(robot), 1)[0]
    P = R.reshape(n, 3)[:, :2]
    others = [i for i in range(n) if i != robot - 1]
    # Move robot `robot` onto the centroid of the others: it then sits on the centroid of all.
    R[3 * (robot - 1):3 * (robot - 1) + 2] = P[others].mean(axis=0)
    for fn in (d.forward, d.jacobian, d.condition_number):
        with pytest.raises(cs.SingularConfigurationError, match=f"r{robot} = 0"):
            fn(R)


def test_robot_n_at_the_centroid_is_not_singular() -> None:
    d = polygon.definition(4)
    R = np.array([1, 0, 0, -0.5, 1, 0, -0.5, -1, 0, 0, 0, 0], dtype=float)
    assert_close(d.inverse(d.forward(R)), R, atol=1e-12, angular=robot_angular(4))
    assert np.isfinite(d.condition_number(R))


@pytest.mark.parametrize(("variable", "value"), [("r1", 0.0), ("r1", -1.0), ("r3", 0.0), ("r5", -2.0)])
def test_singular_cluster_states_raise(variable: str, value: float) -> None:
    d = polygon.definition(6)
    C = np.array([0, 0, 0, *np.zeros(6), *polygon.regular_shape(6, 1.0)])
    C[d.index(variable)] = value
    for fn in (d.inverse, d.inverse_jacobian):
        with pytest.raises(cs.SingularConfigurationError, match=f"{variable} <= 0"):
            fn(C)


def test_singular_error_names_batch_index() -> None:
    d = polygon.definition(3)
    C = np.tile([0, 0, 0, 0, 0, 0, *polygon.regular_shape(3, 1.0)], (4, 1))
    C[3, d.index("r2")] = 0.0
    with pytest.raises(cs.SingularConfigurationError, match=r"r2 <= 0.*batch index \[3\]"):
        d.inverse(C)


def test_bad_shape_names_expected_size() -> None:
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 15\)"):
        polygon.definition(5).forward(np.zeros(12))


def test_four_robots_match_the_square_cluster() -> None:
    from clusterspace.clusters import square

    sq, d = square.definition(), polygon.definition(4)
    assert sq.variables == d.variables
    R = random_poses(4, np.random.default_rng(5), 4)
    assert_close(d.forward(R), sq.forward(R), atol=1e-12)
    assert_close(d.jacobian(R), sq.jacobian(R), atol=1e-9, rtol=1e-9)
    C = d.forward(R)
    assert_close(d.inverse_jacobian(C), sq.inverse_jacobian(C), atol=1e-9, rtol=1e-9)
