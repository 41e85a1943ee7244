"""The mission description: what the cluster is asked to do (:class:`MissionSpec`), the paths of moving
bodies (:class:`WaypointPath`, with its kernel :func:`path_state`), obstacles, and the whole
:class:`Mission` as read from a mission file (``docs/missions.md``)."""

from __future__ import annotations

import dataclasses
import functools
import math
import types
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition
from clusterspace.clusters.plugins import load_all
from clusterspace.control.params import ControlParams
from clusterspace.metrics import MetricsParams
from clusterspace.parameters import (
    MAX_POSITION,
    MAX_RATE,
    MAX_SPEED,
    MAX_TIME,
    MIN_POSITIVE,
    ParameterError,
    angle,
    choice,
    integer,
    number,
    text,
    validate,
)
from clusterspace.parameters import rate as angular_rate
from clusterspace.reshape import ReshapeParams
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.scalars import clip, maximum
from clusterspace.sensing.tracker import TrackerParams

__all__ = ["MAX_OBSTACLES", "MAX_TICKS", "MAX_WAYPOINTS", "MISSION_TYPES", "Mission", "MissionSpec",
           "Obstacle", "WaypointPath", "path_state", "path_states"]

Array = NDArray[np.float64]
MissionType = Literal["escort", "patrol", "oriented_escort", "entrapment", "move"]
MISSION_TYPES: tuple[MissionType, ...] = ("escort", "patrol", "oriented_escort", "entrapment", "move")

#: Control ticks of a run at most (duration × tracker.rate): a recorded run keeps every tick in memory
#: (about 0.5 kB a tick for three robots) and writes it to trajectory.csv and run.mcap.
MAX_TICKS = 1_000_000
#: Waypoints of one path at most (a path is searched by arc length at every tick).
MAX_WAYPOINTS = 10_000
#: Obstacles of a mission at most (each has a field and a filter that every tick evaluates).
MAX_OBSTACLES = 100


def _doc(doc: str, **extra: Any) -> dict[str, Any]:
    return {"doc": doc, **extra}


def _finite(obj: object, *names: str) -> None:
    """Raise :class:`ParameterError` for the first of the fields ``names`` of ``obj`` (numbers or nested
    tuples of numbers, or None) with a value that is not a finite number of magnitude at most
    ``MAX_POSITION`` (coordinates; the mission parser checks angles and lengths more tightly)."""
    for name in names:
        value = getattr(obj, name)
        if value is None:
            continue
        array = np.asarray(value, dtype=object).ravel()
        if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                   and abs(v) <= MAX_POSITION.value for v in array):
            raise ParameterError(name, f"finite numbers of magnitude at most {MAX_POSITION.value:g}", value)


def _waypoints(obj: object, name: str) -> None:
    value = getattr(obj, name)
    if value is not None and len(value) > MAX_WAYPOINTS:
        raise ParameterError(name, f"at most {MAX_WAYPOINTS} waypoints", f"{len(value)} waypoints")


@kernel()
def path_state(points: Array, s: Array, speed: float, start: float,
               t: float) -> tuple[float, float, float, float]:
    """Position and velocity ``(x, y, vx, vy)`` at time ``t`` of a body that waits at ``points[0]`` until
    ``start``, then moves through ``points (P, 2)`` (arc length ``s (P,)`` at each) at ``speed`` and stops
    at the last point."""
    count = points.shape[0]
    if count == 1 or s[count - 1] == 0:
        return points[0, 0], points[0, 1], 0.0, 0.0
    travelled = clip((t - start) * speed, 0.0, s[count - 1])
    seg = 0
    for j in range(count):
        if s[j] <= travelled:
            seg = j
    seg = min(max(seg, 0), count - 2)
    size = maximum(s[seg + 1] - s[seg], 1e-300)
    d0 = (points[seg + 1, 0] - points[seg, 0]) / size
    d1 = (points[seg + 1, 1] - points[seg, 1]) / size
    p0 = points[seg, 0] + (travelled - s[seg]) * d0
    p1 = points[seg, 1] + (travelled - s[seg]) * d1
    if t >= start and travelled < s[count - 1]:
        return p0, p1, speed * d0, speed * d1
    return p0, p1, 0.0, 0.0


@kernel()
def path_states(points: Array, s: Array, speed: float, start: float, t: Array, out: Array) -> None:
    """:func:`path_state` at every time of ``t (M,)`` into ``out (M, 4)``."""
    for i in range(t.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = path_state(points, s, speed, start, t[i])


@dataclasses.dataclass(frozen=True)
class WaypointPath:
    """A body that waits at its first waypoint until ``start_time``, then moves through the waypoints at
    constant ``speed`` and stops at the last one. One waypoint: a static body."""

    waypoints: tuple[tuple[float, float], ...] = dataclasses.field(
        metadata=_doc("list of [x, y] (m), at least one: the body waits at the first until `start_time`, "
                      "moves through them at `speed` and stops at the last; one waypoint is a static body"))
    speed: float = number(1.0, "m/s", "speed along the waypoints; required with two or more (a single "
                          "waypoint is a static body)", sign="positive", low=MIN_POSITIVE, high=MAX_SPEED)
    start_time: float = number(0.0, "s", "when the body leaves its first waypoint", sign="non-negative",
                               high=MAX_TIME)

    def __post_init__(self) -> None:
        validate(self)
        _finite(self, "waypoints")
        _waypoints(self, "waypoints")
        if len(self.waypoints) == 0:
            raise ParameterError("waypoints", "at least one waypoint [x, y]", self.waypoints)

    @functools.cached_property
    def arrays(self) -> tuple[Array, Array]:
        """The waypoints ``(P, 2)`` and the path length at each ``(P,)``, as :func:`path_state` takes them."""
        points = np.asarray(self.waypoints, dtype=np.float64).reshape(-1, 2)
        lengths = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
        return np.ascontiguousarray(points), np.concatenate([[0.0], np.cumsum(lengths)])

    @property
    def end_time(self) -> float:
        """When the body reaches its last waypoint (s)."""
        _, s = self.arrays
        return self.start_time + (float(s[-1]) / self.speed if s[-1] > 0 else 0.0)

    def state(self, t: Array | float) -> tuple[Array, Array]:
        """Position ``(..., 2)`` and velocity ``(..., 2)`` at times ``t`` (any shape)."""
        times = np.asarray(t, dtype=np.float64)
        out = np.empty((times.size, 4))
        points, s = self.arrays
        path_states(points, s, float(self.speed), float(self.start_time), np.ascontiguousarray(times.ravel()),
                    out)
        out = out.reshape(*times.shape, 4)
        return out[..., :2], out[..., 2:]

    def poses(self, t: Array | float) -> Array:
        """The body as a tracked pose ``(..., 3)`` at times ``t``: its position, and its heading along its
        velocity (0 while it stands)."""
        position, velocity = self.state(t)
        moving = np.any(velocity != 0, axis=-1)
        heading = np.where(moving, np.arctan2(velocity[..., 1], velocity[..., 0]), 0.0)
        return np.concatenate([position, heading[..., None]], axis=-1)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """An obstacle: its eq. 27-28 field and its motion — static at ``position``, moving with constant
    ``velocity`` from there, or along ``path``."""

    field: ObstacleField
    position: tuple[float, float] = dataclasses.field(
        default=(0.0, 0.0), metadata=_doc("[x, y] (m): position at t = 0"))
    velocity: tuple[float, float] = dataclasses.field(
        default=(0.0, 0.0), metadata=_doc("[vx, vy] (m/s): constant velocity from t = 0"))
    path: WaypointPath | None = None

    def __post_init__(self) -> None:
        _finite(self, "position", "velocity")
        if self.path is not None:  # the path decides where it is: keep position consistent with it
            if any(v != 0.0 for v in self.velocity):
                raise ParameterError("velocity", "no velocity with waypoints (give speed)", self.velocity)
            object.__setattr__(self, "position", self.path.waypoints[0])

    @property
    def moving(self) -> bool:
        return self.path is not None or any(v != 0.0 for v in self.velocity)

    def state(self, t: Array | float) -> tuple[Array, Array]:
        """Position ``(..., 2)`` and velocity ``(..., 2)`` at times ``t``."""
        if self.path is not None:
            return self.path.state(t)
        times = np.asarray(t, dtype=np.float64)
        v = np.asarray(self.velocity, dtype=np.float64)
        return np.asarray(self.position) + times[..., None] * v, np.broadcast_to(v, (*times.shape, 2)).copy()


@dataclasses.dataclass(frozen=True)
class MissionSpec:
    """What the cluster is asked to do: a Table I mission (or ``move``) and its parameters."""

    type: MissionType = choice(dataclasses.MISSING, MISSION_TYPES, "the mission type")
    # mypy's dataclass plugin knows only dataclasses.field(): it reads choice(MISSING, ...) as a default
    shape: tuple[float, ...] = dataclasses.field(  # type: ignore[misc]
        metadata=_doc("the formation: a mapping of the cluster's shape variables (lengths in m, angles), in "
                      "its order; a singular shape is rejected"))
    orientation: float = angle(0.0, "θc, clockwise from +y: the constant θc (escort, entrapment), θ0 of "
                               "θc = θ0 + ω t (patrol), θc until the target is first known to move "
                               "(oriented_escort), the default of goal.thetac (move)")
    rate: float = angular_rate(0.0, "ω in θc = θ0 + ω t, non-zero, either sign; positive ω turns the "
                               "formation clockwise seen from above")
    final_shape: tuple[float, ...] | None = dataclasses.field(
        default=None, metadata=_doc("the shape to contract (or expand) to, a mapping like `shape`"))
    contract_time: float | None = number(None, "s", "how long the change from `shape` to `final_shape` takes",
                                         sign="positive", low=MIN_POSITIVE, high=MAX_TIME)
    contract_start: float = number(0.0, "s", "when the change starts (time since the start of the run)",
                                   sign="non-negative", high=MAX_TIME)
    goal: tuple[float, float, float] | None = dataclasses.field(
        default=None, metadata=_doc("(xc, yc, θc) of the goal (m, m, angle); θc is commanded from t = 0"))
    waypoints: tuple[tuple[float, float], ...] | None = dataclasses.field(
        default=None, metadata=_doc("centroid waypoints [[x, y], ...] (m) followed at `speed`, before the "
                                    "goal if one is given"))
    speed: float | None = number(None, "m/s", "speed of the desired centroid along the path; without it the "
                                 "desired centroid jumps to the goal at t = 0", sign="positive",
                                 low=MIN_POSITIVE, high=MAX_SPEED)
    headings: tuple[float, ...] | None = dataclasses.field(
        default=None, metadata=_doc("holonomic robots only: the desired φi = θi + θc of every robot "
                                    "(angles)"))
    min_speed: float = number(0.02, "m/s", "below this estimated target speed θc is held", sign="positive",
                              low=MIN_POSITIVE, high=MAX_SPEED)
    turn_rate: float = angular_rate(math.radians(10.0), "the desired θc turns toward the target's heading at "
                                    "most this fast", sign="positive", low=MIN_POSITIVE)

    #: The fields that only some mission types take.
    ONLY: ClassVar[Mapping[str, tuple[str, ...]]] = types.MappingProxyType({
        "rate": ("patrol",), "final_shape": ("entrapment",), "contract_time": ("entrapment",),
        "contract_start": ("entrapment",), "goal": ("move",), "waypoints": ("move",), "speed": ("move",),
        "min_speed": ("oriented_escort",), "turn_rate": ("oriented_escort",)})

    def __post_init__(self) -> None:
        validate(self)
        _finite(self, "shape", "final_shape", "goal", "waypoints", "headings")
        _waypoints(self, "waypoints")
        if self.type == "move" and self.goal is None and not self.waypoints:
            raise ParameterError("goal", "a goal {xc, yc, thetac} or waypoints for a move mission", None)
        if self.waypoints and self.speed is None:
            raise ParameterError("speed", "a speed (m/s) with move waypoints", None)
        if self.type == "patrol" and self.rate == 0:
            raise ParameterError("rate", 'a non-zero angular rate ω (rad/s or e.g. "6deg/s")', self.rate)
        if (self.final_shape is None) != (self.contract_time is None):
            raise ParameterError("contract_time", "both final_shape and contract_time for a contraction",
                                 self.contract_time)
        if self.final_shape is not None and len(self.final_shape) != len(self.shape):
            raise ParameterError("final_shape", f"{len(self.shape)} shape values like `shape`",
                                 self.final_shape)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Mission:
    """Everything a run needs, as parsed from a mission file (see ``docs/missions.md``)."""

    name: str = text(dataclasses.MISSING, "the mission's name; the default output directory is runs/<name>/",
                     high=100, pattern=r"(?!\.\.?$)[^/\\\s][^/\\]*",
                     words="a folder name (1 to 100 printable characters, no / or \\, not . or .., not "
                           "starting with a space)",
                     why="it names the run's folder")
    description: str = text("", "one line shown by `clusterspace list`", high=500,
                            words="one line of at most 500 printable characters",
                            why="`clusterspace list` shows it on one line")
    duration: float = number(dataclasses.MISSING, "s", "simulated time; the run has "
                             "floor(duration · tracker.rate) + 1 control ticks, at most 1,000,000",
                             sign="positive", high=MAX_TIME)
    seed: int = integer(0, "seed of the tracker's noise and dropouts; the same seed gives the same run",
                        high=2**63 - 1, why="a 64-bit seed")
    plugins: tuple[str, ...] = dataclasses.field(
        default=(), metadata=_doc("Python files (absolute paths) and modules to import before the cluster is "
                                  "looked up: they register user clusters (clusterspace.clusters.plugins)"))
    cluster: str = text("triangle", "the cluster definition: triangle (the paper's), triangle_leader, pair, "
                        "square, a user cluster (registered, of a plugin or of an installed package), or "
                        "{name: polygon, n: 6} for a definition sized by its number of robots")
    physics_rate: float = number(100.0, "Hz", "rate of the world simulation, at least tracker.rate: each "
                                 "control tick is integrated in ceil(physics_rate / tracker.rate) sub-steps",
                                 sign="positive", high=MAX_RATE)
    robots: RobotParams = dataclasses.field(default=RobotParams(), metadata=_doc("the robots: model, limits"))
    target: WaypointPath | None = dataclasses.field(
        default=None, metadata=_doc("the target's path; required for every mission type except move"))
    obstacles: tuple[Obstacle, ...] = dataclasses.field(
        default=(), metadata=_doc("static or moving obstacles, each with its own avoidance field"))
    tracker: TrackerParams = dataclasses.field(default=TrackerParams(),
                                               metadata=_doc("the measurement system"))
    mission: MissionSpec = dataclasses.field(metadata=_doc("what the cluster is asked to do"))
    avoidance: AvoidanceParams = dataclasses.field(
        default=AvoidanceParams(), metadata=_doc("potential-field avoidance (eqs. 27-30) and the "
                                                 "local-minimum escape"))
    reshape: ReshapeParams = dataclasses.field(
        default=ReshapeParams(),
        metadata=_doc("cluster-level reshaping: the formation turns and scales to pass what it cannot pass "
                      "as it is"))
    safety: SafetyParams = dataclasses.field(
        default=SafetyParams(),
        metadata=_doc("the safety filter: bodies apart, robots out of the avoidance regions"))
    control: ControlParams = dataclasses.field(default=ControlParams(),
                                               metadata=_doc("PID gains and controller settings"))
    metrics: MetricsParams = dataclasses.field(default=MetricsParams(),
                                               metadata=_doc("how the run is scored"))
    initial_poses: tuple[tuple[float, float, float], ...] = dataclasses.field(
        metadata=_doc("start poses [x, y, yaw] (m, m, angle), one per robot, robot 1 first"))
    source: str = "<python>"                                 # the file it came from
    cluster_size: int | None = None                          # n, for definitions that take one (polygon)

    def __post_init__(self) -> None:
        validate(self)
        if isinstance(self.plugins, str) or not all(isinstance(p, str) for p in self.plugins):
            raise ParameterError("plugins", "a list of Python files and module names", self.plugins)
        # Files as absolute paths: a worker process (a batch's) loads them wherever it runs.
        object.__setattr__(self, "plugins", load_all(self.plugins))
        if self.physics_rate < self.tracker.rate:
            raise ParameterError("physics_rate", f"at least the tracker rate ({self.tracker.rate:g} Hz)",
                                 self.physics_rate)
        if self.mission.type != "move" and self.target is None:
            raise ParameterError("target", f"a target section (every {self.mission.type} mission follows a "
                                 "target)", None)
        _finite(self, "initial_poses")
        if self.ticks() > MAX_TICKS:
            raise ParameterError("duration", f"at most {MAX_TICKS:,} control ticks (duration × tracker.rate: "
                                 f"at most {MAX_TICKS / self.tracker.rate:g} s at {self.tracker.rate:g} Hz)",
                                 self.duration)
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ParameterError("obstacles", f"at most {MAX_OBSTACLES} obstacles", f"{len(self.obstacles)}")
        gate = self.control.gate_speed
        moving = [("target", self.target.speed if self.target is not None and len(self.target.waypoints) > 1
                   else 0.0)]
        moving += [("obstacles", ob.path.speed if ob.path is not None and len(ob.path.waypoints) > 1
                    else math.hypot(*ob.velocity)) for ob in self.obstacles]
        for name, speed in moving:
            if speed > gate:
                raise ParameterError(name, f"a body no faster than control.gate_speed ({gate:g} m/s), which "
                                     "the controller's outlier gate assumes", f"one at {speed:g} m/s")
        n = self.definition().n_robots
        if len(self.initial_poses) != n or any(len(p) != 3 for p in self.initial_poses):
            raise ParameterError("initial_poses", f"{n} poses (x, y, yaw), one per robot of the "
                                 f"{self.cluster} cluster", self.initial_poses)

    def definition(self) -> ClusterDefinition:
        """The mission's cluster definition (``cs.cluster(cluster, n=cluster_size)``), its plugins loaded
        first (in a process that has not yet, such as a batch's worker)."""
        from clusterspace.clusters import cluster

        load_all(self.plugins)
        return cluster(self.cluster, n=self.cluster_size)

    def replace(self, **changes: object) -> Mission:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return max(1, math.ceil(self.physics_rate / self.tracker.rate - 1e-9))

    def ticks(self, duration: float | None = None) -> int:
        """Control ticks of a run of ``duration`` s (default the mission's)."""
        return math.floor((self.duration if duration is None else duration) * self.tracker.rate + 1e-9) + 1
