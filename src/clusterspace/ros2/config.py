"""``bridge.yaml``: how a mission's bodies map onto ROS 2 topics, and the bridge's safety settings.

The same strict rules as mission files (:mod:`clusterspace.io.missions`): an unknown or misspelled key, a
wrong type or a bad value raises :class:`~clusterspace.errors.MissionError` with one line
``<file>: <dotted.key>: expected <what>, got <what was found>``. Every key is optional; see
``docs/ros2.md`` for the file and :func:`default_bridge_config` for the defaults::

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
from collections.abc import Sequence
from pathlib import Path

from clusterspace.io.reader import Place, Section, as_list, load_yaml, point, read_text
from clusterspace.missions import Mission
from clusterspace.ros2.transport import MIDDLEWARES, Transport, check_endpoints, default_domain_id
from clusterspace.ros2.wire import POSE_TYPES, WireError, fully_qualified

__all__ = ["BodyTopics", "BridgeConfig", "Gates", "Watchdog", "check_run", "default_bridge_config",
           "load_bridge_config", "parse_bridge_config"]

_TOP_KEYS = ("transport", "ros", "zenoh", "robots", "target", "obstacles", "estop_topic", "monitoring",
             "watchdog", "gates")
_ROS_KEYS = ("domain_id", "humble", "namespace", "node_name")
_ZENOH_KEYS = ("mode", "connect", "listen", "config_file")
_ROBOT_KEYS = ("pose_topic", "pose_type", "cmd_vel_topic")
_BODY_KEYS = ("pose_topic", "pose_type")
_MONITORING_KEYS = ("cluster_topic", "desired_topic")
_WATCHDOG_KEYS = ("pose_timeout", "max_lag")
_GATES_KEYS = ("workspace", "max_clock_offset")


@dataclasses.dataclass(frozen=True)
class BodyTopics:
    """The topics of one tracked body: where its pose is published, and (robots) its command topic."""

    pose_topic: str                  # fully qualified, e.g. /robot1/odom
    pose_type: str = "nav_msgs/msg/Odometry"
    cmd_vel_topic: str | None = None  # robots: geometry_msgs/msg/Twist commands


@dataclasses.dataclass(frozen=True)
class Watchdog:
    """When the bridge stops every robot (zero Twist)."""

    pose_timeout: float = 0.5  # s: any robot, target or obstacle pose older than this (wall clock)
    max_lag: float = 0.2       # s: a control tick whose commands are ready this late (the loop fell behind)


@dataclasses.dataclass(frozen=True)
class Gates:
    """Which poses the bridge takes; any other is dropped (and counted) before it reaches the controller,
    and the watchdog sees that body's pose age grow. The speed gate is the mission's (see
    :func:`clusterspace.ros2.bridge.run_bridge`)."""

    #: ((x_min, y_min), (x_max, y_max)) m: poses outside are dropped
    workspace: tuple[tuple[float, float], tuple[float, float]] = ((-1e4, -1e4), (1e4, 1e4))
    #: s: a pose stamped further ahead of this computer's clock, or older than watchdog.pose_timeout by
    #: more, is dropped; None: stamps are not compared with the clock (only with each other)
    max_clock_offset: float | None = 1.0


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """A parsed ``bridge.yaml``."""

    transport: Transport
    robots: tuple[BodyTopics, ...]
    target: BodyTopics | None
    obstacles: tuple[BodyTopics, ...] = ()
    namespace: str = "/"
    node_name: str = "clusterspace_bridge"
    estop_topic: str = "/clusterspace/estop"
    cluster_topic: str = "/clusterspace/cluster_state"
    desired_topic: str = "/clusterspace/desired_state"
    watchdog: Watchdog = Watchdog()
    gates: Gates = Gates()
    source: str = "<defaults>"

    @property
    def bodies(self) -> tuple[BodyTopics, ...]:
        """Every tracked body's topics: the robots, then the target (if any), then the obstacles."""
        return (*self.robots, *([self.target] if self.target else []), *self.obstacles)


def default_bridge_config(mission: Mission, transport: Transport | None = None) -> BridgeConfig:
    """The topics used without a bridge.yaml: ``/robot<i>/odom`` (Odometry) and ``/robot<i>/cmd_vel``
    for robot i = 1..n, ``/target/odom`` and ``/obstacle<j>/odom``."""
    return BridgeConfig(
        transport=transport or Transport(domain_id=default_domain_id()),
        robots=tuple(BodyTopics(f"/robot{i}/odom", cmd_vel_topic=f"/robot{i}/cmd_vel")
                     for i in range(1, len(mission.initial_poses) + 1)),
        target=BodyTopics("/target/odom") if mission.target is not None else None,
        obstacles=tuple(BodyTopics(f"/obstacle{j}/odom") for j in range(1, len(mission.obstacles) + 1)))


def _topic(sec: Section, key: str, namespace: str, default: str | None = None) -> str:
    value = sec.string(key, default=default)
    try:
        return fully_qualified(value, namespace)
    except WireError as exc:
        raise sec.at(key).problem(str(exc)) from None


def _endpoints(sec: Section, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    if not sec.has(key):
        return default
    expected = "a list of Zenoh endpoints like [tcp/localhost:7447]"
    raw = sec.data[key]
    items = as_list([raw] if isinstance(raw, str) else raw, sec.at(key), expected, maximum=100)
    for i, item in enumerate(items):
        if not isinstance(item, str):
            raise sec.at(key).child(i).bad("an endpoint like tcp/localhost:7447", item)
        try:
            check_endpoints([item], key)
        except WireError as exc:
            raise sec.at(key).child(i).problem(str(exc)) from None
    return tuple(str(item) for item in items)


def _gates(sec: Section, mission: Mission) -> Gates:
    """The ``gates`` section; the workspace must hold the mission's own poses, target and obstacles."""
    default = Gates()
    workspace = default.workspace
    if sec.has("workspace"):
        expected = "[[x_min, y_min], [x_max, y_max]] (m)"
        corners = as_list(sec.data["workspace"], sec.at("workspace"), expected, length=2)
        (x0, y0), (x1, y1) = (point(corner, sec.at("workspace").child(i), expected)
                              for i, corner in enumerate(corners))
        if not (x0 < x1 and y0 < y1):
            raise sec.at("workspace").bad(f"{expected} with x_min < x_max and y_min < y_max",
                                          sec.data["workspace"])
        workspace = ((x0, y0), (x1, y1))
    points = [p[:2] for p in mission.initial_poses]
    if mission.target is not None:
        points += list(mission.target.waypoints)
    points += [ob.position for ob in mission.obstacles]
    (x0, y0), (x1, y1) = workspace
    for x, y in points:
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise sec.at("workspace").error(f"a workspace that holds the mission's poses, target and "
                                            f"obstacles "
                                            f"({expected.split(' (')[0]})", f"[{x:g}, {y:g}] outside it")
    offset = default.max_clock_offset
    if sec.has("max_clock_offset"):
        offset = None if sec.data["max_clock_offset"] is None else sec.number(
            "max_clock_offset", "s", sign="non-negative", high=86400.0)
    return Gates(workspace=workspace, max_clock_offset=offset)


def _body(sec: Section, namespace: str, default: BodyTopics, robot: bool) -> BodyTopics:
    kind = sec.choice("pose_type", tuple(POSE_TYPES), default="odometry")
    return BodyTopics(
        pose_topic=_topic(sec, "pose_topic", namespace, default.pose_topic),
        pose_type=POSE_TYPES[kind],
        cmd_vel_topic=_topic(sec, "cmd_vel_topic", namespace, default.cmd_vel_topic) if robot else None)


def _bodies(sec: Section, key: str, count: int, what: str, namespace: str,
            defaults: Sequence[BodyTopics], robot: bool) -> tuple[BodyTopics, ...]:
    if not sec.has(key):
        return tuple(defaults)
    expected = f"a list of {count} {what} (the mission has {count})"
    items = as_list(sec.data[key], sec.at(key), expected, length=count)
    keys = _ROBOT_KEYS if robot else _BODY_KEYS
    return tuple(_body(Section(item, sec.at(key).child(i), keys), namespace, defaults[i], robot)
                 for i, item in enumerate(items))


def _config(data: object, file: str, mission: Mission) -> BridgeConfig:
    top = Place(file, "")
    sec = Section({} if data is None else data, top, _TOP_KEYS)
    middleware = sec.choice("transport", MIDDLEWARES, default=MIDDLEWARES[0])
    ros = sec.section("ros", _ROS_KEYS)
    domain = ros.integer("domain_id", default=default_domain_id())
    if domain > 232:
        raise ros.at("domain_id").bad("a ROS domain id 0..232", domain)
    namespace = ros.string("namespace", default="/")
    try:
        fully_qualified("x", namespace)
    except WireError as exc:
        raise ros.at("namespace").problem(str(exc)) from None
    node_name = ros.string("node_name", default="clusterspace_bridge")
    if not node_name.isidentifier() or not node_name.isascii():
        raise ros.at("node_name").bad("a node name (letters, digits and _)", node_name)

    z = sec.section("zenoh", _ZENOH_KEYS)
    d = Transport()
    config_file = None
    if z.has("config_file") and z.data["config_file"] is not None:
        config_file = z.string("config_file")
        path = Path(file).parent / config_file   # relative to bridge.yaml (an absolute path stays)
        if not path.is_file():
            raise z.at("config_file").bad("an existing Zenoh JSON5 configuration file", config_file)
        config_file = os.fspath(path)
    humble = ros.boolean("humble", default=False)
    if humble and middleware == "dds":
        raise ros.at("humble").bad("false with transport: dds (DDS names carry no type hashes; the same "
                                   "messages reach Humble robots)", True)
    transport = Transport(domain_id=domain, middleware=middleware, humble=humble,
                          mode=z.choice("mode", ("peer", "client"), default="peer"),
                          connect=_endpoints(z, "connect", d.connect),
                          listen=_endpoints(z, "listen", d.listen),
                          config_file=config_file)

    defaults = default_bridge_config(mission, transport)
    robots = _bodies(sec, "robots", len(defaults.robots), "robots", namespace, defaults.robots, robot=True)
    target = None
    if mission.target is not None:
        target = _body(sec.section("target", _BODY_KEYS), namespace, BodyTopics("/target/odom"), robot=False)
    elif sec.has("target"):
        raise sec.at("target").bad(f"no target (the {mission.mission.type} mission has none)",
                                   sec.data["target"])
    obstacles = _bodies(sec, "obstacles", len(mission.obstacles), "obstacles", namespace,
                        defaults.obstacles, robot=False)
    mon = sec.section("monitoring", _MONITORING_KEYS)
    wd = sec.section("watchdog", _WATCHDOG_KEYS)
    gates = _gates(sec.section("gates", _GATES_KEYS), mission)
    w = Watchdog()
    return BridgeConfig(
        transport=transport, robots=robots, target=target, obstacles=obstacles, namespace=namespace,
        node_name=node_name, estop_topic=_topic(sec, "estop_topic", namespace, defaults.estop_topic),
        cluster_topic=_topic(mon, "cluster_topic", namespace, defaults.cluster_topic),
        desired_topic=_topic(mon, "desired_topic", namespace, defaults.desired_topic),
        watchdog=Watchdog(**{key: wd.number(key, "s", sign="positive", default=getattr(w, key), low=1e-3,
                                            high=3600.0) for key in _WATCHDOG_KEYS}),
        gates=gates, source=file)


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
