"""An n-robot cluster (n ≥ 3): frame at the centroid, Y_c toward robot 1, shape in polar coordinates.

Cluster vector (3n entries)::

    (xc, yc, θc, φ1, ..., φn, r1, r2, a2, r3, a3, ..., r(n-1), a(n-1))

Robot space ``(x1, y1, θ1, ..., xn, yn, θn)``. Below, ``Pi = (xi, yi)`` is robot i's position and
``ui = Pi - c`` its offset from the centroid.

- ``xc, yc`` (m): the centroid ``c = (P1 + ... + Pn)/n``.
- ``θc`` (rad): ``θc = atan2(u1x, u1y)``; the direction from the centroid to robot 1 is
  ``(sin θc, cos θc)``. As in the triangle's eq. 5 (of which this is the n-robot generalisation), θc is
  measured *clockwise* from global +y: the cluster frame's Y_c axis points at robot 1 and its X_c axis is
  at the counter-clockwise angle ``-θc`` from global +x.
- ``φi`` (rad): ``φi = θi + θc``, the yaw of robot i counter-clockwise from the cluster's X_c axis;
  invariant under rigid motions of the formation.
- ``r1`` (m): ``|u1|``, robot 1's distance from the centroid.
- ``ri, ai`` for i = 2, ..., n-1 (m, rad): polar coordinates of robot i about the centroid,
  ``ri = |ui|`` and ``ai = atan2(u1 × ui, u1 · ui)``, the signed angle from the direction of robot 1 to
  that of robot i, counter-clockwise positive, in [-π, π).
- Robot n has no variables of its own: the centroid fixes it, ``un = -(u1 + ... + u(n-1))``.

That is ``2n - 3`` shape variables and ``3 + n + 2n - 3 = 3n`` in all. A regular n-gon of circumradius ρ
with robots numbered counter-clockwise has ``ri = ρ`` and ``ai = (i - 1)·2π/n`` (see
:func:`regular_shape`). For n = 4 this is the same cluster as :mod:`clusterspace.clusters.square`.

Inverse kinematics: robot i (i < n) lies at the counter-clockwise angle ``ωi = π/2 - θc + ai`` from +x
as seen from the centroid (``a1 = 0``), so ``ui = ri (cos ωi, sin ωi)``; ``Pi = c + ui``,
``Pn = c - Σ_{i<n} ui`` and ``θi = φi - θc``.

Jacobians are written by hand (sympy would be slow and the generated code huge for n up to 24 and
beyond). With ``ei = ui/ri`` and ``vi = (-uiy, uix)/ri²`` (the gradients of ri and of the direction
``ψi = atan2(uiy, uix)`` with respect to ui), and ``∂ui/∂Pj = (δij - 1/n) I``::

    ∂θc/∂Pj = -v1 (δ1j - 1/n)                     (θc = π/2 - ψ1; φi has the same position derivative)
    ∂ri/∂Pj = ei (δij - 1/n)
    ∂ai/∂Pj = vi δij - v1 δ1j - (vi - v1)/n       (ai = ψi - ψ1)

and, with ``wi = ri (-sin ωi, cos ωi)``, ``∂ui/∂ri = (cos ωi, sin ωi)``, ``∂ui/∂ai = wi``,
``∂ui/∂θc = -wi``, and robot n's derivatives the negated sums of the others'.

Singular configurations: ``r1 = 0`` (robot 1 at the centroid, θc and every ai undefined) and ``ri = 0``
for i = 2, ..., n-1 (robot i at the centroid, ai undefined). Elsewhere the map is the linear change to
``(c, u1, ..., u(n-1))`` followed by polar coordinates of each ui, so both Jacobians are invertible.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.clusters.definition import SINGULAR_TOLERANCE, ClusterDefinition

__all__ = ["MIN_ROBOTS", "definition", "regular_shape", "shape_variable_names", "variable_names"]

Array = NDArray[np.float64]

#: The smallest team this cluster describes.
MIN_ROBOTS = 3


def _check_n(n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < MIN_ROBOTS:
        raise ValueError(f"a polygon cluster needs an integer number of robots n >= {MIN_ROBOTS}; got {n!r}")


def shape_variable_names(n: int) -> tuple[str, ...]:
    """The 2n - 3 shape variables: ``("r1", "r2", "a2", ..., "r{n-1}", "a{n-1}")``."""
    _check_n(n)
    return ("r1", *(f"{v}{i}" for i in range(2, n) for v in ("r", "a")))


def variable_names(n: int) -> tuple[str, ...]:
    """The 3n cluster variables: ``("xc", "yc", "thetac", "phi1", ..., "phin", *shape)``."""
    return ("xc", "yc", "thetac", *(f"phi{i}" for i in range(1, n + 1)), *shape_variable_names(n))


def regular_shape(n: int, radius: float) -> tuple[float, ...]:
    """Shape variables (2n - 3,) of a regular n-gon of circumradius ``radius`` (m), robots counter-clockwise.

    ``ri = radius`` and ``ai = (i - 1)·2π/n``, the angles wrapped to [-π, π) as :meth:`forward` returns
    them. Raises ``ValueError`` for a non-positive radius or n < 3.
    """
    _check_n(n)
    if not math.isfinite(radius) or radius <= 0:
        raise ValueError(f"the circumradius of a regular polygon must be positive (m); got {radius!r}")
    shape = [float(radius)]
    for i in range(2, n):
        shape += [float(radius), float(wrap((i - 1) * 2 * math.pi / n))]
    return tuple(shape)


class _Indices:
    """Index arrays of one n: where each robot and cluster quantity sits in its vector."""

    def __init__(self, n: int) -> None:
        robots = np.arange(n)
        self.n = n
        self.x = 3 * robots                 # robot-space columns of xi, yi, θi
        self.y = 3 * robots + 1
        self.theta = 3 * robots + 2
        self.phi = 3 + robots               # cluster-space rows of φi
        # r1 at 3 + n; (ri, ai) for i = 2..n-1 (0-based k = 1..n-2) at 3 + n + 2k - 1 and 3 + n + 2k.
        k = np.arange(1, n - 1)
        self.radius = np.concatenate(([3 + n], 3 + n + 2 * k - 1))   # n - 1 entries, robots 1..n-1
        self.angle = 3 + n + 2 * k                                    # n - 2 entries, robots 2..n-1


def _offsets(R: Array, n: int) -> tuple[Array, Array]:
    """Centroid (..., 2) and offsets ui = Pi - c (..., n, 2) of robot poses (..., 3n)."""
    P = R.reshape(*R.shape[:-1], n, 3)[..., :2]
    c = P.mean(axis=-2)
    return c, P - c[..., None, :]


def _forward(R: Array, idx: _Indices) -> Array:
    n = idx.n
    c, u = _offsets(R, n)
    ux, uy = u[..., 0], u[..., 1]
    theta_c = np.arctan2(ux[..., 0], uy[..., 0])
    out = np.empty(R.shape)
    out[..., 0:2] = c
    out[..., 2] = theta_c
    out[..., idx.phi] = R[..., idx.theta] + theta_c[..., None]
    out[..., idx.radius] = np.hypot(ux[..., :n - 1], uy[..., :n - 1])
    u1x, u1y = ux[..., :1], uy[..., :1]
    vx, vy = ux[..., 1:n - 1], uy[..., 1:n - 1]
    out[..., idx.angle] = np.arctan2(u1x * vy - u1y * vx, u1x * vx + u1y * vy)
    return out


def _polar(C: Array, idx: _Indices) -> tuple[Array, Array]:
    """Radii (..., n-1) and directions ωi (..., n-1) (CCW from +x) of robots 1..n-1 about the centroid."""
    radii = C[..., idx.radius]
    a = np.concatenate((np.zeros((*C.shape[:-1], 1)), C[..., idx.angle]), axis=-1)
    omega = (math.pi / 2 - C[..., 2])[..., None] + a
    return radii, omega


def _inverse(C: Array, idx: _Indices) -> Array:
    n = idx.n
    radii, omega = _polar(C, idx)
    u = np.empty((*C.shape[:-1], n, 2))
    u[..., :n - 1, 0] = radii * np.cos(omega)
    u[..., :n - 1, 1] = radii * np.sin(omega)
    u[..., n - 1, :] = -u[..., :n - 1, :].sum(axis=-2)
    out = np.empty(C.shape)
    out[..., idx.x] = C[..., 0:1] + u[..., 0]
    out[..., idx.y] = C[..., 1:2] + u[..., 1]
    out[..., idx.theta] = C[..., idx.phi] - C[..., 2:3]
    return out


def _jacobian(R: Array, idx: _Indices) -> Array:
    n = idx.n
    _, u = _offsets(R, n)
    u = u[..., :n - 1, :]                # robot n has no polar coordinates (and may sit on the centroid)
    r2 = np.sum(u * u, axis=-1)                                     # (..., n-1)
    e = u / np.sqrt(r2)[..., None]                                  # ∂ri/∂ui
    v = np.stack((-u[..., 1], u[..., 0]), axis=-1) / r2[..., None]  # ∂ψi/∂ui
    eye = np.eye(n)
    # Gradients with respect to the offsets uj, then through ∂uj/∂Pk = (δjk - 1/n) I: subtract the mean
    # over robots (the centroid moves with every robot).
    g_theta = -eye[0][:, None] * v[..., None, 0, :]                             # (..., n, 2)
    g_radius = eye[:n - 1, :, None] * e[..., None, :]                           # (..., n-1, n, 2)
    g_angle = eye[1:n - 1, :, None] * v[..., 1:, None, :]                       # (..., n-2, n, 2)
    g_angle[..., :, 0, :] -= v[..., None, 0, :]
    g_theta = g_theta - g_theta.mean(axis=-2, keepdims=True)
    g_radius = g_radius - g_radius.mean(axis=-2, keepdims=True)
    g_angle = g_angle - g_angle.mean(axis=-2, keepdims=True)

    out = np.zeros((*R.shape, R.shape[-1]))
    out[..., 0, idx.x] = 1.0 / n
    out[..., 1, idx.y] = 1.0 / n
    rows_theta = np.concatenate(([2], idx.phi))[:, None]             # θc and every φi
    out[..., rows_theta, idx.x[None, :]] = g_theta[..., None, :, 0]
    out[..., rows_theta, idx.y[None, :]] = g_theta[..., None, :, 1]
    out[..., idx.phi, idx.theta] = 1.0
    out[..., idx.radius[:, None], idx.x[None, :]] = g_radius[..., 0]
    out[..., idx.radius[:, None], idx.y[None, :]] = g_radius[..., 1]
    out[..., idx.angle[:, None], idx.x[None, :]] = g_angle[..., 0]
    out[..., idx.angle[:, None], idx.y[None, :]] = g_angle[..., 1]
    return out


def _inverse_jacobian(C: Array, idx: _Indices) -> Array:
    n = idx.n
    radii, omega = _polar(C, idx)
    cos, sin = np.cos(omega), np.sin(omega)
    wx, wy = -radii * sin, radii * cos                  # ∂ui/∂ai; ∂ui/∂θc = -wi
    out = np.zeros((*C.shape, C.shape[-1]))
    out[..., idx.x, 0] = 1.0
    out[..., idx.y, 1] = 1.0
    # θc: robots 1..n-1 move by -wi, robot n by +Σ wi; every yaw θi = φi - θc.
    out[..., idx.x[:n - 1], 2] = -wx
    out[..., idx.y[:n - 1], 2] = -wy
    out[..., idx.x[n - 1], 2] = wx.sum(axis=-1)
    out[..., idx.y[n - 1], 2] = wy.sum(axis=-1)
    out[..., idx.theta, 2] = -1.0
    out[..., idx.theta, idx.phi] = 1.0
    # ri moves robot i along ei and robot n the opposite way; likewise ai along wi.
    out[..., idx.x[:n - 1], idx.radius] = cos
    out[..., idx.y[:n - 1], idx.radius] = sin
    out[..., idx.x[n - 1], idx.radius] = -cos
    out[..., idx.y[n - 1], idx.radius] = -sin
    out[..., idx.x[1:n - 1], idx.angle] = wx[..., 1:]
    out[..., idx.y[1:n - 1], idx.angle] = wy[..., 1:]
    out[..., idx.x[n - 1], idx.angle] = -wx[..., 1:]
    out[..., idx.y[n - 1], idx.angle] = -wy[..., 1:]
    return out


def _robot_singularities(R: Array, idx: _Indices) -> Sequence[tuple[str, NDArray[np.bool_]]]:
    _, u = _offsets(R, idx.n)
    at_centroid = np.hypot(u[..., 0], u[..., 1]) <= SINGULAR_TOLERANCE
    checks = [("r1 = 0 (robot 1 at the centroid, θc undefined)", at_centroid[..., 0])]
    checks += [(f"r{i} = 0 (robot {i} at the centroid, a{i} undefined)", at_centroid[..., i - 1])
               for i in range(2, idx.n)]
    return checks


def _cluster_singularities(C: Array, idx: _Indices) -> Sequence[tuple[str, NDArray[np.bool_]]]:
    small = C[..., idx.radius] <= SINGULAR_TOLERANCE
    checks = [("r1 <= 0 (r1 is robot 1's distance from the centroid and must be positive)",
               small[..., 0])]
    checks += [(f"r{i} <= 0 (r{i} is robot {i}'s distance from the centroid and must be positive)",
                small[..., i - 1]) for i in range(2, idx.n)]
    return checks


@functools.cache
def definition(n: int) -> ClusterDefinition:
    """The n-robot polygon cluster definition (built once per n); ``ValueError`` if n < 3."""
    _check_n(n)
    n = int(n)
    idx = _Indices(n)
    variables = variable_names(n)
    return ClusterDefinition(
        name="polygon",
        n_robots=n,
        variables=variables,
        units=("m", "m", "rad", *("rad",) * n, "m", *("m", "rad") * (n - 2)),
        shape_variables=shape_variable_names(n),
        description=f"{n}-robot polygon cluster: frame at the centroid, Y_c toward robot 1; shape r1 and "
                    f"the polar coordinates (ri, ai) of robots 2..{n - 1} about the centroid.",
        raw_forward=functools.partial(_forward, idx=idx),
        raw_inverse=functools.partial(_inverse, idx=idx),
        raw_jacobian=functools.partial(_jacobian, idx=idx),
        raw_inverse_jacobian=functools.partial(_inverse_jacobian, idx=idx),
        robot_singularities=functools.partial(_robot_singularities, idx=idx),
        cluster_singularities=functools.partial(_cluster_singularities, idx=idx),
    )
