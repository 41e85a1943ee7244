"""Properties of every built-in cluster definition, and known values of the pair, leader triangle and square.

The property tests run over ``clusterspace.clusters.available()``, so a newly registered definition is
checked without touching this file: round trips, J·J⁻¹ = I, both Jacobians against finite differences,
rigid-motion invariance, batch = loop, input validation.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

import clusterspace as cs
from clusterspace.clusters import ClusterDefinition, available
from helpers import assert_close, central_difference, coordinate, rigid_motion, robot_angular, yaw

SIZES = {"polygon": (4, 7)}   # definitions sized by n: the sizes to test
NAMES = tuple(f"{name}:{n}" if name in SIZES else name
              for name in available() for n in SIZES.get(name, (None,)))


def get(label: str) -> ClusterDefinition:
    """The definition a test label names: ``"pair"``, or ``"polygon:4"`` for a sized one."""
    name, _, n = label.partition(":")
    return cs.cluster(name, n=int(n) if n else None)

Array = NDArray[np.float64]

def well_conditioned(defn: ClusterDefinition, R: Array, margin: float) -> bool:
    """True if ``R`` is at least ``margin`` away from ``defn``'s singularities, in a definition-free sense.

    Two tests, neither of which knows the definition's formulas:

    - every pair of robots is at least ``margin`` (m) apart, and
    - no angular cluster variable turns faster than ``1/margin`` (rad/m) when a robot moves. Every planar
      kinematic singularity makes some angle undefined (an ``atan2`` of a vanishing vector); near one
      that angle's derivative grows like one over the vanishing distance, so this bounds that distance
      from below by roughly ``margin``. Length-like variables are not bounded (an area's derivative is a
      length, large but harmless).
    """
    positions = R.reshape(defn.n_robots, 3)[:, :2]
    gaps = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    gaps[np.diag_indices(defn.n_robots)] = np.inf
    if gaps.min() < margin:
        return False
    try:
        J = defn.jacobian(R)
    except cs.SingularConfigurationError:
        return False
    position_columns = ~robot_angular(defn.n_robots)
    sensitivity = np.abs(J[defn.angular][:, position_columns])
    return bool(sensitivity.max() <= 1.0 / margin)


def robot_poses(defn: ClusterDefinition, margin: float = 0.3) -> st.SearchStrategy[Array]:
    """Robot poses ``(3n,)`` of ``defn.n_robots`` robots, well away from the definition's singularities."""
    return (st.tuples(*([coordinate, coordinate, yaw] * defn.n_robots)).map(np.array)
            .filter(lambda R: well_conditioned(defn, R, margin)))


def cluster_states(defn: ClusterDefinition, margin: float = 0.3) -> st.SearchStrategy[Array]:
    """Cluster states ``(3n,)`` of non-singular formations, angles shifted by whole turns (unwrapped)."""
    turns = st.lists(st.integers(-1, 1), min_size=defn.size, max_size=defn.size).map(np.array)

    def build(args: tuple[Array, NDArray[np.int64]]) -> Array:
        R, k = args
        C = defn.forward(R)
        shifted: Array = C + np.where(defn.angular, 2 * math.pi * k, 0.0)
        return shifted

    return st.tuples(robot_poses(defn, margin), turns).map(build)




# -- every built-in definition ------------------------------------------------------------------------

def test_the_new_definitions_are_registered() -> None:
    assert {"pair", "triangle", "triangle_leader", "square"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_variables_follow_the_common_layout(name: str) -> None:
    defn = get(name)
    n = defn.n_robots
    assert defn.name == name.partition(":")[0]
    assert get(name) is defn  # built once
    assert defn.variables[:3] == ("xc", "yc", "thetac")
    assert defn.heading_variables == tuple(f"phi{i}" for i in range(1, n + 1))
    assert defn.units[:3 + n] == ("m", "m") + ("rad",) * (1 + n)
    assert defn.shape_variables == defn.variables[3 + n:]
    assert set(defn.units) <= {"m", "rad"}


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_inverse_of_forward_is_identity(name: str, data: st.DataObject) -> None:
    defn = get(name)
    R = data.draw(robot_poses(defn))
    assert_close(defn.inverse(defn.forward(R)), R, atol=1e-9, angular=robot_angular(defn.n_robots))


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_forward_of_inverse_is_identity(name: str, data: st.DataObject) -> None:
    defn = get(name)
    C = data.draw(cluster_states(defn))
    assert_close(defn.forward(defn.inverse(C)), C, atol=1e-9, angular=defn.angular)


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_relative_yaw_is_yaw_plus_theta_c(name: str, data: st.DataObject) -> None:
    """φi = θi + θc in every definition (θc clockwise from +y, φi counter-clockwise from X_c)."""
    defn = get(name)
    R = data.draw(robot_poses(defn))
    C = defn.forward(R)
    n = defn.n_robots
    assert_close(C[3:3 + n], R[2::3] + C[2], atol=1e-9, angular=True)


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_jacobian_times_inverse_jacobian_is_identity(name: str, data: st.DataObject) -> None:
    defn = get(name)
    R = data.draw(robot_poses(defn))
    product = defn.jacobian(R) @ defn.inverse_jacobian(defn.forward(R))
    assert_close(product, np.eye(defn.size), atol=1e-8)


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_jacobian_matches_finite_differences(name: str, data: st.DataObject) -> None:
    defn = get(name)
    R = data.draw(robot_poses(defn))
    numeric = central_difference(defn.forward, R, defn.angular)
    assert_close(defn.jacobian(R), numeric, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data())
def test_inverse_jacobian_matches_finite_differences(name: str, data: st.DataObject) -> None:
    defn = get(name)
    C = data.draw(cluster_states(defn))
    numeric = central_difference(defn.inverse, C, robot_angular(defn.n_robots))
    assert_close(defn.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("name", NAMES)
@given(data=st.data(), alpha=st.floats(-math.pi, math.pi), dx=st.floats(-20, 20), dy=st.floats(-20, 20))
def test_rigid_motion_moves_pose_and_keeps_shape_and_relative_yaws(
        name: str, data: st.DataObject, alpha: float, dx: float, dy: float) -> None:
    defn = get(name)
    R = data.draw(robot_poses(defn))
    C = defn.forward(R)
    Cm = defn.forward(rigid_motion(R, alpha, (dx, dy)))
    # φi and the shape are invariant ...
    assert_close(Cm[3:], C[3:], atol=1e-8, angular=defn.angular[3:])
    # ... the cluster position moves with the formation and θc (clockwise) turns by -α.
    c, s = math.cos(alpha), math.sin(alpha)
    assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
    assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)


@pytest.mark.parametrize("name", NAMES)
def test_batch_equals_loop_for_every_function(name: str) -> None:
    defn = get(name)
    R = np.random.default_rng(7).uniform(-5, 5, size=(3, 4, defn.size))
    C = defn.forward(R)
    for fn, x in ((defn.forward, R), (defn.inverse, C), (defn.jacobian, R),
                  (defn.inverse_jacobian, C), (defn.condition_number, R)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(4)] for i in range(3)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-12, rtol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_bad_shapes_and_values_raise_value_error(name: str) -> None:
    defn = get(name)
    n = defn.size
    for fn in (defn.forward, defn.inverse, defn.jacobian, defn.inverse_jacobian, defn.condition_number):
        for bad in (np.zeros(n - 1), np.zeros((2, n + 1)), 1.0):
            with pytest.raises(ValueError, match=rf"shape \(\.\.\., {n}\)"):
                fn(bad)
    nan_robots = np.ones(n)
    nan_robots[n - 1] = np.nan
    with pytest.raises(ValueError, match=rf"theta{defn.n_robots}.*not finite"):
        defn.forward(nan_robots)
    nan_cluster = np.ones(n)
    nan_cluster[n - 1] = np.inf
    with pytest.raises(ValueError, match=rf"{defn.variables[-1]}.*not finite"):
        defn.inverse(nan_cluster)


# -- singular configurations, per definition -----------------------------------------------------------

SINGULAR_ROBOTS = [
    ("pair", [1, 1, 0, 1, 1, 2], "d = 0"),
    ("triangle_leader", [1, 1, 0, 1, 1, 0, 3, 0, 0], "p = 0"),
    ("triangle_leader", [1, 1, 0, 4, 0, 0, 1, 1, 0], "q = 0"),
    ("triangle_leader", [0, 0, 0, -1, 0, 0, 1, 0, 0], "midpoint of robots 2 and 3 at robot 1"),
    ("triangle_leader", [0, 0, 0, -1, 2, 0, 1, -2, 0], "midpoint of robots 2 and 3 at robot 1"),
    ("square", [0, 0, 0, 1, 0, 0, -1, 1, 0, 0, -1, 0], "r1 = 0"),
    ("square", [1, 0, 0, 0, 0, 0, -1, 1, 0, 0, -1, 0], "r2 = 0"),
    ("square", [1, 0, 0, -1, 1, 0, 0, 0, 0, 0, -1, 0], "r3 = 0"),
]

SINGULAR_STATES = [
    ("pair", [0, 0, 0, 0, 0, 0], "d <= 0"),
    ("pair", [0, 0, 1, 0, 0, -1], "d <= 0"),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 0, 2, 1], "p <= 0"),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 2, -1, 1], "q <= 0"),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 2, 2, math.pi], "midpoint of robots 2 and 3 at robot 1"),
    ("square", [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 2], "r1 <= 0"),
    ("square", [0, 0, 0, 0, 0, 0, 0, 1, -1, 1, 1, 2], "r2 <= 0"),
    ("square", [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0, 2], "r3 <= 0"),
]


@pytest.mark.parametrize(("name", "R", "condition"), SINGULAR_ROBOTS)
def test_singular_robot_configurations_raise(name: str, R: list[float], condition: str) -> None:
    defn = get(name)
    for fn in (defn.forward, defn.jacobian, defn.condition_number):
        with pytest.raises(cs.SingularConfigurationError, match=re.escape(condition)):
            fn(R)


@pytest.mark.parametrize(("name", "C", "condition"), SINGULAR_STATES)
def test_singular_cluster_states_raise(name: str, C: list[float], condition: str) -> None:
    defn = get(name)
    for fn in (defn.inverse, defn.inverse_jacobian):
        with pytest.raises(cs.SingularConfigurationError, match=re.escape(condition)):
            fn(C)


@pytest.mark.parametrize(("name", "R", "condition"), SINGULAR_ROBOTS)
def test_condition_number_grows_toward_singularity(name: str, R: list[float], condition: str) -> None:
    defn = get(name)
    singular = np.array(R, dtype=float)
    direction = np.random.default_rng(3).normal(size=singular.size)
    far = defn.condition_number(singular + 0.5 * direction)
    near = defn.condition_number(singular + 1e-5 * direction)
    assert near > 1e3 * far


# -- pair ----------------------------------------------------------------------------------------------

pair = cs.cluster("pair")


def test_pair_known_values_midpoint_and_separation() -> None:
    R = np.array([3.0, 1.0, 0.0, 1.0, 1.0, math.pi / 2])  # robot 1 due +x of the midpoint (2, 1)
    C = pair.forward(R)
    assert_close(C, [2, 1, math.pi / 2, math.pi / 2, math.pi, 2], atol=1e-12, angular=pair.angular)
    assert_close(pair.inverse(C), R, atol=1e-12, angular=robot_angular(pair.n_robots))


def test_pair_theta_c_zero_puts_robot_1_due_plus_y() -> None:
    R = pair.inverse([0.5, -1.0, 0.0, 0.2, -0.3, 4.0])
    assert_close(R, [0.5, 1.0, 0.2, 0.5, -3.0, -0.3], atol=1e-12)


# -- leader-follower triangle ---------------------------------------------------------------------------

leader = cs.cluster("triangle_leader")
tri = cs.cluster("triangle")


def test_triangle_leader_known_values() -> None:
    # Equilateral, side 2, robot 1 at (1, 2), robots 2 and 3 due +y of it; robot 3 left of 1 -> 2.
    h = math.sqrt(3)
    R = np.array([1.0, 2.0, 0.1, 2.0, 2.0 + h, 0.2, 0.0, 2.0 + h, -0.3])
    C = leader.forward(R)
    assert_close(C, [1, 2, 0, 0.1, 0.2, -0.3, 2, 2, math.pi / 3], atol=1e-12)
    assert_close(leader.inverse(C), R, atol=1e-12, angular=robot_angular(leader.n_robots))


def test_triangle_leader_theta_c_is_clockwise_from_plus_y() -> None:
    # Followers due +x of the leader: θc = atan2(+, 0) = +π/2.
    R = np.array([0.0, 0.0, 0.0, 2.0, -1.0, 0.0, 2.0, 1.0, 0.0])
    C = leader.forward(R)
    assert C[2] == pytest.approx(math.pi / 2)
    assert C[8] == pytest.approx(2 * math.atan2(1, 2))


@given(robot_poses(tri))
def test_triangle_leader_shares_the_triangle_shape_and_flips_its_median(R: Array) -> None:
    """Same (p, q, β) as the paper's triangle; the frame sits at robot 1 and θc differs by π.

    The triangle's Y_c points from the centroid to robot 1, the leader's from robot 1 to the midpoint of
    robots 2 and 3: the same median line, opposite directions.
    """
    C_leader, C_tri = leader.forward(R), tri.forward(R)
    assert_close(C_leader[6:], C_tri[6:], atol=1e-9, angular=tri.angular[6:])
    assert_close(C_leader[:2], R[:2], atol=1e-12)
    assert_close(C_leader[2], C_tri[2] + math.pi, atol=1e-9, angular=True)


# -- square ---------------------------------------------------------------------------------------------

square = cs.cluster("square")
S = 2.0
A = S / math.sqrt(2)
# A regular square of side 2 m around the origin, robots counter-clockwise, robot 1 due +y (θc = 0).
REGULAR_SQUARE = np.array([0.0, A, 0.0, -A, 0.0, 0.0, 0.0, -A, 0.0, A, 0.0, 0.0])


def test_square_known_values_of_the_regular_square() -> None:
    C = square.forward(REGULAR_SQUARE)
    assert_close(C, [0, 0, 0, 0, 0, 0, 0, A, A, math.pi / 2, A, math.pi], atol=1e-12,
                 angular=square.angular)
    assert_close(square.inverse(C), REGULAR_SQUARE, atol=1e-12, angular=robot_angular(square.n_robots))


def test_square_theta_c_is_clockwise_from_plus_y_and_shifts_the_centroid() -> None:
    R = rigid_motion(REGULAR_SQUARE, -math.pi / 2, (3.0, -1.0))  # robot 1 now due +x of (3, -1)
    C = square.forward(R)
    assert R[0] == pytest.approx(3.0 + A)
    assert_close(C[:3], [3.0, -1.0, math.pi / 2], atol=1e-12)
    assert_close(C[7:], [A, A, math.pi / 2, A, math.pi], atol=1e-12, angular=square.angular[7:])


def test_square_robot_4_is_fixed_by_the_centroid() -> None:
    C = np.array([1.0, -2.0, 0.3, 0, 0, 0, 0, 1.5, 2.0, 1.0, 0.5, -2.5])
    R = square.inverse(C)
    assert_close(R[0::3].mean(), 1.0, atol=1e-12)
    assert_close(R[1::3].mean(), -2.0, atol=1e-12)


def test_square_robot_4_at_the_centroid_is_not_singular() -> None:
    R = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0])
    C = square.forward(R)
    assert_close(square.inverse(C), R, atol=1e-12, angular=robot_angular(square.n_robots))
    assert_close(square.jacobian(R) @ square.inverse_jacobian(C), np.eye(12), atol=1e-12)
