"""Tracking, shape and safety figures of a run, accumulated tick by tick.

:func:`score` adds one tick of one episode to its accumulators (:class:`Score`): the simulation loop
calls it as it runs, so a batch keeps no per-tick arrays; :func:`compute_metrics` runs it over a recorded
(or logged) run. :func:`episode_metrics` turns the accumulators into the keys of ``metrics.json``.

Figures are from the truth unless named ``measured_``; tracking statistics leave out
``t < metrics.transient``; distances are between robot centres (m).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.avoidance import ellipsoidal_distance
from clusterspace.clusters import abi
from clusterspace.status import STATUS_NAMES

if TYPE_CHECKING:
    from clusterspace.clusters import ClusterDefinition
    from clusterspace.missions import Mission
    from clusterspace.result import SimResult

__all__ = ["METRIC_INFO", "SWEEP_METRICS", "Score", "ScoreModel", "check_metrics", "compute_metrics",
           "episode_metrics", "new_score", "overlapped", "score", "score_model"]

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

#: The metrics that need a target (None without one).
TARGET_KEYS = ("tracking_rmse_x", "tracking_rmse_y", "tracking_rmse", "measured_tracking_rmse_x",
               "measured_tracking_rmse_y", "min_target_distance")


class MetricInfo(NamedTuple):
    """What a metric is called in a figure, and its unit."""

    label: str     # "tracking RMSE": an axis label, without the unit
    unit: str      # SI ("m", "s", "rad"); "" for a count, a ratio or a flag (plotted as a fraction)


#: Every scalar metric of ``metrics.json`` that is a number or a flag, in the order of ``metrics.json``:
#: its label and unit, for the batch's figures, tables and summaries (``docs/missions.md`` states the same
#: units, checked by a test). Nested metrics (``shape_rmse``, ``status_ticks``, per obstacle) are not here.
METRIC_INFO: dict[str, MetricInfo] = {
    "duration": MetricInfo("simulated time", "s"),
    "ticks": MetricInfo("control ticks", ""),
    "tracking_rmse_x": MetricInfo("tracking RMSE x", "m"),
    "tracking_rmse_y": MetricInfo("tracking RMSE y", "m"),
    "tracking_rmse": MetricInfo("tracking RMSE", "m"),
    "measured_tracking_rmse_x": MetricInfo("measured tracking RMSE x", "m"),
    "measured_tracking_rmse_y": MetricInfo("measured tracking RMSE y", "m"),
    "min_target_distance": MetricInfo("min. target distance", "m"),
    "final_position_error": MetricInfo("final position error", "m"),
    "position_rmse": MetricInfo("position RMSE", "m"),
    "orientation_rmse": MetricInfo("θc RMSE", "rad"),
    "min_obstacle_distance": MetricInfo("min. obstacle distance", "m"),
    "target_clearance": MetricInfo("target clearance", "m"),
    "entered_avoidance_region": MetricInfo("avoidance region entered", ""),
    "min_robot_separation": MetricInfo("min. robot separation", "m"),
    "min_body_gap": MetricInfo("min. body gap", "m"),
    "overlap_time": MetricInfo("time robot bodies overlapped", "s"),
    "settling_time": MetricInfo("settling time", "s"),
    "deformed_time": MetricInfo("time deformed", "s"),
    "recovery_time": MetricInfo("recovery time", "s"),
    "stalled_time": MetricInfo("time stalled", "s"),
    "longest_stall": MetricInfo("longest stall", "s"),
    "reshaped_time": MetricInfo("time reshaped", "s"),
    "safety_filtered_ticks": MetricInfo("ticks the safety filter changed", ""),
    "safety_mean_change": MetricInfo("mean safety-filter change", "m/s"),
    "safety_max_change": MetricInfo("largest safety-filter change", "m/s"),
    "max_condition_number": MetricInfo("max. condition number κ_F", ""),
}
#: The metrics of a sweep's figure when none are chosen (those of them a batch has, that vary).
SWEEP_METRICS = ("tracking_rmse", "final_position_error", "min_target_distance", "min_obstacle_distance",
                 "min_robot_separation", "stalled_time")


def overlapped(metrics: dict[str, Any]) -> str | None:
    """What a run whose robot bodies overlapped must say (in ``metrics.json``'s end, ``run.log``, the
    summary), or None: a collision is never a plain success."""
    time = metrics.get("overlap_time") or 0.0
    if time <= 0.0:
        return None
    gap = metrics.get("min_body_gap")
    return (f"robot bodies overlapped for {time:.2f} s" + (f" (min. body gap {gap:.3f} m)" if gap is not None
                                                           else ""))


def check_metrics(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` (each once, in order) if each is a metric of :data:`METRIC_INFO`; else ``ValueError``
    naming the first unknown one and the metrics there are."""
    for name in names:
        if name not in METRIC_INFO:
            close = difflib.get_close_matches(name, METRIC_INFO, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"unknown metric {name!r}{hint}; expected one of {', '.join(METRIC_INFO)}")
    if not names:
        raise ValueError(f"expected at least one metric, one of {', '.join(METRIC_INFO)}")
    return tuple(dict.fromkeys(names))


class ScoreModel(NamedTuple):
    """What scoring a tick needs of the mission."""

    transient: float
    hold: float
    regulated: NDArray[np.bool_]   # (3n,) position, θc and shape: the settling test
    shape: NDArray[np.bool_]       # (3n,) shape variables: the deformation test
    tolerance: Array               # (3n,) settling tolerance of each variable (m or rad)
    angular: NDArray[np.bool_]     # (3n,)
    has_target: bool
    target_field: Array            # (4,) the target's field (R, r, ν, ξ), or zeros
    has_target_field: bool
    obstacle_fields: Array         # (k, 4)
    contact: float                 # m: two robots' centres closer than this overlap (2 · robots.radius)


class Score(NamedTuple):
    """Each episode's accumulators (leading axis: episodes). Sums of squares with their counts skip NaN;
    minima are of squared distances, but the clearances' (eq. 27 distances)."""

    track: Array                   # (B, 2) centroid - target, x and y
    track_count: Ints
    measured: Array                # (B, 2) measured centroid - measured target
    measured_count: Ints
    position: Array                # (B,) |centroid error|²
    position_count: Ints
    variable: Array                # (B, 3n) each cluster variable's error²
    variable_count: Ints
    target_distance: Array         # (B,) min² robot-target
    target_clearance: Array        # (B,) min eq. 27 distance to the target (avoidance.ellipsoidal_distance)
    separation: Array              # (B,) min² robot-robot
    overlap: Ints                  # (B,) ticks at which two robot bodies overlapped
    obstacle_distance: Array       # (B, k)
    obstacle_clearance: Array      # (B, k) min eq. 27 distance
    status: Ints                   # (B, len(STATUS_NAMES)) ticks per status
    stalled: Ints                  # (B,) ticks with a stalled robot
    stall_run: Ints                # (B,) length of the current run of such ticks
    longest_stall: Ints            # (B,) the longest one
    reshaped: Ints                 # (B,) ticks with the formation reshaped (clusterspace.reshape)
    filtered: Ints                 # (B,) ticks the safety filter changed a command
    change_sum: Array              # (B,) the sum of its changes (m/s) ...
    change_max: Array              # (B,) ... and the largest
    run_start: Ints                # (B,) first tick of the current run inside tolerance (-1: outside)
    run_start_time: Array          # (B,) its time (s)
    settled: Ints                  # (B,) tick at which the formation counted as acquired (-1: not yet)
    settle_time: Array             # (B,) the start time of the run that acquired it (s): settling_time
    deformed: Ints                 # (B,) ticks outside the shape tolerance after settling
    out_run: Ints                  # (B,) length of the current such excursion
    longest_out: Ints              # (B,) the longest one
    last_error: Array              # (B, 2) the centroid error of the last tick
    max_condition: Array           # (B,) largest finite κ_F
    R: Array                       # (B, 3n) scratch
    C: Array
    error: Array


def score_model(mission: Mission, definition: ClusterDefinition) -> ScoreModel:
    """The scoring model of ``mission``."""
    from clusterspace.avoidance import field_rows

    params = mission.metrics
    shape = np.zeros(definition.size, dtype=bool)
    shape[[definition.index(v) for v in definition.shape_variables]] = True
    regulated = shape.copy()
    regulated[:3] = True
    tolerance = np.array([params.settling_position if unit == "m" else params.settling_angle
                          for unit in definition.units])
    target = mission.avoidance.target if mission.target is not None else None
    return ScoreModel(params.transient, params.settling_hold, regulated, shape, tolerance, definition.angular,
                      mission.target is not None, field_rows([target])[0] if target else np.zeros(4),
                      target is not None, field_rows([ob.field for ob in mission.obstacles]),
                      2.0 * mission.robots.radius)


def new_score(batch: int, size: int, obstacles: int) -> Score:
    """Empty accumulators of ``batch`` episodes of a cluster of 3n = ``size`` with ``obstacles`` obstacles."""
    def counts(*shape: int) -> Ints:
        return np.zeros((batch, *shape), dtype=np.int64)

    def minima(*shape: int) -> Array:
        return np.full((batch, *shape), np.inf)

    return Score(track=np.zeros((batch, 2)), track_count=counts(2), measured=np.zeros((batch, 2)),
                 measured_count=counts(2), position=np.zeros(batch), position_count=counts(),
                 variable=np.zeros((batch, size)), variable_count=counts(size), target_distance=minima(),
                 target_clearance=minima(), separation=minima(), overlap=counts(),
                 obstacle_distance=minima(obstacles),
                 obstacle_clearance=minima(obstacles), status=counts(len(STATUS_NAMES)), stalled=counts(),
                 stall_run=counts(), longest_stall=counts(), reshaped=counts(), filtered=counts(),
                 change_sum=np.zeros(batch), change_max=np.zeros(batch),
                 run_start=np.full(batch, -1, dtype=np.int64), run_start_time=np.full(batch, np.nan),
                 settled=np.full(batch, -1, dtype=np.int64), settle_time=np.full(batch, np.nan),
                 deformed=counts(), out_run=counts(),
                 longest_out=counts(), last_error=np.full((batch, 2), np.nan),
                 max_condition=np.full(batch, -np.inf), R=np.zeros((batch, size)), C=np.zeros((batch, size)),
                 error=np.zeros((batch, size)))


@kernel()
def _square(sums: Array, counts: Ints, slot: int, value: float) -> None:
    """Add ``value²`` to ``sums[slot]`` and count it, unless it is NaN or infinite."""
    if math.isfinite(value):
        sums[slot] += value * value
        counts[slot] += 1


@kernel()
def _lower(values: Array, slot: int, value: float) -> None:
    """``values[slot] = min(values[slot], value)``, ignoring NaN."""
    if value < values[slot]:
        values[slot] = value


@kernel(inline=True)
def score(b: int, tick: int, t: float, model: ScoreModel, kin: abi.Kinematics, sc: Score, truth: Array,
          measured: Array, desired: Array, status: int, stalled: NDArray[np.bool_], reshaped: bool,
          condition: float, safety_change: float) -> None:
    """Add tick ``tick`` (at ``t`` s) of episode ``b`` to its accumulators: the true bodies ``truth (m, 3)``
    (robots, then the target, then the obstacles), their measurements ``(m, 3)``, the desired cluster
    state ``(3n,)`` and the controller's status, stalled robots ``(n,)``, whether the formation was
    reshaped, the condition number and how much the safety filter changed the commands (m/s)."""
    n = stalled.shape[0]
    size = 3 * n
    after = t >= model.transient
    R, C, error = sc.R[b], sc.C[b], sc.error[b]
    for i in range(n):
        for c in range(3):
            R[3 * i + c] = truth[i, c]
    abi.forward(kin, R, C)
    inside = True
    shape_inside = True
    for j in range(size):
        if model.angular[j]:
            C[j] = wrap(C[j])
        e = desired[j] - C[j]
        if model.angular[j]:
            e = wrap(e)
        error[j] = e
        ok = abs(e) <= model.tolerance[j]  # False for NaN
        if model.regulated[j]:
            inside = inside and ok
        if model.shape[j]:
            shape_inside = shape_inside and ok
        if after:
            _square(sc.variable[b], sc.variable_count[b], j, e)
    if after:
        position2 = error[0] * error[0] + error[1] * error[1]
        if math.isfinite(position2):
            sc.position[b] += position2
            sc.position_count[b] += 1
    sc.last_error[b, 0], sc.last_error[b, 1] = error[0], error[1]

    # Settling (formation acquisition) and, after it, deformation.
    settled = sc.settled[b] >= 0
    if settled and not shape_inside:
        sc.deformed[b] += 1
        sc.out_run[b] += 1
        sc.longest_out[b] = max(sc.longest_out[b], sc.out_run[b])
    else:
        sc.out_run[b] = 0
    if inside:
        if sc.run_start[b] < 0:
            sc.run_start[b] = tick
            sc.run_start_time[b] = t
        if not settled and t - sc.run_start_time[b] >= model.hold - 1e-9:
            sc.settled[b] = tick
            sc.settle_time[b] = sc.run_start_time[b]
    else:
        sc.run_start[b] = -1

    # Tracking, distances and clearances.
    if model.has_target:
        tx, ty = truth[n, 0], truth[n, 1]
        if after:
            _square(sc.track[b], sc.track_count[b], 0, C[0] - tx)
            _square(sc.track[b], sc.track_count[b], 1, C[1] - ty)
            mx, my = 0.0, 0.0
            for i in range(n):
                mx += measured[i, 0]
                my += measured[i, 1]
            _square(sc.measured[b], sc.measured_count[b], 0, mx / n - measured[n, 0])
            _square(sc.measured[b], sc.measured_count[b], 1, my / n - measured[n, 1])
        for i in range(n):
            r0, r1 = truth[i, 0] - tx, truth[i, 1] - ty
            _lower(sc.target_distance, b, r0 * r0 + r1 * r1)
            if model.has_target_field:
                _lower(sc.target_clearance, b, ellipsoidal_distance(truth[i, 0], truth[i, 1], tx, ty,
                                                                    model.target_field[2],
                                                                    model.target_field[3]))
    first = n + (1 if model.has_target else 0)
    for j in range(model.obstacle_fields.shape[0]):
        row = first + j
        nu, xi = model.obstacle_fields[j, 2], model.obstacle_fields[j, 3]
        for i in range(n):
            r0, r1 = truth[i, 0] - truth[row, 0], truth[i, 1] - truth[row, 1]
            _lower(sc.obstacle_distance[b], j, r0 * r0 + r1 * r1)
            _lower(sc.obstacle_clearance[b], j,
                   ellipsoidal_distance(truth[i, 0], truth[i, 1], truth[row, 0], truth[row, 1], nu, xi))
    overlapping = False
    for i in range(n):
        for other in range(i + 1, n):
            r0, r1 = truth[i, 0] - truth[other, 0], truth[i, 1] - truth[other, 1]
            _lower(sc.separation, b, r0 * r0 + r1 * r1)
            overlapping = overlapping or r0 * r0 + r1 * r1 < model.contact * model.contact
    if overlapping:
        sc.overlap[b] += 1

    # Controller status, stalls and conditioning.
    sc.status[b, status] += 1
    any_stalled = False
    for i in range(n):
        any_stalled = any_stalled or stalled[i]
    if any_stalled:
        sc.stalled[b] += 1
        sc.stall_run[b] += 1
        sc.longest_stall[b] = max(sc.longest_stall[b], sc.stall_run[b])
    else:
        sc.stall_run[b] = 0
    if reshaped:
        sc.reshaped[b] += 1
    if safety_change > 0.0:
        sc.filtered[b] += 1
        sc.change_sum[b] += safety_change
        sc.change_max[b] = max(sc.change_max[b], safety_change)
    if math.isfinite(condition) and not condition <= sc.max_condition[b]:
        sc.max_condition[b] = condition


def episode_metrics(sc: Score, b: int, mission: Mission, definition: ClusterDefinition, duration: float,
                    ticks: int, dt: float, failure: str | None) -> dict[str, Any]:
    """The keys of ``metrics.json`` of episode ``b`` from its accumulators (a run of ``ticks`` ticks of
    ``dt`` s ending at ``duration`` s; ``failure``: why it stopped early, or None)."""
    k = len(mission.obstacles)

    def rms(sums: Array, counts: Ints, slot: int) -> float | None:
        return float(np.sqrt(sums[slot] / counts[slot])) if counts[slot] else None

    def least(value: float, minus: float = 0.0) -> float | None:   # a distance from its square
        return float(math.sqrt(value) - minus) if np.isfinite(value) else None

    def clearance(value: float, avoidance: float) -> float | None:   # an eq. 27 distance beyond r
        return float(value - avoidance) if np.isfinite(value) else None

    metrics: dict[str, Any] = {"duration": duration, "ticks": ticks}
    if mission.target is not None:
        metrics["tracking_rmse_x"] = rms(sc.track[b], sc.track_count[b], 0)
        metrics["tracking_rmse_y"] = rms(sc.track[b], sc.track_count[b], 1)
        both = [metrics["tracking_rmse_x"], metrics["tracking_rmse_y"]]
        metrics["tracking_rmse"] = math.hypot(*both) if None not in both else None
        metrics["measured_tracking_rmse_x"] = rms(sc.measured[b], sc.measured_count[b], 0)
        metrics["measured_tracking_rmse_y"] = rms(sc.measured[b], sc.measured_count[b], 1)
        metrics["min_target_distance"] = least(sc.target_distance[b])
    else:
        metrics.update(dict.fromkeys(TARGET_KEYS))
        final = math.hypot(sc.last_error[b, 0], sc.last_error[b, 1])
        metrics["final_position_error"] = float(final) if ticks and math.isfinite(final) else None
    metrics["position_rmse"] = rms(sc.position[b:b + 1], sc.position_count[b:b + 1], 0)
    metrics["orientation_rmse"] = rms(sc.variable[b], sc.variable_count[b], 2)
    metrics["shape_rmse"] = {v: rms(sc.variable[b], sc.variable_count[b], definition.index(v))
                             for v in definition.shape_variables}
    distances = [least(sc.obstacle_distance[b, j]) for j in range(k)]
    clearances = [clearance(sc.obstacle_clearance[b, j], ob.field.avoidance)
                  for j, ob in enumerate(mission.obstacles)]
    target_clearance = None
    if mission.target is not None and mission.avoidance.target is not None:
        target_clearance = clearance(sc.target_clearance[b], mission.avoidance.target.avoidance)
    entered = any(c is not None and c <= 0 for c in [*clearances, target_clearance])
    known = [x for x in distances if x is not None]
    metrics.update({"min_obstacle_distance": min(known) if known else None,
                    "obstacle_min_distance": distances,
                    "obstacle_clearance": clearances, "target_clearance": target_clearance,
                    "entered_avoidance_region": bool(entered)})
    metrics["min_robot_separation"] = least(sc.separation[b])
    metrics["min_body_gap"] = least(sc.separation[b], 2.0 * mission.robots.radius)
    metrics["overlap_time"] = float(sc.overlap[b]) * mission.tracker.period
    settling: float | None
    if sc.settled[b] >= 0:   # settled and held: deformation counted from then on
        settling = float(sc.settle_time[b])
        deformation: dict[str, float | None] = {"deformed_time": float(sc.deformed[b] * dt),
                                                "recovery_time": float(sc.longest_out[b] * dt)}
    elif sc.run_start[b] >= 0:   # inside from then to the end of a shorter run: never deformed
        settling = float(sc.run_start_time[b])
        deformation = {"deformed_time": 0.0, "recovery_time": 0.0}
    else:
        settling = None
        deformation = {"deformed_time": None, "recovery_time": None}
    metrics["settling_time"] = settling
    metrics.update(deformation)
    metrics["status_ticks"] = {name: int(c) for name, c in zip(STATUS_NAMES, sc.status[b], strict=True)}
    metrics["stalled_time"] = float(sc.stalled[b]) * mission.tracker.period
    metrics["longest_stall"] = float(sc.longest_stall[b]) * mission.tracker.period
    metrics["reshaped_time"] = float(sc.reshaped[b]) * mission.tracker.period
    filtered = int(sc.filtered[b])
    metrics["safety_filtered_ticks"] = filtered
    metrics["safety_mean_change"] = float(sc.change_sum[b]) / filtered if filtered else None
    metrics["safety_max_change"] = float(sc.change_max[b]) if filtered else None
    condition = sc.max_condition[b]
    metrics["max_condition_number"] = float(condition) if np.isfinite(condition) else None
    metrics["failure"] = failure
    return metrics


@kernel()
def _score_run(t: Array, model: ScoreModel, kin: abi.Kinematics, sc: Score, truth: Array, measured: Array,
               desired: Array, status: NDArray[np.int8], stalled: NDArray[np.bool_],
               reshaped: NDArray[np.bool_], condition: Array, safety_change: Array) -> None:
    """:func:`score` over every tick of one recorded run (``truth (T, m, 3)`` ...)."""
    for tick in range(t.shape[0]):
        score(0, tick, t[tick], model, kin, sc, truth[tick], measured[tick], desired[tick], int(status[tick]),
              stalled[tick], reshaped[tick], condition[tick], safety_change[tick])


def compute_metrics(result: SimResult) -> dict[str, Any]:
    """The figures of a recorded (or logged) run: :func:`score` over its ticks."""
    mission, d = result.mission, result.definition
    T, n = len(result.t), d.n_robots

    def bodies(robots: Array, target: Array, obstacles: Array) -> Array:
        parts = [robots.reshape(T, n, 3)]
        if mission.target is not None:
            parts.append(np.concatenate([target, np.zeros((T, 1))], axis=-1)[:, None])
        if mission.obstacles:
            parts.append(np.concatenate([obstacles, np.zeros((*obstacles.shape[:-1], 1))], axis=-1))
        return np.ascontiguousarray(np.concatenate(parts, axis=1), dtype=np.float64)

    sc = new_score(1, d.size, len(mission.obstacles))
    _score_run(np.ascontiguousarray(result.t, dtype=np.float64), score_model(mission, d), d.kinematics, sc,
               bodies(result.robots, result.target, result.obstacles),
               bodies(result.measured_robots, result.measured_target, result.measured_obstacles),
               np.ascontiguousarray(result.desired, dtype=np.float64), np.ascontiguousarray(result.status),
               np.ascontiguousarray(result.stalled), np.ascontiguousarray(result.reshaped),
               np.ascontiguousarray(result.condition, dtype=np.float64),
               np.ascontiguousarray(result.safety_change, dtype=np.float64))
    dt = float(result.t[1] - result.t[0]) if T > 1 else 0.0
    return episode_metrics(sc, 0, mission, d, float(result.t[-1]) if T else 0.0, T, dt, result.failure)
