"""Mission files: YAML -> the frozen :class:`~clusterspace.missions.Mission`, strictly validated, and back.

A mission file is a YAML mapping in SI units (see ``src/clusterspace/data/missions/escort.yaml``).
Angles are radians or strings such as ``"60deg"`` / ``"1.2rad"``; angular rates may end in ``/s``
(``"6deg/s"``). Every problem — an unknown or misspelled key, a wrong type, a value out of range, a
singular shape, a missing file — raises :class:`~clusterspace.errors.MissionError` with one line::

    <file>: <dotted.key.path>: expected <what>, got <what was found>

The keys, their kinds, units, ranges and defaults are those of the parameter dataclasses
(:mod:`clusterspace.parameters`): each section is read from its class's fields, so the file format, the
validation of a parameter object built in Python and the reference of ``docs/missions.md`` are one
description. Only the structured keys (poses, points, shapes, the target and obstacle paths, the
cluster) and the rules that tie sections together are written here.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml

from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition, available, cluster
from clusterspace.clusters.plugins import load, load_all
from clusterspace.control import ControlParams, Gains
from clusterspace.errors import MissionError, PluginError, SingularConfigurationError
from clusterspace.io import reader
from clusterspace.io.reader import Place, Section, as_list, check_file, convert, load_yaml, point, read_text
from clusterspace.metrics import MetricsParams
from clusterspace.missions import Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.missions.spec import MAX_OBSTACLES, MAX_WAYPOINTS
from clusterspace.parameters import MAX_ANGLE, MAX_LENGTH, MAX_SPEED, MIN_POSITIVE, Spec, field_spec, spec_of
from clusterspace.reshape import ReshapeParams
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.sensing import TrackerParams

__all__ = ["MAX_PLUGINS", "MAX_ROBOTS", "ROBOTS", "SECTIONS", "builtin_missions", "dump_mission",
           "load_mission", "mission_path", "mission_to_dict", "parse_mission", "with_overrides"]


def _keys(cls: Any, *extra: str, skip: tuple[str, ...] = ()) -> tuple[str, ...]:
    return (*(f.name for f in dataclasses.fields(cls) if f.name not in skip), *extra)


_PATH_KEYS = ("position", "waypoints", "speed", "start_time")
_GOAL_KEYS = ("xc", "yc", "thetac")

#: Every section of a mission file: its keys in order, and the keys of its nested mappings.
SECTIONS: dict[str, tuple[tuple[str, ...], dict[str, tuple[str, ...]]]] = {
    "Top level": (_keys(Mission, skip=("initial_poses", "source", "cluster_size")), {}),
    "robots": (_keys(RobotParams, "initial_poses"), {}),
    "target": (_PATH_KEYS, {}),
    "obstacles": (("position", "velocity", "waypoints", "speed", "start_time", *_keys(ObstacleField)), {}),
    "tracker": (_keys(TrackerParams), {}),
    "mission": (_keys(MissionSpec), {"goal": _GOAL_KEYS}),
    "avoidance": (_keys(AvoidanceParams), {"target": _keys(ObstacleField), "robots": _keys(ObstacleField)}),
    "reshape": (_keys(ReshapeParams), {}),
    "safety": (_keys(SafetyParams), {}),
    "control": (_keys(ControlParams), {group: _keys(Gains) for group in ("position", "orientation",
                                                                         "shape")}),
    "metrics": (_keys(MetricsParams), {}),
}


# -- values ------------------------------------------------------------------------------------------

#: An angle as written in poses and goals, a length of a shape, a velocity component.
_ANGLE = Spec("angle", "", "rad", low=-MAX_ANGLE.value, high=MAX_ANGLE.value, why=MAX_ANGLE.why)
_LENGTH = Spec("number", "", "m", "positive", low=MIN_POSITIVE.value, high=MAX_LENGTH.value,
               why=MAX_LENGTH.why)
_VELOCITY = Spec("number", "", "m/s", low=-MAX_SPEED.value, high=MAX_SPEED.value, why=MAX_SPEED.why)
#: A plugin as written: a path or a module name.
_PLUGIN = Spec("text", "")
#: Robots of a sized cluster (``cluster: {name: polygon, n: N}``) at most: the controller inverts a
#: 3n × 3n Jacobian every tick.
MAX_ROBOTS = 100
ROBOTS = Spec("integer", "robots of a sized cluster", sign="positive", high=MAX_ROBOTS,
              why="the controller inverts a 3n × 3n Jacobian every tick")


def _points(sec: Section, key: str) -> tuple[tuple[float, float], ...]:
    """A list of at least one ``[x, y]`` point (m), at most :data:`MAX_WAYPOINTS`."""
    expected = "a list of points [[x, y], ...] (m)"
    items = as_list(sec.get(key, expected), sec.at(key), expected, minimum=1, maximum=MAX_WAYPOINTS)
    return tuple(point(v, sec.at(key).child(i)) for i, v in enumerate(items))


def _fields(cls: Any, sec: Section, readers: Mapping[str, Callable[[Section, str], object]] | None = None,
            defaults: object = None) -> Any:
    """An instance of the parameter dataclass ``cls`` from ``sec``: each key given is converted by its
    field's spec (or by ``readers[key](sec, key)``); absent keys take the attribute of ``defaults`` or
    else the field's default (a required field without a default is an error)."""
    readers = readers or {}
    values: dict[str, object] = {}
    for field in dataclasses.fields(cls):
        name = field.name
        if name in readers:
            values[name] = readers[name](sec, name)
            continue
        spec = spec_of(field)
        if spec is None:
            continue
        if sec.has(name) or (defaults is None and field.default is dataclasses.MISSING):
            values[name] = sec.value(name, spec)   # an absent key here: required
        elif defaults is not None:
            values[name] = getattr(defaults, name)
    with sec.checked():
        return cls(**values)


# -- the structured sections ---------------------------------------------------------------------------

def _poses(sec: Section, n_robots: int, cluster_name: str) -> tuple[tuple[float, float, float], ...]:
    expected = (f"a list of {n_robots} poses [x, y, yaw] (m, m, rad), "
                f"one per robot of the {cluster_name} cluster")
    place = sec.at("initial_poses")
    items = as_list(sec.get("initial_poses", expected), place, expected, length=n_robots)
    poses = []
    for i, item in enumerate(items):
        pose = as_list(item, place.child(i), f"a pose [x, y, yaw] (m, m, rad) for robot {i + 1}", length=3)
        x, y = point(pose[:2], place.child(i))
        poses.append((x, y, float(convert(_ANGLE, pose[2], place.child(i).child(2)))))
    return tuple(poses)


def _only_with_waypoints(sec: Section, why: str) -> None:
    """Refuse ``speed`` and ``start_time`` in a section that gives a position (``why``: what instead)."""
    for key in ("speed", "start_time"):
        if sec.has(key):
            raise sec.at(key).bad(f"it only with waypoints ({why})", sec.data[key])


def _path(sec: Section) -> WaypointPath:
    """A target (or obstacle) path: a static ``position`` or ``waypoints`` with ``speed``."""
    if sec.has("position") == sec.has("waypoints"):
        raise sec.place.error("either position: [x, y] or waypoints: [[x, y], ...]",
                              "both" if sec.has("position") else "neither")
    if sec.has("position"):
        _only_with_waypoints(sec, "a target at a fixed position does not move")
        with sec.checked():
            return WaypointPath((point(sec.data["position"], sec.at("position")),))
    waypoints = _points(sec, "waypoints")
    if len(waypoints) > 1:
        sec.get("speed", "a positive number (m/s) for a path with several waypoints")   # raises when absent
    return _fields(WaypointPath, sec, {"waypoints": lambda s, k: waypoints})  # type: ignore[no-any-return]


def _obstacle(sec: Section) -> Obstacle:
    field = _fields(ObstacleField, Section({k: v for k, v in sec.data.items() if k in _keys(ObstacleField)},
                                           sec.place, _keys(ObstacleField)))
    if sec.has("position") == sec.has("waypoints"):
        raise sec.place.error("either position: [x, y] (with an optional velocity) or waypoints: "
                              "[[x, y], ...] with a speed", "both" if sec.has("position") else "neither")
    if sec.has("waypoints"):
        if sec.has("velocity"):
            raise sec.at("velocity").bad("no velocity with waypoints (give speed)", sec.data["velocity"])
        path = _path(Section({k: v for k, v in sec.data.items() if k in _PATH_KEYS}, sec.place, _PATH_KEYS))
        with sec.checked():
            return Obstacle(field=field, path=path)
    _only_with_waypoints(sec, "use velocity: [vx, vy] for a straight line")
    position = point(sec.data["position"], sec.at("position"))
    velocity = (point(sec.data["velocity"], sec.at("velocity"), "a velocity [vx, vy] (m/s)", _VELOCITY)
                if sec.has("velocity") else (0.0, 0.0))
    with sec.checked():
        return Obstacle(field=field, position=position, velocity=velocity)


def _shape(value: object, place: Place, definition: ClusterDefinition) -> tuple[float, ...]:
    """The shape variables of ``definition`` from a mapping; angles parsed, lengths positive, not singular."""
    names = definition.shape_variables
    sec = Section(value, place, names)
    values = []
    for name in names:
        angular = definition.units[definition.index(name)] == "rad"
        spec = _ANGLE if angular else _LENGTH
        values.append(float(sec.value(name, spec)))
    C = np.zeros(definition.size)
    C[[definition.index(name) for name in names]] = values
    try:
        definition.check_cluster(C)
    except SingularConfigurationError as exc:
        given = ", ".join(f"{name} = {v:g}" for name, v in zip(names, values, strict=True))
        raise place.error(f"a shape that is not singular for the {definition.name} cluster",
                          f"{given} ({exc})") from None
    return tuple(values)


def _mission_spec(sec: Section, definition: ClusterDefinition, robots: RobotParams) -> MissionSpec:
    kind = sec.value("type", field_spec(MissionSpec, "type"))
    for key, types in MissionSpec.ONLY.items():
        if sec.has(key) and kind not in types:
            article = "an" if str(kind)[0] in "aeiou" else "a"
            raise sec.at(key).error(f"this key only in {' or '.join(types)} missions",
                                    f"it in {article} {kind} mission")
    shape_expected = f"a mapping of the shape variables {', '.join(definition.shape_variables)}"
    required = {"patrol": ("rate",), "entrapment": ("final_shape", "contract_time")}.get(str(kind), ())
    if kind == "move" and sec.has("waypoints"):
        required = ("speed",)
    for key in required:   # each raises when absent
        sec.get(key, shape_expected + " to contract to" if key == "final_shape"
                else field_spec(MissionSpec, key).expected)

    def shape(s: Section, key: str) -> tuple[float, ...] | None:
        if key == "final_shape" and not s.has(key):
            return None
        return _shape(s.get(key, shape_expected), s.at(key), definition)

    def angle(value: object, place: Place) -> float:
        return float(convert(_ANGLE, value, place))

    def goal(s: Section, key: str) -> tuple[float, float, float] | None:
        if kind == "move" and not (s.has("goal") or s.has("waypoints")):
            raise s.at("goal").error("a goal {xc, yc, thetac} or waypoints for a move mission", "neither")
        if not s.has(key):
            return None
        g = s.section(key, _GOAL_KEYS)
        xc, yc = (float(convert(reader.COORDINATE, g.get(k, "a number (m)"), g.at(k))) for k in ("xc", "yc"))
        theta = angle(g.data["thetac"], g.at("thetac")) if g.has("thetac") else angle(
            s.data.get("orientation", 0.0), s.at("orientation"))
        return xc, yc, theta

    def headings(s: Section, key: str) -> tuple[float, ...] | None:
        if not s.has(key):
            return None
        if robots.model != "holonomic":
            raise s.at(key).error("headings only for holonomic robots (a differential-drive cluster does not "
                                  "regulate φi)", f"{robots.model} robots")
        expected = (f"a list of {definition.n_robots} angles ({', '.join(definition.heading_variables)}; "
                    "rad or e.g. \"60deg\"), one per robot")
        items = as_list(s.data[key], s.at(key), expected, length=definition.n_robots)
        return tuple(angle(v, s.at(key).child(i)) for i, v in enumerate(items))

    return _fields(MissionSpec, sec, {  # type: ignore[no-any-return]
        "type": lambda s, k: kind, "shape": shape, "final_shape": shape, "goal": goal, "headings": headings,
        "waypoints": lambda s, k: _points(s, k) if s.has(k) else None})


def _field_or_null(sec: Section, key: str) -> ObstacleField | None:
    if not sec.has(key):
        return cast(ObstacleField | None, getattr(AvoidanceParams(), key))
    raw = sec.data[key]
    if raw is None:
        return None
    return cast(ObstacleField, _fields(ObstacleField, Section(raw, sec.at(key), _keys(ObstacleField))))


#: Plugins of one mission at most.
MAX_PLUGINS = 100


def _plugins(sec: Section, file: str) -> tuple[str, ...]:
    """``plugins: [file.py, package.module, ...]``, each imported now (files relative to the mission file),
    so that ``cluster`` may name the clusters they register."""
    if not sec.has("plugins"):
        return ()
    expected = "a list of Python files (relative to the mission file) and module names that register clusters"
    place = sec.at("plugins")
    items = as_list(sec.data["plugins"], place, expected, maximum=MAX_PLUGINS)
    resolved = []
    for i, item in enumerate(items):
        text = str(convert(_PLUGIN, item, place.child(i)))
        try:
            resolved.append(load(text, Path(file).parent))
        except PluginError as exc:
            raise place.child(i).problem(str(exc)) from None
    return tuple(resolved)


def _cluster(sec: Section) -> tuple[str, int | None, ClusterDefinition]:
    """``cluster: NAME`` or ``cluster: {name: NAME, n: N}`` (for definitions that take a size)."""
    raw = sec.data.get("cluster", "triangle")
    size: int | None = None
    if isinstance(raw, Mapping):
        inner = Section(raw, sec.at("cluster"), ("name", "n"))
        name = inner.string("name")
        if inner.has("n"):
            size = int(inner.value("n", ROBOTS))
    else:
        name = str(convert(Spec("text", ""), raw, sec.at("cluster")))
    try:
        definition = cluster(name, n=size)
    except KeyError:
        raise sec.at("cluster").bad(f"one of the clusters {', '.join(available())}", name) from None
    except (TypeError, ValueError) as exc:
        raise sec.at("cluster").problem(str(exc)) from None
    return name, size, definition


def _mission(data: object, file: str) -> Mission:
    """The mission of a mission file's mapping, read in the order a reader expects its errors: name,
    plugins, cluster, duration, tracker, physics rate, robots, mission, target, obstacles, the rest."""
    top = Place(file, "")
    if data is None:
        raise top.error("a mapping of mission keys", "an empty document")
    sec = Section(data, top, SECTIONS["Top level"][0])
    name = sec.value("name", field_spec(Mission, "name"))
    plugin_list = _plugins(sec, file)
    _, cluster_size, definition = _cluster(sec)
    duration = sec.value("duration", field_spec(Mission, "duration"))
    tracker = _fields(TrackerParams, sec.section("tracker", SECTIONS["tracker"][0]))
    physics_rate = sec.value("physics_rate", field_spec(Mission, "physics_rate"), 100.0)
    if physics_rate < tracker.rate:
        expected = f"at least the tracker rate ({tracker.rate:g} Hz)"
        if not sec.has("physics_rate"):
            raise sec.at("physics_rate").error(expected,
                                               f"nothing (its default, {physics_rate:g} Hz, is less)")
        raise sec.at("physics_rate").bad(expected, sec.data["physics_rate"])
    robots_section = sec.section("robots", SECTIONS["robots"][0])
    robots = _fields(RobotParams, robots_section)
    poses = _poses(robots_section, definition.n_robots, definition.name)
    spec = _mission_spec(sec.section("mission", SECTIONS["mission"][0]), definition, robots)
    if not sec.has("target") and spec.type != "move":
        raise sec.at("target").error(f"a target section (every {spec.type} mission follows a target)",
                                     "nothing")
    target = _path(sec.section("target", _PATH_KEYS)) if sec.has("target") else None
    obstacles = tuple(_obstacle(Section(item, sec.at("obstacles").child(i), SECTIONS["obstacles"][0]))
                      for i, item in enumerate(as_list(sec.data.get("obstacles", []), sec.at("obstacles"),
                                                       "a list of obstacles (each a mapping with position, "
                                                       "detection, avoidance, ...)", maximum=MAX_OBSTACLES)))
    avoidance = _fields(AvoidanceParams, sec.section("avoidance", SECTIONS["avoidance"][0]),
                        {"target": _field_or_null, "robots": _field_or_null})
    reshape = _fields(ReshapeParams, sec.section("reshape", SECTIONS["reshape"][0]))
    safety = _fields(SafetyParams, sec.section("safety", SECTIONS["safety"][0]))
    control = _fields(ControlParams, sec.section("control", SECTIONS["control"][0]), {
        # absent gains keep their group's defaults
        group: lambda s, k: _fields(Gains, s.section(k, _keys(Gains)), defaults=getattr(ControlParams(), k))
        for group in ("position", "orientation", "shape")})
    metrics = sec.section("metrics", SECTIONS["metrics"][0])
    if metrics.has("transient"):
        transient = metrics.value("transient", field_spec(MetricsParams, "transient"))
        if not transient < duration:
            raise metrics.at("transient").bad(f"less than the duration ({duration:g} s)",
                                              metrics.data["transient"])
    metrics_params = _fields(MetricsParams, metrics)
    with sec.checked():
        return Mission(name=name, cluster=definition.name, initial_poses=poses, mission=spec,
                       duration=duration, physics_rate=physics_rate, robots=robots, target=target,
                       obstacles=obstacles, tracker=tracker, avoidance=avoidance, reshape=reshape,
                       safety=safety, control=control, metrics=metrics_params,
                       description=sec.value("description", field_spec(Mission, "description"), ""),
                       seed=sec.value("seed", field_spec(Mission, "seed"), 0), source=file,
                       cluster_size=cluster_size, plugins=plugin_list)


# -- public API --------------------------------------------------------------------------------------

def _builtin_dir() -> Path:
    return Path(str(importlib.resources.files("clusterspace").joinpath("data", "missions")))


def _builtin_names() -> list[str]:
    return sorted(p.stem for p in _builtin_dir().glob("*.yaml"))


def mission_path(name_or_path: str | os.PathLike[str]) -> Path:
    """The file of a mission: a built-in name (``"escort"``) or a path to a ``.yaml`` file.

    A string with no ``/`` and no ``.yaml`` suffix is a built-in name, found in the package's
    ``data/missions``. Raises ``MissionError`` when the file does not exist (listing the built-in
    missions for a name).
    """
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and "/" not in text and os.sep not in text and not text.endswith(
            (".yaml", ".yml")):
        path = _builtin_dir() / f"{text}.yaml"
        if not path.is_file():
            raise MissionError(f"{text}: no built-in mission of that name (the file {path} does not exist); "
                               f"built-in missions: {', '.join(_builtin_names()) or 'none'}")
        return path
    check_file(Path(text), text, "mission file")
    return Path(text)


def load_mission(name_or_path: str | os.PathLike[str], plugins: Sequence[str] = (), *,
                 overrides: Mapping[str, object] | None = None) -> Mission:
    """Read and validate a mission: a built-in name (``"escort"``) or a path to a ``.yaml`` file.

    ``plugins``: modules and ``.py`` files (relative to the current folder) that register clusters, imported
    before the file is read; the mission carries them after the file's own ``plugins``. ``overrides`` sets
    keys of the file before it is validated, by dotted path, with the values a mission file takes:
    ``{"safety.enabled": False, "tracker.latency": 0.2, "mission.shape.beta": "50deg",
    "obstacles.0.position": [3, 1]}`` (a section the file leaves out is added). ``Mission.source`` is the
    file's path. Raises ``MissionError`` (one line: file, key path, what was expected) for a missing file,
    invalid YAML or any invalid value, an overridden one included, ``PluginError`` for a plugin of
    ``plugins`` that is not found or fails.

    >>> load_mission("escort", overrides={"tracker.latency": 0.2}).tracker.latency
    0.2
    """
    extra = load_all(plugins)
    path = mission_path(name_or_path)
    file = str(path)
    data = load_yaml(read_text(path, file, "mission file"), file)
    mission = _mission(with_overrides(data, overrides or {}, file), file)
    return mission.replace(plugins=tuple(dict.fromkeys((*mission.plugins, *extra)))) if extra else mission


def parse_mission(data: Mapping[str, object] | str, source: str = "<string>", *,
                  overrides: Mapping[str, object] | None = None) -> Mission:
    """Validate a mission given as YAML text or an already-loaded mapping; ``source`` names it in errors;
    ``overrides`` as in :func:`load_mission`."""
    mapping = load_yaml(data, source) if isinstance(data, str) else data
    return _mission(with_overrides(mapping, overrides or {}, source), source)


def with_overrides(data: object, overrides: Mapping[str, object], source: str) -> object:
    """A mission file's ``data`` with each dotted key of ``overrides`` set to its value (the data is not
    changed; a missing section on the way is added; a number in the path indexes a list, such as
    ``obstacles.0.position``). Raises ``MissionError`` for a path that does not lead into the file's
    sections; the values are checked by the mission's validation, as if written in the file."""
    import copy

    if not overrides:
        return data
    root = copy.deepcopy(data) if data is not None else {}
    for key, value in overrides.items():
        parts = key.split(".") if isinstance(key, str) else []
        if not parts or not all(parts):
            raise MissionError(f"{source}: overrides: expected dotted keys such as 'tracker.latency', "
                               f"got {key!r:.60}")
        node: Any = root
        for depth, part in enumerate(parts):
            place = ".".join(parts[:depth]) or "the top level"
            last = depth == len(parts) - 1
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise MissionError(f"{source}: overrides: {key}: {place} is a list of {len(node)}; "
                                       f"expected an index below {len(node)}, got {part!r:.40}")
                index: Any = int(part)
            elif isinstance(node, dict):
                index = part
                if not last and node.get(part) is None:
                    node[part] = {}
            else:
                raise MissionError(f"{source}: overrides: {key}: {place} is not a section")
            if last:
                node[index] = value
            else:
                node = node[index]
    return root


def builtin_missions() -> dict[str, str]:
    """The built-in missions: name -> description, sorted by name."""
    result = {}
    for name in _builtin_names():
        path = _builtin_dir() / f"{name}.yaml"
        data = load_yaml(read_text(path, str(path)), str(path))
        result[name] = str(data.get("description", "") if isinstance(data, Mapping) else "")
    return result


# -- writing --------------------------------------------------------------------------------------------

def _path_dict(path: WaypointPath) -> dict[str, object]:
    if len(path.waypoints) == 1:
        return {"position": list(path.waypoints[0])}
    return {"waypoints": [list(p) for p in path.waypoints], "speed": path.speed,
            "start_time": path.start_time}


def _plain(value: object) -> object:
    """Parameter objects as mappings, tuples as lists (what YAML writes)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def mission_to_dict(mission: Mission) -> dict[str, object]:
    """The mission as the mapping of a mission file (every key explicit, angles in radians), such that
    ``parse_mission(mission_to_dict(m), m.source)`` equals ``m``."""
    definition = mission.definition()
    spec = mission.mission
    shape_names = definition.shape_variables
    robots = _plain(mission.robots)
    assert isinstance(robots, dict)
    robots["initial_poses"] = _plain(mission.initial_poses)
    data: dict[str, object] = {
        "name": mission.name, "description": mission.description, "duration": mission.duration,
        "seed": mission.seed, **({"plugins": list(mission.plugins)} if mission.plugins else {}),
        "cluster": mission.cluster if mission.cluster_size is None
        else {"name": mission.cluster, "n": mission.cluster_size},
        "physics_rate": mission.physics_rate, "robots": robots}
    if mission.target is not None:
        data["target"] = _path_dict(mission.target)
    if mission.obstacles:
        data["obstacles"] = [{**(_path_dict(ob.path) if ob.path is not None else {
            "position": list(ob.position), "velocity": list(ob.velocity)}), **_plain(ob.field)}  # type: ignore[dict-item]
            for ob in mission.obstacles]
    data["tracker"] = _plain(mission.tracker)
    section: dict[str, object] = {"type": spec.type, "shape": dict(zip(shape_names, spec.shape, strict=True)),
                                  "orientation": spec.orientation}
    for key, types in MissionSpec.ONLY.items():
        if spec.type in types and getattr(spec, key) is not None:
            section[key] = _plain(getattr(spec, key))
    if spec.final_shape is not None:
        section["final_shape"] = dict(zip(shape_names, spec.final_shape, strict=True))
    if spec.goal is not None:
        section["goal"] = dict(zip(_GOAL_KEYS, spec.goal, strict=True))
    if spec.headings is not None:
        section["headings"] = list(spec.headings)
    data["mission"] = section
    for key in ("avoidance", "reshape", "safety", "control", "metrics"):
        data[key] = _plain(getattr(mission, key))
    return data


class _Dumper(yaml.SafeDumper):
    """YAML as a mission file is written by hand: a list of numbers on one line (``[x, y, yaw]``)."""


def _sequence(dumper: yaml.SafeDumper, data: list[object]) -> yaml.Node:
    flow = all(isinstance(item, int | float | str | bool) or item is None for item in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _sequence)


def dump_mission(mission: Mission) -> str:
    """The mission as YAML text that :func:`parse_mission` reads back to an equal mission."""
    return yaml.dump(mission_to_dict(mission), Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                     width=110)

