"""The paper's triangle (Mas et al., Sec. II, eqs. 1-26): known values, the two corrected equations
(11: β signed; 22: the sign of γ), the printed inverse kinematics written out here in numpy, both
Jacobians (eqs. 23-26) against finite differences and each other, and rigid-motion covariance.

``docs/kinematics.md`` describes each equation and names these tests.
"""

from __future__ import annotations

import math
import re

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


def mirror(R: np.ndarray) -> np.ndarray:
    """The formation reflected in the x axis (y and yaw negated): the same p, q and the opposite β."""
    out = R.copy()
    out[..., 1::3] *= -1
    out[..., 2::3] *= -1
    return out


def paper_inverse(C: np.ndarray) -> np.ndarray:
    """Eqs. 12-22 as printed, with γ's sign corrected (eq. 22), in plain numpy."""
    xc, yc, thc, f1, f2, f3, p, q, b = C
    kappa = p**2 + q**2 + 2 * p * q * math.cos(b)                                   # eq. 21
    gamma = math.atan2(-math.cos(thc), -math.sin(thc)) - math.atan2(q * math.sin(b), p + q * math.cos(b))
    x1 = xc + math.sqrt(kappa) / 3 * math.sin(thc)                                    # eq. 12
    y1 = yc + math.sqrt(kappa) / 3 * math.cos(thc)                                    # eq. 13
    return np.array([x1, y1, f1 - thc,                                                # eq. 14
                     x1 + p * math.cos(gamma), y1 + p * math.sin(gamma), f2 - thc,     # eqs. 15-17
                     x1 + q * math.cos(b + gamma), y1 + q * math.sin(b + gamma), f3 - thc])  # eqs. 18-20


def test_variables_and_units() -> None:
    assert tri.n_robots == 3
    assert tri.variables == ("xc", "yc", "thetac", "phi1", "phi2", "phi3", "p", "q", "beta")
    assert tri.units == ("m", "m", "rad", "rad", "rad", "rad", "m", "m", "rad")
    assert tri.shape_variables == ("p", "q", "beta")
    assert tri.closed_form_inverse


# -- forward kinematics, eqs. 3-11 ------------------------------------------------------------------------

def test_known_equilateral_values() -> None:
    assert_close(tri.forward(EQUILATERAL), [0, 0, 0, 0, 0, 0, 2, 2, math.pi / 3], atol=1e-12)
    assert_close(tri.inverse([0, 0, 0, 0, 0, 0, 2, 2, math.pi / 3]), EQUILATERAL, atol=1e-12)


def test_known_values_of_a_moved_scalene_triangle() -> None:
    # Robot 1 at (1, 2); robot 2 3 m east of it, robot 3 4 m north: p = 3, q = 4, β = +π/2.
    R = np.array([1.0, 2.0, 0.5, 4.0, 2.0, -0.25, 1.0, 6.0, 3.0])
    C = tri.forward(R)
    centroid = np.array([2.0, 10 / 3])
    theta_c = math.atan2(2 * 1 - 4 - 1, 2 * 2 - 2 - 6)                              # eq. 5
    assert_close(C[:3], [*centroid, theta_c], atol=1e-12)                             # eqs. 3-5
    assert_close(C[3:6], R[2::3] + theta_c, atol=1e-12, angular=True)                 # eqs. 6-8
    assert_close(C[6:], [3.0, 4.0, math.pi / 2], atol=1e-12)                          # eqs. 9-11
    # The direction from the centroid to robot 1 is (sin θc, cos θc).
    offset = R[0:2] - centroid
    assert_close(offset / np.linalg.norm(offset), [math.sin(theta_c), math.cos(theta_c)], atol=1e-12)


def test_theta_c_is_clockwise_from_plus_y() -> None:
    # Robot 1 due +x of the centroid: eq. 5 gives θc = atan2(+, 0) = +π/2.
    R = rigid_motion(EQUILATERAL, -math.pi / 2, (0.0, 0.0))
    assert R[0] > 1.0
    assert abs(R[1]) < 1e-12
    assert tri.forward(R)[2] == pytest.approx(math.pi / 2)


@given(triangle_poses())
def test_kappa_is_nine_times_the_squared_distance_of_robot_1_from_the_centroid(R: np.ndarray) -> None:
    """Eq. 21's κ = p² + q² + 2pq cos β = |a + b|² = 9 |r1 - centroid|², which eqs. 12-13 rely on."""
    p, q, b = tri.forward(R)[6:]
    centroid = (R[0:2] + R[3:5] + R[6:8]) / 3
    kappa = p * p + q * q + 2 * p * q * math.cos(b)
    assert math.isclose(kappa, 9 * float(np.sum((R[0:2] - centroid) ** 2)), rel_tol=1e-9, abs_tol=1e-9)


# -- eq. 11: β signed ----------------------------------------------------------------------------------

def acos_beta(R: np.ndarray) -> float:
    """Eq. 11 as printed: β = acos((p² + q² - |r3 - r2|²) / (2pq))."""
    p, q = math.dist(R[0:2], R[3:5]), math.dist(R[0:2], R[6:8])
    return math.acos(np.clip((p * p + q * q - math.dist(R[3:5], R[6:8]) ** 2) / (2 * p * q), -1, 1))


def test_printed_eq11_cannot_tell_mirror_images_apart() -> None:
    mirrored = mirror(EQUILATERAL)
    assert acos_beta(EQUILATERAL) == pytest.approx(acos_beta(mirrored))
    assert tri.forward(EQUILATERAL)[8] == pytest.approx(math.pi / 3)
    assert tri.forward(mirrored)[8] == pytest.approx(-math.pi / 3)


def test_mirror_image_has_negative_beta() -> None:
    mirrored = EQUILATERAL.copy()
    mirrored[0::3] *= -1  # reflect x: robot 3 now on the other side of the line from robot 1 to 2
    C = tri.forward(mirrored)
    assert C[8] == pytest.approx(-math.pi / 3)
    assert_close(tri.inverse(C), mirrored, atol=1e-12, angular=ROBOT_ANGULAR)


@given(triangle_poses())
def test_signed_beta_has_the_printed_cosine_and_the_side_of_robot_3(R: np.ndarray) -> None:
    beta = tri.forward(R)[8]
    assert math.isclose(abs(beta), acos_beta(R), abs_tol=1e-6)
    a, b = R[3:5] - R[0:2], R[6:8] - R[0:2]
    cross = a[0] * b[1] - a[1] * b[0]  # > 0: robot 3 left of the line from robot 1 to robot 2
    if abs(cross) > 1e-6:
        assert math.copysign(1.0, beta) == math.copysign(1.0, cross)


@given(triangle_poses())
def test_mirror_images_round_trip(R: np.ndarray) -> None:
    C, Cm = tri.forward(R), tri.forward(mirror(R))
    assert_close(Cm[8], -C[8], atol=1e-9, angular=True)  # β changes sign, p and q do not
    assert_close(Cm[6:8], C[6:8], atol=1e-9)
    assert_close(tri.inverse(Cm), mirror(R), atol=1e-9, angular=ROBOT_ANGULAR)


# -- inverse kinematics, eqs. 12-22 ----------------------------------------------------------------------

@given(triangle_poses(min_separation=0.3))
def test_printed_eq22_points_robot2_the_wrong_way_and_the_correction_fixes_it(R: np.ndarray) -> None:
    """Eq. 22 as printed gives γ = δ - atan2(-cos θc, -sin θc); the direction of robot 2 is its negative."""
    thc, p, q, b = tri.forward(R)[[2, 6, 7, 8]]
    delta = math.atan2(q * math.sin(b), p + q * math.cos(b))
    printed = delta - math.atan2(-math.cos(thc), -math.sin(thc))
    corrected = math.atan2(-math.cos(thc), -math.sin(thc)) - delta
    actual = math.atan2(R[4] - R[1], R[3] - R[0])  # direction of robot 2 seen from robot 1
    assert_close(corrected, actual, atol=1e-9, angular=True)
    # The printed form is right only where the two coincide (γ ≡ 0 or π); elsewhere it is off.
    if abs(math.sin(actual)) > 1e-3:
        assert abs(cs.wrap(printed - actual)) > 1e-6


@given(triangle_states())
def test_inverse_is_eqs_12_to_22_with_eq_22_corrected(C: np.ndarray) -> None:
    assert_close(tri.inverse(C), paper_inverse(C), atol=1e-9, angular=ROBOT_ANGULAR)


@given(triangle_poses())
def test_inverse_of_forward_is_identity(R: np.ndarray) -> None:
    assert_close(tri.inverse(tri.forward(R)), R, atol=1e-9, angular=ROBOT_ANGULAR)


@given(triangle_states())
def test_forward_of_inverse_is_identity(C: np.ndarray) -> None:
    assert_close(tri.forward(tri.inverse(C)), C, atol=1e-9, angular=ANG)


# -- Jacobians, eqs. 23-26 -------------------------------------------------------------------------------

def test_known_jacobian_entries_of_the_equilateral_formation() -> None:
    J = tri.jacobian(EQUILATERAL)
    assert_close(J[0], [1 / 3, 0, 0] * 3, atol=1e-15)                                # ∂xc/∂R
    assert_close(J[1], [0, 1 / 3, 0] * 3, atol=1e-15)                                # ∂yc/∂R
    assert_close(J[3:6, 2::3], np.eye(3), atol=1e-15)                                 # ∂φi/∂θj = δij
    assert_close(J[:, 2::3][[0, 1, 2, 6, 7, 8]], np.zeros((6, 3)), atol=1e-15)        # only φi see yaws
    a = (EQUILATERAL[3:5] - EQUILATERAL[0:2]) / 2                                     # unit vector 1 -> 2
    assert_close(J[6, [0, 1, 3, 4]], [*-a, *a], atol=1e-15)                           # ∂p/∂(r1, r2)
    assert_close(J[6, 6:8], [0, 0], atol=1e-15)
    Ji = tri.inverse_jacobian(tri.forward(EQUILATERAL))
    assert_close(Ji[0::3, 0], np.ones(3), atol=1e-15)                                 # ∂xi/∂xc
    assert_close(Ji[1::3, 1], np.ones(3), atol=1e-15)                                 # ∂yi/∂yc
    assert_close(Ji[2::3, 2], -np.ones(3), atol=1e-15)                                # ∂θi/∂θc
    assert_close(Ji[2::3, 3:6], np.eye(3), atol=1e-15)                                # ∂θi/∂φj


@given(triangle_poses(min_separation=0.3))
def test_jacobian_matches_finite_differences(R: np.ndarray) -> None:
    assert_close(tri.jacobian(R), central_difference(tri.forward, R, ANG), atol=1e-6, rtol=1e-6)


@given(triangle_states(min_size=0.3))
def test_inverse_jacobian_matches_finite_differences(C: np.ndarray) -> None:
    numeric = central_difference(tri.inverse, C, ROBOT_ANGULAR)
    assert_close(tri.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


@given(triangle_poses(min_separation=0.3))
def test_jacobian_times_inverse_jacobian_is_identity(R: np.ndarray) -> None:
    assert_close(tri.jacobian(R) @ tri.inverse_jacobian(tri.forward(R)), np.eye(9), atol=1e-8)


def test_condition_number_grows_toward_singularity() -> None:
    near = EQUILATERAL.copy()
    near[3:5] = near[0:2] + np.array([1e-4, -1e-4])  # robot 2 almost on robot 1
    assert tri.condition_number(near) > 1e3 * tri.condition_number(EQUILATERAL)
    J = tri.jacobian(EQUILATERAL)
    kappa = np.linalg.norm(J, "fro") * np.linalg.norm(np.linalg.inv(J), "fro")   # what the controller watches
    assert tri.condition_number(EQUILATERAL) == pytest.approx(kappa)
    assert np.linalg.cond(J) <= tri.condition_number(EQUILATERAL) <= 9 * np.linalg.cond(J)


# -- rigid motions ---------------------------------------------------------------------------------------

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


# -- batches and errors ----------------------------------------------------------------------------------

def test_batch_equals_loop_for_every_function() -> None:
    R = np.random.default_rng(7).uniform(-5, 5, size=(4, 5, 9))
    C = tri.forward(R)
    for fn, x in ((tri.forward, R), (tri.inverse, C), (tri.jacobian, R),
                  (tri.inverse_jacobian, C), (tri.condition_number, R)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(5)] for i in range(4)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-12, rtol=1e-12)


def test_large_batch_gives_batch_shapes() -> None:
    R = np.random.default_rng(1).uniform(-5, 5, size=(10000, 9))
    C = tri.forward(R)
    assert C.shape == (10000, 9)
    assert tri.jacobian(R).shape == (10000, 9, 9)
    assert tri.inverse_jacobian(C).shape == (10000, 9, 9)
    assert_close(tri.inverse(C), R, atol=1e-9, angular=np.tile(ROBOT_ANGULAR, (10000, 1)))


@pytest.mark.parametrize(("R", "condition"), [
    ([1, 1, 0, 1, 1, 0, 3, 0, 0], "p = 0 (robots 1 and 2 coincide)"),
    ([1, 1, 0, 4, 0, 0, 1, 1, 0], "q = 0 (robots 1 and 3 coincide)"),
    ([0, 0, 0, -1, 0, 0, 1, 0, 0], "robot 1 at the centroid (κ = 0, θc undefined)"),
])
def test_singular_robot_configurations_raise(R: list[float], condition: str) -> None:
    for fn in (tri.forward, tri.jacobian, tri.condition_number):
        with pytest.raises(cs.SingularConfigurationError) as info:
            fn(R)
        assert str(info.value) == f"singular triangle configuration: {condition}"


@pytest.mark.parametrize(("C", "condition"), [
    ([0, 0, 0, 0, 0, 0, 0, 2, 1], "p <= 0"),
    ([0, 0, 0, 0, 0, 0, 2, 0, 1], "q <= 0"),
    ([0, 0, 0, 0, 0, 0, -1, 2, 1], "p <= 0"),
    ([0, 0, 0, 0, 0, 0, 2, 2, math.pi], "robot 1 at the centroid (κ = p² + q² + 2pq cos β = 0"),
])
def test_singular_cluster_states_raise(C: list[float], condition: str) -> None:
    for fn in (tri.inverse, tri.inverse_jacobian):
        with pytest.raises(cs.SingularConfigurationError,
                           match="^" + re.escape(f"singular triangle cluster state: {condition}")):
            fn(C)


def test_singular_error_names_batch_index_and_is_a_value_error() -> None:
    R = np.tile(EQUILATERAL, (3, 1))
    R[2, 3:5] = R[2, 0:2]
    with pytest.raises(ValueError, match=r"p = 0.*batch index \[2\]"):
        tri.forward(R)


@pytest.mark.parametrize(("value", "message"), [
    (np.zeros(8), r"shape \(\.\.\., 9\)"),
    (np.zeros((2, 10)), r"got shape \(2, 10\)"),
    (5.0, r"shape \(\.\.\., 9\)"),
    ([0, 0, float("nan"), 1, 1, 0, 2, 0, 0], r"R\[2\] = nan \(theta1\) is not finite"),
    ([[0, 0, 0, 1, 1, 0, 2, 0, 0], [0, 0, 0, 1, float("inf"), 0, 2, 0, 0]], r"R\[1, 4\] = inf \(y2\)"),
    ("abc", "array of numbers"),
])
def test_bad_robot_input_names_the_problem(value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        tri.forward(value)  # type: ignore[arg-type]


def test_bad_cluster_input_names_the_variable() -> None:
    with pytest.raises(ValueError, match=r"C\[8\] = nan \(beta\) is not finite"):
        tri.inverse([0, 0, 0, 0, 0, 0, 2, 2, float("nan")])


def test_unknown_cluster_lists_known_ones() -> None:
    with pytest.raises(KeyError, match=r"unknown cluster 'hexagram'; known clusters: .*triangle"):
        cs.cluster("hexagram")
    with pytest.raises(ValueError, match="cluster 'triangle' has 3 robots, not n = 4"):
        cs.cluster("triangle", n=4)
    assert cs.cluster("triangle", n=3) is tri
