"""The rules that tie several fields together (each class's ``__post_init__``): a broken one raises
ParameterError naming the field, with what was expected."""

from __future__ import annotations

import math
from contextlib import AbstractContextManager

import pytest

from clusterspace.avoidance import ObstacleField
from clusterspace.missions import (
    MISSION_TYPES,
    MetricsParams,
    Mission,
    MissionSpec,
    Obstacle,
    WaypointPath,
    profiles,
)
from clusterspace.parameters import ParameterError
from clusterspace.pilot.reference import GROUPS
from clusterspace.robots import RobotParams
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
    ({"type": "move", "waypoints": ()}, "waypoints",
     r"a list of points \[\[x, y\], ...\] \(m\), got 0 items"),
    ({"type": "move", "waypoints": ((1.0, 0.0),)}, "speed", "a positive number"),
    ({"type": "move", "waypoints": ((1.0, 0.0, 2.0),), "speed": 1.0}, r"waypoints\[0\]", r"a point \[x, y\]"),
    ({"type": "move", "goal": (1.0, "north", 0.0)}, r"goal\.yc", r"a number \(m\), at most 1e\+07"),
    ({"type": "escort", "goal": (1.0, 0.0, 0.0)}, "goal",
     "this key only in move missions, got it in an escort"),
    ({"type": "patrol", "rate": 0.1, "min_speed": 0.02}, "min_speed", "only in oriented_escort missions"),
    ({"type": "move", "goal": (1.0, 0.0, 0.0), "speed": 0.0}, "speed", "positive number"),
    ({"type": "move", "goal": (1.0, 0.0, 0.0), "speed": math.nan}, "speed", "positive number"),
    ({"type": "patrol"}, "rate", "an angular rate .*, got None"),
    ({"type": "patrol", "rate": 0.0}, "rate", "non-zero angular rate"),
    ({"type": "patrol", "rate": math.inf}, "rate", "angular rate"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0)}, "contract_time", "a positive number"),
    ({"type": "entrapment", "contract_time": 5.0}, "final_shape", "the shape to contract"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0), "contract_time": 0.0}, "contract_time",
     "positive"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0), "contract_time": 5.0, "contract_start": -1.0},
     "contract_start", "non-negative"),
    ({"type": "oriented_escort", "min_speed": 0.0}, "min_speed", "positive"),
    ({"type": "oriented_escort", "turn_rate": -0.1}, "turn_rate", "positive angular rate"),
    ({"type": "escort", "orientation": math.nan}, "orientation", "an angle"),
])
def test_mission_spec_rules(kwargs: dict[str, object], field: str, match: str) -> None:
    with raises(field, match) as info:
        MissionSpec(shape=SHAPE, **kwargs)  # type: ignore[arg-type]
    assert info.value.field == field.replace("\\", "")


def test_mission_spec_accepts_each_mission_type() -> None:
    specs = [MissionSpec("escort", SHAPE), MissionSpec("patrol", SHAPE, rate=-0.1),
             MissionSpec("oriented_escort", SHAPE),
             MissionSpec("entrapment", SHAPE, final_shape=(1.0, 1.0, 1.0), contract_time=5.0),
             MissionSpec("move", SHAPE, goal=(1.0, 0.0, 0.0)),
             MissionSpec("move", SHAPE, waypoints=((1.0, 0.0),), speed=0.5)]
    assert [s.type for s in specs] == ["escort", "patrol", "oriented_escort", "entrapment", "move", "move"]


def test_a_types_keys_are_fields_and_its_kind_is_the_profile_kernels() -> None:
    names = {f for f in MissionSpec.__dataclass_fields__}
    for kind in MISSION_TYPES.values():
        assert set(kind.required) <= set(kind.keys) <= names - {"type", "shape", "orientation", "headings"}
        assert getattr(profiles, kind.name.upper()) == kind.profile
        assert set(kind.pilot) <= set(GROUPS)
    assert [kind.profile for kind in MISSION_TYPES.values()] == list(range(len(MISSION_TYPES)))


def test_a_key_of_the_type_left_out_takes_its_default_and_one_of_another_type_is_none() -> None:
    oriented, escort = MissionSpec("oriented_escort", SHAPE), MissionSpec("escort", SHAPE)
    assert (oriented.min_speed, oriented.turn_rate) == (0.02, pytest.approx(math.radians(10)))
    assert (escort.min_speed, escort.turn_rate, escort.rate, escort.contract_start) == (None,) * 4
    assert MissionSpec("entrapment", SHAPE, final_shape=SHAPE, contract_time=1.0).contract_start == 0.0


# -- Mission ---------------------------------------------------------------------------------------

def mission(**kwargs: object) -> Mission:
    values: dict[str, object] = {"name": "m", "initial_poses": POSES, "duration": 60.0,
                                 "mission": MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0))}
    values.update(kwargs)
    return Mission(**values)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["escort", "patrol", "oriented_escort", "entrapment"])
def test_non_move_missions_need_a_target(kind: str) -> None:
    options = {"patrol": {"rate": 0.1}, "entrapment": {"final_shape": SHAPE, "contract_time": 1.0}}
    spec = MissionSpec(kind, SHAPE, **options.get(kind, {}))  # type: ignore[arg-type]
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
    # the rules that tie the sections together (a mission file's are the same, at the file's keys)
    ({"initial_poses": POSES[:2]}, "initial_poses", r"a list of 3 poses .*, got 2 items"),
    ({"initial_poses": (*POSES[:2], (1.0, -0.5, 2000.0))}, r"initial_poses\[2\]\[2\]", "an angle"),
    ({"mission": MissionSpec("move", (2.0, 0.0, 1.0), goal=(1.0, 1.0, 0.0))}, r"mission\.shape\.q",
     "a positive number"),
    ({"mission": MissionSpec("move", (2.0, 2.0, math.pi), goal=(1.0, 1.0, 0.0))}, r"mission\.shape",
     "a shape that is not singular for the triangle cluster"),
    ({"mission": MissionSpec("entrapment", SHAPE, final_shape=(1.0, 1.0), contract_time=5.0),
      "target": TARGET}, r"mission\.final_shape", "a mapping of the shape variables p, q, beta, got 2 items"),
    ({"mission": MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0), headings=(0.0, 0.0, 0.0))},
     r"mission\.headings", "only for holonomic robots .*, got differential_drive robots"),
    ({"mission": MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0), headings=(0.0, 0.0)),
      "robots": RobotParams(model="holonomic")}, r"mission\.headings", "a list of 3 angles"),
    ({"metrics": MetricsParams(transient=60.0)}, r"metrics\.transient", r"less than the duration \(60 s\)"),
    ({"target": WaypointPath(((0.0, 0.0), (9.0, 0.0)), speed=12.0)}, r"target\.speed",
     r"no faster than control\.gate_speed"),
    ({"obstacles": (Obstacle(ObstacleField(1.0, 0.5), velocity=(12.0, 0.0)),)}, r"obstacles\[0\]\.velocity",
     "no faster than control.gate_speed"),
])
def test_mission_rules(kwargs: dict[str, object], field: str, match: str) -> None:
    with raises(field, match) as info:
        mission(**kwargs)
    assert info.value.field == field.replace("\\", "")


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
    ({"waypoints": ()}, "waypoints", r"a list of points \[\[x, y\], ...\] \(m\), got 0 items"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0))}, "speed",
     "a positive number .* for a path with several waypoints"),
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
