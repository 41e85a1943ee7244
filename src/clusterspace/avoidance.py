"""Robot-level potential-field obstacle avoidance (paper Sec. III-B, eqs. 27-30) and local-minimum escape.

For a robot at ``(x, y)`` and an obstacle at ``(xa, ya)``:

- eq. 27: the ellipsoidal distance ``d = sqrt(((x - xa)/ν)² + ((y - ya)/ξ)²)``, ν, ξ > 0;
- eq. 28: the potential ``V = (min{0, (d² - R²)/(d² - r²)})²`` with detection radius R and avoidance
  radius r, R > r > 0: zero outside R, growing without bound as d -> r from outside;
- eqs. 29-30: the robot's command is its inverse-Jacobian velocity plus an avoidance velocity built from
  the gradient of V with gains ``(k_ax, k_ay)``.

**Sign correction (eqs. 29-30).** Between r and R the potential falls as d grows, so ∂V/∂x points *toward*
the obstacle; the printed ``+ k_ax ∂V/∂x`` would drive the robot into it. The avoidance velocity is
``-(k_ax ∂V/∂x, k_ay ∂V/∂y)`` (descent of V). The tests check the gradient against finite differences
and that the command points away from the obstacle.

**Bounded commands.** The field is infinite at r, so the avoidance velocity is capped at the robot's top
speed, keeping its direction. Eq. 28 is zero *inside* r (the min picks 0 there); a robot that is somehow
inside r gets the maximal outward command instead, never NaN.

**Local minima (beyond the paper).** A robot inside a detection region that has made little ground
over ``stall_time`` while it is far from its place in the formation is *stalled*; with ``escape`` it
follows the field's boundary (its avoidance velocity turned by 90°, toward the side of its place) until
the way to its place is clear (:func:`stall`). The guarantee that robots stay out of r is the safety filter,
:mod:`clusterspace.safety`.

Kernels: :func:`push` (one robot, one field), :func:`fields` and :func:`stall` (stages of the
controller, one episode); :func:`ellipsoidal_distance` and :func:`potential` are also ufuncs over any
array shape, and :func:`avoidance_velocities` applies :func:`push` to many points (for figures).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import elementwise, kernel
from clusterspace.parameters import MAX_LENGTH, MIN_POSITIVE, ParameterError, flag, number, validate
from clusterspace.scalars import TINY, hypot, maximum, minimum, scale_to

__all__ = ["AvoidanceParams", "FieldModel", "ObstacleField", "avoidance_velocities", "ellipsoidal_distance",
           "field_rows", "fields", "potential", "push", "stall"]

Array = NDArray[np.float64]

#: A push weaker than this fraction of the top speed (pushes that cancel) holds no robot: no escape.
PUSHED = 0.05


_AXES = "an ellipse whose axes differ by more than 10⁶ is a line"


@dataclasses.dataclass(frozen=True)
class ObstacleField:
    """The eq. 27-28 field of one obstacle (or of the target, or around every robot)."""

    detection: float = number(dataclasses.MISSING, "m", "R, eq. 28: the field is zero at d ≥ R; greater than "
                              "the avoidance radius", sign="positive", low=MIN_POSITIVE, high=MAX_LENGTH)
    avoidance: float = number(dataclasses.MISSING, "m", "r, eq. 28: the region no robot may enter",
                              sign="positive", low=MIN_POSITIVE, high=MAX_LENGTH)
    nu: float = number(1.0, "", "ν, eq. 27: scale of the x axis of the ellipsoidal distance", sign="positive",
                       low=MIN_POSITIVE, high=1000.0, why=_AXES)
    xi: float = number(1.0, "", "ξ, eq. 27: scale of the y axis; ν ≠ ξ makes the field elliptical",
                       sign="positive", low=MIN_POSITIVE, high=1000.0, why=_AXES)

    def __post_init__(self) -> None:
        validate(self)
        if not self.detection > self.avoidance:
            raise ParameterError("detection", f"a detection radius R greater than the avoidance radius "
                                 f"r = {self.avoidance:g} (m)", self.detection)


@dataclasses.dataclass(frozen=True)
class AvoidanceParams:
    """Avoidance settings of a mission."""

    target: ObstacleField | None = dataclasses.field(
        default=ObstacleField(detection=1.0, avoidance=0.4),
        metadata={"doc": "the field around the target; `target: null` switches it (and the safety "
                         "filter's target constraint) off", "null": "no field around the target"})
    gain: tuple[float, float] = number((0.5, 0.5), "m²/s", "(k_ax, k_ay), the gains of eqs. 29-30, shared by "
                                       "all fields", sign="non-negative", size=2, high=1000.0,
                                       words="two non-negative gains [k_ax, k_ay] (m²/s), each at most 1000",
                                       why="the push is capped at robots.max_speed anyway")
    robots: ObstacleField | None = dataclasses.field(
        default=None, metadata={"doc": "a field around every robot that pushes the other robots "
                                       "away (nominal robot-robot avoidance; the safety filter keeps bodies "
                                       "apart either way); null: off", "null": "no robot-robot field"})
    stall_time: float = number(3.0, "s", "how long a robot must make little ground inside a field before it "
                               "counts as stalled", sign="positive", low=MIN_POSITIVE, high=60.0,
                               why="a minute of little progress is a stall (and the controller keeps "
                                   "stall_time × tracker.rate positions of every robot)")
    stall_fraction: float = number(0.4, "", "a robot is slow when it covered less than this fraction of the "
                                   "ground its top speed covers in `stall_time`", sign="positive", high=1.0,
                                   why="a fraction: no robot covers more than its top speed allows")
    stall_distance: float = number(0.5, "m", "... and stalled when it is also farther than this from its "
                                   "place in the formation", sign="non-negative", high=MAX_LENGTH)
    escape: bool = flag(True, "give stalled robots the escape velocity and a kept way of turning; with "
                        "false they are only reported (status `stalled`, `stalled_time`)")
    escape_speed: float = number(0.5, "", "the escape velocity, as a fraction of `robots.max_speed`",
                                 sign="positive", high=1.0, why="a fraction: no robot is faster than its "
                                                                "top speed")

    def __post_init__(self) -> None:
        validate(self)


def field_rows(fields: list[ObstacleField]) -> Array:
    """Fields as the rows ``(R, r, ν, ξ)`` the kernels read, ``(F, 4)``."""
    return np.array([[f.detection, f.avoidance, f.nu, f.xi] for f in fields], dtype=np.float64).reshape(-1, 4)


class FieldModel(NamedTuple):
    """The kernels' view of :class:`AvoidanceParams` and the fields of a mission."""

    fields: Array            # (F, 4): the target's field (if any), then the obstacles' (field_rows)
    robot_field: Array       # (4,) the robot-robot field (unused without one)
    has_robot_field: bool
    gain_x: float
    gain_y: float
    escape: bool
    stall_fraction: float
    stall_distance: float
    escape_speed: float      # m/s
    crowd: float             # m: a robot closer than this to another counts as held by it (0: never)


@elementwise()
def ellipsoidal_distance(x: Any, y: Any, cx: Any, cy: Any, nu: Any, xi: Any) -> Any:
    """Eq. 27: ``d_ai`` of a robot at ``(x, y)`` from an obstacle at ``(cx, cy)``."""
    dx, dy = (x - cx) / nu, (y - cy) / xi
    return math.sqrt(dx * dx + dy * dy)


@elementwise()
def potential(d: Any, detection: Any, avoidance: Any) -> Any:
    """Eq. 28: ``V = (min{0, (d² - R²)/(d² - r²)})²``; ``inf`` at and inside r (see the module doc)."""
    d2, R2, r2 = d * d, detection * detection, avoidance * avoidance
    if d2 <= r2:
        return math.inf
    ratio = min(0.0, (d2 - R2) / (d2 - r2))
    return ratio * ratio


@kernel()
def push(x: float, y: float, cx: float, cy: float, R: float, r: float, nu: float, xi: float, gain_x: float,
         gain_y: float, max_speed: float) -> tuple[float, float]:
    """Avoidance velocity (m/s) of a robot at ``(x, y)`` from a field ``(R, r, ν, ξ)`` at ``(cx, cy)``.

    ``-(k_ax ∂V/∂x, k_ay ∂V/∂y)`` (eqs. 29-30, sign corrected), capped at ``max_speed`` keeping its
    direction; at or inside the avoidance radius, ``max_speed`` straight away from the obstacle along the
    outward normal of the ellipse (the +x direction if exactly at the centre). With ``u = d² - R²`` and
    ``w = d² - r²``: ``∂V/∂(d²) = 2 (u/w) (R² - r²)/w²``, ``∂(d²)/∂x = 2 (x - xa)/ν²``,
    ``∂(d²)/∂y = 2 (y - ya)/ξ²``.
    """
    s0, s1 = 1.0 / (nu * nu), 1.0 / (xi * xi)
    rel0, rel1 = x - cx, y - cy
    if ellipsoidal_distance(x, y, cx, cy, nu, xi) <= r:
        n0, n1 = rel0 * s0, rel1 * s1
        size = hypot(n0, n1)
        if size > 0:
            return max_speed * (n0 / maximum(size, TINY)), max_speed * (n1 / maximum(size, TINY))
        return max_speed, 0.0
    d2 = rel0 * rel0 * s0 + rel1 * rel1 * s1
    R2, r2 = R * R, r * r
    dV = 0.0
    if r2 < d2 < R2:
        w = d2 - r2
        dV = 2.0 * (d2 - R2) * (R2 - r2) / w**3.0
    grad0 = 2.0 * dV * rel0 * s0
    grad1 = 2.0 * dV * rel1 * s1
    return scale_to(-gain_x * grad0, -gain_y * grad1, max_speed)


@kernel()
def map_push(points: Array, cx: float, cy: float, field: Array, gain_x: float, gain_y: float,
             max_speed: float, out: Array) -> None:
    """:func:`push` at every point of ``points (M, 2)`` into ``out (M, 2)``."""
    for i in range(points.shape[0]):
        out[i, 0], out[i, 1] = push(points[i, 0], points[i, 1], cx, cy, field[0], field[1], field[2],
                                    field[3], gain_x, gain_y, max_speed)


def avoidance_velocities(points: Array, center: tuple[float, float], field: ObstacleField,
                         gain: tuple[float, float], max_speed: float) -> Array:
    """:func:`push` at ``points (..., 2)`` from one field at ``center`` (m/s, ``(..., 2)``)."""
    rows = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    out = np.empty_like(rows)
    map_push(rows, float(center[0]), float(center[1]), field_rows([field])[0], float(gain[0]),
             float(gain[1]), float(max_speed), out)
    return out.reshape(np.shape(points))


@kernel(inline=True)
def fields(model: FieldModel, max_speed: float, poses: Array, centers: Array, push_out: Array,
           near: NDArray[np.bool_], crowd: Array) -> bool:
    """The avoidance stage of one episode: each robot's summed, capped push ``push_out (n, 2)`` from every
    field (centres ``(F, 2)``, NaN: not yet seen, ignored) and the robot-robot field, ``near (n,)``:
    inside the detection region of the target or of an obstacle, and ``crowd (n, 2)``: the sum of the unit
    vectors away from every robot closer than ``model.crowd``, each weighted by how far inside that distance
    it is (zero when none is). Returns whether any robot is near."""
    n = poses.shape[0]
    count = centers.shape[0]
    avoiding = False
    for i in range(n):
        x, y = poses[i, 0], poses[i, 1]
        t0, t1 = 0.0, 0.0
        c0, c1 = 0.0, 0.0
        for other in range(n):
            r0, r1 = x - poses[other, 0], y - poses[other, 1]
            distance = hypot(r0, r1)
            if other != i and distance < model.crowd:  # False for NaN
                weight = (model.crowd - distance) / (model.crowd * maximum(distance, 1e-9))
                c0, c1 = c0 + weight * r0, c1 + weight * r1
        crowd[i, 0], crowd[i, 1] = c0, c1
        near_i = False
        for j in range(count):
            cx, cy = centers[j, 0], centers[j, 1]
            R, r, nu, xi = model.fields[j, 0], model.fields[j, 1], model.fields[j, 2], model.fields[j, 3]
            rel0, rel1 = x - cx, y - cy
            d = ellipsoidal_distance(x, y, cx, cy, nu, xi)
            outside = (not (math.isfinite(cx) and math.isfinite(cy))
                       or (d >= R
                           and rel0 * rel0 * (1.0 / (nu * nu)) + rel1 * rel1 * (1.0 / (xi * xi)) >= R * R))
            if outside:
                continue
            p0, p1 = push(x, y, cx, cy, R, r, nu, xi, model.gain_x, model.gain_y, max_speed)
            t0 += p0
            t1 += p1
            near_i = near_i or d < R
        if model.has_robot_field:
            f = model.robot_field
            r0, r1 = 0.0, 0.0
            for other in range(n):
                ox, oy = poses[other, 0], poses[other, 1]
                p0, p1 = push(x, y, ox, oy, f[0], f[1], f[2], f[3], model.gain_x, model.gain_y, max_speed)
                if other == i:
                    p0, p1 = 0.0, 0.0
                r0 += p0
                r1 += p1
            t0 += r0
            t1 += r1
        push_out[i, 0], push_out[i, 1] = scale_to(t0, t1, max_speed)
        near[i] = near_i
        avoiding = avoiding or near_i
    return avoiding


@kernel(inline=True)
def stall(model: FieldModel, max_speed: float, dt: float, poses: Array, goal: Array, push_in: Array,
          near: NDArray[np.bool_], crowd: Array, trail: Array, index: int, world: Array,
          stalled: NDArray[np.bool_], escaping: Array, escape_time: Array, turning: Array) -> bool:
    """Stall detection and escape for one episode. A robot inside a detection region (``near``) whose
    position ``poses (n, 3)`` moved less than ``stall_fraction`` of what its top speed covers in the
    ``trail`` window (``trail (W, n, 2)``: the positions of the last W ticks, the oldest at ``index``; NaN
    until filled) while it is farther than ``stall_distance`` from its place ``goal (3n,)`` (the robot
    poses of the desired cluster state) is stalled.

    A robot crowded by others (``crowd (n, 2)``, from :func:`fields`) can be stalled too, and the
    robots that hold it push it like a field (``max_speed · crowd``): robots that block each other slide
    round each other.

    With ``escape``, a stalled robot slides round the field that holds it: its world velocity
    ``world (n, 3)`` loses any component against its push ``push_in (n, 2)`` (into the obstacle) and gains
    ``escape_speed · max_speed`` along the push turned by ±90°, toward the side of its place — or, when
    robots hold it more than the fields do, always by +90°: two robots that block each other then circle
    each other instead of sliding side by side. The side is chosen once, when the escape starts, and kept
    in ``escaping (n,)`` (+1 / −1; 0: not escaping) until the robot is no longer stalled and either out of
    every detection region or its way to its place no longer runs against the push — so the robot goes
    round the obstacle rather than turning back and forth; a robot that made less than half the ground of
    its escape speed over a whole stall window of escaping (``escape_time (n,)``, s, on this side) has no
    way round on that side (another region or robot closes it) and turns to the other.

    With ``escape``, a stalled robot also keeps one way of turning, ``turning (n,)`` (+1 counterclockwise,
    −1 clockwise, 0 either, for :func:`clusterspace.robots.heading_loop`): the way that swings the point
    ahead of its axle (which the safety filter steers) away from what holds it, chosen when the stall
    starts — turning the shorter way toward its place could swing that point into the obstacle or robot,
    where the filter stops it and the robot could neither turn nor drive. Stores the positions in the
    trail; writes ``stalled (n,)``; returns whether any robot is stalled."""
    window = trail.shape[0]
    any_stalled = False
    speed = model.escape_speed * max_speed
    for i in range(poses.shape[0]):
        g0, g1 = goal[3 * i] - poses[i, 0], goal[3 * i + 1] - poses[i, 1]
        ground = hypot(poses[i, 0] - trail[index, i, 0], poses[i, 1] - trail[index, i, 1])  # NaN: not yet
        crowded = crowd[i, 0] != 0.0 or crowd[i, 1] != 0.0
        stalled[i] = False
        if near[i] or crowded:  # goal is current only when some robot is near or crowded
            slow = ground < model.stall_fraction * max_speed * window * dt
            stalled[i] = slow and hypot(g0, g1) > model.stall_distance
        trail[index, i, 0], trail[index, i, 1] = poses[i, 0], poses[i, 1]
        any_stalled = any_stalled or stalled[i]
        if not model.escape:
            continue
        if not (near[i] or crowded):   # free: no escape, no kept way of turning
            escaping[i], escape_time[i], turning[i] = 0.0, 0.0, 0.0
            continue
        p0, p1 = push_in[i, 0] + max_speed * crowd[i, 0], push_in[i, 1] + max_speed * crowd[i, 1]
        length = hypot(p0, p1)
        if not stalled[i]:
            turning[i] = 0.0
        elif turning[i] == 0.0 and length > 0.0:   # the sweep of the point ahead: (-sin θ, cos θ) per +ω
            sweep = -math.sin(poses[i, 2]) * p0 + math.cos(poses[i, 2]) * p1
            turning[i] = 1.0 if sweep >= 0.0 else -1.0
        # Held only where the pushes do not cancel, and while the way to its place runs against the push.
        held = length > PUSHED * max_speed and p0 * g0 + p1 * g1 < 0.0
        # An escape goes on while the robot is stalled: at a region's edge, where the push fades, ending
        # and starting it tick by tick would turn the robot back and forth on the spot.
        keep = escaping[i] != 0.0 and stalled[i] and length > TINY
        if not (held or keep):
            escaping[i], escape_time[i] = 0.0, 0.0
        elif stalled[i] and escaping[i] == 0.0:
            along = -p1 * g0 + p0 * g1  # the push turned +90°, along the way to its place
            if hypot(crowd[i, 0], crowd[i, 1]) * max_speed > hypot(push_in[i, 0], push_in[i, 1]):
                along = 1.0   # held mostly by robots: all turn the same way, so two circle each other
            escaping[i], escape_time[i] = (1.0 if along >= 0.0 else -1.0), 0.0
        elif escape_time[i] >= window * dt and ground < 0.5 * speed * window * dt:
            escaping[i], escape_time[i] = -escaping[i], 0.0  # no way round on this side: the other side
        if escaping[i] != 0.0:
            escape_time[i] += dt
            # Slide round the obstacle: no velocity into it, and the escape speed along its boundary.
            n0, n1 = p0 / length, p1 / length
            inward = minimum(world[i, 0] * n0 + world[i, 1] * n1, 0.0)
            side = escaping[i]
            world[i, 0] += -inward * n0 - speed * side * n1
            world[i, 1] += -inward * n1 + speed * side * n0
    return any_stalled
