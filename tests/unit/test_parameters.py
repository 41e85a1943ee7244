"""Parameter specs: what a valid value is in words (Spec.expected), the check of a value (Spec.problem),
and validate() on every parameter class of clusterspace."""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

import clusterspace.avoidance
import clusterspace.control.params
import clusterspace.metrics
import clusterspace.missions.spec
import clusterspace.robots
import clusterspace.safety
import clusterspace.sensing.tracker
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.control import ControlParams, Gains
from clusterspace.missions import MetricsParams, Mission, MissionSpec, WaypointPath
from clusterspace.parameters import (
    ParameterError,
    Spec,
    parse_text,
    show_value,
    spec_of,
    suggestion,
    validate,
)
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.sensing import TrackerParams

SHAPE = (2.0, 2.0, math.pi / 3)
POSES = ((0.0, 1.0, 0.0), (-1.0, -0.5, 0.0), (1.0, -0.5, 0.0))


# -- ParameterError, Spec.expected -----------------------------------------------------------------

def test_parameter_error_text_and_attributes() -> None:
    error = ParameterError("max_speed", "a positive number (m/s)", -1.0)
    assert str(error) == "max_speed: expected a positive number (m/s), got -1.0"
    assert (error.field, error.expected, error.value) == ("max_speed", "a positive number (m/s)", -1.0)
    assert isinstance(error, ValueError)
    assert str(ParameterError("name", "a string", 3)) == "name: expected a string, got 3"
    assert str(ParameterError("model", "one of a, b", "c")) == "model: expected one of a, b, got 'c'"


@pytest.mark.parametrize(("spec", "words"), [
    (Spec("number", "", "m/s", "positive"), "a positive number (m/s)"),
    (Spec("number", "", "", "non-negative"), "a non-negative number"),
    (Spec("number", "", "m"), "a number (m)"),
    (Spec("number", "", "", "positive", high=1.0), "a positive number, at most 1"),
    (Spec("number", "", "s", low=0.5, high=2.0), "a number (s), at least 0.5 and at most 2"),
    (Spec("number", "", "", "non-negative", below=1.0), "a non-negative number, less than 1"),
    (Spec("integer", "", sign="non-negative"), "a non-negative integer"),
    (Spec("integer", ""), "an integer"),
    (Spec("angle", "", "rad"), 'an angle (rad or e.g. "60deg")'),
    (Spec("angle", "", "rad", "positive"), 'a positive angle (rad or e.g. "60deg")'),
    (Spec("rate", "", "rad/s", "positive"), 'a positive angular rate (rad/s or e.g. "6deg/s")'),
    (Spec("rate", "", "rad/s"), 'an angular rate (rad/s or e.g. "6deg/s")'),
    (Spec("rate", "", "rad/s²", "positive"), 'a positive angular rate (rad/s² or e.g. "6deg/s")'),
    (Spec("flag", ""), "true or false"),
    (Spec("text", ""), "a string"),
    (Spec("choice", "", choices=("differential_drive", "holonomic")), "one of differential_drive, holonomic"),
    (Spec("number", "", "m²/s", "non-negative", size=2),
     "a list of 2 values, each a non-negative number (m²/s)"),
    (Spec("number", "", "m²/s", "non-negative", size=2, words="two gains"), "two gains"),
    (Spec("number", "", "", "non-negative", below=1.0, words="a probability in [0, 1)"),
     "a probability in [0, 1)"),
])
def test_expected_says_what_a_valid_value_is(spec: Spec, words: str) -> None:
    assert spec.expected == words


# -- Spec.problem ----------------------------------------------------------------------------------

POSITIVE = Spec("number", "", "m/s", "positive")
NON_NEGATIVE = Spec("number", "", "m", "non-negative")
BOUNDED = Spec("number", "", "", "positive", high=1.0)
BELOW_ONE = Spec("number", "", "", "non-negative", below=1.0)
COUNT = Spec("integer", "", sign="non-negative")
PAIR = Spec("number", "", "m²/s", "non-negative", size=2)


@pytest.mark.parametrize(("spec", "value"), [
    (POSITIVE, 1.5), (POSITIVE, 2), (POSITIVE, 1e-300), (NON_NEGATIVE, 0.0), (NON_NEGATIVE, 0),
    (BOUNDED, 1.0), (BELOW_ONE, 0.0), (BELOW_ONE, 0.999), (COUNT, 0), (COUNT, 2**70),
    (PAIR, (0.0, 0.5)), (PAIR, [1, 2.5]), (Spec("flag", ""), False), (Spec("text", ""), ""),
    (Spec("choice", "", choices=("a", "b")), "b"), (Spec("angle", "", "rad"), -7.0),
])
def test_problem_accepts_valid_values(spec: Spec, value: object) -> None:
    assert spec.problem(value) is None


@pytest.mark.parametrize(("spec", "value"), [
    (POSITIVE, 0.0), (POSITIVE, -1.0), (POSITIVE, math.nan), (POSITIVE, math.inf), (POSITIVE, -math.inf),
    (POSITIVE, True), (POSITIVE, "1.0"), (POSITIVE, None), (POSITIVE, [1.0]), (POSITIVE, 10**400),
    (NON_NEGATIVE, -1e-300), (NON_NEGATIVE, -0.5), (BOUNDED, 1.0000001), (BELOW_ONE, 1.0), (BELOW_ONE, 1.5),
    (COUNT, 1.0), (COUNT, -1), (COUNT, False), (PAIR, (0.5,)), (PAIR, (0.5, 0.5, 0.5)), (PAIR, (0.5, -0.1)),
    (PAIR, (math.nan, 0.5)), (PAIR, 0.5), (PAIR, "ab"), (Spec("flag", ""), 1), (Spec("flag", ""), "true"),
    (Spec("text", ""), 3), (Spec("choice", "", choices=("a", "b")), "c"),
    (Spec("angle", "", "rad"), math.nan),
])
def test_problem_rejects_bad_values_with_the_expected_words(spec: Spec, value: object) -> None:
    assert spec.problem(value) == spec.expected


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_problem_of_a_positive_number_is_exactly_finite_and_positive(x: float) -> None:
    assert (POSITIVE.problem(x) is None) == (math.isfinite(x) and x > 0)
    assert (NON_NEGATIVE.problem(x) is None) == (math.isfinite(x) and x >= 0)
    assert (BELOW_ONE.problem(x) is None) == (0 <= x < 1)


def test_spec_of_reads_a_fields_spec() -> None:
    fields = {f.name: f for f in dataclasses.fields(Mission)}
    spec = spec_of(fields["duration"])
    assert spec is not None
    assert (spec.kind, spec.unit, spec.sign) == ("number", "s", "positive")
    assert spec_of(fields["source"]) is None                     # a plain field
    assert spec_of(fields["robots"]) is None                     # a nested parameter object


# -- validate() on every parameter class -----------------------------------------------------------

#: Each parameter class with the smallest valid arguments.
CLASSES: dict[type, dict[str, Any]] = {
    RobotParams: {},
    ObstacleField: {"detection": 1.0, "avoidance": 0.5},
    AvoidanceParams: {},
    TrackerParams: {},
    Gains: {"kp": 1.0},
    ControlParams: {},
    MetricsParams: {},
    SafetyParams: {},
    WaypointPath: {"waypoints": ((0.0, 0.0),)},
    MissionSpec: {"type": "escort", "shape": SHAPE},
    Mission: {"name": "m", "initial_poses": POSES, "duration": 10.0,
              "mission": MissionSpec("move", SHAPE, goal=(1.0, 0.0, 0.0))},
}
MODULES = (clusterspace.robots, clusterspace.avoidance, clusterspace.sensing.tracker,
           clusterspace.control.params, clusterspace.metrics, clusterspace.missions.spec, clusterspace.safety)


def test_every_parameter_class_is_covered() -> None:
    found = set()
    for module in MODULES:
        for value in vars(module).values():
            if (isinstance(value, type) and dataclasses.is_dataclass(value)
                    and value.__module__ == module.__name__
                    and any(spec_of(f) is not None for f in dataclasses.fields(value))):
                found.add(value)
    assert found == set(CLASSES)


def bad_values(spec: Spec) -> list[object]:
    """Values every field of ``spec`` must reject."""
    if spec.size is not None:
        return [(math.nan,) * spec.size, (1.0,) * (spec.size + 1), 1.0]
    if spec.kind == "flag":
        return ["yes", 1]
    if spec.kind == "text":
        return [3, None]
    if spec.kind == "choice":
        return ["bogus"]
    values: list[object] = [math.nan, math.inf, -math.inf, "1.0", True]
    if spec.kind == "integer":
        values.append(1.5)
    if spec.sign != "any":
        values.append(-1.0)
    if spec.sign == "positive":
        values.append(0.0)
    if spec.high is not None:
        values.append(spec.high * 2 + 1)
    if spec.below is not None:
        values.append(spec.below)
    return values


CASES = [(cls, f.name, value) for cls in CLASSES for f in dataclasses.fields(cls)
         if (spec := spec_of(f)) is not None for value in bad_values(spec)]


@pytest.mark.parametrize(("cls", "name", "value"), CASES,
                         ids=[f"{c.__name__}.{n}={v!r}" for c, n, v in CASES])
def test_validate_rejects_a_bad_value_naming_the_field(cls: type, name: str, value: object) -> None:
    with pytest.raises(ParameterError, match=rf"^{name}(\[\d+\])?: expected ") as info:
        cls(**{**CLASSES[cls], name: value})
    spec = spec_of(next(f for f in dataclasses.fields(cls) if f.name == name))
    assert spec is not None
    if info.value.field != name:   # a list of values: the item that breaks it is named
        assert spec.size is not None
        assert re.fullmatch(rf"{name}\[\d+\]", info.value.field), info.value.field
        return
    assert info.value.value is value
    assert info.value.expected == spec.expected


@pytest.mark.parametrize("cls", list(CLASSES), ids=lambda c: c.__name__)
def test_defaults_are_valid(cls: type) -> None:
    obj = cls(**CLASSES[cls])
    validate(obj)
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        value = getattr(obj, f.name)
        if spec is not None and value is not None:
            assert spec.problem(value) is None, f.name


def test_validate_accepts_none_only_where_the_default_is_none() -> None:
    assert MissionSpec("escort", SHAPE, contract_time=None).contract_time is None    # default None
    with pytest.raises(ParameterError, match=r"^max_speed: expected a positive number"):
        RobotParams(max_speed=None)  # type: ignore[arg-type]


def test_the_cases_cover_every_kind() -> None:
    kinds = {spec.kind for cls in CLASSES for f in dataclasses.fields(cls)
             if (spec := spec_of(f)) is not None}
    assert kinds == {"number", "angle", "rate", "integer", "flag", "choice", "text"}
    assert len(CASES) > 150


# -- command-line text ----------------------------------------------------------------------------------

FLAG = Spec("flag", "a flag")
MODEL = Spec("choice", "a model", choices=("differential_drive", "holonomic"))


@pytest.mark.parametrize(("text", "value"), [
    *((word, True) for word in ("true", "True", "ON", "on", "yes", "1", " true ")),
    *((word, False) for word in ("false", "FALSE", "off", "no", "0")),
])
def test_a_flag_reads_the_words_a_mission_file_reads_and_1_0(text: str, value: bool) -> None:
    assert parse_text(FLAG, text) is value


@pytest.mark.parametrize("text", ["maybe", "2", "", "truee", "1.0"])
def test_a_flag_that_is_none_of_them_is_said_as_a_mission_file_says_it(text: str) -> None:
    with pytest.raises(ValueError, match=f"^expected true or false, got {text!r}$"):
        parse_text(FLAG, text)


def test_a_choice_reads_its_names_and_suggests_the_nearest() -> None:
    assert parse_text(MODEL, "holonomic") == "holonomic"
    with pytest.raises(ValueError, match=r"^expected one of differential_drive, holonomic") as raised:
        parse_text(MODEL, "holonomc")
    assert str(raised.value) == ("expected one of differential_drive, holonomic, got 'holonomc' "
                                 "(did you mean 'holonomic'?)")
    assert suggestion(MODEL, "tank") == ""
    assert suggestion(FLAG, "holonomc") == ""


def test_angles_and_rates_read_degrees_as_a_mission_file_does() -> None:
    angle = Spec("angle", "an angle", "rad", low=-10.0, high=10.0)
    assert parse_text(angle, "90deg") == pytest.approx(math.pi / 2)
    assert parse_text(angle, "0.5") == 0.5
    rate = Spec("rate", "a rate", "rad/s", low=-10.0, high=10.0)
    assert parse_text(rate, "6deg/s") == pytest.approx(math.radians(6.0))
    with pytest.raises(ValueError, match="expected an angle"):
        parse_text(angle, "6deg/s")   # a plain angle takes no /s


@pytest.mark.parametrize(("value", "shown"), [(True, "true"), (False, "false"), (0.05, "0.05"),
                                              (1e-6, "1e-06"), (2**63 - 1, str(2**63 - 1)),
                                              ("holonomic", "holonomic")])
def test_show_value_writes_a_value_as_a_mission_file_would(value: object, shown: str) -> None:
    assert show_value(value) == shown
