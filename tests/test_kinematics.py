"""Properties of the paper's triangle cluster (Sec. II): transforms, Jacobians, invariances, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import clusterspace as cs
from helpers import (
    ROBOT_ANGULAR,
    assert_close,
    central_difference,
    rigid_motion,
    triangle_poses,
    triangle_states,
)

tri = cs.cluster("triangle")
ANG = tri.angular

# An equilateral formation of side 2 m around the origin, robot 1 due +y (θc = 0), robot 3 at +x.
EQUILATERAL = np.array([0.0, 2 / math.sqrt(3), 0.0,
                        -1.0, -1 / math.sqrt(3), 0.0,
                        1.0, -1 / math.sqrt(3), 0.0])



def test_api_names() -> None:
    assert tri.n_robots == 3
    assert tri.variables == ("xc", "yc", "thetac", "phi1", "phi2", "phi3", "p", "q", "beta")


def test_known_equilateral_values() -> None:
    C = tri.forward(EQUILATERAL)
    assert_close(C, [0, 0, 0, 0, 0, 0, 2, 2, math.pi / 3], atol=1e-12)


def test_theta_c_convention_is_clockwise_from_plus_y() -> None:
    # Robot 1 due +x of the centroid: eq. 5 gives θc = atan2(+, 0) = +π/2.
    R = rigid_motion(EQUILATERAL, -math.pi / 2, (0.0, 0.0))
    C = tri.forward(R)
    assert R[0] > 1.0
    assert abs(R[1]) < 1e-12
    assert C[2] == pytest.approx(math.pi / 2)


def test_mirror_image_has_negative_beta() -> None:
    mirrored = EQUILATERAL.copy()
    mirrored[0::3] *= -1  # reflect x: robot 3 now on the other side of the line from robot 1 to 2
    C = tri.forward(mirrored)
    assert C[8] == pytest.approx(-math.pi / 3)
    assert_close(tri.inverse(C), mirrored, atol=1e-12, angular=ROBOT_ANGULAR)


@given(triangle_poses())
def test_inverse_of_forward_is_identity(R: np.ndarray) -> None:
    assert_close(tri.inverse(tri.forward(R)), R, atol=1e-9, angular=ROBOT_ANGULAR)


@given(triangle_states())
def test_forward_of_inverse_is_identity(C: np.ndarray) -> None:
    assert_close(tri.forward(tri.inverse(C)), C, atol=1e-9, angular=ANG)


@given(triangle_poses())
def test_mirror_images_round_trip(R: np.ndarray) -> None:
    mirrored = R.copy()
    mirrored[1::3] *= -1
    mirrored[2::3] *= -1
    C, Cm = tri.forward(R), tri.forward(mirrored)
    assert_close(Cm[8], -C[8], atol=1e-9, angular=True)  # β changes sign, p and q do not
    assert_close(Cm[6:8], C[6:8], atol=1e-9)
    assert_close(tri.inverse(Cm), mirrored, atol=1e-9, angular=ROBOT_ANGULAR)


@given(triangle_poses(min_separation=0.3))
def test_jacobian_times_inverse_jacobian_is_identity(R: np.ndarray) -> None:
    product = tri.jacobian(R) @ tri.inverse_jacobian(tri.forward(R))
    assert_close(product, np.eye(9), atol=1e-8)



@given(triangle_poses(min_separation=0.3))
def test_jacobian_matches_finite_differences(R: np.ndarray) -> None:
    assert_close(tri.jacobian(R), central_difference(tri.forward, R, ANG), atol=1e-6, rtol=1e-6)


@given(triangle_states(min_size=0.3))
def test_inverse_jacobian_matches_finite_differences(C: np.ndarray) -> None:
    numeric = central_difference(tri.inverse, C, ROBOT_ANGULAR)
    assert_close(tri.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


@given(triangle_poses(), st.floats(-math.pi, math.pi), st.floats(-20, 20), st.floats(-20, 20))
def test_rigid_motion_moves_pose_and_keeps_shape_and_relative_yaws(
        R: np.ndarray, alpha: float, dx: float, dy: float) -> None:
    C = tri.forward(R)
    Cm = tri.forward(rigid_motion(R, alpha, (dx, dy)))
    # φi, p, q, β are invariant ...
    assert_close(Cm[3:], C[3:], atol=1e-8, angular=ANG[3:])
    # ... the centroid moves with the formation and θc (clockwise) turns by -α.
    c, s = math.cos(alpha), math.sin(alpha)
    assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
    assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)


def test_batch_equals_loop_for_every_function() -> None:
    rng = np.random.default_rng(7)
    R = rng.uniform(-5, 5, size=(4, 5, 9))
    C = tri.forward(R)
    for fn, x in ((tri.forward, R), (tri.inverse, C), (tri.jacobian, R),
                  (tri.inverse_jacobian, C), (tri.condition_number, R)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(5)] for i in range(4)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-12, rtol=1e-12)


def test_large_batch_gives_batch_shapes() -> None:
    R = np.random.default_rng(1).uniform(-5, 5, size=(10000, 9))
    assert tri.forward(R).shape == (10000, 9)
    assert tri.jacobian(R).shape == (10000, 9, 9)
    assert tri.inverse_jacobian(tri.forward(R)).shape == (10000, 9, 9)


@pytest.mark.parametrize(("R", "condition"), [
    ([1, 1, 0, 1, 1, 0, 3, 0, 0], "p = 0"),
    ([1, 1, 0, 4, 0, 0, 1, 1, 0], "q = 0"),
    ([0, 0, 0, -1, 0, 0, 1, 0, 0], "robot 1 at the centroid"),
])
def test_singular_robot_configurations_raise(R: list[float], condition: str) -> None:
    for fn in (tri.forward, tri.jacobian, tri.condition_number):
        with pytest.raises(cs.SingularConfigurationError, match=condition):
            fn(R)


@pytest.mark.parametrize(("C", "condition"), [
    ([0, 0, 0, 0, 0, 0, 0, 2, 1], "p <= 0"),
    ([0, 0, 0, 0, 0, 0, 2, 0, 1], "q <= 0"),
    ([0, 0, 0, 0, 0, 0, -1, 2, 1], "p <= 0"),
    ([0, 0, 0, 0, 0, 0, 2, 2, math.pi], "robot 1 at the centroid"),
])
def test_singular_cluster_states_raise(C: list[float], condition: str) -> None:
    for fn in (tri.inverse, tri.inverse_jacobian):
        with pytest.raises(cs.SingularConfigurationError, match=condition):
            fn(C)


def test_singular_error_names_batch_index_and_is_a_value_error() -> None:
    R = np.tile(EQUILATERAL, (3, 1))
    R[2, 3:5] = R[2, 0:2]
    with pytest.raises(ValueError, match=r"p = 0.*batch index \[2\]"):
        tri.forward(R)


def test_condition_number_grows_toward_singularity() -> None:
    far, near = EQUILATERAL.copy(), EQUILATERAL.copy()
    near[3:5] = near[0:2] + np.array([1e-4, -1e-4])  # robot 2 almost on robot 1
    assert tri.condition_number(near) > 1e3 * tri.condition_number(far)


@pytest.mark.parametrize(("value", "message"), [
    (np.zeros(8), r"shape \(\.\.\., 9\)"),
    (np.zeros((2, 10)), r"got shape \(2, 10\)"),
    (5.0, r"shape \(\.\.\., 9\)"),
    ([0, 0, float("nan"), 1, 1, 0, 2, 0, 0], r"theta1.*not finite"),
    ([[0, 0, 0, 1, 1, 0, 2, 0, 0], [0, 0, 0, 1, float("inf"), 0, 2, 0, 0]], r"\[1, 4\].*y2"),
    ("abc", "array of numbers"),
])
def test_bad_robot_input_names_the_problem(value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        tri.forward(value)  # type: ignore[arg-type]


def test_bad_cluster_input_names_the_variable() -> None:
    with pytest.raises(ValueError, match="beta"):
        tri.inverse([0, 0, 0, 0, 0, 0, 2, 2, float("nan")])


def test_unknown_cluster_lists_known_ones() -> None:
    with pytest.raises(KeyError, match="triangle"):
        cs.cluster("hexagram")


@given(triangle_poses(min_separation=0.3))
def test_printed_eq22_points_robot2_the_wrong_way_and_the_correction_fixes_it(R: np.ndarray) -> None:
    """Eq. 22 as printed gives γ = δ - atan2(-cos θc, -sin θc); the direction of robot 2 is its negative."""
    C = tri.forward(R)
    thc, p, q, b = C[2], C[6], C[7], C[8]
    delta = math.atan2(q * math.sin(b), p + q * math.cos(b))
    printed = delta - math.atan2(-math.cos(thc), -math.sin(thc))
    corrected = math.atan2(-math.cos(thc), -math.sin(thc)) - delta
    actual = math.atan2(R[4] - R[1], R[3] - R[0])  # direction of robot 2 seen from robot 1
    assert_close(corrected, actual, atol=1e-9, angular=True)
    # The printed form is right only where the two coincide (γ ≡ 0 or π); elsewhere it is off.
    if abs(math.sin(actual)) > 1e-3:
        assert abs(cs.wrap(printed - actual)) > 1e-6


def test_printed_eq11_cannot_tell_mirror_images_apart() -> None:
    mirrored = EQUILATERAL.copy()
    mirrored[0::3] *= -1
    def acos_beta(R: np.ndarray) -> float:  # eq. 11 as printed
        p = math.dist(R[0:2], R[3:5])
        q = math.dist(R[0:2], R[6:8])
        return math.acos((p * p + q * q - math.dist(R[3:5], R[6:8]) ** 2) / (2 * p * q))
    assert acos_beta(EQUILATERAL) == pytest.approx(acos_beta(mirrored))
    assert tri.forward(EQUILATERAL)[8] == pytest.approx(-tri.forward(mirrored)[8])
