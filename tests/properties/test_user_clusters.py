"""User clusters (:func:`clusterspace.clusters.user.define_cluster`): the tutorial's two clusters, Newton's
method where there is no inverse (its branch, its error), singularities as ``{condition: expression}``
mappings and the default "not finite" checks, the generated module written once into the kernel cache
and reused by a second process, and the registry.

``test_clusters.py`` runs the kinematics properties over the tutorial's clusters.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

import clusterspace as cs
from clusterspace._jit import JIT, cache_dir
from clusterspace.clusters import codegen, polygon, user
from helpers import ROBOT_ANGULAR, assert_close

DOC = Path(__file__).resolve().parents[2] / "docs" / "clusters.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)


@pytest.fixture(scope="module")
def tutorial() -> Iterator[dict[str, Any]]:
    """The namespace of docs/clusters.md's python blocks, run in order; its registrations undone after."""
    namespace: dict[str, Any] = {"__name__": "clusters_tutorial"}
    before = set(user.registered())
    for k, block in enumerate(python_blocks(DOC.read_text())):
        exec(compile(block, f"{DOC.name} python block {k + 1}", "exec"), namespace)
    yield namespace
    for name in set(user.registered()) - before:
        user.unregister_cluster(name)


# -- a pair in sympy, for the tests that define clusters themselves -------------------------------------
ROBOT = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
PAIR = sp.symbols("xc yc thetac phi1 phi2 d", real=True)
UNITS = ("m", "m", "rad", "rad", "rad", "m")


def pair_forward(shape: Any = None) -> list[Any]:
    """The pair's forward kinematics; its last variable is ``shape(distance²)`` (default: the distance)."""
    x1, y1, t1, x2, y2, t2 = ROBOT
    heading = sp.atan2(x1 - x2, y1 - y2)
    squared = (x1 - x2)**2 + (y1 - y2)**2
    return [(x1 + x2) / 2, (y1 + y2) / 2, heading, t1 + heading, t2 + heading,
            sp.sqrt(squared) if shape is None else shape(squared)]


def pair_inverse(half: Any = None) -> list[Any]:
    """The pair's inverse; ``half(d)`` is half the distance (default ``d/2``)."""
    xc, yc, tc, f1, f2, d = PAIR
    h = d / 2 if half is None else half(d)
    return [xc + h * sp.sin(tc), yc + h * sp.cos(tc), f1 - tc,
            xc - h * sp.sin(tc), yc - h * sp.cos(tc), f2 - tc]


def coincide() -> dict[str, Any]:
    x1, y1, _, x2, y2, _ = ROBOT
    return {"robots coincide": sp.sqrt((x1 - x2)**2 + (y1 - y2)**2)}


def define(name: str, forward: list[Any] | None = None, inverse: list[Any] | None = None,
           **options: Any) -> user.UserClusterDefinition:
    return user.define_cluster(name, ROBOT, PAIR, forward or pair_forward(), inverse,
                               units=options.pop("units", UNITS), shape_variables=["d"], **options)


# -- the tutorial ---------------------------------------------------------------------------------------

def test_tutorial_has_the_promised_blocks() -> None:
    blocks = python_blocks(DOC.read_text())
    assert len(blocks) >= 6
    assert any("define_cluster" in b and "inverse," in b for b in blocks)
    assert any("register_cluster" in b for b in blocks)
    assert not any("def " in b for b in blocks)  # singularities are expressions, not functions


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
    assert {"leader_offset", "triangle_sides"} <= set(cs.clusters.available())


def test_tutorial_singularities_are_named(tutorial: dict[str, Any]) -> None:
    leader, sides = tutorial["leader"], tutorial["sides"]
    assert leader.robot_conditions == ("d2 = 0 (robots 1 and 2 coincide, θc undefined)",)
    assert sides.robot_conditions == ("robot 1 at the centroid (θc undefined)",
                                      "collinear robots (zero area)")
    assert sides.cluster_conditions == ()
    with pytest.raises(cs.SingularConfigurationError, match=r"d2 = 0"):
        leader.jacobian([0, 0, 0, 0, 0, 0, 1, 1, 0])
    with pytest.raises(cs.SingularConfigurationError, match=r"d2 <= 0"):
        leader.inverse([0, 0, 0, 0, 0, 0, -1, 1, 1])
    with pytest.raises(cs.SingularConfigurationError, match="collinear"):
        sides.forward([0, 0, 0, 1, 0, 0, 3, 0, 0])
    # Robot 1 at the centroid is collinear too: the first condition that holds names the error.
    with pytest.raises(cs.SingularConfigurationError, match="robot 1 at the centroid"):
        sides.forward([0, 0, 0, -1, 0, 0, 1, 0, 0])


# -- with and without an inverse -------------------------------------------------------------------------

def test_with_an_inverse_every_function_is_generated(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    assert leader.newton_guess is None
    assert all(f is not None for f in leader.functions[:8])
    for name in ("forward_one", "inverse_one", "jacobian_one", "inverse_jacobian_one", "jacobian_norm2_one",
                 "inverse_jacobian_apply_one", "robot_singular_one", "cluster_singular_one"):
        assert f"\ndef {name}(" in leader.source_code


def test_without_an_inverse_newton_uses_forward_and_jacobian(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    assert sides.functions.inverse is sides.functions.inverse_jacobian is sides.functions.apply is None
    assert "def inverse_one(" not in sides.source_code
    assert "def jacobian_one(" in sides.source_code
    # The default guess: robots on the unit circle, counter-clockwise, yaws 0.
    angles = 2 * np.pi * np.arange(3) / 3
    assert_close(sides.newton_guess, np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], -1).ravel(),
                 atol=1e-15)


def counter_clockwise(rng: np.random.Generator, count: int) -> np.ndarray:
    """Counter-clockwise triangles (the default guess's handedness) of area > 1 m², robot 1 off-centre."""
    out: list[np.ndarray] = []
    while len(out) < count:
        R = rng.uniform(-5, 5, 9)
        R[2::3] = rng.uniform(-math.pi, math.pi, 3)
        a, b = R[3:5] - R[0:2], R[6:8] - R[0:2]
        if (a[0] * b[1] - a[1] * b[0]) / 2 > 1.0 and min(np.linalg.norm(a), np.linalg.norm(b),
                                                          np.linalg.norm(a + b)) > 0.5:
            out.append(R)
    return np.array(out)


def mirror(R: np.ndarray) -> np.ndarray:
    out = R.copy()
    out[..., 1::3] *= -1
    out[..., 2::3] *= -1
    return out


def test_newton_from_the_current_pose_keeps_its_branch(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    mirrored = mirror(counter_clockwise(np.random.default_rng(7), 10))  # clockwise
    C = sides.forward(mirrored)
    # From the default (counter-clockwise) guess: the counter-clockwise solution, a different pose ...
    R = sides.inverse(C)
    assert_close(sides.forward(R), C, atol=1e-9, angular=sides.angular)
    assert np.all(np.abs(R - mirrored).max(axis=-1) > 1e-3)
    # ... from a pose near the mirrored one: that one ...
    near = mirrored + np.random.default_rng(8).normal(0, 0.05, mirrored.shape)
    assert_close(sides.inverse_from(C, near), mirrored, atol=1e-9, angular=ROBOT_ANGULAR)
    # ... and one clockwise guess serves the whole batch.
    clockwise_guess = mirror(sides.newton_guess)
    assert_close(sides.inverse_from(C, clockwise_guess), mirrored, atol=1e-9, angular=ROBOT_ANGULAR)


def test_a_clockwise_newton_guess_gives_clockwise_solutions(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    clockwise = user.define_cluster(
        "triangle_sides_cw", tutorial["robot"], sides.variables, tutorial["sides_forward"],
        units=sides.units, shape_variables=sides.shape_variables,
        newton_guess=mirror(sides.newton_guess))
    mirrored = mirror(counter_clockwise(np.random.default_rng(9), 6))
    assert_close(clockwise.inverse(clockwise.forward(mirrored)), mirrored, atol=1e-9, angular=ROBOT_ANGULAR)


def test_newton_failure_is_a_clear_error(tutorial: dict[str, Any]) -> None:
    sides = tutorial["sides"]
    good = sides.forward(counter_clockwise(np.random.default_rng(6), 3))
    C = np.concatenate([good, [[0, 0, 0, 0, 0, 0, 1, 1, 5]], good[:1]])  # 1 + 1 < 5: no triangle
    with pytest.raises(user.InverseKinematicsError) as info:
        sides.inverse(C)
    assert re.fullmatch(
        r"inverse kinematics did not converge for 1 of 5 configurations \(max residual \d\.\d+ after "
        rf"{user.NEWTON_MAX_ITERATIONS} Newton iterations from the guess and {user.CONTINUATION_STAGES} "
        r"continuation stages; first at batch index \[3\]\): the cluster state may be unreachable, or start "
        r"nearer with inverse_from\(C, guess\)", str(info.value)), str(info.value)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, cs.ClusterspaceError)
    with pytest.raises(user.InverseKinematicsError,
                       match=r"for 1 of 1 configurations \(max residual [^;]*\):"):
        sides.inverse_jacobian(C[3])
    with pytest.raises(user.InverseKinematicsError, match="did not converge"):
        sides.inverse_from(C, sides.newton_guess)
    # The raw inverse reports it instead: NaN poses and the residual.
    R, residual = sides.raw_inverse(C)
    assert np.isnan(R[3]).all()
    assert np.isfinite(R[[0, 1, 2, 4]]).all()
    assert residual[3] > 1e-3
    assert np.all(residual[[0, 1, 2, 4]] <= 1e-11)


def test_inverse_from_with_a_closed_form_is_the_inverse(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    R = np.random.default_rng(9).uniform(-5, 5, (4, 9))
    C = leader.forward(R)
    assert_close(leader.inverse_from(C, np.zeros(9)), leader.inverse(C), atol=0.0)
    with pytest.raises(ValueError, match=r"guess must have shape \(\.\.\., 9\)"):
        leader.inverse_from(C, np.zeros(6))


# -- singularities ---------------------------------------------------------------------------------------

def test_singularities_are_expressions_at_most_the_tolerance() -> None:
    pair = define("pair_coincide", inverse=pair_inverse(), robot_singularities=coincide(),
                  cluster_singularities={"d <= 0": PAIR[5]})
    assert pair.robot_conditions == ("robots coincide",)
    assert pair.cluster_conditions == ("d <= 0",)
    tolerance = cs.clusters.SINGULAR_TOLERANCE
    for gap, singular in ((0.0, True), (tolerance, True), (2 * tolerance, False), (1.0, False)):
        R = [0, 0, 0, gap, 0, 0]
        assert bool(pair.robot_singularities(R)[0][1]) is singular
        C = [0, 0, 0, 0, 0, gap]
        assert bool(pair.cluster_singularities(C)[0][1]) is singular
    with pytest.raises(cs.SingularConfigurationError) as info:
        pair.forward([0, 0, 0, tolerance / 2, 0, 0])
    assert str(info.value) == "singular pair_coincide configuration: robots coincide"
    with pytest.raises(cs.SingularConfigurationError) as info:
        pair.inverse([0, 0, 0, 0, 0, -1])
    assert str(info.value) == "singular pair_coincide cluster state: d <= 0"


def test_singularities_may_be_pairs_and_the_first_that_holds_is_named() -> None:
    x1, y1 = ROBOT[:2]
    conditions = [("robot 1 at the origin", sp.sqrt(x1**2 + y1**2)), *coincide().items()]
    mapping = define("pair_first", inverse=pair_inverse(), robot_singularities=dict(conditions))
    pairs = define("pair_first", inverse=pair_inverse(), robot_singularities=conditions)
    assert pairs.functions.robot_singular is mapping.functions.robot_singular  # the same expressions
    assert mapping.robot_conditions == ("robot 1 at the origin", "robots coincide")
    masks = mapping.robot_singularities([[0, 0, 0, 0, 0, 0], [1, 1, 0, 1, 1, 0], [0, 0, 0, 1, 0, 0]])
    assert [m.tolist() for _, m in masks] == [[True, False, True], [False, True, False]]
    reversed_order = define("pair_first", inverse=pair_inverse(), robot_singularities=dict(conditions[::-1]))
    with pytest.raises(cs.SingularConfigurationError, match="robots coincide"):
        reversed_order.forward([0, 0, 0, 0, 0, 0])


@pytest.mark.parametrize("value", [
    lambda R: [("robots coincide", np.hypot(R[..., 3] - R[..., 0], R[..., 4] - R[..., 1]) <= 1e-9)],
    np.isfinite,
    sp.sqrt(ROBOT[0]**2 + ROBOT[1]**2),
], ids=["numpy function", "ufunc", "bare expression"])
def test_singularities_that_are_not_a_mapping_are_a_clear_type_error(value: Any) -> None:
    got = re.escape(repr(value)) if isinstance(value, sp.Basic) else "a function"
    for keyword in ("robot_singularities", "cluster_singularities"):
        with pytest.raises(TypeError, match=rf"^{keyword} must map each condition to a sympy expression "
                                            rf"that is zero \(at most 1e-09\) where it holds, e\.g\. .*; "
                                            rf"got {got}$"):
            define("pair_bad", inverse=pair_inverse(), **{keyword: value})


def test_singularities_name_what_is_wrong() -> None:
    with pytest.raises(ValueError,
                       match=r"robot_singularities may use only the robot symbols; it also uses \['d'\]"):
        define("pair_bad", robot_singularities={"d = 0": PAIR[5]})
    with pytest.raises(ValueError, match=r"cluster_singularities may use only the cluster symbols.*\['x1'\]"):
        define("pair_bad", inverse=pair_inverse(), cluster_singularities={"x1 = 0": ROBOT[0]})
    shapes = r"must be \{condition: expression\} or \(condition, expression\) pairs"
    with pytest.raises(ValueError, match=shapes):
        define("pair_bad", robot_singularities={1: ROBOT[0]})
    with pytest.raises(ValueError, match=shapes):
        define("pair_bad", robot_singularities=[("only a name",)])


def test_no_singularities_at_all() -> None:
    """An empty mapping declares that there are none: nothing is ever reported singular."""
    pair = define("pair_none", inverse=pair_inverse(), robot_singularities={}, cluster_singularities={})
    assert pair.robot_conditions == pair.cluster_conditions == ()
    assert pair.robot_singularities([1, 1, 0, 1, 1, 0]) == []
    assert_close(pair.forward([3, 1, 0, 1, 1, 0]), [2, 1, math.pi / 2, math.pi / 2, math.pi / 2, 2],
                 atol=1e-12)


def test_default_checks_flag_where_the_transforms_are_not_finite() -> None:
    """Without singularities: singular where forward or J (robot side), or the inverse or J⁻¹ (cluster
    side), are not finite. The shape variable here is the squared distance, so the inverse takes its root."""
    pair = define("pair_squared", pair_forward(lambda squared: squared),
                  pair_inverse(lambda d: sp.sqrt(d) / 2), units=(*UNITS[:5], "m"))
    assert pair.robot_conditions == (codegen.NOT_FINITE_ROBOT,)
    assert pair.cluster_conditions == (codegen.NOT_FINITE_CLUSTER,)
    with pytest.raises(cs.SingularConfigurationError,
                       match=re.escape(f"singular pair_squared configuration: {codegen.NOT_FINITE_ROBOT}")):
        pair.jacobian([1, 1, 0, 1, 1, 0])  # J divides by the distance
    for C in ([0, 0, 0, 0, 0, -1.0], [0, 0, 0, 0, 0, 0.0]):  # √ of a negative; J⁻¹ divides by √d
        with pytest.raises(cs.SingularConfigurationError, match=re.escape(
                f"singular pair_squared cluster state: {codegen.NOT_FINITE_CLUSTER}")):
            pair.inverse_jacobian(C)
    R = np.array([3.0, 1.0, 0.2, 1.0, 1.0, -0.4])
    assert pair.forward(R)[5] == pytest.approx(4.0)
    assert_close(pair.inverse(pair.forward(R)), R, atol=1e-12, angular=[False, False, True] * 2)


def test_default_checks_without_an_inverse_are_on_the_robot_side() -> None:
    pair = define("pair_newton")
    assert pair.robot_conditions == (codegen.NOT_FINITE_ROBOT,)
    assert pair.cluster_conditions == ()
    with pytest.raises(cs.SingularConfigurationError, match="not finite"):
        pair.jacobian([1, 1, 0, 1, 1, 0])
    C = np.array([1.0, 2.0, 0.3, 0.1, -0.2, 2.5])
    assert_close(pair.forward(pair.inverse(C)), C, atol=1e-9, angular=pair.angular)


# -- the generated module and the cache ------------------------------------------------------------------

def test_the_module_is_written_into_the_kernel_cache_and_reused_in_process(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    assert leader.module_path is not None
    assert leader.module_path.parent == cache_dir() / "user_clusters"
    assert re.fullmatch(r"clusterspace_user_cluster_[0-9a-f]{20}\.py", leader.module_path.name)
    assert leader.source_code == leader.module_path.read_text()
    assert leader.source_code.startswith('"""Generated by clusterspace.clusters.codegen from the expressions '
                                         'given to define_cluster')
    # Defined again (in the tutorial, and here under another name): the same module and compiled functions.
    again = tutorial["again"]
    expressions = [tutorial[k] for k in ("robot", "variables", "forward", "inverse")]
    layout = {"units": leader.units, "shape_variables": leader.shape_variables}
    renamed = user.define_cluster("renamed", *expressions, **layout, robot_singularities=tutorial["coincide"],
                                  cluster_singularities=tutorial["not_positive"])
    for other in (again, renamed):
        assert other.module_path == leader.module_path
        assert other.functions[:8] == leader.functions[:8]
        assert other.kinematics[:8] == leader.kinematics[:8]
    assert renamed.name == "renamed"
    # Other expressions (here: without the singularities), another module.
    plain = user.define_cluster("plain", *expressions, **layout)
    assert plain.module_path != leader.module_path
    assert plain.functions.forward is not leader.functions.forward


_CACHED_PAIR = """
import json, sys
import sympy as sp
from clusterspace._jit import JIT, cache_dir
from clusterspace.clusters import codegen, user

generated = []
original = codegen.generate_module


def generate(*args, **kwargs):
    if sys.argv[1] == "reuse":
        raise AssertionError("the module was generated again")
    generated.append(1)
    return original(*args, **kwargs)


codegen.generate_module = generate
x1, y1, t1, x2, y2, t2 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
xc, yc, tc, f1, f2, d = cluster = sp.symbols("xc yc thetac phi1 phi2 d", real=True)
heading = sp.atan2(x1 - x2, y1 - y2)
h = d / 2
definition = user.define_cluster(
    "cached_pair", robot, cluster,
    [(x1 + x2) / 2, (y1 + y2) / 2, heading, t1 + heading, t2 + heading, sp.sqrt((x1 - x2)**2 + (y1 - y2)**2)],
    [xc + h * sp.sin(tc), yc + h * sp.cos(tc), f1 - tc, xc - h * sp.sin(tc), yc - h * sp.cos(tc), f2 - tc],
    units=["m", "m", "rad", "rad", "rad", "m"], shape_variables=["d"])
path = definition.module_path
print(json.dumps({
    "generated": len(generated), "path": str(path), "mtime": path.stat().st_mtime_ns,
    "in_cache": path.parent == cache_dir() / "user_clusters",
    "source": definition.source_code == path.read_text(),
    "cache_hits": [f.cache_hits for f in definition.functions[:8]] if JIT else None,
    "forward": definition.forward([3, 1, 0, 1, 1, 0]).tolist()}))
"""


def test_a_new_process_reuses_the_module_without_generating_or_compiling(tmp_path: Path) -> None:
    """Two processes with a kernel cache of their own: the first generates the module and compiles it; the
    second (the generator patched to fail) loads the same file, and numba's cache, untouched."""
    script = tmp_path / "cached_pair.py"
    script.write_text(_CACHED_PAIR)
    env = {**os.environ, "CLUSTERSPACE_CACHE_DIR": str(tmp_path / "cache")}

    def run(mode: str) -> dict[str, Any]:
        done = subprocess.run([sys.executable, str(script), mode], env=env, capture_output=True, text=True,
                              timeout=300, check=False)
        assert done.returncode == 0, done.stderr
        result: dict[str, Any] = json.loads(done.stdout)
        return result

    first = run("first")
    assert first["generated"] == 1
    assert first["in_cache"]
    assert first["source"]
    assert Path(first["path"]).is_relative_to(tmp_path / "cache")
    second = run("reuse")
    assert second["generated"] == 0
    assert second["path"] == first["path"]
    assert second["mtime"] == first["mtime"]  # not written again
    assert second["source"]
    assert second["forward"] == first["forward"] == [2.0, 1.0, math.pi / 2, math.pi / 2, math.pi / 2, 2.0]
    if JIT:
        assert first["cache_hits"] == [0] * 8   # compiled by the first process ...
        assert second["cache_hits"] == [1] * 8  # ... loaded from numba's cache by the second
    assert len(list(Path(first["path"]).parent.glob("*.py"))) == 1


# -- definitions that cannot be built ----------------------------------------------------------------------

def test_bad_definitions_name_the_problem() -> None:
    x1 = ROBOT[0]
    with pytest.raises(ValueError, match=r"forward may use only the robot symbols; it also uses \['xc'\]"):
        define("bad", [*pair_forward()[:5], PAIR[0] + x1])
    with pytest.raises(ValueError, match=r"inverse may use only the cluster symbols; it also uses \['x1'\]"):
        define("bad", inverse=[*pair_inverse()[:5], x1])
    with pytest.raises(ValueError, match="forward needs 6 expressions, one per variable; got 5"):
        define("bad", pair_forward()[:5])
    with pytest.raises(ValueError, match="each 'm' or 'rad'"):
        define("bad", units=[*UNITS[:5], "meters"])
    with pytest.raises(ValueError, match="3n robot symbols and as many cluster symbols; got 5 and 5"):
        user.define_cluster("bad", ROBOT[:5], PAIR[:5], pair_forward()[:5], units=UNITS[:5],
                            shape_variables=[])
    with pytest.raises(ValueError, match=r"cluster_symbols repeat the names \['xc'\]"):
        user.define_cluster("bad", ROBOT, (*PAIR[:5], PAIR[0]), pair_forward(), units=UNITS,
                            shape_variables=[])
    with pytest.raises(ValueError, match="robot_symbols must be sympy Symbols"):
        user.define_cluster("bad", [*ROBOT[:5], ROBOT[0] + 1], PAIR, pair_forward(), units=UNITS,
                            shape_variables=[])
    with pytest.raises(ValueError, match=r"shape variables \['size'\] are not cluster symbols"):
        user.define_cluster("bad", ROBOT, PAIR, pair_forward(), units=UNITS, shape_variables=["size"])


def test_a_bad_newton_guess_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"newton_guess \[1\.0, 1\.0, 0\.0, 1\.0, 1\.0, 0\.0\] is a sing"):
        define("bad", newton_guess=[1, 1, 0, 1, 1, 0])
    with pytest.raises(ValueError, match=r"newton_guess must have shape \(6,\)"):
        define("bad", newton_guess=np.zeros((2, 6)))
    with pytest.raises(ValueError, match=r"newton_guess\[2\] = nan \(theta1\) is not finite"):
        define("bad", newton_guess=[0, 1, np.nan, 0, -1, 0])
    pair = define("pair_guess", newton_guess=[0, 1, 0, 0, -1, 0])
    assert_close(pair.newton_guess, [0, 1, 0, 0, -1, 0], atol=0.0)


# -- the registry ---------------------------------------------------------------------------------------

def test_registry_rules(tutorial: dict[str, Any]) -> None:
    leader = tutorial["leader"]
    other = tutorial["again"]  # the same expressions, another definition object
    assert other is not leader
    user.register_cluster(leader)  # the same definition again: fine
    with pytest.raises(ValueError,
                       match="a cluster named 'leader_offset' is already registered; pass replace=True"):
        user.register_cluster(other)
    user.register_cluster(other, replace=True)
    assert cs.cluster("leader_offset") is other
    user.register_cluster(leader, replace=True)
    assert cs.cluster("leader_offset", n=3) is leader
    with pytest.raises(ValueError, match="cluster 'leader_offset' has 3 robots, not n = 4"):
        cs.cluster("leader_offset", n=4)
    for built_in in ("triangle", "polygon"):
        impostor = define(built_in, inverse=pair_inverse())
        with pytest.raises(ValueError, match=f"'{built_in}' is a built-in cluster; register yours under"):
            user.register_cluster(impostor)
    with pytest.raises(KeyError, match="no cluster named 'nope' is registered; registered: leader_offset"):
        user.unregister_cluster("nope")
    with pytest.raises(TypeError):
        user.registered()["x"] = leader  # type: ignore[index]


def test_unregistered_clusters_are_forgotten(tutorial: dict[str, Any]) -> None:
    pair = define("pair_registered", inverse=pair_inverse())
    user.register_cluster(pair)
    assert cs.cluster("pair_registered") is pair
    user.unregister_cluster("pair_registered")
    assert "pair_registered" not in cs.clusters.available()
    with pytest.raises(KeyError,
                       match="unknown cluster 'pair_registered'; known clusters: leader_offset, pair"):
        cs.cluster("pair_registered")


def test_an_expression_without_a_numeric_form_is_one_line_naming_the_cluster() -> None:
    """Issue 28: a user cluster whose expressions numba (or the code printer) cannot take raised a raw
    TypingError from deep inside the compiler."""
    x1, y1, t1, x2, y2, t2 = sp.symbols("x1 y1 theta1 x2 y2 theta2")
    xc, yc, tc, f1, f2, d = sp.symbols("xc yc thetac phi1 phi2 d")
    forward = [(x1 + x2) / 2, (y1 + y2) / 2, sp.atan2(x2 - x1, y2 - y1), t1, t2,
               sp.zeta(sp.sqrt((x2 - x1) ** 2 + (y2 - y1) ** 2) + 2)]
    expected = (r"^cluster 'zeta_pair': its expressions do not compile to a kernel \(.*zeta\); use functions "
                r"of sympy that have a numeric form")
    with pytest.raises(ValueError, match=expected) as info:
        user.define_cluster("zeta_pair", [x1, y1, t1, x2, y2, t2], [xc, yc, tc, f1, f2, d], forward,
                            units=["m", "m", "rad", "rad", "rad", "m"], shape_variables=["d"])
    assert "\n" not in str(info.value)
