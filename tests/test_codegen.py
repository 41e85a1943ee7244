"""The committed generated kinematics modules are exactly what the generator produces."""

from __future__ import annotations

from pathlib import Path

import pytest

from clusterspace.clusters import codegen

GENERATED = Path(codegen.__file__).parent / "_generated"


@pytest.mark.parametrize("filename", sorted(codegen.builtin_modules()))
def test_generated_module_is_up_to_date(filename: str) -> None:
    expected = codegen.builtin_modules()[filename]
    committed = (GENERATED / filename).read_text()
    assert committed == expected, (
        f"{filename} is stale: run `python -m clusterspace.clusters.codegen` and commit the result")


def test_generator_rejects_mismatched_lengths() -> None:
    import sympy as sp

    x, y = sp.symbols("x y")
    with pytest.raises(ValueError, match="same length"):
        codegen.generate_module(codegen.SymbolicCluster([x, y], [x], [x], [y], "test"))


@pytest.mark.parametrize("name", ["pair", "triangle", "triangle_leader", "square"])
def test_fused_scalar_functions_equal_the_matrices(name: str) -> None:
    """The compiled engine's fused functions (never forming J or J⁻¹) give the generated matrices' squared
    Frobenius norms and J⁻¹·u, over random well-separated configurations (plain Python, no numba)."""
    import importlib
    import math

    import numpy as np

    import clusterspace as cs

    module = importlib.import_module(f"clusterspace.clusters._generated.{name}")
    definition = cs.cluster(name)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(200):
        R = rng.uniform(-3.0, 3.0, definition.size)
        positions = R.reshape(-1, 3)[:, :2]
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.eye(len(positions)) * 9
        centroid = positions.mean(axis=0)
        if gaps.min() < 0.3 or np.linalg.norm(positions - centroid, axis=1).min() < 0.3:
            continue
        C = definition.forward(R)
        J, Ji = module.jacobian(R), module.inverse_jacobian(C)
        u = rng.normal(size=definition.size)
        out = np.full(definition.size, np.nan)
        norm2 = module.inverse_jacobian_apply_one(C, u, out)
        assert math.isclose(module.jacobian_norm2_one(R), float(np.sum(J * J)), rel_tol=1e-12)
        assert math.isclose(norm2, float(np.sum(Ji * Ji)), rel_tol=1e-12)
        np.testing.assert_allclose(out, Ji @ u, rtol=1e-12, atol=1e-12)
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("filename", sorted(codegen.builtin_modules()))
def test_scalar_functions_print_no_negative_powers(filename: str) -> None:
    """numba raises ZeroDivisionError for 0.0**-2 whatever its error model, so the scalar functions (from
    forward_one on) print negative powers as divisions: a coincident configuration gives inf or NaN."""
    text = (GENERATED / filename).read_text()
    assert "**(-" not in text.split("def forward_one")[1]
