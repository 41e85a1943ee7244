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
