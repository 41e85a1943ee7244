"""A 4-robot cluster: frame at the centroid, Y_c toward robot 1, shape in polar coordinates.

Cluster vector: ``(xc, yc, θc, φ1, φ2, φ3, φ4, r1, r2, a2, r3, a3)``; robot space
``(x1, y1, θ1, ..., x4, y4, θ4)``. Below, ``Pi = (xi, yi)`` is robot i's position and ``ui = Pi - c``
its offset from the centroid.

- ``xc, yc`` (m): the centroid ``c = (P1 + P2 + P3 + P4)/4``.
- ``θc`` (rad): ``θc = atan2(u1x, u1y)``; the direction from the centroid to robot 1 is
  ``(sin θc, cos θc)``. As in the triangle's eq. 5 (of which this is the 4-robot generalisation), θc is
  measured *clockwise* from global +y: the cluster frame's Y_c axis points at robot 1 and its X_c axis is
  at the counter-clockwise angle ``-θc`` from global +x.
- ``φi`` (rad): ``φi = θi + θc``, the yaw of robot i counter-clockwise from the cluster's X_c axis;
  invariant under rigid motions of the formation.
- ``r1`` (m): ``|u1|``, robot 1's distance from the centroid.
- ``r2, a2`` and ``r3, a3`` (m, rad): polar coordinates of robots 2 and 3 about the centroid,
  ``ri = |ui|`` and ``ai = atan2(u1 × ui, u1 · ui)``, the signed angle from the direction of robot 1 to
  that of robot i, counter-clockwise positive, in [-π, π).
- Robot 4 has no variables of its own: the centroid fixes it, ``u4 = -(u1 + u2 + u3)``.

A regular square of side s, robots numbered counter-clockwise, has ``r1 = r2 = r3 = s/√2``,
``a2 = π/2`` and ``a3 = π`` (so ``a3 = -π`` after wrapping to [-π, π)).

Inverse kinematics. Robot 1 lies at the counter-clockwise angle ``π/2 - θc`` from +x as seen from the
centroid, and robot i (i = 2, 3) at ``π/2 - θc + ai``, so ``ui = ri (sin(θc - ai), cos(θc - ai))``::

    u1 = r1 (sin θc, cos θc)
    u2 = r2 (sin(θc - a2), cos(θc - a2)),   u3 = r3 (sin(θc - a3), cos(θc - a3))
    Pi = c + ui (i = 1, 2, 3),   P4 = c - (u1 + u2 + u3),   θi = φi - θc

Singular configurations: ``r1 = 0`` (robot 1 at the centroid, θc and a2, a3 undefined), ``r2 = 0`` or
``r3 = 0`` (robot 2 or 3 at the centroid, a2 or a3 undefined). Elsewhere both Jacobians are invertible:
the map is the linear change to (c, u1, u2, u3) followed by polar coordinates of u1, u2, u3.
"""

from __future__ import annotations

import functools

from clusterspace.clusters.codegen import SymbolicCluster
from clusterspace.clusters.definition import ClusterDefinition, heading_meaning

__all__ = ["MEANINGS", "UNITS", "VARIABLES", "definition", "symbolic"]

VARIABLES = ("xc", "yc", "thetac", "phi1", "phi2", "phi3", "phi4", "r1", "r2", "a2", "r3", "a3")
UNITS = ("m", "m", "rad", "rad", "rad", "rad", "rad", "m", "m", "rad", "m", "rad")
MEANINGS = ("x of the centroid of the four robots", "y of the centroid of the four robots",
            "direction from the centroid to robot 1, clockwise from +y (Y_c points at robot 1)",
            *(heading_meaning(i) for i in (1, 2, 3, 4)),
            "robot 1's distance from the centroid",
            "robot 2's distance from the centroid",
            "angle at the centroid from robot 1 to robot 2, counter-clockwise positive",
            "robot 3's distance from the centroid",
            "angle at the centroid from robot 1 to robot 3, counter-clockwise positive")


def symbolic() -> SymbolicCluster:
    """The 4-robot cluster's forward and inverse kinematics in sympy."""
    import sympy as sp

    robot = sp.symbols("x1 y1 theta1 x2 y2 theta2 x3 y3 theta3 x4 y4 theta4", real=True)
    xc, yc, tc, f1, f2, f3, f4, r1, r2, a2, r3, a3 = cluster = sp.symbols(" ".join(VARIABLES), real=True)
    xs, ys, ts = robot[0::3], robot[1::3], robot[2::3]

    cx, cy = sum(xs) / 4, sum(ys) / 4
    # Offsets from the centroid, each scaled by 4 (atan2 and the angles ai do not depend on the scale).
    ux = [4 * x - 4 * cx for x in xs]
    uy = [4 * y - 4 * cy for y in ys]
    theta_c = sp.atan2(ux[0], uy[0])

    def angle_from_robot1(i: int) -> object:
        return sp.atan2(ux[0] * uy[i] - uy[0] * ux[i], ux[0] * ux[i] + uy[0] * uy[i])

    forward = [
        cx, cy, theta_c,
        *(t + theta_c for t in ts),
        sp.sqrt(ux[0]**2 + uy[0]**2) / 4,
        sp.sqrt(ux[1]**2 + uy[1]**2) / 4, angle_from_robot1(1),
        sp.sqrt(ux[2]**2 + uy[2]**2) / 4, angle_from_robot1(2),
    ]

    offsets = [(r1 * sp.sin(tc), r1 * sp.cos(tc)),
               (r2 * sp.sin(tc - a2), r2 * sp.cos(tc - a2)),
               (r3 * sp.sin(tc - a3), r3 * sp.cos(tc - a3))]
    offsets.append((-sum(u[0] for u in offsets), -sum(u[1] for u in offsets)))
    inverse = []
    for (ox, oy), f in zip(offsets, (f1, f2, f3, f4), strict=True):
        inverse += [xc + ox, yc + oy, f - tc]
    robot_singularities = [
        (f"r{i + 1} = 0 (robot {i + 1} at the centroid, {'θc' if i == 0 else f'a{i + 1}'} undefined)",
         sp.sqrt(ux[i]**2 + uy[i]**2) / 4) for i in range(3)]
    cluster_singularities = [
        (f"{r} <= 0 ({r} is robot {r[1]}'s distance from the centroid and must be positive)", radius)
        for r, radius in (("r1", r1), ("r2", r2), ("r3", r3))]
    return SymbolicCluster(robot=robot, cluster=cluster, forward=forward, inverse=inverse,
                           source="clusterspace.clusters.square.symbolic",
                           robot_singularities=robot_singularities,
                           cluster_singularities=cluster_singularities)


@functools.cache
def definition() -> ClusterDefinition:
    """The 4-robot cluster definition (compiled once)."""
    from clusterspace.clusters._generated import square as gen

    return ClusterDefinition.compile(
        vars(gen), name="square", n_robots=4, variables=VARIABLES, units=UNITS, meanings=MEANINGS,
        shape_variables=("r1", "r2", "a2", "r3", "a3"),
        description="4-robot cluster: frame at the centroid, Y_c toward robot 1; shape r1 and the polar "
                    "coordinates (r2, a2), (r3, a3) of robots 2 and 3 about the centroid.")
