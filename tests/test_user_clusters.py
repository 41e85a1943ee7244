"""docs/clusters.md runs as written, and the clusters it defines pass the kinematics property checks.

The tutorial's python blocks are executed in order in one namespace; its user-defined clusters
(``leader``: closed-form inverse; ``sides``: inverse by Newton) are then checked like the built-ins:
round trips both ways, J·J⁻¹ = I, both Jacobians against central differences, rigid-motion invariance,
batch = loop. The rest tests :mod:`clusterspace.clusters.user` directly: Newton's clear error, the
compile cache, the registry and input validation.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

import clusterspace as cs
from clusterspace.clusters import polygon, user
from helpers import ROBOT_ANGULAR, assert_close, central_difference, rigid_motion

DOC = Path(__file__).resolve().parents[1] / "docs" / "clusters.md"
UNITS9 = ["m", "m", "rad", "rad", "rad", "rad", "m", "m", "m"]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)


@pytest.fixture(scope="module")
def tutorial() -> Iterator[dict[str, Any]]:
    namespace: dict[str, Any] = {"__name__": "clusters_tutorial"}
    before = set(user.registered())
    for k, block in enumerate(python_blocks(DOC.read_text())):
        exec(compile(block, f"{DOC.name} python block {k + 1}", "exec"), namespace)
    yield namespace
    for name in set(user.registered()) - before:
        user.unregister_cluster(name)


def test_tutorial_has_the_promised_blocks() -> None:
    blocks = python_blocks(DOC.read_text())
    assert len(blocks) >= 6
    assert any("define_cluster" in b and "inverse," in b for b in blocks)
    assert any("register_cluster" in b for b in blocks)


def test_tutorial_runs_and_registers(tutorial: dict[str, Any]) -> None:
    assert tutorial["hexagon"] is polygon.definition(6)
    leader, sides = tutorial["leader"], tutorial["sides"]
    assert isinstance(leader, user.UserClusterDefinition)
    assert isinstance(sides, user.UserClusterDefinition)
    assert leader.closed_form_inverse
    assert not sides.closed_form_inverse
    assert user.registered()["leader_offset"] is leader
    assert user.registered()["triangle_sides"] is sides
    assert cs.cluster("triangle_sides") is sides


# -- samplers for the two tutorial clusters ----------------------------------------------------------
def leader_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    out: list[np.ndarray] = []
    while len(out) < count:
        R = rng.uniform(-10, 10, 9)
        R[2::3] = rng.uniform(-4 * math.pi, 4 * math.pi, 3)
        if math.dist(R[0:2], R[3:5]) > 0.3:
            out.append(R)
    return np.array(out)


def sides_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    """Counter-clockwise triangles (the default guess's handedness) of area > 1 m², robot 1 off-centre."""
    out: list[np.ndarray] = []
    while len(out) < count:
        R = rng.uniform(-5, 5, 9)
        R[2::3] = rng.uniform(-4 * math.pi, 4 * math.pi, 3)
        a, b = R[3:5] - R[0:2], R[6:8] - R[0:2]
        area = (a[0] * b[1] - a[1] * b[0]) / 2
        if area > 1.0 and np.linalg.norm(a + b) > 0.5 and min(np.linalg.norm(a), np.linalg.norm(b)) > 0.5:
            out.append(R)
    return np.array(out)


def states(definition: cs.ClusterDefinition, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Cluster states with the shape of ``poses`` but any frame pose and relative yaws (unwrapped)."""
    C = definition.forward(poses)
    C[:, :2] = rng.uniform(-10, 10, (len(C), 2))
    C[:, 2:6] = rng.uniform(-2 * math.pi, 2 * math.pi, (len(C), 4))
    return C


SAMPLERS: dict[str, Callable[[np.random.Generator, int], np.ndarray]] = {
    "leader": leader_poses, "sides": sides_poses}


@pytest.fixture(params=["leader", "sides"])
def case(request: pytest.FixtureRequest, tutorial: dict[str, Any]) -> tuple[
        cs.ClusterDefinition, Callable[[np.random.Generator, int], np.ndarray]]:
    return tutorial[request.param], SAMPLERS[request.param]


Case = tuple[cs.ClusterDefinition, Callable[[np.random.Generator, int], np.ndarray]]




# -- the property checks ------------------------------------------------------------------------------
def test_round_trips(case: Case) -> None:
    d, sample = case
    rng = np.random.default_rng(1)
    R = sample(rng, 40)
    assert_close(d.inverse(d.forward(R)), R, atol=1e-9, angular=ROBOT_ANGULAR)
    C = states(d, sample(rng, 40), rng)
    assert_close(d.forward(d.inverse(C)), C, atol=1e-9, angular=d.angular)


def test_jacobian_times_inverse_jacobian_is_identity(case: Case) -> None:
    d, sample = case
    R = sample(np.random.default_rng(2), 20)
    assert_close(d.jacobian(R) @ d.inverse_jacobian(d.forward(R)), np.broadcast_to(np.eye(9), (20, 9, 9)),
                 atol=1e-8)


def test_jacobians_match_finite_differences(case: Case) -> None:
    d, sample = case
    rng = np.random.default_rng(3)
    for R in sample(rng, 5):
        assert_close(d.jacobian(R), central_difference(d.forward, R, d.angular, 1e-6), atol=1e-6, rtol=1e-6)
    # The Newton inverse is exact only to its tolerance: difference it over a slightly wider step.
    for C in states(d, sample(rng, 5), rng):
        numeric = central_difference(d.inverse, C, ROBOT_ANGULAR, 1e-5)
        assert_close(d.inverse_jacobian(C), numeric, atol=1e-6, rtol=1e-6)


def test_rigid_motion_keeps_relative_yaws_and_shape(case: Case) -> None:
    d, sample = case
    rng = np.random.default_rng(4)
    for R in sample(rng, 10):
        alpha, dx, dy = rng.uniform(-math.pi, math.pi), *rng.uniform(-20, 20, 2)
        C, Cm = d.forward(R), d.forward(rigid_motion(R, alpha, (dx, dy)))
        assert_close(Cm[3:], C[3:], atol=1e-8, angular=d.angular[3:])
        c, s = math.cos(alpha), math.sin(alpha)
        assert_close(Cm[:2], [c * C[0] - s * C[1] + dx, s * C[0] + c * C[1] + dy], atol=1e-8)
        assert_close(Cm[2], C[2] - alpha, atol=1e-8, angular=True)


def test_batch_equals_loop(case: Case) -> None:
    d, sample = case
    R = sample(np.random.default_rng(5), 6).reshape(2, 3, 9)
    C = d.forward(R)
    for fn, x in ((d.forward, R), (d.inverse, C), (d.jacobian, R), (d.inverse_jacobian, C)):
        batch = fn(x)
        looped = np.array([[fn(x[i, j]) for j in range(3)] for i in range(2)])
        assert batch.shape == looped.shape
        assert_close(batch, looped, atol=1e-10, rtol=1e-10)


def test_tutorial_singularities_are_named(tutorial: dict[str, Any]) -> None:
    leader, sides = tutorial["leader"], tutorial["sides"]
    with pytest.raises(cs.SingularConfigurationError, match="d2 = 0"):
        leader.jacobian([0, 0, 0, 0, 0, 0, 1, 1, 0])
    with pytest.raises(cs.SingularConfigurationError, match="d2 <= 0"):
        leader.inverse([0, 0, 0, 0, 0, 0, -1, 1, 1])
    with pytest.raises(cs.SingularConfigurationError, match="collinear"):
        sides.forward([0, 0, 0, 1, 0, 0, 3, 0, 0])


# -- Newton ---------------------------------------------------------------------------------------
def test_newton_failure_is_a_clear_error(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    good = sides.forward(sides_poses(np.random.default_rng(6), 3))
    C = np.concatenate([good, [[0, 0, 0, 0, 0, 0, 1, 1, 5]], good[:1]])
    with pytest.raises(user.InverseKinematicsError,
                       match=r"did not converge for 1 of 5 configurations \(max residual .*"
                             r"first at batch index \[3\]") as info:
        sides.inverse(C)
    assert isinstance(info.value, ValueError)
    with pytest.raises(ValueError, match="did not converge"):
        sides.inverse_jacobian(C[3])


def test_newton_from_the_current_pose_keeps_its_branch(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    R = sides_poses(np.random.default_rng(7), 10)
    mirrored = R.copy()
    mirrored[:, 1::3] *= -1
    mirrored[:, 2::3] *= -1
    C = sides.forward(mirrored)
    # From the default (counter-clockwise) guess: the counter-clockwise solution, a different pose ...
    assert not np.allclose(sides.inverse(C), cs.wrap(mirrored))
    # ... from a pose near the mirrored one: that one.
    near = mirrored + np.random.default_rng(8).normal(0, 0.05, mirrored.shape)
    assert_close(sides.inverse_from(C, near), mirrored, atol=1e-9, angular=ROBOT_ANGULAR)
    # One guess broadcasts over a batch of states.
    flipped_guess = sides.newton_guess.copy()
    flipped_guess[1::3] *= -1
    R_flipped = sides.inverse_from(C, flipped_guess)
    assert_close(R_flipped, mirrored, atol=1e-9, angular=ROBOT_ANGULAR)


def test_inverse_from_with_closed_form_is_the_inverse(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    C = leader.forward(leader_poses(np.random.default_rng(9), 4))
    assert_close(leader.inverse_from(C, np.zeros(9)), leader.inverse(C), atol=1e-12)
    with pytest.raises(ValueError, match=r"guess must have shape \(\.\.\., 9\)"):
        leader.inverse_from(C, np.zeros(6))


# -- define_cluster directly ---------------------------------------------------------------------------
ROBOT = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
PAIR = sp.symbols("xc yc thetac phi1 phi2 d", real=True)


def pair_forward() -> list[Any]:
    x1, y1, t1, x2, y2, t2 = ROBOT
    heading = sp.atan2(x1 - x2, y1 - y2)
    return [(x1 + x2) / 2, (y1 + y2) / 2, heading, t1 + heading, t2 + heading,
            sp.sqrt((x1 - x2)**2 + (y1 - y2)**2)]


def test_default_singularity_check_flags_non_finite_jacobian() -> None:
    pair = user.define_cluster("pair_newton", ROBOT, PAIR, pair_forward(),
                               units=UNITS9[:2] + ["rad"] * 3 + ["m"], shape_variables=["d"])
    assert pair.variables == ("xc", "yc", "thetac", "phi1", "phi2", "d")
    with pytest.raises(cs.SingularConfigurationError, match="not finite"):
        pair.jacobian([1, 1, 0, 1, 1, 0])
    C = np.array([1.0, 2.0, 0.3, 0.1, -0.2, 2.5])
    assert_close(pair.forward(pair.inverse(C)), C, atol=1e-9, angular=pair.angular)


def test_same_expressions_compile_once() -> None:
    kwargs: dict[str, Any] = {"units": UNITS9[:2] + ["rad"] * 3 + ["m"], "shape_variables": ["d"]}
    a = user.define_cluster("pair_a", ROBOT, PAIR, pair_forward(), **kwargs)
    b = user.define_cluster("pair_b", ROBOT, PAIR, pair_forward(), **kwargs)
    assert a.raw_forward is b.raw_forward
    assert a.raw_jacobian is b.raw_jacobian
    assert "def jacobian(" in a.source_code


def test_bad_definitions_name_the_problem() -> None:
    units = UNITS9[:2] + ["rad"] * 3 + ["m"]
    x1 = ROBOT[0]
    with pytest.raises(ValueError, match=r"only the robot symbols.*'xc'"):
        user.define_cluster("bad", ROBOT, PAIR, [*pair_forward()[:5], PAIR[0] + x1], units=units,
                            shape_variables=["d"])
    with pytest.raises(ValueError, match="6 expressions"):
        user.define_cluster("bad", ROBOT, PAIR, pair_forward()[:5], units=units, shape_variables=["d"])
    with pytest.raises(ValueError, match="each 'm' or 'rad'"):
        user.define_cluster("bad", ROBOT, PAIR, pair_forward(), units=[*units[:5], "meters"],
                            shape_variables=["d"])
    with pytest.raises(ValueError, match="3n robot symbols"):
        user.define_cluster("bad", ROBOT[:5], PAIR[:5], pair_forward()[:5], units=units[:5],
                            shape_variables=[])
    with pytest.raises(ValueError, match="repeat"):
        user.define_cluster("bad", ROBOT, (*PAIR[:5], PAIR[0]), pair_forward(), units=units,
                            shape_variables=[])
    with pytest.raises(ValueError, match="shape variables"):
        user.define_cluster("bad", ROBOT, PAIR, pair_forward(), units=units, shape_variables=["size"])
    with pytest.raises(ValueError, match=r"newton_guess .* singular"):
        user.define_cluster("bad", ROBOT, PAIR, pair_forward(), units=units, shape_variables=["d"],
                            newton_guess=[1, 1, 0, 1, 1, 0])


# -- the registry ---------------------------------------------------------------------------------
def test_registry_rules(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    other = user.define_cluster("leader_offset", *(tutorial[k] for k in ("robot", "variables", "forward",
                                                                        "inverse")),
                                units=leader.units, shape_variables=leader.shape_variables)
    user.register_cluster(leader)  # the same definition again: fine
    with pytest.raises(ValueError, match="already registered"):
        user.register_cluster(other)
    user.register_cluster(other, replace=True)
    assert user.registered()["leader_offset"] is other
    user.register_cluster(leader, replace=True)
    with pytest.raises(ValueError, match="built-in"):
        user.register_cluster(cs.cluster("triangle"))
    with pytest.raises(KeyError, match="no cluster named 'nope'"):
        user.unregister_cluster("nope")
    with pytest.raises(TypeError):
        user.registered()["x"] = leader  # type: ignore[index]


def test_a_registered_cluster_runs_from_a_mission_file() -> None:
    """A user cluster, once registered, is found by name from a mission file and flies a mission."""
    import sympy as sp

    from clusterspace.clusters.user import define_cluster, register_cluster, unregister_cluster
    from clusterspace.config import mission_path, parse_mission
    from clusterspace.sim import simulate

    x1, y1, t1, x2, y2, t2 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
    xc, yc, tc, f1, f2, d = cluster = sp.symbols("xc yc thetac phi1 phi2 d", real=True)
    heading = sp.atan2(x1 - x2, y1 - y2)
    mine = define_cluster(
        "my_pair", robot, cluster,
        forward=[(x1 + x2) / 2, (y1 + y2) / 2, heading, t1 + heading, t2 + heading,
                 sp.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2)],
        inverse=[xc + d / 2 * sp.sin(tc), yc + d / 2 * sp.cos(tc), f1 - tc,
                 xc - d / 2 * sp.sin(tc), yc - d / 2 * sp.cos(tc), f2 - tc],
        units=("m", "m", "rad", "rad", "rad", "m"), shape_variables=("d",))
    register_cluster(mine)
    try:
        text = mission_path("escort").read_text()
        text = text.replace("cluster: triangle", "cluster: my_pair")
        text = text.replace("    - [1.0, -2.5, 1.57]\n", "")
        text = text.replace("shape: {p: 2.0, q: 2.0, beta: 60deg}", "shape: {d: 2.6}")
        mission = parse_mission(text, source="my_pair.yaml")
        res = simulate(mission, duration=80)
        assert res.definition is mine
        assert res.metrics["tracking_rmse"] < 0.05
        assert abs(res.cluster[-1, 5] - 2.6) < 0.05
        assert res.metrics["min_target_distance"] > 0.4
    finally:
        unregister_cluster("my_pair")
