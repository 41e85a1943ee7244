"""The compiled kinematics every cluster definition provides, and the kernels that call them.

A cluster is a set of compiled functions of one configuration (robot-space vectors ``R`` and
cluster-space vectors ``C`` of length 3n, C-contiguous float64; matrices ``(3n, 3n)``):

=====================  ======================================  =====================================
function               signature                               meaning
=====================  ======================================  =====================================
``forward``            ``(R, out)``                            out = C(R), angles unwrapped
``inverse``            ``(C, guess, out) -> residual``         out = R(C); ``guess``: robot poses near
                                                               the answer (used by Newton's method)
``jacobian``           ``(R, out)``                            out = dC/dR
``inverse_jacobian``   ``(C, guess, out)``                     out = dR/dC
``jacobian_norm2``     ``(R) -> float``                        ‖dC/dR‖²_F
``apply``              ``(R, C, u, out) -> float``             out = dR/dC · u; returns ‖dR/dC‖²_F
``robot_singular``     ``(R) -> int``                          0, or 1 + the index of the singularity
``cluster_singular``   ``(C) -> int``                          condition that holds (robot / cluster)
=====================  ======================================  =====================================

Built-in fixed-size clusters get them from sympy (:mod:`clusterspace.clusters.codegen`), ``polygon``
from hand-written loops for any n, user clusters from sympy at definition time. A cluster without a
closed-form inverse has ``newton`` set: :func:`inverse`, :func:`inverse_jacobian` and
:func:`robot_velocity` then solve with :mod:`clusterspace.clusters.newton` from ``forward`` and
``jacobian``.

:class:`Kinematics` holds the functions' addresses (:func:`clusterspace._jit.address`); the kernels
here take it and call through them, so the simulation loop is compiled once for every cluster. The
``map_*`` kernels apply a function to every row of a batch: the numpy API of
:class:`~clusterspace.clusters.definition.ClusterDefinition`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba import types
from numpy.typing import NDArray

from clusterspace._jit import function_at, kernel
from clusterspace.clusters import newton

__all__ = ["APPLY", "FORWARD", "INVERSE", "INVERSE_JACOBIAN", "JACOBIAN", "NORM2", "SINGULAR",
           "Kinematics", "forward", "inverse", "inverse_jacobian", "jacobian", "map_cluster_singular",
           "map_forward", "map_inverse", "map_inverse_jacobian", "map_jacobian", "map_robot_singular",
           "robot_velocity", "work_size"]

Array = NDArray[np.float64]

_VECTOR = types.float64[::1]
_MATRIX = types.float64[:, ::1]
FORWARD = types.void(_VECTOR, _VECTOR)
INVERSE = types.float64(_VECTOR, _VECTOR, _VECTOR)
JACOBIAN = types.void(_VECTOR, _MATRIX)
INVERSE_JACOBIAN = types.void(_VECTOR, _VECTOR, _MATRIX)
NORM2 = types.float64(_VECTOR)
APPLY = types.float64(_VECTOR, _VECTOR, _VECTOR, _VECTOR)
SINGULAR = types.int64(_VECTOR)

_forward_at: Callable[[Any], Callable[[Array, Array], None]] = function_at(FORWARD)
_inverse_at: Callable[[Any], Callable[[Array, Array, Array], float]] = function_at(INVERSE)
_jacobian_at: Callable[[Any], Callable[[Array, Array], None]] = function_at(JACOBIAN)
_inverse_jacobian_at: Callable[[Any], Callable[[Array, Array, Array], None]] = function_at(INVERSE_JACOBIAN)
_norm2_at: Callable[[Any], Callable[[Array], float]] = function_at(NORM2)
_apply_at: Callable[[Any], Callable[[Array, Array, Array, Array], float]] = function_at(APPLY)
_singular_at: Callable[[Any], Callable[[Array], int]] = function_at(SINGULAR)


class Kinematics(NamedTuple):
    """A cluster's compiled functions by address (see the module docstring); 0 (or ``None`` without
    JIT) where a function is not given: the inverse ones of a ``newton`` cluster."""

    forward: Any
    inverse: Any
    jacobian: Any
    inverse_jacobian: Any
    jacobian_norm2: Any
    apply: Any
    robot_singular: Any
    cluster_singular: Any
    newton: bool                      # no closed-form inverse: solve with Newton's method
    angular: NDArray[np.bool_]        # (3n,) cluster variables compared modulo 2π


def work_size(size: int) -> int:
    """Length of the scratch vector that :func:`inverse`, :func:`inverse_jacobian` and
    :func:`robot_velocity` need for a cluster of ``size`` = 3n variables."""
    return size + newton.work_size(size)


@kernel()
def forward(kin: Kinematics, R: Array, out: Array) -> None:
    """``out = C(R)`` (angles unwrapped)."""
    _forward_at(kin.forward)(R, out)


@kernel()
def jacobian(kin: Kinematics, R: Array, out: Array) -> None:
    """``out = dC/dR (3n, 3n)`` at ``R``."""
    _jacobian_at(kin.jacobian)(R, out)


@kernel()
def inverse(kin: Kinematics, C: Array, guess: Array, out: Array, work: Array) -> float:
    """``out = R(C)``; returns the largest residual ``|C(out) - C|`` (0 for a closed form; NaN poses
    and the residual where Newton's method did not converge)."""
    if kin.newton:
        return newton.solve(_forward_at(kin.forward), _jacobian_at(kin.jacobian), kin.angular, C, guess, out,
                            work)
    return _inverse_at(kin.inverse)(C, guess, out)


@kernel()
def inverse_jacobian(kin: Kinematics, C: Array, guess: Array, out: Array, work: Array) -> None:
    """``out = dR/dC (3n, 3n)`` at ``C`` (Newton clusters: the inverse of J at the solved poses)."""
    if not kin.newton:
        _inverse_jacobian_at(kin.inverse_jacobian)(C, guess, out)
        return
    size = C.shape[0]
    R = work[:size]
    jac = _jacobian_at(kin.jacobian)
    newton.solve(_forward_at(kin.forward), jac, kin.angular, C, guess, R, work[size:])
    newton.invert_jacobian(jac, R, out, work[size:])


@kernel()
def robot_velocity(kin: Kinematics, R: Array, C: Array, u: Array, out: Array, work: Array) -> float:
    """Robot velocities ``out = J⁻¹ u`` for a commanded cluster velocity ``u`` at the configuration
    ``R`` (with ``C = C(R)``); returns the condition number κ_F = ‖J‖_F ‖J⁻¹‖_F (inf where singular)."""
    norm2 = _norm2_at(kin.jacobian_norm2)(R)
    if kin.newton:
        inverse_norm2 = newton.apply_inverse(_jacobian_at(kin.jacobian), R, u, out, work)
    else:
        inverse_norm2 = _apply_at(kin.apply)(R, C, u, out)
    condition = math.sqrt(norm2 * inverse_norm2)
    return condition if math.isfinite(condition) else math.inf


@kernel()
def robot_singular(kin: Kinematics, R: Array) -> int:
    """0, or 1 + the index of the robot-space singularity that holds at ``R``."""
    return _singular_at(kin.robot_singular)(R)


@kernel()
def cluster_singular(kin: Kinematics, C: Array) -> int:
    """0, or 1 + the index of the cluster-space singularity that holds at ``C``."""
    return _singular_at(kin.cluster_singular)(C)


# -- the numpy API: one function over every row of a batch ------------------------------------------

@kernel()
def map_forward(kin: Kinematics, R: Array, out: Array) -> None:
    """:func:`forward` of every row of ``R (M, 3n)``."""
    f = _forward_at(kin.forward)
    for i in range(R.shape[0]):
        f(R[i], out[i])


@kernel()
def map_inverse(kin: Kinematics, C: Array, guess: Array, out: Array, residual: Array, work: Array) -> None:
    """:func:`inverse` of every row of ``C (M, 3n)`` from ``guess (M, 3n)``; residuals into ``(M,)``."""
    for i in range(C.shape[0]):
        residual[i] = inverse(kin, C[i], guess[i], out[i], work)


@kernel()
def map_jacobian(kin: Kinematics, R: Array, out: Array) -> None:
    """:func:`jacobian` of every row of ``R (M, 3n)`` into ``out (M, 3n, 3n)``."""
    f = _jacobian_at(kin.jacobian)
    for i in range(R.shape[0]):
        f(R[i], out[i])


@kernel()
def map_inverse_jacobian(kin: Kinematics, C: Array, guess: Array, out: Array, work: Array) -> None:
    """:func:`inverse_jacobian` of every row of ``C (M, 3n)`` into ``out (M, 3n, 3n)``."""
    for i in range(C.shape[0]):
        inverse_jacobian(kin, C[i], guess[i], out[i], work)


@kernel()
def map_robot_singular(kin: Kinematics, R: Array, out: NDArray[np.int64]) -> None:
    """:func:`robot_singular` of every row of ``R (M, 3n)``."""
    f = _singular_at(kin.robot_singular)
    for i in range(R.shape[0]):
        out[i] = f(R[i])


@kernel()
def map_cluster_singular(kin: Kinematics, C: Array, out: NDArray[np.int64]) -> None:
    """:func:`cluster_singular` of every row of ``C (M, 3n)``."""
    f = _singular_at(kin.cluster_singular)
    for i in range(C.shape[0]):
        out[i] = f(C[i])
