"""User-defined clusters from sympy: name 3n variables, write the forward kinematics, get the rest.

A cluster definition names its 3n variables, its forward kinematics and, when it has one, a closed-form
inverse. :func:`define_cluster` takes them as sympy expressions and derives what is missing:

- the Jacobian ``J = ∂C/∂R``, differentiated symbolically from the forward kinematics;
- the inverse Jacobian ``J⁻¹ = ∂R/∂C``, differentiated from the closed-form inverse when one is given,
  otherwise ``inv(J(R))`` at the robot poses ``R = inverse(C)``;
- without a closed form, the inverse position kinematics by Newton's method on the forward map, started
  from a guess (:attr:`UserClusterDefinition.newton_guess`, or the current pose with
  :meth:`UserClusterDefinition.inverse_from`), raising :class:`InverseKinematicsError` with the number of
  configurations that did not converge and the worst residual.

The derived functions are printed once as vectorised numpy code (by
:mod:`clusterspace.clusters.codegen`), compiled, and cached in memory keyed by a hash of the expressions:
defining the same cluster again, in the same process, reuses the compiled functions without touching
sympy's differentiation or code generation. Nothing is written to disk; a new process derives again (a
few tenths of a second for a 3-robot cluster). sympy is needed only to *define* a cluster.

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
import linecache
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace.angles import wrap
from clusterspace.clusters import codegen
from clusterspace.clusters.definition import ClusterDefinition, SingularityCheck, validate_vector
from clusterspace.errors import InverseKinematicsError, SingularConfigurationError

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
Transform = Callable[[Array], Array]

#: Newton stops when every |F(R) - C| entry is at most this times max(1, max |C|) (m or rad).
NEWTON_TOLERANCE = 1e-12
#: Newton iterations per attempt (the direct attempt and each continuation stage).
NEWTON_MAX_ITERATIONS = 50
#: Stages of the continuation tried, for configurations where Newton from the guess fails, along the
#: straight path in cluster space from the guess's own cluster state to the requested one.
CONTINUATION_STAGES = 8

_UNITS = ("m", "rad")


# -- Newton's method on the forward map -------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class _Newton:
    """Inverse position kinematics by damped Newton iteration ``R ← R - s J(R)⁻¹ (F(R) - C)``."""

    forward: Transform
    jacobian: Transform
    angular: NDArray[np.bool_]      # (3n,) cluster variables compared modulo 2π
    guess: Array                    # (3n,) default starting robot poses

    def residual(self, R: Array, C: Array) -> Array:
        d = self.forward(R) - C
        return np.where(self.angular, wrap(d), d)

    def _iterate(self, C: Array, R: Array) -> tuple[Array, NDArray[np.bool_], Array]:
        """Newton from ``R`` (M, 3n) toward ``C`` (M, 3n): (solution, converged (M,), max |residual| (M,)).

        A step is halved (per configuration, up to 30 times) until it lowers the residual's 2-norm
        without changing the sign of det J: the iterates never cross the singular surface det J = 0, so
        the solution stays on the branch of the start (e.g. a formation's handedness).
        """
        R = R.copy()
        tol = NEWTON_TOLERANCE * np.maximum(1.0, np.max(np.abs(C), axis=-1))
        with np.errstate(all="ignore"):
            res = self.residual(R, C)
            err = np.max(np.abs(res), axis=-1)
            norm = np.linalg.norm(res, axis=-1)
            J = self.jacobian(R)
            side = np.sign(np.linalg.det(J))
            for _ in range(NEWTON_MAX_ITERATIONS):
                active = np.flatnonzero(~(err <= tol) & np.isfinite(err) & (side != 0))
                if active.size == 0:
                    break
                Ja, Ra, Ca = J[active], R[active], C[active]
                r = res[active]
                try:
                    step = np.linalg.solve(Ja, r[..., None])[..., 0]
                except np.linalg.LinAlgError:  # a singular J somewhere: least squares for all
                    step = (np.linalg.pinv(Ja) @ r[..., None])[..., 0]
                scale = np.ones(active.size)
                accepted = np.zeros(active.size, dtype=bool)
                for _ in range(30):
                    todo = np.flatnonzero(~accepted)
                    candidate = Ra[todo] - scale[todo, None] * step[todo]
                    c_res = self.residual(candidate, Ca[todo])
                    c_norm = np.linalg.norm(c_res, axis=-1)
                    c_J = self.jacobian(candidate)
                    good = ((c_norm < norm[active[todo]])
                            & (np.sign(np.linalg.det(c_J)) == side[active[todo]]))
                    rows = active[todo[good]]
                    R[rows], res[rows], J[rows] = candidate[good], c_res[good], c_J[good]
                    norm[rows] = c_norm[good]
                    err[rows] = np.max(np.abs(c_res[good]), axis=-1)
                    accepted[todo[good]] = True
                    if accepted.all():
                        break
                    scale[todo[~good]] /= 2
                if not accepted.any():
                    break  # no configuration can make progress
        return R, err <= tol, err

    def __call__(self, C: Array, guess: Array | None = None) -> Array:
        """Robot poses (..., 3n) with ``F(R) = C`` (angles mod 2π) from ``guess`` (..., 3n) or the default."""
        start = np.broadcast_to(self.guess if guess is None else guess, C.shape)
        batch, m = C.shape[:-1], C.shape[-1]
        Cf, R0 = C.reshape(-1, m), start.reshape(-1, m)
        R, ok, err = self._iterate(Cf, R0)
        failed = np.flatnonzero(~ok)
        if failed.size:
            # Continuation: walk from the guess's own cluster state to C, solving at each stage.
            with np.errstate(all="ignore"):
                C0 = self.forward(R0[failed])
            delta = Cf[failed] - C0
            delta = np.where(self.angular, wrap(delta), delta)
            Rs = R0[failed]
            for k in range(1, CONTINUATION_STAGES + 1):
                Rs, ok_s, err_s = self._iterate(C0 + (k / CONTINUATION_STAGES) * delta, Rs)
            better = ok_s | (err_s < err[failed])
            fixed = failed[better]
            R[fixed], ok[fixed], err[fixed] = Rs[better], ok_s[better], err_s[better]
        if not ok.all():
            bad = np.flatnonzero(~ok)
            worst = np.nanmax(np.where(np.isfinite(err[bad]), err[bad], np.inf))
            first = list(map(int, np.unravel_index(bad[0], batch)))
            where = f"; first at batch index {first}" if batch else ""
            raise InverseKinematicsError(
                f"inverse kinematics did not converge for {bad.size} of {ok.size} configurations "
                f"(max residual {worst:.3g} after {NEWTON_MAX_ITERATIONS} Newton iterations from the guess "
                f"and {CONTINUATION_STAGES} continuation stages{where}): the cluster state may be "
                "unreachable, or start nearer with inverse_from(C, guess)")
        return R.reshape(*batch, m)


@dataclasses.dataclass(frozen=True, eq=False)
class _JacobianInverse:
    """``J⁻¹(C) = inv(J(inverse(C)))`` for clusters without a closed-form inverse."""

    inverse: _Newton

    def __call__(self, C: Array) -> Array:
        J = self.inverse.jacobian(self.inverse(C))
        with np.errstate(all="ignore"):
            try:
                result = np.asarray(np.linalg.inv(J), dtype=np.float64)
            except np.linalg.LinAlgError:
                result = np.full(J.shape, np.nan)
            cond = np.linalg.cond(J) if np.isfinite(J).all() else np.full(J.shape[:-2], np.inf)
        if not (np.isfinite(result).all() and np.all(cond < 1e14)):
            raise SingularConfigurationError("the Jacobian J is singular at the robot poses inverse(C), so "
                                             "J⁻¹ is undefined there")
        return result


# -- default singularity checks: flag configurations where the transforms are not finite -------------
@dataclasses.dataclass(frozen=True, eq=False)
class _NonFinite:
    functions: tuple[Transform, ...]
    condition: str

    def __call__(self, V: Array) -> Sequence[tuple[str, NDArray[np.bool_]]]:
        bad = np.zeros(V.shape[:-1], dtype=bool)
        with np.errstate(all="ignore"):
            for f in self.functions:
                out = f(V)
                bad |= ~np.isfinite(out.reshape(*V.shape[:-1], -1)).all(axis=-1)
        return [(self.condition, bad)]


def _no_checks(V: Array) -> Sequence[tuple[str, NDArray[np.bool_]]]:
    return []


@dataclasses.dataclass(frozen=True, eq=False)
class UserClusterDefinition(ClusterDefinition):
    """A :class:`ClusterDefinition` built by :func:`define_cluster` from sympy expressions.

    ``closed_form_inverse`` says whether the inverse came from expressions or is solved by Newton's method
    from ``newton_guess`` (robot poses (3n,)). ``source_code`` is the generated numpy module.
    """

    closed_form_inverse: bool = True
    newton_guess: Array | None = dataclasses.field(default=None, repr=False)
    source_code: str = dataclasses.field(default="", repr=False)

    def inverse_from(self, C: ArrayLike, guess: ArrayLike) -> Array:
        """Inverse kinematics (..., 3n) by Newton from ``guess`` robot poses (..., 3n), e.g. the current pose.

        With a closed-form inverse, ``guess`` is validated and ignored. Raises
        :class:`InverseKinematicsError` when Newton does not converge.
        """
        arr = self.check_cluster(C)
        start = validate_vector(guess, self.size, "guess", self.robot_labels)
        if self.closed_form_inverse or not isinstance(self.raw_inverse, _Newton):
            return self.inverse(arr)
        shape = np.broadcast_shapes(start.shape, arr.shape)
        R = self.raw_inverse(np.broadcast_to(arr, shape), np.broadcast_to(start, shape))
        R[..., 2::3] = wrap(R[..., 2::3])
        return R


# -- compilation and its cache ----------------------------------------------------------------------
_COMPILED: dict[str, tuple[str, dict[str, Any]]] = {}


def _compile(name: str, robot: Sequence[Any], cluster: Sequence[Any], forward: Sequence[Any],
             inverse: Sequence[Any] | None) -> tuple[str, dict[str, Any]]:
    """Generated source and namespace (``forward``, ``jacobian`` [, ``inverse``, ``inverse_jacobian``])."""
    import sympy

    key = hashlib.sha256(sympy.srepr((tuple(robot), tuple(cluster), tuple(forward),
                                      None if inverse is None else tuple(inverse))).encode()).hexdigest()
    if key in _COMPILED:
        return _COMPILED[key]
    parts = [
        f'"""Generated by clusterspace.clusters.user.define_cluster({name!r}); not validated here."""\n\n'
        "import numpy\nfrom numpy.typing import NDArray\n",
        *codegen.function_sources(robot, cluster, forward, inverse),
    ]
    source = "\n\n".join(parts)
    filename = f"<clusterspace user cluster {name} {key[:12]}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(keepends=True), filename)
    namespace: dict[str, Any] = {"__name__": f"clusterspace.clusters.user._generated_{key[:12]}"}
    exec(compile(source, filename, "exec"), namespace)
    _COMPILED[key] = (source, namespace)
    return source, namespace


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


def _expressions(values: Sequence[Any], symbols: Sequence[Any], what: str, over: str) -> list[Any]:
    import sympy

    exprs = [sympy.sympify(e) for e in values]
    if len(exprs) != len(symbols):
        raise ValueError(f"{what} needs {len(symbols)} expressions, one per variable; got {len(exprs)}")
    stray = set().union(*(e.free_symbols for e in exprs)) - set(symbols)
    if stray:
        raise ValueError(f"{what} may use only the {over} symbols; it also uses "
                         f"{sorted(map(str, stray))}")
    return exprs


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
    robot_singularities: SingularityCheck | None = None,
    cluster_singularities: SingularityCheck | None = None,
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
    - ``robot_singularities`` / ``cluster_singularities``: callables returning ``(condition, mask)`` pairs
      (as the built-in clusters'); by default a configuration is singular where the transforms or their
      Jacobians evaluate to a non-finite number (one extra evaluation per call; without a closed-form
      inverse the cluster side is then checked only through Newton).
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
    fwd = _expressions(forward, robot, "forward", "robot")
    inv = None if inverse is None else _expressions(inverse, cluster, "inverse", "cluster")
    units = tuple(units)
    if len(units) != m or any(u not in _UNITS for u in units):
        raise ValueError(f"cluster {name!r} needs {m} units, each 'm' or 'rad'; got {units}")
    angular = np.array([u == "rad" for u in units])

    source, ns = _compile(name, robot, cluster, fwd, inv)
    raw_forward: Transform = ns["forward"]
    raw_jacobian: Transform = ns["jacobian"]
    robot_check = robot_singularities or _NonFinite(
        (raw_forward, raw_jacobian),
        "forward kinematics or Jacobian not finite (a singular configuration)")

    guess: Array | None = None
    if inv is not None:
        raw_inverse: Transform = ns["inverse"]
        raw_inverse_jacobian: Transform = ns["inverse_jacobian"]
        cluster_check = cluster_singularities or _NonFinite(
            (raw_inverse, ns["inverse_jacobian"]),
            "inverse kinematics or inverse Jacobian not finite (a singular cluster state)")
    else:
        if newton_guess is None:
            angle = 2 * np.pi * np.arange(n) / n
            guess = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=-1).reshape(m)
        else:
            guess = validate_vector(newton_guess, m, "newton_guess", [f"{v}{i}" for i in range(1, n + 1)
                                                                      for v in ("x", "y", "theta")])
            if guess.shape != (m,):
                raise ValueError(f"newton_guess must have shape ({m},); got {guess.shape}")
        with np.errstate(all="ignore"):
            J0 = raw_jacobian(guess)
            ok = np.isfinite(raw_forward(guess)).all() and np.isfinite(J0).all()
            if not ok or np.linalg.cond(J0) > 1e12:
                raise ValueError(f"cluster {name!r}: newton_guess {guess.tolist()} is a singular "
                                 "configuration (J not finite or not invertible); choose another guess")
        newton = _Newton(forward=raw_forward, jacobian=raw_jacobian, angular=angular, guess=guess)
        raw_inverse = newton
        raw_inverse_jacobian = _JacobianInverse(newton)
        cluster_check = cluster_singularities or _no_checks

    return UserClusterDefinition(
        name=name,
        n_robots=n,
        variables=tuple(str(s) for s in cluster),
        units=units,
        shape_variables=tuple(shape_variables),
        description=description,
        raw_forward=raw_forward,
        raw_inverse=raw_inverse,
        raw_jacobian=raw_jacobian,
        raw_inverse_jacobian=raw_inverse_jacobian,
        robot_singularities=robot_check,
        cluster_singularities=cluster_check,
        closed_form_inverse=inv is not None,
        newton_guess=guess,
        source_code=source,
    )


# -- the registry -----------------------------------------------------------------------------------
_REGISTRY: dict[str, ClusterDefinition] = {}


def register_cluster(definition: ClusterDefinition, *, replace: bool = False) -> None:
    """Make ``definition`` available under ``definition.name`` (intended use: ``cs.cluster(name)``).

    Raises ``ValueError`` if the name is a built-in cluster, or already registered and ``replace`` is
    false.
    """
    from clusterspace.clusters import available

    name = definition.name
    if name in _REGISTRY:
        if not replace and _REGISTRY[name] is not definition:
            raise ValueError(f"a cluster named {name!r} is already registered; pass replace=True to "
                             "replace it")
    elif name in {*available(), "polygon"}:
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
