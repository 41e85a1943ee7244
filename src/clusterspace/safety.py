"""The safety layer: discrete barrier constraints that keep every robot out of the avoidance regions.

The potential field of :mod:`clusterspace.avoidance` shapes the paths but cannot guarantee that a robot
never enters an avoidance region r when its measured position is noisy and late. Near each field, a
robot's velocity u must satisfy ``n · u >= b`` (:func:`barrier`): ``n`` the outward normal of the
ellipsoidal distance d and ``b = -rate · (d - r - margin) / |∇d|``, so the margin above ``r + margin``
can shrink at most exponentially, at ``rate`` (1/s); inside ``r + margin`` the bound is positive and asks
the robot to move out. A moving field's constraint is on the relative velocity (the caller adds
``n · v_field`` to b).

Holonomic robots are pushed back into every half-plane (:func:`project`); a differential-drive robot
moves along its heading h, so it meets ``v (h·n) >= b`` by limiting its forward speed v
(:func:`forward_speed`). See ``docs/avoidance.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.scalars import TINY, clip, hypot, maximum, minimum

__all__ = ["PARALLEL", "PROJECTION_PASSES", "barrier", "forward_speed", "project"]

Array = NDArray[np.float64]

#: Passes of the projection of a holonomic robot's velocity onto its half-planes.
PROJECTION_PASSES = 3
#: |h·n| at or below this: the heading is parallel to a constraint's boundary.
PARALLEL = 1e-6


@kernel()
def barrier(x: float, y: float, cx: float, cy: float, R: float, r: float, nu: float, xi: float, margin: float,
            rate: float) -> tuple[float, float, float, bool]:
    """The constraint of a robot at ``(x, y)`` near a field ``(R, r, ν, ξ)`` at ``(cx, cy)``: the unit outward
    normal ``(n0, n1)`` of the ellipsoidal distance, the bound ``b`` (``-inf`` outside the detection radius:
    no constraint) and whether the robot is inside the detection radius."""
    s0, s1 = 1.0 / (nu * nu), 1.0 / (xi * xi)
    rel0, rel1 = x - cx, y - cy
    dx, dy = rel0 / nu, rel1 / xi
    d = math.sqrt(dx * dx + dy * dy)
    dd = maximum(d, 1e-12)
    g0, g1 = rel0 * s0 / dd, rel1 * s1 / dd          # ∇d
    gnorm = hypot(g0, g1)
    if gnorm > 0:
        n0, n1 = g0 / maximum(gnorm, TINY), g1 / maximum(gnorm, TINY)
    else:
        n0, n1 = 1.0, 0.0
    bound = -rate * (d - r - margin) / maximum(gnorm, 1e-12)
    inside = d < R
    return n0, n1, (bound if inside else -math.inf), inside


@kernel()
def forward_speed(v: float, cos: float, sin: float, normal: Array, bound: Array) -> float:
    """The forward speed ``v`` of a differential-drive robot heading ``(cos θ, sin θ)`` clipped so that
    every constraint ``v (h·n_j) >= b_j`` of ``normal (M, 2)``, ``bound (M,)`` holds; 0 when none can
    (a constraint parallel to the heading with a positive bound, or conflicting ones)."""
    lower, upper = -math.inf, math.inf
    blocked = False
    for j in range(bound.size):
        hn = cos * normal[j, 0] + sin * normal[j, 1]
        ratio = bound[j] / (hn if abs(hn) > PARALLEL else 1.0)
        if hn > PARALLEL:
            lower = maximum(lower, ratio)
        if hn < -PARALLEL:
            upper = minimum(upper, ratio)
        if abs(hn) <= PARALLEL and bound[j] > 0:
            blocked = True
    if blocked or lower > upper:
        return 0.0
    return clip(v, lower, upper)


@kernel()
def project(world: Array, normal: Array, bound: Array) -> None:
    """Holonomic robots: push each world velocity ``world (n, 3)`` back into its half-planes
    ``n·u >= b`` (:data:`PROJECTION_PASSES` passes of adding every violated constraint's shortfall)."""
    for _ in range(PROJECTION_PASSES):
        for i in range(world.shape[0]):
            c0, c1 = 0.0, 0.0
            for j in range(bound.shape[1]):
                along = normal[i, j, 0] * world[i, 0] + normal[i, j, 1] * world[i, 1]
                lack = maximum(bound[i, j] - along, 0.0)
                c0 += lack * normal[i, j, 0]
                c1 += lack * normal[i, j, 1]
            world[i, 0] += c0
            world[i, 1] += c1
