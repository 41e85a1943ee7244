"""The rules that tie several fields together (each class's ``__post_init__``): a broken one raises
ParameterError naming the field, with what was expected."""

from __future__ import annotations

import math
from contextlib import AbstractContextManager

import pytest

from clusterspace.avoidance import ObstacleField
from clusterspace.missions import Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.parameters import ParameterError
from clusterspace.sensing import TrackerParams

SHAPE = (2.0, 2.0, math.pi / 3)
POSES = ((0.0, 1.0, 0.0), (-1.0, -0.5, 0.0), (1.0, -0.5, 0.0))
TARGET = WaypointPath(((0.0, 0.0),))


def raises(field: str, match: str) -> AbstractContextManager[pytest.ExceptionInfo[ParameterError]]:
    """``pytest.raises`` of a ParameterError whose text starts with ``field`` and contains ``match``."""
    return pytest.raises(ParameterError, match=rf"^{field}: expected .*{match}")


# -- MissionSpec -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "field", "match"), [
    ({"type": "hover"}, "type", "one of escort, patrol, oriented_escort, entrapment, move"),
    ({"type": "move"}, "goal", "a goal {xc, yc, thetac} or waypoints"),
    ({"type": "move", "waypoints": ()}, "goal", "or waypoints"),
    ({"type": "move", "waypoints": ((1.0, 0.0),)}, "speed", "with move waypoints"),
    ({"type": "move", "goal": (1.0, 0.0, 0.0), "speed": 0.0}, "speed", "positive number"),
    ({"type": "move", "goal": (1.0, 0.0, 0.0), "speed": math.nan}, "speed", "positive number"),
    ({"type": "patrol"}, "rate", "non-zero angular rate"),
    ({"type": "patrol", "rate": 0.0}, "rate", "non-zero angular rate"),
    ({"type": "patrol", "rate": math.inf}, "rate", "angular rate"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0)}, "contract_time", "both final_shape and"),
    ({"type": "entrapment", "contract_time": 5.0}, "contract_time", "both final_shape and contract_time"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0), "contract_time": 0.0}, "contract_time",
     "positive"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0), "contract_time": 5.0}, "final_shape",
     "3 shape values"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0), "contract_time": 5.0, "contract_start": -1.0},
     "contract_start", "non-negative"),
    ({"type": "oriented_escort", "min_speed": 0.0}, "min_speed", "positive"),
    ({"type": "oriented_escort", "turn_rate": -0.1}, "turn_rate", "positive angular rate"),
    ({"type": "escort", "orientation": math.nan}, "orientation", "an angle"),
])
def test_mission_spec_rules(kwargs: dict[str, object], field: str, match: str) -> None:
    with raises(field, match) as info:
        MissionSpec(shape=SHAPE, **kwargs)  # type: ignore[arg-type]
    assert info.value.field == field


def test_mission_spec_accepts_each_mission_type() -> None:
    specs = [MissionSpec("escort", SHAPE), MissionSpec("patrol", SHAPE, rate=-0.1),
             MissionSpec("oriented_escort", SHAPE),
             MissionSpec("entrapment", SHAPE, final_shape=(1.0, 1.0, 1.0), contract_time=5.0),
             MissionSpec("move", SHAPE, goal=(1.0, 0.0, 0.0)),
             MissionSpec("move", SHAPE, waypoints=((1.0, 0.0),), speed=0.5)]
    assert [s.type for s in specs] == ["escort", "patrol", "oriented_escort", "entrapment", "move", "move"]


def test_mission_spec_only_lists_fields_that_exist() -> None:
    names = {f for f in MissionSpec.__dataclass_fields__}
    assert set(MissionSpec.ONLY) <= names
    assert all(set(kinds) <= {"escort", "patrol", "oriented_escort", "entrapment", "move"}
               for kinds in MissionSpec.ONLY.values())


# -- Mission ---------------------------------------------------------------------------------------

def mission(**kwargs: object) -> Mission:
    values: dict[str, object] = {"name": "m", "initial_poses": POSES, "duration": 60.0,
                                 "mission": MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0))}
    values.update(kwargs)
    return Mission(**values)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["escort", "patrol", "oriented_escort", "entrapment"])
def test_non_move_missions_need_a_target(kind: str) -> None:
    spec = MissionSpec(kind, SHAPE, rate=0.1, final_shape=SHAPE if kind == "entrapment" else None,  # type: ignore[arg-type]
                       contract_time=1.0 if kind == "entrapment" else None)
    with raises("target", f"every {kind} mission follows a target") as info:
        mission(mission=spec)
    assert info.value.field == "target"
    assert mission(mission=spec, target=TARGET).target is TARGET


@pytest.mark.parametrize(("kwargs", "field", "match"), [
    ({"duration": 0.0}, "duration", "positive number"),
    ({"duration": math.inf}, "duration", "positive number"),
    ({"physics_rate": -1.0}, "physics_rate", "positive number"),
    ({"physics_rate": 5.0}, "physics_rate", r"at least the tracker rate \(10 Hz\)"),
    ({"physics_rate": 15.0, "tracker": TrackerParams(rate=20.0)}, "physics_rate", r"tracker rate \(20 Hz\)"),
    ({"name": 3}, "name", "a folder name"),
    ({"name": "../escape"}, "name", "a folder name"),
    ({"name": "two\nlines"}, "name", "a folder name"),
    ({"name": "x" * 101}, "name", "a folder name"),
    ({"description": "one\ntwo"}, "description", "one line"),
    ({"seed": 2**63}, "seed", "at most 9223372036854775807"),
    ({"duration": 86400.0, "tracker": TrackerParams(rate=100.0)}, "duration", "at most 1,000,000 control "
                                                                              "ticks"),
    ({"seed": -1}, "seed", "non-negative integer"),
    ({"seed": 1.5}, "seed", "integer"),
])
def test_mission_rules(kwargs: dict[str, object], field: str, match: str) -> None:
    with raises(field, match) as info:
        mission(**kwargs)
    assert info.value.field == field


def test_mission_ticks_substeps_and_replace() -> None:
    m = mission(physics_rate=100.0)
    assert (m.ticks(), m.ticks(0.0), m.ticks(0.25), m.substeps) == (601, 1, 3, 10)
    assert mission(physics_rate=25.0).substeps == 3                 # ceil(2.5)
    assert mission(physics_rate=10.0).substeps == 1
    longer = m.replace(duration=120.0)
    assert (longer.duration, m.duration, longer.ticks()) == (120.0, 60.0, 1201)
    with raises("duration", "positive"):
        m.replace(duration=-1.0)                                     # a copy is validated too


# -- paths, obstacles, fields, tracker -------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "field", "match"), [
    ({"waypoints": ()}, "waypoints", "at least one waypoint"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": 0.0}, "speed", "positive number"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": -1.0}, "speed", "positive number"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": math.nan}, "speed", "positive number"),
    ({"waypoints": ((0.0, 0.0),), "start_time": -1.0}, "start_time", "non-negative number"),
])
def test_waypoint_path_rules(kwargs: dict[str, object], field: str, match: str) -> None:
    with raises(field, match) as info:
        WaypointPath(**kwargs)  # type: ignore[arg-type]
    assert info.value.field == field


def test_an_obstacle_on_a_path_has_no_velocity_of_its_own() -> None:
    path = WaypointPath(((0.0, 0.0), (1.0, 0.0)), speed=0.2)
    with raises("velocity", "no velocity with waypoints") as info:
        Obstacle(ObstacleField(1.0, 0.5), velocity=(0.1, 0.0), path=path)
    assert info.value.field == "velocity"


@pytest.mark.parametrize(("detection", "avoidance"), [(0.5, 0.5), (0.4, 0.5)])
def test_obstacle_field_detection_must_exceed_avoidance(detection: float, avoidance: float) -> None:
    with raises("detection", r"a detection radius R greater than the avoidance radius r = 0\.5") as info:
        ObstacleField(detection=detection, avoidance=avoidance)
    assert info.value.value == detection


@pytest.mark.parametrize("dropout", [1.0, 1.5])
def test_tracker_dropout_is_a_probability_below_one(dropout: float) -> None:
    with raises("dropout", r"a probability in \[0, 1\)") as info:
        TrackerParams(dropout=dropout)
    assert info.value.field == "dropout"
    assert TrackerParams(dropout=0.99).dropout == 0.99
