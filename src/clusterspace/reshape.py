"""Cluster-level reshaping: the formation turns and scales to pass what it cannot pass as it is.

The potential field (eqs. 27-30) and the safety filter act robot by robot. When an obstacle (or the
target) lies where a robot's *place* in the formation will be — an obstacle 1 m beside an escort's path,
with the robot's place 1.15 m from the target on that side — no push and no filter makes room: the robot
is held beside the obstacle while its place moves on, and the escort can be lost. The cluster can do
better at its own level: turn the formation (θc) so that the obstacle passes between two robots, and scale
its lengths (shrink it to pass beside, or widen it to let the obstacle through its middle).

Every ``period`` the stage predicts the robots' places — the desired state moving at its (low-passed)
rate, each body at its *course*: the filter's velocity where it knows the body moves, zero where it does
not, and the escorted target with the formation — and checks them against each body's contact distance
(its avoidance region r, the safety filter's offset and margin, and ``clearance``):

1. the formation as it is: while its places stay clear for ``lookahead`` s, there is no reshape;
2. otherwise a grid of turns (±90° in steps of 15°) and scales (``smallest`` ... ``largest``), each
   followed from the present turn and scale at ``turn_rate`` and ``scale_rate`` (checked every
   :attr:`ReshapeSearch.tick` s) and then until every body has passed the whole formation (checked every
   :attr:`~ReshapeSearch.step` m of its relative motion). Among the candidates whose places stay clear
   (within :attr:`~ReshapeSearch.clear`), the cheapest: :attr:`~ReshapeSearch.soft` per m² of mean depth
   inside detection regions R (where the field would push), :attr:`~ReshapeSearch.turn_weight` per rad² of
   turn, :attr:`~ReshapeSearch.scale_weight` per (ln scale)², :attr:`~ReshapeSearch.switch` for a change
   from the last choice. The last choice is kept while it stays nearly clear
   (:attr:`~ReshapeSearch.keep`): the estimates' noise,
   extrapolated over a minute-long passage, moves the places by centimetres from one search to the next.
   When no candidate is clear, the formation stays as it is (or returns, if that is less in the way): a
   reshape is only made when it clears the way.

Scales at which two places come closer than the filter's robot contact plus ``clearance`` are out. The
applied turn and scale move toward the choice at their rates; the PID tracks the *reference* — the desired
state with θc turned and every length shape variable scaled — with the rates of the change as
feed-forward. Once the applied turn is 0 and the scale 1 the reference is the desired state itself, bit for
bit. The desired state the metrics compare with stays the mission's: a reshape counts as deformation, and
``reshaped_time`` says how long the formation was reshaped. A pilot's owned variables are not reshaped.

Without obstacles the stage is off (the escorted target moves with the formation: nothing to pass), so
obstacle-free missions run exactly as without it. The prediction takes the places as turning rigidly
about the cluster frame's origin (xc, yc), in the direction
:meth:`~clusterspace.clusters.ClusterDefinition.turn_direction` measures on the definition, and as scaling
with the length variables (true of every built-in cluster; tests check it); the safety filter, not this
stage, is the guarantee.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.avoidance import ellipsoidal_distance
from clusterspace.parameters import MAX_GAIN, MAX_LENGTH, MIN_POSITIVE, flag, number, validate
from clusterspace.scalars import hypot

if TYPE_CHECKING:
    from clusterspace.clusters import ClusterDefinition

__all__ = ["ReshapeModel", "ReshapeParams", "due", "reference", "reshape_model"]

Array = NDArray[np.float64]
Bools = NDArray[np.bool_]

@dataclasses.dataclass(frozen=True)
class ReshapeSearch:
    """How the reshape stage searches and scores its candidates: its design, not a mission's setting (a
    mission file sets :class:`ReshapeParams`); :func:`reshape_model` takes it, tests and studies may vary
    it."""

    turns: int = 12          # turns tried, evenly over half a circle either way (12: steps of 15°)
    scales: int = 3          # scales tried below 1 and above 1 (each side), evenly to smallest / largest
    tick: float = 0.5        # s: the places are checked this often while the formation turns and scales ...
    step: float = 0.4        # m: ... then each time a body has moved this far relative to the formation,
    passage: float = 16.0    # m: until it has passed the whole formation or moved this far ...
    horizons: int = 40       # ... at most this many times each ...
    longest: float = 120.0   # s: ... and for no longer than this, once a reshape is chosen (or ended)
    clear: float = 1e-3      # m²: a candidate whose places come inside contact distances by less than this
    #                          in all (summed squares over robots, bodies and times) counts as clear
    smooth: float = 5.0      # s: the time constant of the rates the prediction extrapolates
    keep: float = 0.02       # m²: the last choice is kept while it stays within this (the estimates' noise,
    #                          extrapolated over the passage, moves the places by centimetres: no flicker)
    soft: float = 1.0        # cost per m² inside a detection region (see the module docstring) ...
    turn_weight: float = 0.1   # ... per rad² of turn ...
    scale_weight: float = 1.0  # ... per (ln scale)² ...
    switch: float = 0.2      # ... per rad² and (ln)² of change from the last choice


@dataclasses.dataclass(frozen=True)
class ReshapeParams:
    """Cluster-level reshaping of a mission (:mod:`clusterspace.reshape`)."""

    enabled: bool = flag(True, "turn the formation (θc) and scale its lengths when a robot's place would "
                         "come within an obstacle's or the target's avoidance region within `lookahead`; "
                         "back to the mission's shape once clear")
    lookahead: float = number(12.0, "s", "a reshape starts when a place would meet a body's region within "
                              "this time (the bodies and the formation at their present velocities)",
                              sign="positive", low=MIN_POSITIVE, high=120.0,
                              why="beyond two minutes a constant-velocity prediction means nothing")
    period: float = number(0.5, "s", "how often the turn and scale are chosen again (at least every tick)",
                           sign="positive", low=MIN_POSITIVE, high=60.0,
                           why="a choice older than a minute is no choice")
    clearance: float = number(0.15, "m", "the room a place keeps beyond the safety filter's contact distance",
                              sign="non-negative", high=MAX_LENGTH)
    smallest: float = number(0.6, "", "the smallest scale of the formation's lengths", sign="positive",
                             low=0.1, high=1.0, why="a fraction of the mission's formation: at most 1, "
                                                    "and below 0.1 its robots are on top of each other")
    largest: float = number(2.5, "", "the largest scale of the formation's lengths", sign="positive",
                            low=1.0, high=10.0, why="at least the mission's formation, and 10 times "
                                                    "wider is no longer that formation")
    turn_rate: float = number(0.3, "rad/s", "how fast the formation turns while it reshapes",
                              sign="positive", low=MIN_POSITIVE, high=MAX_GAIN)
    scale_rate: float = number(0.1, "1/s", "how fast its scale changes while it reshapes",
                               sign="positive", low=MIN_POSITIVE, high=MAX_GAIN)

    def __post_init__(self) -> None:
        validate(self)


class ReshapeModel(NamedTuple):
    """The kernels' view of :class:`ReshapeParams` for one mission's cluster."""

    enabled: bool
    follows: int          # the body that moves with the formation (the escorted target's field; -1: none)
    direction: float      # how the places turn as θc grows (ClusterDefinition.turn_direction)
    turn: int             # the index of θc among the cluster variables (-1: the cluster cannot turn)
    lengths: Bools        # (3n,) the length shape variables (scaled)
    contact: Array        # (F,) m, how near a place may come to each field's centre
    detection: Array      # (F,) m, each field's R
    robot_contact: float  # m, how near two places may come
    lookahead: float      # s
    turns: Array          # (K,) rad, candidate turns
    scales: Array         # (S,) candidate scales
    largest: float        # the largest of them
    turn_rate: float      # rad/s
    scale_rate: float     # 1/s
    turn_step: float      # rad per tick
    scale_step: float     # per tick
    period: int           # ticks between searches
    tick: float           # s ... (the fields of ReshapeSearch)
    step: float           # m
    passage: float        # m
    horizons: int
    longest: float        # s
    clear: float          # m²
    smooth: float         # s
    keep: float           # m²
    soft: float
    turn_weight: float
    scale_weight: float
    switch: float


def reshape_model(params: ReshapeParams, definition: ClusterDefinition, poses: Array, fields: Array,
                  target_field: bool, robot_contact: float, offset: float, margin: float,
                  dt: float, search: ReshapeSearch = ReshapeSearch()) -> ReshapeModel:
    """The model of ``params`` for a cluster ``definition`` (its turn direction taken at the robot
    ``poses (3n,)``) among ``fields (F, 4)`` (rows R, r, ν, ξ; the first the target's when
    ``target_field``), with the safety filter's robot contact, steered-point ``offset`` and ``margin``
    (m), at control period ``dt`` (s), searching as ``search`` says."""
    variables, units, shape_variables = definition.variables, definition.units, definition.shape_variables
    direction = definition.turn_direction(definition.raw_forward(np.asarray(poses, dtype=np.float64)))
    turn = 2 if direction != 0.0 else -1
    lengths = np.array([v in shape_variables and u == "m" for v, u in zip(variables, units, strict=True)])
    count = search.scales
    below = np.linspace(params.smallest, 1.0, count + 1)[:-1] if params.smallest < 1.0 else np.zeros(0)
    above = np.linspace(1.0, params.largest, count + 1)[1:] if params.largest > 1.0 else np.zeros(0)
    scales = np.concatenate([[1.0], below, above]) if lengths.any() else np.ones(1)
    turns = ((np.arange(search.turns + 1, dtype=np.float64) - search.turns // 2) * (math.pi / search.turns)
             if turn >= 0 else np.zeros(1))
    rows = np.asarray(fields, dtype=np.float64).reshape(-1, 4)
    return ReshapeModel(
        follows=0 if target_field else -1, direction=direction,
        # The escorted target moves with the formation: without obstacles there is nothing to pass.
        enabled=params.enabled and (turn >= 0 or bool(lengths.any())) and len(rows) > int(target_field),
        turn=turn,
        lengths=lengths,
        contact=rows[:, 1] + offset + margin + params.clearance, detection=rows[:, 0].copy(),
        robot_contact=robot_contact + params.clearance,
        lookahead=params.lookahead, turns=turns, scales=scales, largest=float(scales.max()),
        turn_rate=params.turn_rate, scale_rate=params.scale_rate, turn_step=params.turn_rate * dt,
        scale_step=params.scale_rate * dt,
        period=max(1, round(params.period / dt)), tick=search.tick, step=search.step, passage=search.passage,
        horizons=search.horizons, longest=search.longest, clear=search.clear, smooth=search.smooth,
        keep=search.keep, soft=search.soft, turn_weight=search.turn_weight, scale_weight=search.scale_weight,
        switch=search.switch)


@kernel(inline=True)
def _shortfall(model: ReshapeModel, places: Array, j: int, x0: float, y0: float, angle: float, size: float,
               fields: Array) -> tuple[float, float]:
    """How far the places ``places (n, 2)`` turned by ``angle`` and scaled by ``size`` about an origin at
    ``(x0, y0)`` seen from body ``j`` come inside its contact distance and its detection region (sums of
    squares, m²)."""
    c, s = math.cos(angle), math.sin(angle)
    hard, soft = 0.0, 0.0
    for i in range(places.shape[0]):
        d = ellipsoidal_distance(x0 + size * (c * places[i, 0] - s * places[i, 1]),
                                 y0 + size * (s * places[i, 0] + c * places[i, 1]), 0.0, 0.0, fields[j, 2],
                                 fields[j, 3])
        short = model.contact[j] - d
        if short > 0.0:
            hard += short * short
        inside = model.detection[j] - d
        if inside > 0.0:
            soft += inside * inside
    return hard, soft


@kernel(inline=True)
def _cost(model: ReshapeModel, places: Array, radius: float, ahead: float, ox: float, oy: float, vx: float,
          vy: float, spin: float, centers: Array, velocity: Array, fields: Array, applied: Array, turn: float,
          scale: float) -> tuple[float, float]:
    """The costs of the places ``places (n, 2)`` (relative to the origin ``(ox, oy)``, which moves at
    ``(vx, vy)`` and turns at ``spin``) on their way from the turn and scale ``applied (2,)`` now to
    ``turn`` and ``scale`` (at the stage's rates; checked every ``model.tick`` s) and then until each body at
    ``centers (F, 2)``, moving at ``velocity (F, 2)`` (NaN: not seen), has passed the formation
    (``radius``: its largest extent, m; checked every ``model.step`` m of the body's relative motion) — for
    no longer than ``ahead`` s. Returns the hard cost (summed squares of the shortfalls inside the contact
    distances, m²) and the soft one (mean squared depth inside the detection regions, m²)."""
    hard, soft = 0.0, 0.0
    turning, scaling = wrap(turn - applied[0]), scale - applied[1]
    reach = min(ahead, max(abs(turning) / model.turn_rate, abs(scaling) / model.scale_rate))
    moves = min(model.horizons, math.ceil(reach / model.tick))
    for j in range(centers.shape[0]):
        cx, cy = centers[j, 0], centers[j, 1]
        if not (math.isfinite(cx) and math.isfinite(cy)):
            continue
        wx, wy = (vx, vy) if j == model.follows else (velocity[j, 0], velocity[j, 1])
        relative = hypot(wx - vx, wy - vy)
        span = min(model.passage, hypot(cx - ox, cy - oy) + radius + model.contact[j])
        longest = min(ahead, span / relative) if relative > 0.0 else ahead
        steps = min(model.horizons, max(1, math.ceil(relative * max(longest - reach, 0.0) / model.step)))
        body_soft = 0.0
        for h in range(1, moves + steps + 1):
            if h <= moves:   # during the change
                f = h / moves
                tau = f * reach
            else:            # then as chosen
                f = 1.0
                tau = reach + (longest - reach) * (h - moves) / steps
            x0, y0 = ox + tau * (vx - wx) - cx, oy + tau * (vy - wy) - cy   # the origin seen from the body
            short, inside = _shortfall(model, places, j, x0, y0,
                                       model.direction * (applied[0] + f * turning + tau * spin),
                                       applied[1] + f * scaling, fields)
            hard += short
            body_soft += inside
        soft += body_soft / (moves + steps)
    return hard, soft


@kernel()  # not inlined: it runs once a `period`, and inlined into the loop it cost 11-25 s of compiling
def _choose(model: ReshapeModel, places: Array, origin: Array, rate: Array, centers: Array, velocity: Array,
            fields: Array, applied: Array, chosen: Array) -> None:
    """Search the grid of turns and scales for the places ``places (n, 2)`` of the desired state
    (``origin``: its (xc, yc, θc), ``rate``: their rates), from the turn and scale ``applied (2,)`` now;
    writes ``chosen = (turn, scale)``: no reshape when that is clear, else the cheapest clear candidate
    (the grid and staying as it is), else whichever of no reshape and staying is less in the way."""
    n = places.shape[0]
    ox, oy = origin[0], origin[1]
    for i in range(n):
        places[i, 0] -= ox
        places[i, 1] -= oy
    spin = rate[2] if model.turn >= 0 else 0.0
    vx, vy = rate[0], rate[1]
    radius = 0.0
    for i in range(n):
        radius = max(radius, hypot(places[i, 0], places[i, 1]) * model.largest)
    # A reshape starts when the formation as it is meets a body within ``lookahead``; it ends when the
    # formation as it is would be clear of every body until each has passed.
    reshaped = applied[0] != 0.0 or applied[1] != 1.0
    plain, _ = _cost(model, places, radius, model.longest if reshaped else model.lookahead, ox, oy, vx, vy,
                     spin,
                     centers, velocity, fields, applied, 0.0, 1.0)
    if plain <= model.clear:
        chosen[0], chosen[1] = 0.0, 1.0
        return
    last_turn, last_scale = chosen[0], math.log(chosen[1])
    if last_turn != 0.0 or last_scale != 0.0:   # keep the last choice while it stays nearly clear
        kept, _ = _cost(model, places, radius, model.longest, ox, oy, vx, vy, spin, centers, velocity, fields,
                        applied, chosen[0], chosen[1])
        if kept <= model.keep:
            return
    closest = math.inf
    for i in range(n):
        for k in range(i + 1, n):
            closest = min(closest, hypot(places[i, 0] - places[k, 0], places[i, 1] - places[k, 1]))
    best = math.inf
    best_turn, best_scale = 0.0, 1.0
    grid = model.scales.shape[0] * model.turns.shape[0]
    stay = plain
    for g in range(grid + 1):
        if g < grid:
            scale, turn = model.scales[g // model.turns.shape[0]], model.turns[g % model.turns.shape[0]]
        else:
            turn, scale = applied[0], applied[1]   # staying as it is
        if scale < 1.0 and scale * closest < model.robot_contact:
            continue
        hard, soft = _cost(model, places, radius, model.longest, ox, oy, vx, vy, spin, centers, velocity,
                           fields, applied, turn, scale)
        if g == grid:
            stay = hard
        if hard > model.clear:
            continue
        log, change = math.log(scale), wrap(turn - last_turn)
        cost = (model.soft * soft + model.turn_weight * turn * turn + model.scale_weight * log * log
                + model.switch * (change * change + (log - last_scale) ** 2))
        if cost < best:
            best, best_turn, best_scale = cost, turn, scale
    if best == math.inf and stay < plain:
        best_turn, best_scale = applied[0], applied[1]
    chosen[0], chosen[1] = best_turn, best_scale


@kernel(inline=True)
def _toward(value: float, goal: float, step: float) -> float:
    """``value`` moved toward ``goal`` by at most ``step``; exactly ``goal`` once within it."""
    if abs(goal - value) <= step:
        return goal
    return value + step if goal > value else value - step


@kernel(inline=True)
def due(model: ReshapeModel, clock: Array) -> bool:
    """Whether the turn and scale are chosen again this tick (``clock (1,)``: ticks to the next search)."""
    if not model.enabled:
        return False
    clock[0] -= 1.0
    if clock[0] > 0.0:
        return False
    clock[0] = float(model.period)
    return True


@kernel(inline=True)
def reference(model: ReshapeModel, dt: float, search: bool, desired: Array, rate: Array, owned: Bools,
              goal: Array, places: Array, centers: Array, velocity: Array, fields: Array, applied: Array,
              chosen: Array, smooth: Array, out: Array, out_rate: Array) -> bool:
    """The reference the PID tracks: ``desired (3n,)`` and its ``rate`` reshaped into ``out`` and
    ``out_rate``. With ``search`` (:func:`due`) the turn and scale are chosen again, from ``goal (3n,)``:
    the robot poses of the desired state (its inverse kinematics), ``centers``/``velocity (F, 2)``: the
    bodies' estimates and ``fields (F, 4)``: their fields (``places (n, 2)`` is scratch). ``applied`` and
    ``chosen`` ``(2,)`` are the turn and scale now and the last choice, ``smooth (3,)`` the rates of
    (xc, yc, θc) the prediction extrapolates (low-passed over ``model.smooth`` s: an estimated target's
    velocity is noisy, and the passage is predicted for up to a minute; zero at the start); variables a pilot
    owns (``owned (3n,)``) are not reshaped. Returns whether the reference differs from the desired
    state."""
    size = desired.shape[0]
    for j in range(size):
        out[j], out_rate[j] = desired[j], rate[j]
    if not model.enabled:
        return False
    gain = min(1.0, dt / model.smooth)
    for k in range(3):
        smooth[k] += gain * (rate[k] - smooth[k])
    if search:
        for i in range(places.shape[0]):
            places[i, 0], places[i, 1] = goal[3 * i], goal[3 * i + 1]
        _choose(model, places, desired, smooth, centers, velocity, fields, applied, chosen)
    turning = model.turn >= 0 and not owned[model.turn]
    scaling = True
    for j in range(size):
        scaling = scaling and not (model.lengths[j] and owned[j])
    goal_turn = chosen[0] if turning else 0.0
    goal_scale = chosen[1] if scaling else 1.0
    gap = wrap(goal_turn - applied[0])
    if abs(gap) <= model.turn_step:
        turn = goal_turn
    else:
        turn = wrap(applied[0] + (model.turn_step if gap > 0.0 else -model.turn_step))
    scale = _toward(applied[1], goal_scale, model.scale_step)
    turn_rate, scale_rate = wrap(turn - applied[0]) / dt, (scale - applied[1]) / dt
    applied[0], applied[1] = turn, scale
    if turn == 0.0 and scale == 1.0:
        return False
    if model.turn >= 0:
        out[model.turn] = wrap(desired[model.turn] + turn)
        out_rate[model.turn] = rate[model.turn] + turn_rate
    for j in range(size):
        if model.lengths[j]:
            out[j] = scale * desired[j]
            out_rate[j] = scale * rate[j] + scale_rate * desired[j]
    return True
