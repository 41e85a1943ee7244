"""Parameter objects: frozen dataclasses whose fields say their kind, unit, sign, range and meaning.

Every setting of a mission is a field of a frozen dataclass declared with :func:`number`,
:func:`angle`, :func:`rate`, :func:`integer`, :func:`flag` or :func:`choice` (or a nested parameter
object). The field's :class:`Spec` is the one description of the setting:

- :func:`validate` (called by each class's ``__post_init__``) checks every field against its spec, so a
  parameter object built in Python is as valid as one read from a file;
- :mod:`clusterspace.io.missions` reads and writes mission files from the specs (the same
  :meth:`Spec.problem` check, with the value as written in the file);
- the reference tables of ``docs/missions.md`` are checked against the specs.

Only rules that tie several fields together are written by hand, each in its class's
``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

__all__ = ["Kind", "ParameterError", "Sign", "Spec", "angle", "choice", "flag", "integer", "number", "rate",
           "spec_of", "text", "validate"]

Kind = Literal["number", "angle", "rate", "integer", "flag", "choice", "text"]
Sign = Literal["any", "positive", "non-negative"]

_SIGN_WORDS: dict[Sign, str] = {"any": "", "positive": "positive ", "non-negative": "non-negative "}


class ParameterError(ValueError):
    """A parameter value out of its range: ``field`` (the field name), what was ``expected`` and the
    value. Its text is ``"<field>: expected <expected>, got <value>"``."""

    def __init__(self, field: str, expected: str, value: object) -> None:
        super().__init__(f"{field}: expected {expected}, got {value!r}")
        self.field, self.expected, self.value = field, expected, value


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
            return "a string"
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
        if self.low is not None:
            bounds.append(f"at least {self.low:g}")
        if self.high is not None:
            bounds.append(f"at most {self.high:g}")
        if self.below is not None:
            bounds.append(f"less than {self.below:g}")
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
            return None if isinstance(value, str) else self.expected
        if self.kind == "choice":
            return None if value in self.choices else self.expected
        if isinstance(value, bool) or not isinstance(value, int | float):
            return self.expected
        if self.kind == "integer" and not isinstance(value, int):
            return self.expected
        x = float(value) if not isinstance(value, int) or abs(value) < 2**1023 else math.inf
        if not math.isfinite(x):
            return self.expected
        if (self.sign == "positive" and not x > 0) or (self.sign == "non-negative" and not x >= 0):
            return self.expected
        if ((self.low is not None and x < self.low) or (self.high is not None and x > self.high)
                or (self.below is not None and not x < self.below)):
            return self.expected
        return None


def _field(default: Any, spec: Spec) -> Any:
    return dataclasses.field(default=default, metadata={"spec": spec})


def number(default: Any, unit: str, doc: str, *, sign: Sign = "any", low: float | None = None,
           high: float | None = None, below: float | None = None, size: int | None = None,
           words: str | None = None) -> Any:
    """A real number in ``unit`` ("" dimensionless), or a tuple of ``size`` of them. ``default`` may be
    ``dataclasses.MISSING`` (a required field); ``words`` replace the generic description of a valid
    value in messages."""
    return _field(default, Spec("number", doc, unit, sign, low, high, size=size, below=below, words=words))


def angle(default: Any, doc: str, *, sign: Sign = "any", high: float | None = None) -> Any:
    """An angle (rad; mission files also take ``"60deg"``)."""
    return _field(default, Spec("angle", doc, "rad", sign, None, high))


def rate(default: Any, doc: str, *, sign: Sign = "any", high: float | None = None,
         unit: str = "rad/s") -> Any:
    """An angular rate (rad/s; mission files also take ``"6deg/s"``)."""
    return _field(default, Spec("rate", doc, unit, sign, None, high))


def integer(default: Any, doc: str, *, sign: Sign = "non-negative", high: float | None = None) -> Any:
    """An integer."""
    return _field(default, Spec("integer", doc, "", sign, None, high))


def flag(default: bool, doc: str) -> Any:
    """true or false."""
    return _field(default, Spec("flag", doc))


def choice(default: Any, choices: tuple[str, ...], doc: str) -> Any:
    """One of ``choices``."""
    return _field(default, Spec("choice", doc, choices=choices))


def text(default: Any, doc: str) -> Any:
    """A string."""
    return _field(default, Spec("text", doc))


def spec_of(field: dataclasses.Field[Any]) -> Spec | None:
    """The spec of a parameter field (None for the fields declared without one)."""
    spec = field.metadata.get("spec")
    return spec if isinstance(spec, Spec) else None


def validate(obj: object) -> None:
    """Raise :class:`ParameterError` for the first field of the dataclass ``obj`` whose value breaks its
    spec (None is accepted where the default is None)."""
    for field in dataclasses.fields(obj):  # type: ignore[arg-type]
        spec = spec_of(field)
        if spec is None:
            continue
        value = getattr(obj, field.name)
        if value is None and field.default is None:
            continue
        expected = spec.problem(value)
        if expected is not None:
            raise ParameterError(field.name, expected, value)
