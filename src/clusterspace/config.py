"""Mission files: YAML -> the frozen :class:`~clusterspace.missions.Mission`, with strict validation.

A mission file is a YAML mapping in SI units (see ``src/clusterspace/data/missions/escort.yaml``).
Angles are radians or strings such as ``"60deg"`` / ``"1.2rad"``; angular rates may end in ``/s``
(``"6deg/s"``). Every problem — an unknown or misspelled key, a wrong type, a value out of range, a
singular shape, a missing file — raises :class:`~clusterspace.errors.MissionError` with one line::

    <file>: <dotted.key.path>: expected <what>, got <what was found>

This is the only module that reads mission files; everything it returns is a frozen parameter object.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import importlib.resources
import math
import numbers
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeGuard, TypeVar

import numpy as np
import yaml

from clusterspace.angles import parse_angle
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition, available, cluster
from clusterspace.control import ControlParams, Gains
from clusterspace.errors import MissionError, SingularConfigurationError
from clusterspace.metrics import MetricsParams
from clusterspace.missions import MISSION_TYPES, Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.robots import MODELS, RobotParams
from clusterspace.sensing import TrackerParams

__all__ = ["builtin_missions", "dump_mission", "load_mission", "mission_path", "mission_to_dict",
           "parse_mission"]

_S = TypeVar("_S", bound=str)
Sign = Literal["any", "positive", "non-negative"]
_SIGN_WORDS: dict[Sign, str] = {"any": "a number", "positive": "a positive number",
                                "non-negative": "a non-negative number"}

_TOP_KEYS = ("name", "description", "duration", "seed", "cluster", "physics_rate", "robots", "target",
             "obstacles", "tracker", "mission", "avoidance", "control", "metrics")
_ROBOT_KEYS = ("model", "max_speed", "max_turn_rate", "max_acceleration", "max_angular_acceleration",
               "heading_gain", "allow_reverse", "initial_poses")
_TARGET_KEYS = ("position", "waypoints", "speed", "start_time")
_TRACKER_KEYS = ("rate", "position_noise", "heading_noise", "latency", "dropout", "stale_timeout")
_MISSION_KEYS = ("type", "shape", "orientation", "rate", "final_shape", "contract_time", "contract_start",
                 "goal", "waypoints", "speed", "headings", "min_speed", "turn_rate")
#: Mission keys that only some mission types take.
_MISSION_ONLY: dict[str, tuple[str, ...]] = {
    "rate": ("patrol",),
    "final_shape": ("entrapment",),
    "contract_time": ("entrapment",),
    "contract_start": ("entrapment",),
    "goal": ("move",),
    "waypoints": ("move",),
    "speed": ("move",),
    "min_speed": ("oriented_escort",),
    "turn_rate": ("oriented_escort",),
}
_GOAL_KEYS = ("xc", "yc", "thetac")
_AVOIDANCE_KEYS = ("target", "gain", "margin", "barrier_rate", "robots", "stall_time", "escape")
_FIELD_KEYS = ("detection", "avoidance", "nu", "xi")
_OBSTACLE_KEYS = ("position", "velocity", "waypoints", "speed", "start_time", *_FIELD_KEYS)
_CONTROL_KEYS = ("position", "orientation", "shape", "integral_limit", "derivative_filter",
                 "condition_threshold", "target_process_noise", "estimator_time_constant")
_GAIN_KEYS = ("kp", "ki", "kd")
_METRICS_KEYS = ("transient", "settling_position", "settling_angle", "settling_hold")


# -- reading YAML ------------------------------------------------------------------------------------

class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-3`` as a number (YAML 1.2; YAML 1.1 says string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _check_duplicates(node: yaml.Node, path: str, file: str, visited: set[int] | None = None) -> None:
    """Raise on a key given twice in one mapping (``yaml.safe_load`` would keep the last silently)."""
    visited = set() if visited is None else visited
    if id(node) in visited:  # an alias: already checked (and maybe recursive)
        return
    visited.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen: dict[object, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            child = f"{path}.{key}" if path else str(key)
            line = key_node.start_mark.line + 1
            if key is not None and key in seen:
                raise MissionError(f"{file}: {child}: expected each key once, got it twice "
                                   f"(lines {seen[key]} and {line})")
            if key is not None:
                seen[key] = line
            _check_duplicates(value_node, child, file, visited)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{i}]", file, visited)


def _load_yaml(text: str, file: str) -> object:
    """The document in ``text``; YAML errors become one-line ``MissionError`` with the line."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicates(node, "", file)
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = " ".join(str(exc.problem or exc.context).split())
        if exc.problem and exc.context:
            start = exc.context_mark
            started = f" that starts on line {start.line + 1}" if start is not None and start != mark else ""
            problem += f" ({exc.context}{started})"
        raise MissionError(f"{file}: {where}invalid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise MissionError(f"{file}: invalid YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()


# -- messages and places -----------------------------------------------------------------------------

def _show(value: object, limit: int = 60, depth: int = 0) -> str:
    """A short one-line rendering of a value as written in YAML (``null``, ``true``, ``[1, 2]``)."""
    if depth > 3:
        text = "..."
    elif value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k}: {_show(v, limit, depth + 1)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_show(v, limit, depth + 1) for v in value) + "]"
    else:
        text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _a(word: str) -> str:
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


@dataclasses.dataclass(frozen=True)
class _Place:
    """Where a value sits: the file and its dotted key path (``""`` for the top level)."""

    file: str
    path: str

    def child(self, key: str | int) -> _Place:
        if isinstance(key, int):
            return _Place(self.file, f"{self.path}[{key}]")
        return _Place(self.file, f"{self.path}.{key}" if self.path else key)

    def problem(self, message: str) -> MissionError:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return MissionError(f"{where}: {message}")

    def error(self, expected: str, found: str) -> MissionError:
        return self.problem(f"expected {expected}, got {found}")

    def bad(self, expected: str, value: object) -> MissionError:
        return self.error(expected, _show(value))


@contextlib.contextmanager
def _dataclass_errors(place: _Place) -> Iterator[None]:
    """Turn a parameter dataclass's own ``ValueError`` into a ``MissionError`` at ``place``."""
    try:
        yield
    except MissionError:
        raise
    except ValueError as exc:
        raise place.problem(" ".join(str(exc).split())) from None


# -- values ------------------------------------------------------------------------------------------

def _field_default(cls: Any, name: str) -> Any:
    """The default of field ``name`` of dataclass ``cls`` (for classes with required fields)."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


def _is_number(value: object) -> TypeGuard[numbers.Real]:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _signed(result: float, sign: Sign) -> bool:
    return sign == "any" or (result > 0 if sign == "positive" else result >= 0)


def _number(value: object, place: _Place, sign: Sign, unit: str) -> float:
    expected = f"{_SIGN_WORDS[sign]} ({unit})" if unit else _SIGN_WORDS[sign]
    if not _is_number(value):
        raise place.bad(expected, value)
    result = float(value)
    if not (math.isfinite(result) and _signed(result, sign)):
        raise place.bad(expected, value)
    return result


def _angle(value: object, place: _Place, sign: Sign, rate: bool) -> float:
    try:
        result = parse_angle(value, rate=rate)
    except ValueError as exc:
        raise place.problem(str(exc)) from None
    if not _signed(result, sign):
        kind = "angular rate" if rate else "angle"
        units = '(rad/s or e.g. "6deg/s")' if rate else '(rad or e.g. "60deg")'
        raise place.bad(f"{_a(sign)} {kind} {units}" if sign != "any" else kind, value)
    return result


def _items(value: object, place: _Place, expected: str, length: int | None = None,
           minimum: int = 0) -> list[object]:
    """``value`` as a list (of exactly ``length`` / at least ``minimum`` items)."""
    if not isinstance(value, list | tuple):
        raise place.bad(expected, value)
    if length is not None and len(value) != length:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}: {_show(value)}")
    if len(value) < minimum:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}")
    return list(value)


def _point(value: object, place: _Place) -> tuple[float, float]:
    items = _items(value, place, "a point [x, y] (m)", length=2)
    x, y = (_number(v, place.child(i), "any", "m") for i, v in enumerate(items))
    return x, y


# -- sections ----------------------------------------------------------------------------------------

class _Section:
    """A mapping of a mission file: its place, its allowed keys and typed getters of its values.

    Unknown keys are rejected when the section is made (with a suggestion for a misspelling). Getters
    take ``default=None`` to mean "required".
    """

    def __init__(self, data: object, place: _Place, keys: Sequence[str]) -> None:
        if not isinstance(data, Mapping):
            raise place.bad(f"a mapping with keys {', '.join(keys)}", data)
        for key in data:
            if not isinstance(key, str):
                raise place.bad(f"string keys ({', '.join(keys)})", key)
            if key not in keys:
                close = difflib.get_close_matches(key, keys, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise place.child(key).problem(f"unknown key; {hint}expected one of {', '.join(keys)}")
        self.data: Mapping[str, object] = data
        self.place = place

    def at(self, key: str) -> _Place:
        return self.place.child(key)

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, expected: str) -> object:
        """The raw value of a required key."""
        if key not in self.data:
            raise self.at(key).error(expected, "nothing (this key is required)")
        return self.data[key]

    def section(self, key: str, keys: Sequence[str]) -> _Section:
        """A nested section (empty when absent)."""
        return _Section(self.data.get(key, {}), self.at(key), keys)

    def number(self, key: str, unit: str, *, sign: Sign = "any", default: float | None = None) -> float:
        if default is not None and key not in self.data:
            return default
        expected = f"{_SIGN_WORDS[sign]} ({unit})" if unit else _SIGN_WORDS[sign]
        return _number(self.get(key, expected), self.at(key), sign, unit)

    def angle(self, key: str, *, rate: bool = False, sign: Sign = "any",
              default: float | None = None) -> float:
        if default is not None and key not in self.data:
            return default
        expected = 'an angular rate (rad/s or e.g. "6deg/s")' if rate else 'an angle (rad or e.g. "60deg")'
        return _angle(self.get(key, expected), self.at(key), sign, rate)

    def integer(self, key: str, *, default: int) -> int:
        value = self.data.get(key, default)
        if not isinstance(value, numbers.Integral) or isinstance(value, bool) or int(value) < 0:
            raise self.at(key).bad("a non-negative integer", value)
        return int(value)

    def boolean(self, key: str, *, default: bool) -> bool:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise self.at(key).bad("true or false", value)
        return value

    def string(self, key: str, *, default: str | None = None) -> str:
        if key not in self.data and default is None:
            raise self.at(key).error("a string", "nothing (this key is required)")
        value = self.data.get(key, default)
        if not isinstance(value, str):
            raise self.at(key).bad("a string", value)
        return value

    def choice(self, key: str, choices: tuple[_S, ...], *, default: _S | None = None) -> _S:
        expected = f"one of {', '.join(choices)}"
        if key not in self.data and default is None:
            raise self.at(key).error(expected, "nothing (this key is required)")
        value = self.data.get(key, default)
        if value not in choices:
            close = difflib.get_close_matches(value, choices, n=1) if isinstance(value, str) else []
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.at(key).error(expected, _show(value) + hint)
        return choices[choices.index(value)]

    def points(self, key: str) -> tuple[tuple[float, float], ...]:
        """A list of at least one ``[x, y]`` point (m)."""
        expected = "a list of points [[x, y], ...] (m)"
        items = _items(self.get(key, expected), self.at(key), expected, minimum=1)
        return tuple(_point(v, self.at(key).child(i)) for i, v in enumerate(items))


# -- the sections of a mission file --------------------------------------------------------------------

def _robots(sec: _Section, n_robots: int, cluster_name: str
            ) -> tuple[RobotParams, tuple[tuple[float, float, float], ...]]:
    d = RobotParams()
    with _dataclass_errors(sec.place):
        params = RobotParams(
            model=sec.choice("model", MODELS, default=d.model),
            max_speed=sec.number("max_speed", "m/s", sign="positive", default=d.max_speed),
            max_turn_rate=sec.angle("max_turn_rate", rate=True, sign="positive", default=d.max_turn_rate),
            max_acceleration=sec.number("max_acceleration", "m/s²", sign="positive",
                                        default=d.max_acceleration),
            max_angular_acceleration=sec.angle("max_angular_acceleration", rate=True, sign="positive",
                                               default=d.max_angular_acceleration),
            heading_gain=sec.number("heading_gain", "1/s", sign="positive", default=d.heading_gain),
            allow_reverse=sec.boolean("allow_reverse", default=d.allow_reverse),
        )
    expected = (f"a list of {n_robots} poses [x, y, yaw] (m, m, rad), "
                f"one per robot of the {cluster_name} cluster")
    place = sec.at("initial_poses")
    items = _items(sec.get("initial_poses", expected), place, expected, length=n_robots)
    poses = []
    for i, item in enumerate(items):
        pose = _items(item, place.child(i), f"a pose [x, y, yaw] (m, m, rad) for robot {i + 1}", length=3)
        x, y = (_number(v, place.child(i).child(k), "any", "m") for k, v in enumerate(pose[:2]))
        poses.append((x, y, _angle(pose[2], place.child(i).child(2), "any", rate=False)))
    return params, tuple(poses)


def _target(sec: _Section) -> WaypointPath:
    if sec.has("position") == sec.has("waypoints"):
        raise sec.place.error("either position: [x, y] or waypoints: [[x, y], ...]",
                              "both" if sec.has("position") else "neither")
    if sec.has("position"):
        for key in ("speed", "start_time"):
            if sec.has(key):
                raise sec.at(key).bad("it only with waypoints (a target at a fixed position does not move)",
                                      sec.data[key])
        with _dataclass_errors(sec.place):
            return WaypointPath((_point(sec.get("position", "[x, y] (m)"), sec.at("position")),))
    waypoints = sec.points("waypoints")
    static_speed = None if len(waypoints) > 1 else _field_default(WaypointPath, "speed")
    with _dataclass_errors(sec.place):
        return WaypointPath(
            waypoints=waypoints,
            speed=sec.number("speed", "m/s", sign="positive", default=static_speed),
            start_time=sec.number("start_time", "s", sign="non-negative",
                                  default=_field_default(WaypointPath, "start_time")),
        )


def _tracker(sec: _Section) -> TrackerParams:
    d = TrackerParams()
    dropout = sec.number("dropout", "", default=d.dropout)
    if not 0 <= dropout < 1:
        raise sec.at("dropout").bad("a probability in [0, 1)", sec.data["dropout"])
    with _dataclass_errors(sec.place):
        return TrackerParams(
            rate=sec.number("rate", "Hz", sign="positive", default=d.rate),
            position_noise=sec.number("position_noise", "m", sign="non-negative", default=d.position_noise),
            heading_noise=sec.angle("heading_noise", sign="non-negative", default=d.heading_noise),
            latency=sec.number("latency", "s", sign="non-negative", default=d.latency),
            dropout=dropout,
            stale_timeout=sec.number("stale_timeout", "s", sign="positive", default=d.stale_timeout),
        )


def _shape(value: object, place: _Place, definition: ClusterDefinition) -> tuple[float, ...]:
    """The shape variables of ``definition`` from a mapping; angles parsed, lengths positive, not singular."""
    names = definition.shape_variables
    sec = _Section(value, place, names)
    values = []
    for name in names:
        if definition.units[definition.index(name)] == "rad":
            values.append(sec.angle(name))
        else:
            values.append(sec.number(name, "m", sign="positive"))
    C = np.zeros(definition.size)
    C[[definition.index(name) for name in names]] = values
    try:
        definition.check_cluster(C)
    except SingularConfigurationError as exc:
        given = ", ".join(f"{name} = {v:g}" for name, v in zip(names, values, strict=True))
        raise place.error(f"a shape that is not singular for the {definition.name} cluster",
                          f"{given} ({exc})") from None
    return tuple(values)


def _mission_spec(sec: _Section, definition: ClusterDefinition, robots: RobotParams) -> MissionSpec:
    kind = sec.choice("type", MISSION_TYPES)
    for key, types in _MISSION_ONLY.items():
        if sec.has(key) and kind not in types:
            raise sec.at(key).error(f"this key only in {' or '.join(types)} missions",
                                    f"it in {_a(kind)} mission")
    shape_expected = f"a mapping of the shape variables {', '.join(definition.shape_variables)}"
    shape = _shape(sec.get("shape", shape_expected), sec.at("shape"), definition)
    orientation = sec.angle("orientation", default=0.0)

    rate = _field_default(MissionSpec, "rate")
    if kind == "patrol":
        rate = sec.angle("rate", rate=True)
        if rate == 0:
            raise sec.at("rate").bad('a non-zero angular rate ω (rad/s or e.g. "6deg/s")', sec.data["rate"])

    final_shape = contract_time = None
    if kind == "entrapment":
        final_shape = _shape(sec.get("final_shape", shape_expected + " to contract to"),
                             sec.at("final_shape"), definition)
        contract_time = sec.number("contract_time", "s", sign="positive")

    goal = waypoints = speed = None
    if kind == "move":
        if not (sec.has("goal") or sec.has("waypoints")):
            raise sec.at("goal").error("a goal {xc, yc, thetac} or waypoints for a move mission", "neither")
        if sec.has("goal"):
            g = sec.section("goal", _GOAL_KEYS)
            goal = (g.number("xc", "m"), g.number("yc", "m"), g.angle("thetac", default=orientation))
        if sec.has("waypoints"):
            waypoints = sec.points("waypoints")
        if waypoints is not None or sec.has("speed"):
            speed = sec.number("speed", "m/s", sign="positive")

    headings = None
    if sec.has("headings"):
        if robots.model != "holonomic":
            raise sec.at("headings").error("headings only for holonomic robots (a differential-drive "
                                           "cluster does not regulate φi)", f"{robots.model} robots")
        expected = f"a list of {definition.n_robots} angles φi (rad or e.g. \"60deg\"), one per robot"
        items = _items(sec.data["headings"], sec.at("headings"), expected, length=definition.n_robots)
        headings = tuple(_angle(v, sec.at("headings").child(i), "any", rate=False)
                         for i, v in enumerate(items))

    with _dataclass_errors(sec.place):
        return MissionSpec(
            type=kind,
            shape=shape,
            orientation=orientation,
            rate=rate,
            final_shape=final_shape,
            contract_time=contract_time,
            contract_start=sec.number("contract_start", "s", sign="non-negative",
                                      default=_field_default(MissionSpec, "contract_start")),
            goal=goal,
            waypoints=waypoints,
            speed=speed,
            headings=headings,
            min_speed=sec.number("min_speed", "m/s", sign="positive",
                                 default=_field_default(MissionSpec, "min_speed")),
            turn_rate=sec.angle("turn_rate", sign="positive", rate=True,
                                default=_field_default(MissionSpec, "turn_rate")),
        )


def _obstacle_field(sec: _Section) -> ObstacleField:
    avoidance = sec.number("avoidance", "m", sign="positive")
    detection = sec.number("detection", "m", sign="positive")
    if not detection > avoidance:
        raise sec.at("detection").bad(f"a detection radius R greater than the avoidance radius "
                                      f"r = {avoidance:g} (m)", sec.data["detection"])
    with _dataclass_errors(sec.place):
        return ObstacleField(
            detection=detection,
            avoidance=avoidance,
            nu=sec.number("nu", "", sign="positive", default=_field_default(ObstacleField, "nu")),
            xi=sec.number("xi", "", sign="positive", default=_field_default(ObstacleField, "xi")),
        )


def _obstacle(sec: _Section) -> Obstacle:
    field = _obstacle_field(sec)
    if sec.has("position") == sec.has("waypoints"):
        raise sec.place.error("either position: [x, y] (with an optional velocity) or waypoints: "
                              "[[x, y], ...] with a speed", "both" if sec.has("position") else "neither")
    if sec.has("waypoints"):
        if sec.has("velocity"):
            raise sec.at("velocity").bad("no velocity with waypoints (give speed)", sec.data["velocity"])
        path = _target(_Section({k: v for k, v in sec.data.items() if k in _TARGET_KEYS}, sec.place,
                                _TARGET_KEYS))
        with _dataclass_errors(sec.place):
            return Obstacle(field=field, position=path.waypoints[0], path=path)
    for key in ("speed", "start_time"):
        if sec.has(key):
            raise sec.at(key).bad("it only with waypoints (use velocity: [vx, vy] for a straight line)",
                                  sec.data[key])
    position = _point(sec.get("position", "[x, y] (m)"), sec.at("position"))
    velocity = _point(sec.data["velocity"], sec.at("velocity")) if sec.has("velocity") else (0.0, 0.0)
    with _dataclass_errors(sec.place):
        return Obstacle(field=field, position=position, velocity=velocity)


def _obstacles(data: object, place: _Place) -> tuple[Obstacle, ...]:
    expected = "a list of obstacles (each a mapping with position, detection, avoidance, ...)"
    items = _items(data, place, expected, minimum=0)
    return tuple(_obstacle(_Section(item, place.child(i), _OBSTACLE_KEYS)) for i, item in enumerate(items))


def _avoidance(sec: _Section) -> AvoidanceParams:
    d = AvoidanceParams()
    target = d.target
    if sec.has("target"):
        raw = sec.data["target"]
        target = None if raw is None else _obstacle_field(_Section(raw, sec.at("target"), _FIELD_KEYS))
    robots = d.robots
    if sec.has("robots"):
        raw = sec.data["robots"]
        robots = None if raw is None else _obstacle_field(_Section(raw, sec.at("robots"), _FIELD_KEYS))
    gain = d.gain
    if sec.has("gain"):
        expected = "two non-negative gains [k_ax, k_ay] (m²/s)"
        items = _items(sec.data["gain"], sec.at("gain"), expected, length=2)
        k_ax, k_ay = (_number(v, sec.at("gain").child(i), "non-negative", "m²/s")
                      for i, v in enumerate(items))
        gain = (k_ax, k_ay)
    with _dataclass_errors(sec.place):
        return AvoidanceParams(
            target=target,
            gain=gain,
            margin=sec.number("margin", "m", sign="non-negative", default=d.margin),
            barrier_rate=sec.number("barrier_rate", "1/s", sign="positive", default=d.barrier_rate),
            robots=robots,
            stall_time=sec.number("stall_time", "s", sign="positive", default=d.stall_time),
            escape=sec.boolean("escape", default=d.escape),
        )


def _gains(sec: _Section, default: Gains) -> Gains:
    with _dataclass_errors(sec.place):
        return Gains(
            kp=sec.number("kp", "1/s", sign="non-negative", default=default.kp),
            ki=sec.number("ki", "1/s²", sign="non-negative", default=default.ki),
            kd=sec.number("kd", "", sign="non-negative", default=default.kd),
        )


def _control(sec: _Section) -> ControlParams:
    d = ControlParams()
    with _dataclass_errors(sec.place):
        return ControlParams(
            position=_gains(sec.section("position", _GAIN_KEYS), d.position),
            orientation=_gains(sec.section("orientation", _GAIN_KEYS), d.orientation),
            shape=_gains(sec.section("shape", _GAIN_KEYS), d.shape),
            integral_limit=sec.number("integral_limit", "", sign="positive", default=d.integral_limit),
            derivative_filter=sec.number("derivative_filter", "s", sign="positive",
                                         default=d.derivative_filter),
            condition_threshold=sec.number("condition_threshold", "", sign="positive",
                                           default=d.condition_threshold),
            target_process_noise=sec.number("target_process_noise", "m²/s³", sign="positive",
                                            default=d.target_process_noise),
            estimator_time_constant=sec.number("estimator_time_constant", "s", sign="non-negative",
                                               default=d.estimator_time_constant),
        )


def _metrics(sec: _Section, duration: float) -> MetricsParams:
    d = MetricsParams()
    transient = sec.number("transient", "s", sign="non-negative", default=d.transient)
    if not transient < duration:
        raise sec.at("transient").bad(f"less than the duration ({duration:g} s)", sec.data["transient"])
    with _dataclass_errors(sec.place):
        return MetricsParams(
            transient=transient,
            settling_position=sec.number("settling_position", "m", sign="positive",
                                         default=d.settling_position),
            settling_angle=sec.angle("settling_angle", sign="positive", default=d.settling_angle),
            settling_hold=sec.number("settling_hold", "s", sign="positive", default=d.settling_hold),
        )


def _cluster(sec: _Section) -> tuple[str, int | None, ClusterDefinition]:
    """``cluster: NAME`` or ``cluster: {name: NAME, n: N}`` (for definitions that take a size)."""
    raw = sec.data.get("cluster", "triangle")
    size: int | None = None
    if isinstance(raw, Mapping):
        inner = _Section(raw, sec.at("cluster"), ("name", "n"))
        name = inner.string("name")
        if inner.has("n"):
            size = inner.integer("n", default=0)
    else:
        name = sec.string("cluster", default="triangle")
    try:
        definition = cluster(name, n=size)
    except KeyError:
        raise sec.at("cluster").bad(f"one of the clusters {', '.join(available())}", name) from None
    except (TypeError, ValueError) as exc:
        raise sec.at("cluster").problem(str(exc)) from None
    return name, size, definition


def _mission(data: object, file: str) -> Mission:
    top = _Place(file, "")
    if data is None:
        raise top.error("a mapping of mission keys", "an empty document")
    sec = _Section(data, top, _TOP_KEYS)

    name = sec.string("name")
    _, cluster_size, definition = _cluster(sec)
    duration = sec.number("duration", "s", sign="positive")
    tracker = _tracker(sec.section("tracker", _TRACKER_KEYS))
    physics_rate = sec.number("physics_rate", "Hz", sign="positive",
                              default=_field_default(Mission, "physics_rate"))
    if physics_rate < tracker.rate:
        raise sec.at("physics_rate").bad(f"at least the tracker rate ({tracker.rate:g} Hz)",
                                         sec.data.get("physics_rate", physics_rate))
    robots, poses = _robots(sec.section("robots", _ROBOT_KEYS), definition.n_robots, definition.name)
    spec = _mission_spec(sec.section("mission", _MISSION_KEYS), definition, robots)
    if sec.has("target"):
        target: WaypointPath | None = _target(sec.section("target", _TARGET_KEYS))
    elif spec.type != "move":
        raise sec.at("target").error(f"a target section (every {spec.type} mission follows a target)",
                                     "nothing")
    else:
        target = None

    with _dataclass_errors(top):
        return Mission(
            name=name,
            cluster=definition.name,
            initial_poses=poses,
            mission=spec,
            duration=duration,
            description=sec.string("description", default=""),
            seed=sec.integer("seed", default=_field_default(Mission, "seed")),
            robots=robots,
            target=target,
            obstacles=_obstacles(sec.data.get("obstacles", []), sec.at("obstacles")),
            tracker=tracker,
            avoidance=_avoidance(sec.section("avoidance", _AVOIDANCE_KEYS)),
            control=_control(sec.section("control", _CONTROL_KEYS)),
            metrics=_metrics(sec.section("metrics", _METRICS_KEYS), duration),
            physics_rate=physics_rate,
            source=file,
            cluster_size=cluster_size,
        )


# -- public API --------------------------------------------------------------------------------------

def _builtin_dir() -> Path:
    return Path(str(importlib.resources.files("clusterspace").joinpath("data", "missions")))


def _builtin_names() -> list[str]:
    return sorted(p.stem for p in _builtin_dir().glob("*.yaml"))


def _looks_like_name(name: str) -> bool:
    return "/" not in name and os.sep not in name and not name.endswith((".yaml", ".yml"))


def mission_path(name_or_path: str | os.PathLike[str]) -> Path:
    """The file of a mission: a built-in name (``"escort"``) or a path to a ``.yaml`` file.

    A string with no ``/`` and no ``.yaml`` suffix is a built-in name, found in the package's
    ``data/missions``. Raises ``MissionError`` when the file does not exist (listing the built-in
    missions for a name).
    """
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and _looks_like_name(text):
        path = _builtin_dir() / f"{text}.yaml"
        if not path.is_file():
            raise MissionError(f"{text}: no built-in mission of that name (the file {path} does not exist); "
                               f"built-in missions: {', '.join(_builtin_names()) or 'none'}")
        return path
    path = Path(text)
    if not path.exists():
        raise MissionError(f"{text}: the mission file does not exist")
    if not path.is_file():
        raise MissionError(f"{text}: expected a mission file, got a directory")
    return path


def _read(path: Path, file: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError(f"{file}: expected a UTF-8 text file, got {exc.reason} at byte {exc.start}"
                           ) from None
    except OSError as exc:
        raise MissionError(f"{file}: cannot read the mission file: {exc.strerror or exc}") from None


def load_mission(name_or_path: str | os.PathLike[str]) -> Mission:
    """Read and validate a mission: a built-in name (``"escort"``) or a path to a ``.yaml`` file.

    ``Mission.source`` is the file's path. Raises ``MissionError`` (one line: file, key path, what was
    expected) for a missing file, invalid YAML or any invalid value.
    """
    path = mission_path(name_or_path)
    file = str(path)
    return _mission(_load_yaml(_read(path, file), file), file)


def parse_mission(data: Mapping[str, object] | str, source: str = "<string>") -> Mission:
    """Validate a mission given as YAML text or an already-loaded mapping; ``source`` names it in errors."""
    if isinstance(data, str):
        return _mission(_load_yaml(data, source), source)
    return _mission(data, source)


def builtin_missions() -> dict[str, str]:
    """The built-in missions: name -> description, sorted by name."""
    result = {}
    for name in _builtin_names():
        path = _builtin_dir() / f"{name}.yaml"
        data = _load_yaml(_read(path, str(path)), str(path))
        description = data.get("description", "") if isinstance(data, Mapping) else ""
        result[name] = str(description)
    return result


# -- writing --------------------------------------------------------------------------------------------

def _field(field: ObstacleField) -> dict[str, float]:
    return {"detection": field.detection, "avoidance": field.avoidance, "nu": field.nu, "xi": field.xi}


def _path(path: WaypointPath) -> dict[str, object]:
    if len(path.waypoints) == 1:
        return {"position": list(path.waypoints[0])}
    return {"waypoints": [list(p) for p in path.waypoints], "speed": path.speed,
            "start_time": path.start_time}


def mission_to_dict(mission: Mission) -> dict[str, object]:
    """The mission as the mapping of a mission file (every key explicit, angles in radians), such that
    ``parse_mission(mission_to_dict(m), m.source)`` equals ``m``."""
    definition = mission.definition()
    spec = mission.mission
    shape_names = definition.shape_variables
    robots = dataclasses.asdict(mission.robots)
    robots["initial_poses"] = [list(p) for p in mission.initial_poses]
    data: dict[str, object] = {
        "name": mission.name, "description": mission.description, "duration": mission.duration,
        "seed": mission.seed,
        "cluster": mission.cluster if mission.cluster_size is None
        else {"name": mission.cluster, "n": mission.cluster_size},
        "physics_rate": mission.physics_rate, "robots": robots}
    if mission.target is not None:
        data["target"] = _path(mission.target)
    if mission.obstacles:
        obstacles: list[dict[str, object]] = []
        for ob in mission.obstacles:
            entry: dict[str, object] = dict(_path(ob.path)) if ob.path is not None else {
                "position": list(ob.position), "velocity": list(ob.velocity)}
            entry.update(_field(ob.field))
            obstacles.append(entry)
        data["obstacles"] = obstacles
    data["tracker"] = dataclasses.asdict(mission.tracker)
    section: dict[str, object] = {"type": spec.type, "shape": dict(zip(shape_names, spec.shape, strict=True)),
                                  "orientation": spec.orientation}
    if spec.type == "patrol":
        section["rate"] = spec.rate
    if spec.type == "entrapment" and spec.final_shape is not None:
        section.update(final_shape=dict(zip(shape_names, spec.final_shape, strict=True)),
                       contract_time=spec.contract_time, contract_start=spec.contract_start)
    if spec.type == "oriented_escort":
        section.update(min_speed=spec.min_speed, turn_rate=spec.turn_rate)
    if spec.type == "move":
        if spec.goal is not None:
            section["goal"] = dict(zip(_GOAL_KEYS, spec.goal, strict=True))
        if spec.waypoints:
            section["waypoints"] = [list(p) for p in spec.waypoints]
        if spec.speed is not None:
            section["speed"] = spec.speed
    if spec.headings is not None:
        section["headings"] = list(spec.headings)
    data["mission"] = section
    avoidance = mission.avoidance
    data["avoidance"] = {
        "target": None if avoidance.target is None else _field(avoidance.target),
        "gain": list(avoidance.gain), "margin": avoidance.margin, "barrier_rate": avoidance.barrier_rate,
        "robots": None if avoidance.robots is None else _field(avoidance.robots),
        "stall_time": avoidance.stall_time, "escape": avoidance.escape}
    data["control"] = dataclasses.asdict(mission.control)
    data["metrics"] = dataclasses.asdict(mission.metrics)
    return data


def dump_mission(mission: Mission) -> str:
    """The mission as YAML text that :func:`parse_mission` reads back to an equal mission."""
    return yaml.safe_dump(mission_to_dict(mission), sort_keys=False, allow_unicode=True)
