"""Obstacle avoidance on whole missions (paper Figs. 3-4 and beyond): reach the goal, never enter an
avoidance region, deform and recover; gaps, moving obstacles, escorting past an obstacle, robot-robot
avoidance, and a randomised safety study."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.errors import MissionError
from clusterspace.io.missions import load_mission, mission_path, parse_mission
from clusterspace.missions import Obstacle, WaypointPath
from clusterspace.sim import run_episodes, simulate


def crossing_y(res: cs.SimResult, robot: int, x: float = 0.0) -> float:
    """y of ``robot`` (0-based) when it passes ``x``."""
    k = int(np.argmin(np.abs(res.poses[:, robot, 0] - x)))
    return float(res.poses[k, robot, 1])


def assert_safe(res: cs.SimResult) -> None:
    assert res.failure is None
    assert res.metrics["entered_avoidance_region"] is False
    assert len(res.metrics["obstacle_clearance"]) == len(res.mission.obstacles) > 0
    for clearance in res.metrics["obstacle_clearance"]:
        assert clearance > 0


@pytest.mark.parametrize("name", ["obstacle", "obstacle_split"])
def test_paper_obstacle_scenarios_reach_the_goal_safely_and_recover(name: str) -> None:
    res = simulate(load_mission(name))
    assert_safe(res)
    m = res.metrics
    assert m["final_position_error"] < 0.05
    assert m["deformed_time"] > 2.0                      # the formation did give way ...
    assert m["recovery_time"] < 45.0                     # ... and came back
    final_shape = res.cluster[-1, 6:9] - np.array(res.mission.mission.shape)
    assert np.abs(final_shape[:2]).max() < 0.05
    assert abs(cs.wrap(final_shape[2])) < 0.05


def test_fig4_robot_2_passes_left_and_robots_1_and_3_right() -> None:
    res = simulate(load_mission("obstacle_split"))
    assert crossing_y(res, 1) > 0.5
    assert crossing_y(res, 0) < -0.5
    assert crossing_y(res, 2) < -0.5


def test_fig3_every_robot_passes_on_one_side() -> None:
    res = simulate(load_mission("obstacle"))
    assert all(crossing_y(res, i) > 0.5 for i in range(3))


def test_two_obstacles_forming_a_gap() -> None:
    base = load_mission("obstacle")
    field = ObstacleField(detection=1.2, avoidance=0.4)
    mission = base.replace(
        obstacles=(Obstacle(field, (0.0, 3.2)), Obstacle(field, (0.0, -0.5))),
        mission=dataclasses.replace(base.mission, shape=(1.5, 1.5, math.pi / 3)))
    res = simulate(mission)
    assert_safe(res)
    assert res.metrics["final_position_error"] < 0.05
    assert len(res.metrics["obstacle_clearance"]) == 2
    ys = [crossing_y(res, i) for i in range(3)]
    assert all(-0.1 < y < 2.8 for y in ys), ys            # through the gap, not round the outside


def test_obstacle_moving_across_the_path() -> None:
    base = load_mission("obstacle")
    crossing = Obstacle(ObstacleField(1.5, 0.5), position=(1.0, -6.0), velocity=(0.0, 0.25))
    res = simulate(base.replace(obstacles=(crossing,)))
    assert_safe(res)
    assert res.metrics["final_position_error"] < 0.05
    track = res.obstacles[:, 0]
    assert track[-1, 1] - track[0, 1] == pytest.approx(0.25 * res.t[-1], rel=1e-9)


def test_obstacle_on_waypoints_is_measured_and_avoided() -> None:
    base = load_mission("obstacle")
    patrol = Obstacle(ObstacleField(1.5, 0.5), path=WaypointPath(((3.0, 4.0), (-2.0, 0.5)), 0.2, 10.0))
    res = simulate(base.replace(obstacles=(patrol,)))
    assert_safe(res)
    assert np.nanmax(np.abs(res.measured_obstacles - res.obstacles)) < 0.5  # tracked with noise


def test_escort_of_a_target_past_an_obstacle() -> None:
    mission = load_mission("escort").replace(
        obstacles=(Obstacle(ObstacleField(1.5, 0.5), (8.0, 1.6)),), duration=220)
    res = simulate(mission)
    assert_safe(res)
    assert res.metrics["min_target_distance"] > 0.4
    passing = (res.t > 90) & (res.t < 120)   # the target passes x = 8 m at t = 110 s
    assert np.isfinite(res.cluster[passing]).all()
    after = (res.t > 140) & (res.t < 195)    # before the target stops at t = 200 s
    assert np.hypot(*(res.cluster[after, :2] - res.target[after]).T).max() < 0.1   # back on the target


def test_robot_robot_avoidance_keeps_robots_apart() -> None:
    # Robots 2 and 3 start swapped relative to their places: their paths cross on the way.
    base = load_mission("move")
    crossing = ((-6.0, 0.0, 0.0), (-6.0, -1.6, 0.0), (-6.0, 1.6, 0.0))
    safe = base.replace(initial_poses=crossing, avoidance=AvoidanceParams(
        target=None, robots=ObstacleField(detection=0.8, avoidance=0.3)))
    res = simulate(safe)
    assert res.metrics["min_robot_separation"] > 0.3
    assert res.metrics["final_position_error"] < 0.1


def test_obstacles_section_of_a_mission_file() -> None:
    text = mission_path("obstacle").read_text()
    text = text.replace("    avoidance: 0.5               # r, m\n",
                        "    avoidance: 0.5\n    nu: 1.0\n    xi: 1.2\n    velocity: [0.1, 0.0]\n")
    mission = parse_mission(text)
    ob = mission.obstacles[0]
    assert (ob.field.nu, ob.field.xi, ob.velocity) == (1.0, 1.2, (0.1, 0.0))
    assert ob.moving


@pytest.mark.parametrize(("replace", "message"), [
    ("detection: 1.5", "detection: 0.4"),
    ("avoidance: 0.5", "avoidance: -0.5"),
    ("position: [0.0, 0.0]", "position: [0.0]"),
])
def test_bad_obstacles_are_one_line_errors(replace: str, message: str) -> None:
    text = mission_path("obstacle").read_text().replace(replace, message)
    with pytest.raises(MissionError, match=r"obstacles\[0\]") as info:
        parse_mission(text, source="o.yaml")
    assert "\n" not in str(info.value)


def test_randomised_safety_study() -> None:
    """200 seeded scenarios: random obstacle, start poses and goal. No robot may ever enter an avoidance
    region; almost all reach their goal (the count is reported on failure)."""
    base = load_mission("obstacle")
    rng = np.random.default_rng(12345)
    missions = []
    for _ in range(200):
        obstacle = dataclasses.replace(base.obstacles[0],
                                       position=(float(rng.uniform(-2, 2)), float(rng.uniform(-1.0, 2.5))))
        shift = rng.uniform(-1, 1)
        poses = tuple((x + float(rng.uniform(-0.5, 0.5)), y + shift + float(rng.uniform(-0.5, 0.5)), a)
                      for x, y, a in base.initial_poses)
        assert base.mission.goal is not None
        goal = (6.0 + float(rng.uniform(-1, 1)), 1.35 + float(rng.uniform(-1.5, 1.5)), base.mission.goal[2])
        missions.append(base.replace(obstacles=(obstacle,), initial_poses=poses,
                                     mission=dataclasses.replace(base.mission, goal=goal)))
    results = run_episodes(missions, list(range(200)), duration=70)
    clearances = [r.metrics["obstacle_clearance"][0] for r in results]
    reached = sum(r.metrics["final_position_error"] < 0.2 for r in results)
    assert min(clearances) > 0, f"a robot entered an avoidance region (min clearance {min(clearances)})"
    assert not any(r.metrics["entered_avoidance_region"] for r in results)
    assert reached >= 190, f"only {reached} of 200 reached the goal"
