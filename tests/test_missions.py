"""Mission profiles (paper Table I): paths of moving bodies, desired cluster states, mission validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import clusterspace as cs
from clusterspace.missions import Mission, MissionSpec, ProfileState, WaypointPath, desired_state
from helpers import assert_close

tri = cs.cluster("triangle")
SHAPE_INDEX = np.array([tri.index(v) for v in tri.shape_variables], dtype=np.intp)
SHAPE = (2.0, 2.0, math.pi / 3)
POSES = ((0.0, 1.0, 0.0), (-1.0, -0.5, 0.0), (1.0, -0.5, 0.0))


def profile(spec: MissionSpec, t: float, *, dt: float = 0.1, position: np.ndarray | None = None,
            velocity: np.ndarray | None = None, moving: np.ndarray | None = None,
            state: ProfileState | None = None, batch: int = 1) -> tuple[np.ndarray, np.ndarray]:
    position = np.zeros((batch, 2)) if position is None else position
    velocity = np.zeros((batch, 2)) if velocity is None else velocity
    moving = np.ones(len(position), dtype=bool) if moving is None else moving
    state = ProfileState(orientation=np.full(len(position), spec.orientation)) if state is None else state
    return desired_state(spec, SHAPE_INDEX, tri.n_robots, tri.size, t, dt, position, velocity, moving, state)


# -- WaypointPath ----------------------------------------------------------------------------------

L_PATH = WaypointPath(((0.0, 0.0), (3.0, 0.0), (3.0, 4.0)), speed=0.5, start_time=2.0)


@pytest.mark.parametrize(("t", "position", "velocity"), [
    (-1.0, (0.0, 0.0), (0.0, 0.0)),       # waiting at the first waypoint
    (1.999, (0.0, 0.0), (0.0, 0.0)),
    (2.0, (0.0, 0.0), (0.5, 0.0)),        # starts at start_time
    (4.0, (1.0, 0.0), (0.5, 0.0)),        # 0.5 m/s · 2 s along +x
    (7.9, (2.95, 0.0), (0.5, 0.0)),
    (8.0, (3.0, 0.0), (0.0, 0.5)),        # at the corner: the next segment's direction
    (10.0, (3.0, 1.0), (0.0, 0.5)),
    (15.9, (3.0, 3.95), (0.0, 0.5)),
    (16.0, (3.0, 4.0), (0.0, 0.0)),       # stops at the end
    (100.0, (3.0, 4.0), (0.0, 0.0)),
])
def test_waypoint_path_state_at_known_times(t: float, position: tuple[float, float],
                                            velocity: tuple[float, float]) -> None:
    p, v = L_PATH.state(t)
    assert_close(p, position, atol=1e-12)
    assert_close(v, velocity, atol=1e-12)


def test_waypoint_path_end_time_and_broadcasting() -> None:
    assert L_PATH.end_time == pytest.approx(2.0 + 7.0 / 0.5)
    times = np.array([[0.0, 4.0, 10.0], [16.0, 7.9, 3.0]])
    p, v = L_PATH.state(times)
    assert p.shape == (2, 3, 2)
    assert v.shape == (2, 3, 2)
    assert_close(p, np.array([[[0, 0], [1, 0], [3, 1]], [[3, 4], [2.95, 0], [0.5, 0]]]), atol=1e-12)
    assert_close(v, np.array([[[0, 0], [0.5, 0], [0, 0.5]], [[0, 0], [0.5, 0], [0.5, 0]]]), atol=1e-12)


@given(st.floats(2.0, 16.0))
def test_waypoint_path_moves_at_its_speed(t: float) -> None:
    # Distance travelled along the path (closed form of the L-shaped path) grows at 0.5 m/s.
    p, v = L_PATH.state(t)
    travelled = float(p[0] + p[1])                       # |x| + |y| along the L
    assert travelled == pytest.approx(0.5 * (t - 2.0), abs=1e-12)
    if t < 16.0:
        assert math.hypot(*v) == pytest.approx(0.5)


def test_static_path() -> None:
    path = WaypointPath(((1.5, -2.0),))
    assert path.end_time == 0.0
    p, v = path.state(np.array([0.0, 5.0, 100.0]))
    assert_close(p, np.tile([1.5, -2.0], (3, 1)), atol=0.0)
    assert_close(v, np.zeros((3, 2)), atol=0.0)
    p, v = path.state(3.0)
    assert p.shape == (2,)
    assert v.shape == (2,)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"waypoints": ()}, "at least one waypoint"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0))}, "speed must be positive"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": -1.0}, "speed must be positive"),
    ({"waypoints": ((0.0, 0.0), (1.0, 0.0)), "speed": math.nan}, "speed must be positive"),
])
def test_waypoint_path_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        WaypointPath(**kwargs)  # type: ignore[arg-type]


# -- desired_state: escort, patrol, entrapment -----------------------------------------------------

def test_escort_puts_the_centroid_at_the_target() -> None:
    spec = MissionSpec("escort", SHAPE, orientation=0.4)
    position = np.array([[1.0, 2.0], [-3.0, 0.5]])
    velocity = np.array([[0.1, 0.0], [0.0, -0.2]])
    C, Cdot = profile(spec, 7.0, position=position, velocity=velocity)
    assert C.shape == (2, 9)
    assert_close(C[:, :2], position, atol=0.0)
    assert_close(C[:, 2], [0.4, 0.4], atol=0.0)
    assert_close(C[:, 6:], np.tile(SHAPE, (2, 1)), atol=0.0)
    assert_close(C[:, 3:6], np.zeros((2, 3)), atol=0.0)
    assert_close(Cdot[:, :2], velocity, atol=0.0)
    assert_close(Cdot[:, 2:], np.zeros((2, 7)), atol=0.0)


def test_holonomic_headings_are_set_when_given() -> None:
    spec = MissionSpec("escort", SHAPE, headings=(0.1, -0.2, 0.3))
    C, _ = profile(spec, 0.0)
    assert_close(C[0, 3:6], [0.1, -0.2, 0.3], atol=0.0)


@given(st.floats(-3.0, 3.0), st.floats(-1.0, 1.0), st.floats(0.0, 500.0))
def test_patrol_turns_at_the_rate(theta0: float, omega: float, t: float) -> None:
    spec = MissionSpec("patrol", SHAPE, orientation=theta0, rate=omega)
    C, Cdot = profile(spec, t, position=np.array([[0.5, 0.5]]))
    assert -math.pi <= C[0, 2] < math.pi
    assert_close(C[0, 2], theta0 + omega * t, atol=1e-9, angular=True)
    assert Cdot[0, 2] == omega
    assert_close(C[0, :2], [0.5, 0.5], atol=0.0)


ENTRAP = MissionSpec("entrapment", (2.0, 2.5, 1.0), orientation=-0.3, final_shape=(1.0, 1.5, 1.2),
                     contract_time=10.0, contract_start=5.0)


@pytest.mark.parametrize(("t", "shape", "rate"), [
    (0.0, (2.0, 2.5, 1.0), (0.0, 0.0, 0.0)),
    (5.0, (2.0, 2.5, 1.0), (0.0, 0.0, 0.0)),
    (7.5, (1.75, 2.25, 1.05), (-0.1, -0.1, 0.02)),
    (10.0, (1.5, 2.0, 1.1), (-0.1, -0.1, 0.02)),
    (15.0, (1.0, 1.5, 1.2), (0.0, 0.0, 0.0)),
    (40.0, (1.0, 1.5, 1.2), (0.0, 0.0, 0.0)),
])
def test_entrapment_contracts_linearly(t: float, shape: tuple[float, ...], rate: tuple[float, ...]) -> None:
    C, Cdot = profile(ENTRAP, t)
    assert_close(C[0, 6:], shape, atol=1e-12)
    assert_close(Cdot[0, 6:], rate, atol=1e-12)
    assert C[0, 2] == -0.3


@given(st.floats(5.01, 14.99))
def test_entrapment_rate_is_the_time_derivative_of_the_shape(t: float) -> None:
    h = 1e-3
    fd = (profile(ENTRAP, t + h)[0][0, 6:] - profile(ENTRAP, t - h)[0][0, 6:]) / (2 * h)
    assert_close(profile(ENTRAP, t)[1][0, 6:], fd, atol=1e-9)


# -- desired_state: oriented escort ----------------------------------------------------------------

ORIENTED = MissionSpec("oriented_escort", SHAPE, orientation=0.0, turn_rate=math.radians(10.0))


def test_oriented_escort_slews_toward_the_velocity_heading_then_leads_with_robot_1() -> None:
    dt = 0.1
    state = ProfileState(orientation=np.zeros(1))
    velocity = np.array([[0.1, 0.0]])                              # along +x
    position = np.array([[2.0, -1.0]])
    previous = 0.0
    max_step = math.radians(10.0) * dt
    for _ in range(120):
        C, Cdot = profile(ORIENTED, 0.0, dt=dt, position=position, velocity=velocity,
                          moving=np.array([True]), state=state)
        step = C[0, 2] - previous
        assert 0.0 <= step <= max_step + 1e-15                      # toward +π/2, at most turn_rate·dt
        assert Cdot[0, 2] == pytest.approx(step / dt, abs=1e-12)
        previous = C[0, 2]
    # θc = atan2(Vx, Vy) = +π/2 (clockwise from +y: facing +x).
    assert C[0, 2] == pytest.approx(math.pi / 2, abs=1e-12)
    assert Cdot[0, 2] == pytest.approx(0.0, abs=1e-12)
    robots = tri.inverse(C[0]).reshape(3, 3)
    ahead = (robots[0, :2] - position[0]) @ np.array([1.0, 0.0])
    p, q, beta = SHAPE
    median = math.sqrt(p * p + q * q + 2 * p * q * math.cos(beta)) / 3
    assert ahead == pytest.approx(median, rel=1e-9)                 # robot 1 leads by |r1 − centroid|
    assert robots[0, 1] == pytest.approx(position[0, 1], abs=1e-9)


def test_oriented_escort_turns_the_short_way_round() -> None:
    # From θc = −2.0 the heading +π/2 is 2.71 rad away the negative way (through −π), 3.57 the other.
    state = ProfileState(orientation=np.full(1, -2.0))
    C, Cdot = profile(ORIENTED, 0.0, velocity=np.array([[0.1, 0.0]]), state=state)
    assert C[0, 2] == pytest.approx(-2.0 - math.radians(10.0) * 0.1, abs=1e-12)
    assert Cdot[0, 2] == pytest.approx(-math.radians(10.0), abs=1e-12)


def test_oriented_escort_holds_while_the_target_is_not_known_to_move() -> None:
    state = ProfileState(orientation=np.array([0.3, 0.3, 0.3]))
    velocity = np.array([[0.1, 0.0], [0.1, 0.0], [0.01, 0.0]])     # episode 2 below min_speed 0.02
    moving = np.array([False, True, True])
    for _ in range(5):
        C, Cdot = profile(ORIENTED, 0.0, velocity=velocity, moving=moving, state=state, batch=3)
    assert_close(C[:, 2], [0.3, 0.3 + 5 * math.radians(10.0) * 0.1, 0.3], atol=1e-12)
    assert_close(Cdot[:, 2], [0.0, math.radians(10.0), 0.0], atol=1e-12)


# -- desired_state: move ---------------------------------------------------------------------------

def test_move_without_speed_is_a_step_to_the_goal() -> None:
    spec = MissionSpec("move", SHAPE, goal=(3.0, 4.0, 0.5))
    state = ProfileState(orientation=np.zeros(2), origin=np.array([[0.0, 0.0, 0.0], [-1.0, 2.0, 1.0]]))
    for t in (0.0, 1.0, 50.0):
        C, Cdot = profile(spec, t, state=state, batch=2)
        assert_close(C[:, :3], [[3.0, 4.0, 0.5], [3.0, 4.0, 0.5]], atol=0.0)
        assert_close(Cdot, np.zeros((2, 9)), atol=0.0)
        assert_close(C[:, 6:], np.tile(SHAPE, (2, 1)), atol=0.0)


@pytest.mark.parametrize("t", [0.0, 2.0, 7.9, 8.0, 9.99, 10.0, 30.0])
def test_move_with_speed_runs_from_the_origin_to_the_goal(t: float) -> None:
    spec = MissionSpec("move", SHAPE, goal=(3.0, 4.0, 0.5), speed=0.5)
    # Episode 0 starts 5 m from the goal (arrives at 10 s), episode 1 4 m away (arrives at 8 s).
    origin = np.array([[0.0, 0.0, 0.2], [3.0, 0.0, -0.1]])
    C, Cdot = profile(spec, t, state=ProfileState(orientation=np.zeros(2), origin=origin), batch=2)
    goal = np.array([3.0, 4.0])
    for b, arrival in ((0, 10.0), (1, 8.0)):
        direction = (goal - origin[b, :2]) / np.hypot(*(goal - origin[b, :2]))
        if t < arrival:
            assert_close(C[b, :2], origin[b, :2] + 0.5 * t * direction, atol=1e-12)
            assert_close(Cdot[b, :2], 0.5 * direction, atol=1e-12)
        else:
            assert_close(C[b, :2], goal, atol=1e-12)
            assert_close(Cdot[b, :2], [0.0, 0.0], atol=0.0)
    assert_close(C[:, 2], [0.5, 0.5], atol=0.0)


def test_move_through_waypoints_then_to_the_goal() -> None:
    spec = MissionSpec("move", SHAPE, goal=(1.0, 2.0, 0.0), waypoints=((1.0, 0.0),), speed=0.5)
    state = ProfileState(orientation=np.zeros(1), origin=np.zeros((1, 3)))
    for t, position, velocity in ((1.0, (0.5, 0.0), (0.5, 0.0)), (3.0, (1.0, 0.5), (0.0, 0.5)),
                                  (6.0, (1.0, 2.0), (0.0, 0.0)), (9.0, (1.0, 2.0), (0.0, 0.0))):
        C, Cdot = profile(spec, t, state=state)
        assert_close(C[0, :2], position, atol=1e-12)
        assert_close(Cdot[0, :2], velocity, atol=1e-12)


def test_move_along_waypoints_without_goal_keeps_the_spec_orientation() -> None:
    spec = MissionSpec("move", SHAPE, orientation=0.7, waypoints=((2.0, 0.0),), speed=1.0)
    C, _ = profile(spec, 5.0, state=ProfileState(orientation=np.zeros(1), origin=np.zeros((1, 3))))
    assert_close(C[0, :3], [2.0, 0.0, 0.7], atol=1e-12)


# -- validation ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "match"), [
    ({"type": "hover"}, "mission type must be one of"),
    ({"type": "move"}, "needs a goal or waypoints"),
    ({"type": "move", "waypoints": ((1.0, 0.0),)}, "waypoints need a speed"),
    ({"type": "move", "goal": (1.0, 0.0, 0.0), "speed": 0.0}, "speed must be positive"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0)}, "both final_shape and contract_time"),
    ({"type": "entrapment", "contract_time": 5.0}, "both final_shape and contract_time"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0, 1.0), "contract_time": 0.0}, "contract_time"),
    ({"type": "entrapment", "final_shape": (1.0, 1.0), "contract_time": 5.0}, "same variables"),
])
def test_mission_spec_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        MissionSpec(shape=SHAPE, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["escort", "patrol", "oriented_escort", "entrapment"])
def test_non_move_missions_need_a_target(kind: str) -> None:
    with pytest.raises(ValueError, match=f"a {kind} mission needs a target"):
        Mission("m", "triangle", POSES, MissionSpec(kind, SHAPE))  # type: ignore[arg-type]
    mission = Mission("m", "triangle", POSES, MissionSpec(kind, SHAPE),  # type: ignore[arg-type]
                      target=WaypointPath(((0.0, 0.0),)))
    assert mission.target is not None
    assert mission.target.waypoints == ((0.0, 0.0),)


def test_move_mission_needs_no_target_and_replace_copies() -> None:
    mission = Mission("m", "triangle", POSES, MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0)))
    longer = mission.replace(duration=120.0)
    assert (longer.duration, mission.duration) == (120.0, 60.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"duration": 0.0}, "duration"), ({"duration": math.inf}, "duration"),
    ({"physics_rate": -1.0}, "physics_rate"),
])
def test_mission_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Mission("m", "triangle", POSES, MissionSpec("move", SHAPE, goal=(1.0, 1.0, 0.0)),
                **kwargs)  # type: ignore[arg-type]
