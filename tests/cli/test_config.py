"""Mission files: the built-in escort, good variants, and one-line errors that name the file and key."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from clusterspace.control import ControlParams
from clusterspace.errors import MissionError
from clusterspace.io.missions import builtin_missions, load_mission, mission_path, parse_mission
from clusterspace.missions import Mission
from clusterspace.sensing import TrackerParams

#: The built-in escort mission, as a mapping; the cases below change one thing in it.
BASE: dict[str, Any] = {
    "name": "escort",
    "description": "test mission",
    "duration": 260,
    "seed": 1,
    "cluster": "triangle",
    "robots": {
        "model": "differential_drive",
        "max_speed": 0.5,
        "max_turn_rate": 2.0,
        "initial_poses": [[-2.0, 3.0, 0.0], [-4.0, -1.5, 0.0], [1.0, -2.5, 1.57]],
    },
    "target": {"waypoints": [[0.0, 0.0], [17.0, 0.0]], "speed": 0.1, "start_time": 30},
    "tracker": {"rate": 10, "position_noise": 0.05, "heading_noise": 0.02, "latency": 0.1},
    "mission": {"type": "escort", "shape": {"p": 2.0, "q": 2.0, "beta": "60deg"}, "orientation": "0deg"},
    "avoidance": {"target": {"detection": 1.0, "avoidance": 0.4}},
    "metrics": {"transient": 40},
}

DELETE = object()


def variant(**changes: Any) -> dict[str, Any]:
    """A copy of BASE with dotted keys (``robots__max_speed`` for ``robots.max_speed``) set or deleted."""
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        *parents, last = dotted.split("__")
        node = data
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
        if value is DELETE:
            del node[last]
        elif isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return data


def write(tmp_path: Path, data: dict[str, Any] | str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False),
                    encoding="utf-8")
    return path


def error_of(path: Path) -> str:
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(f"{path}: "), message
    return message


# -- the built-in escort -------------------------------------------------------------------------------

def test_builtin_escort_parses_to_the_expected_values() -> None:
    m = load_mission("escort")
    assert isinstance(m, Mission)
    assert m.name == "escort"
    assert m.cluster == "triangle"
    assert m.duration == 260.0
    assert m.seed == 1
    assert m.mission.type == "escort"
    assert m.mission.shape == pytest.approx((2.0, 2.0, math.pi / 3), abs=1e-12)
    assert m.mission.orientation == 0.0
    assert m.robots.model == "differential_drive"
    assert m.robots.max_speed == 0.5
    assert m.robots.max_turn_rate == 2.0
    assert m.initial_poses == ((-2.0, 3.0, 0.0), (-4.0, -1.5, 0.0), (1.0, -2.5, 1.57))
    assert m.initial_poses[2][2] == 1.57
    assert m.target is not None
    assert m.target.waypoints == ((0.0, 0.0), (17.0, 0.0))
    assert m.target.speed == 0.1
    assert m.target.start_time == 30.0
    assert m.tracker.rate == 10
    assert m.tracker.latency == 0.1
    assert m.avoidance.target is not None
    assert m.avoidance.target.detection == 1.0
    assert m.avoidance.target.avoidance == 0.4
    assert m.metrics.transient == 40.0
    assert m.control == ControlParams()
    assert m.physics_rate == 100.0
    assert m.source == str(mission_path("escort"))


def test_base_of_the_cases_is_valid(tmp_path: Path) -> None:
    m = load_mission(write(tmp_path, BASE))
    assert m.source == str(tmp_path / "m.yaml")
    assert m == load_mission("escort").replace(source=m.source, description="test mission")


# -- bad files -----------------------------------------------------------------------------------------

BAD: list[tuple[dict[str, Any], str]] = [
    # unknown and misspelled keys, at every level
    (variant(durration=10), "durration: unknown key; did you mean 'duration'?"),
    (variant(tracker__rat=10), "tracker.rat: unknown key; did you mean 'rate'?"),
    (variant(mission__shape__betta="60deg", mission__shape__beta=DELETE),
     "mission.shape.betta: unknown key; did you mean 'beta'? expected one of p, q, beta"),
    (variant(mission__shape__r=1.0), "mission.shape.r: unknown key; expected one of p, q, beta"),
    (variant(robots__maxspeed=1.0), "robots.maxspeed: unknown key; did you mean 'max_speed'?"),
    (variant(avoidance__target__radius=1.0), "avoidance.target.radius: unknown key"),
    (variant(control={"position": {"kpp": 1.0}}), "control.position.kpp: unknown key; did you mean 'kp'?"),
    (variant(metrics__transients=1.0), "metrics.transients: unknown key; did you mean 'transient'?"),
    # wrong types
    (variant(robots__max_speed="fast"), "robots.max_speed: expected a positive number (m/s), at least 0.001 "
                                        "and at most 100, got 'fast'"),
    (variant(robots__max_speed=True), "robots.max_speed: expected a positive number (m/s), at least 0.001 "
                                      "and at most 100, got true"),
    (variant(robots__max_speed=[1]), "robots.max_speed: expected a positive number (m/s), at least 0.001 "
                                     "and at most 100, got [1]"),
    (variant(robots=[1, 2]), "robots: expected a mapping with keys model, "),
    (variant(name=3), "name: expected a folder name (1 to 100 printable characters, no / or \\, not . or .., "
     "not starting with a space), got 3"),
    (variant(name=None), "name: expected a folder name (1 to 100 printable characters, no / or \\, not . or "
                         ".., "
     "not starting with a space), got null"),
    (variant(mission__type=None), "mission.type: expected one of escort, patrol, oriented_escort, "
                                  "entrapment, move, got null"),
    (variant(tracker=None), "tracker: expected a mapping with keys rate, position_noise, "),
    (variant(seed=1.5), "seed: expected a non-negative integer, at most 9223372036854775807, got 1.5"),
    (variant(seed=-1), "seed: expected a non-negative integer, at most 9223372036854775807, got -1"),
    (variant(robots__allow_reverse="yes"), "robots.allow_reverse: expected true or false, got 'yes'"),
    (variant(robots__model="tracked"),
     "robots.model: expected one of differential_drive, holonomic, got 'tracked'"),
    (variant(cluster="hexagram"), "cluster: expected one of the clusters "),
    (variant(mission__type="escrot"), "mission.type: expected one of escort, patrol, oriented_escort, "
                                      "entrapment, move, got 'escrot' (did you mean 'escort'?)"),
    # non-positive speeds, rates and durations; negative noise; probabilities
    (variant(robots__max_speed=-1), "robots.max_speed: expected a positive number (m/s), at least 0.001 and "
                                    "at most 100, got -1"),
    (variant(robots__max_turn_rate="-6deg/s"),
     "robots.max_turn_rate: expected a positive angular rate (rad/s or e.g. \"6deg/s\"), at least 0.001 and "
     "at most 100, got '-6deg/s'"),
    (variant(duration=0), "duration: expected a positive number (s), at most 86400, got 0"),
    (variant(duration=math.inf), "duration: expected a positive number (s), at most 86400, got inf"),
    (variant(tracker__rate=0), "tracker.rate: expected a positive number (Hz), at least 0.1 and at most "
                               "1000, got 0"),
    (variant(tracker__rate=math.nan), "tracker.rate: expected a positive number (Hz), at least 0.1 and at "
                                      "most 1000, got nan"),
    (variant(tracker__position_noise=-0.1),
     "tracker.position_noise: expected a non-negative number (m), at most 100, got -0.1"),
    (variant(tracker__heading_noise="-1deg"), "tracker.heading_noise: expected a non-negative angle"),
    (variant(tracker__dropout=1.0), "tracker.dropout: expected a probability in [0, 1), got 1.0"),
    (variant(tracker__dropout=-0.1), "tracker.dropout: expected a probability in [0, 1), got -0.1"),
    (variant(physics_rate=5), "physics_rate: expected at least the tracker rate (10 Hz), got 5"),
    (variant(target__speed=0), "target.speed: expected a positive number (m/s), at least 0.001 and at most "
                               "100, got 0"),
    (variant(target__start_time=-5), "target.start_time: expected a non-negative number (s), at most 86400, "
                                     "got -5"),
    (variant(mission__shape__p=0), "mission.shape.p: expected a positive number (m), at least 0.001 and at "
                                   "most 10000, got 0"),
    (variant(metrics__transient=300), "metrics.transient: expected less than the duration (260 s), got 300"),
    (variant(control={"position": {"kp": -1}}),
     "control.position.kp: expected a non-negative number (1/s), at most 1000, got -1"),
    (variant(avoidance__gain=[0.5, -1]), "avoidance.gain[1]: expected a non-negative number (m²/s), at most "
                                         "1000, got -1"),
    (variant(avoidance__gain=[0.5]), "avoidance.gain: expected two non-negative gains [k_ax, k_ay] (m²/s), "
                                     "each at most 1000, "
                                     "got 1 item: [0.5]"),
    # obstacle fields
    (variant(avoidance__target__detection=0.3), "avoidance.target.detection: expected a detection radius R "
                                                "greater than the avoidance radius r = 0.4 (m), got 0.3"),
    (variant(avoidance__target__avoidance=0),
     "avoidance.target.avoidance: expected a positive number (m), at least 0.001 and at most 10000, got 0"),
    (variant(avoidance__target__nu=0), "avoidance.target.nu: expected a positive number, at least 0.001 and "
                                       "at most 1000, got 0"),
    (variant(avoidance__target__xi=-1), "avoidance.target.xi: expected a positive number, at least 0.001 "
                                        "and at most 1000, got -1"),
    (variant(avoidance__target__detection=DELETE),
     "avoidance.target.detection: expected a positive number (m), at least 0.001 and at most 10000, got "
     "nothing (this key is required)"),
    # malformed angles
    (variant(mission__shape__beta="60 degrees"),
     'mission.shape.beta: expected an angle (rad or e.g. "60deg"), at most 1000 in magnitude, '
     "got '60 degrees'"),
    (variant(mission__orientation="6deg/s"), 'mission.orientation: expected an angle (rad or e.g. "60deg"), '
                                             "at most 1000 in magnitude, "
                                             "got '6deg/s'"),
    (variant(robots__initial_poses__2__2="north"), "robots.initial_poses[2][2]: expected an angle"),
    # singular shapes
    (variant(mission__shape__q=0.0), "mission.shape.q: expected a positive number (m), at least 0.001 and "
                                     "at most 10000, got 0.0"),
    (variant(mission__shape__beta="180deg"),
     "mission.shape: expected a shape that is not singular for the triangle cluster, "
     "got p = 2, q = 2, beta = 3.14159 (singular triangle cluster state: robot 1 at the centroid"),
    # missing required keys
    (variant(name=DELETE), "name: expected a folder name (1 to 100 printable characters, no / or \\, not . "
                           "or .., "
     "not starting with a space), got nothing (this key is required)"),
    (variant(duration=DELETE),
     "duration: expected a positive number (s), at most 86400, got nothing (this key is required)"),
    (variant(mission__type=DELETE), "mission.type: expected one of escort, patrol, oriented_escort, "
                                    "entrapment, move, got nothing (this key is required)"),
    (variant(mission__shape__q=DELETE),
     "mission.shape.q: expected a positive number (m), at least 0.001 and at most 10000, got nothing (this "
     "key is required)"),
    (variant(mission__shape=DELETE),
     "mission.shape: expected a mapping of the shape variables p, q, beta, got nothing"),
    (variant(robots__initial_poses=DELETE),
     "robots.initial_poses: expected a list of 3 poses [x, y, yaw] (m, m, rad), one per robot of the "
     "triangle cluster, got nothing"),
    (variant(target=DELETE), "target: expected a target section (every escort mission follows a target), "
                             "got nothing"),
    (variant(target__speed=DELETE),
     "target.speed: expected a positive number (m/s) for a path with several waypoints, got nothing "
     "(this key is required)"),
    # lists of the wrong length
    (variant(robots__initial_poses=[[0, 0, 0], [1, 0, 0]]),
     "robots.initial_poses: expected a list of 3 poses [x, y, yaw] (m, m, rad), one per robot of the "
     "triangle cluster, got 2 items"),
    (variant(robots__initial_poses__1=[1.0, 2.0]),
     "robots.initial_poses[1]: expected a pose [x, y, yaw] (m, m, rad) for robot 2, got 2 items: [1.0, 2.0]"),
    (variant(robots__initial_poses__0__1="3"), "robots.initial_poses[0][1]: expected a number (m), at most "
                                               "1e+07 in magnitude, got '3'"),
    (variant(target__waypoints=[[0.0, 0.0], [17.0, 0.0, 1.0]]),
     "target.waypoints[1]: expected a point [x, y] (m), got 3 items"),
    (variant(target__waypoints=[]),
     "target.waypoints: expected a list of points [[x, y], ...] (m), got 0 items"),
    # targets
    (variant(target__position=[1.0, 2.0]),
     "target: expected either position: [x, y] or waypoints: [[x, y], ...], got both"),
    (variant(target={"speed": 0.1}), "target: expected either position: [x, y] or waypoints"),
    (variant(target={"position": [1.0, 2.0], "speed": 0.1}),
     "target.speed: expected it only with waypoints (a target at a fixed position does not move), got 0.1"),
    # keys that belong to other mission types
    (variant(mission__rate="6deg/s"),
     "mission.rate: expected this key only in patrol missions, got it in an escort mission"),
    (variant(mission__type="patrol", mission__rate=0.1, mission__goal={"xc": 0, "yc": 0}),
     "mission.goal: expected this key only in move missions, got it in a patrol mission"),
    (variant(mission__final_shape={"p": 1, "q": 1, "beta": 1}),
     "mission.final_shape: expected this key only in entrapment missions, got it in an escort mission"),
    (variant(mission__min_speed=0.1),
     "mission.min_speed: expected this key only in oriented_escort missions, got it in an escort mission"),
    (variant(mission__type="oriented_escort", mission__contract_time=10.0),
     "mission.contract_time: expected this key only in entrapment missions, got it in an oriented_escort"),
    # what a mission type needs
    (variant(mission__type="patrol"), "mission.rate: expected an angular rate"),
    (variant(mission__type="patrol", mission__rate=0),
     "mission.rate: expected a non-zero angular rate ω (rad/s or e.g. \"6deg/s\"), got 0"),
    (variant(mission__type="entrapment", mission__final_shape={"p": 1.0, "q": 1.0, "beta": "60deg"}),
     "mission.contract_time: expected a positive number (s), at least 0.001 and at most 86400, got nothing"),
    (variant(mission__type="entrapment", mission__contract_time=10.0,
             mission__final_shape={"p": 1.0, "q": 1.0, "beta": "180deg"}),
     "mission.final_shape: expected a shape that is not singular for the triangle cluster"),
    (variant(mission__type="move"),
     "mission.goal: expected a goal {xc, yc, thetac} or waypoints for a move mission, got neither"),
    (variant(mission__type="move", mission__waypoints=[[1.0, 1.0]]),
     "mission.speed: expected a positive number (m/s), at least 0.001 and at most 100, got nothing"),
    (variant(mission__type="move", mission__goal={"xc": 1.0}),
     "mission.goal.yc: expected a number (m), at most 1e+07 in magnitude, got nothing (this key is "
     "required)"),
    (variant(mission__headings=[0, 0, 0]),
     "mission.headings: expected headings only for holonomic robots"),
    (variant(robots__model="holonomic", mission__headings=[0, 0]),
     "mission.headings: expected a list of 3 angles (phi1, phi2, phi3; rad or e.g. \"60deg\"), one per "
     "robot"),
]


@pytest.mark.parametrize(("data", "expected"), BAD, ids=[e.split(":")[0] + f"-{i}" for i, (_, e) in
                                                          enumerate(BAD)])
def test_bad_file_raises_one_line_naming_the_key(tmp_path: Path, data: dict[str, Any], expected: str) -> None:
    message = error_of(write(tmp_path, data))
    assert f"{tmp_path / 'm.yaml'}: {expected}" in message


@pytest.mark.parametrize(("text", "expected"), [
    ("name: x\nduration: [1, 2\n", "invalid YAML"),
    ("name: x\n  duration: 3\n", "line 2"),
    ("name: x\nrobots:\n  max_speed: 1\n  max_speed: 2\n",
     "robots.max_speed: expected each key once, got it twice (lines 3 and 4)"),
    ("", "expected a mapping of mission keys, got an empty document"),
    ("- 1\n- 2\n", "expected a mapping with keys name, description, duration"),
    ("name: x\n---\nname: y\n", "invalid YAML"),
    ("name: !!python/object:os.system x\n", "invalid YAML"),
])
def test_bad_yaml_raises_one_line_with_the_file(tmp_path: Path, text: str, expected: str) -> None:
    message = error_of(write(tmp_path, text))
    assert expected in message


def test_yaml_syntax_error_gives_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "name: x\nduration: 3\nrobots: {max_speed: 1\n")
    assert error_of(path) == (f"{path}: line 4, column 1: invalid YAML: did not find expected ',' or '}}' "
                              "(while parsing a flow mapping that starts on line 3)")


def test_dataclass_value_errors_become_mission_errors(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(self: TrackerParams) -> None:
        if self.dropout == 0.25:
            raise ValueError("dropout must not be 0.25,\n got 0.25")

    monkeypatch.setattr(TrackerParams, "__post_init__", refuse)
    message = error_of(write(tmp_path, variant(tracker__dropout=0.25)))
    assert message == f"{tmp_path / 'm.yaml'}: tracker: dropout must not be 0.25, got 0.25"


# -- good variants ------------------------------------------------------------------------------------

def load(tmp_path: Path, data: dict[str, Any] | str) -> Mission:
    return load_mission(write(tmp_path, data))


def test_patrol_rate_in_degrees_per_second(tmp_path: Path) -> None:
    m = load(tmp_path, variant(mission__type="patrol", mission__rate="6deg/s", mission__orientation="90deg"))
    assert m.mission.type == "patrol"
    assert m.mission.rate == pytest.approx(math.radians(6))
    assert m.mission.orientation == pytest.approx(math.pi / 2)


def test_entrapment_contracts_to_final_shape(tmp_path: Path) -> None:
    m = load(tmp_path, variant(mission__type="entrapment", mission__contract_time=50,
                               mission__contract_start=20,
                               mission__final_shape={"p": 1.0, "q": 1.0, "beta": "1.2rad"}))
    assert m.mission.final_shape == pytest.approx((1.0, 1.0, 1.2))
    assert m.mission.contract_time == 50.0
    assert m.mission.contract_start == 20.0


def test_move_with_goal_needs_no_target(tmp_path: Path) -> None:
    m = load(tmp_path, variant(target=DELETE, mission__type="move",
                               mission__goal={"xc": 3.0, "yc": -1.0, "thetac": "45deg"}))
    assert m.target is None
    assert m.mission.goal == pytest.approx((3.0, -1.0, math.pi / 4))
    assert m.mission.speed is None


def test_move_along_waypoints_and_goal_orientation_default(tmp_path: Path) -> None:
    m = load(tmp_path, variant(target=DELETE, mission__type="move", mission__orientation=0.5,
                               mission__waypoints=[[1, 1], [2, 0]], mission__speed=0.2,
                               mission__goal={"xc": 4, "yc": 0}))
    assert m.mission.waypoints == ((1.0, 1.0), (2.0, 0.0))
    assert m.mission.speed == 0.2
    assert m.mission.goal == (4.0, 0.0, 0.5)


def test_static_target_position(tmp_path: Path) -> None:
    m = load(tmp_path, variant(target={"position": [1.5, -2]}))
    assert m.target is not None
    assert m.target.waypoints == ((1.5, -2.0),)
    position, velocity = m.target.state(np.array([0.0, 100.0]))
    np.testing.assert_array_equal(position, [[1.5, -2.0], [1.5, -2.0]])
    np.testing.assert_array_equal(velocity, 0.0)


def test_oriented_escort_with_min_speed(tmp_path: Path) -> None:
    m = load(tmp_path, variant(mission__type="oriented_escort", mission__min_speed=0.05))
    assert m.mission.min_speed == 0.05


def test_holonomic_robots_with_headings(tmp_path: Path) -> None:
    m = load(tmp_path, variant(robots__model="holonomic", robots__allow_reverse=False,
                               robots__max_angular_acceleration="90deg/s",
                               mission__headings=["90deg", 0, -1.0]))
    assert m.robots.model == "holonomic"
    assert m.robots.allow_reverse is False
    assert m.robots.max_angular_acceleration == pytest.approx(math.pi / 2)
    assert m.mission.headings == pytest.approx((math.pi / 2, 0.0, -1.0))


def test_control_gains_override_keeps_group_defaults(tmp_path: Path) -> None:
    m = load(tmp_path, variant(control={"position": {"kp": 1.2}, "shape": {"ki": 0.0, "kd": 0.1},
                                        "integral_limit": 0.5}))
    d = ControlParams()
    assert m.control.position.kp == 1.2
    assert m.control.position.ki == d.position.ki
    assert m.control.orientation == d.orientation
    assert (m.control.shape.kp, m.control.shape.ki, m.control.shape.kd) == (d.shape.kp, 0.0, 0.1)
    assert m.control.integral_limit == 0.5
    assert m.control.derivative_filter == d.derivative_filter


def test_avoidance_target_null_disables_the_field(tmp_path: Path) -> None:
    m = load(tmp_path, variant(avoidance={"target": None, "gain": [1, 2]}))
    assert m.avoidance.target is None
    assert m.avoidance.gain == (1.0, 2.0)


def test_the_safety_section(tmp_path: Path) -> None:
    m = load(tmp_path, variant(safety={"robots": False, "margin": 0, "offset": 0.2}))
    assert (m.safety.enabled, m.safety.robots, m.safety.margin, m.safety.offset) == (True, False, 0.0, 0.2)
    with pytest.raises(MissionError, match=r"safety\.deceleration: expected .*less than 1"):
        load(tmp_path, variant(safety={"deceleration": 1.5}))


def test_defaults_when_sections_are_left_out(tmp_path: Path) -> None:
    data = {key: BASE[key] for key in ("name", "duration", "target", "mission")}
    data["robots"] = {"initial_poses": BASE["robots"]["initial_poses"]}
    m = load(tmp_path, data)
    assert m.description == ""
    assert m.seed == 0
    assert m.cluster == "triangle"
    assert m.tracker == TrackerParams()
    assert m.robots.max_speed == 1.2


def test_exponent_without_a_dot_is_a_number(tmp_path: Path) -> None:
    text = yaml.safe_dump(BASE, sort_keys=False).replace("latency: 0.1", "latency: 1e-3")
    assert "latency: 1e-3" in text
    assert load(tmp_path, text).tracker.latency == 1e-3


def test_parse_mission_from_mapping_and_text() -> None:
    m = parse_mission(BASE)
    assert m.source == "<string>"
    assert parse_mission(yaml.safe_dump(BASE), source="here") == m.replace(source="here")
    with pytest.raises(MissionError, match=r"^here: tracker\.rat: unknown key"):
        parse_mission(variant(tracker__rat=1), source="here")


# -- finding missions ---------------------------------------------------------------------------------

def test_builtin_missions_lists_escort_with_its_description() -> None:
    missions = builtin_missions()
    assert list(missions) == sorted(missions)
    assert missions["escort"] == ("Three robots escort a target on a straight line; "
                                  "the target stops at t = 200 s.")


def test_every_builtin_mission_loads() -> None:
    for name in builtin_missions():
        assert load_mission(name).name == name


def test_mission_path_and_load_by_name_and_by_path(tmp_path: Path) -> None:
    path = mission_path("escort")
    assert path.is_file()
    assert path.parts[-3:] == ("data", "missions", "escort.yaml")
    by_name = load_mission("escort")
    assert load_mission(path) == by_name
    assert load_mission(str(path)) == by_name
    copy_path = write(tmp_path, path.read_text(encoding="utf-8"), "escort.yaml")
    assert mission_path(str(copy_path)) == copy_path
    assert load_mission(copy_path).replace(source=by_name.source) == by_name


def test_unknown_name_lists_the_builtin_missions() -> None:
    with pytest.raises(MissionError) as info:
        load_mission("escrot")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("escrot: no built-in mission")
    assert "does not exist" in message
    listed = message.split("built-in missions: ")[1].split(", ")
    assert "escort" in listed
    assert "patrol" in listed


def test_missing_file_says_it_does_not_exist(tmp_path: Path) -> None:
    missing = tmp_path / "missing.yaml"
    with pytest.raises(MissionError, match="does not exist") as info:
        load_mission(missing)
    assert str(info.value) == f"{missing}: the mission file does not exist"
    assert "built-in" not in str(info.value)
    with pytest.raises(MissionError, match="does not exist"):
        load_mission(str(missing))
    with pytest.raises(MissionError, match="expected a mission file, got a directory"):
        load_mission(tmp_path)


@pytest.mark.parametrize("name", sorted(builtin_missions()))
def test_dump_and_parse_round_trip(name: str) -> None:
    from clusterspace.io.missions import dump_mission

    mission = load_mission(name)
    assert parse_mission(dump_mission(mission), source=mission.source) == mission


def test_dump_round_trips_a_mission_built_in_python() -> None:
    import dataclasses

    from clusterspace.avoidance import ObstacleField
    from clusterspace.io.missions import dump_mission
    from clusterspace.missions import Obstacle, WaypointPath

    base = load_mission("escort")
    mission = base.replace(
        obstacles=(Obstacle(ObstacleField(1.5, 0.5, 1.0, 1.2), (3.0, 1.0), (0.1, -0.05)),
                   Obstacle(ObstacleField(1.2, 0.4), path=WaypointPath(((0.0, 5.0), (5.0, 5.0)), 0.2, 3.0))),
        avoidance=dataclasses.replace(base.avoidance, robots=ObstacleField(0.8, 0.3), escape=False),
        seed=42)
    assert parse_mission(dump_mission(mission), source=mission.source) == mission


# -- overrides (load_mission(..., overrides=...)) -----------------------------------------------------

def test_overrides_set_keys_as_a_file_would_and_are_checked_as_one() -> None:
    base = load_mission("obstacle")
    m = load_mission("obstacle", overrides={"safety.enabled": False, "tracker.latency": 0.2,
                                            "mission.shape.beta": "50deg", "obstacles.0.position": [3, 1],
                                            "reshape.lookahead": 4})
    assert not m.safety.enabled
    assert m.tracker.latency == 0.2
    assert m.mission.shape[-1] == pytest.approx(math.radians(50))
    assert m.obstacles[0].position == (3.0, 1.0)
    assert m.reshape.lookahead == 4.0
    assert m.replace(safety=base.safety, tracker=base.tracker, mission=base.mission, obstacles=base.obstacles,
                     reshape=base.reshape) == base
    assert load_mission("obstacle") == base   # the file's data is not changed
    source = str(mission_path("escort"))
    for overrides, message in (
            ({"safety.enabled": "sometimes"}, f"{source}: safety.enabled: expected true or false"),
            ({"safety.enabld": True}, f"{source}: safety.enabld: unknown key; did you mean 'enabled'?"),
            ({"tracker.latency": -1}, f"{source}: tracker.latency: expected a non-negative number"),
            ({"metrics.transient": 500}, f"{source}: metrics.transient: expected less than the duration"),
            ({"name.first": 1}, f"{source}: overrides: name.first: name is not a section"),
            ({"robots.initial_poses.7": [0, 0, 0]}, f"{source}: overrides: robots.initial_poses.7: "
                                                    "robots.initial_poses is a list of 3"),
            ({"tracker..rate": 1}, f"{source}: overrides: expected dotted keys")):
        with pytest.raises(MissionError) as info:
            load_mission("escort", overrides=overrides)
        assert str(info.value).startswith(message), str(info.value)
        assert "\n" not in str(info.value)


def test_an_override_adds_the_section_a_file_leaves_out() -> None:
    assert "safety" not in yaml.safe_load(mission_path("escort").read_text())
    assert load_mission("escort", overrides={"safety.margin": 0.2}).safety.margin == 0.2
