"""Tracking, shape and safety figures of a simulated (or logged) run."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from clusterspace.clusters import ClusterDefinition
    from clusterspace.result import SimResult

__all__ = ["TARGET_KEYS", "MetricsParams", "compute_metrics", "obstacle_summary", "status_ticks"]

#: The metrics that need a target (None without one).
TARGET_KEYS = ("tracking_rmse_x", "tracking_rmse_y", "tracking_rmse", "measured_tracking_rmse_x",
               "measured_tracking_rmse_y", "min_target_distance")


@dataclasses.dataclass(frozen=True)
class MetricsParams:
    """How a run is scored."""

    transient: float = 0.0              # s: left out of the tracking statistics
    settling_position: float = 0.1      # m: |centroid error| and |shape length error| tolerance
    settling_angle: float = 0.1         # rad: orientation and shape angle tolerance
    settling_hold: float = 10.0         # s: how long the errors must stay inside to count as settled

    def __post_init__(self) -> None:
        if not (math.isfinite(self.transient) and self.transient >= 0):
            raise ValueError(f"transient must be a non-negative number of seconds, got {self.transient!r}")
        for name in ("settling_position", "settling_angle", "settling_hold"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")


def _rms(x: NDArray[np.float64]) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _min(x: NDArray[np.float64]) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.min(x)) if x.size else None


def compute_metrics(result: SimResult) -> dict[str, Any]:
    """The run's figures (the keys of ``metrics.json``), from truth unless named ``measured_``.

    Tracking statistics leave out ``t < metrics.transient``. Distances are between robot centres (m).
    """
    mission, d = result.mission, result.definition
    params = mission.metrics
    after = result.t >= params.transient
    n = d.n_robots
    poses = result.poses
    error = d.wrap_cluster(result.desired - result.cluster)

    metrics: dict[str, Any] = {"duration": float(result.t[-1]) if result.t.size else 0.0,
                               "ticks": int(result.t.size)}
    has_target = bool(np.any(np.isfinite(result.target)))
    if has_target:
        track = result.cluster[:, :2] - result.target
        metrics["tracking_rmse_x"] = _rms(track[after, 0])
        metrics["tracking_rmse_y"] = _rms(track[after, 1])
        both = [metrics["tracking_rmse_x"], metrics["tracking_rmse_y"]]
        metrics["tracking_rmse"] = math.hypot(*both) if None not in both else None
        measured_xy = result.measured_robots.reshape(len(result.t), n, 3)[..., :2]
        measured_centroid = np.mean(measured_xy, axis=1)  # NaN where any robot was lost
        mtrack = measured_centroid - result.measured_target
        metrics["measured_tracking_rmse_x"] = _rms(mtrack[after, 0])
        metrics["measured_tracking_rmse_y"] = _rms(mtrack[after, 1])
        distance = np.hypot(*(poses[..., :2] - result.target[:, None, :]).transpose(2, 0, 1))
        metrics["min_target_distance"] = _min(distance)
    else:
        metrics.update(dict.fromkeys(TARGET_KEYS))
        final = error[-1, :2] if result.t.size else np.full(2, np.nan)
        metrics["final_position_error"] = float(np.hypot(*final)) if np.all(np.isfinite(final)) else None
    metrics["position_rmse"] = _rms(np.hypot(error[after, 0], error[after, 1]))
    metrics["orientation_rmse"] = _rms(error[after, 2])
    metrics["shape_rmse"] = {v: _rms(error[after, d.index(v)]) for v in d.shape_variables}
    metrics.update(_obstacle_metrics(result, poses))
    i, j = np.triu_indices(n, k=1)
    gaps = np.hypot(*(poses[:, i, :2] - poses[:, j, :2]).transpose(2, 0, 1))
    metrics["min_robot_separation"] = _min(gaps)
    settling = _settling_time(result.t, error, d, params)
    metrics["settling_time"] = settling
    metrics.update(_deformation(result.t, error, d, params, settling))
    from clusterspace.result import STATUS_NAMES

    metrics["status_ticks"] = status_ticks(np.bincount(result.status.astype(np.int64),
                                                       minlength=len(STATUS_NAMES)))
    metrics["stalled_time"] = float(np.sum(np.any(result.stalled, axis=-1))) * mission.tracker.period
    metrics["max_condition_number"] = _max_finite(result.condition)
    metrics["failure"] = result.failure
    return metrics


def _max_finite(x: NDArray[np.float64]) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else None


def _settling_time(t: NDArray[np.float64], error: NDArray[np.float64], d: ClusterDefinition,
                   params: MetricsParams) -> float | None:
    """Formation acquisition: the first time from which the regulated errors (position, θc, shape) stay
    within tolerance for ``settling_hold`` seconds, or to the end of the run if that is sooner and the
    run ends inside. None if that never happens. Later excursions (a target manoeuvre) do not count."""
    if t.size == 0:
        return None
    inside = _inside(error, d, params, [0, 1, 2, *(d.index(v) for v in d.shape_variables)])
    # Start of each run of consecutive inside ticks, and where that run ends.
    edges = np.diff(np.concatenate([[0], inside.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # ends: exclusive indices
    for a, b in zip(starts, ends, strict=True):
        lasted = t[b - 1] - t[a]
        if lasted >= params.settling_hold - 1e-9 or b == t.size:
            return float(t[a])
    return None


def _inside(error: NDArray[np.float64], d: ClusterDefinition, params: MetricsParams,
            columns: list[int]) -> NDArray[np.bool_]:
    tolerance = np.array([params.settling_position if d.units[k] == "m" else params.settling_angle
                          for k in columns])
    result: NDArray[np.bool_] = np.all(np.abs(np.nan_to_num(error[:, columns], nan=np.inf)) <= tolerance,
                                       axis=1)
    return result


def _deformation(t: NDArray[np.float64], error: NDArray[np.float64], d: ClusterDefinition,
                 params: MetricsParams, settling: float | None) -> dict[str, float | None]:
    """After formation acquisition: total time the shape is outside tolerance (``deformed_time``) and the
    longest single excursion, i.e. the time to recover from it (``recovery_time``)."""
    if settling is None:
        return {"deformed_time": None, "recovery_time": None}
    shape = _inside(error, d, params, [d.index(v) for v in d.shape_variables])
    out = ~shape & (t >= settling)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    edges = np.diff(np.concatenate([[0], out.astype(np.int8), [0]]))
    lengths = (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) * dt
    return {"deformed_time": float(out.sum() * dt),
            "recovery_time": float(lengths.max()) if lengths.size else 0.0}


def _obstacle_metrics(result: SimResult, poses: NDArray[np.float64]) -> dict[str, Any]:
    """Per-obstacle minimum centre distance and clearance, and whether any avoidance region was entered.

    ``obstacle_clearance`` is ``min (d_ai - r)`` over time and robots with d_ai the eq. 27 distance (m when
    ν = ξ = 1); negative means a robot was inside that obstacle's avoidance region.
    """
    mission = result.mission
    xy = poses[..., :2]                                          # (T, n, 2)
    distances, clearances = [], []
    for i, obstacle in enumerate(mission.obstacles):
        center = result.obstacles[:, i][:, None, :]              # (T, 1, 2)
        rel = xy - center
        distances.append(_min(np.hypot(rel[..., 0], rel[..., 1])))
        f = obstacle.field
        d = np.hypot(rel[..., 0] / f.nu, rel[..., 1] / f.xi)
        clearances.append(_min(d - f.avoidance))
    field = mission.avoidance.target
    target_clearance = None
    if field is not None and np.any(np.isfinite(result.target)):
        rel = xy - result.target[:, None, :]
        d = np.hypot(rel[..., 0] / field.nu, rel[..., 1] / field.xi)
        target_clearance = _min(d - field.avoidance)
    return obstacle_summary(distances, clearances, target_clearance)


def obstacle_summary(distances: list[float | None], clearances: list[float | None],
                     target_clearance: float | None) -> dict[str, Any]:
    """The obstacle keys of the metrics from each obstacle's minimum centre distance and clearance and
    the target's clearance (None: no such figure)."""
    entered = any(c is not None and c <= 0 for c in [*clearances, target_clearance])
    known = [x for x in distances if x is not None]
    return {"min_obstacle_distance": min(known) if known else None,
            "obstacle_min_distance": distances,
            "obstacle_clearance": clearances,
            "target_clearance": target_clearance,
            "entered_avoidance_region": bool(entered)}


def status_ticks(counts: NDArray[np.int64]) -> dict[str, int]:
    """``status_ticks``: the number of ticks in each controller status, from counts by status code."""
    from clusterspace.result import STATUS_NAMES

    return {name: int(c) for name, c in zip(STATUS_NAMES, counts, strict=True)}
