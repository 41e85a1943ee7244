"""Cluster definitions and the registry that :func:`clusterspace.cluster` reads."""

from __future__ import annotations

from collections.abc import Callable

from clusterspace.clusters.definition import SINGULAR_TOLERANCE, ClusterDefinition

__all__ = ["SINGULAR_TOLERANCE", "ClusterDefinition", "available", "cluster"]


def _triangle() -> ClusterDefinition:
    from clusterspace.clusters import triangle

    return triangle.definition()


_BUILTINS: dict[str, Callable[[], ClusterDefinition]] = {"triangle": _triangle}


def available() -> tuple[str, ...]:
    """Names of the cluster definitions :func:`cluster` knows."""
    return tuple(sorted(_BUILTINS))


def cluster(name: str) -> ClusterDefinition:
    """The cluster definition called ``name`` (e.g. ``"triangle"``, the paper's 3-robot cluster).

    Raises ``KeyError`` listing the known names when ``name`` is unknown.
    """
    try:
        factory = _BUILTINS[name]
    except KeyError:
        raise KeyError(f"unknown cluster {name!r}; known clusters: {', '.join(available())}") from None
    return factory()
