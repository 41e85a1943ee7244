"""The profile manager (paper Table I): the desired cluster state and velocity of every mission type."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

import clusterspace as cs
from clusterspace.missions import MissionSpec
from clusterspace.missions.profiles import (
    ENTRAPMENT,
    ESCORT,
    MOVE,
    ORIENTED_ESCORT,
    PATROL,
    desired,
    profile_model,
)
from clusterspace.parameters import ParameterError
from helpers import assert_close

Array = NDArray[np.float64]
tri = cs.cluster("triangle")
SHAPE = (2.0, 2.0, math.pi / 3)
TURN = math.radians(10.0)


class Profile:
    """The profile manager of one episode: its model and its held θc (oriented escort)."""

    def __init__(self, spec: MissionSpec, *, origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 start: float = 0.0, goal: tuple[float, float, float] | None = None) -> None:
        self.model = profile_model(spec, tri, goal is not None)
        self.origin, self.start = np.array(origin, dtype=np.float64), start
        self.goal = np.array(goal or (0.0, 0.0, 0.0), dtype=np.float64)
        self.orientation = np.array([spec.orientation])

    def __call__(self, t: float, *, dt: float = 0.1, position: tuple[float, float] = (0.0, 0.0),
                 velocity: tuple[float, float] = (0.0, 0.0), moving: bool = True) -> tuple[Array, Array]:
        C, Cdot = np.full(tri.size, np.nan), np.full(tri.size, np.nan)
        desired(self.model, float(t), dt, float(position[0]), float(position[1]), float(velocity[0]),
                float(velocity[1]), moving, self.origin, self.start, self.goal, self.orientation, C, Cdot)
        return C, Cdot


def test_profile_model_reads_the_spec() -> None:
    spec = MissionSpec("entrapment", (2.0, 2.5, 1.0), orientation=-0.3, final_shape=(1.0, 1.5, 1.2),
                       contract_time=10.0, contract_start=5.0)
    m = profile_model(spec, tri, False)
    assert m.kind == ENTRAPMENT
    assert m.shape_index.tolist() == [6, 7, 8]
    assert_close(m.final_shape, [1.0, 1.5, 1.2], atol=0.0)
    assert (m.has_final, m.contract_time, m.contract_start, m.orientation) == (True, 10.0, 5.0, -0.3)
    kinds = [profile_model(MissionSpec(kind, SHAPE, **options), tri, False).kind  # type: ignore[arg-type]
             for kind, options in (("escort", {}), ("patrol", {"rate": 0.1}), ("oriented_escort", {}),
                                   ("move", {"goal": (0.0, 0.0, 0.0)}))]
    assert kinds == [ESCORT, PATROL, ORIENTED_ESCORT, MOVE]


def test_profile_model_rejects_a_shape_or_headings_that_do_not_fit_the_cluster() -> None:
    # The kernels index the cluster vector with these: a short shape would be read past its end, long
    # headings written over the shape variables.
    expected = r"^shape: expected a mapping of the shape variables p, q, beta, got 2 items"
    with pytest.raises(ParameterError, match=expected) as info:
        profile_model(MissionSpec("escort", (2.0, 2.0)), tri, False)
    assert info.value.field == "shape"
    assert info.value.value == (2.0, 2.0)
    for headings in ((0.1,), (0.1, 0.2, 0.3, 0.4)):
        with pytest.raises(ParameterError, match=r"^headings: expected a list of 3 angles \(phi1, phi2, "
                                                 r"phi3"):
            profile_model(MissionSpec("escort", SHAPE, headings=headings), tri, False)
    square = cs.cluster("square")
    with pytest.raises(ParameterError, match=r"^shape: expected a mapping of the shape variables r1, r2, a2, "
                                             r"r3, a3, got 3 items"):
        profile_model(MissionSpec("escort", SHAPE), square, False)


# -- escort, patrol, entrapment --------------------------------------------------------------------

def test_escort_puts_the_centroid_at_the_target() -> None:
    profile = Profile(MissionSpec("escort", SHAPE, orientation=0.4))
    C, Cdot = profile(7.0, position=(1.0, 2.0), velocity=(0.1, -0.2))
    assert_close(C, [1.0, 2.0, 0.4, 0.0, 0.0, 0.0, *SHAPE], atol=0.0)
    assert_close(Cdot, [0.1, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], atol=0.0)


def test_holonomic_headings_are_set_when_given() -> None:
    C, Cdot = Profile(MissionSpec("escort", SHAPE, headings=(0.1, -0.2, 0.3)))(0.0)
    assert_close(C[3:6], [0.1, -0.2, 0.3], atol=0.0)
    assert_close(Cdot[3:6], np.zeros(3), atol=0.0)


@given(st.floats(-3.0, 3.0), st.one_of(st.floats(-1.0, -1e-3), st.floats(1e-3, 1.0)), st.floats(0.0, 500.0))
def test_patrol_turns_at_the_rate(theta0: float, omega: float, t: float) -> None:
    C, Cdot = Profile(MissionSpec("patrol", SHAPE, orientation=theta0, rate=omega))(t, position=(0.5, 0.5))
    assert -math.pi <= C[2] < math.pi
    assert_close(C[2], theta0 + omega * t, atol=1e-9, angular=True)
    assert Cdot[2] == omega
    assert_close(C[:2], [0.5, 0.5], atol=0.0)
    assert_close(C[6:], SHAPE, atol=0.0)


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
    C, Cdot = Profile(ENTRAP)(t, position=(1.0, -1.0))
    assert_close(C[6:], shape, atol=1e-12)
    assert_close(Cdot[6:], rate, atol=1e-12)
    assert C[2] == -0.3
    assert_close(C[:2], [1.0, -1.0], atol=0.0)


@given(st.floats(5.01, 14.99))
def test_entrapment_rate_is_the_time_derivative_of_the_shape(t: float) -> None:
    profile, h = Profile(ENTRAP), 1e-3
    fd = (profile(t + h)[0][6:] - profile(t - h)[0][6:]) / (2 * h)
    assert_close(profile(t)[1][6:], fd, atol=1e-9)


def test_entrapment_can_expand_too() -> None:
    spec = MissionSpec("entrapment", (1.0, 1.0, 1.0), final_shape=(3.0, 2.0, 1.0), contract_time=4.0)
    C, Cdot = Profile(spec)(1.0)
    assert_close(C[6:], [1.5, 1.25, 1.0], atol=1e-15)
    assert_close(Cdot[6:], [0.5, 0.25, 0.0], atol=1e-15)


# -- oriented escort -------------------------------------------------------------------------------

ORIENTED = MissionSpec("oriented_escort", SHAPE, orientation=0.0, turn_rate=TURN)


def test_oriented_escort_slews_at_the_turn_rate_then_leads_with_robot_1() -> None:
    profile, dt = Profile(ORIENTED), 0.1
    previous = 0.0
    for _ in range(120):
        C, Cdot = profile(0.0, dt=dt, position=(2.0, -1.0), velocity=(0.1, 0.0))     # along +x
        step = C[2] - previous
        assert 0.0 <= step <= TURN * dt + 1e-15                      # toward +π/2, at most turn_rate·dt
        assert Cdot[2] == pytest.approx(step / dt, abs=1e-12)        # the turn is the feed-forward
        previous = C[2]
    # θc = atan2(Vx, Vy) = +π/2 (clockwise from +y: facing +x).
    assert C[2] == pytest.approx(math.pi / 2, abs=1e-12)
    assert Cdot[2] == pytest.approx(0.0, abs=1e-12)
    robots = tri.inverse(C).reshape(3, 3)
    p, q, beta = SHAPE
    median = math.sqrt(p * p + q * q + 2 * p * q * math.cos(beta)) / 3
    assert robots[0, 0] - 2.0 == pytest.approx(median, rel=1e-9)  # robot 1 leads by |r1 − centroid|
    assert robots[0, 1] == pytest.approx(-1.0, abs=1e-9)


# Speeds above min_speed (0.02): exactly at it, hypot's rounding decides whether θc holds.
@given(st.floats(-math.pi, math.pi), st.floats(0.021, 1.0), st.floats(-math.pi, math.pi),
       st.floats(0.01, 0.5))
def test_oriented_escort_step_is_the_turn_toward_the_heading_clipped_to_the_rate(
        start: float, speed: float, direction: float, dt: float) -> None:
    profile = Profile(MissionSpec("oriented_escort", SHAPE, orientation=start, turn_rate=TURN))
    vx, vy = speed * math.cos(direction), speed * math.sin(direction)
    C, Cdot = profile(0.0, dt=dt, velocity=(vx, vy))
    heading = math.atan2(vx, vy)
    turn = float(np.clip(cs.wrap(heading - start), -TURN * dt, TURN * dt))
    assert_close(C[2], start + turn, atol=1e-12, angular=True)
    assert -math.pi <= C[2] < math.pi
    assert Cdot[2] == pytest.approx(turn / dt, rel=1e-9, abs=1e-12)
    assert abs(Cdot[2]) <= TURN * (1 + 1e-12)
    assert profile.orientation[0] == C[2]                            # held for the next tick


def test_oriented_escort_turns_the_short_way_round() -> None:
    # From θc = −2.0 the heading +π/2 is 2.71 rad away the negative way (through −π), 3.57 the other.
    profile = Profile(MissionSpec("oriented_escort", SHAPE, orientation=-2.0, turn_rate=TURN))
    C, Cdot = profile(0.0, velocity=(0.1, 0.0))
    assert C[2] == pytest.approx(-2.0 - TURN * 0.1, abs=1e-12)
    assert Cdot[2] == pytest.approx(-TURN, abs=1e-12)


@pytest.mark.parametrize(("velocity", "moving", "turns"), [
    ((0.1, 0.0), False, False),          # not known to move (within the filter's uncertainty)
    ((0.01, 0.0), True, False),          # below min_speed 0.02
    ((0.1, 0.0), True, True),
])
def test_oriented_escort_holds_while_the_target_is_not_known_to_move(
        velocity: tuple[float, float], moving: bool, turns: bool) -> None:
    profile = Profile(MissionSpec("oriented_escort", SHAPE, orientation=0.3, turn_rate=TURN))
    for _ in range(5):
        C, Cdot = profile(0.0, velocity=velocity, moving=moving)
    assert C[2] == pytest.approx(0.3 + 5 * TURN * 0.1 if turns else 0.3, abs=1e-12)
    assert Cdot[2] == pytest.approx(TURN if turns else 0.0, abs=1e-12)
    assert_close(Cdot[:2], velocity, atol=0.0)                       # the centroid follows regardless


# -- move ------------------------------------------------------------------------------------------

def test_move_without_speed_is_a_step_to_the_goal() -> None:
    for origin in ((0.0, 0.0, 0.0), (-1.0, 2.0, 1.0)):
        profile = Profile(MissionSpec("move", SHAPE, goal=(3.0, 4.0, 0.5)), origin=origin)
        for t in (0.0, 1.0, 50.0):
            C, Cdot = profile(t, position=(9.0, 9.0))                # the target is ignored
            assert_close(C, [3.0, 4.0, 0.5, 0.0, 0.0, 0.0, *SHAPE], atol=0.0)
            assert_close(Cdot, np.zeros(9), atol=0.0)


@pytest.mark.parametrize("t", [0.0, 2.0, 7.9, 8.0, 9.99, 10.0, 30.0])
@pytest.mark.parametrize(("origin", "arrival"), [((0.0, 0.0, 0.2), 10.0), ((3.0, 0.0, -0.1), 8.0)])
def test_move_with_speed_runs_from_the_origin_to_the_goal(t: float, origin: tuple[float, float, float],
                                                          arrival: float) -> None:
    # From (0, 0) the goal is 5 m away (arrives at 10 s at 0.5 m/s), from (3, 0) 4 m (8 s).
    C, Cdot = Profile(MissionSpec("move", SHAPE, goal=(3.0, 4.0, 0.5), speed=0.5), origin=origin)(t)
    start, goal = np.array(origin[:2]), np.array([3.0, 4.0])
    direction = (goal - start) / np.hypot(*(goal - start))
    if t < arrival:
        assert_close(C[:2], start + 0.5 * t * direction, atol=1e-12)
        assert_close(Cdot[:2], 0.5 * direction, atol=1e-12)
    else:
        assert_close(C[:2], goal, atol=1e-12)
        assert_close(Cdot[:2], [0.0, 0.0], atol=0.0)
    assert C[2] == 0.5


def test_a_move_path_runs_from_when_it_left_its_origin() -> None:
    """A live controller takes the origin when the robots are first measured (at 4 s here): at 4 s the
    path is at the origin, and 2 s later 1 m along it; the other missions' clocks are not shifted."""
    spec = MissionSpec("move", SHAPE, goal=(3.0, 4.0, 0.5), speed=0.5)
    late = Profile(spec, origin=(0.0, 0.0, 0.0), start=4.0)
    assert_close(late(4.0)[0][:2], [0.0, 0.0], atol=1e-12)
    assert_close(late(6.0)[0][:2], [0.6, 0.8], atol=1e-12)
    assert_close(late(6.0)[0], Profile(spec)(2.0)[0], atol=0.0)
    patrol = MissionSpec("patrol", SHAPE, orientation=0.2, rate=0.1)
    assert_close(Profile(patrol, start=4.0)(6.0)[0], Profile(patrol)(6.0)[0], atol=0.0)


def test_move_through_waypoints_then_to_the_goal() -> None:
    profile = Profile(MissionSpec("move", SHAPE, goal=(1.0, 2.0, 0.0), waypoints=((1.0, 0.0),), speed=0.5))
    for t, position, velocity in ((1.0, (0.5, 0.0), (0.5, 0.0)), (3.0, (1.0, 0.5), (0.0, 0.5)),
                                  (6.0, (1.0, 2.0), (0.0, 0.0)), (9.0, (1.0, 2.0), (0.0, 0.0))):
        C, Cdot = profile(t)
        assert_close(C[:2], position, atol=1e-12)
        assert_close(Cdot[:2], velocity, atol=1e-12)


def test_move_from_an_origin_off_the_path_leads_to_the_first_waypoint() -> None:
    # From (0, -3) to the waypoint (0, 1) is 4 m (8 s at 0.5 m/s), then 2 m along +x.
    profile = Profile(MissionSpec("move", SHAPE, waypoints=((0.0, 1.0), (2.0, 1.0)), speed=0.5),
                      origin=(0.0, -3.0, 0.0))
    for t, position, velocity in ((2.0, (0.0, -2.0), (0.0, 0.5)), (8.0, (0.0, 1.0), (0.5, 0.0)),
                                  (10.0, (1.0, 1.0), (0.5, 0.0)), (20.0, (2.0, 1.0), (0.0, 0.0))):
        C, Cdot = profile(t)
        assert_close(C[:2], position, atol=1e-12)
        assert_close(Cdot[:2], velocity, atol=1e-12)


def test_move_along_waypoints_without_goal_keeps_the_spec_orientation() -> None:
    C, _ = Profile(MissionSpec("move", SHAPE, orientation=0.7, waypoints=((2.0, 0.0),), speed=1.0))(5.0)
    assert_close(C[:3], [2.0, 0.0, 0.7], atol=1e-12)


def test_move_to_an_episodes_own_goal() -> None:
    spec = MissionSpec("move", SHAPE, goal=(9.0, 9.0, 0.0), speed=0.5)
    profile = Profile(spec, origin=(1.0, 1.0, 0.0), goal=(1.0, 3.0, -0.4))   # per-episode goals: 2 m up
    C, Cdot = profile(1.0)
    assert_close(C[:3], [1.0, 1.5, -0.4], atol=1e-12)
    assert_close(Cdot[:2], [0.0, 0.5], atol=1e-12)
    C, Cdot = profile(5.0)
    assert_close(C[:3], [1.0, 3.0, -0.4], atol=1e-12)
    assert_close(Cdot[:2], [0.0, 0.0], atol=0.0)
    stepped = Profile(MissionSpec("move", SHAPE, goal=(9.0, 9.0, 0.0)), goal=(1.0, 3.0, -0.4))
    assert_close(stepped(0.0)[0][:3], [1.0, 3.0, -0.4], atol=0.0)
