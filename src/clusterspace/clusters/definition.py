"""The cluster definition: a named set of 3n cluster variables and its exact transforms.

Shape convention (used everywhere in clusterspace): a robot-space vector is ``(..., 3n)`` ordered
``(x1, y1, θ1, ..., xn, yn, θn)`` in metres and radians, yaw counter-clockwise from +x (ROS REP 103);
a cluster-space vector is ``(..., 3n)`` ordered as :attr:`ClusterDefinition.variables`; Jacobians are
``(..., 3n, 3n)``. Leading dimensions are a batch and broadcast: one call with ``(10000, 3n)`` is one
compiled loop.

A definition is its compiled kinematics (:mod:`clusterspace.clusters.abi`): the functions of one
configuration that the simulation kernels call, and that the methods here apply to every row of a batch.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Self, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace._jit import JIT, address, kinematic
from clusterspace.angles import wrap
from clusterspace.clusters import abi
from clusterspace.errors import InverseKinematicsError, SingularConfigurationError

__all__ = ["SINGULAR_TOLERANCE", "ClusterDefinition", "heading_meaning", "validate_vector"]

#: Distances (m) at or below which a configuration is treated as singular.
SINGULAR_TOLERANCE = 1e-9

Array = NDArray[np.float64]

#: The compiled functions of a definition: abi.Kinematics field -> (generated function name, signature).
_FUNCTIONS = {
    "forward": ("forward_one", abi.FORWARD),
    "inverse": ("inverse_one", abi.INVERSE),
    "jacobian": ("jacobian_one", abi.JACOBIAN),
    "inverse_jacobian": ("inverse_jacobian_one", abi.INVERSE_JACOBIAN),
    "jacobian_norm2": ("jacobian_norm2_one", abi.NORM2),
    "apply": ("inverse_jacobian_apply_one", abi.APPLY),
    "robot_singular": ("robot_singular_one", abi.SINGULAR),
    "cluster_singular": ("cluster_singular_one", abi.SINGULAR),
}


def heading_meaning(i: int | str) -> str:
    """What ``phi<i>`` is in every built-in cluster (the controller reads ``variables[3:3 + n]`` so)."""
    return f"yaw of robot {i} counter-clockwise from the cluster's X_c axis: θ{i} + θc"


def validate_vector(x: ArrayLike, size: int, name: str, labels: Sequence[str]) -> Array:
    """``x`` as a float array of shape ``(..., size)``, or ``ValueError`` naming what is wrong.

    ``labels`` name the entries of the last axis (used to point at a NaN or inf).
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers of shape (..., {size}): {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}) ordered ({', '.join(labels)}); "
                         f"got shape {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        index = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise ValueError(f"{name}{list(index)} = {arr[index]} ({labels[index[-1]]}) is not finite")
    return arr


@functools.cache
def _compiled(function: Callable[..., Any], signature: object) -> object:
    """``function`` compiled as a kinematics function of ``signature`` (once per process)."""
    return kinematic(signature)(function)


def _rows(x: Array, size: int) -> Array:
    """``x (..., size)`` as a C-contiguous, writable float64 ``(M, size)`` (the kernels' arrays)."""
    rows = np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(-1, size))
    return rows if rows.flags.writeable else rows.copy()


@dataclasses.dataclass(frozen=True, eq=False)
class ClusterDefinition:
    """A cluster: its variables and exact forward/inverse kinematics and Jacobians.

    Build one with :meth:`compile` from a cluster module's functions, or get a built-in with
    :func:`clusterspace.cluster`. The public methods validate their input (shape ``(..., 3n)``, finite)
    and raise :class:`~clusterspace.SingularConfigurationError` at singular configurations instead of
    returning NaN; the ``raw_*`` methods do neither (NaN in, NaN out).
    """

    name: str
    n_robots: int
    variables: tuple[str, ...]
    #: Unit of each cluster variable (``"m"`` or ``"rad"``).
    units: tuple[str, ...]
    #: The cluster variables that describe the formation's shape (regulated as the "shape" group).
    shape_variables: tuple[str, ...]
    description: str
    #: The singular robot configurations, by index of ``kinematics.robot_singular`` minus one.
    robot_conditions: tuple[str, ...]
    #: The singular cluster states, likewise.
    cluster_conditions: tuple[str, ...]
    #: The compiled functions (kept alive here) and what kernels call them by.
    functions: abi.Kinematics = dataclasses.field(repr=False)
    kinematics: abi.Kinematics = dataclasses.field(repr=False)
    #: Robot poses (3n,) Newton's method starts from by default (clusters without a closed-form inverse).
    newton_guess: Array | None = dataclasses.field(default=None, repr=False)
    #: What each cluster variable is, one line each ("" where the definition does not say).
    meanings: tuple[str, ...] = dataclasses.field(default=(), repr=False)

    def __post_init__(self) -> None:
        n = 3 * self.n_robots
        if len(self.variables) != n or len(self.units) != n or len(self.meanings) != n:
            raise ValueError(f"cluster {self.name!r} needs {n} variables, units and meanings")
        if any(u not in ("m", "rad") for u in self.units):
            raise ValueError(f"cluster {self.name!r}: units must be 'm' or 'rad', got {self.units}")
        unknown = set(self.shape_variables) - set(self.variables)
        if unknown:
            raise ValueError(f"cluster {self.name!r}: shape variables {sorted(unknown)} are not variables")

    @classmethod
    def compile(cls, functions: Mapping[str, object], *, name: str, n_robots: int,
                variables: Sequence[str], units: Sequence[str], shape_variables: Sequence[str],
                description: str, meanings: Sequence[str] | None = None,
                newton_guess: Array | None = None) -> Self:
        """A definition from the namespace of a generated module (:mod:`clusterspace.clusters.codegen`):
        its functions of one configuration (``forward_one``, ``inverse_one``, ...), each compiled with
        :func:`clusterspace._jit.kinematic`, and its ``ROBOT_CONDITIONS`` and ``CLUSTER_CONDITIONS``.
        Without ``inverse_one`` the inverse is solved by Newton's method from ``newton_guess``.
        ``meanings``: one line per variable saying what it is (default: none said)."""
        newton = "inverse_one" not in functions
        compiled: dict[str, Any]
        addresses: dict[str, Any]
        compiled, addresses = {}, {}
        for field, (function_name, signature) in _FUNCTIONS.items():
            function = functions.get(function_name)
            if not callable(function):
                if not (newton and field in ("inverse", "inverse_jacobian", "apply")):
                    raise ValueError(f"cluster {name!r} has no {function_name}")
                compiled[field], addresses[field] = None, 0 if JIT else None
                continue
            compiled[field] = _compiled(function, signature)
            addresses[field] = address(compiled[field])
        angular = np.array([u == "rad" for u in units])
        return cls(name=name, n_robots=n_robots, variables=tuple(variables), units=tuple(units),
                   shape_variables=tuple(shape_variables), description=description,
                   robot_conditions=tuple(cast(Sequence[str], functions["ROBOT_CONDITIONS"])),
                   cluster_conditions=tuple(cast(Sequence[str], functions["CLUSTER_CONDITIONS"])),
                   functions=abi.Kinematics(**compiled, newton=newton, angular=angular),
                   kinematics=abi.Kinematics(**addresses, newton=newton, angular=angular),
                   newton_guess=newton_guess,
                   meanings=tuple(meanings) if meanings is not None else ("",) * len(variables))

    # -- derived descriptions -------------------------------------------------------------------
    @property
    def size(self) -> int:
        """3n, the dimension of robot space and cluster space."""
        return 3 * self.n_robots

    @property
    def robot_labels(self) -> tuple[str, ...]:
        """Names of the robot-space entries: ``("x1", "y1", "theta1", ...)``."""
        return tuple(f"{v}{i}" for i in range(1, self.n_robots + 1) for v in ("x", "y", "theta"))

    @property
    def angular(self) -> NDArray[np.bool_]:
        """Boolean mask (3n,) of the cluster variables that are angles (wrapped to [-π, π))."""
        return np.array([u == "rad" for u in self.units])

    @property
    def heading_variables(self) -> tuple[str, ...]:
        """The robots' yaws relative to the cluster (φi): not regulated for differential drive."""
        return self.variables[3:3 + self.n_robots]

    @property
    def closed_form_inverse(self) -> bool:
        """Whether the inverse is a formula (else Newton's method on the forward map)."""
        return not self.kinematics.newton

    def index(self, variable: str) -> int:
        """Position of a cluster variable in the cluster vector."""
        try:
            return self.variables.index(variable)
        except ValueError:
            raise KeyError(f"cluster {self.name!r} has no variable {variable!r}; "
                           f"its variables are {', '.join(self.variables)}") from None

    # -- raw transforms: any batch shape, no validation --------------------------------------------
    def raw_forward(self, R: ArrayLike) -> Array:
        """Forward kinematics ``(..., 3n) -> (..., 3n)``, angles unwrapped (NaN where undefined)."""
        rows = _rows(np.asarray(R), self.size)
        out = np.empty_like(rows)
        abi.map_forward(self.kinematics, rows, out)
        return out.reshape(np.shape(R))

    def raw_inverse(self, C: ArrayLike, guess: ArrayLike | None = None) -> tuple[Array, Array]:
        """Inverse kinematics ``(..., 3n) -> (..., 3n)`` and the residual of each configuration
        ``(...,)``: NaN poses where Newton's method did not converge. ``guess``: robot poses to start
        from (default :attr:`newton_guess`; a closed form ignores it)."""
        shape = np.shape(C)
        rows = _rows(np.asarray(C), self.size)
        out, residual = np.empty_like(rows), np.empty(rows.shape[0])
        abi.map_inverse(self.kinematics, rows, self._starts(guess, shape), out, residual,
                        np.empty(abi.work_size(self.size)))
        return out.reshape(shape), residual.reshape(shape[:-1])

    def raw_jacobian(self, R: ArrayLike) -> Array:
        """``dC/dR (..., 3n, 3n)`` at robot poses ``(..., 3n)``."""
        rows = _rows(np.asarray(R), self.size)
        out = np.empty((rows.shape[0], self.size, self.size))
        abi.map_jacobian(self.kinematics, rows, out)
        return out.reshape(*np.shape(R), self.size)

    def raw_inverse_jacobian(self, C: ArrayLike, guess: ArrayLike | None = None) -> Array:
        """``dR/dC (..., 3n, 3n)`` at cluster states ``(..., 3n)``."""
        shape = np.shape(C)
        rows = _rows(np.asarray(C), self.size)
        out = np.empty((rows.shape[0], self.size, self.size))
        abi.map_inverse_jacobian(self.kinematics, rows, self._starts(guess, shape), out,
                                 np.empty(abi.work_size(self.size)))
        return out.reshape(*shape, self.size)

    def _starts(self, guess: ArrayLike | None, shape: tuple[int, ...]) -> Array:
        """Newton's starting poses ``(M, 3n)`` for cluster states of ``shape``: ``guess``, else
        :attr:`newton_guess`, else zeros."""
        start = self.newton_guess if guess is None else guess
        return _rows(np.broadcast_to(np.asarray(0.0 if start is None else start, dtype=np.float64), shape),
                     self.size)

    def turn_direction(self, C: ArrayLike) -> float:
        """How the robots' places turn about the cluster frame's origin (xc, yc) as θc grows, at the cluster
        state ``C (3n,)``: +1 counter-clockwise, -1 clockwise (every built-in: eq. 5 measures θc clockwise
        from +y), 0 when they do not turn rigidly with it (or the definition has no θc)."""
        if len(self.units) < 3 or self.units[2] != "rad":
            return 0.0
        C = np.asarray(C, dtype=np.float64)
        R, _ = self.raw_inverse(C)
        rdot = self.raw_inverse_jacobian(C, guess=R)[:, 2]
        rel = R.reshape(-1, 3)[:, :2] - C[:2]
        velocity = rdot.reshape(-1, 3)[:, :2]
        far = int(np.argmax(np.hypot(*rel.T)))
        spin = (rel[far, 0] * velocity[far, 1] - rel[far, 1] * velocity[far, 0]) / float(rel[far] @ rel[far])
        if not np.isfinite(spin) or abs(abs(spin) - 1.0) > 1e-6:
            return 0.0
        return 1.0 if spin > 0 else -1.0

    # -- singularities ---------------------------------------------------------------------------
    def _codes(self, V: Array, robot: bool) -> NDArray[np.int64]:
        rows = _rows(V, self.size)
        codes = np.zeros(rows.shape[0], dtype=np.int64)
        (abi.map_robot_singular if robot else abi.map_cluster_singular)(self.kinematics, rows, codes)
        return codes.reshape(np.shape(V)[:-1])

    def robot_singularities(self, R: ArrayLike) -> list[tuple[str, NDArray[np.bool_]]]:
        """``(condition, mask)`` for every singular robot configuration of :attr:`robot_conditions`;
        ``mask`` (batch shape) is True where the condition holds (the first that holds, per row)."""
        codes = self._codes(np.asarray(R, dtype=np.float64), robot=True)
        return [(c, codes == k + 1) for k, c in enumerate(self.robot_conditions)]

    def cluster_singularities(self, C: ArrayLike) -> list[tuple[str, NDArray[np.bool_]]]:
        """Likewise for cluster states and :attr:`cluster_conditions`."""
        codes = self._codes(np.asarray(C, dtype=np.float64), robot=False)
        return [(c, codes == k + 1) for k, c in enumerate(self.cluster_conditions)]

    def _raise_if_singular(self, V: Array, robot: bool) -> None:
        codes = self._codes(V, robot)
        if np.any(codes):
            first = np.argwhere(codes)[0] if codes.ndim else ()
            names = self.robot_conditions if robot else self.cluster_conditions
            code = int(codes[tuple(first)])
            condition = names[code - 1] if code <= len(names) else "a singular configuration"
            kind = "configuration" if robot else "cluster state"
            where = f" at batch index {list(map(int, first))}" if codes.ndim else ""
            raise SingularConfigurationError(f"singular {self.name} {kind}: {condition}{where}")

    # -- transforms ----------------------------------------------------------------------------
    def check_robots(self, R: ArrayLike) -> Array:
        """Validated robot poses ``(..., 3n)``; raises at singular configurations."""
        arr = validate_vector(R, self.size, "robot poses R", self.robot_labels)
        self._raise_if_singular(arr, robot=True)
        return arr

    def check_cluster(self, C: ArrayLike) -> Array:
        """Validated cluster state ``(..., 3n)``; raises at singular configurations."""
        arr = validate_vector(C, self.size, "cluster state C", self.variables)
        self._raise_if_singular(arr, robot=False)
        return arr

    def wrap_cluster(self, C: ArrayLike) -> Array:
        """``C`` with its angular variables wrapped to [-π, π) (a new array)."""
        out = np.array(C, dtype=np.float64, copy=True)
        out[..., self.angular] = wrap(out[..., self.angular])
        return out

    def forward(self, R: ArrayLike) -> Array:
        """Forward position kinematics: robot poses ``(..., 3n)`` -> cluster state ``(..., 3n)``."""
        return self.wrap_cluster(self.raw_forward(self.check_robots(R)))

    def inverse(self, C: ArrayLike) -> Array:
        """Inverse position kinematics: cluster state ``(..., 3n)`` -> robot poses ``(..., 3n)``
        (Newton's method from :attr:`newton_guess` where there is no closed form)."""
        return self._inverse(self.check_cluster(C), None)

    def inverse_from(self, C: ArrayLike, guess: ArrayLike) -> Array:
        """Inverse kinematics ``(..., 3n)`` by Newton from ``guess`` robot poses ``(..., 3n)`` (e.g. the
        current pose); a closed-form inverse validates and ignores ``guess``. Raises
        :class:`~clusterspace.InverseKinematicsError` when Newton does not converge."""
        arr = self.check_cluster(C)
        start = validate_vector(guess, self.size, "guess", self.robot_labels)
        shape = np.broadcast_shapes(start.shape, arr.shape)
        return self._inverse(np.broadcast_to(arr, shape), np.broadcast_to(start, shape))

    def _inverse(self, C: Array, guess: Array | None) -> Array:
        R, residual = self.raw_inverse(C, guess)
        failed = ~np.all(np.isfinite(R), axis=-1)
        if np.any(failed):
            from clusterspace.clusters.newton import CONTINUATION_STAGES, NEWTON_MAX_ITERATIONS

            bad = np.argwhere(np.atleast_1d(failed))
            worst = np.max(np.where(np.isfinite(residual[failed]), residual[failed], np.inf))
            where = f"; first at batch index {list(map(int, bad[0]))}" if np.ndim(failed) else ""
            raise InverseKinematicsError(
                f"inverse kinematics did not converge for {len(bad)} of {np.size(failed)} configurations "
                f"(max residual {worst:.3g} after {NEWTON_MAX_ITERATIONS} Newton iterations from the guess "
                f"and {CONTINUATION_STAGES} continuation stages{where}): the cluster state may be "
                "unreachable, or start nearer with inverse_from(C, guess)")
        R[..., 2::3] = wrap(R[..., 2::3])
        return R

    def jacobian(self, R: ArrayLike) -> Array:
        """Jacobian ``J = dC/dR`` ``(..., 3n, 3n)`` at robot poses ``(..., 3n)`` (so Ċ = J Ṙ)."""
        return self.raw_jacobian(self.check_robots(R))

    def inverse_jacobian(self, C: ArrayLike) -> Array:
        """Inverse Jacobian ``J⁻¹ = dR/dC`` ``(..., 3n, 3n)`` at cluster state ``(..., 3n)``; for a
        cluster without a closed-form inverse, ``inv(J)`` at the poses Newton's method finds."""
        arr = self.check_cluster(C)
        if self.kinematics.newton:
            self._inverse(arr, None)  # raises where Newton fails
        result = self.raw_inverse_jacobian(arr)
        if not np.all(np.isfinite(result)):
            raise SingularConfigurationError(f"singular {self.name} cluster state: the Jacobian J is "
                                             "singular at the robot poses inverse(C), so J⁻¹ is undefined "
                                             "there")
        return result

    def condition_number(self, R: ArrayLike) -> Array:
        """The Frobenius condition number ``κ_F = ‖J‖_F ‖J⁻¹‖_F`` of ``J(R)`` (..., ): the
        nearness-to-singularity measure the controller watches (``control.condition_threshold``, the
        ``condition`` of a run, ``max_condition_number``). It bounds the 2-norm one, ``κ₂ ≤ κ_F ≤ 3n κ₂``
        (``numpy.linalg.cond(J)``), and grows without bound as the configuration approaches a singularity
        (Mas et al. 2008, paper ref. [20]). J mixes metres and radians, so the number depends on the scale
        of the formation; compare it across configurations of similar size.
        """
        result: Array = np.linalg.cond(self.jacobian(R), "fro")
        return result
