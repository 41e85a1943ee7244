"""The paper's 3-robot cluster (Mas et al., Sec. II): frame at the centroid, Y_c toward robot 1.

Cluster vector (eq. 2): ``(xc, yc, θc, φ1, φ2, φ3, p, q, β)``.

- ``xc, yc`` (m): the centroid (eqs. 3-4).
- ``θc`` (rad): eq. 5, ``θc = atan2(2x1 - x2 - x3, 2y1 - y2 - y3)``. The direction from the centroid to
  robot 1 is ``(sin θc, cos θc)``: θc is measured *clockwise* from global +y, and the cluster frame's
  X_c axis points at the counter-clockwise angle ``-θc`` from global +x. θc = 0 puts robot 1 due +y of
  the centroid.
- ``φi`` (rad): eqs. 6-8, ``φi = θi + θc``, the yaw of robot i measured counter-clockwise from the
  cluster's X_c axis. It is invariant under rigid motions of the whole formation.
- ``p, q`` (m): distances from robot 1 to robots 2 and 3 (eqs. 9-10).
- ``β`` (rad): the *signed* angle at robot 1 from the direction of robot 2 to the direction of robot 3,
  counter-clockwise positive, in [-π, π). The paper's eq. 11 (``acos``) gives only ``|β|`` and so cannot
  tell a triangle from its mirror image; the signed angle is the one that the paper's own inverse
  kinematics (eqs. 18-19, robot 3 at angle ``β + γ`` from robot 1) assume.

Inverse kinematics follow eqs. 12-22 with one correction: eq. 22 has the sign of γ reversed. With
``δ = atan2(q sin β, p + q cos β)`` (the angle from robot 1's side p to the median through robot 1), the
direction of robot 2 from robot 1 is ``γ = atan2(-cos θc, -sin θc) - δ``; the paper prints ``δ - atan2(...)``.
See ``docs/kinematics.md`` for the derivations and the tests that prove them.

Singular configurations: ``p = 0`` or ``q = 0`` (β undefined) and robot 1 at the centroid
(``κ = p² + q² + 2pq cos β = 0``, θc undefined).
"""

from __future__ import annotations

import functools

from clusterspace.clusters.codegen import SymbolicCluster
from clusterspace.clusters.definition import ClusterDefinition, heading_meaning

__all__ = ["MEANINGS", "UNITS", "VARIABLES", "definition", "symbolic"]

VARIABLES = ("xc", "yc", "thetac", "phi1", "phi2", "phi3", "p", "q", "beta")
UNITS = ("m", "m", "rad", "rad", "rad", "rad", "m", "m", "rad")
MEANINGS = ("x of the centroid of the three robots (eq. 3)", "y of the centroid (eq. 4)",
            "direction from the centroid to robot 1, clockwise from +y (eq. 5; Y_c points at robot 1)",
            *(f"{heading_meaning(i)} (eq. {5 + i})" for i in (1, 2, 3)),
            "distance from robot 1 to robot 2 (eq. 9)", "distance from robot 1 to robot 3 (eq. 10)",
            "signed angle at robot 1 from robot 2 to robot 3, counter-clockwise positive (eq. 11, signed)")


def symbolic() -> SymbolicCluster:
    """The triangle's forward (eqs. 3-11, β signed) and inverse (eqs. 12-22, γ corrected) in sympy."""
    import sympy as sp

    x1, y1, t1, x2, y2, t2, x3, y3, t3 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2 x3 y3 theta3",
                                                            real=True)
    xc, yc, tc, f1, f2, f3, p, q, b = cluster = sp.symbols(" ".join(VARIABLES), real=True)

    # Forward kinematics, eqs. 3-11.
    theta_c = sp.atan2(2 * x1 - x2 - x3, 2 * y1 - y2 - y3)          # eq. 5
    ax, ay, bx, by = x2 - x1, y2 - y1, x3 - x1, y3 - y1              # robot 1 -> robots 2 and 3
    forward = [
        (x1 + x2 + x3) / 3,                                           # eq. 3
        (y1 + y2 + y3) / 3,                                           # eq. 4
        theta_c,
        t1 + theta_c, t2 + theta_c, t3 + theta_c,                     # eqs. 6-8
        sp.sqrt(ax**2 + ay**2),                                       # eq. 9
        sp.sqrt(bx**2 + by**2),                                       # eq. 10
        sp.atan2(ax * by - ay * bx, ax * bx + ay * by),               # eq. 11, signed (see module doc)
    ]

    # Inverse kinematics, eqs. 12-22.
    kappa = p**2 + q**2 + 2 * p * q * sp.cos(b)                       # eq. 21
    delta = sp.atan2(q * sp.sin(b), p + q * sp.cos(b))
    # eq. 22 corrected: γ = atan2(-cos θc, -sin θc) - δ, and atan2(-cos θc, -sin θc) = -θc - π/2 (mod 2π).
    gamma = -tc - sp.pi / 2 - delta
    cx = xc + sp.sqrt(kappa) / 3 * sp.sin(tc)                         # eq. 12
    cy = yc + sp.sqrt(kappa) / 3 * sp.cos(tc)                         # eq. 13
    inverse = [
        cx, cy, f1 - tc,                                              # eqs. 12-14
        cx + p * sp.cos(gamma), cy + p * sp.sin(gamma), f2 - tc,      # eqs. 15-17
        cx + q * sp.cos(b + gamma), cy + q * sp.sin(b + gamma), f3 - tc,  # eqs. 18-20
    ]
    # Singularities: each holds where its expression is (numerically) zero.
    centroid_x, centroid_y = (x1 + x2 + x3) / 3, (y1 + y2 + y3) / 3
    robot_singularities = [
        ("p = 0 (robots 1 and 2 coincide)", sp.sqrt(ax**2 + ay**2)),
        ("q = 0 (robots 1 and 3 coincide)", sp.sqrt(bx**2 + by**2)),
        ("robot 1 at the centroid (κ = 0, θc undefined)",
         sp.sqrt((x1 - centroid_x)**2 + (y1 - centroid_y)**2)),
    ]
    cluster_singularities = [
        ("p <= 0 (p is the distance from robot 1 to robot 2 and must be positive)", p),
        ("q <= 0 (q is the distance from robot 1 to robot 3 and must be positive)", q),
        ("robot 1 at the centroid (κ = p² + q² + 2pq cos β = 0, θc undefined)",
         sp.sqrt(sp.Max(kappa, 0)) / 3),
    ]
    return SymbolicCluster(robot=robot, cluster=cluster, forward=forward, inverse=inverse,
                           source="clusterspace.clusters.triangle.symbolic",
                           robot_singularities=robot_singularities,
                           cluster_singularities=cluster_singularities)


@functools.cache
def definition() -> ClusterDefinition:
    """The triangle cluster definition (compiled once)."""
    from clusterspace.clusters._generated import triangle as gen

    return ClusterDefinition.compile(
        vars(gen), name="triangle", n_robots=3, variables=VARIABLES, units=UNITS, meanings=MEANINGS,
        shape_variables=("p", "q", "beta"),
        description="The paper's 3-robot cluster: frame at the centroid, Y_c toward robot 1; shape (p, q, β) "
                    "at robot 1.")
