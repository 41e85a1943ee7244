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
import re
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import yaml

from clusterspace.angles import parse_angle
from clusterspace.errors import MissionError, SingularConfigurationError
from clusterspace.parameters import ParameterError, Sign, Spec

__all__ = ["Place", "Section", "as_list", "convert", "load_yaml", "read_text", "show"]

_S = TypeVar("_S", bound=str)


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


def load_yaml(text: str, file: str) -> object:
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


# -- places and messages -----------------------------------------------------------------------------

def show(value: object, limit: int = 60, depth: int = 0) -> str:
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
        text = "{" + ", ".join(f"{k}: {show(v, limit, depth + 1)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(show(v, limit, depth + 1) for v in value) + "]"
    else:
        text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


@dataclasses.dataclass(frozen=True)
class Place:
    """Where a value sits: the file and its dotted key path (``""`` for the top level)."""

    file: str
    path: str

    def child(self, key: str | int) -> Place:
        if isinstance(key, int):
            return Place(self.file, f"{self.path}[{key}]")
        return Place(self.file, f"{self.path}.{key}" if self.path else key)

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
        if key not in self.data:
            if default is None:
                raise self.at(key).error(spec.expected, "nothing (this key is required)")
            return default
        return convert(spec, self.data[key], self.at(key))

    def number(self, key: str, unit: str, *, sign: Sign = "any", default: float | None = None) -> float:
        return float(self.value(key, Spec("number", "", unit, sign), default))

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
        except SingularConfigurationError:
            raise
        except ValueError as exc:
            if isinstance(exc, MissionError):
                raise
            raise self.place.problem(" ".join(str(exc).split())) from None


def as_list(value: object, place: Place, expected: str, length: int | None = None,
           minimum: int = 0) -> list[object]:
    """``value`` as a list (of exactly ``length`` / at least ``minimum`` items)."""
    if not isinstance(value, list | tuple):
        raise place.bad(expected, value)
    if length is not None and len(value) != length:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}: {show(value)}")
    if len(value) < minimum:
        raise place.error(expected, f"{len(value)} item{'s' * (len(value) != 1)}")
    return list(value)


def read_text(path: Path, file: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError(f"{file}: expected a UTF-8 text file, got {exc.reason} at byte {exc.start}"
                           ) from None
    except OSError as exc:
        raise MissionError(f"{file}: cannot read the mission file: {exc.strerror or exc}") from None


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
        close = (difflib.get_close_matches(raw, spec.choices, n=1)
                 if spec.kind == "choice" and isinstance(raw, str) else [])
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise place.error(problem, show(raw) + hint)
    return value
