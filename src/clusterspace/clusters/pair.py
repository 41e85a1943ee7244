"""The 2-robot cluster: frame at the midpoint, Y_c toward robot 1.

Cluster vector: ``(xc, yc, θc, φ1, φ2, d)``; robot space ``(x1, y1, θ1, x2, y2, θ2)``.

- ``xc, yc`` (m): the midpoint of the two robots.
- ``θc`` (rad): ``θc = atan2(x1 - x2, y1 - y2)``, the direction from robot 2 to robot 1 (equivalently
  from the midpoint to robot 1) is ``(sin θc, cos θc)``. As in the triangle's eq. 5, θc is measured
  *clockwise* from global +y: the cluster frame's Y_c axis points at robot 1 and its X_c axis is at the
  counter-clockwise angle ``-θc`` from global +x. θc = 0 puts robot 1 due +y of the midpoint.
- ``φi`` (rad): ``φi = θi + θc``, the yaw of robot i counter-clockwise from the cluster's X_c axis;
  invariant under rigid motions of the pair.
- ``d`` (m): the distance between the robots, ``|r1 - r2|``.

Inverse kinematics::

    r1 = (xc, yc) + (d/2)(sin θc, cos θc),   θ1 = φ1 - θc
    r2 = (xc, yc) - (d/2)(sin θc, cos θc),   θ2 = φ2 - θc

Singular configuration: ``d = 0`` (the robots coincide; θc undefined).
"""

from __future__ import annotations

import functools

from clusterspace.clusters.codegen import SymbolicCluster
from clusterspace.clusters.definition import ClusterDefinition, heading_meaning

__all__ = ["MEANINGS", "UNITS", "VARIABLES", "definition", "symbolic"]

VARIABLES = ("xc", "yc", "thetac", "phi1", "phi2", "d")
UNITS = ("m", "m", "rad", "rad", "rad", "m")
MEANINGS = ("x of the midpoint of the two robots", "y of the midpoint of the two robots",
            "direction from the midpoint to robot 1, clockwise from +y (Y_c points at robot 1)",
            heading_meaning(1), heading_meaning(2), "distance between the robots")


def symbolic() -> SymbolicCluster:
    """The pair's forward and inverse kinematics in sympy."""
    import sympy as sp

    x1, y1, t1, x2, y2, t2 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
    xc, yc, tc, f1, f2, d = cluster = sp.symbols(" ".join(VARIABLES), real=True)

    theta_c = sp.atan2(x1 - x2, y1 - y2)
    forward = [
        (x1 + x2) / 2,
        (y1 + y2) / 2,
        theta_c,
        t1 + theta_c, t2 + theta_c,
        sp.sqrt((x1 - x2)**2 + (y1 - y2)**2),
    ]

    hx, hy = d / 2 * sp.sin(tc), d / 2 * sp.cos(tc)                 # midpoint -> robot 1
    inverse = [
        xc + hx, yc + hy, f1 - tc,
        xc - hx, yc - hy, f2 - tc,
    ]
    return SymbolicCluster(
        robot=robot, cluster=cluster, forward=forward, inverse=inverse,
        source="clusterspace.clusters.pair.symbolic",
        robot_singularities=[("d = 0 (robots 1 and 2 coincide, θc undefined)",
                              sp.sqrt((x1 - x2)**2 + (y1 - y2)**2))],
        cluster_singularities=[("d <= 0 (d is the distance between robots 1 and 2 and must be positive)", d)])


@functools.cache
def definition() -> ClusterDefinition:
    """The pair cluster definition (compiled once)."""
    from clusterspace.clusters._generated import pair as gen

    return ClusterDefinition.compile(
        vars(gen), name="pair", n_robots=2, variables=VARIABLES, units=UNITS, meanings=MEANINGS,
        shape_variables=("d",),
        description="2-robot cluster: frame at the midpoint, Y_c toward robot 1; shape d, the separation.")
