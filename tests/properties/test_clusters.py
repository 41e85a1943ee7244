"""Properties of every cluster: each built-in, ``polygon(n)`` at several sizes, and the two user clusters
of the tutorial (``docs/clusters.md``: ``leader`` with a closed-form inverse, ``sides`` solved by Newton).

Over each of them: the common variable layout; batch broadcasting and batch = loop; round trips both
ways; both Jacobians against central differences; J·J⁻¹ = I; rigid-motion covariance; the compiled
functions of the ABI (``jacobian_norm2`` = ‖J‖²_F, ``apply`` = J⁻¹u with ‖J⁻¹‖²_F, the simulation's
``robot_velocity``) against the matrices, and against the same source run as Python; the singularity
code and message at a configuration of every named condition; read-only, strided and broadcast inputs;
NaN and inf rejected with the entry's label.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

import clusterspace as cs
from clusterspace._jit import JIT, function_at, kernel
from clusterspace.clusters import ClusterDefinition, abi, polygon, user
from helpers import assert_close, central_difference, rigid_motion, robot_angular, tutorial

Array = NDArray[np.float64]

POLYGON_SIZES = (3, 4, 6, 12)
BUILT_IN = ("pair", "triangle", "triangle_leader", "square", *(f"polygon:{n}" for n in POLYGON_SIZES))
TUTORIAL = ("leader", "sides")
LABELS = (*BUILT_IN, *TUTORIAL)


def get(label: str) -> ClusterDefinition:
    """The definition a test label names: ``"pair"``, ``"polygon:6"``, or a tutorial cluster."""
    if label in TUTORIAL:
        definition: ClusterDefinition = tutorial()[label]
        return definition
    name, _, n = label.partition(":")
    return cs.cluster(name, n=int(n) if n else None)


# -- configurations away from the singularities --------------------------------------------------------

def well_conditioned(defn: ClusterDefinition, R: Array, margin: float) -> bool:
    """Whether ``R`` is about ``margin`` or more from ``defn``'s singularities, judged without its formulas:
    every two robots at least ``margin`` (m) apart, and no angular cluster variable turning faster than
    ``1/margin`` (rad/m) as a robot moves (a planar singularity leaves an angle undefined, the ``atan2`` of
    a vanishing vector, whose derivative grows like one over that vector's length)."""
    positions = R.reshape(defn.n_robots, 3)[:, :2]
    gaps = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    gaps[np.diag_indices(defn.n_robots)] = np.inf
    if gaps.min() < margin:
        return False
    with np.errstate(all="ignore"):
        J = defn.raw_jacobian(R)
    sensitivity = np.abs(J[defn.angular][:, ~robot_angular(defn.n_robots)])
    return bool(np.isfinite(J).all() and sensitivity.max() <= 1.0 / margin)


def counter_clockwise(R: Array) -> bool:
    """``sides`` (Newton from a counter-clockwise guess): robots 1-2-3 counter-clockwise with an area of
    1 m² or more, no side under 0.5 m and robot 1 at least 0.5/3 m from the centroid, so that the inverse
    returns these very poses."""
    a, b = R[3:5] - R[0:2], R[6:8] - R[0:2]
    area = (a[0] * b[1] - a[1] * b[0]) / 2
    sides = (np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(b - a))
    return bool(area > 1.0 and min(sides) > 0.5 and np.linalg.norm(a + b) > 0.5)


#: Extra conditions on the poses of a cluster: (coordinate bound in m, predicate).
EXTRA: dict[str, tuple[float, Callable[[Array], bool]]] = {"sides": (5.0, counter_clockwise)}


@functools.cache
def robot_poses(label: str, margin: float = 0.3) -> st.SearchStrategy[Array]:
    """Robot poses ``(3n,)`` of the cluster ``label``, well away from its singularities."""
    defn = get(label)
    bound, extra = EXTRA.get(label, (10.0, lambda R: True))
    coordinate = st.floats(-bound, bound)
    heading = st.floats(-4 * math.pi, 4 * math.pi)
    return (st.tuples(*[coordinate, coordinate, heading] * defn.n_robots).map(np.array)
            .filter(lambda R: extra(R) and well_conditioned(defn, R, margin)))


@functools.cache
def cluster_states(label: str, margin: float = 0.3) -> st.SearchStrategy[Array]:
    """Cluster states ``(3n,)`` of those poses, each angle shifted by -1, 0 or 1 turns (unwrapped)."""
    defn = get(label)
    turns = st.lists(st.integers(-1, 1), min_size=defn.size, max_size=defn.size).map(np.array)
    return st.tuples(robot_poses(label, margin), turns).map(
        lambda args: defn.forward(args[0]) + np.where(defn.angular, 2 * math.pi * args[1], 0.0))


def sample_poses(label: str, shape: tuple[int, ...], seed: int) -> Array:
    """Robot poses ``(*shape, 3n)`` drawn as :func:`robot_poses` does, from a seeded generator."""
    defn = get(label)
    bound, extra = EXTRA.get(label, (10.0, lambda R: True))
    rng = np.random.default_rng(seed)
    out: list[Array] = []
    while len(out) < math.prod(shape):
        R = rng.uniform(-bound, bound, defn.size)
        R[2::3] = rng.uniform(-4 * math.pi, 4 * math.pi, defn.n_robots)
        if extra(R) and well_conditioned(defn, R, 0.3):
            out.append(R)
    return np.array(out).reshape(*shape, defn.size)


# -- the layout ---------------------------------------------------------------------------------------

def test_every_cluster_is_tested() -> None:
    built_in = set(cs.clusters.available()) - set(user.registered())
    assert built_in == {label.partition(":")[0] for label in BUILT_IN}
    assert get("leader").closed_form_inverse
    assert not get("sides").closed_form_inverse


@pytest.mark.parametrize("label", LABELS)
def test_variables_follow_the_common_layout(label: str) -> None:
    defn = get(label)
    n = defn.n_robots
    assert get(label) is defn  # built once
    assert defn.size == 3 * n == len(defn.variables) == len(defn.units)
    assert defn.variables[:3] == ("xc", "yc", "thetac")
    assert defn.heading_variables == tuple(f"phi{i}" for i in range(1, n + 1))
    assert defn.units[:3 + n] == ("m", "m") + ("rad",) * (1 + n)
    assert defn.shape_variables == defn.variables[3 + n:]
    assert defn.robot_labels == tuple(f"{v}{i}" for i in range(1, n + 1) for v in ("x", "y", "theta"))
    assert list(defn.angular) == [u == "rad" for u in defn.units]
    assert [defn.index(v) for v in defn.variables] == list(range(defn.size))
    with pytest.raises(KeyError, match=f"has no variable 'nope'; its variables are {defn.variables[0]}"):
        defn.index("nope")
    assert defn.robot_conditions
    assert defn.closed_form_inverse == (defn.newton_guess is None)


# -- batches ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("label", LABELS)
@pytest.mark.parametrize("shape", [(), (1,), (4,), (2, 3), (0,), (2, 0)], ids=str)
def test_batch_shapes_broadcast(label: str, shape: tuple[int, ...]) -> None:
    defn = get(label)
    m = defn.size
    R = sample_poses(label, shape, seed=1)
    C = defn.forward(R)
    assert C.shape == (*shape, m)
    assert defn.inverse(C).shape == (*shape, m)
    assert defn.jacobian(R).shape == (*shape, m, m)
    assert defn.inverse_jacobian(C).shape == (*shape, m, m)
    assert defn.condition_number(R).shape == shape
    raw, residual = defn.raw_inverse(C)
    assert raw.shape == (*shape, m)
    assert residual.shape == shape
    for _, mask in (*defn.robot_singularities(R), *defn.cluster_singularities(C)):
        assert mask.shape == shape
        assert not mask.any()
    # One guess serves a batch of states; a batch of guesses one state.
    assert defn.inverse_from(C, R.reshape(-1, m)[0] if R.size else np.zeros(m)).shape == (*shape, m)
    if shape and math.prod(shape):
        assert defn.inverse_from(C.reshape(-1, m)[0], R).shape == (*shape, m)


@pytest.mark.parametrize("label", LABELS)
def test_batch_equals_loop_for_every_function(label: str) -> None:
    defn = get(label)
    R = sample_poses(label, (2, 3), seed=7)
    C = defn.forward(R)
    for fn, x in ((defn.forward, R), (defn.inverse, C), (defn.jacobian, R),
                  (defn.inverse_jacobian, C), (defn.condition_number, R)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(3)] for i in range(2)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-12, rtol=1e-12)


# -- round trips and Jacobians ------------------------------------------------------------------------

@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_inverse_of_forward_is_identity(label: str, data: st.DataObject) -> None:
    defn = get(label)
    R = data.draw(robot_poses(label))
    C = defn.forward(R)
    assert np.all((C[defn.angular] >= -math.pi) & (C[defn.angular] < math.pi))
    back = defn.inverse(C)
    assert np.all((back[2::3] >= -math.pi) & (back[2::3] < math.pi))
    assert_close(back, R, atol=1e-9, angular=robot_angular(defn.n_robots))


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_forward_of_inverse_is_identity(label: str, data: st.DataObject) -> None:
    defn = get(label)
    C = data.draw(cluster_states(label))
    assert_close(defn.forward(defn.inverse(C)), C, atol=1e-9, angular=defn.angular)
    _, residual = defn.raw_inverse(C)
    assert residual <= (0.0 if defn.closed_form_inverse else 1e-12 * max(1.0, np.abs(C).max()))


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_relative_yaw_is_yaw_plus_theta_c(label: str, data: st.DataObject) -> None:
    """φi = θi + θc in every cluster (θc clockwise from +y, φi counter-clockwise from X_c)."""
    defn = get(label)
    R = data.draw(robot_poses(label))
    C = defn.forward(R)
    assert_close(C[3:3 + defn.n_robots], R[2::3] + C[2], atol=1e-9, angular=True)


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_jacobian_matches_finite_differences(label: str, data: st.DataObject) -> None:
    defn = get(label)
    R = data.draw(robot_poses(label))
    assert_close(defn.jacobian(R), central_difference(defn.forward, R, defn.angular), atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_inverse_jacobian_matches_finite_differences(label: str, data: st.DataObject) -> None:
    defn = get(label)
    C = data.draw(cluster_states(label))
    # Newton's inverse is exact only to its tolerance: difference it over a wider step.
    h = 1e-6 if defn.closed_form_inverse else 1e-5
    numeric = central_difference(defn.inverse, C, robot_angular(defn.n_robots), h)
    assert_close(defn.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_jacobian_times_inverse_jacobian_is_identity(label: str, data: st.DataObject) -> None:
    defn = get(label)
    R = data.draw(robot_poses(label))
    C = defn.forward(R)
    eye = np.eye(defn.size)
    assert_close(defn.jacobian(R) @ defn.inverse_jacobian(C), eye, atol=1e-8)
    assert_close(defn.inverse_jacobian(C) @ defn.jacobian(R), eye, atol=1e-8)


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data(), alpha=st.floats(-math.pi, math.pi), dx=st.floats(-20, 20), dy=st.floats(-20, 20))
def test_rigid_motion_moves_the_frame_and_keeps_shape_and_relative_yaws(
        label: str, data: st.DataObject, alpha: float, dx: float, dy: float) -> None:
    defn = get(label)
    R = data.draw(robot_poses(label))
    C, Cm = defn.forward(R), defn.forward(rigid_motion(R, alpha, (dx, dy)))
    assert_close(Cm[3:], C[3:], atol=1e-8, angular=defn.angular[3:])   # φi and the shape
    c, s = math.cos(alpha), math.sin(alpha)
    assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
    assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)        # θc is clockwise


# -- the compiled functions of the ABI ----------------------------------------------------------------

_norm2_at = function_at(abi.NORM2)
_apply_at = function_at(abi.APPLY)


@kernel()
def _norm2(address: Any, R: Array) -> float:
    return _norm2_at(address)(R)  # type: ignore[no-any-return]


@kernel()
def _apply(address: Any, R: Array, C: Array, u: Array, out: Array) -> float:
    return _apply_at(address)(R, C, u, out)  # type: ignore[no-any-return]


@pytest.mark.parametrize("label", LABELS)
@given(data=st.data())
def test_fused_functions_equal_the_matrices(label: str, data: st.DataObject) -> None:
    """``jacobian_norm2`` = ‖J‖²_F; ``apply`` = J⁻¹u, returning ‖J⁻¹‖²_F (closed forms); and the
    simulation's ``robot_velocity`` = J⁻¹u with κ_F = ‖J‖_F ‖J⁻¹‖_F (every cluster, Newton's too)."""
    defn = get(label)
    R = data.draw(robot_poses(label))
    u = data.draw(st.lists(st.floats(-2, 2), min_size=defn.size, max_size=defn.size).map(np.array))
    C = defn.raw_forward(R)
    J = defn.jacobian(R)
    Ji = np.linalg.inv(J) if not defn.closed_form_inverse else defn.inverse_jacobian(C)
    norm2, inverse_norm2 = float(np.sum(J * J)), float(np.sum(Ji * Ji))
    assert math.isclose(_norm2(defn.kinematics.jacobian_norm2, R), norm2, rel_tol=1e-12)
    if defn.closed_form_inverse:
        out = np.full(defn.size, np.nan)
        assert math.isclose(_apply(defn.kinematics.apply, R, C, u, out), inverse_norm2, rel_tol=1e-12)
        assert_close(out, Ji @ u, atol=1e-12, rtol=1e-12)
    out = np.full(defn.size, np.nan)
    condition = abi.robot_velocity(defn.kinematics, R, C, u, out, np.empty(abi.work_size(defn.size)))
    assert_close(out, Ji @ u, atol=1e-9, rtol=1e-9)
    assert math.isclose(condition, math.sqrt(norm2 * inverse_norm2), rel_tol=1e-9)


@pytest.mark.parametrize("label", LABELS)
def test_compiled_functions_equal_their_source_run_as_python(label: str) -> None:
    """Each compiled function against the same Python source (a numba C callback calls its Python
    function when called from Python)."""
    defn = get(label)
    f, m = defn.functions, defn.size
    for R in sample_poses(label, (4,), seed=11):
        C = defn.raw_forward(R)
        out, J, Ji = np.empty(m), np.empty((m, m)), np.empty((m, m))
        f.forward(R, out)
        assert_close(out, C, atol=1e-12, rtol=1e-12)
        f.jacobian(R, J)
        assert_close(J, defn.raw_jacobian(R), atol=1e-12, rtol=1e-12)
        assert math.isclose(f.jacobian_norm2(R), _norm2(defn.kinematics.jacobian_norm2, R), rel_tol=1e-12)
        assert f.robot_singular(R) == 0
        assert f.cluster_singular(C) == 0
        if defn.closed_form_inverse:
            assert f.inverse(C, R, out) == 0.0
            assert_close(out, defn.raw_inverse(C)[0], atol=1e-12, rtol=1e-12)
            f.inverse_jacobian(C, R, Ji)
            assert_close(Ji, defn.raw_inverse_jacobian(C), atol=1e-12, rtol=1e-12)
            u = np.linspace(-1.0, 1.0, m)
            compiled = np.empty(m)
            assert math.isclose(f.apply(R, C, u, out), _apply(defn.kinematics.apply, R, C, u, compiled),
                                rel_tol=1e-12)
            assert_close(out, compiled, atol=1e-12, rtol=1e-12)
        else:
            assert f.inverse is f.inverse_jacobian is f.apply is None
            assert defn.kinematics.inverse == (0 if JIT else None)


# -- singular configurations ---------------------------------------------------------------------------

def _at_centroid(n: int, robot: int) -> list[float]:
    """Poses of ``n`` robots with ``robot`` (1-based) on the centroid of all (so on that of the others)."""
    R = sample_poses(f"polygon:{n}", (), seed=robot).copy()
    P = R.reshape(n, 3)[:, :2]
    others = [i for i in range(n) if i != robot - 1]
    R[3 * (robot - 1):3 * (robot - 1) + 2] = P[others].mean(axis=0)
    return R.tolist()


def _radius(n: int, robot: int, value: float) -> list[float]:
    C = np.array([0.5, -1.0, 0.3, *np.zeros(n), *polygon.regular_shape(n, 1.0)])
    C[polygon.definition(n).index(f"r{robot}")] = value
    return C.tolist()


#: (label, robot poses, the code robot_singular gives: 1 + the index of the condition that holds).
SINGULAR_ROBOTS: list[tuple[str, list[float], int]] = [
    ("pair", [1, 1, 0, 1, 1, 2], 1),
    ("triangle", [1, 1, 0, 1, 1, 0, 3, 0, 0], 1),
    ("triangle", [1, 1, 0, 4, 0, 0, 1, 1, 0], 2),
    ("triangle", [0, 0, 0, -1, 0, 0, 1, 0, 0], 3),
    ("triangle_leader", [1, 1, 0, 1, 1, 0, 3, 0, 0], 1),
    ("triangle_leader", [1, 1, 0, 4, 0, 0, 1, 1, 0], 2),
    ("triangle_leader", [0, 0, 0, -1, 0, 0, 1, 0, 0], 3),
    ("triangle_leader", [0, 0, 0, -1, 2, 0, 1, -2, 0], 3),
    ("square", [0, 0, 0, 1, 0, 0, -1, 1, 0, 0, -1, 0], 1),
    ("square", [1, 0, 0, 0, 0, 0, -1, 1, 0, 0, -1, 0], 2),
    ("square", [1, 0, 0, -1, 1, 0, 0, 0, 0, 0, -1, 0], 3),
    *((f"polygon:{n}", _at_centroid(n, k), k) for n in POLYGON_SIZES for k in range(1, n)),
    ("leader", [0, 0, 0, 0, 0, 0, 1, 1, 0], 1),
    ("sides", [0, 0, 0, -1, 0, 0, 1, 0, 0], 1),          # robot 1 at the centroid (and collinear)
    ("sides", [0, 0, 0, 1, 0, 0, 3, 0, 0], 2),           # collinear only
]

#: (label, cluster state, the code cluster_singular gives).
SINGULAR_STATES: list[tuple[str, list[float], int]] = [
    ("pair", [0, 0, 0, 0, 0, 0], 1),
    ("pair", [0, 0, 1, 0, 0, -1], 1),
    ("triangle", [0, 0, 0, 0, 0, 0, 0, 2, 1], 1),
    ("triangle", [0, 0, 0, 0, 0, 0, -1, 2, 1], 1),
    ("triangle", [0, 0, 0, 0, 0, 0, 2, 0, 1], 2),
    ("triangle", [0, 0, 0, 0, 0, 0, 2, 2, math.pi], 3),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 0, 2, 1], 1),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 2, -1, 1], 2),
    ("triangle_leader", [0, 0, 0, 0, 0, 0, 2, 2, math.pi], 3),
    ("square", [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 2], 1),
    ("square", [0, 0, 0, 0, 0, 0, 0, 1, -1, 1, 1, 2], 2),
    ("square", [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0, 2], 3),
    *((f"polygon:{n}", _radius(n, k, -0.5 * (k % 2)), k) for n in POLYGON_SIZES for k in range(1, n)),
    ("leader", [0, 0, 0, 0, 0, 0, 0, 1, 1], 1),
    ("leader", [0, 0, 0, 0, 0, 0, -1, 1, 1], 1),
]


@pytest.mark.parametrize("label", LABELS)
def test_every_named_condition_has_a_singular_configuration_below(label: str) -> None:
    defn = get(label)
    assert sorted({code for name, _, code in SINGULAR_ROBOTS if name == label}) == list(
        range(1, len(defn.robot_conditions) + 1))
    assert sorted({code for name, _, code in SINGULAR_STATES if name == label}) == list(
        range(1, len(defn.cluster_conditions) + 1))


def _masks(pairs: list[tuple[str, NDArray[np.bool_]]], conditions: tuple[str, ...]) -> list[bool]:
    assert [c for c, _ in pairs] == list(conditions)
    return [bool(mask) for _, mask in pairs]


def _ids(cases: list[tuple[str, list[float], int]]) -> list[str]:
    return [f"{label}-{code}" for label, _, code in cases]


@pytest.mark.parametrize(("label", "R", "code"), SINGULAR_ROBOTS, ids=_ids(SINGULAR_ROBOTS))
def test_singular_robot_configurations_are_named(label: str, R: list[float], code: int) -> None:
    defn = get(label)
    condition = defn.robot_conditions[code - 1]
    assert _masks(defn.robot_singularities(R), defn.robot_conditions) == [
        k + 1 == code for k in range(len(defn.robot_conditions))]
    for fn in (defn.forward, defn.jacobian, defn.condition_number, defn.check_robots):
        with pytest.raises(cs.SingularConfigurationError) as info:
            fn(R)
        assert str(info.value) == f"singular {defn.name} configuration: {condition}"
        assert isinstance(info.value, ValueError)
    # In a batch, the first singular row is named by its index.
    batch = np.broadcast_to(sample_poses(label, (), seed=2), (2, 3, defn.size)).copy()
    batch[1, 2] = R
    with pytest.raises(cs.SingularConfigurationError,
                       match=re.escape(f": {condition} at batch index [1, 2]")):
        defn.forward(batch)
    codes = [[k + 1 for k, (_, mask) in enumerate(defn.robot_singularities(batch)) if mask[i, j]]
             for i in range(2) for j in range(3)]
    assert codes == [[]] * 5 + [[code]]


@pytest.mark.parametrize(("label", "C", "code"), SINGULAR_STATES, ids=_ids(SINGULAR_STATES))
def test_singular_cluster_states_are_named(label: str, C: list[float], code: int) -> None:
    defn = get(label)
    condition = defn.cluster_conditions[code - 1]
    assert _masks(defn.cluster_singularities(C), defn.cluster_conditions) == [
        k + 1 == code for k in range(len(defn.cluster_conditions))]
    for fn in (defn.inverse, defn.inverse_jacobian, defn.check_cluster,
               lambda C: defn.inverse_from(C, np.zeros(defn.size))):
        with pytest.raises(cs.SingularConfigurationError) as info:
            fn(C)
        assert str(info.value) == f"singular {defn.name} cluster state: {condition}"
    batch = np.broadcast_to(defn.forward(sample_poses(label, (), seed=2)), (4, defn.size)).copy()
    batch[3] = C
    with pytest.raises(cs.SingularConfigurationError, match=re.escape(f": {condition} at batch index [3]")):
        defn.inverse(batch)


@pytest.mark.parametrize(("label", "R", "code"), SINGULAR_ROBOTS, ids=_ids(SINGULAR_ROBOTS))
def test_condition_number_grows_toward_singularity(label: str, R: list[float], code: int) -> None:
    defn = get(label)
    singular = np.array(R, dtype=float)
    direction = np.random.default_rng(3).normal(size=singular.size)
    far = defn.condition_number(singular + 0.5 * direction)
    near = defn.condition_number(singular + 1e-5 * direction)
    assert near > 1e3 * far


# -- inputs --------------------------------------------------------------------------------------------

def _robot_methods(defn: ClusterDefinition) -> list[Callable[[Any], Any]]:
    return [defn.forward, defn.jacobian, defn.condition_number, defn.check_robots, defn.raw_forward,
            defn.raw_jacobian, lambda R: defn.robot_singularities(R)[0][1]]


def _cluster_methods(defn: ClusterDefinition, guess: Array) -> list[Callable[[Any], Any]]:
    return [defn.inverse, defn.inverse_jacobian, defn.check_cluster, lambda C: defn.inverse_from(C, guess),
            lambda C: defn.raw_inverse(C)[0], defn.raw_inverse_jacobian]


def _views(x: Array) -> list[Array]:
    """``x (k, m)`` as a read-only array, a strided view, a Fortran-ordered copy and a broadcast row."""
    readonly = x.copy()
    readonly.setflags(write=False)
    wide = np.zeros((x.shape[0], 2 * x.shape[1]))
    wide[:, ::2] = x
    return [readonly, wide[:, ::2], np.asfortranarray(x), x.tolist()]


@pytest.mark.parametrize("label", LABELS)
def test_readonly_strided_and_list_inputs_give_the_same_results(label: str) -> None:
    defn = get(label)
    R = sample_poses(label, (3,), seed=5)
    C = defn.forward(R)
    guess = R[0]
    for methods, x in ((_robot_methods(defn), R), (_cluster_methods(defn, guess), C)):
        for method in methods:
            expected = method(x.copy())
            for view in _views(x):
                before = np.array(view, copy=True)
                assert_close(method(view), expected, atol=0.0)
                assert np.array_equal(np.asarray(view), before)  # inputs are never written
        row = np.broadcast_to(x[0], (2, defn.size))              # read-only, zero strides
        for method in methods:
            assert_close(method(row), np.broadcast_to(method(x[0]), np.shape(method(row))), atol=0.0)
    # Results are new arrays, not views of the input.
    assert not np.shares_memory(defn.forward(R), R)
    assert not np.shares_memory(defn.raw_forward(R), R)
    assert not np.shares_memory(defn.inverse_from(C, guess), guess)


@pytest.mark.parametrize("label", LABELS)
def test_non_finite_input_is_rejected_with_its_label(label: str) -> None:
    defn = get(label)
    m = defn.size
    R = sample_poses(label, (2,), seed=9)
    C = defn.forward(R)
    for k in range(m):
        for bad in (np.nan, np.inf, -np.inf):
            broken = R.copy()
            broken[1, k] = bad
            message = rf"robot poses R\[1, {k}\] = {bad} \({defn.robot_labels[k]}\) is not finite"
            for fn in (defn.forward, defn.jacobian, defn.condition_number):
                with pytest.raises(ValueError, match=message):
                    fn(broken)
            with pytest.raises(ValueError, match=rf"guess\[1, {k}\] = {bad} \({defn.robot_labels[k]}\)"):
                defn.inverse_from(C, broken)
            broken = C.copy()
            broken[1, k] = bad
            message = rf"cluster state C\[1, {k}\] = {bad} \({defn.variables[k]}\) is not finite"
            for fn in (defn.inverse, defn.inverse_jacobian, lambda C: defn.inverse_from(C, R)):
                with pytest.raises(ValueError, match=message):
                    fn(broken)


@pytest.mark.parametrize("label", LABELS)
def test_bad_shapes_name_the_expected_shape(label: str) -> None:
    defn = get(label)
    m = defn.size
    methods = [defn.forward, defn.jacobian, defn.condition_number, defn.inverse, defn.inverse_jacobian,
               lambda x: defn.inverse_from(x, np.zeros(m)), lambda x: defn.inverse_from(np.ones(m), x)]
    for fn in methods:
        for bad in (np.zeros(m - 1), np.zeros((2, m + 1)), 1.0):
            with pytest.raises(ValueError, match=rf"must have shape \(\.\.\., {m}\) ordered \(.*; got shape"):
                fn(bad)
        with pytest.raises(ValueError, match=rf"must be an array of numbers of shape \(\.\.\., {m}\)"):
            fn("abc")
