"""The mission description: what the cluster is asked to do (:class:`MissionSpec`), the paths of moving
bodies (:class:`WaypointPath`, with its kernel :func:`path_state`), obstacles, and the whole
:class:`Mission` as read from a mission file (``docs/missions.md``)."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition
from clusterspace.clusters.plugins import load_all
from clusterspace.control.params import ControlParams
from clusterspace.errors import SingularConfigurationError
from clusterspace.missions.types import MISSION_TYPES, MissionType
from clusterspace.parameters import (
    ANGLE,
    COORDINATE,
    MAX_LENGTH,
    MAX_RATE,
    MAX_SPEED,
    MAX_TIME,
    MIN_POSITIVE,
    POINT,
    Items,
    ParameterError,
    Spec,
    angle,
    check,
    choice,
    field_spec,
    integer,
    items,
    number,
    parameters_doc,
    spec_of,
    text,
    validate,
)
from clusterspace.parameters import rate as angular_rate
from clusterspace.reshape import ReshapeParams
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.scalars import clip, maximum
from clusterspace.sensing.tracker import TrackerParams

__all__ = ["MAX_TICKS", "MISSION_TYPES", "MetricsParams", "Mission", "MissionSpec", "MissionType", "Obstacle",
           "WaypointPath", "check_spec", "headings_rule", "path_state", "poses_rule", "shape_rule"]

Array = NDArray[np.float64]

#: Control ticks of a run at most (duration × tracker.rate): a recorded run keeps every tick in memory
#: (about 0.5 kB a tick for three robots) and writes it to trajectory.csv and run.mcap.
MAX_TICKS = 1_000_000
#: Waypoints of one path at most (a path is searched by arc length at every tick).
MAX_WAYPOINTS = 10_000
#: Obstacles of a mission at most (each has a field and a filter that every tick evaluates).
MAX_OBSTACLES = 100
#: Plugins of one mission at most.
MAX_PLUGINS = 100

#: A length of a shape (m); a velocity component (m/s).
LENGTH = Spec("number", "", "m", "positive", low=MIN_POSITIVE.value, high=MAX_LENGTH.value,
              why=MAX_LENGTH.why)
VELOCITY = Spec("number", "", "m/s", low=-MAX_SPEED.value, high=MAX_SPEED.value, why=MAX_SPEED.why)
#: A path's waypoints.
POINTS = Items("a list of points [[x, y], ...] (m)", POINT, minimum=1, maximum=MAX_WAYPOINTS)


def _doc(doc: str, **extra: Any) -> dict[str, Any]:
    return {"doc": doc, **extra}


def shape_rule(definition: ClusterDefinition) -> Items:
    """A shape of ``definition``'s cluster: its shape variables by name, lengths positive, angles."""
    names = definition.shape_variables
    return Items(f"a mapping of the shape variables {', '.join(names)}",
                 tuple(ANGLE if definition.units[definition.index(v)] == "rad" else LENGTH for v in names),
                 names=names)


def poses_rule(definition: ClusterDefinition) -> Items:
    """The initial poses of ``definition``'s robots: one [x, y, yaw] per robot."""
    n = definition.n_robots
    pose = (COORDINATE, COORDINATE, ANGLE)
    return Items(f"a list of {n} poses [x, y, yaw] (m, m, rad), one per robot of the {definition.name} "
                 "cluster", tuple(Items(f"a pose [x, y, yaw] (m, m, rad) for robot {i + 1}", pose)
                                  for i in range(n)))


def headings_rule(definition: ClusterDefinition) -> Items:
    """The headings φi of ``definition``'s robots."""
    return Items(f"a list of {definition.n_robots} angles ({', '.join(definition.heading_variables)}; rad or "
                 "e.g. \"60deg\"), one per robot", (ANGLE,) * definition.n_robots)


def check_spec(spec: MissionSpec, definition: ClusterDefinition, robots: RobotParams | None = None,
               prefix: str = "") -> None:
    """Raise :class:`ParameterError` (naming ``<prefix>shape.p``, ...) unless the shapes and headings of
    ``spec`` fit ``definition`` and ``robots``: its shape variables, not singular; headings only for
    holonomic robots, one per robot."""
    if spec.headings is not None and robots is not None and robots.model != "holonomic":
        raise ParameterError(prefix + "headings", "headings only for holonomic robots (a differential-drive "
                             "cluster does not regulate φi)", spec.headings, f"{robots.model} robots")
    for name in ("shape", "final_shape"):
        shape = getattr(spec, name)
        if shape is None:
            continue
        rule = shape_rule(definition)
        check(rule, prefix + name, shape)
        C = np.zeros(definition.size)
        C[[definition.index(v) for v in rule.names]] = shape
        try:
            definition.check_cluster(C)
        except SingularConfigurationError as exc:
            given = ", ".join(f"{v} = {x:g}" for v, x in zip(rule.names, shape, strict=True))
            raise ParameterError(prefix + name, f"a shape that is not singular for the {definition.name} "
                                 "cluster", shape, f"{given} ({exc})") from None
    if spec.headings is not None:
        check(headings_rule(definition), prefix + "headings", spec.headings)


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
class MetricsParams:
    """How a run is scored."""

    transient: float = number(0.0, "s", "ticks with t < transient are left out of the tracking and RMS "
                              "statistics; less than the duration", sign="non-negative", high=MAX_TIME)
    settling_position: float = number(0.1, "m", "tolerance of the position and length-shape errors for "
                                      "settling_time, deformed_time and recovery_time", sign="positive",
                                      high=MAX_LENGTH)
    settling_angle: float = angle(0.1, "tolerance of the θc and angle-shape errors for the same figures",
                                  sign="positive", high=math.pi, why="π: any angle is within π of another")
    settling_hold: float = number(10.0, "s", "how long the errors must stay inside the tolerances for the "
                                  "formation to count as acquired (settling_time)", sign="positive",
                                  high=MAX_TIME)

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class WaypointPath:
    """A body that waits at its first waypoint until ``start_time``, then moves through the waypoints at
    constant ``speed`` and stops at the last one. One waypoint: a static body."""

    waypoints: tuple[tuple[float, float], ...] = items(
        dataclasses.MISSING, POINTS, "list of [x, y] (m), at least one: the body waits at the first until "
        "`start_time`, moves through them at `speed` and stops at the last; one waypoint is a static body")
    speed: float = number(None, "m/s", "speed along the waypoints; required with two or more (a single "
                          "waypoint is a static body)", sign="positive", low=MIN_POSITIVE, high=MAX_SPEED)
    start_time: float = number(0.0, "s", "when the body leaves its first waypoint", sign="non-negative",
                               high=MAX_TIME)

    def __post_init__(self) -> None:
        validate(self)
        if self.speed is None and len(self.waypoints) > 1:
            raise ParameterError("speed", "a positive number (m/s) for a path with several waypoints", None)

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
        path_states(points, s, float(self.speed or 0.0), float(self.start_time),
                    np.ascontiguousarray(times.ravel()), out)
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
    position: tuple[float, float] = items((0.0, 0.0), POINT, "[x, y] (m): position at t = 0")
    velocity: tuple[float, float] = items(
        (0.0, 0.0), Items("a velocity [vx, vy] (m/s)", (VELOCITY, VELOCITY)),
        "[vx, vy] (m/s): constant velocity from t = 0")
    path: WaypointPath | None = None

    def __post_init__(self) -> None:
        validate(self)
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


def _typed(default: object, field: Any) -> Any:
    """A field that only some mission types take (:attr:`MissionType.keys`): None unless given; a type that
    takes it and is given none gets ``default``."""
    return dataclasses.field(default=None, metadata={**field.metadata, "default": default})


#: What a mission names a type by; the keys only some types take.
_GOAL = Items("a goal {xc, yc, thetac} (m, m, angle)", (COORDINATE, COORDINATE, ANGLE),
              names=("xc", "yc", "thetac"))
_TYPED = frozenset(key for kind in MISSION_TYPES.values() for key in kind.keys)


@dataclasses.dataclass(frozen=True)
class MissionSpec:
    """What the cluster is asked to do: a Table I mission (or ``move``) and its parameters. A key of
    another type (:attr:`MissionType.keys`) is an error; one of this type left out takes its default."""

    type: str = choice(dataclasses.MISSING, tuple(MISSION_TYPES), "the mission type")
    # mypy's dataclass plugin knows only dataclasses.field(): it reads choice(MISSING, ...) as a default
    shape: tuple[float, ...] = dataclasses.field(  # type: ignore[misc]
        metadata=_doc("the formation: a mapping of the cluster's shape variables (lengths in m, angles), in "
                      "its order; a singular shape is rejected"))
    orientation: float = angle(0.0, "θc, clockwise from +y: the constant θc (escort, entrapment), θ0 of "
                               "θc = θ0 + ω t (patrol), θc until the target is first known to move "
                               "(oriented_escort), the default of goal.thetac (move)")
    rate: float = angular_rate(None, "ω in θc = θ0 + ω t, non-zero, either sign; positive ω turns the "
                               "formation clockwise seen from above")
    final_shape: tuple[float, ...] | None = dataclasses.field(
        default=None, metadata=_doc("the shape to contract (or expand) to, a mapping like `shape`"))
    contract_time: float | None = number(None, "s", "how long the change from `shape` to `final_shape` takes",
                                         sign="positive", low=MIN_POSITIVE, high=MAX_TIME)
    contract_start: float = _typed(0.0, number(None, "s", "when the change starts (time since the start of "
                                               "the run)", sign="non-negative", high=MAX_TIME))
    goal: tuple[float, float, float] | None = items(
        None, _GOAL, "(xc, yc, θc) of the goal (m, m, angle); θc is commanded from t = 0")
    waypoints: tuple[tuple[float, float], ...] | None = items(
        None, POINTS, "centroid waypoints [[x, y], ...] (m) followed at `speed`, before the goal if one is "
        "given")
    speed: float | None = number(None, "m/s", "speed of the desired centroid along the path; without it the "
                                 "desired centroid jumps to the goal at t = 0", sign="positive",
                                 low=MIN_POSITIVE, high=MAX_SPEED)
    headings: tuple[float, ...] | None = dataclasses.field(
        default=None, metadata=_doc("holonomic robots only: the desired φi = θi + θc of every robot "
                                    "(angles)"))
    min_speed: float = _typed(0.02, number(None, "m/s", "below this estimated target speed θc is held",
                                           sign="positive", low=MIN_POSITIVE, high=MAX_SPEED))
    turn_rate: float = _typed(math.radians(10.0), angular_rate(
        None, "the desired θc turns toward the target's heading at most this fast", sign="positive",
        low=MIN_POSITIVE))

    def __post_init__(self) -> None:
        validate(self)
        kind = self.kind
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in kind.keys and value is None and "default" in field.metadata:
                object.__setattr__(self, field.name, field.metadata["default"])
            elif field.name in _TYPED and field.name not in kind.keys and value is not None:
                takers = " or ".join(t.name for t in MISSION_TYPES.values() if field.name in t.keys)
                raise ParameterError(field.name, f"this key only in {takers} missions", value,
                                     f"it in {kind.article()} mission")
        for name in kind.required:
            if getattr(self, name) is None:
                field = next(f for f in dataclasses.fields(self) if f.name == name)
                spec = spec_of(field)
                raise ParameterError(name, spec.expected if spec else field.metadata["doc"], None)
        if not kind.follows_target and self.goal is None and not self.waypoints:
            raise ParameterError("goal", f"a goal {{xc, yc, thetac}} or waypoints for {kind.article()} "
                                 "mission", None, "neither")
        if self.waypoints and self.speed is None:
            raise ParameterError("speed", field_spec(MissionSpec, "speed").expected, None)
        if self.rate == 0:
            raise ParameterError("rate", 'a non-zero angular rate ω (rad/s or e.g. "6deg/s")', self.rate)

    @property
    def kind(self) -> MissionType:
        """The record of its type."""
        return MISSION_TYPES[self.type]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Mission:
    """Everything a run needs, as parsed from a mission file (see ``docs/missions.md``).

    A ``Mission`` built in Python obeys every rule a mission file does: a field out of its range, or fields
    that disagree, raise :class:`~clusterspace.parameters.ParameterError` naming the field (its dotted path).
    The parameters below are the fields' specs (:func:`clusterspace.parameters.parameters_doc`).
    """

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
    plugins: tuple[str, ...] = items(
        (), Items("a list of Python files and module names that register clusters", Spec("text", ""),
                  maximum=MAX_PLUGINS),
        "Python files (absolute paths) and modules to import before the cluster is looked up: they register "
        "user clusters (clusterspace.clusters.plugins)")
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
        """The rules that tie sections together, in the order a mission file states them: the tracker and
        the physics, the robots, the mission, the target, the obstacles, the scoring."""
        validate(self)
        # Files as absolute paths: a worker process (a batch's) loads them wherever it runs.
        object.__setattr__(self, "plugins", load_all(self.plugins))
        if self.physics_rate < self.tracker.rate:
            raise ParameterError("physics_rate", f"at least the tracker rate ({self.tracker.rate:g} Hz)",
                                 self.physics_rate)
        definition = self.definition()
        check(poses_rule(definition), "initial_poses", self.initial_poses)
        spec = self.mission
        check_spec(spec, definition, self.robots, "mission.")
        if spec.kind.follows_target and self.target is None:
            raise ParameterError("target", f"a target section (every {spec.type} mission follows a target)",
                                 None, "nothing")
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ParameterError("obstacles", "a list of obstacles (each a mapping with position, detection, "
                                 f"avoidance, ...), at most {MAX_OBSTACLES}", self.obstacles,
                                 f"{len(self.obstacles)} items")
        gate = self.control.gate_speed
        paths = [("target", self.target), *((f"obstacles[{i}].path", ob.path)
                                            for i, ob in enumerate(self.obstacles))]
        moving: list[tuple[str, object, float]] = [
            (f"{name}.speed", path.speed, path.speed or 0.0) for name, path in paths
            if path is not None and len(path.waypoints) > 1]   # one waypoint: a static body
        moving += [(f"obstacles[{i}].velocity", ob.velocity, math.hypot(*ob.velocity))
                   for i, ob in enumerate(self.obstacles) if ob.path is None]
        for name, value, speed in moving:
            if speed > gate:
                raise ParameterError(name, f"a body no faster than control.gate_speed ({gate:g} m/s), which "
                                     "the controller's outlier gate assumes", value)
        expected = self.tick_limit(self.duration)
        if expected is not None:
            raise ParameterError("duration", expected, self.duration)
        if not self.metrics.transient < self.duration:
            raise ParameterError("metrics.transient", f"less than the duration ({self.duration:g} s)",
                                 self.metrics.transient)
        contact = 2.0 * self.robots.radius
        for i, (x, y, _) in enumerate(self.initial_poses):
            for j, (u, v, _) in enumerate(self.initial_poses[:i]):
                if math.hypot(x - u, y - v) < contact:
                    raise ParameterError(f"initial_poses[{i}]", f"robots whose bodies do not overlap at the "
                                         f"start: at least 2 · robots.radius = {contact:g} m from robot "
                                         f"{j + 1}", self.initial_poses[i],
                                         f"{math.hypot(x - u, y - v):.3g} m from it")

    def definition(self) -> ClusterDefinition:
        """The mission's cluster definition (``cs.cluster(cluster, n=cluster_size)``).

        Its plugins are loaded first (in a process that has not yet, such as a batch's worker).

        Returns
        -------
        ClusterDefinition
            The definition of :attr:`cluster`.
        """
        from clusterspace.clusters import cluster

        load_all(self.plugins)
        return cluster(self.cluster, n=self.cluster_size)

    def replace(self, **changes: object) -> Mission:
        """A copy with some fields changed (``dataclasses.replace``), checked by the same rules.

        Parameters
        ----------
        **changes : object
            New values of fields, by name.

        Returns
        -------
        Mission
            The new mission.

        Raises
        ------
        clusterspace.parameters.ParameterError
            When the new mission breaks a rule.
        """
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return max(1, math.ceil(self.physics_rate / self.tracker.rate - 1e-9))

    def tick_limit(self, duration: float) -> str | None:
        """The rule on the number of control ticks that a run of ``duration`` s breaks, if any.

        The rule of ``duration``, of ``--duration`` and of ``simulate(duration=)``: at most
        :data:`MAX_TICKS` ticks.

        Parameters
        ----------
        duration : float
            A run's duration (s).

        Returns
        -------
        str or None
            None when the run has at most :data:`MAX_TICKS` ticks, else the rule it breaks, in words.
        """
        if self.ticks(duration) <= MAX_TICKS:
            return None
        return (f"at most {MAX_TICKS:,} control ticks (duration × tracker.rate: at most "
                f"{MAX_TICKS / self.tracker.rate:g} s at {self.tracker.rate:g} Hz)")

    def ticks(self, duration: float | None = None) -> int:
        """Control ticks of a run of ``duration`` s.

        Parameters
        ----------
        duration : float, optional
            The run's duration (s); default the mission's.

        Returns
        -------
        int
            ``floor(duration · tracker.rate) + 1``.
        """
        return math.floor((self.duration if duration is None else duration) * self.tracker.rate + 1e-9) + 1


# The constructor's parameters, from the fields' specs: each meaning is written once.
Mission.__doc__ = "\n\n".join([
    inspect.cleandoc(Mission.__doc__ or ""),
    parameters_doc(Mission, source="The file it came from (``\"<python>\"`` for one built in Python)",
                   cluster_size="n, for definitions that take one (polygon)"),
    "Raises\n------\nclusterspace.parameters.ParameterError\n    For a field that breaks its spec or a rule "
    "tying fields together (a ``ValueError``)."])
