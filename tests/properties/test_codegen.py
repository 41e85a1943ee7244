"""The generator of cluster kinematics (:mod:`clusterspace.clusters.codegen`): the committed modules of the
built-ins are exactly what it prints, and what it prints is safe to compile — ``math`` only, no negative
powers (numba raises for ``0.0**-2``), the singular tolerance of the definitions, the conditions in order.
"""

from __future__ import annotations

import ast
import importlib
import math
import re
from pathlib import Path

import numba
import numpy as np
import pytest
import sympy as sp

from clusterspace._jit import JIT
from clusterspace.clusters import codegen, definition, pair, regenerate, square, triangle, triangle_leader

GENERATED = Path(codegen.__file__).parent / "_generated"
BUILT_IN = {f"{module.__name__.rsplit('.', 1)[1]}.py": module
            for module in (pair, square, triangle, triangle_leader)}


@pytest.fixture(scope="module")
def regenerated() -> dict[str, str]:
    return regenerate.builtin_modules()


def test_every_generated_module_is_a_built_in(regenerated: dict[str, str]) -> None:
    assert set(regenerated) == set(BUILT_IN)
    assert {p.name for p in GENERATED.glob("*.py")} - {"__init__.py"} == set(BUILT_IN)


@pytest.mark.parametrize("filename", sorted(BUILT_IN))
def test_generated_module_is_up_to_date(filename: str, regenerated: dict[str, str]) -> None:
    committed = (GENERATED / filename).read_bytes()
    assert committed == regenerated[filename].encode(), (
        f"{filename} is stale: run `python -m clusterspace.clusters.regenerate` and commit the result")


def test_write_builtin_modules_writes_what_is_committed(tmp_path: Path, regenerated: dict[str, str],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(regenerate, "builtin_modules", lambda: regenerated)  # generated once per module
    written = regenerate.write_builtin_modules(tmp_path)
    assert sorted(p.name for p in written) == sorted(BUILT_IN)
    for path in written:
        assert path.read_bytes() == (GENERATED / path.name).read_bytes()


@pytest.mark.parametrize("filename", sorted(BUILT_IN))
def test_generated_code_imports_only_math_and_has_no_negative_powers(filename: str) -> None:
    text = (GENERATED / filename).read_text()
    tree = ast.parse(text)
    imports = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import | ast.ImportFrom)
               for alias in node.names]
    assert imports == ["math"]
    assert "**(-" not in text
    for node in ast.walk(tree):  # nor any other negative exponent, however printed
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            assert not (isinstance(node.right, ast.UnaryOp) and isinstance(node.right.op, ast.USub)), \
                ast.unparse(node)


@pytest.mark.parametrize("filename", sorted(BUILT_IN))
def test_singular_tolerance_printed_is_the_definitions(filename: str) -> None:
    text = (GENERATED / filename).read_text()
    printed = re.findall(r"<= ([0-9.e+-]+):", text)
    assert printed, "no singularity test printed"
    assert {float(value) for value in printed} == {definition.SINGULAR_TOLERANCE}
    # One test per named condition, on each side, in the order of the conditions.
    module = importlib.import_module(f"clusterspace.clusters._generated.{filename[:-3]}")
    for function, conditions in (("robot_singular_one", module.ROBOT_CONDITIONS),
                                 ("cluster_singular_one", module.CLUSTER_CONDITIONS)):
        body = text.split(f"def {function}(")[1].split("\n\n\n")[0]
        assert re.findall(r"return (\d+)", body) == [str(k) for k in range(1, len(conditions) + 1)] + ["0"]


@pytest.mark.parametrize("filename", sorted(BUILT_IN))
def test_conditions_are_the_symbolic_clusters(filename: str) -> None:
    sym = BUILT_IN[filename].symbolic()
    module = importlib.import_module(f"clusterspace.clusters._generated.{filename[:-3]}")
    robot, cluster = codegen.conditions(sym)
    assert robot == module.ROBOT_CONDITIONS == tuple(c for c, _ in sym.robot_singularities)
    assert cluster == module.CLUSTER_CONDITIONS == tuple(c for c, _ in sym.cluster_singularities)
    built = BUILT_IN[filename].definition()
    assert (built.robot_conditions, built.cluster_conditions) == (robot, cluster)


def test_negative_powers_print_as_divisions_and_give_inf_compiled() -> None:
    """``x**(-k)`` is printed ``(1/(x**k))``: compiled, a zero base then gives inf (numba raises
    ZeroDivisionError for ``0.0**-2`` whatever its error model)."""
    x = sp.Symbol("x", real=True)
    printer = codegen._printer()
    assert printer.doprint(x**-2) == "(1/(x**2))"
    assert printer.doprint(x**-5) == "(1/(x**5))"
    source = codegen._source("f", "test", [("V", [x])], [], returned=x**-2 + (x + 1)**-3)
    assert "**(-" not in source
    namespace: dict[str, object] = {"math": math}
    exec(source, namespace)
    f = namespace["f"]
    assert f(np.array([2.0])) == pytest.approx(0.25 + 1 / 27)  # type: ignore[operator]
    if JIT:
        compiled = numba.njit(error_model="numpy")(f)
        assert compiled(np.array([0.0])) == math.inf
        with pytest.raises(ZeroDivisionError):  # what the division avoids
            numba.njit(error_model="numpy")(lambda V: V[0] ** -2)(np.array([0.0]))


def test_function_sources_with_and_without_an_inverse() -> None:
    sym = pair.symbolic()
    assert set(codegen.function_sources(sym)) == {
        "forward_one", "inverse_one", "jacobian_one", "inverse_jacobian_one", "jacobian_norm2_one",
        "inverse_jacobian_apply_one", "robot_singular_one", "cluster_singular_one"}
    newton = codegen.SymbolicCluster(sym.robot, sym.cluster, sym.forward, None, "test")
    sources = codegen.function_sources(newton)
    assert set(sources) == {"forward_one", "jacobian_one", "jacobian_norm2_one", "robot_singular_one",
                            "cluster_singular_one"}
    assert codegen.conditions(newton) == ((codegen.NOT_FINITE_ROBOT,), ())
    assert "not math.isfinite(" in sources["robot_singular_one"]
    assert sources["cluster_singular_one"].rstrip().endswith("return 0")


def test_generator_rejects_mismatched_lengths() -> None:
    x, y = sp.symbols("x y")
    with pytest.raises(ValueError, match="same length"):
        codegen.generate_module(codegen.SymbolicCluster([x, y], [x], [x], [y], "test"))
