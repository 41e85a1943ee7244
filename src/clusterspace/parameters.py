"""Parameter objects: frozen dataclasses whose fields say their kind, unit, sign, range and meaning.

Every setting of a mission is a field of a frozen dataclass declared with :func:`number`,
:func:`angle`, :func:`rate`, :func:`integer`, :func:`flag` or :func:`choice` (or a nested parameter
object). The field's :class:`Spec` is the one description of the setting:

- :func:`validate` (called by each class's ``__post_init__``) checks every field against its spec (a
  tuple field against its :class:`Items`), so a parameter object built in Python is as valid as one read
  from a file;
- :mod:`clusterspace.io.reader` reads a file's sections into the objects and turns their
  :class:`ParameterError` into the file's place (``file: key.path: expected ..., got ...``): it checks no
  value itself;
- the reference tables of ``docs/missions.md`` and ``docs/ros2.md`` are checked against the specs.

Every number has a physical range (``low``/``high``/``below``) with the reason for it (``why``): what
passes validation is a mission that runs, in finite time and memory, with finite outputs. The limits
shared by many fields are the constants below (``MAX_SPEED``, ...), each with its reason.

Only rules that tie several fields together are written by hand, each in its class's
``__post_init__``, raising a :class:`ParameterError` that names the field by its dotted path.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import math
import re
import reprlib
import textwrap
from collections.abc import Mapping
from typing import Any, Literal, NamedTuple

__all__ = ["ANGLE", "COORDINATE", "MAX_ANGLE", "MAX_GAIN", "MAX_LENGTH", "MAX_POSITION", "MAX_RATE",
           "MAX_SPEED", "MAX_TIME", "MIN_POSITIVE", "POINT", "Items", "Kind", "ParameterError", "Rule",
           "Sign", "Spec", "angle", "check", "choice", "field_spec", "flag", "integer", "items", "number",
           "parameters_doc", "parse_text", "rate", "rule_of", "show", "show_value", "spec_of", "suggestion",
           "text", "validate"]

Kind = Literal["number", "angle", "rate", "integer", "flag", "choice", "text"]
Sign = Literal["any", "positive", "non-negative"]

_SIGN_WORDS: dict[Sign, str] = {"any": "", "positive": "positive ", "non-negative": "non-negative "}


class Limit(NamedTuple):
    """A bound shared by many fields, and why it is there."""

    value: float
    why: str


#: m/s: speeds of robots, bodies and paths.
MAX_SPEED = Limit(100.0, "100 m/s (360 km/h) is faster than any mobile robot or anything it escorts")
#: rad/s: turn rates.
MAX_ANGULAR_RATE = Limit(100.0, "100 rad/s is 16 turns a second, faster than any robot turns")
#: s: times and time constants.
MAX_TIME = Limit(86400.0, "a day: longer than any mission's time or time constant")
#: Hz: the tracker's and the physics' rates.
MAX_RATE = Limit(1000.0, "a 1 ms period resolves the motion of any mobile robot, and a faster one only "
                         "costs time and memory")
#: m: sizes (radii, formations, fields, margins, tolerances).
MAX_LENGTH = Limit(1e4, "10 km is larger than any formation, body or field around one")
#: m: coordinates of positions (poses, waypoints, goals).
MAX_POSITION = Limit(1e7, "10,000 km holds any local or UTM frame with millimetre resolution")
#: rad: angles (wrapped to [-π, π) anyway).
MAX_ANGLE = Limit(1000.0, "angles are wrapped to [-π, π): more than 1000 rad is a typing error")
#: 1/s and other gains.
MAX_GAIN = Limit(1000.0, "a gain of 1000 acts within 1 ms, faster than any control period")
#: The smallest value of a positive quantity that the controller divides by or scales with.
MIN_POSITIVE = Limit(1e-3, "0.001 in the field's unit is below any physical value and keeps its "
                           "reciprocal finite")


#: The value of an error, shown in bounded time and length (it may be a file's deeply aliased list).
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 10, 10, 10
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 80


def shown(value: object) -> str:
    """``value`` as an error message quotes it: its repr, cut short (an integer of thousands of digits,
    which Python will not write out, by its size)."""
    try:
        return _REPR.repr(value)
    except ValueError:   # int → str beyond sys.get_int_max_str_digits()
        return f"an integer of {abs(value).bit_length() if isinstance(value, int) else '?'} bits"


class ParameterError(ValueError):
    """A parameter value that breaks a rule: ``field`` (its dotted path from the object that raises:
    ``max_speed``, ``mission.shape.p``, ``initial_poses[2][1]``), what was ``expected`` and the value;
    ``found`` says what was found when that is not the value itself (``"2 items"``,
    ``"differential_drive robots"``).
    Its text is ``"<field>: expected <expected>, got <found or value>"``."""

    def __init__(self, field: str, expected: str, value: object, found: str | None = None) -> None:
        super().__init__(f"{field}: expected {expected}, got {shown(value) if found is None else found}")
        self.field, self.expected, self.value, self.found = field, expected, value, found


@dataclasses.dataclass(frozen=True)
class Spec:
    """What a parameter field holds."""

    kind: Kind
    doc: str
    unit: str = ""                       # SI unit ("" dimensionless); angles rad, rates rad/s
    sign: Sign = "any"
    low: float | None = None             # inclusive physical limits (None: unbounded)
    high: float | None = None
    choices: tuple[str, ...] = ()
    size: int | None = None              # a list of exactly this many values (e.g. [k_ax, k_ay])
    below: float | None = None           # exclusive upper limit
    words: str | None = None             # what a valid value is, when the generic words say it badly
    why: str = ""                        # the reason for the range (docs/missions.md states it)
    pattern: str | None = None           # text: a regular expression the whole string must match

    @property
    def expected(self) -> str:
        """What a valid value is, in words: ``"a positive number (m/s)"``."""
        if self.words is not None:
            return self.words
        if self.size is not None:
            each = dataclasses.replace(self, size=None, words=None)
            return f"a list of {self.size} values, each {each.expected}"
        if self.kind == "flag":
            return "true or false"
        if self.kind == "text":
            return "a string" if self.high is None else f"a string of at most {_show(self.high)} characters"
        if self.kind == "choice":
            return f"one of {', '.join(self.choices)}"
        sign = _SIGN_WORDS[self.sign]
        if self.kind in ("integer", "number"):
            phrase = f"{sign}{self.kind}" + (f" ({self.unit})" if self.unit else "")
        else:
            example = '"6deg/s"' if self.kind == "rate" else '"60deg"'
            noun = "angular rate" if self.kind == "rate" else "angle"
            phrase = f"{sign}{noun} ({self.unit} or e.g. {example})"
        text = f"{'an' if phrase[0] in 'aeiou' else 'a'} {phrase}"
        bounds = []
        if self.low is not None and self.high is not None and self.low == -self.high:
            bounds.append(f"at most {_show(self.high)} in magnitude")
        else:
            if self.low is not None:
                bounds.append(f"at least {_show(self.low)}")
            if self.high is not None:
                bounds.append(f"at most {_show(self.high)}")
        if self.below is not None:
            bounds.append(f"less than {_show(self.below)}")
        return text + (f", {' and '.join(bounds)}" if bounds else "")

    def problem(self, value: object) -> str | None:
        """None if ``value`` (already converted: a float, int, bool or str) is valid, else
        :attr:`expected`."""
        if self.size is not None:
            each = dataclasses.replace(self, size=None, words=None)
            if not isinstance(value, tuple | list) or len(value) != self.size or any(
                    each.problem(v) is not None for v in value):
                return self.expected
            return None
        if self.kind == "flag":
            return None if isinstance(value, bool) else self.expected
        if self.kind == "text":
            if not isinstance(value, str) or not (value == "" or value.isprintable()):
                return self.expected    # control characters, lone surrogates, line breaks
            if (self.high is not None and len(value) > self.high) or (
                    self.pattern is not None and re.fullmatch(self.pattern, value) is None):
                return self.expected
            return None
        if self.kind == "choice":
            return None if isinstance(value, str) and value in self.choices else self.expected
        if isinstance(value, bool) or not isinstance(value, int | float):
            return self.expected
        if self.kind == "integer" and not isinstance(value, int):
            return self.expected
        x: float | int
        if self.kind == "integer":   # compared exactly: 2**63 is not at most 2**63 - 1
            x = value
        else:
            x = float(value) if not isinstance(value, int) or abs(value) < 2**1023 else math.inf
            if not math.isfinite(x):
                return self.expected
        if (self.sign == "positive" and not x > 0) or (self.sign == "non-negative" and not x >= 0):
            return self.expected
        if ((self.low is not None and x < self.low) or (self.high is not None and x > self.high)
                or (self.below is not None and not x < self.below)):
            return self.expected
        return None


#: The words of a flag on a command line (any case): those a mission file reads as true or false (YAML's
#: true/false, on/off, yes/no), and 1/0.
FLAG_WORDS: dict[str, bool] = {"true": True, "on": True, "yes": True, "1": True,
                               "false": False, "off": False, "no": False, "0": False}


def parse_text(spec: Spec, text: str) -> Any:
    """The value of ``text`` (a command-line argument) for ``spec``, checked against it: a number, an
    integer, an angle or rate (a number in rad, or ``"60deg"``, ``"6deg/s"`` as in a mission file), a flag
    (:data:`FLAG_WORDS`), a choice or a text. Raises ``ValueError`` with ``"expected <what>, got <text>"``
    (and, for a choice, the name it may have meant)."""
    shown = repr(text) if len(text) <= 40 else repr(text[:30] + "...")
    value: object = text
    if spec.kind == "flag":
        value = FLAG_WORDS.get(text.strip().lower(), text)
    elif spec.kind in ("number", "integer", "angle", "rate"):
        try:
            value = int(text) if spec.kind == "integer" else float(text)
        except (ValueError, OverflowError):
            value = math.nan if spec.kind != "integer" else 0.5   # not a number: rejected below
            if spec.kind in ("angle", "rate"):
                from clusterspace.angles import parse_angle  # imports numba: not for every --help

                with contextlib.suppress(ValueError):
                    value = parse_angle(text.strip(), rate=spec.kind == "rate")
    if spec.problem(value) is not None:
        raise ValueError(f"expected {spec.expected}, got {shown}{suggestion(spec, text)}")
    return value


def suggestion(spec: Spec, raw: object) -> str:
    """``" (did you mean 'holonomic'?)"``: for a choice written ``raw``, the choice closest to it; "" for
    none and for other kinds."""
    if spec.kind != "choice" or not isinstance(raw, str):
        return ""
    close = difflib.get_close_matches(raw, spec.choices, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def show_value(value: object) -> str:
    """A parameter's value as a mission file writes it: ``true``/``false``, a name or an integer as it is, a
    real number in ``%g`` (``0.05``, ``1e-06``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _show(bound: float) -> str:
    """A bound as written: integers exactly, other numbers with %g."""
    return str(bound) if isinstance(bound, int) else f"{bound:g}"


def _field(default: Any, spec: Spec, null: str = "") -> Any:
    """A field of ``spec``; ``null``: what a file's ``null`` means for it (without it, null is no value)."""
    return dataclasses.field(default=default, metadata={"spec": spec, **({"null": null} if null else {})})


def _bound(limit: Limit | float | None) -> float | None:
    return limit.value if isinstance(limit, Limit) else limit


def _why(why: str, *limits: Limit | float | None) -> str:
    """The reasons of the shared limits and ``why``, joined by "; " (no reason holds one)."""
    return "; ".join(dict.fromkeys([*(lim.why for lim in limits if isinstance(lim, Limit)),
                                    *([why] if why else [])]))


def number(default: Any, unit: str, doc: str, *, sign: Sign = "any", low: Limit | float | None = None,
           high: Limit | float | None = None, below: float | None = None, size: int | None = None,
           words: str | None = None, why: str = "", null: str = "") -> Any:
    """A real number in ``unit`` ("" dimensionless), or a tuple of ``size`` of them, in ``[low, high]``
    (and below ``below``); a :class:`Limit` bound brings its reason into ``why``. ``default`` may be
    ``dataclasses.MISSING`` (a required field); ``words`` replace the generic description of a valid
    value in messages."""
    return _field(default, Spec("number", doc, unit, sign, _bound(low), _bound(high), size=size, below=below,
                                words=words, why=_why(why, low, high)), null)


def angle(default: Any, doc: str, *, sign: Sign = "any", low: Limit | float | None = None,
          high: Limit | float = MAX_ANGLE, why: str = "") -> Any:
    """An angle (rad; mission files also take ``"60deg"``), by default at most ``MAX_ANGLE`` in
    magnitude."""
    return _angular("angle", default, doc, "rad", sign, low, high, why)


def rate(default: Any, doc: str, *, sign: Sign = "any", low: Limit | float | None = None,
         high: Limit | float = MAX_ANGULAR_RATE, unit: str = "rad/s", why: str = "") -> Any:
    """An angular rate (rad/s; mission files also take ``"6deg/s"``), by default at most
    ``MAX_ANGULAR_RATE`` in magnitude."""
    return _angular("rate", default, doc, unit, sign, low, high, why)


def _angular(kind: Kind, default: Any, doc: str, unit: str, sign: Sign, low: Limit | float | None,
             high: Limit | float, why: str) -> Any:
    """An angle or a rate in ``[low, high]``; without ``low``, a quantity of either sign is at least
    ``-high``."""
    bottom = -float(_bound(high)) if low is None and sign == "any" else _bound(low)  # type: ignore[arg-type]
    return _field(default, Spec(kind, doc, unit, sign, bottom, _bound(high), why=_why(why, low, high)))


def integer(default: Any, doc: str, *, sign: Sign = "non-negative", low: float | None = None,
            high: float | None = None, words: str | None = None, why: str = "") -> Any:
    """An integer in ``[low, high]``."""
    return _field(default, Spec("integer", doc, "", sign, low, high, words=words, why=why))


def flag(default: bool, doc: str) -> Any:
    """true or false."""
    return _field(default, Spec("flag", doc))


def choice(default: Any, choices: tuple[str, ...], doc: str) -> Any:
    """One of ``choices``."""
    return _field(default, Spec("choice", doc, choices=choices))


def text(default: Any, doc: str, *, high: int | None = None, pattern: str | None = None,
         words: str | None = None, why: str = "", null: str = "") -> Any:
    """A string of printable characters (at most ``high`` of them, matching ``pattern``)."""
    return _field(default, Spec("text", doc, high=high, pattern=pattern, words=words, why=why), null)


def items(default: Any, rule: Items, doc: str, null: str = "") -> Any:
    """A tuple field whose value ``rule`` checks (``dataclasses.MISSING``: required)."""
    return dataclasses.field(default=default, metadata={"doc": doc, "items": rule,
                                                        **({"null": null} if null else {})})


def spec_of(field: dataclasses.Field[Any]) -> Spec | None:
    """The spec of a parameter field (None for the fields declared without one)."""
    spec = field.metadata.get("spec")
    return spec if isinstance(spec, Spec) else None


def field_spec(cls: Any, name: str) -> Spec:
    """The spec of field ``name`` of the parameter dataclass ``cls``."""
    for field in dataclasses.fields(cls):
        if field.name == name:
            spec = spec_of(field)
            if spec is None:
                raise TypeError(f"{cls.__name__}.{name} has no spec")
            return spec
    raise TypeError(f"{cls.__name__} has no field {name!r}")


def rule_of(field: dataclasses.Field[Any]) -> Spec | Items | None:
    """What checks a field: its :class:`Spec`, its :class:`Items`, or None (a nested object, a plain
    field)."""
    rule = field.metadata.get("spec", field.metadata.get("items"))
    return rule if isinstance(rule, Spec | Items) else None


def validate(obj: object) -> None:
    """Raise :class:`ParameterError` for the first field of the dataclass ``obj`` whose value breaks its
    rule (None is accepted where the default is None or the field says what null means)."""
    for field in dataclasses.fields(obj):  # type: ignore[arg-type]
        rule = rule_of(field)
        if rule is None:
            continue
        value = getattr(obj, field.name)
        if value is None and (field.default is None or "null" in field.metadata):
            continue
        check(rule, field.name, value)



def parameters_doc(cls: Any, **plain: str) -> str:
    """The numpydoc ``Parameters`` section of the parameter dataclass ``cls``, from its fields' specs.

    Each field's meaning is said once, in its spec (or the ``doc`` of its metadata): the class docstring
    takes it from there.

    Parameters
    ----------
    cls : type
        A parameter dataclass.
    **plain : str
        The meaning of each field declared without a spec or a doc, by name.

    Returns
    -------
    str
        The section: ``name : type`` and its meaning (unit, default) for every field of the constructor.
    """
    lines = ["Parameters", "----------"]
    for field in dataclasses.fields(cls):
        if not field.init:
            continue
        spec = spec_of(field)
        doc = spec.doc if spec is not None else field.metadata.get("doc", plain.get(field.name))
        if doc is None:
            raise TypeError(f"{cls.__name__}.{field.name} has no spec, doc or plain meaning")
        sentence = doc if re.match(r"\w,", doc) else doc[:1].upper() + doc[1:]   # "n, ..." stays a symbol
        required = field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING
        scalar = isinstance(field.default, bool | int | float | str) and not required
        text = (f"{sentence}." + (f" Unit: {spec.unit}." if spec is not None and spec.unit else "")
                + (f" Default ``{field.default!r}``." if scalar else ""))
        kind = field.type.__name__ if isinstance(field.type, type) else field.type
        lines += [f"{field.name} : {kind}" + ("" if required else ", optional"),
                  textwrap.fill(text, 106, initial_indent="    ", subsequent_indent="    ",
                                break_on_hyphens=False)]
    return "\n".join(lines)

@dataclasses.dataclass(frozen=True)
class Items:
    """What a tuple field holds: a list (in a file; a mapping when the items have ``names``) of at least
    ``minimum`` and at most ``maximum`` items, each checked by ``each`` — one rule for every item, or a
    tuple of one rule per item, which fixes the length."""

    words: str                                    # what it is: "a point [x, y] (m)"
    each: Spec | Items | tuple[Spec | Items, ...]
    minimum: int = 0
    maximum: int | None = None
    names: tuple[str, ...] = ()                   # the items' names (``goal.xc``, not ``goal[0]``)
    one: bool = False                             # a file may write a single item without the list

    def rule(self, index: int) -> Spec | Items | None:
        """The rule of item ``index`` (None: there is no such item)."""
        if not isinstance(self.each, tuple):
            return self.each
        return self.each[index] if index < len(self.each) else None

    def item(self, name: str, index: int) -> str:
        """The name of item ``index`` of the field ``name``."""
        return f"{name}.{self.names[index]}" if self.names else f"{name}[{index}]"


Rule = Spec | Items

#: A coordinate (m) of a position: a pose, a waypoint, a goal, a corner of the bridge's workspace.
COORDINATE = Spec("number", "", "m", low=-MAX_POSITION.value, high=MAX_POSITION.value, why=MAX_POSITION.why)
#: An angle as written in poses, goals, shapes and headings.
ANGLE = Spec("angle", "", "rad", low=-MAX_ANGLE.value, high=MAX_ANGLE.value, why=MAX_ANGLE.why)
#: A position [x, y] (m).
POINT = Items("a point [x, y] (m)", (COORDINATE, COORDINATE))


def check(rule: Rule, name: str, value: object) -> None:
    """Raise :class:`ParameterError` naming ``name`` — or the item that breaks it, ``name[2]``, ``name.xc`` —
    unless ``value`` passes ``rule``."""
    if isinstance(rule, Spec):
        if rule.size is None:
            expected = rule.problem(value)
            if expected is not None:
                raise ParameterError(name, expected, value)
            return
        rule = Items(rule.expected, (dataclasses.replace(rule, size=None, words=None),) * rule.size)
    if not isinstance(value, tuple | list):
        raise ParameterError(name, rule.words, value)
    count = f"{len(value)} item{'s' * (len(value) != 1)}"
    if isinstance(rule.each, tuple) and len(value) != len(rule.each):
        raise ParameterError(name, rule.words, value, f"{count}: {show(value)}")
    if len(value) < rule.minimum:
        raise ParameterError(name, rule.words, value, count)
    if rule.maximum is not None and len(value) > rule.maximum:
        raise ParameterError(name, f"{rule.words}, at most {rule.maximum}", value, count)
    for i, item in enumerate(value):
        check(rule.rule(i), rule.item(name, i), item)  # type: ignore[arg-type]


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
