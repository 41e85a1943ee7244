"""Mission files: YAML -> the frozen :class:`~clusterspace.missions.Mission`, strictly validated, and back.

A mission file is a YAML mapping in SI units (see ``src/clusterspace/data/missions/escort.yaml``).
Angles are radians or strings such as ``"60deg"`` / ``"1.2rad"``; angular rates may end in ``/s``
(``"6deg/s"``). Every problem — an unknown or misspelled key, a wrong type, a value out of range, a
singular shape, a missing file — raises :class:`~clusterspace.errors.MissionError` with one line::

    <file>: <dotted.key.path>: expected <what>, got <what was found>

The keys, their kinds, units, ranges, defaults and rules are those of the parameter dataclasses
(:mod:`clusterspace.parameters`): each section is read into its class (:func:`clusterspace.io.reader.read`)
and the class checks it, so a :class:`~clusterspace.missions.Mission` built in Python rejects exactly what a
file rejects, with the same words, and the reference of ``docs/missions.md`` is the same description.
What is written here is the file's structure only: which keys each mapping holds, how a target or an
obstacle is written (a position or waypoints), the shape and the goal as mappings, the cluster by name,
and where a field of the objects sits in the file (:func:`_file_path`).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import yaml

from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.clusters import ClusterDefinition, available, cluster
from clusterspace.clusters.plugins import load, load_all
from clusterspace.control import ControlParams, Gains
from clusterspace.errors import MissionError, PluginError
from clusterspace.io.reader import (
    Place,
    Section,
    as_list,
    check_file,
    convert,
    expected,
    load_yaml,
    read,
    read_text,
    represent,
)
from clusterspace.missions import MetricsParams, Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.missions.spec import check_spec, headings_rule, poses_rule, shape_rule
from clusterspace.parameters import Items, Spec, field_spec, rule_of
from clusterspace.reshape import ReshapeParams
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.sensing import TrackerParams

__all__ = ["ROBOTS", "SECTIONS", "builtin_missions", "dump_mission", "load_mission", "mission_path",
           "mission_to_dict", "parse_mission"]


def _keys(cls: Any, *extra: str, skip: tuple[str, ...] = ()) -> tuple[str, ...]:
    return (*(f.name for f in dataclasses.fields(cls) if f.name not in skip), *extra)


#: A path as a file writes it: a ``position`` (a static body) or the fields of WaypointPath; a goal's keys.
_PATH_KEYS = ("position", *_keys(WaypointPath))
_GOAL_KEYS = cast(Items, rule_of(next(f for f in dataclasses.fields(MissionSpec) if f.name == "goal"))).names

#: Every section of a mission file: its keys in order, and the keys of its nested mappings.
SECTIONS: dict[str, tuple[tuple[str, ...], dict[str, tuple[str, ...]]]] = {
    "Top level": (_keys(Mission, skip=("initial_poses", "source", "cluster_size")), {}),
    "robots": (_keys(RobotParams, "initial_poses"), {}),
    "target": (_PATH_KEYS, {}),
    "obstacles": (("position", "velocity", *_keys(WaypointPath), *_keys(ObstacleField)), {}),
    "tracker": (_keys(TrackerParams), {}),
    "mission": (_keys(MissionSpec), {"goal": _GOAL_KEYS}),
    "avoidance": (_keys(AvoidanceParams), {"target": _keys(ObstacleField), "robots": _keys(ObstacleField)}),
    "reshape": (_keys(ReshapeParams), {}),
    "safety": (_keys(SafetyParams), {}),
    "control": (_keys(ControlParams), {group: _keys(Gains) for group in ("position", "orientation",
                                                                         "shape")}),
    "metrics": (_keys(MetricsParams), {}),
}

#: Robots of a sized cluster (``cluster: {name: polygon, n: N}``) at most: the controller inverts a
#: 3n × 3n Jacobian every tick.
MAX_ROBOTS = 100
ROBOTS = Spec("integer", "robots of a sized cluster", sign="positive", high=MAX_ROBOTS,
              why="the controller inverts a 3n × 3n Jacobian every tick")


def _file_path(field: str) -> str:
    """The key path in a mission file of a dotted field of :class:`Mission`: the poses are in ``robots``,
    an obstacle's field and path keys in its own mapping."""
    field = re.sub(r"^(obstacles\[\d+\])\.(?:path|field)\.", r"\1.", field)
    return f"robots.{field}" if field.startswith("initial_poses") else field


def _top(sec: Section, name: str) -> Any:
    """A top-level key (its default when absent), represented and checked where the file's order puts its
    errors (the :class:`Mission` it belongs to is built last)."""
    field = _field(Mission, name)
    if not sec.has(name) and field.default is not dataclasses.MISSING:
        return field.default
    rule = rule_of(field)
    assert rule is not None
    return convert(rule, sec.get(name, expected(field)), sec.at(name))


def _field(cls: Any, name: str) -> dataclasses.Field[Any]:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


# -- the structured sections ---------------------------------------------------------------------------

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
        with sec.checked(WaypointPath, lambda field: re.sub(r"^waypoints\[0\]", "position", field)):
            return WaypointPath((represent(rule_of(_field(Obstacle, "position")), sec.data["position"]),))  # type: ignore[arg-type]
    return cast(WaypointPath, read(WaypointPath, sec))


def _obstacle(sec: Section) -> Obstacle:
    field = read(ObstacleField, Section({k: v for k, v in sec.data.items() if k in _keys(ObstacleField)},
                                        sec.place, _keys(ObstacleField)))
    if sec.has("position") == sec.has("waypoints"):
        raise sec.place.error("either position: [x, y] (with an optional velocity) or waypoints: "
                              "[[x, y], ...] with a speed", "both" if sec.has("position") else "neither")
    if sec.has("waypoints"):
        if sec.has("velocity"):
            raise sec.at("velocity").bad("no velocity with waypoints (give speed)", sec.data["velocity"])
        path = _path(Section({k: v for k, v in sec.data.items() if k in _PATH_KEYS}, sec.place, _PATH_KEYS))
        with sec.checked(Obstacle):
            return Obstacle(field=field, path=path)
    _only_with_waypoints(sec, "use velocity: [vx, vy] for a straight line")
    keys = ("position", "velocity")
    placed = Section({k: v for k, v in sec.data.items() if k in keys}, sec.place, keys)
    return cast(Obstacle, read(Obstacle, placed, {"field": lambda s, k: field}))


def _mission_spec(sec: Section, definition: ClusterDefinition, robots: RobotParams) -> MissionSpec:
    """The ``mission`` section; its shapes and headings are the cluster's and the robots' (checked here,
    where the file's order puts their errors, by the rule that :class:`Mission` checks them with)."""
    shape = shape_rule(definition)

    def shapes(s: Section, key: str) -> object:
        if key == "final_shape" and not s.has(key):
            return None
        return represent(shape, Section(s.get(key, shape.words), s.at(key), shape.names).data)

    def goal(s: Section, key: str) -> object:
        if not s.has(key):
            return None
        g = s.section(key, _GOAL_KEYS)
        given = represent(rule_of(_field(MissionSpec, "goal")), g.data)
        theta = given[2] if g.has("thetac") else represent(rule_of(_field(MissionSpec, "orientation")),  # type: ignore[index]
                                                          s.data.get("orientation", 0.0))
        return (*given[:2], theta)  # type: ignore[index]

    def headings(s: Section, key: str) -> object:
        if s.has(key) and s.data[key] is None:
            raise s.at(key).bad(headings_rule(definition).words, None)
        return represent(headings_rule(definition), s.data[key]) if s.has(key) else None

    spec = cast(MissionSpec, read(MissionSpec, sec, {"shape": shapes, "final_shape": shapes, "goal": goal,
                                                     "headings": headings}))
    with sec.checked(MissionSpec):
        check_spec(spec, definition, robots)
    return spec


def _field_or_null(sec: Section, key: str) -> ObstacleField | None:
    if not sec.has(key):
        return cast(ObstacleField | None, getattr(AvoidanceParams(), key))
    raw = sec.data[key]
    if raw is None:
        return None
    return cast(ObstacleField, read(ObstacleField, Section(raw, sec.at(key), _keys(ObstacleField))))


def _plugins(sec: Section, file: str) -> tuple[str, ...]:
    """``plugins: [file.py, package.module, ...]``, each imported now (files relative to the mission file),
    so that ``cluster`` may name the clusters they register."""
    as_list(sec.data.get("plugins", []), sec.at("plugins"), "a list of Python files (relative to the mission "
            "file) and module names that register clusters")
    names = cast(tuple[str, ...], _top(sec, "plugins"))
    resolved = []
    for i, name in enumerate(names):
        try:
            resolved.append(load(name, Path(file).parent))
        except PluginError as exc:
            raise sec.at("plugins").child(i).problem(str(exc)) from None
    return tuple(resolved)


def _cluster(sec: Section) -> tuple[str, int | None, ClusterDefinition]:
    """``cluster: NAME`` or ``cluster: {name: NAME, n: N}`` (for definitions that take a size)."""
    raw = sec.data.get("cluster", "triangle")
    size: int | None = None
    name_spec = field_spec(Mission, "cluster")
    if isinstance(raw, Mapping):
        inner = Section(raw, sec.at("cluster"), ("name", "n"))
        name = str(convert(name_spec, inner.get("name", name_spec.expected), inner.at("name")))
        if inner.has("n"):
            size = int(convert(ROBOTS, inner.data["n"], inner.at("n")))
    else:
        name = str(convert(name_spec, raw, sec.at("cluster")))
    try:
        definition = cluster(name, n=size)
    except KeyError:
        raise sec.at("cluster").bad(f"one of the clusters {', '.join(available())}", name) from None
    except (TypeError, ValueError) as exc:
        raise sec.at("cluster").problem(str(exc)) from None
    return name, size, definition


def _mission(data: object, file: str) -> Mission:
    """The mission of a mission file's mapping, read in the order a reader expects its errors: name,
    plugins, cluster, duration, tracker, physics rate, robots, mission, target, obstacles, the rest; then the
    rules that tie them together (:class:`Mission`)."""
    top = Place(file, "")
    if data is None:
        raise top.error("a mapping of mission keys", "an empty document")
    sec = Section(data, top, SECTIONS["Top level"][0])
    name = _top(sec, "name")
    plugin_list = _plugins(sec, file)
    _, cluster_size, definition = _cluster(sec)
    duration = _top(sec, "duration")
    tracker = read(TrackerParams, sec.section("tracker", SECTIONS["tracker"][0]))
    physics_rate = _top(sec, "physics_rate")
    robots_section = sec.section("robots", SECTIONS["robots"][0])
    robots = read(RobotParams, robots_section)
    poses = convert(poses_rule(definition), robots_section.get("initial_poses", poses_rule(definition).words),
                    robots_section.at("initial_poses"))   # checked here: the Mission is built last
    spec = _mission_spec(sec.section("mission", SECTIONS["mission"][0]), definition, robots)
    target = _path(sec.section("target", _PATH_KEYS)) if sec.has("target") else None
    obstacles = tuple(_obstacle(Section(item, sec.at("obstacles").child(i), SECTIONS["obstacles"][0]))
                      for i, item in enumerate(as_list(sec.data.get("obstacles", []), sec.at("obstacles"),
                                                       "a list of obstacles (each a mapping with position, "
                                                       "detection, avoidance, ...)")))
    avoidance = read(AvoidanceParams, sec.section("avoidance", SECTIONS["avoidance"][0]),
                     {"target": _field_or_null, "robots": _field_or_null})
    reshape = read(ReshapeParams, sec.section("reshape", SECTIONS["reshape"][0]))
    safety = read(SafetyParams, sec.section("safety", SECTIONS["safety"][0]))
    control = read(ControlParams, sec.section("control", SECTIONS["control"][0]))   # absent gains keep
    # their group's defaults
    metrics = read(MetricsParams, sec.section("metrics", SECTIONS["metrics"][0]))
    with sec.checked(Mission, _file_path):
        return Mission(name=name, cluster=definition.name, initial_poses=poses, mission=spec,
                       duration=duration, physics_rate=physics_rate, robots=robots, target=target,
                       obstacles=obstacles, tracker=tracker, avoidance=avoidance, reshape=reshape,
                       safety=safety, control=control, metrics=metrics,
                       description=_top(sec, "description"), seed=_top(sec, "seed"), source=file,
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

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A built-in mission's name (``clusterspace list``), or a mission file.
    plugins : sequence of str, optional
        Modules and ``.py`` files (relative to the current folder) that register clusters, imported before the
        file is read; the mission carries them after the file's own ``plugins``.
    overrides : mapping of str to object, optional
        Keys of the file set before it is validated, by dotted path, with the values a mission file takes:
        ``{"safety.enabled": False, "tracker.latency": 0.2, "mission.shape.beta": "50deg",
        "obstacles.0.position": [3, 1]}`` (a section the file leaves out is added).

    Returns
    -------
    Mission
        The mission; ``Mission.source`` is the file's path.

    Raises
    ------
    MissionError
        One line (file, key path, what was expected) for a missing file, invalid YAML or any invalid value,
        an overridden one included.
    clusterspace.errors.PluginError
        For a plugin of ``plugins`` that is not found or fails.

    Examples
    --------
    >>> import clusterspace as cs
    >>> mission = cs.load_mission("escort", overrides={"tracker.latency": 0.2})
    >>> mission.name, mission.cluster, mission.tracker.latency, mission.duration
    ('escort', 'triangle', 0.2, ...)
    >>> len(mission.initial_poses)
    3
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
    for key in spec.kind.keys:
        if getattr(spec, key) is not None:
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

