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

The kinematics are written by hand as loops over the robots, one set of compiled functions for every n
(sympy would be slow and the generated code huge for n up to 24 and beyond). With ``ei = ui/ri`` and
``vi = (-uiy, uix)/ri²`` (the gradients of ri and of the direction ``ψi = atan2(uiy, uix)`` with
respect to ui), and ``∂ui/∂Pj = (δij - 1/n) I``::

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
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.clusters.definition import SINGULAR_TOLERANCE, ClusterDefinition, heading_meaning

__all__ = ["MIN_ROBOTS", "PATTERN", "Row", "definition", "regular_shape", "shape_variable_names",
           "variable_names"]

Array = NDArray[np.float64]

#: The smallest team this cluster describes.
MIN_ROBOTS = 3


def _check_n(n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < MIN_ROBOTS:
        raise ValueError(f"a polygon cluster needs an integer number of robots n >= {MIN_ROBOTS}; got {n!r}")


class Row(NamedTuple):
    """Cluster variables of the polygon, ``(names, units, meanings)`` side by side: written once
    (``robots`` None) or, in turn, for every robot ``i`` from ``robots[0]`` to ``n + robots[1]`` (``{i}``
    in a name or a meaning stands for i)."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    meanings: tuple[str, ...]
    robots: tuple[int, int] | None = None


#: The 3n cluster variables of n robots, in order, as the pattern that docs/clusters.md shows.
PATTERN = (
    Row(("xc",), ("m",), ("x of the centroid of the n robots",)),
    Row(("yc",), ("m",), ("y of the centroid of the n robots",)),
    Row(("thetac",), ("rad",), ("direction from the centroid to robot 1, clockwise from +y (Y_c points at "
                                "robot 1)",)),
    Row(("phi{i}",), ("rad",), (heading_meaning("{i}"),), robots=(1, 0)),
    Row(("r1",), ("m",), ("robot 1's distance from the centroid",)),
    Row(("r{i}", "a{i}"), ("m", "rad"), ("robot {i}'s distance from the centroid",
                                         "angle at the centroid from robot 1 to robot {i}, counter-clockwise "
                                         "positive"), robots=(2, -1)),
)


def _variables(n: int) -> list[tuple[str, str, str]]:
    """``(name, unit, meaning)`` of each of the 3n cluster variables (:data:`PATTERN` for n robots)."""
    _check_n(n)
    out = []
    for row in PATTERN:
        for i in [None] if row.robots is None else range(row.robots[0], n + row.robots[1] + 1):
            out += [(name.format(i=i), unit, meaning.format(i=i))
                    for name, unit, meaning in zip(row.names, row.units, row.meanings, strict=True)]
    return out


def variable_names(n: int) -> tuple[str, ...]:
    """The 3n cluster variables: ``("xc", "yc", "thetac", "phi1", ..., "phin", *shape)``."""
    return tuple(name for name, _, _ in _variables(n))


def shape_variable_names(n: int) -> tuple[str, ...]:
    """The 2n - 3 shape variables: ``("r1", "r2", "a2", ..., "r{n-1}", "a{n-1}")``."""
    return variable_names(n)[3 + n:]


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


# -- the functions of one configuration (clusters.abi), for any n: n = len(V) // 3 -------------------------
# Cluster-vector index of r1 is 3 + n; of robot i's (ri, ai) for i = 2..n-1 (0-based k = i - 1 = 1..n-2),
# 3 + n + 2k - 1 and 3 + n + 2k.

@kernel()
def _radius_index(n: int, k: int) -> int:
    return 3 + n if k == 0 else 3 + n + 2 * k - 1


@kernel()
def _centroid(V: Array) -> tuple[float, float]:
    n = V.shape[0] // 3
    cx, cy = 0.0, 0.0
    for i in range(n):
        cx += V[3 * i]
        cy += V[3 * i + 1]
    return cx / n, cy / n


def forward_one(V: Array, out: Array) -> None:
    """Forward kinematics (see the module docstring); angles unwrapped."""
    n = V.shape[0] // 3
    cx, cy = _centroid(V)
    u1x, u1y = V[0] - cx, V[1] - cy
    theta_c = math.atan2(u1x, u1y)
    out[0], out[1], out[2] = cx, cy, theta_c
    for i in range(n):
        out[3 + i] = V[3 * i + 2] + theta_c
    out[3 + n] = math.sqrt(u1x * u1x + u1y * u1y)
    for k in range(1, n - 1):
        ux, uy = V[3 * k] - cx, V[3 * k + 1] - cy
        out[3 + n + 2 * k - 1] = math.sqrt(ux * ux + uy * uy)
        out[3 + n + 2 * k] = math.atan2(u1x * uy - u1y * ux, u1x * ux + u1y * uy)


@kernel()
def _direction(V: Array, n: int, k: int) -> float:
    """ωk: the counter-clockwise direction of robot k (0-based, k < n - 1) from the centroid."""
    a = 0.0 if k == 0 else V[3 + n + 2 * k]
    omega: float = math.pi / 2 - V[2] + a
    return omega


def inverse_one(V: Array, guess: Array, out: Array) -> float:
    """Inverse kinematics (closed form: ``guess`` is not used; returns the residual 0)."""
    n = V.shape[0] // 3
    sx, sy = 0.0, 0.0
    for k in range(n - 1):
        r, w = V[_radius_index(n, k)], _direction(V, n, k)
        ux, uy = r * math.cos(w), r * math.sin(w)
        out[3 * k], out[3 * k + 1] = V[0] + ux, V[1] + uy
        sx += ux
        sy += uy
    out[3 * (n - 1)], out[3 * (n - 1) + 1] = V[0] - sx, V[1] - sy
    for i in range(n):
        out[3 * i + 2] = V[3 + i] - V[2]
    return 0.0


@kernel()
def _gradients(V: Array, k: int, cx: float, cy: float) -> tuple[float, float, float, float]:
    """Robot k's ``ek = uk/rk`` and ``vk = (-uky, ukx)/rk²`` (gradients of rk and of its direction)."""
    ux, uy = V[3 * k] - cx, V[3 * k + 1] - cy
    r2 = ux * ux + uy * uy
    r = math.sqrt(r2)
    return ux / r, uy / r, -uy / r2, ux / r2


def jacobian_one(V: Array, out: Array) -> None:
    """``dC/dR (3n, 3n)``: each row's gradient with respect to the offsets uj, minus its mean over the
    robots (the centroid moves with every robot)."""
    n = V.shape[0] // 3
    cx, cy = _centroid(V)
    for r in range(3 * n):
        for c in range(3 * n):
            out[r, c] = 0.0
    _, _, v1x, v1y = _gradients(V, 0, cx, cy)
    for j in range(n):
        d0 = (1.0 if j == 0 else 0.0) - 1.0 / n
        out[0, 3 * j] = 1.0 / n
        out[1, 3 * j + 1] = 1.0 / n
        for row in range(2, 3 + n):  # θc, and every φi through θc
            out[row, 3 * j] = -v1x * d0
            out[row, 3 * j + 1] = -v1y * d0
        out[3 + j, 3 * j + 2] = 1.0
    for k in range(n - 1):
        ex, ey, vx, vy = _gradients(V, k, cx, cy)
        radius_row = _radius_index(n, k)
        for j in range(n):
            dk = (1.0 if j == k else 0.0) - 1.0 / n
            out[radius_row, 3 * j] = ex * dk
            out[radius_row, 3 * j + 1] = ey * dk
            if k > 0:  # ak = ψk - ψ1
                d0 = (1.0 if j == 0 else 0.0) - 1.0 / n
                out[3 + n + 2 * k, 3 * j] = vx * dk - v1x * d0
                out[3 + n + 2 * k, 3 * j + 1] = vy * dk - v1y * d0


def jacobian_norm2_one(V: Array) -> float:
    """‖dC/dR‖²_F without the matrix: a row whose offset gradients are gj has position gradients
    ``gj - mean(g)``, of squared norm ``Σ|gj|² - |Σgj|²/n``."""
    n = V.shape[0] // 3
    cx, cy = _centroid(V)
    _, _, v1x, v1y = _gradients(V, 0, cx, cy)
    v1 = v1x * v1x + v1y * v1y
    total: float = 2.0 / n + (n + 1) * (1.0 - 1.0 / n) * v1 + n + (n - 1) * (1.0 - 1.0 / n)
    for k in range(1, n - 1):
        _, _, vx, vy = _gradients(V, k, cx, cy)
        total += vx * vx + vy * vy + v1 - ((vx - v1x) ** 2 + (vy - v1y) ** 2) / n
    return total


def inverse_jacobian_one(V: Array, guess: Array, out: Array) -> None:
    """``dR/dC (3n, 3n)``: with ``wk = rk (-sin ωk, cos ωk)``, ∂uk/∂rk = (cos ωk, sin ωk), ∂uk/∂ak = wk,
    ∂uk/∂θc = -wk, and robot n moving opposite to the sum of the others."""
    n = V.shape[0] // 3
    last = n - 1
    for r in range(3 * n):
        for c in range(3 * n):
            out[r, c] = 0.0
    sx, sy = 0.0, 0.0
    for k in range(n - 1):
        r, w = V[_radius_index(n, k)], _direction(V, n, k)
        cos, sin = math.cos(w), math.sin(w)
        wx, wy = -r * sin, r * cos
        out[3 * k, 2], out[3 * k + 1, 2] = -wx, -wy
        sx += wx
        sy += wy
        column = _radius_index(n, k)
        out[3 * k, column], out[3 * k + 1, column] = cos, sin
        out[3 * last, column], out[3 * last + 1, column] = -cos, -sin
        if k > 0:
            column = 3 + n + 2 * k
            out[3 * k, column], out[3 * k + 1, column] = wx, wy
            out[3 * last, column], out[3 * last + 1, column] = -wx, -wy
    out[3 * last, 2], out[3 * last + 1, 2] = sx, sy
    for i in range(n):
        out[3 * i, 0] = 1.0
        out[3 * i + 1, 1] = 1.0
        out[3 * i + 2, 2] = -1.0
        out[3 * i + 2, 3 + i] = 1.0


def inverse_jacobian_apply_one(R: Array, V: Array, u: Array, out: Array) -> float:
    """``out = dR/dC(V) · u`` from the columns of :func:`inverse_jacobian_one` (its nonzero entries
    only); returns ‖dR/dC‖²_F."""
    n = V.shape[0] // 3
    last = n - 1
    for i in range(n):
        out[3 * i] = u[0]
        out[3 * i + 1] = u[1]
        out[3 * i + 2] = u[3 + i] - u[2]
    total: float = 4.0 * n
    sx, sy = 0.0, 0.0
    for k in range(n - 1):
        column = _radius_index(n, k)
        r, w = V[column], _direction(V, n, k)
        cos, sin = math.cos(w), math.sin(w)
        wx, wy = -r * sin, r * cos
        dx = -wx * u[2] + cos * u[column]
        dy = -wy * u[2] + sin * u[column]
        total += r * r + 2.0
        if k > 0:
            a = u[3 + n + 2 * k]
            dx += wx * a
            dy += wy * a
            total += 2.0 * r * r
        out[3 * k] += dx
        out[3 * k + 1] += dy
        out[3 * last] -= dx
        out[3 * last + 1] -= dy
        sx += wx
        sy += wy
    return total + sx * sx + sy * sy


def robot_singular_one(V: Array) -> int:
    """0, or ``k + 1`` when robot k + 1 (of robots 1..n-1) is at the centroid."""
    n = V.shape[0] // 3
    cx, cy = _centroid(V)
    for k in range(n - 1):
        if math.sqrt((V[3 * k] - cx) ** 2 + (V[3 * k + 1] - cy) ** 2) <= SINGULAR_TOLERANCE:
            return k + 1
    return 0


def cluster_singular_one(V: Array) -> int:
    """0, or ``k + 1`` when the radius of robot k + 1 (of robots 1..n-1) is not positive."""
    n = V.shape[0] // 3
    for k in range(n - 1):
        if V[_radius_index(n, k)] <= SINGULAR_TOLERANCE:
            return k + 1
    return 0


_FUNCTIONS = {f.__name__: f for f in (forward_one, inverse_one, jacobian_one, inverse_jacobian_one,
                                      jacobian_norm2_one, inverse_jacobian_apply_one, robot_singular_one,
                                      cluster_singular_one)}


@functools.cache
def definition(n: int) -> ClusterDefinition:
    """The n-robot polygon cluster definition (built once per n); ``ValueError`` if n < 3."""
    _check_n(n)
    n = int(n)
    robot_conditions = ["r1 = 0 (robot 1 at the centroid, θc undefined)",
                        *(f"r{i} = 0 (robot {i} at the centroid, a{i} undefined)" for i in range(2, n))]
    cluster_conditions = [f"r{i} <= 0 (r{i} is robot {i}'s distance from the centroid and must be positive)"
                          for i in range(1, n)]
    names, units, meanings = zip(*_variables(n), strict=True)
    return ClusterDefinition.compile(
        {**_FUNCTIONS, "ROBOT_CONDITIONS": robot_conditions, "CLUSTER_CONDITIONS": cluster_conditions},
        name="polygon", n_robots=n, variables=names, units=units, meanings=meanings,
        shape_variables=shape_variable_names(n),
        description=f"{n}-robot polygon cluster: frame at the centroid, Y_c toward robot 1; shape r1 and "
                    f"the polar coordinates (ri, ai) of robots 2..{n - 1} about the centroid.")
