"""Cluster definitions and the registry that :func:`clusterspace.cluster` reads.

Built-ins (each documented in its module, their variables in ``docs/clusters.md``):

- ``pair`` (2 robots), ``triangle`` (the paper's), ``triangle_leader`` (frame at robot 1), ``square``
  (4 robots): fixed size, kinematics generated from sympy and committed under ``_generated/``;
- ``polygon`` (n robots, ``n=`` required): hand-written vectorised kinematics for any n >= 3.

User-defined clusters (:mod:`clusterspace.clusters.user`) are found by name once registered: by your own
code, by a plugin that a mission file or a command names, or by an installed package's entry point,
loaded the first time its name is asked for (:mod:`clusterspace.clusters.plugins`).
"""

from __future__ import annotations

import importlib

from clusterspace.clusters.definition import SINGULAR_TOLERANCE, ClusterDefinition

__all__ = ["BUILTINS", "FIXED", "SINGULAR_TOLERANCE", "ClusterDefinition", "available", "cluster"]

#: Built-ins of one size: name -> module with a cached ``definition()``.
FIXED = ("pair", "square", "triangle", "triangle_leader")
#: Built-ins sized by ``n``: name -> module with a cached ``definition(n)``.
SIZED = ("polygon",)
#: Every built-in cluster's name (no user cluster may take one).
BUILTINS = (*FIXED, *SIZED)


def available() -> tuple[str, ...]:
    """Names of the cluster definitions :func:`cluster` knows.

    Returns
    -------
    tuple of str
        Sorted: built-in, registered, and those of the installed packages' entry points (not loaded
        until asked for).
    """
    from clusterspace.clusters.plugins import entry_point_names
    from clusterspace.clusters.user import registered

    return tuple(sorted({*BUILTINS, *registered(), *entry_point_names()}))


def cluster(name: str, n: int | None = None) -> ClusterDefinition:
    """The cluster definition called ``name``, e.g. ``cluster("triangle")``, ``cluster("polygon", n=6)``.

    A name that is neither built-in nor registered is looked up among the installed packages' entry
    points (:func:`clusterspace.clusters.plugins.from_entry_point`).

    Parameters
    ----------
    name : str
        A built-in (``pair``, ``triangle``, ``triangle_leader``, ``square``, ``polygon``) or a registered
        user cluster (:func:`available` lists them).
    n : int, optional
        The number of robots: required for sized definitions (``polygon``) and, for the others, must
        match their size when given.

    Returns
    -------
    ClusterDefinition
        The definition (cached: the same object for the same name and ``n``).

    Raises
    ------
    KeyError
        When ``name`` is unknown, listing the known names.
    ValueError
        For a bad ``n``.
    clusterspace.errors.PluginError
        For an entry point that fails.

    Examples
    --------
    >>> import clusterspace as cs
    >>> tri = cs.cluster("triangle")
    >>> tri.n_robots, tri.variables[:3]
    (3, ('xc', 'yc', 'thetac'))
    >>> cs.cluster("polygon", n=6).size
    18
    """
    if name in SIZED:
        if n is None:
            raise ValueError(f"cluster {name!r} needs the number of robots: cluster({name!r}, n=...)")
        definition: ClusterDefinition = importlib.import_module(f"clusterspace.clusters.{name}").definition(n)
        return definition
    if name in FIXED:
        definition = importlib.import_module(f"clusterspace.clusters.{name}").definition()
    else:
        from clusterspace.clusters.plugins import from_entry_point
        from clusterspace.clusters.user import registered

        found = registered().get(name) or from_entry_point(name)
        if found is None:
            raise KeyError(f"unknown cluster {name!r}; known clusters: {', '.join(available())}")
        definition = found
    if n is not None and n != definition.n_robots:
        raise ValueError(f"cluster {name!r} has {definition.n_robots} robots, not n = {n}")
    return definition
