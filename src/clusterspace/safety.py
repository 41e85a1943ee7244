"""The safety filter: the smallest change to every robot's command that keeps bodies apart and robots out of
avoidance regions, for all robots jointly, every tick.

The potential field of :mod:`clusterspace.avoidance` shapes the paths; this filter is the guarantee. After the
cluster controller has formed each robot's body command ``(v, v_lateral, ω)`` (within its speed and turn
limits), :func:`filter_commands` solves, for one episode,

    minimise  Σ_i ‖ṗ_i − ṗ_i,nominal‖²   subject to every barrier constraint and every robot's limits,

where ``p_i`` is the point the filter steers: a differential-drive robot's point ``offset`` ahead of its axle
(``ṗ = v h + offset·ω h⊥``, one-to-one with ``(v, ω)``: the unicycle's near-identity map), a holonomic
robot's centre (``ṗ`` its world velocity). In the body frame every robot limit is a bound on the decision
variables ``z_i`` (differential drive ``(v, offset·ω)``, holonomic ``(v_forward, v_lateral)``): speed and
turn rate, and the acceleration limits around the velocity the robot is expected to have now (the robots'
own limit model, :func:`clusterspace.robots.limit_commands`, applied to the commands sent), so the solution
is a velocity the robot reaches within the tick.

**Barrier constraints** (:func:`barrier_bound`). For a robot and another body — another robot (its own
point), an obstacle's or the target's avoidance region (moving with its estimated velocity) — with ``δ`` the
distance left before contact (m) and ``s`` the speed at which it closes (m/s), the safe set is
``H = sqrt(2 κ a δ) − s ≥ 0``: the pair can still stop, braking at the fraction κ (``deceleration``) of the
deceleration ``a`` the robots have (``max_acceleration``; for a differential-drive robot at most what its
steered point gets from the angular-acceleration limit, ``offset · max_angular_acceleration``, whatever its
heading; two robots brake together, an obstacle does not). Each tick asks ``H(k+1) ≥ (1 − λ) H(k)``
(discrete-time barrier, ``λ = rate·dt``), with the distance at
the next tick bounded by the closing speed now and the robots' acceleration. That is one linear
constraint on the closing speed at the next tick, ``s' ≤ s*``. Contact distances: two robot bodies
``2·radius`` apart (plus twice the offset of the steered points, plus ``margin``); a robot *centre* and the
boundary of an avoidance region r, as in the paper (plus the offset and ``margin``). ``margin`` covers the
error of the estimated positions; elliptical fields use their first-order distance to the boundary.

**Solver**: :func:`clusterspace.qp.solve`, exact. When the constraints are infeasible, no command within the
robots' limits is safe: the tick is ``unsafe`` (:data:`clusterspace.status.UNSAFE`) and the filter returns
the command that violates the barrier constraints least (:func:`_soften`: each barrier row gets a slack
variable, and the same solver finds the command with the least sum of squared violations, a violation of
:data:`~clusterspace.qp.SOFTNESS` m/s weighing as much as 1 m/s of change to the commands, within the
robots' limits, which a command always meets), so the constraints that cannot all hold are broken and the
others (nearly) not; never a halt that would leave the robots stuck. A command that already satisfies
every barrier constraint (as the robot will execute it) is returned unchanged. Nothing here allocates,
and nothing returns NaN: coincident robots and a robot on an obstacle's centre get a fixed direction.

See ``docs/safety.md`` for the guarantee, its assumptions and the study that measures it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.avoidance import ellipsoidal_distance
from clusterspace.parameters import MAX_GAIN, MAX_LENGTH, MIN_POSITIVE, flag, number, validate
from clusterspace.qp import TOLERANCE, Scratch, scratch, solve, support, violation
from clusterspace.robots import Limits, limit_commands
from clusterspace.scalars import clip, copy2, hypot, maximum, minimum

__all__ = ["FILTERED", "INFEASIBLE", "NOMINAL", "SafetyModel", "SafetyParams", "Workspace", "barrier_bound",
           "barrier_count", "command_change", "contact", "crowding", "filter_commands", "row_count",
           "safety_model", "workspace"]

Array = NDArray[np.float64]

#: What :func:`filter_commands` did: the nominal command was safe / it was changed / no safe one existed.
NOMINAL, FILTERED, INFEASIBLE = 0, 1, 2
#: How far beyond contact (m) a robot counts as held by another for the stall detector.
CROWD = 0.15
#: cos(π/8): an octagon inscribed in a circle (a holonomic robot's speed and acceleration limits).
OCTAGON = math.cos(math.pi / 8.0)


@dataclasses.dataclass(frozen=True)
class SafetyParams:
    """The safety filter of a mission."""

    enabled: bool = flag(True, "run the safety filter on every command (robots keep out of the avoidance "
                         "regions of obstacles and the target and, with `robots`, out of each other)")
    robots: bool = flag(True, "keep the robots' bodies (`robots.radius`) apart")
    margin: float = number(0.1, "m", "extra clearance on every constraint, for the error of the estimated "
                           "positions", sign="non-negative", high=MAX_LENGTH)
    offset: float = number(0.1, "m", "differential drive: the filter steers the point this far ahead of the "
                           "axle, whose velocity (v, ω) sets one-to-one", sign="positive", low=MIN_POSITIVE,
                           high=MAX_LENGTH)
    rate: float = number(2.0, "1/s", "how fast the barrier lets a pair's stopping margin be used up "
                         "(at most one control period's worth per tick)", sign="positive", low=MIN_POSITIVE,
                         high=MAX_GAIN)
    deceleration: float = number(0.5, "", "the fraction of the robots' acceleration limit the barrier counts "
                                 "on for braking; the rest is slack for the discrete time steps",
                                 sign="positive", low=MIN_POSITIVE, below=1.0,
                                 why="a fraction: below 1 leaves the slack the discrete time steps need")

    def __post_init__(self) -> None:
        validate(self)


class SafetyModel(NamedTuple):
    """The kernels' view of :class:`SafetyParams` and the robots' bodies."""

    enabled: bool
    robots: bool
    contact: float       # m, the distance kept between two robots' steered points (:func:`contact`)
    margin: float        # m
    offset: float        # m, the steered point ahead of the axle (0: holonomic, the centre)
    decay: float         # λ = min(1, rate·dt), per tick
    deceleration: float  # κ
    braking: float       # m/s², a robot's linear deceleration (holonomic: along any line)
    turning: float       # m/s², differential drive: the acceleration of its steered point across its heading


def safety_model(params: SafetyParams, radius: float, limits: Limits, dt: float) -> SafetyModel:
    """The kernels' model of ``params`` for robots of body ``radius`` (m) and ``limits``, at period ``dt``."""
    braking = limits.max_acceleration * (OCTAGON if limits.holonomic else 1.0)
    offset = 0.0 if limits.holonomic else params.offset
    return SafetyModel(params.enabled, params.robots, contact(params, radius, limits.holonomic),
                       params.margin,
                       offset, min(1.0, params.rate * dt),
                       params.deceleration, braking, offset * limits.max_angular_acceleration)


def contact(params: SafetyParams, radius: float, holonomic: bool) -> float:
    """The distance (m) between two robots' steered points that the filter keeps: their bodies, twice the
    offset and the margin."""
    return 2.0 * (radius + (0.0 if holonomic else params.offset)) + params.margin


def crowding(params: SafetyParams, radius: float, holonomic: bool) -> float:
    """The distance (m) between two robots' centres within which the stall detector counts each as held by
    the other (:func:`clusterspace.avoidance.stall`): :data:`CROWD` beyond :func:`contact`; 0 (never)
    without robot-robot safety."""
    return contact(params, radius, holonomic) + CROWD if params.enabled and params.robots else 0.0


def barrier_count(n: int, fields: int, robots: bool) -> int:
    """The most barrier constraints of one episode: robot pairs and robots × fields."""
    return (n * (n - 1) // 2 if robots else 0) + n * fields


def row_count(n: int, fields: int, robots: bool, holonomic: bool) -> int:
    """The most constraints of one episode: the barrier rows (:func:`barrier_count`) and each robot's limit
    rows."""
    return barrier_count(n, fields, robots) + n * (8 if holonomic else 4)


class Workspace(NamedTuple):
    """The filter's scratch, per slot (leading axis S: one slot per thread that filters an episode at a time,
    each tick's filter starting afresh); m = :func:`row_count`, nc = 2n the commands' variables."""

    rows: Array          # (S, m, nc) constraint normals: rows · z ≥ lower
    lower: Array         # (S, m)
    nominal: Array       # (S, nc) the nominal command as z
    reached: Array       # (S, nc) the velocity it reaches within the robots' limits, as z
    reach: Array         # (S, n, 3) the velocity each robot reaches under the nominal command
    points: Array        # (S, n, 6) each robot's steered point, heading and point velocity (:func:`_points`)
    qp: Scratch          # the solver's; its solution qp.z (S, nv), nv = nc + a slack variable per barrier row


def workspace(slots: int, n: int, rows: int, barriers: int) -> Workspace:
    """Scratch for ``slots`` filters at a time (:class:`Workspace`) of ``n`` robots and at most ``rows``
    constraints, of which at most ``barriers`` barrier rows (:func:`row_count`, :func:`barrier_count`)."""
    nc = 2 * n
    return Workspace(rows=np.zeros((slots, rows, nc)), lower=np.zeros((slots, rows)),
                     nominal=np.zeros((slots, nc)), reached=np.zeros((slots, nc)),
                     reach=np.zeros((slots, n, 3)), points=np.zeros((slots, n, 6)),
                     qp=scratch(slots, rows, nc, nc + barriers))


# -- the barrier ------------------------------------------------------------------------------------

@kernel()
def barrier_bound(gap: float, closing: float, braking: float, model: SafetyModel, dt: float) -> float:
    """``s*``: the largest closing speed (m/s) at the next tick of a pair ``gap`` m from contact, closing at
    ``closing`` m/s now, that can brake at ``braking`` m/s² together (see the module doc).

    Outside contact, ``H = sqrt(2κa·gap) − s`` may decay at most by the factor ``1 − λ`` over the tick:
    ``sqrt(2κa·gap') − s* = (1 − λ) H``, with ``gap'`` the gap at the next tick in the worst case — the
    closing speed moving from s to s* evenly over the tick when it falls (``gap' = gap − dt (s + s*)/2``),
    at once when it rises (``gap' = gap − dt s*``). Each case is a quadratic in ``y = s* + (1 − λ) H``.
    At or inside contact, the pair must open at ``rate·|gap|`` at least, or close no faster than it
    does now, decayed."""
    if gap < 0.0:
        return minimum((1.0 - model.decay) * closing, model.decay * gap / dt)
    k = 2.0 * model.deceleration * braking
    c = (1.0 - model.decay) * (math.sqrt(k * gap) - closing)
    half = 0.5 * k * dt
    falling = gap - 0.5 * dt * closing + 0.5 * dt * c   # k·this = y² + (k dt/2)·y
    if falling <= 0.0:
        return -c
    bound = 0.5 * (-half + math.sqrt(half * half + 4.0 * k * falling)) - c
    if bound <= closing:
        return bound
    rising = gap + dt * c                                # k·this = y² + k dt·y
    return 0.5 * (-k * dt + math.sqrt(k * k * dt * dt + 4.0 * k * maximum(rising, 0.0))) - c


@kernel()
def _frame(poses: Array, velocity: Array, i: int, offset: float, dt: float
           ) -> tuple[float, float, float, float]:
    """The steered point of robot ``i`` now and its heading at the end of the tick,
    ``(px, py, cos θ', sin θ')``
    with ``θ' = θ + ω dt`` (ω the yaw rate it is expected to have: the velocity of the steered point turns
    with the robot, and the constraint is on that velocity at the next tick)."""
    theta = poses[i, 2]
    ahead = theta + velocity[i, 2] * dt
    return (poses[i, 0] + offset * math.cos(theta), poses[i, 1] + offset * math.sin(theta), math.cos(ahead),
            math.sin(ahead))


@kernel()
def _points(poses: Array, velocity: Array, offset: float, holonomic: bool, dt: float, points: Array) -> None:
    """Every robot's :func:`_frame` and the world velocity of its steered point (its velocity now as
    decision variables, turned with the heading at the end of the tick):
    ``points[i] = (px, py, cos θ', sin θ', ṗx, ṗy)``, once per tick for all the rows it enters."""
    for i in range(poses.shape[0]):
        x, y, c, s = _frame(poses, velocity, i, offset, dt)
        z0 = velocity[i, 0]
        z1 = velocity[i, 1] if holonomic else offset * velocity[i, 2]
        points[i, 0], points[i, 1], points[i, 2], points[i, 3] = x, y, c, s
        points[i, 4], points[i, 5] = z0 * c - z1 * s, z0 * s + z1 * c


@kernel()
def _point(points: Array, i: int) -> tuple[float, float, float, float, float, float]:
    """Robot ``i``'s entry of :func:`_points`."""
    return points[i, 0], points[i, 1], points[i, 2], points[i, 3], points[i, 4], points[i, 5]


@kernel()
def _to_z(body: Array, z: Array, offset: float, holonomic: bool) -> None:
    """Body commands ``(n, 3)`` as decision variables ``z (2n,)``."""
    for i in range(body.shape[0]):
        z[2 * i] = body[i, 0]
        z[2 * i + 1] = body[i, 1] if holonomic else offset * body[i, 2]


@kernel()
def command_change(before: Array, after: Array, offset: float, holonomic: bool) -> float:
    """How much the filter changed the body commands ``before (n, 3)`` into ``after (n, 3)``: the largest,
    over the robots, change of the velocity of the point the filter steers (m/s; its decision variables,
    :func:`_to_z`: ``(v, offset·ω)`` for differential drive, ``(v_forward, v_lateral)`` holonomic)."""
    largest = 0.0
    for i in range(before.shape[0]):
        d0 = after[i, 0] - before[i, 0]
        d1 = after[i, 1] - before[i, 1] if holonomic else offset * (after[i, 2] - before[i, 2])
        largest = max(largest, math.sqrt(d0 * d0 + d1 * d1))
    return largest


@kernel()
def _set_row(rows: Array, m: int, i: int, n0: float, n1: float, c: float, s: float, sign: float) -> None:
    """Add ``sign · n·ṗ_i`` of robot ``i`` (heading ``(c, s)``) to row ``m``."""
    rows[m, 2 * i] += sign * (n0 * c + n1 * s)
    rows[m, 2 * i + 1] += sign * (-n0 * s + n1 * c)


@kernel()
def _clear_row(rows: Array, m: int) -> None:
    for j in range(rows.shape[1]):
        rows[m, j] = 0.0


@kernel()
def _braking(model: SafetyModel, holonomic: bool) -> float:
    """The deceleration (m/s²) a robot can count on along any line: its linear deceleration (differential
    drive: also that of its steered point across its heading, ``offset · α``, whichever is smaller — the
    heading turns while it brakes). The same bounds the closing speed's change over a tick."""
    if holonomic:
        return model.braking
    return minimum(model.braking, model.turning)


@kernel()
def _speed_bound(offset: float, limits: Limits) -> float:
    """The fastest a robot's steered point moves (m/s)."""
    if limits.holonomic:
        return limits.max_speed
    return hypot(limits.max_speed, offset * limits.max_turn_rate)


@kernel()
def barrier_rows(model: SafetyModel, limits: Limits, dt: float, poses: Array, velocity: Array,
                 centers: Array, center_velocity: Array, fields: Array, rows: Array, lower: Array,
                 points: Array) -> int:
    """The barrier constraints of one episode that can bind this tick, as rows ``rows[:m] · z ≥ lower[:m]``;
    returns m. ``poses (n, 3)`` are the estimated poses (NaN: unknown, no constraint), ``velocity (n, 3)``
    the body velocities the robots are expected to have now, ``centers (F, 2)``, ``center_velocity (F, 2)``
    and ``fields (F, 4)`` the avoidance regions (NaN centre: not seen yet). ``points (n, 6)`` is scratch
    (:func:`_points`)."""
    n = poses.shape[0]
    offset = model.offset
    _points(poses, velocity, offset, limits.holonomic, dt, points)
    fastest = _speed_bound(offset, limits)
    # The most a robot's steered point can speed up along any line in a tick (m/s per s), for leaving out
    # the rows that cannot bind.
    reach = model.braking + model.turning
    m = 0
    if model.robots:
        contact = model.contact
        for i in range(n):
            xi, yi, ci, si, vi0, vi1 = _point(points, i)
            if not (math.isfinite(xi) and math.isfinite(yi)):
                continue
            for j in range(i + 1, n):
                xj, yj, cj, sj, vj0, vj1 = _point(points, j)
                if not (math.isfinite(xj) and math.isfinite(yj)):
                    continue
                r0, r1 = xi - xj, yi - yj
                distance = hypot(r0, r1)
                if distance > 1e-9:
                    n0, n1 = r0 / distance, r1 / distance
                else:  # coincident: a fixed direction, never NaN
                    n0, n1 = 1.0, 0.0
                closing = -(n0 * (vi0 - vj0) + n1 * (vi1 - vj1))
                braking = 2.0 * _braking(model, limits.holonomic)
                bound = barrier_bound(distance - contact, closing, braking, model, dt)
                if bound >= minimum(2.0 * fastest, closing + 2.0 * reach * dt):  # cannot bind this tick
                    continue
                _clear_row(rows, m)
                _set_row(rows, m, i, n0, n1, ci, si, 1.0)
                _set_row(rows, m, j, n0, n1, cj, sj, -1.0)
                lower[m] = -bound
                m += 1
    for f in range(centers.shape[0]):
        cx, cy = centers[f, 0], centers[f, 1]
        if not (math.isfinite(cx) and math.isfinite(cy)):
            continue
        wx, wy = center_velocity[f, 0], center_velocity[f, 1]
        r, nu, xi_ = fields[f, 1], fields[f, 2], fields[f, 3]
        widen = (offset + model.margin) / minimum(nu, xi_)
        for i in range(n):
            x, y, c, s, v0, v1 = _point(points, i)
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            rel0, rel1 = x - cx, y - cy
            d = ellipsoidal_distance(x, y, cx, cy, nu, xi_)
            g0, g1 = rel0 / (nu * nu), rel1 / (xi_ * xi_)       # d·∇d
            size = hypot(g0, g1)
            if d > 1e-12 and size > 1e-300:
                n0, n1 = g0 / size, g1 / size
                gap = (d - r - widen) * d / size                 # (d − r')/|∇d|
            else:  # on the centre: a fixed direction
                n0, n1 = 1.0, 0.0
                gap = -(r + widen) * minimum(nu, xi_)
            closing = -(n0 * (v0 - wx) + n1 * (v1 - wy))
            braking = _braking(model, limits.holonomic)
            bound = barrier_bound(gap, closing, braking, model, dt)
            if bound >= minimum(fastest + hypot(wx, wy), closing + reach * dt):  # cannot bind this tick
                continue
            _clear_row(rows, m)
            _set_row(rows, m, i, n0, n1, c, s, 1.0)
            lower[m] = n0 * wx + n1 * wy - bound
            m += 1
    return m


@kernel()
def _limit_row(rows: Array, lower: Array, m: int, i: int, d0: float, d1: float, lo: float, hi: float) -> int:
    """``lo ≤ d·z_i ≤ hi`` as two rows from row ``m``; returns the next free row."""
    _clear_row(rows, m)
    rows[m, 2 * i], rows[m, 2 * i + 1] = d0, d1
    lower[m] = lo
    _clear_row(rows, m + 1)
    rows[m + 1, 2 * i], rows[m + 1, 2 * i + 1] = -d0, -d1
    lower[m + 1] = -hi
    return m + 2


@kernel()
def limit_rows(model: SafetyModel, limits: Limits, dt: float, velocity: Array, rows: Array, lower: Array,
               m: int) -> int:
    """The speed, turn-rate and acceleration limits around its velocity now ``velocity (n, 3)`` of each robot
    that the barrier rows ``rows[:m]`` involve (the others keep their nominal commands), as rows from ``m``;
    returns the count. Differential drive: exact bounds on v and offset·ω (v ≥ 0 without
    ``allow_reverse``). Holonomic: inscribed octagons of the speed and acceleration circles (never tighter
    than braking from the velocity now, so braking is always feasible)."""
    step, turn = limits.max_acceleration * dt, limits.max_angular_acceleration * dt
    first = m
    for i in range(velocity.shape[0]):
        involved = False
        for k in range(first):
            involved = involved or rows[k, 2 * i] != 0.0 or rows[k, 2 * i + 1] != 0.0
        if not involved:
            continue
        v0, v1, w = velocity[i, 0], velocity[i, 1], velocity[i, 2]
        if limits.holonomic:
            reach = OCTAGON * step
            speed = hypot(v0, v1)
            # A velocity outside the speed octagon keeps only what braking needs: the braking point
            # v·(1 − reach/|v|) stays feasible, and no command beyond the speed circle is (whenever
            # braking ends inside the octagon), so the robot reaches exactly what the filter commands.
            shrink = maximum(1.0 - reach / speed, 0.0) if speed > 0.0 else 0.0
            for k in range(4):
                d0, d1 = math.cos(k * math.pi / 4.0), math.sin(k * math.pi / 4.0)
                along = d0 * v0 + d1 * v1
                top = maximum(OCTAGON * limits.max_speed, abs(along) * shrink)
                m = _limit_row(rows, lower, m, i, d0, d1, maximum(-top, along - reach),
                               minimum(top, along + reach))
        else:
            slowest = -limits.max_speed if limits.allow_reverse else minimum(0.0, v0)
            m = _limit_row(rows, lower, m, i, 1.0, 0.0, maximum(slowest, v0 - step),
                           minimum(limits.max_speed, v0 + step))
            o = model.offset
            m = _limit_row(rows, lower, m, i, 0.0, 1.0, o * maximum(-limits.max_turn_rate, w - turn),
                           o * minimum(limits.max_turn_rate, w + turn))
    return m


@kernel()
def _brake(velocity: Array, body: Array, limits: Limits, dt: float) -> None:
    """``body (n, 3)``: every robot's velocity ``velocity (n, 3)`` brought toward zero as fast as its limits
    allow within the tick (a holonomic robot's linear step by the inscribed octagon's reach, as in
    :func:`limit_rows`)."""
    step = limits.max_acceleration * dt * (OCTAGON if limits.holonomic else 1.0)
    turn = limits.max_angular_acceleration * dt
    for i in range(velocity.shape[0]):
        v0, v1 = velocity[i, 0], velocity[i, 1]
        size = hypot(v0, v1)
        keep = maximum(size - step, 0.0) / size if size > 0.0 else 0.0
        body[i, 0], body[i, 1] = keep * v0, keep * v1
        body[i, 2] = velocity[i, 2] - clip(velocity[i, 2], -turn, turn)


@kernel()
def _soften(rows: Array, lower: Array, m: int, total: int, nominal: Array, qp: Scratch, slot: int) -> bool:
    """No command meets every constraint: give each barrier row ``k < m`` a slack variable ``σ_k``
    (``qp.z[slot][2n + k]``, nominal 0; implicit in the solver, not a column of ``rows``) that relaxes it by
    ``SOFTNESS · σ_k`` m/s (:data:`~clusterspace.qp.SOFTNESS`), and solve: the command nearest the nominal
    one with the least sum of squared barrier violations, each m/s of violation weighing as much as
    ``1 / SOFTNESS`` m/s of change to the commands (the robots' limits stay hard, and a command within them
    exists, so this has a solution). The violation goes to the rows that cannot all hold; a row that could
    hold gives way by about ``SOFTNESS²`` of the change keeping it would cost (10⁻⁶: a robot away from the
    conflict gets the command it would get alone, to the micrometre per second). Returns whether
    ``qp.z[slot]`` holds it."""
    support(rows, 0, m, qp.columns[slot], qp.width[slot], qp.norm[slot], qp.robots[slot], m)  # the norms
    return solve(rows, lower, total, nominal, qp, slot, total, m)


# -- the stage --------------------------------------------------------------------------------------

@kernel(inline=True)
def filter_commands(model: SafetyModel, limits: Limits, dt: float, poses: Array, velocity: Array,
                    body: Array, centers: Array, center_velocity: Array, fields: Array, ws: Workspace,
                    slot: int) -> int:
    """The safety filter of one episode, in the scratch ``slot`` of ``ws``: ``body (n, 3)``, the nominal body
    commands, is replaced in place by safe ones (see the module doc); ``velocity (n, 3)`` is the velocity the
    robots are expected to have now. A robot that only its own limits move (its solution is what its nominal
    command reaches anyway) keeps its command. Returns :data:`NOMINAL`, :data:`FILTERED` or
    :data:`INFEASIBLE` (the least unsafe command, or braking)."""
    if not model.enabled:
        return NOMINAL
    rows, lower, z, reach = ws.rows[slot], ws.lower[slot], ws.qp.z[slot], ws.reach[slot]
    m = barrier_rows(model, limits, dt, poses, velocity, centers, center_velocity, fields, rows, lower,
                     ws.points[slot])
    if m == 0:
        return NOMINAL
    copy2(reach, velocity)  # what the robots reach this tick under the nominal command
    limit_commands(body, reach, limits, dt)
    _to_z(reach, z, model.offset, limits.holonomic)
    qp = ws.qp
    columns, width = qp.columns[slot], qp.width[slot]
    support(rows, 0, m, columns, width, qp.norm[slot], qp.robots[slot], 0)
    safe = True
    for k in range(m):
        safe = safe and violation(rows, lower, k, z, columns, width, 0) <= TOLERANCE * (1.0 + abs(lower[k]))
    if safe:
        return NOMINAL
    reached, nominal = ws.reached[slot], ws.nominal[slot]
    for c in range(2 * body.shape[0]):
        reached[c] = z[c]
    _to_z(body, nominal, model.offset, limits.holonomic)
    total = limit_rows(model, limits, dt, velocity, rows, lower, m)
    outcome = FILTERED
    if not solve(rows, lower, total, nominal, qp, slot, m, 0):
        outcome = INFEASIBLE
        if not _soften(rows, lower, m, total, nominal, qp, slot):
            _brake(velocity, body, limits, dt)
            return INFEASIBLE
    for i in range(body.shape[0]):
        if (abs(z[2 * i] - reached[2 * i]) <= TOLERANCE
                and abs(z[2 * i + 1] - reached[2 * i + 1]) <= TOLERANCE):
            continue  # no safety row moved it (only its own limits): it keeps its command, which reaches z
        body[i, 0] = z[2 * i]
        if limits.holonomic:
            body[i, 1] = z[2 * i + 1]
        else:
            body[i, 2] = z[2 * i + 1] / model.offset
    return outcome
