"""Reading YAML files strictly into parameter objects: one document, no key given twice, and every problem a
:class:`~clusterspace.errors.MissionError` of one line naming the file and the dotted key path.

:class:`Place` is where a value sits (file and key path); :class:`Section` a mapping of a document with
its allowed keys (an unknown key is an error with a "did you mean"). :func:`read` builds a parameter
object from a section: the reader says what the file's structure alone says (a mapping, a list, a key
unknown, twice or left out, invalid YAML), represents each value as its field takes it (:func:`represent`:
``"60deg"`` in radians, a list as a tuple) and leaves every rule to the object, whose
:class:`~clusterspace.parameters.ParameterError` it puts at its place in the file (:meth:`Section.checked`).
Mission files (:mod:`clusterspace.io.missions`) and ``bridge.yaml`` (:mod:`clusterspace.ros2.config`) are
read with them.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import stat
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

from clusterspace.angles import parse_angle
from clusterspace.errors import MissionError, SingularConfigurationError
from clusterspace.parameters import (
    Items,
    ParameterError,
    Rule,
    Spec,
    check,
    rule_of,
    show,
    show_value,
    spec_of,
    suggestion,
)

__all__ = ["Place", "Section", "as_list", "check_file", "convert", "expected", "file_kind", "load_yaml",
           "read", "read_text", "represent", "show"]

# -- reading YAML ------------------------------------------------------------------------------------

#: Bytes of a YAML file at most: a mission is a few kB, and 1 MB holds 10,000 waypoints (the most a path
#: takes); reading more would take seconds before any key is checked.
MAX_FILE_SIZE = 1_000_000
#: Nesting of mappings and lists at most: no mission key is deeper than 5.
MAX_DEPTH = 20
#: Digits of a number literal at most: 1e308 has 309; more is no float.
_MAX_DIGITS = 400


class LongNumber:
    """A number literal of more digits than any float has (or one that overflows it), kept as written so
    that a message can show it; no spec accepts it."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text if len(self.text) <= 40 else f"{self.text[:20]}...({len(self.text)} characters)"


#: Nodes (scalars, lists, mappings, aliases) of a document at most: 10,000 waypoints are 30,000.
MAX_NODES = 200_000

_Base: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when installed


class _Loader(_Base):  # type: ignore[misc, valid-type]
    """A safe YAML loader (libyaml's when available) that also reads ``1e-3`` as a number (YAML 1.2; YAML
    1.1 says string) and keeps number literals too long for a float as :class:`LongNumber`."""

    def construct_yaml_int(self, node: yaml.ScalarNode) -> object:
        text = str(node.value)
        if sum(c.isdigit() for c in text) > _MAX_DIGITS:
            return LongNumber(text)
        return super().construct_yaml_int(node)

    def construct_yaml_float(self, node: yaml.ScalarNode) -> object:
        text = str(node.value)
        if len(text) > _MAX_DIGITS:
            return LongNumber(text)
        value = super().construct_yaml_float(node)
        if isinstance(value, float) and math.isinf(value) and "inf" not in text.lower():
            return LongNumber(text)   # 1e400: too large for a float, not infinity as written
        return value


def _check_shape(text: str) -> None:
    """Raise ``MarkedYAMLError`` for nesting deeper than :data:`MAX_DEPTH` or more than :data:`MAX_NODES`
    nodes, reading the event stream (which needs no recursion and stops at the first excess)."""
    depth = nodes = 0
    for event in yaml.parse(text, Loader=_Base):
        if isinstance(event, yaml.NodeEvent):
            nodes += 1
            if nodes > MAX_NODES:
                raise yaml.MarkedYAMLError(problem=f"more than {MAX_NODES:,} values",
                                           problem_mark=event.start_mark)  # type: ignore[arg-type]
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                raise yaml.MarkedYAMLError(problem=f"nesting deeper than {MAX_DEPTH} levels",
                                           problem_mark=event.start_mark)  # type: ignore[arg-type]
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)


def _check_duplicates(node: yaml.Node, path: str, file: str, visited: set[int]) -> None:
    """Raise on a key given twice in one mapping (``yaml.safe_load`` would keep the last silently);
    ``visited``: the ids of the nodes already checked."""
    if id(node) in visited:  # an alias: already checked (and maybe recursive)
        return
    visited.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen: dict[object, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            child = Place(file, path).child(str(key)).path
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


def _where(text: str, position: int) -> str:
    """``"line L, column C: "`` of a byte offset into ``text`` encoded as UTF-8 (libyaml's positions)."""
    data = text.encode("utf-8", "replace")[:position]
    line = data.count(b"\n")
    column = len(data[data.rfind(b"\n") + 1:].decode("utf-8", "replace"))
    return f"line {line + 1}, column {column + 1}: "


def load_yaml(text: str, file: str) -> object:
    """The document in ``text``; YAML errors become one-line ``MissionError`` with the line. A text of more
    than :data:`MAX_FILE_SIZE` characters, :data:`MAX_NODES` values or :data:`MAX_DEPTH` levels of
    nesting is refused before it is built."""
    if len(text) > MAX_FILE_SIZE:
        raise MissionError(f"{file}: expected a YAML file of at most {MAX_FILE_SIZE // 1000} kB, got "
                           f"{len(text) / 1e6:.1f} MB")
    loader = None
    try:
        _check_shape(text)
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicates(node, "", file, set())
        return loader.construct_document(node)
    except UnicodeEncodeError as exc:   # a str holding lone surrogates (only from Python, not from a file)
        raise MissionError(f"{file}: expected text, got {exc.reason} at character {exc.start}") from None
    except yaml.reader.ReaderError as exc:
        character = f"#x{exc.character:04x}" if isinstance(exc.character, int) else repr(exc.character)
        raise MissionError(f"{file}: {_where(text, exc.position)}invalid YAML: the character {character} is "
                           "not allowed (control characters other than tab and line breaks are not)"
                           ) from None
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
        if loader is not None:
            loader.dispose()


# -- places and messages -----------------------------------------------------------------------------

def _key(key: str) -> str:
    """A key as a message shows it: as written, or quoted when it holds unprintable characters."""
    return key if key.isprintable() and len(key) <= 80 else repr(key[:80])


@dataclasses.dataclass(frozen=True)
class Place:
    """Where a value sits: the file and its dotted key path (``""`` for the top level)."""

    file: str
    path: str

    def child(self, key: str | int) -> Place:
        if isinstance(key, int):
            return Place(self.file, f"{self.path}[{key}]")
        name = _key(key)
        return Place(self.file, f"{self.path}.{name}" if self.path else name)

    def problem(self, message: str) -> MissionError:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return MissionError(f"{where}: {message}")

    def error(self, expected: str, found: str) -> MissionError:
        return self.problem(f"expected {expected}, got {found}")

    def bad(self, expected: str, value: object) -> MissionError:
        return self.error(expected, show(value))


class Section:
    """A mapping of a file: its place, its allowed keys, and the raw values given."""

    def __init__(self, data: object, place: Place, keys: Sequence[str]) -> None:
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

    def at(self, key: str) -> Place:
        return self.place.child(key)

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, expected: str) -> object:
        """The raw value of a required key."""
        if key not in self.data:
            raise self.at(key).error(expected, "nothing (this key is required)")
        return self.data[key]

    def section(self, key: str, keys: Sequence[str]) -> Section:
        """A nested section (empty when absent)."""
        return Section(self.data.get(key, {}), self.at(key), keys)

    @contextmanager
    def checked(self, cls: Any = None, paths: Callable[[str], str] = str) -> Iterator[None]:
        """Turn the :class:`ParameterError` of a parameter object (of class ``cls``) built from this section
        into a ``MissionError`` at the place it names (``paths``: the file's key path of an object's dotted
        field, where the two differ), with the value as written in the file."""
        try:
            yield
        except ParameterError as exc:
            raise self.error(exc, cls, paths(exc.field)) from None
        except (MissionError, SingularConfigurationError):
            raise
        except ValueError as exc:
            raise self.place.problem(" ".join(str(exc).split())) from None

    def error(self, exc: ParameterError, cls: Any, path: str) -> MissionError:
        """``exc`` at the key ``path`` (``mission.shape.p``, ``obstacles[1].velocity``) of this section."""
        return located(exc, self.place, self.data, path, _spec(cls, exc.field))


def located(exc: ParameterError, place: Place, data: object, path: str, spec: Spec | None) -> MissionError:
    """``exc`` as the ``MissionError`` of the key ``path`` below ``place`` (whose value is ``data``): what
    was found is said as written in the file, "nothing" for a key left out."""
    node, given = data, True
    for part in re.findall(r"\[\d+\]|[^.[\]]+", path):
        index: str | int = int(part[1:-1]) if part.startswith("[") else part
        place = place.child(index)
        items: Mapping[Any, object] = node if isinstance(node, Mapping) else (
            dict(enumerate(node)) if isinstance(node, list) else {})
        if index in items:
            node = items[index]
        else:
            given = False
    if exc.found is not None:
        found = exc.found
    elif given:
        found = show(node) + (suggestion(spec, node) if spec is not None else "")
    elif exc.value is not None:
        unit = f" {spec.unit}" if spec is not None and spec.unit else ""
        found = f"nothing (its default is {show_value(exc.value)}{unit})"
    else:
        found = "nothing (this key is required)"
    return place.error(exc.expected, found)


def _spec(cls: Any, name: str) -> Spec | None:
    """The spec of the field ``name`` of the dataclass ``cls`` (None for no such field, or no spec)."""
    fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
    return spec_of(fields[name]) if name in fields else None


def as_list(value: object, place: Place, expected: str) -> list[object]:
    """``value`` as a list."""
    if not isinstance(value, list | tuple):
        raise place.bad(expected, value)
    return list(value)


def expected(field: dataclasses.Field[Any]) -> str:
    """What a valid value of ``field`` is, in words (its rule's, else its doc)."""
    rule = rule_of(field)
    if isinstance(rule, Spec):
        return rule.expected
    return rule.words if rule is not None else str(field.metadata.get("doc", "a value"))


def represent(rule: Rule | None, raw: object) -> object:
    """A raw YAML value as the value of a field of ``rule``: angles and rates in radians, integers of a
    real number as floats, lists (and mappings of named items, in their order, None for a missing one) as
    tuples. A value that is not of its kind stays as written: the object's check refuses it."""
    if isinstance(rule, Spec) and rule.size is not None:
        rule = Items("", dataclasses.replace(rule, size=None))
    if isinstance(rule, Items):
        if rule.names and isinstance(raw, Mapping):
            raw = [raw.get(name) for name in rule.names]
        elif rule.one and isinstance(raw, str):
            raw = [raw]
        return tuple(represent(rule.rule(i), v) for i, v in enumerate(raw)) if isinstance(raw, list | tuple) \
            else raw
    if rule is None or isinstance(raw, bool):
        return raw
    if rule.kind in ("angle", "rate"):
        try:
            return parse_angle(raw, rate=rule.kind == "rate")
        except ValueError:
            return raw
    if rule.kind == "number" and isinstance(raw, int) and abs(raw) < 2**1023:
        return float(raw)
    return raw


def convert(rule: Rule, raw: object, place: Place) -> Any:
    """A raw YAML value read outside a parameter object, represented and checked by ``rule`` at ``place``."""
    value = represent(rule, raw)
    try:
        check(rule, "", value)
    except ParameterError as exc:
        raise located(exc, place, raw, exc.field, rule if isinstance(rule, Spec) else None) from None
    return value


def read(cls: Any, sec: Section, readers: Mapping[str, Callable[[Section, str], object]] | None = None,
         defaults: object = None) -> Any:
    """An instance of the parameter dataclass ``cls`` from ``sec``, its errors at their places: each key
    given is represented by its field's rule (or read by ``readers[key](sec, key)``; a field whose default is
    a parameter object is read as a nested section); absent keys take the attribute of ``defaults`` or else
    the field's default. What the file's structure says alone is said
    here: a required key left out, and ``null`` for a field that gives null no meaning."""
    readers = readers or {}
    values: dict[str, object] = {}
    for field in dataclasses.fields(cls):
        name = field.name
        if name in readers:
            values[name] = readers[name](sec, name)
        elif dataclasses.is_dataclass(field.default):   # a nested section: absent keys keep the default's
            default = field.default
            keys = [f.name for f in dataclasses.fields(default)]
            values[name] = read(type(default), sec.section(name, keys), defaults=default)
        elif sec.has(name):
            raw = sec.data[name]
            if raw is None and "null" not in field.metadata:
                raise sec.at(name).bad(expected(field), None)
            values[name] = represent(rule_of(field), raw)
        elif defaults is not None and rule_of(field) is not None:
            values[name] = getattr(defaults, name)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise sec.at(name).error(expected(field), "nothing (this key is required)")
    with sec.checked(cls):
        return cls(**values)


def file_kind(path: Path) -> str | None:
    """What is at ``path``: ``"a file"``, ``"a directory"``, ``"a named pipe (FIFO)"``, ``"a character
    device"``, ``"a block device"``, ``"a socket"``, ``"something else"``; None when nothing is."""
    try:
        mode = path.stat().st_mode
    except (OSError, ValueError):
        return None
    for test, kind in ((stat.S_ISREG, "a file"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "something else"


def check_file(path: Path, file: str, what: str = "file") -> None:
    """Raise ``MissionError`` unless ``path`` is a regular file; ``file`` names it in errors, ``what`` says
    what it should be (``"mission file"``)."""
    kind = file_kind(path)
    if kind is None:
        raise MissionError(f"{file}: the {what} does not exist")
    if kind != "a file":
        raise MissionError(f"{file}: expected a {what}, got {kind}")   # a FIFO blocks, /dev/zero never ends


def read_text(path: Path, file: str, what: str = "file") -> str:
    """The UTF-8 text of the regular file ``path`` (at most :data:`MAX_FILE_SIZE` bytes); ``file`` and
    ``what`` as for :func:`check_file`."""
    check_file(path, file, what)
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_FILE_SIZE + 1)
    except OSError as exc:
        raise MissionError(f"{file}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_SIZE:
        raise MissionError(f"{file}: expected a {what} of at most {MAX_FILE_SIZE // 1000} kB, got "
                           f"{path.stat().st_size / 1e6:.1f} MB")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError(f"{file}: expected a UTF-8 text file, got {exc.reason} at byte {exc.start}"
                           ) from None
