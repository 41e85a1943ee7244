"""Paths of moving bodies: WaypointPath and its kernel path_state, and obstacles' motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clusterspace.avoidance import ObstacleField
from clusterspace.missions import Obstacle, WaypointPath
from clusterspace.missions.spec import path_state
from helpers import assert_close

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
    assert p.shape == (2,)
    assert v.shape == (2,)
    assert_close(p, position, atol=1e-12)
    assert_close(v, velocity, atol=1e-12)
    points, s = L_PATH.arrays
    kernel = np.array(path_state(points, s, 0.5, 2.0, t))
    assert_close(kernel, [*position, *velocity], atol=1e-12)   # the kernel itself


def test_waypoint_path_arrays_end_time_and_broadcasting() -> None:
    points, s = L_PATH.arrays
    assert_close(points, [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]], atol=0.0)
    assert_close(s, [0.0, 3.0, 7.0], atol=0.0)
    assert points.flags.c_contiguous
    assert L_PATH.end_time == pytest.approx(2.0 + 7.0 / 0.5, rel=1e-15)
    times = np.array([[0.0, 4.0, 10.0], [16.0, 7.9, 3.0]])
    p, v = L_PATH.state(times)
    assert p.shape == (2, 3, 2)
    assert v.shape == (2, 3, 2)
    assert_close(p, [[[0, 0], [1, 0], [3, 1]], [[3, 4], [2.95, 0], [0.5, 0]]], atol=1e-12)
    assert_close(v, [[[0, 0], [0.5, 0], [0, 0.5]], [[0, 0], [0.5, 0], [0.5, 0]]], atol=1e-12)


@given(st.floats(2.0, 16.0))
def test_waypoint_path_moves_at_its_speed(t: float) -> None:
    # Distance travelled along the path (closed form of the L-shaped path) grows at 0.5 m/s.
    p, v = L_PATH.state(t)
    assert float(p[0] + p[1]) == pytest.approx(0.5 * (t - 2.0), abs=1e-12)     # |x| + |y| along the L
    if t < 16.0:
        assert math.hypot(*v) == pytest.approx(0.5, rel=1e-12)


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=6),
       st.floats(0.1, 2.0), st.floats(0.0, 30.0))
def test_a_path_is_continuous_and_its_velocity_is_its_time_derivative(
        waypoints: list[tuple[float, float]], speed: float, t: float) -> None:
    path = WaypointPath(tuple(waypoints), speed=speed)
    h = 1e-6
    (before, _), (p, v), (after, _) = path.state(t - h), path.state(t), path.state(t + h)
    assert math.hypot(*(after - p)) <= speed * h * (1 + 1e-6) + 1e-12      # never faster than speed
    assert math.hypot(*(p - before)) <= speed * h * (1 + 1e-6) + 1e-12
    _, s = path.arrays
    corners = s / speed
    if np.all(np.abs(t - corners) > 2 * h):                                # away from the corners and ends
        assert_close(v, (after - before) / (2 * h), atol=1e-6)


def test_a_path_with_repeated_waypoints_skips_the_zero_length_segment() -> None:
    path = WaypointPath(((0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 2.0)), speed=1.0)
    for t, position, velocity in ((0.5, (0.5, 0.0), (1.0, 0.0)), (1.5, (1.0, 0.5), (0.0, 1.0)),
                                  (3.0, (1.0, 2.0), (0.0, 0.0))):
        p, v = path.state(t)
        assert_close(p, position, atol=1e-12)
        assert_close(v, velocity, atol=1e-12)


def test_static_path() -> None:
    path = WaypointPath(((1.5, -2.0),))
    assert path.end_time == 0.0
    p, v = path.state(np.array([0.0, 5.0, 100.0]))
    assert_close(p, np.tile([1.5, -2.0], (3, 1)), atol=0.0)
    assert_close(v, np.zeros((3, 2)), atol=0.0)
    # Several waypoints at one place: also static, whatever the speed.
    p, v = WaypointPath(((1.0, 1.0), (1.0, 1.0)), speed=0.3).state(4.0)
    assert_close(p, [1.0, 1.0], atol=0.0)
    assert_close(v, [0.0, 0.0], atol=0.0)


def test_poses_head_along_the_velocity_and_zero_while_standing() -> None:
    poses = L_PATH.poses(np.array([0.0, 4.0, 10.0, 20.0]))
    assert poses.shape == (4, 3)
    assert_close(poses, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 1.0, math.pi / 2], [3.0, 4.0, 0.0]],
                 atol=1e-12)


def test_obstacles_move_with_constant_velocity_or_along_their_path() -> None:
    field = ObstacleField(detection=1.0, avoidance=0.5)
    static = Obstacle(field, position=(1.0, 2.0))
    assert not static.moving
    p, v = static.state(np.array([0.0, 10.0]))
    assert_close(p, [[1.0, 2.0], [1.0, 2.0]], atol=0.0)
    assert_close(v, np.zeros((2, 2)), atol=0.0)
    drifting = Obstacle(field, position=(1.0, 2.0), velocity=(0.1, -0.2))
    assert drifting.moving
    p, v = drifting.state(np.array([0.0, 10.0]))
    assert_close(p, [[1.0, 2.0], [2.0, 0.0]], atol=1e-15)
    assert_close(v, [[0.1, -0.2], [0.1, -0.2]], atol=0.0)
    on_path = Obstacle(field, position=(9.0, 9.0), path=L_PATH)
    assert on_path.moving
    assert on_path.position == (0.0, 0.0)                 # the path decides where it starts
    p, _ = on_path.state(10.0)
    assert_close(p, [3.0, 1.0], atol=1e-12)
