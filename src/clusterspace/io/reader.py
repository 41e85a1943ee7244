"""Reading YAML files strictly: one document, no key given twice, and every problem a
:class:`~clusterspace.errors.MissionError` of one line naming the file and the dotted key path.

:class:`Place` is where a value sits (file and key path); :class:`Section` a mapping of a document with
its allowed keys (an unknown key is an error with a "did you mean"). Mission files
(:mod:`clusterspace.io.missions`) and the bridge's topic files (:mod:`clusterspace.ros2.config`) are read
with them.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import stat
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import yaml

from clusterspace.angles import parse_angle
from clusterspace.errors import MissionError, SingularConfigurationError
from clusterspace.parameters import MAX_POSITION, ParameterError, Sign, Spec, suggestion

__all__ = [
    "COORDINATE",
    "MAX_DEPTH",
    "MAX_FILE_SIZE",
    "MAX_NODES",
    "LongNumber",
    "Place",
    "Section",
    "as_list",
    "check_file",
    "convert",
    "file_kind",
    "load_yaml",
    "point",
    "read_text",
    "show",
]

_S = TypeVar("_S", bound=str)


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

def show(value: object, limit: int = 60) -> str:
    """A short one-line rendering of a value as written in YAML (``null``, ``true``, ``[1, 2]``), cut at
    ``limit`` characters. It reads no more of a value than it shows, however large or deeply aliased."""
    parts: list[str] = []
    budget = [limit + 1]

    def put(text: str) -> bool:
        parts.append(text[:budget[0]])
        budget[0] -= len(text)
        return budget[0] > 0

    def walk(v: object, depth: int) -> bool:
        if depth > 3:
            return put("...")
        if v is None:
            return put("null")
        if isinstance(v, bool):
            return put("true" if v else "false")
        if isinstance(v, str):
            return put(repr(v[:limit + 1]))
        if isinstance(v, int) and v.bit_length() > 200:
            return put(f"{'-' if v < 0 else ''}an integer of {round(v.bit_length() * 0.30103)} digits")
        if isinstance(v, Mapping):
            if not put("{"):
                return False
            for i, (k, item) in enumerate(v.items()):
                if i and not put(", "):
                    return False
                if not walk(k, depth + 1) or not put(": ") or not walk(item, depth + 1):
                    return False
            return put("}")
        if isinstance(v, list | tuple):
            if not put("["):
                return False
            for i, item in enumerate(v):
                if (i and not put(", ")) or not walk(item, depth + 1):
                    return False
            return put("]")
        return put(" ".join(repr(v).split()))

    walk(value, 0)
    text = "".join(parts)
    return text if len(text) <= limit else text[:limit - 3] + "..."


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
    """A mapping of a mission file: its place, its allowed keys, and the raw values given."""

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

    def value(self, key: str, spec: Spec, default: object = None) -> Any:
        """The value of ``key`` converted and checked by ``spec``; ``default`` when absent (None:
        required)."""
        if key not in self.data and default is not None:
            return default
        return convert(spec, self.get(key, spec.expected), self.at(key))

    def number(self, key: str, unit: str, *, sign: Sign = "any", default: float | None = None,
               low: float | None = None, high: float | None = None) -> float:
        return float(self.value(key, Spec("number", "", unit, sign, low, high), default))

    def integer(self, key: str, *, default: int | None = None) -> int:
        return int(self.value(key, Spec("integer", ""), default))

    def boolean(self, key: str, *, default: bool | None = None) -> bool:
        return bool(self.value(key, Spec("flag", ""), default))

    def string(self, key: str, *, default: str | None = None) -> str:
        return str(self.value(key, Spec("text", ""), default))

    def choice(self, key: str, choices: tuple[_S, ...], *, default: _S | None = None) -> _S:
        value: _S = self.value(key, Spec("choice", "", choices=choices), default)
        return value

    @contextmanager
    def checked(self) -> Iterator[None]:
        """Turn a parameter object's own :class:`ParameterError` into a ``MissionError`` at the key it
        names, with the value as written in the file."""
        try:
            yield
        except ParameterError as exc:
            raw = self.data.get(exc.field, exc.value)
            raise self.at(exc.field).bad(exc.expected, raw) from None
        except (MissionError, SingularConfigurationError):
            raise
        except ValueError as exc:
            raise self.place.problem(" ".join(str(exc).split())) from None


def as_list(value: object, place: Place, expected: str, length: int | None = None,
            minimum: int = 0, maximum: int | None = None) -> list[object]:
    """``value`` as a list (of exactly ``length`` / at least ``minimum`` / at most ``maximum`` items)."""
    if not isinstance(value, list | tuple):
        raise place.bad(expected, value)
    if length is not None and len(value) != length:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}: {show(value)}")
    if len(value) < minimum:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}")
    if maximum is not None and len(value) > maximum:
        raise place.error(f"{expected}, at most {maximum}", f"{len(value)} items")
    return list(value)


#: A coordinate (m) of a position: a pose, a waypoint, a goal, a corner of the bridge's workspace.
COORDINATE = Spec("number", "", "m", low=-MAX_POSITION.value, high=MAX_POSITION.value, why=MAX_POSITION.why)


def point(value: object, place: Place, expected: str = "a point [x, y] (m)",
          spec: Spec = COORDINATE) -> tuple[float, float]:
    """Two numbers ``[x, y]`` of ``spec`` (by default coordinates, m)."""
    items = as_list(value, place, expected, length=2)
    x, y = (float(convert(spec, v, place.child(i))) for i, v in enumerate(items))
    return x, y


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


def convert(spec: Spec, raw: object, place: Place) -> Any:
    """A raw YAML value as the value of a field of ``spec`` (checked against it)."""
    if spec.size is not None:
        each = dataclasses.replace(spec, size=None, words=None)
        items = as_list(raw, place, spec.expected, length=spec.size)
        return tuple(convert(each, v, place.child(i)) for i, v in enumerate(items))
    value: object = raw
    if spec.kind in ("angle", "rate"):
        try:
            value = parse_angle(raw, rate=spec.kind == "rate")
        except ValueError:
            raise place.bad(spec.expected, raw) from None
    elif spec.kind == "number" and isinstance(raw, int) and not isinstance(raw, bool):
        value = float(raw) if abs(raw) < 2**1023 else raw
    problem = spec.problem(value)
    if problem is not None:
        raise place.error(problem, show(raw) + suggestion(spec, raw))
    return value
