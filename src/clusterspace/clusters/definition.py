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
    """What ``phi<i>`` is in every built-in cluster (the controller reads ``variables[3:3 + n]`` so).

    Parameters
    ----------
    i : int or str
        The robot's number (from 1).

    Returns
    -------
    str
        One line, for the tables of ``docs/clusters.md``.
    """
    return f"yaw of robot {i} counter-clockwise from the cluster's X_c axis: θ{i} + θc"


def validate_vector(x: ArrayLike, size: int, name: str, labels: Sequence[str]) -> Array:
    """``x`` as a float array of shape ``(..., size)``, or ``ValueError`` naming what is wrong.

    Parameters
    ----------
    x : array_like
        The values, ``(..., size)``.
    size : int
        The length of the last axis.
    name : str
        What ``x`` is, for the message (``"robot poses R"``).
    labels : sequence of str
        The names of the entries of the last axis (used to point at a NaN or inf).

    Returns
    -------
    numpy.ndarray
        ``x`` as float64, ``(..., size)``.

    Raises
    ------
    ValueError
        When ``x`` is not numbers, has another last axis, or holds a NaN or inf.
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

    Parameters
    ----------
    name : str
        The cluster's name (``"triangle"``).
    n_robots : int
        n, the number of robots.
    variables : tuple of str
        The 3n cluster variables, in the order of a cluster-space vector.
    units : tuple of str
        Unit of each cluster variable (``"m"`` or ``"rad"``).
    shape_variables : tuple of str
        The cluster variables that describe the formation's shape (regulated as the "shape" group).
    description : str
        One line saying what the cluster is.
    robot_conditions : tuple of str
        The singular robot configurations, by index of ``kinematics.robot_singular`` minus one.
    cluster_conditions : tuple of str
        The singular cluster states, likewise.
    functions : clusterspace.clusters.abi.Kinematics
        The compiled functions (kept alive here).
    kinematics : clusterspace.clusters.abi.Kinematics
        What kernels call them by (their addresses).
    newton_guess : numpy.ndarray, optional
        Robot poses ``(3n,)`` (m, rad) Newton's method starts from by default (clusters without a closed-form
        inverse).
    meanings : tuple of str, optional
        What each cluster variable is, one line each (``""`` where the definition does not say).

    Raises
    ------
    ValueError
        When there are not 3n variables, units and meanings, a unit is neither ``"m"`` nor ``"rad"``, or a
        shape variable is not a variable.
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
        """A definition from the namespace of a generated module (:mod:`clusterspace.clusters.codegen`).

        Its functions of one configuration (``forward_one``, ``inverse_one``, ...) are each compiled with
        :func:`clusterspace._jit.kinematic`. Without ``inverse_one`` the inverse is solved by Newton's method
        from ``newton_guess``.

        Parameters
        ----------
        functions : mapping of str to object
            The module's namespace: its ``*_one`` functions, ``ROBOT_CONDITIONS`` and ``CLUSTER_CONDITIONS``.
        name, n_robots, variables, units, shape_variables, description
            As in :class:`ClusterDefinition`.
        meanings : sequence of str, optional
            One line per variable saying what it is (default: none said).
        newton_guess : numpy.ndarray, optional
            Robot poses ``(3n,)`` (m, rad) Newton's method starts from.

        Returns
        -------
        ClusterDefinition
            The compiled definition.

        Raises
        ------
        ValueError
            When a function the definition needs is missing.
        """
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
        """Position of a cluster variable in the cluster vector.

        Parameters
        ----------
        variable : str
            One of :attr:`variables` (``"thetac"``).

        Returns
        -------
        int
            Its index in a cluster-space vector.

        Raises
        ------
        KeyError
            When the cluster has no such variable (the message lists them).
        """
        try:
            return self.variables.index(variable)
        except ValueError:
            raise KeyError(f"cluster {self.name!r} has no variable {variable!r}; "
                           f"its variables are {', '.join(self.variables)}") from None

    # -- raw transforms: any batch shape, no validation --------------------------------------------
    def raw_forward(self, R: ArrayLike) -> Array:
        """Forward kinematics ``(..., 3n) -> (..., 3n)``, unvalidated.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            Cluster state ``(..., 3n)``, angles unwrapped (NaN where undefined).
        """
        rows = _rows(np.asarray(R), self.size)
        out = np.empty_like(rows)
        abi.map_forward(self.kinematics, rows, out)
        return out.reshape(np.shape(R))

    def raw_inverse(self, C: ArrayLike, guess: ArrayLike | None = None) -> tuple[Array, Array]:
        """Inverse kinematics ``(..., 3n) -> (..., 3n)`` and the residual of each configuration, unvalidated.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).
        guess : array_like, optional
            Robot poses ``(..., 3n)`` to start Newton's method from (default :attr:`newton_guess`; a closed
            form ignores it).

        Returns
        -------
        R : numpy.ndarray
            Robot poses ``(..., 3n)``: NaN where Newton's method did not converge.
        residual : numpy.ndarray
            The residual of each configuration ``(...,)``.
        """
        shape = np.shape(C)
        rows = _rows(np.asarray(C), self.size)
        out, residual = np.empty_like(rows), np.empty(rows.shape[0])
        abi.map_inverse(self.kinematics, rows, self._starts(guess, shape), out, residual,
                        np.empty(abi.work_size(self.size)))
        return out.reshape(shape), residual.reshape(shape[:-1])

    def raw_jacobian(self, R: ArrayLike) -> Array:
        """Jacobian ``dC/dR`` at robot poses, unvalidated.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``dC/dR (..., 3n, 3n)``.
        """
        rows = _rows(np.asarray(R), self.size)
        out = np.empty((rows.shape[0], self.size, self.size))
        abi.map_jacobian(self.kinematics, rows, out)
        return out.reshape(*np.shape(R), self.size)

    def raw_inverse_jacobian(self, C: ArrayLike, guess: ArrayLike | None = None) -> Array:
        """Inverse Jacobian ``dR/dC`` at cluster states, unvalidated.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).
        guess : array_like, optional
            Robot poses ``(..., 3n)`` Newton's method starts from (as in :meth:`raw_inverse`).

        Returns
        -------
        numpy.ndarray
            ``dR/dC (..., 3n, 3n)``.
        """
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
        """How the robots' places turn about the cluster frame's origin (xc, yc) as θc grows.

        Parameters
        ----------
        C : array_like
            A cluster state ``(3n,)`` (m, rad).

        Returns
        -------
        float
            +1 counter-clockwise, -1 clockwise (every built-in: eq. 5 measures θc clockwise from +y), 0 when
            they do not turn rigidly with it (or the definition has no θc).
        """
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
        """Where each singular robot configuration of :attr:`robot_conditions` holds.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        list of (str, numpy.ndarray)
            ``(condition, mask)`` for every condition; ``mask`` (batch shape) is True where the condition
            holds (the first that holds, per row).
        """
        codes = self._codes(np.asarray(R, dtype=np.float64), robot=True)
        return [(c, codes == k + 1) for k, c in enumerate(self.robot_conditions)]

    def cluster_singularities(self, C: ArrayLike) -> list[tuple[str, NDArray[np.bool_]]]:
        """Where each singular cluster state of :attr:`cluster_conditions` holds.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).

        Returns
        -------
        list of (str, numpy.ndarray)
            ``(condition, mask)`` as in :meth:`robot_singularities`.
        """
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
        """Validated robot poses; raises at singular configurations.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``R`` as float64 ``(..., 3n)``.

        Raises
        ------
        ValueError
            For a wrong shape, or a NaN or inf (naming the entry).
        SingularConfigurationError
            At a singular configuration (naming the condition and the first batch index).
        """
        arr = validate_vector(R, self.size, "robot poses R", self.robot_labels)
        self._raise_if_singular(arr, robot=True)
        return arr

    def check_cluster(self, C: ArrayLike) -> Array:
        """Validated cluster state; raises at singular configurations.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``C`` as float64 ``(..., 3n)``.

        Raises
        ------
        ValueError
            For a wrong shape, or a NaN or inf (naming the variable).
        SingularConfigurationError
            At a singular cluster state.
        """
        arr = validate_vector(C, self.size, "cluster state C", self.variables)
        self._raise_if_singular(arr, robot=False)
        return arr

    def wrap_cluster(self, C: ArrayLike) -> Array:
        """``C`` with its angular variables wrapped to [-π, π).

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)``.

        Returns
        -------
        numpy.ndarray
            A new array ``(..., 3n)``.
        """
        out = np.array(C, dtype=np.float64, copy=True)
        out[..., self.angular] = wrap(out[..., self.angular])
        return out

    def forward(self, R: ArrayLike) -> Array:
        """Forward position kinematics: robot poses ``(..., 3n)`` -> cluster state ``(..., 3n)``.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            Cluster state ``(..., 3n)`` ordered as :attr:`variables`, angles wrapped to [-π, π).

        Raises
        ------
        ValueError
            For a wrong shape or a non-finite pose.
        SingularConfigurationError
            At a singular configuration (for the triangle: ``p = 0``, ``q = 0`` or robot 1 at the centroid).

        Examples
        --------
        >>> import clusterspace as cs
        >>> tri = cs.cluster("triangle")
        >>> C = tri.forward([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
        >>> C.shape
        (9,)
        >>> dict(zip(tri.variables, C.round(3).tolist()))  # doctest: +NORMALIZE_WHITESPACE
        {'xc': 0.333, 'yc': 0.333, 'thetac': -2.356, 'phi1': -2.356, 'phi2': -2.356, 'phi3': -2.356,
         'p': 1.0, 'q': 1.0, 'beta': 1.571}
        >>> tri.forward([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]] * 4).shape   # a batch
        (4, 9)
        """
        return self.wrap_cluster(self.raw_forward(self.check_robots(R)))

    def inverse(self, C: ArrayLike) -> Array:
        """Inverse position kinematics: cluster state ``(..., 3n)`` -> robot poses ``(..., 3n)``.

        Newton's method from :attr:`newton_guess` where there is no closed form.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).

        Returns
        -------
        numpy.ndarray
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)``, yaws wrapped to [-π, π).

        Raises
        ------
        ValueError
            For a wrong shape or a non-finite value.
        SingularConfigurationError
            At a singular cluster state.
        InverseKinematicsError
            When Newton's method does not converge (clusters without a closed-form inverse).

        Examples
        --------
        >>> import numpy as np
        >>> import clusterspace as cs
        >>> tri = cs.cluster("triangle")
        >>> R = np.array([0.0, 0.0, 0.1, 1.0, 0.0, 0.2, 0.0, 1.0, 0.3])
        >>> bool(np.allclose(tri.inverse(tri.forward(R)), R))
        True
        """
        return self._inverse(self.check_cluster(C), None)

    def inverse_from(self, C: ArrayLike, guess: ArrayLike) -> Array:
        """Inverse kinematics ``(..., 3n)`` by Newton's method from ``guess``.

        A closed-form inverse validates and ignores ``guess``.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).
        guess : array_like
            Robot poses ``(..., 3n)`` to start from (e.g. the current pose), broadcasting against ``C``.

        Returns
        -------
        numpy.ndarray
            Robot poses of the broadcast shape ``(..., 3n)``.

        Raises
        ------
        InverseKinematicsError
            When Newton does not converge.
        SingularConfigurationError
            At a singular cluster state.
        """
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
        """Jacobian ``J = dC/dR`` at robot poses (so Ċ = J Ṙ).

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``J (..., 3n, 3n)``.

        Raises
        ------
        SingularConfigurationError
            At a singular configuration.
        """
        return self.raw_jacobian(self.check_robots(R))

    def inverse_jacobian(self, C: ArrayLike) -> Array:
        """Inverse Jacobian ``J⁻¹ = dR/dC`` at a cluster state.

        For a cluster without a closed-form inverse, ``inv(J)`` at the poses Newton's method finds.

        Parameters
        ----------
        C : array_like
            Cluster state ``(..., 3n)`` ordered as :attr:`variables` (m, rad).

        Returns
        -------
        numpy.ndarray
            ``J⁻¹ (..., 3n, 3n)``.

        Raises
        ------
        SingularConfigurationError
            At a singular cluster state, or where J is singular at the robot poses ``inverse(C)``.
        InverseKinematicsError
            Where Newton's method fails.
        """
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
        """The Frobenius condition number ``κ_F = ‖J‖_F ‖J⁻¹‖_F`` of ``J(R)``.

        The nearness-to-singularity measure the controller watches (``control.condition_threshold``, the
        ``condition`` of a run, ``max_condition_number``). It bounds the 2-norm one, ``κ₂ ≤ κ_F ≤ 3n κ₂``
        (``numpy.linalg.cond(J)``), and grows without bound as the configuration approaches a singularity
        (Mas et al. 2008, paper ref. [20]). J mixes metres and radians, so the number depends on the scale
        of the formation; compare it across configurations of similar size.

        Parameters
        ----------
        R : array_like
            Robot poses ``(..., 3n)`` ordered ``(x1, y1, θ1, ...)`` (m, rad).

        Returns
        -------
        numpy.ndarray
            κ_F ``(...,)`` (dimensionless, at least 1).

        Raises
        ------
        SingularConfigurationError
            At a singular configuration.
        """
        result: Array = np.linalg.cond(self.jacobian(R), "fro")
        return result
