"""``bridge.yaml``: how a mission's bodies map onto ROS 2 topics, and the bridge's safety settings.

Each section of the file is a parameter object (:class:`Ros`, :class:`Zenoh`, :class:`Topics`,
:class:`Monitoring`, :class:`Watchdog`, :class:`Gates`; the whole file :class:`BridgeFile`), read by the
same reader as mission files (:func:`clusterspace.io.reader.read`): an unknown or misspelled key, a wrong
type or a bad value raises :class:`~clusterspace.errors.MissionError` with one line
``<file>: <dotted.key>: expected <what>, got <what was found>``. Every key is optional; ``docs/ros2.md``
lists them (a test checks its tables against these fields). :meth:`BridgeFile.resolve` turns a file into
the :class:`BridgeConfig` of one mission: its robots' topics, fully qualified, and the
:class:`~clusterspace.ros2.transport.Transport`::

    transport: zenoh              # or dds (rclpy: the dds extra); zenoh: applies to zenoh only
    ros: {domain_id: 0, humble: false, namespace: /, node_name: clusterspace_bridge}
    zenoh: {mode: peer, connect: [tcp/localhost:7447], listen: [tcp/localhost:0], config_file: null}
    robots:                       # one per robot, in the mission's order
      - {pose_topic: /robot1/odom, pose_type: odometry, cmd_vel_topic: /robot1/cmd_vel}
    target: {pose_topic: /target/odom, pose_type: odometry}
    obstacles: [{pose_topic: /obstacle1/odom, pose_type: odometry}]
    estop_topic: /clusterspace/estop
    monitoring: {cluster_topic: /clusterspace/cluster_state, desired_topic: /clusterspace/desired_state}
    watchdog: {pose_timeout: 0.5, max_lag: 0.2}
    gates: {workspace: [[-10000, -10000], [10000, 10000]], max_clock_offset: 1.0}
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

from clusterspace.io.reader import Place, Section, as_list, load_yaml, read, read_text
from clusterspace.missions import Mission
from clusterspace.parameters import (
    MAX_TIME,
    MIN_POSITIVE,
    POINT,
    Items,
    ParameterError,
    Spec,
    choice,
    flag,
    integer,
    items,
    number,
    text,
    validate,
)
from clusterspace.ros2.transport import (
    ENDPOINT,
    MIDDLEWARES,
    ZENOH_MODES,
    Transport,
    check_endpoints,
    default_domain_id,
    load_zenoh_file,
)
from clusterspace.ros2.wire import POSE_TYPES, WireError, fully_qualified

__all__ = ["BodyTopics", "BridgeConfig", "BridgeFile", "Gates", "Monitoring", "Ros", "Topics", "Watchdog",
           "Zenoh", "check_run", "default_bridge_config", "load_bridge_config", "parse_bridge_config"]

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_TOPIC_WORDS = "a ROS topic name (letters, digits, _ and / separators, e.g. /robot1/odom)"


def _topic(default: str | None, doc: str) -> Any:
    """A field that holds a ROS topic name."""
    return text(default, doc, pattern=rf"/?{_NAME}(/{_NAME})*", words=_TOPIC_WORDS)

_DEFAULT = Transport()


@dataclasses.dataclass(frozen=True)
class Ros:
    """``ros``: the ROS 2 graph the bridge joins."""

    domain_id: int | None = integer(None, "ROS_DOMAIN_ID (default: the environment's, else 0)", high=232,
                                    words="a ROS domain id 0..232", why="ROS 2 has 233 domains, 0 to 232")
    humble: bool = flag(False, "true: rmw_zenoh's Humble wire format (zenoh only)")
    namespace: str = text("/", "of the bridge node and of relative topic names", pattern=rf"/|(/{_NAME})+",
                          words="a namespace like / or /fleet")
    node_name: str = text("clusterspace_bridge", "the bridge node's name", pattern=_NAME,
                          words="a node name (letters, digits and _)")

    def __post_init__(self) -> None:
        validate(self)


_ENDPOINTS = Items("a list of Zenoh endpoints like [tcp/localhost:7447]",
                   Spec("text", "", words="an endpoint like tcp/localhost:7447"), maximum=100, one=True)


@dataclasses.dataclass(frozen=True)
class Zenoh:
    """``zenoh``: the Zenoh session (zenoh only)."""

    mode: str = choice(_DEFAULT.mode, ZENOH_MODES, "peer (rmw_zenoh's default) or client")
    connect: tuple[str, ...] = items(_DEFAULT.connect, _ENDPOINTS, "the router (a list, or one endpoint)")
    listen: tuple[str, ...] = items(_DEFAULT.listen, _ENDPOINTS,
                                    "peers: where other peers reach this session")
    config_file: str | None = text(None, "a Zenoh JSON5 file instead (relative to bridge.yaml): it replaces "
                                   "mode, connect and listen", null="no file")

    def __post_init__(self) -> None:
        validate(self)
        for key in ("connect", "listen"):
            for i, endpoint in enumerate(getattr(self, key)):
                try:
                    check_endpoints([endpoint], key)
                except WireError:
                    raise ParameterError(f"{key}[{i}]", ENDPOINT, endpoint) from None


@dataclasses.dataclass(frozen=True)
class Topics:
    """A body's entry of ``robots``, ``target`` or ``obstacles``; a topic left out is the body's default,
    a relative one is put under ``ros.namespace``."""

    pose_topic: str | None = _topic(None, "its pose (default /robot<i>/odom, /target/odom, "
                                    "/obstacle<j>/odom)")
    pose_type: str = choice("odometry", tuple(POSE_TYPES), "`odometry` (nav_msgs/msg/Odometry) or "
                            "`pose_stamped` (geometry_msgs/msg/PoseStamped)")
    cmd_vel_topic: str | None = _topic(None, "robots only: its geometry_msgs/msg/Twist commands "
                                       "(default /robot<i>/cmd_vel)")

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class Monitoring:
    """``monitoring``: where the bridge publishes the measured and desired cluster state
    (std_msgs/msg/Float64MultiArray)."""

    cluster_topic: str = _topic("/clusterspace/cluster_state", "the measured cluster state")
    desired_topic: str = _topic("/clusterspace/desired_state", "the desired cluster state")

    def __post_init__(self) -> None:
        validate(self)


_WATCHED = "a tick is 1 ms at the fastest control rate, and an hour without a pose is no watchdog"


@dataclasses.dataclass(frozen=True)
class Watchdog:
    """``watchdog``: when the bridge stops every robot (zero Twist)."""

    pose_timeout: float = number(0.5, "s", "stop every robot when any robot, target or obstacle pose is "
                                 "older (wall clock)", sign="positive", low=MIN_POSITIVE, high=3600.0,
                                 why=_WATCHED)
    max_lag: float = number(0.2, "s", "stop every robot when a control tick publishes this late (the "
                            "controller fell behind)", sign="positive", low=MIN_POSITIVE, high=3600.0,
                            why=_WATCHED)

    def __post_init__(self) -> None:
        validate(self)


_WORKSPACE = Items("[[x_min, y_min], [x_max, y_max]] (m)", (POINT, POINT))


@dataclasses.dataclass(frozen=True)
class Gates:
    """``gates``: which poses the bridge takes; any other is dropped (and counted) before it reaches the
    controller, and the watchdog sees that body's pose age grow. The speed gate is the mission's (see
    :func:`clusterspace.ros2.bridge.run_bridge`)."""

    workspace: tuple[tuple[float, float], tuple[float, float]] = items(
        ((-1e4, -1e4), (1e4, 1e4)), _WORKSPACE, "poses outside are dropped; it must hold the mission's "
        "poses, target and obstacles")
    max_clock_offset: float | None = number(
        1.0, "s", "a pose stamped further ahead of this computer's clock, or older than "
        "watchdog.pose_timeout by more, is dropped", sign="non-negative", high=MAX_TIME,
        null="stamps are not compared with the clock (only with each other)")

    def __post_init__(self) -> None:
        validate(self)
        (x0, y0), (x1, y1) = self.workspace
        if not (x0 < x1 and y0 < y1):
            raise ParameterError("workspace", f"{_WORKSPACE.words} with x_min < x_max and y_min < y_max",
                                 self.workspace)


@dataclasses.dataclass(frozen=True)
class BodyTopics:
    """The topics of one tracked body: where its pose is published, and (robots) its command topic."""

    pose_topic: str                  # fully qualified, e.g. /robot1/odom
    pose_type: str                   # e.g. nav_msgs/msg/Odometry
    cmd_vel_topic: str | None        # robots: geometry_msgs/msg/Twist commands


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """A ``bridge.yaml`` for one mission: every name fully qualified (:meth:`BridgeFile.resolve`)."""

    transport: Transport
    robots: tuple[BodyTopics, ...]
    target: BodyTopics | None
    obstacles: tuple[BodyTopics, ...]
    namespace: str
    node_name: str
    estop_topic: str
    cluster_topic: str
    desired_topic: str
    watchdog: Watchdog
    gates: Gates
    source: str = "<defaults>"

    @property
    def bodies(self) -> tuple[BodyTopics, ...]:
        """Every tracked body's topics: the robots, then the target (if any), then the obstacles."""
        return (*self.robots, *([self.target] if self.target else []), *self.obstacles)


def _doc(doc: str) -> dict[str, Any]:
    return {"doc": doc}


@dataclasses.dataclass(frozen=True)
class BridgeFile:
    """A ``bridge.yaml``: every key optional."""

    transport: str = choice(MIDDLEWARES[0], MIDDLEWARES, "`zenoh` or `dds` (docs/ros2.md, section 4); "
                            "--transport overrides")
    ros: Ros = dataclasses.field(default=Ros(), metadata=_doc("the ROS 2 graph"))
    zenoh: Zenoh = dataclasses.field(default=Zenoh(), metadata=_doc("the Zenoh session (zenoh only)"))
    robots: tuple[Topics, ...] | None = dataclasses.field(
        default=None, metadata=_doc("one entry per robot, in the mission's order"))
    target: Topics | None = dataclasses.field(default=None, metadata=_doc("missions with a target"))
    obstacles: tuple[Topics, ...] | None = dataclasses.field(
        default=None, metadata=_doc("one entry per mission obstacle"))
    estop_topic: str = _topic("/clusterspace/estop", "std_msgs/msg/Bool: true stops every robot until a "
                              "false")
    monitoring: Monitoring = dataclasses.field(default=Monitoring(), metadata=_doc("the monitoring topics"))
    watchdog: Watchdog = dataclasses.field(default=Watchdog(), metadata=_doc("when every robot is stopped"))
    gates: Gates = dataclasses.field(default=Gates(), metadata=_doc("which poses reach the controller"))

    def __post_init__(self) -> None:
        validate(self)
        if self.ros.humble and self.transport == "dds":
            raise ParameterError("ros.humble", "false with transport: dds (DDS names carry no type hashes; "
                                 "the same messages reach Humble robots)", True)

    def resolve(self, mission: Mission, source: str = "<defaults>") -> BridgeConfig:
        """The configuration of this file (``source``) for ``mission``: one robot entry per robot, a target
        only for a mission with one, a workspace that holds the mission, a ``zenoh.config_file`` that exists
        (relative to ``source``); ParameterError naming the key otherwise."""
        for key, count in (("robots", len(mission.initial_poses)), ("obstacles", len(mission.obstacles))):
            given = getattr(self, key)
            if given is not None and len(given) != count:
                raise ParameterError(key, f"a list of {count} {key} (the mission has {count})", given,
                                     f"{len(given)} items")
        if self.target is not None and mission.target is None:
            raise ParameterError("target", f"no target (the {mission.mission.type} mission has none)",
                                 self.target)
        points = [p[:2] for p in mission.initial_poses]
        points += [*(mission.target.waypoints if mission.target is not None else ()),
                   *(ob.position for ob in mission.obstacles)]
        (x0, y0), (x1, y1) = self.gates.workspace
        for x, y in points:
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                raise ParameterError("gates.workspace", "a workspace that holds the mission's poses, target "
                                     "and obstacles ([[x_min, y_min], [x_max, y_max]])", self.gates.workspace,
                                     f"[{x:g}, {y:g}] outside it")
        config_file = self.zenoh.config_file
        if config_file is not None:
            config_file = os.fspath(Path(source).parent / config_file)   # an absolute path stays
            if not Path(config_file).is_file():
                raise ParameterError("zenoh.config_file", "an existing Zenoh JSON5 configuration file",
                                     self.zenoh.config_file)
            if self.transport == "zenoh":
                try:
                    load_zenoh_file(config_file)
                except WireError as exc:
                    raise ParameterError("zenoh.config_file", "a Zenoh JSON5 configuration Zenoh takes",
                                         self.zenoh.config_file, str(exc).split(": ", 1)[-1]) from None
        ns = self.ros.namespace

        def body(topics: tuple[Topics, ...] | Topics | None, i: int, pose: str,
                 cmd: str | None) -> BodyTopics:
            t = (topics[i] if isinstance(topics, tuple) else topics) or Topics()
            return BodyTopics(fully_qualified(t.pose_topic or pose, ns), POSE_TYPES[t.pose_type],
                              fully_qualified(t.cmd_vel_topic or cmd, ns) if cmd is not None else None)

        domain = default_domain_id() if self.ros.domain_id is None else self.ros.domain_id
        transport = Transport(domain_id=domain,
                              middleware=self.transport, humble=self.ros.humble,  # type: ignore[arg-type]
                              mode=self.zenoh.mode, connect=self.zenoh.connect,  # type: ignore[arg-type]
                              listen=self.zenoh.listen, config_file=config_file)
        robots = tuple(body(self.robots, i, f"/robot{i + 1}/odom", f"/robot{i + 1}/cmd_vel")
                       for i in range(len(mission.initial_poses)))
        commands = [r.cmd_vel_topic for r in robots]
        for i, topic in enumerate(commands):
            if topic in commands[:i]:
                raise ParameterError(f"robots[{i}].cmd_vel_topic", "a command topic of this robot's own "
                                     f"(robot {commands.index(topic) + 1} has it)", topic)
        estop = fully_qualified(self.estop_topic, ns)
        if estop in commands:
            raise ParameterError("estop_topic", "a topic of its own (a robot's cmd_vel_topic is not an "
                                 "e-stop)", self.estop_topic)
        return BridgeConfig(
            transport=transport,
            robots=robots,
            target=body(self.target, 0, "/target/odom", None) if mission.target is not None else None,
            obstacles=tuple(body(self.obstacles, j, f"/obstacle{j + 1}/odom", None)
                            for j in range(len(mission.obstacles))),
            namespace=ns, node_name=self.ros.node_name, estop_topic=estop,
            cluster_topic=fully_qualified(self.monitoring.cluster_topic, ns),
            desired_topic=fully_qualified(self.monitoring.desired_topic, ns),
            watchdog=self.watchdog, gates=self.gates, source=source)


def default_bridge_config(mission: Mission, transport: Transport | None = None) -> BridgeConfig:
    """The topics used without a bridge.yaml: ``/robot<i>/odom`` (Odometry) and ``/robot<i>/cmd_vel``
    for robot i = 1..n, ``/target/odom`` and ``/obstacle<j>/odom``."""
    config = BridgeFile().resolve(mission)
    return dataclasses.replace(config, transport=transport) if transport is not None else config


#: The keys of a target's or an obstacle's entry: a robot's but its commands.
_BODY_KEYS = tuple(f.name for f in dataclasses.fields(Topics) if f.name != "cmd_vel_topic")


def _config(data: object, file: str, mission: Mission) -> BridgeConfig:
    sec = Section({} if data is None else data, Place(file, ""),
                  [f.name for f in dataclasses.fields(BridgeFile)])

    def bodies(what: str, count: int, keys: tuple[str, ...]) -> Any:
        def entries(s: Section, key: str) -> tuple[Topics, ...] | None:
            if not s.has(key):
                return None
            listed = as_list(s.data[key], s.at(key), f"a list of {count} {what} (the mission has {count})")
            return tuple(read(Topics, Section(item, s.at(key).child(i), keys))
                         for i, item in enumerate(listed))
        return entries

    bridge = read(BridgeFile, sec, {
        "robots": bodies("robots", len(mission.initial_poses),
                         tuple(f.name for f in dataclasses.fields(Topics))),
        "target": lambda s, k: read(Topics, s.section(k, _BODY_KEYS)) if s.has(k) else None,
        "obstacles": bodies("obstacles", len(mission.obstacles), _BODY_KEYS)})
    with sec.checked(BridgeFile):
        return bridge.resolve(mission, file)  # type: ignore[no-any-return]


def parse_bridge_config(text: str, mission: Mission, source: str = "<string>") -> BridgeConfig:
    """Validate a bridge.yaml given as text, for ``mission`` (it fixes the number of robots)."""
    return _config(load_yaml(text, source), source, mission)


def load_bridge_config(path: str | os.PathLike[str], mission: Mission) -> BridgeConfig:
    """Read and validate a bridge.yaml file for ``mission``; raises ``MissionError`` (one line)."""
    file = os.fspath(path)
    return _config(load_yaml(read_text(Path(file), file, "bridge configuration file"), file), file, mission)


def check_run(config: BridgeConfig, mission: Mission, duration: float | None) -> None:
    """Raise ``ValueError`` unless ``config`` has one robot per robot of ``mission`` and ``duration`` (s,
    None: until stopped) is positive: what the bridge and the fleet both need before they start."""
    if len(config.robots) != len(mission.initial_poses):
        raise ValueError(f"{config.source}: the bridge configuration has {len(config.robots)} robots, the "
                         f"mission {len(mission.initial_poses)}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"--duration must be positive, got {duration}")
