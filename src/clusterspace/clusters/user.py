"""User-defined clusters from sympy: name 3n variables, write the forward kinematics, get the rest.

A cluster definition names its 3n variables, its forward kinematics and, when it has one, a closed-form
inverse. :func:`define_cluster` takes them as sympy expressions and derives what is missing, as the
compiled functions every cluster provides (:mod:`clusterspace.clusters.abi`), printed by the same
generator as the built-in clusters' (:mod:`clusterspace.clusters.codegen`):

- the Jacobian ``J = ∂C/∂R`` and its squared norm, differentiated symbolically from the forward kinematics;
- with a closed-form inverse, the inverse Jacobian and its product with a cluster velocity, differentiated
  from the inverse; without one, the inverse position kinematics by Newton's method on the forward map
  (:mod:`clusterspace.clusters.newton`), started from a guess (:attr:`ClusterDefinition.newton_guess`, or
  the current pose with :meth:`ClusterDefinition.inverse_from`), and ``J⁻¹ = inv(J)`` at the solved
  poses;
- the singularity tests, from expressions that are zero where a named condition holds (by default, a
  configuration is singular where the transforms or their Jacobians are not finite).

The generated module is written once into the kernel cache (:func:`clusterspace._jit.cache_dir`), named by
a hash of the expressions, and compiled and cached like every kernel: defining the same cluster again — in
this process or a later one — touches neither sympy's differentiation nor numba's compiler. sympy is
needed only to *define* a cluster.

:func:`register_cluster` stores a definition under its name so that :func:`clusterspace.cluster` finds it
like a built-in one (``cs.cluster(name)``); :func:`registered` is the read-only view of the registry.

Variable order follows the built-in clusters: the cluster symbols are ``(xc, yc, θc, φ1, ..., φn,
shape...)`` — the pose of the cluster frame, the robots' yaws relative to it, then the shape — because the
controller treats ``variables[3:3 + n]`` as the robots' relative headings. Units are ``"m"`` or ``"rad"``;
``"rad"`` variables are wrapped to [-π, π).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import os
import sys
import types
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace._jit import announced, cache_dir
from clusterspace.clusters import codegen
from clusterspace.clusters.definition import ClusterDefinition, validate_vector
from clusterspace.clusters.newton import CONTINUATION_STAGES, NEWTON_MAX_ITERATIONS, NEWTON_TOLERANCE
from clusterspace.errors import InverseKinematicsError

__all__ = [
    "CONTINUATION_STAGES",
    "NEWTON_MAX_ITERATIONS",
    "NEWTON_TOLERANCE",
    "InverseKinematicsError",
    "UserClusterDefinition",
    "define_cluster",
    "register_cluster",
    "registered",
    "unregister_cluster",
]

Array = NDArray[np.float64]
Singularities = Mapping[str, Any] | Sequence[tuple[str, Any]]

_UNITS = ("m", "rad")


@dataclasses.dataclass(frozen=True, eq=False)
class UserClusterDefinition(ClusterDefinition):
    """A :class:`ClusterDefinition` built by :func:`define_cluster`; ``source_code`` is the generated
    module, ``module_path`` where it lies in the kernel cache."""

    source_code: str = dataclasses.field(default="", repr=False)
    module_path: Path | None = dataclasses.field(default=None, repr=False)


def _module_name(sym: codegen.SymbolicCluster) -> str:
    """The name of the generated module of ``sym``: a hash of its expressions (and of the generator)."""
    import sympy

    expressions = (tuple(sym.robot), tuple(sym.cluster), tuple(sym.forward),
                   None if sym.inverse is None else tuple(sym.inverse), sym.robot_singularities,
                   sym.cluster_singularities)
    # The generator's source is part of the key: without JIT the cache folder is not versioned.
    digest = hashlib.sha256(Path(codegen.__file__).read_bytes() + sympy.srepr(expressions).encode())
    return f"clusterspace_user_cluster_{digest.hexdigest()[:20]}"


def _module(sym: codegen.SymbolicCluster, module_name: str) -> tuple[types.ModuleType, str, Path]:
    """The generated module ``module_name`` of ``sym`` from the kernel cache, generated and written there
    first when it is not yet."""
    folder = cache_dir() / "user_clusters"
    path = folder / f"{module_name}.py"
    if module_name in sys.modules:
        module = sys.modules[module_name]
        return module, path.read_text() if path.exists() else "", path
    if not path.exists():
        text = codegen.generate_module(
            sym, "Written into the kernel cache by clusterspace.clusters.user.define_cluster;\n"
            "any definition with the same expressions reuses it.")
        folder.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(text)
        os.replace(partial, path)  # whole, even when another process writes it too
    spec = importlib.util.spec_from_file_location(module_name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    return module, path.read_text(), path


def _symbol_vector(values: Sequence[Any], what: str) -> list[Any]:
    import sympy

    symbols = [sympy.sympify(v) for v in values]
    if not all(isinstance(s, sympy.Symbol) for s in symbols):
        raise ValueError(f"{what} must be sympy Symbols; got {symbols}")
    names = [str(s) for s in symbols]
    duplicates = sorted({v for v in names if names.count(v) > 1})
    if duplicates:
        raise ValueError(f"{what} repeat the names {duplicates}")
    return symbols


def _expressions(values: Sequence[Any], symbols: Sequence[Any], what: str, over: str,
                 count: int | None = None) -> list[Any]:
    import sympy

    exprs = [sympy.sympify(e) for e in values]
    if count is not None and len(exprs) != count:
        raise ValueError(f"{what} needs {count} expressions, one per variable; got {len(exprs)}")
    stray = set().union(*(e.free_symbols for e in exprs)) - set(symbols)
    if stray:
        raise ValueError(f"{what} may use only the {over} symbols; it also uses {sorted(map(str, stray))}")
    return exprs


def _singularities(value: Singularities | None, symbols: Sequence[Any], what: str,
                   over: str) -> list[tuple[str, Any]] | None:
    """``{condition: expression}`` (or pairs) as pairs with the expressions checked."""
    if value is None:
        return None
    if callable(value) or not isinstance(value, Mapping | Sequence):
        got = "a function" if callable(value) else repr(value)
        raise TypeError(f"{what} must map each condition to a sympy expression that is zero (at most "
                        f"{codegen.SINGULAR_TOLERANCE:g}) where it holds, e.g. "
                        "{'robots 1 and 2 coincide': sympy.sqrt((x2 - x1)**2 + (y2 - y1)**2)}; got " + got)
    pairs = list(value.items()) if isinstance(value, Mapping) else [tuple(p) for p in value]
    if not all(len(p) == 2 and isinstance(p[0], str) for p in pairs):
        raise ValueError(f"{what} must be {{condition: expression}} or (condition, expression) pairs")
    exprs = _expressions([e for _, e in pairs], symbols, what, over)
    return [(c, e) for (c, _), e in zip(pairs, exprs, strict=True)]


def define_cluster(
    name: str,
    robot_symbols: Sequence[Any],
    cluster_symbols: Sequence[Any],
    forward: Sequence[Any],
    inverse: Sequence[Any] | None = None,
    *,
    units: Sequence[str],
    shape_variables: Sequence[str],
    description: str = "",
    robot_singularities: Singularities | None = None,
    cluster_singularities: Singularities | None = None,
    newton_guess: ArrayLike | None = None,
) -> UserClusterDefinition:
    """A cluster definition from sympy expressions (see the module docstring and ``docs/clusters.md``).

    - ``robot_symbols``: the 3n robot-space symbols ``(x1, y1, θ1, ..., xn, yn, θn)``.
    - ``cluster_symbols``: the 3n cluster-space symbols ``(xc, yc, θc, φ1, ..., φn, shape...)``; their
      names become :attr:`ClusterDefinition.variables`.
    - ``forward``: 3n expressions in the robot symbols, one per cluster variable.
    - ``inverse``: 3n expressions in the cluster symbols, one per robot variable, or ``None`` to solve the
      inverse kinematics by Newton's method from ``newton_guess``.
    - ``units``: ``"m"`` or ``"rad"`` per cluster variable; ``shape_variables``: names of the shape group.
    - ``robot_singularities`` / ``cluster_singularities``: ``{condition: expression}``, each expression (in
      the robot, resp. cluster, symbols) at or below the singular tolerance (1e-9) where its condition
      holds — a distance that must not vanish, or a length that must stay positive. By default a
      configuration is singular where the transforms or their Jacobians are not finite (without a
      closed-form inverse, the cluster side is then checked only through Newton).
    - ``newton_guess``: robot poses (3n,) to start Newton from; by default robots on a circle of radius
      1 m about the origin, numbered counter-clockwise, yaws 0. Newton keeps the solution branch of the
      guess (e.g. a formation's handedness).

    Raises ``ValueError`` naming what is inconsistent. Requires sympy.
    """
    robot = _symbol_vector(robot_symbols, "robot_symbols")
    cluster = _symbol_vector(cluster_symbols, "cluster_symbols")
    m = len(robot)
    if m == 0 or m % 3 or len(cluster) != m:
        raise ValueError(f"cluster {name!r} needs 3n robot symbols and as many cluster symbols; got "
                         f"{len(robot)} and {len(cluster)}")
    n = m // 3
    fwd = _expressions(forward, robot, "forward", "robot", m)
    inv = None if inverse is None else _expressions(inverse, cluster, "inverse", "cluster", m)
    units = tuple(units)
    if len(units) != m or any(u not in _UNITS for u in units):
        raise ValueError(f"cluster {name!r} needs {m} units, each 'm' or 'rad'; got {units}")
    unknown = sorted(set(shape_variables) - {str(s) for s in cluster})
    if unknown:
        raise ValueError(f"cluster {name!r}: shape variables {unknown} are not cluster symbols")
    sym = codegen.SymbolicCluster(
        robot=robot, cluster=cluster, forward=fwd, inverse=inv,
        source="the expressions given to define_cluster",
        robot_singularities=_singularities(robot_singularities, robot, "robot_singularities", "robot"),
        cluster_singularities=_singularities(cluster_singularities, cluster, "cluster_singularities",
                                             "cluster"))
    module_name = _module_name(sym)
    guess: Array | None = None
    if inv is None:
        if newton_guess is None:
            angle = 2 * np.pi * np.arange(n) / n
            guess = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=-1).reshape(m)
        else:
            guess = validate_vector(newton_guess, m, "newton_guess", [f"{v}{i}" for i in range(1, n + 1)
                                                                      for v in ("x", "y", "theta")])
            if guess.shape != (m,):
                raise ValueError(f"newton_guess must have shape ({m},); got {guess.shape}")
    # numba compiles C callbacks without its compile event: say so where they are not in the cache yet.
    from numba.core.errors import NumbaError

    with announced(f"user_clusters/{module_name}", f"the kernels of the user cluster {name!r}"):
        try:
            module, source, path = _module(sym, module_name)
            definition = UserClusterDefinition.compile(
                vars(module), name=name, n_robots=n, variables=[str(s) for s in cluster], units=units,
                shape_variables=shape_variables, description=description, newton_guess=guess)
        except (NumbaError, NotImplementedError) as exc:   # an expression without a numeric form (sympy's
            # printer) or that numba cannot type: say which cluster, in one line
            first = next((line.strip() for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
            raise ValueError(f"cluster {name!r}: its expressions do not compile to a kernel ({first[:200]}); "
                             f"use functions of sympy that have a numeric form (sin, cos, atan2, sqrt, "
                             f"Abs, ...)") from None
    result = dataclasses.replace(definition, source_code=source, module_path=path)
    if guess is not None:
        with np.errstate(all="ignore"):
            J0 = result.raw_jacobian(guess)
            ok = np.isfinite(result.raw_forward(guess)).all() and np.isfinite(J0).all()
            if not ok or np.linalg.cond(J0) > 1e12:
                raise ValueError(f"cluster {name!r}: newton_guess {guess.tolist()} is a singular "
                                 "configuration (J not finite or not invertible); choose another guess")
    return result


# -- the registry -----------------------------------------------------------------------------------
_REGISTRY: dict[str, ClusterDefinition] = {}


def register_cluster(definition: ClusterDefinition, *, replace: bool = False) -> None:
    """Make ``definition`` available under ``definition.name`` (intended use: ``cs.cluster(name)``).

    Raises ``ValueError`` if the name is a built-in cluster, or already registered and ``replace`` is
    false.
    """
    from clusterspace.clusters import BUILTINS

    name = definition.name
    if name in _REGISTRY:
        if not replace and _REGISTRY[name] is not definition:
            raise ValueError(f"a cluster named {name!r} is already registered; pass replace=True to "
                             "replace it")
    elif name in BUILTINS:
        raise ValueError(f"{name!r} is a built-in cluster; register yours under another name")
    _REGISTRY[name] = definition


def unregister_cluster(name: str) -> None:
    """Forget the registered cluster ``name``; ``KeyError`` if none is registered under it."""
    try:
        del _REGISTRY[name]
    except KeyError:
        raise KeyError(f"no cluster named {name!r} is registered; registered: "
                       f"{', '.join(sorted(_REGISTRY)) or 'none'}") from None


def registered() -> Mapping[str, ClusterDefinition]:
    """The registered user clusters by name (a read-only view)."""
    return types.MappingProxyType(_REGISTRY)
