"""One rulebook (issue 26): a :class:`Mission` built in Python rejects exactly what a mission file rejects.

For every built-in mission and any leaf of the schema (a field of the mission's parameter objects that has
a rule: a number, an angle, a choice, a list of points, a shape ...), hypothesis draws a value — valid,
on a bound, past it, of another kind, NaN, None — and sets it both ways: with ``dataclasses.replace`` on the
objects, and in the mission file's mapping read by :func:`parse_mission`. Both must accept it or both
reject it, naming the same key. The cross-field rules (``metrics.transient < duration``, the gate speed,
a type's keys, headings only for holonomic robots, a shape that is not singular ...) are reached by the same
draws: a bound of one field moved past another's.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clusterspace.errors import MissionError
from clusterspace.io.missions import builtin_missions, load_mission, mission_to_dict, parse_mission
from clusterspace.missions import Mission
from clusterspace.parameters import Items, ParameterError, Rule, Spec, rule_of

SOURCE = "m.yaml"
#: Mission fields that the file writes in its own way (the cluster by name, the plugins relative to the file,
#: where it was read from): not values of a rule.
_STRUCTURE = {"cluster", "cluster_size", "plugins", "source"}
MISSIONS = {name: load_mission(name) for name in builtin_missions()}

Path = tuple[str | int, ...]


def leaves(obj: object, path: Path = ()) -> list[tuple[Path, dataclasses.Field[Any]]]:
    """Every field with a rule below the parameter object ``obj``, by its path of names and indices."""
    found = []
    for field in dataclasses.fields(obj):  # type: ignore[arg-type]
        if not path and field.name in _STRUCTURE:
            continue
        value = getattr(obj, field.name)
        if getattr(obj, "path", None) is not None and field.name in ("position", "velocity"):
            continue   # an obstacle on waypoints: its path says where it is
        if dataclasses.is_dataclass(value):
            found += leaves(value, (*path, field.name))
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            for i, item in enumerate(value):
                found += leaves(item, (*path, field.name, i))
        elif rule_of(field) is not None:
            found.append(((*path, field.name), field))
    return found


def _name(path: Path) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def in_python(obj: Any, path: Path, value: object) -> Any:
    """``obj`` with the field at ``path`` set to ``value``, each object on the way built again (and checked);
    a ParameterError names the field from the top."""
    head, *rest = path
    try:
        if isinstance(obj, tuple):
            assert isinstance(head, int)
            return (*obj[:head], in_python(obj[head], tuple(rest), value), *obj[head + 1:])
        new = in_python(getattr(obj, str(head)), tuple(rest), value) if rest else value
    except ParameterError as exc:
        name = f"[{head}]" if isinstance(head, int) else head
        joint = "" if exc.field.startswith("[") else "."
        raise ParameterError(f"{name}{joint}{exc.field}", exc.expected, exc.value, exc.found) from None
    return dataclasses.replace(obj, **{str(head): new})


def file_key(field: str) -> str:
    """The key path in a mission file of a dotted field of :class:`Mission` (as the reader places it)."""
    field = re.sub(r"^(obstacles\[\d+\])\.(?:path|field)\.", r"\1.", field)
    return f"robots.{field}" if field.startswith("initial_poses") else field


def as_written(rule: Rule | None, value: object) -> object:
    """``value`` as a mission file writes it: lists for tuples, a mapping of named items (a shape, a goal;
    items past the names under keys of their own)."""
    if isinstance(rule, Items) and rule.names and isinstance(value, tuple):
        return {(rule.names[i] if i < len(rule.names) else f"extra{i}"): as_written(rule.rule(i), v)
                for i, v in enumerate(value)}
    if isinstance(value, tuple):
        each = rule.rule if isinstance(rule, Items) else (lambda i: None)
        return [as_written(each(i), v) for i, v in enumerate(value)]
    return value


def file_of(mission: Mission) -> dict[str, Any]:
    """The mission's file, its target and moving obstacles written with waypoints (the file's other way,
    a ``position``, takes no ``speed``: a structure of the file, not a rule)."""
    data = mission_to_dict(mission)
    paths = [mission.target] + [ob.path for ob in mission.obstacles]
    places = [data, *data.get("obstacles", [])]
    keys = ["target"] + [None] * len(mission.obstacles)
    for path, place, key in zip(paths, places, keys, strict=True):
        if path is None:
            continue
        entry = place[key] if key else place
        entry.pop("position", None)
        entry.update(waypoints=[list(p) for p in path.waypoints], start_time=path.start_time,
                     **({"speed": path.speed} if path.speed is not None else {}))
    return data


def in_file(data: dict[str, Any], path: Path, field: dataclasses.Field[Any], value: object) -> dict[str, Any]:
    """The file's mapping with the key of ``path`` set to ``value`` as written (None: ``null`` where the
    field gives it a meaning, else the key left out where its default is None)."""
    keys = [p for p in path if p not in ("field", "path") or path[0] != "obstacles"]
    if keys[0] == "initial_poses":
        keys = ["robots", *keys]
    node: Any = data
    for key in keys[:-1]:
        node = node.setdefault(key, {}) if isinstance(key, str) else node[key]
    last = keys[-1]
    if value is None and "null" not in field.metadata and field.default is None:
        node.pop(last, None)
    else:
        node[last] = as_written(rule_of(field), value)
    return data


_TEXT = st.text(st.sampled_from("ab _/.\n\x00é"), max_size=6)


def scalars(rule: Rule | None) -> st.SearchStrategy[object]:
    """Values for a field of ``rule``: on and past its bounds, of other kinds, not finite."""
    near: list[object] = [0, 0.0, -1.0, 1.0, 0.5, 2, 1e300, -1e300, 2**64, math.nan, math.inf]
    if isinstance(rule, Spec):
        for bound in (rule.low, rule.high, rule.below):
            if bound is not None:
                near += [bound, bound * (1 + 1e-9) + 1e-12, bound * (1 - 1e-9) - 1e-12]
        near += list(rule.choices)
    return st.one_of(st.sampled_from(near), st.floats(-1e4, 1e4), st.integers(-5, 100), st.booleans(),
                     st.none(), _TEXT)


def values(rule: Rule | None, depth: int = 0) -> st.SearchStrategy[object]:
    """Values for a field of ``rule``: of its kind and structure, or not."""
    if isinstance(rule, Spec) and rule.size is not None:
        rule = Items("", dataclasses.replace(rule, size=None))
    if not isinstance(rule, Items) or depth > 2:
        return scalars(rule)
    size = len(rule.each) if isinstance(rule.each, tuple) else 2
    items = st.lists(st.integers(0, 3), min_size=max(0, size - 1), max_size=size + 1).flatmap(
        lambda picks: st.tuples(*(values(rule.rule(i), depth + 1) for i in range(len(picks)))))
    return st.one_of(items, items, scalars(None))


@st.composite
def cases(draw: st.DrawFn) -> tuple[str, Path, dataclasses.Field[Any], object]:
    name = draw(st.sampled_from(sorted(MISSIONS)))
    path, field = draw(st.sampled_from(leaves(MISSIONS[name])))
    return name, path, field, draw(values(rule_of(field)))


def _reads(mission: Mission, path: Path, field: dataclasses.Field[Any], value: object) -> str | None:
    """The file's verdict: None (read), else its message."""
    try:
        parse_mission(in_file(file_of(mission), path, field, value), SOURCE)
    except MissionError as exc:
        return str(exc)
    return None


def test_the_file_of_every_built_in_mission_reads_back_to_it() -> None:
    for mission in MISSIONS.values():
        assert parse_mission(file_of(mission), mission.source) == mission
        assert leaves(mission)


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_a_mission_built_in_python_rejects_exactly_what_a_file_rejects(
        case: tuple[str, Path, dataclasses.Field[Any], object]) -> None:
    name, path, field, value = case
    mission = MISSIONS[name]
    try:
        in_python(mission, path, value)
        python = None
    except ParameterError as exc:
        python = exc
    message = _reads(mission, path, field, value)
    where = f"{name}: {_name(path)} = {value!r}"
    if python is None:
        assert message is None, f"{where}: Python accepts it, the file says {message}"
        return
    assert message is not None, f"{where}: the file accepts it, Python says {python}"
    key = file_key(python.field)
    assert message.startswith(f"{SOURCE}: {key}: ") or message.startswith(f"{SOURCE}: {key}."), \
        f"{where}: Python names {key} ({python}), the file says {message}"


@pytest.mark.parametrize(("path", "value", "key"), [
    (("metrics", "transient"), 1e6, "metrics.transient"),
    (("mission", "orientation"), 1e9, "mission.orientation"),
    (("robots", "model"), "holonomic", None),
])
def test_examples_of_the_rulebook(path: Path, value: object, key: str | None) -> None:
    """A few draws of the property written out (they show what it compares)."""
    mission = MISSIONS["escort"]
    field = next(f for p, f in leaves(mission) if p == path)
    message = _reads(mission, path, field, value)
    if key is None:
        in_python(mission, path, value)
        assert message is None
        return
    with pytest.raises(ParameterError) as info:
        in_python(mission, path, value)
    assert file_key(info.value.field) == key
    assert message is not None
    assert message.startswith(f"{SOURCE}: {key}: expected {info.value.expected}")
