"""Missions: the paper's Table I profiles, paths of moving bodies, and the whole mission description.

The *profile manager* of Fig. 2 turns the mission type, its parameters, the time and the estimated
target state into the desired cluster state ``C_d`` ``(B, 3n)`` and velocity ``Ċ_d`` ``(B, 3n)``:

=================  =====================  ==============================  ==========================
mission            centroid (xc, yc)      orientation θc                  shape
=================  =====================  ==============================  ==========================
``escort``         at the target          constant                        constant
``patrol``         at the target          θ0 + ω·t                        constant
``oriented_escort`` at the target         along the target velocity       constant
``entrapment``     at the target          constant                        shape -> final_shape
``move``           to a goal / waypoints  goal's θc                       constant
=================  =====================  ==============================  ==========================

Oriented escort: θc is measured clockwise from +y (eq. 5, see ``docs/kinematics.md``), so robot 1 leads
along the target velocity ``(Vx, Vy)`` when ``θc = atan2(Vx, Vy)`` — the paper's Table I prints
``atan2(Vy, Vx)``, which matches eq. 5 only at 45° headings. The desired θc turns toward that heading at
most at ``turn_rate`` (with that rate as feed-forward), and holds while the target is not known to move:
its estimated speed is below ``min_speed`` or within two standard deviations of zero.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition
from clusterspace.control import ControlParams
from clusterspace.metrics import MetricsParams
from clusterspace.robots import RobotParams
from clusterspace.sensing import TrackerParams

__all__ = [
    "MISSION_TYPES",
    "Mission",
    "MissionSpec",
    "Obstacle",
    "ProfileState",
    "WaypointPath",
    "desired_state",
]

Array = NDArray[np.float64]
MissionType = Literal["escort", "patrol", "oriented_escort", "entrapment", "move"]
MISSION_TYPES: tuple[MissionType, ...] = ("escort", "patrol", "oriented_escort", "entrapment", "move")


@dataclasses.dataclass(frozen=True)
class WaypointPath:
    """A body that waits at its first waypoint until ``start_time``, then moves through the waypoints at
    constant ``speed`` and stops at the last one. One waypoint: a static body."""

    waypoints: tuple[tuple[float, float], ...]   # m
    speed: float = 0.0                           # m/s
    start_time: float = 0.0                      # s

    def __post_init__(self) -> None:
        if len(self.waypoints) == 0:
            raise ValueError("a path needs at least one waypoint")
        if len(self.waypoints) > 1 and not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed must be positive for a path with several waypoints, got {self.speed!r}")

    @functools.cached_property
    def _arrays(self) -> tuple[Array, Array]:
        """The waypoints ``(k, 2)`` and the path length at each ``(k,)``, computed once."""
        points = np.asarray(self.waypoints, dtype=np.float64).reshape(-1, 2)
        lengths = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
        return points, np.concatenate([[0.0], np.cumsum(lengths)])

    @property
    def end_time(self) -> float:
        """When the body reaches its last waypoint (s)."""
        _, s = self._arrays
        return self.start_time + (float(s[-1]) / self.speed if s[-1] > 0 else 0.0)

    def state(self, t: Array | float) -> tuple[Array, Array]:
        """Position ``(..., 2)`` and velocity ``(..., 2)`` at times ``t`` (any shape)."""
        points, s = self._arrays
        t = np.asarray(t, dtype=np.float64)
        if len(points) == 1 or s[-1] == 0:
            return np.broadcast_to(points[0], (*t.shape, 2)).copy(), np.zeros((*t.shape, 2))
        travelled = np.clip((t - self.start_time) * self.speed, 0.0, s[-1])
        seg = np.clip(np.searchsorted(s, travelled, side="right") - 1, 0, len(points) - 2)
        seg_len = s[seg + 1] - s[seg]
        direction = (points[seg + 1] - points[seg]) / np.maximum(seg_len, 1e-300)[..., None]
        position = points[seg] + (travelled - s[seg])[..., None] * direction
        moving = (t >= self.start_time) & (travelled < s[-1])
        return position, np.where(moving[..., None], self.speed * direction, 0.0)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """An obstacle: its eq. 27-28 field and its motion — static at ``position``, moving with constant
    ``velocity`` from there, or along ``path``."""

    field: ObstacleField
    position: tuple[float, float] = (0.0, 0.0)   # m, at t = 0 (ignored with a path)
    velocity: tuple[float, float] = (0.0, 0.0)   # m/s
    path: WaypointPath | None = None

    def __post_init__(self) -> None:
        if self.path is not None:  # the path decides where it is: keep position consistent with it
            if any(v != 0.0 for v in self.velocity):
                raise ValueError("an obstacle moves either with a velocity or along a path, not both")
            object.__setattr__(self, "position", self.path.waypoints[0])

    @property
    def moving(self) -> bool:
        return self.path is not None or any(v != 0.0 for v in self.velocity)

    def state(self, t: Array | float) -> tuple[Array, Array]:
        """Position ``(..., 2)`` and velocity ``(..., 2)`` at times ``t``."""
        if self.path is not None:
            return self.path.state(t)
        t = np.asarray(t, dtype=np.float64)
        v = np.asarray(self.velocity, dtype=np.float64)
        return np.asarray(self.position) + t[..., None] * v, np.broadcast_to(v, (*t.shape, 2)).copy()


@dataclasses.dataclass(frozen=True)
class MissionSpec:
    """What the cluster is asked to do: a Table I mission (or ``move``) and its parameters."""

    type: MissionType
    shape: tuple[float, ...]                        # the cluster's shape variables, in its order
    orientation: float = 0.0                        # rad: θc (escort, entrapment), θ0 (patrol), initial
    rate: float = 0.0                               # rad/s: patrol ω
    final_shape: tuple[float, ...] | None = None    # entrapment: contract to this shape ...
    contract_time: float | None = None              # s: ... over this long ...
    contract_start: float = 0.0                     # s: ... starting at this time
    goal: tuple[float, float, float] | None = None  # move: (xc, yc, θc), m, m, rad
    waypoints: tuple[tuple[float, float], ...] | None = None  # move: centroid waypoints, m
    speed: float | None = None                      # move: centroid speed along the path, m/s
    headings: tuple[float, ...] | None = None       # φi for holonomic robots (rad); default 0
    min_speed: float = 0.02                         # m/s: oriented escort holds θc below this speed
    turn_rate: float = math.radians(10.0)           # rad/s: oriented escort turns θc at most this fast

    def __post_init__(self) -> None:
        if self.type not in MISSION_TYPES:
            raise ValueError(f"mission type must be one of {', '.join(MISSION_TYPES)}, got {self.type!r}")
        if self.type == "move" and self.goal is None and not self.waypoints:
            raise ValueError("a move mission needs a goal or waypoints")
        if self.waypoints and self.speed is None:
            raise ValueError("move waypoints need a speed")
        if self.speed is not None and not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed must be positive, got {self.speed!r}")
        if (self.final_shape is None) != (self.contract_time is None):
            raise ValueError("entrapment contraction needs both final_shape and contract_time")
        if self.contract_time is not None and not self.contract_time > 0:
            raise ValueError(f"contract_time must be positive, got {self.contract_time!r}")
        if self.final_shape is not None and len(self.final_shape) != len(self.shape):
            raise ValueError("final_shape must give the same variables as shape")


@dataclasses.dataclass(frozen=True)
class Mission:
    """Everything a run needs, as parsed from a mission file (see ``docs/missions.md``)."""

    name: str
    cluster: str
    initial_poses: tuple[tuple[float, float, float], ...]   # per robot (x, y, yaw): m, m, rad
    mission: MissionSpec
    duration: float = 60.0                                   # s
    description: str = ""
    seed: int = 0
    robots: RobotParams = RobotParams()
    target: WaypointPath | None = None
    obstacles: tuple[Obstacle, ...] = ()
    tracker: TrackerParams = TrackerParams()
    avoidance: AvoidanceParams = AvoidanceParams()
    control: ControlParams = ControlParams()
    metrics: MetricsParams = MetricsParams()
    physics_rate: float = 100.0                              # Hz: at least the tracker rate
    source: str = "<python>"                                 # the file it came from
    cluster_size: int | None = None                          # n, for definitions that take one (polygon)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration!r}")
        if not (math.isfinite(self.physics_rate) and self.physics_rate > 0):
            raise ValueError(f"physics_rate must be positive, got {self.physics_rate!r}")
        if self.mission.type != "move" and self.target is None:
            raise ValueError(f"a {self.mission.type} mission needs a target")

    def definition(self) -> ClusterDefinition:
        """The mission's cluster definition (``cs.cluster(cluster, n=cluster_size)``)."""
        from clusterspace.clusters import cluster

        return cluster(self.cluster, n=self.cluster_size)

    def replace(self, **changes: object) -> Mission:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


@dataclasses.dataclass
class ProfileState:
    """Memory of the profile manager per episode: the held orientation and the move path's origin."""

    orientation: Array                 # (B,) rad
    origin: Array | None = None        # (B, 3): (xc, yc, θc) where a move mission starts
    goal: Array | None = None          # (B, 3): per-episode move goal (overrides spec.goal)


@functools.cache
def _shared_path(spec: MissionSpec) -> WaypointPath:
    """The part of a move path that all episodes share: the waypoints (and the goal), at ``spec.speed``."""
    points = [tuple(p) for p in (spec.waypoints or ())]
    if spec.goal is not None:
        points.append((spec.goal[0], spec.goal[1]))
    return WaypointPath(tuple((float(x), float(y)) for x, y in points), spec.speed or 0.0, 0.0)


def _move_centroid(spec: MissionSpec, origin: Array, goal: Array | None, t: float) -> tuple[Array, Array]:
    """Desired centroid and its velocity ``(B, 2)`` along the move path that starts at ``origin``.

    The path runs from each episode's origin ``(B, ≥2)`` to the first point, then along the waypoints
    (and the goal) shared by all episodes, at ``spec.speed``; without a speed it is a step to the end.
    """
    if goal is not None and not spec.waypoints:  # per-episode goals: a straight path (or step) to each
        if spec.speed is None:
            return goal[:, :2].copy(), np.zeros_like(origin[:, :2])
        lead = goal[:, :2] - origin[:, :2]
        length = np.hypot(lead[:, 0], lead[:, 1])
        travelled = np.minimum(spec.speed * t, length)
        direction = lead / np.maximum(length, 1e-300)[:, None]
        moving = (spec.speed * t < length)[:, None]
        return origin[:, :2] + travelled[:, None] * direction, np.where(moving, spec.speed * direction, 0.0)
    path = _shared_path(spec)
    if spec.speed is None:  # a step to the goal
        end = np.asarray(path.waypoints[-1], dtype=np.float64)
        return np.broadcast_to(end, origin[:, :2].shape).copy(), np.zeros_like(origin[:, :2])
    lead = np.asarray(path.waypoints[0], dtype=np.float64) - origin[:, :2]   # (B, 2) first leg
    lead_length = np.hypot(lead[:, 0], lead[:, 1])
    lead_time = lead_length / spec.speed
    shared_p, shared_v = path.state(t - lead_time)                # (B, 2) once past the first leg
    on_lead = t < lead_time
    direction = lead / np.maximum(lead_length, 1e-300)[:, None]
    position = np.where(on_lead[:, None], origin[:, :2] + spec.speed * t * direction, shared_p)
    velocity = np.where(on_lead[:, None], spec.speed * direction, shared_v)
    return position, velocity


def desired_state(spec: MissionSpec, shape_index: NDArray[np.intp], n_robots: int, size: int, t: float,
                  dt: float, target_position: Array, target_velocity: Array,
                  target_moving: NDArray[np.bool_], state: ProfileState) -> tuple[Array, Array]:
    """The profile manager: desired cluster state and velocity ``(B, 3n)`` at time ``t``.

    ``shape_index`` gives the positions of the shape variables in the cluster vector; ``target_position``
    and ``target_velocity`` ``(B, 2)`` are the filter's estimates (ignored by ``move``), ``target_moving``
    ``(B,)`` whether the target's motion is significant. ``dt`` (s) is the time since the previous call.
    Updates the held orientation in ``state``.
    """
    batch = target_position.shape[0]
    C = np.zeros((batch, size))
    Cdot = np.zeros((batch, size))
    if spec.type == "move":
        assert state.origin is not None, "a move profile needs its origin"
        C[:, :2], Cdot[:, :2] = _move_centroid(spec, state.origin, state.goal, t)
        if state.goal is not None:
            C[:, 2] = state.goal[:, 2]
        else:
            C[:, 2] = spec.goal[2] if spec.goal is not None else spec.orientation
    else:
        C[:, :2] = target_position
        Cdot[:, :2] = target_velocity
        if spec.type == "patrol":
            C[:, 2] = wrap(spec.orientation + spec.rate * t)
            Cdot[:, 2] = spec.rate
        elif spec.type == "oriented_escort":
            speed = np.hypot(target_velocity[:, 0], target_velocity[:, 1])
            heading = np.arctan2(target_velocity[:, 0], target_velocity[:, 1])  # clockwise from +y
            follow = target_moving & (speed >= spec.min_speed)
            step = np.clip(wrap(heading - state.orientation), -spec.turn_rate * dt, spec.turn_rate * dt)
            step = np.where(follow, step, 0.0)
            state.orientation = wrap(state.orientation + step)
            C[:, 2] = state.orientation
            Cdot[:, 2] = step / dt if dt > 0 else 0.0
        else:
            C[:, 2] = spec.orientation
    shape = np.asarray(spec.shape, dtype=np.float64)
    shape_rate = np.zeros_like(shape)
    if spec.final_shape is not None and spec.contract_time is not None:
        final = np.asarray(spec.final_shape, dtype=np.float64)
        progress = (t - spec.contract_start) / spec.contract_time
        if progress >= 1:
            shape = final
        elif progress > 0:
            shape_rate = (final - shape) / spec.contract_time
            shape = shape + progress * (final - shape)
    C[:, shape_index] = shape
    Cdot[:, shape_index] = shape_rate
    if spec.headings is not None:
        C[:, 3:3 + n_robots] = np.asarray(spec.headings)
    return C, Cdot
