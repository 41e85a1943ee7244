"""Regenerate the committed kinematics of the built-in symbolic clusters (a developer tool).

``python -m clusterspace.clusters.regenerate`` rewrites ``clusters/_generated/*.py`` from each built-in
cluster's ``symbolic()`` definition; ``tests/properties/test_codegen.py`` fails while a committed module is
stale. This module, not :mod:`clusterspace.clusters.codegen`, knows the list of built-ins, so the generator
and the cluster modules do not import each other.
"""

from __future__ import annotations

from pathlib import Path

from clusterspace.clusters import pair, square, triangle, triangle_leader
from clusterspace.clusters.codegen import generate_module

__all__ = ["BUILTIN", "builtin_modules", "write_builtin_modules"]

BUILTIN = (pair, square, triangle, triangle_leader)


def builtin_modules() -> dict[str, str]:
    """Generated source of every built-in symbolic cluster, keyed by module file name."""
    return {f"{module.__name__.rsplit('.', 1)[1]}.py": generate_module(module.symbolic())
            for module in BUILTIN}


def write_builtin_modules(directory: Path | None = None) -> list[Path]:
    """Regenerate the committed modules of the built-in clusters; return the paths written."""
    directory = directory or Path(__file__).parent / "_generated"
    written = []
    for filename, text in builtin_modules().items():
        path = directory / filename
        path.write_text(text)
        written.append(path)
    return written


if __name__ == "__main__":  # pragma: no cover - developer tool
    for path in write_builtin_modules():
        print(f"wrote {path}")
