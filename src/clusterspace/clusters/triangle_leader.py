"""A leader-follower 3-robot cluster: frame at robot 1 (the leader), Y_c toward robots 2 and 3.

Cluster vector: ``(xc, yc, θc, φ1, φ2, φ3, p, q, β)``; robot space ``(x1, y1, θ1, ..., x3, y3, θ3)``.

- ``xc, yc`` (m): robot 1's position (not the centroid, unlike ``"triangle"``).
- ``θc`` (rad): ``θc = atan2(mx - x1, my - y1)`` with ``m = (r2 + r3)/2`` the midpoint of the followers.
  The direction from robot 1 to that midpoint (the median through robot 1) is ``(sin θc, cos θc)``: as in
  the triangle's eq. 5, θc is measured *clockwise* from global +y, the cluster frame's Y_c axis points
  along the median and its X_c axis is at the counter-clockwise angle ``-θc`` from global +x.
- ``φi`` (rad): ``φi = θi + θc``, the yaw of robot i counter-clockwise from the cluster's X_c axis;
  invariant under rigid motions of the formation.
- ``p, q`` (m): distances from robot 1 to robots 2 and 3.
- ``β`` (rad): the signed angle at robot 1 from the direction of robot 2 to the direction of robot 3,
  counter-clockwise positive, in [-π, π) (the same as the triangle's corrected eq. 11).

So the shape ``(p, q, β)`` is the triangle's; only the frame (origin and Y_c axis) differs.

Inverse kinematics. The median from robot 1 points at the counter-clockwise angle ``π/2 - θc`` from +x.
With ``δ = atan2(q sin β, p + q cos β)``, the angle from side ``r2 - r1`` to the median ``r2 + r3 - 2r1``,
robot 2 lies at the angle ``γ = π/2 - θc - δ`` and robot 3 at ``γ + β``::

    r1 = (xc, yc)
    r2 = r1 + p (cos γ, sin γ)
    r3 = r1 + q (cos(γ + β), sin(γ + β))
    θi = φi - θc

Singular configurations: ``p = 0`` or ``q = 0`` (β undefined), and the followers' midpoint at robot 1
(``p² + q² + 2pq cos β = 0``, θc undefined).
"""

from __future__ import annotations

import functools

from clusterspace.clusters.codegen import SymbolicCluster
from clusterspace.clusters.definition import ClusterDefinition, heading_meaning

__all__ = ["MEANINGS", "UNITS", "VARIABLES", "definition", "symbolic"]

VARIABLES = ("xc", "yc", "thetac", "phi1", "phi2", "phi3", "p", "q", "beta")
UNITS = ("m", "m", "rad", "rad", "rad", "rad", "m", "m", "rad")
MEANINGS = ("x of robot 1, the leader", "y of robot 1, the leader",
            "direction from robot 1 to the midpoint of robots 2 and 3, clockwise from +y (Y_c points there)",
            *(heading_meaning(i) for i in (1, 2, 3)),
            "distance from robot 1 to robot 2", "distance from robot 1 to robot 3",
            "signed angle at robot 1 from robot 2 to robot 3, counter-clockwise positive")


def symbolic() -> SymbolicCluster:
    """The leader-follower triangle's forward and inverse kinematics in sympy."""
    import sympy as sp

    x1, y1, t1, x2, y2, t2, x3, y3, t3 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2 x3 y3 theta3",
                                                            real=True)
    xc, yc, tc, f1, f2, f3, p, q, b = cluster = sp.symbols(" ".join(VARIABLES), real=True)

    ax, ay, bx, by = x2 - x1, y2 - y1, x3 - x1, y3 - y1              # robot 1 -> robots 2 and 3
    theta_c = sp.atan2(ax + bx, ay + by)                              # robot 1 -> midpoint, scaled by 2
    forward = [
        x1,
        y1,
        theta_c,
        t1 + theta_c, t2 + theta_c, t3 + theta_c,
        sp.sqrt(ax**2 + ay**2),
        sp.sqrt(bx**2 + by**2),
        sp.atan2(ax * by - ay * bx, ax * bx + ay * by),
    ]

    delta = sp.atan2(q * sp.sin(b), p + q * sp.cos(b))
    gamma = sp.pi / 2 - tc - delta                                    # direction of robot 2 from robot 1
    inverse = [
        xc, yc, f1 - tc,
        xc + p * sp.cos(gamma), yc + p * sp.sin(gamma), f2 - tc,
        xc + q * sp.cos(b + gamma), yc + q * sp.sin(b + gamma), f3 - tc,
    ]
    kappa = p**2 + q**2 + 2 * p * q * sp.cos(b)
    robot_singularities = [
        ("p = 0 (robots 1 and 2 coincide)", sp.sqrt(ax**2 + ay**2)),
        ("q = 0 (robots 1 and 3 coincide)", sp.sqrt(bx**2 + by**2)),
        ("midpoint of robots 2 and 3 at robot 1 (θc undefined)", sp.sqrt((ax + bx)**2 + (ay + by)**2) / 2),
    ]
    cluster_singularities = [
        ("p <= 0 (p is the distance from robot 1 to robot 2 and must be positive)", p),
        ("q <= 0 (q is the distance from robot 1 to robot 3 and must be positive)", q),
        ("midpoint of robots 2 and 3 at robot 1 (p² + q² + 2pq cos β = 0, θc undefined)",
         sp.sqrt(sp.Max(kappa, 0)) / 2),
    ]
    return SymbolicCluster(robot=robot, cluster=cluster, forward=forward, inverse=inverse,
                           source="clusterspace.clusters.triangle_leader.symbolic",
                           robot_singularities=robot_singularities,
                           cluster_singularities=cluster_singularities)


@functools.cache
def definition() -> ClusterDefinition:
    """The leader-follower triangle cluster definition (compiled once)."""
    from clusterspace.clusters._generated import triangle_leader as gen

    return ClusterDefinition.compile(
        vars(gen), name="triangle_leader", n_robots=3, variables=VARIABLES, units=UNITS, meanings=MEANINGS,
        shape_variables=("p", "q", "beta"),
        description="Leader-follower 3-robot cluster: frame at robot 1, Y_c toward the midpoint of "
                    "robots 2 and 3; shape (p, q, β) at robot 1.")
