"""The n-robot polygon cluster: its layout for any n, known values, regular polygons, the hand-written
loops against the square's generated functions and the triangle's frame, one set of compiled functions
for every n, and the properties of ``test_clusters.py`` at n = 24 as well.

``test_clusters.py`` runs the hypothesis properties at n = 3, 4, 6 and 12.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.clusters import abi, polygon, square
from helpers import assert_close, central_difference, rigid_motion, robot_angular

SIZES = (3, 4, 5, 6, 12, 24)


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


# -- the definition ---------------------------------------------------------------------------------------

def test_variables_units_and_conditions(n: int) -> None:
    d = polygon.definition(n)
    assert d.name == "polygon"
    assert cs.cluster("polygon", n=n) is d
    assert f"{n}-robot" in d.description
    assert d.n_robots == n
    assert d.variables == polygon.variable_names(n)
    assert d.variables[:3] == ("xc", "yc", "thetac")
    assert d.heading_variables == tuple(f"phi{i}" for i in range(1, n + 1))
    assert d.shape_variables == ("r1", *(f"{v}{i}" for i in range(2, n) for v in ("r", "a")))
    assert len(d.shape_variables) == 2 * n - 3
    assert d.variables[3 + n:] == d.shape_variables
    for var, unit in zip(d.variables, d.units, strict=True):
        assert unit == ("m" if var in ("xc", "yc") or var.startswith("r") else "rad"), var
    assert d.robot_conditions == (
        "r1 = 0 (robot 1 at the centroid, θc undefined)",
        *(f"r{i} = 0 (robot {i} at the centroid, a{i} undefined)" for i in range(2, n)))
    assert len(d.cluster_conditions) == n - 1
    assert all(c.startswith(f"r{i} <= 0") for i, c in enumerate(d.cluster_conditions, start=1))


def test_one_set_of_compiled_functions_serves_every_n() -> None:
    """The loops read n from the vector's length: every size shares the compiled functions."""
    first = polygon.definition(3)
    for n in SIZES:
        d = polygon.definition(n)
        assert d is polygon.definition(n)  # built once per n
        assert d.functions[:8] == first.functions[:8]
        assert d.kinematics[:8] == first.kinematics[:8]


@pytest.mark.parametrize("bad", [2, 1, 0, -3, True])
def test_fewer_than_three_robots_rejected(bad: int) -> None:
    with pytest.raises(ValueError, match="n >= 3"):
        polygon.definition(bad)
    with pytest.raises(ValueError, match="n >= 3"):
        polygon.regular_shape(bad, 1.0)


def test_n_must_be_an_integer() -> None:
    with pytest.raises(ValueError, match="integer"):
        polygon.definition(4.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"needs the number of robots: cluster\('polygon', n=\.\.\.\)"):
        cs.cluster("polygon")
    assert polygon.definition(np.int64(5)).n_robots == 5  # type: ignore[arg-type]


# -- known values ------------------------------------------------------------------------------------

def test_known_values_theta_c_clockwise_from_plus_y() -> None:
    # Square of circumradius 1 about (3, 4), robot 1 due +x of the centroid, numbered counter-clockwise.
    R = np.array([1, 0, 0.5, 0, 1, 0, -1, 0, 0, 0, -1, 0], dtype=float) + np.array([3, 4, 0] * 4)
    C = polygon.definition(4).forward(R)
    assert_close(C, [3, 4, math.pi / 2, 0.5 + math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2,
                     1, 1, math.pi / 2, 1, -math.pi], atol=1e-12, angular=polygon.definition(4).angular)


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
    # Counter-clockwise: every turn from one side to the next is to the left.
    edges = np.roll(P, -1, axis=0) - P
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    assert np.all(turns > 0)
    # ... and the formula: ai = (i - 1)·2π/n, wrapped to [-π, π).
    angles = np.array([shape[2 * (i - 1)] for i in range(2, n)])
    assert np.all((angles >= -math.pi) & (angles < math.pi))
    assert_close(angles, [(i - 1) * 2 * math.pi / n for i in range(2, n)], atol=1e-12, angular=True)
    assert_close(d.forward(R), C, atol=1e-12, angular=d.angular)


@pytest.mark.parametrize("radius", [0.0, -1.0, float("nan"), float("inf")])
def test_regular_shape_rejects_bad_radius(radius: float) -> None:
    with pytest.raises(ValueError, match="must be positive"):
        polygon.regular_shape(5, radius)


def test_four_robots_are_the_square_cluster() -> None:
    """The hand-written loops at n = 4 against the square's functions generated from sympy."""
    sq, d = square.definition(), polygon.definition(4)
    assert sq.variables == d.variables
    assert sq.robot_conditions == d.robot_conditions
    R = random_poses(4, np.random.default_rng(5), 16)
    C = d.forward(R)
    assert_close(C, sq.forward(R), atol=1e-12, angular=d.angular)
    assert_close(d.inverse(C), sq.inverse(C), atol=1e-12, angular=robot_angular(4))
    assert_close(d.jacobian(R), sq.jacobian(R), atol=1e-9, rtol=1e-9)
    assert_close(d.inverse_jacobian(C), sq.inverse_jacobian(C), atol=1e-9, rtol=1e-9)
    u = np.random.default_rng(6).normal(size=(16, 12))
    work = np.empty(abi.work_size(12))
    for Ri, Ci, ui in zip(R, sq.raw_forward(R), u, strict=True):
        out_polygon, out_square = np.empty(12), np.empty(12)
        kappa_polygon = abi.robot_velocity(d.kinematics, Ri, Ci, ui, out_polygon, work)
        kappa_square = abi.robot_velocity(sq.kinematics, Ri, Ci, ui, out_square, work)
        assert math.isclose(kappa_polygon, kappa_square, rel_tol=1e-9)
        assert_close(out_polygon, out_square, atol=1e-9, rtol=1e-9)


def test_three_robots_share_the_triangle_frame() -> None:
    """At n = 3 the polygon's frame (centroid, θc, φi) is the paper's, and its r1 is eq. 21's √κ/3."""
    tri, d = cs.cluster("triangle"), polygon.definition(3)
    R = random_poses(3, np.random.default_rng(8), 32)
    C, T = d.forward(R), tri.forward(R)
    assert_close(C[:, :6], T[:, :6], atol=1e-12, angular=tri.angular[:6])
    p, q, b = T[:, 6], T[:, 7], T[:, 8]
    assert_close(C[:, 6], np.sqrt(p * p + q * q + 2 * p * q * np.cos(b)) / 3, atol=1e-9)


# -- the properties at every size, on fixed samples ----------------------------------------------------

def test_round_trips(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(n)
    R = random_poses(n, rng, 8, min_radius=0.05)
    assert_close(d.inverse(d.forward(R)), R, atol=1e-9, angular=robot_angular(n))
    C = random_states(n, rng, 8, min_radius=0.05)
    assert_close(d.forward(d.inverse(C)), C, atol=1e-9, angular=d.angular)


def test_jacobians(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(100 + n)
    R = random_poses(n, rng, 4)
    C = d.forward(R)
    J, Ji = d.jacobian(R), d.inverse_jacobian(C)
    assert_close(J @ Ji, np.broadcast_to(np.eye(3 * n), J.shape), atol=1e-8)
    for Rk, Jk in zip(R[:2], J[:2], strict=True):
        assert_close(Jk, central_difference(d.forward, Rk, d.angular), atol=1e-6, rtol=1e-6)
    for Ck in random_states(n, rng, 2):
        numeric = central_difference(d.inverse, Ck, robot_angular(n))
        assert_close(d.inverse_jacobian(Ck), numeric, atol=1e-6, rtol=1e-6)
    # The fused functions never form the matrices: ‖J‖²_F, J⁻¹u and ‖J⁻¹‖²_F without them.
    work = np.empty(abi.work_size(3 * n))
    for Rk, Ck, Jk, Jik in zip(R, d.raw_forward(R), J, Ji, strict=True):
        u = rng.normal(size=3 * n)
        out = np.empty(3 * n)
        kappa = abi.robot_velocity(d.kinematics, Rk, Ck, u, out, work)
        assert_close(out, Jik @ u, atol=1e-9, rtol=1e-9)
        assert math.isclose(kappa, math.sqrt(np.sum(Jk * Jk) * np.sum(Jik * Jik)), rel_tol=1e-9)


def test_rigid_motion_moves_pose_and_keeps_shape_and_relative_yaws(n: int) -> None:
    d = polygon.definition(n)
    rng = np.random.default_rng(300 + n)
    for R in random_poses(n, rng, 8):
        alpha, dx, dy = rng.uniform(-math.pi, math.pi), *rng.uniform(-20, 20, 2)
        C, Cm = d.forward(R), d.forward(rigid_motion(R, alpha, (dx, dy)))
        assert_close(Cm[3:], C[3:], atol=1e-8, angular=d.angular[3:])   # φi and the shape
        c, s = math.cos(alpha), math.sin(alpha)
        assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
        assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)      # θc is clockwise


# -- singular configurations ---------------------------------------------------------------------------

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
        with pytest.raises(cs.SingularConfigurationError, match="^" + re.escape(
                f"singular polygon configuration: r{robot} = 0 (robot {robot} at the centroid, ")):
            fn(R)


def test_robot_n_at_the_centroid_is_not_singular() -> None:
    d = polygon.definition(4)
    R = np.array([1, 0, 0, -0.5, 1, 0, -0.5, -1, 0, 0, 0, 0], dtype=float)
    assert not any(mask for _, mask in d.robot_singularities(R))
    assert_close(d.inverse(d.forward(R)), R, atol=1e-12, angular=robot_angular(4))
    assert_close(d.jacobian(R) @ d.inverse_jacobian(d.forward(R)), np.eye(12), atol=1e-12)
    assert np.isfinite(d.condition_number(R))


@pytest.mark.parametrize(("variable", "value"), [("r1", 0.0), ("r1", -1.0), ("r3", 0.0), ("r5", -2.0),
                                                 ("r5", 1e-9)])
def test_singular_cluster_states_raise(variable: str, value: float) -> None:
    d = polygon.definition(6)
    C = np.array([0, 0, 0, *np.zeros(6), *polygon.regular_shape(6, 1.0)])
    C[d.index(variable)] = value
    for fn in (d.inverse, d.inverse_jacobian):
        with pytest.raises(cs.SingularConfigurationError, match=f"{variable} <= 0"):
            fn(C)
    C[d.index(variable)] = 2e-9  # just above the tolerance: a tiny formation, not a singular one
    assert np.all(np.isfinite(d.inverse_jacobian(C)))


def test_singular_error_names_batch_index() -> None:
    d = polygon.definition(3)
    C = np.tile([0, 0, 0, 0, 0, 0, *polygon.regular_shape(3, 1.0)], (4, 1))
    C[3, d.index("r2")] = 0.0
    with pytest.raises(cs.SingularConfigurationError, match=r"r2 <= 0.*batch index \[3\]"):
        d.inverse(C)


def test_bad_shape_names_expected_size() -> None:
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 15\) ordered \(xc, yc, thetac, phi1"):
        polygon.definition(5).inverse(np.zeros(12))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 15\) ordered \(x1, y1, theta1"):
        polygon.definition(5).forward(np.zeros(12))
