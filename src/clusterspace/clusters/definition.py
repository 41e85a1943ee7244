"""The cluster definition: a named set of 3n cluster variables and its exact transforms.

Shape convention (used everywhere in clusterspace): a robot-space vector is ``(..., 3n)`` ordered
``(x1, y1, θ1, ..., xn, yn, θn)`` in metres and radians, yaw counter-clockwise from +x (ROS REP 103);
a cluster-space vector is ``(..., 3n)`` ordered as :attr:`ClusterDefinition.variables`; Jacobians are
``(..., 3n, 3n)``. Leading dimensions are a batch and broadcast: one call with ``(10000, 3n)`` is one
vectorised computation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace.angles import wrap
from clusterspace.errors import SingularConfigurationError

__all__ = ["SINGULAR_TOLERANCE", "ClusterDefinition", "validate_vector"]

#: Distances (m) at or below which a configuration is treated as singular.
SINGULAR_TOLERANCE = 1e-9

Array = NDArray[np.float64]
Transform = Callable[[Array], Array]
#: Returns ``(condition, mask)`` pairs; ``mask`` (batch shape) is True where the condition holds.
SingularityCheck = Callable[[Array], Sequence[tuple[str, NDArray[np.bool_]]]]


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


def _raise_if_singular(checks: Sequence[tuple[str, NDArray[np.bool_]]], name: str) -> None:
    for condition, mask in checks:
        if np.any(mask):
            where = "" if np.ndim(mask) == 0 else f" at batch index {list(map(int, np.argwhere(mask)[0]))}"
            raise SingularConfigurationError(f"singular {name}: {condition}{where}")


@dataclasses.dataclass(frozen=True, eq=False)
class ClusterDefinition:
    """A cluster: its variables and exact forward/inverse kinematics and Jacobians.

    Build one with a cluster module (e.g. :mod:`clusterspace.clusters.triangle`) or get a built-in with
    :func:`clusterspace.cluster`. All methods validate their input (shape ``(..., 3n)``, finite) and raise
    :class:`~clusterspace.SingularConfigurationError` at singular configurations instead of returning NaN.
    """

    name: str
    n_robots: int
    variables: tuple[str, ...]
    #: Unit of each cluster variable (``"m"`` or ``"rad"``).
    units: tuple[str, ...]
    #: The cluster variables that describe the formation's shape (regulated as the "shape" group).
    shape_variables: tuple[str, ...]
    description: str
    raw_forward: Transform = dataclasses.field(repr=False)
    raw_inverse: Transform = dataclasses.field(repr=False)
    raw_jacobian: Transform = dataclasses.field(repr=False)
    raw_inverse_jacobian: Transform = dataclasses.field(repr=False)
    robot_singularities: SingularityCheck = dataclasses.field(repr=False)
    cluster_singularities: SingularityCheck = dataclasses.field(repr=False)

    def __post_init__(self) -> None:
        n = 3 * self.n_robots
        if len(self.variables) != n or len(self.units) != n:
            raise ValueError(f"cluster {self.name!r} needs {n} variables and units")
        unknown = set(self.shape_variables) - set(self.variables)
        if unknown:
            raise ValueError(f"cluster {self.name!r}: shape variables {sorted(unknown)} are not variables")

    @classmethod
    def from_generated(cls, module: ModuleType, *, name: str, n_robots: int, variables: tuple[str, ...],
                       units: tuple[str, ...], shape_variables: tuple[str, ...], description: str,
                       robot_singularities: SingularityCheck,
                       cluster_singularities: SingularityCheck) -> ClusterDefinition:
        """A definition whose four raw transforms are the functions of a generated module
        (:mod:`clusterspace.clusters.codegen`)."""
        return cls(name=name, n_robots=n_robots, variables=variables, units=units,
                   shape_variables=shape_variables, description=description,
                   raw_forward=module.forward, raw_inverse=module.inverse, raw_jacobian=module.jacobian,
                   raw_inverse_jacobian=module.inverse_jacobian, robot_singularities=robot_singularities,
                   cluster_singularities=cluster_singularities)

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

    def index(self, variable: str) -> int:
        """Position of a cluster variable in the cluster vector."""
        try:
            return self.variables.index(variable)
        except ValueError:
            raise KeyError(f"cluster {self.name!r} has no variable {variable!r}; "
                           f"its variables are {', '.join(self.variables)}") from None

    # -- transforms ----------------------------------------------------------------------------
    def check_robots(self, R: ArrayLike) -> Array:
        """Validated robot poses ``(..., 3n)``; raises at singular configurations."""
        arr = validate_vector(R, self.size, "robot poses R", self.robot_labels)
        _raise_if_singular(self.robot_singularities(arr), f"{self.name} configuration")
        return arr

    def check_cluster(self, C: ArrayLike) -> Array:
        """Validated cluster state ``(..., 3n)``; raises at singular configurations."""
        arr = validate_vector(C, self.size, "cluster state C", self.variables)
        _raise_if_singular(self.cluster_singularities(arr), f"{self.name} cluster state")
        return arr

    def wrap_cluster(self, C: Array) -> Array:
        """``C`` with its angular variables wrapped to [-π, π) (a new array)."""
        out = np.array(C, dtype=np.float64, copy=True)
        out[..., self.angular] = wrap(out[..., self.angular])
        return out

    def forward(self, R: ArrayLike) -> Array:
        """Forward position kinematics: robot poses ``(..., 3n)`` -> cluster state ``(..., 3n)``."""
        return self.wrap_cluster(self.raw_forward(self.check_robots(R)))

    def inverse(self, C: ArrayLike) -> Array:
        """Inverse position kinematics: cluster state ``(..., 3n)`` -> robot poses ``(..., 3n)``."""
        R = self.raw_inverse(self.check_cluster(C))
        R[..., 2::3] = wrap(R[..., 2::3])
        return R

    def jacobian(self, R: ArrayLike) -> Array:
        """Jacobian ``J = dC/dR`` ``(..., 3n, 3n)`` at robot poses ``(..., 3n)`` (so Ċ = J Ṙ)."""
        return self.raw_jacobian(self.check_robots(R))

    def inverse_jacobian(self, C: ArrayLike) -> Array:
        """Inverse Jacobian ``J⁻¹ = dR/dC`` ``(..., 3n, 3n)`` at cluster state ``(..., 3n)``."""
        return self.raw_inverse_jacobian(self.check_cluster(C))

    def condition_number(self, R: ArrayLike) -> Array:
        """2-norm condition number of ``J(R)`` (..., ): the nearness-to-singularity measure.

        Grows without bound as the configuration approaches a singularity (Mas et al. 2008, paper
        ref. [20]). Note that J mixes metres and radians, so the number depends on the scale of the
        formation; compare it across configurations of similar size.
        """
        J = self.jacobian(R)
        result: Array = np.linalg.cond(J)
        return result
