"""Pre-flight checks: the missions a valid file can ask for that the robots cannot do, and why."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterator

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.clusters import user
from clusterspace.io.missions import builtin_missions, load_mission
from clusterspace.preflight import check_mission, formation_places
from helpers import tutorial


def _with_shape(name: str, shape: tuple[float, ...], **spec: object) -> cs.Mission:
    mission = load_mission(name)
    return mission.replace(mission=dataclasses.replace(mission.mission, shape=shape, **spec))


@pytest.mark.parametrize("name", list(builtin_missions()))
def test_builtin_missions_have_no_problem(name: str) -> None:
    assert check_mission(load_mission(name)) == []


@pytest.fixture
def leader_offset() -> Iterator[None]:
    user.register_cluster(tutorial()["leader"], replace=True)
    yield
    user.unregister_cluster("leader_offset")


@pytest.mark.parametrize(("cluster", "shape"), [("triangle_leader", (2.0, 2.0, math.pi / 3)),
                                                ("leader_offset", (2.0, 1.0, 1.0))])
@pytest.mark.parametrize("kind", ["escort", "patrol"])
def test_a_frame_on_a_robot_asked_to_escort_is_named(cluster: str, shape: tuple[float, ...], kind: str,
                                                     leader_offset: None) -> None:
    mission = load_mission(kind)
    mission = mission.replace(cluster=cluster, mission=dataclasses.replace(mission.mission, shape=shape))
    (problem,) = check_mission(mission)
    article = {"escort": "an", "patrol": "a"}[kind]
    assert problem.startswith(f"robot 1 sits at the origin of the {cluster} cluster's frame (xc, yc), which "
                              f"{article} {kind} mission puts on the target")
    assert "avoidance region (r = 0.4 m)" in problem
    # What the warning says to do: without a target field the robot may follow the target as a point.
    quiet = mission.replace(avoidance=dataclasses.replace(mission.avoidance, target=None))
    assert check_mission(quiet) == []
    # A move mission has no target at the frame: nothing to say.
    assert check_mission(load_mission("move").replace(cluster=cluster, mission=dataclasses.replace(
        load_mission("move").mission, shape=shape))) == []


def test_what_the_warning_foretells_happens() -> None:
    """The robot on the frame is driven against the target's avoidance region and stalls there: the
    formation never forms."""
    mission = load_mission("escort").replace(cluster="triangle_leader", duration=120.0)
    assert check_mission(mission)
    m = cs.simulate(mission).metrics
    assert m["entered_avoidance_region"] is False      # the field and the safety filter keep it out ...
    assert m["stalled_time"] > 30.0                    # ... where it stalls
    assert m["settling_time"] is None
    assert m["tracking_rmse"] > 0.5


def test_places_inside_the_target_regions() -> None:
    # Equilateral triangles: the robots sit side/√3 from the centroid, the target's.
    near = check_mission(_with_shape("escort", (0.8, 0.8, math.pi / 3)))         # 0.46 m: inside r + margin
    assert len(near) == 3
    assert near[0] == ("robot 1's place in the formation is 0.462 m from the target, inside its avoidance "
                       "region and safety margin (r + margin = 0.5 m): the robot cannot reach it and the "
                       "formation never forms; make the formation larger (mission.shape)")
    inside = check_mission(_with_shape("escort", (1.6, 1.6, math.pi / 3)))       # 0.92 m: inside R = 1 m
    assert [p.split(" from")[0] for p in inside] == [f"robot {i}'s place in the formation is 0.924 m"
                                                     for i in (1, 2, 3)]
    assert all("detection region (R = 1 m)" in p for p in inside)


def test_an_entrapment_is_checked_along_its_contraction() -> None:
    entrapment = load_mission("entrapment")
    assert check_mission(entrapment) == []            # 4 m to 2 m sides: 2.31 m to 1.155 m from the target
    tight = entrapment.replace(mission=dataclasses.replace(entrapment.mission,
                                                           final_shape=(1.2, 1.2, math.pi / 3)))
    assert [p.split(" is ")[1].split(" m")[0] for p in check_mission(tight)] == ["0.693"] * 3


def test_an_elliptical_target_field_is_checked_in_every_orientation_of_a_patrol() -> None:
    # 1.155 m from the target is outside R = 1 m, but not outside R·ξ = 1.3 m along y: a patrol turns
    # every robot through that direction.
    patrol = load_mission("patrol")
    stretched = dataclasses.replace(patrol.avoidance.target, xi=1.3)
    patrol = patrol.replace(avoidance=dataclasses.replace(patrol.avoidance, target=stretched))
    problems = check_mission(patrol)
    assert len(problems) == 3
    assert all("detection region" in p for p in problems)
    places = formation_places(patrol)
    assert places.shape == (36, 3, 2)
    np.testing.assert_allclose(np.hypot(*places.transpose(2, 0, 1)), 2 / math.sqrt(3))
    escort = load_mission("escort").replace(avoidance=patrol.avoidance)   # θc = 0: robot 1 due north ...
    assert [p.split("'")[0] for p in check_mission(escort)] == ["robot 1"]   # ... the only one in R·ξ


def test_robots_whose_bodies_overlap_in_the_formation() -> None:
    mission = load_mission("move")
    close = mission.replace(mission=dataclasses.replace(mission.mission, shape=(0.4, 2.0, math.pi / 3)))
    (problem,) = check_mission(close)
    assert problem == ("robots 1 and 2 are 0.4 m apart in the formation, less than two robot radii "
                       "(2 × robots.radius = 0.52 m): their bodies would overlap")
    small = close.replace(robots=dataclasses.replace(close.robots, radius=0.15))
    assert check_mission(small) == []


# -- the profile against the robots' limits -------------------------------------------------------

def _polygon_patrol(n: int, radius: float, rate_deg: float) -> cs.Mission:
    """The hexagon's patrol with ``n`` robots on a circle of ``radius`` (m) turning at ``rate_deg`` °/s."""
    from clusterspace.io.missions import parse_mission

    angles = [2 * math.pi * i / n for i in range(n)]
    shape = {"r1": radius, **{f"{key}{i + 1}": value for i in range(1, n - 1)
                              for key, value in (("r", radius), ("a", f"{math.degrees(angles[i])}deg"))}}
    return parse_mission({
        "name": "ring", "duration": 120, "cluster": {"name": "polygon", "n": n},
        "robots": {"max_speed": 0.5, "max_turn_rate": 2.0,
                   "initial_poses": [[(radius + 1) * math.cos(a), (radius + 1) * math.sin(a), 0.0]
                                     for a in angles]},
        "target": {"waypoints": [[0, 0], [17, 0]], "speed": 0.1, "start_time": 30},
        "mission": {"type": "patrol", "shape": shape, "rate": f"{rate_deg}deg/s"},
        "avoidance": {"target": {"detection": 1.0, "avoidance": 0.4}}})


def test_a_patrol_faster_than_the_robots_is_said_with_the_numbers() -> None:
    # 24 robots on a 7 m circle turning at 6°/s: ω·r = 0.733 m/s, plus the target's 0.1 m/s.
    problems = check_mission(_polygon_patrol(24, 7.0, 6.0))
    assert len(problems) == 1
    speed = math.radians(6.0) * 7.0 + 0.1
    assert re.match(rf"robot \d+ \(and 23 other robots\) needs a speed of up to {speed:.3g} m/s to keep its "
                    r"place in the patrol's formation \(at t = ", problems[0]), problems[0]
    assert "more than robots.max_speed = 0.5 m/s" in problems[0]
    assert check_mission(_polygon_patrol(24, 7.0, 3.0)) == []   # 0.37 + 0.1 m/s: within the limit


def test_the_required_speed_is_the_formations_and_the_targets() -> None:
    from clusterspace.preflight import required_motion

    t, speed, turn = required_motion(_polygon_patrol(6, 1.5, 6.0))
    before, after = t < 29.5, t > 31.0
    spin = math.radians(6.0) * 1.5
    np.testing.assert_allclose(speed[before], spin, rtol=1e-9)           # the target waits
    assert speed[after].max() == pytest.approx(spin + 0.1, rel=1e-3)     # ... and moves at 0.1 m/s
    assert speed[after].min() == pytest.approx(spin - 0.1, rel=1e-3)
    assert turn.max() < 0.5   # turning with the formation at 6°/s; the target's start is not a turn


def test_a_corner_of_a_moves_path_is_no_turn_rate_and_a_fast_heading_is() -> None:
    move = load_mission("move")
    corner = move.replace(mission=dataclasses.replace(move.mission, waypoints=((0.0, 0.0), (4.0, 0.0)),
                                                      goal=(4.0, 6.0, 0.0)))
    assert check_mission(corner) == []
    patrol = load_mission("patrol")
    spinning = patrol.replace(
        robots=dataclasses.replace(patrol.robots, model="holonomic", max_turn_rate=0.05),
        mission=dataclasses.replace(patrol.mission, headings=(0.0, 0.0, 0.0)))
    problems = check_mission(spinning)
    assert any("needs a heading rate of up to 0.105 rad/s" in p and "robots.max_turn_rate = 0.05" in p
               for p in problems), problems


def test_a_run_too_large_to_record_says_how_much_memory_it_takes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 28: 100 robots and 100 obstacles over 10⁶ ticks needed about 18 GB, said by a MemoryError."""
    from clusterspace import preflight
    from clusterspace.channels import record_bytes

    mission = load_mission("escort")
    size = record_bytes(3, 0, mission.ticks())
    assert size == mission.ticks() * record_bytes(3, 0, 1)
    assert record_bytes(100, 100, 1_000_001) > 15 * 2**30           # the case of the issue
    assert not any("GiB of memory" in p for p in check_mission(mission))
    monkeypatch.setattr(preflight, "_LARGE_RECORD", size - 1)
    [warning] = [p for p in check_mission(mission) if "GiB of memory" in p]
    assert f"over {mission.ticks():,} ticks holds about {size / 2**30:.1f} GiB" in warning


@pytest.mark.parametrize(("rate", "latency", "warned"), [(10.0, 0.1, False), (2.5, 0.1, False),
                                                         (2.0, 0.1, True), (0.5, 0.0, True),
                                                         (20.0, 0.6, True)])
def test_a_tracker_too_slow_for_the_safety_filter_is_said(rate: float, latency: float, warned: bool) -> None:
    """Issue 28: at tracker.rate 0.1–0.5 Hz (inside the documented range) robots collided with no unsafe
    tick and the run "completed"; the filter checks its constraints at the ticks only."""
    mission = load_mission("move")
    mission = mission.replace(tracker=dataclasses.replace(mission.tracker, rate=rate, latency=latency))
    said = [p for p in check_mission(mission) if "cannot promise that bodies stay apart" in p]
    assert bool(said) == warned
    if warned:
        reach = 0.5 * (1 / rate + latency)
        assert f"a robot moves up to {reach:.3g} m" in said[0]
        assert ("lower tracker.latency" in said[0]) == (0.5 * latency >= 0.26)
    off = mission.replace(safety=dataclasses.replace(mission.safety, enabled=False))
    assert not [p for p in check_mission(off) if "safety filter" in p]


def test_a_shape_no_robot_poses_make_is_said() -> None:
    """Issue 28: a Newton-inverse cluster asked for a triangle of sides 1, 1, 5 ran with every tick ok."""
    user.register_cluster(tutorial()["sides"], replace=True)
    try:
        mission = load_mission("move").replace(cluster="triangle_sides")
        possible = mission.replace(mission=dataclasses.replace(mission.mission, shape=(3.0, 4.0, 5.0)))
        assert not [p for p in check_mission(possible) if "no shape of the mission" in p]
        impossible = mission.replace(mission=dataclasses.replace(mission.mission, shape=(1.0, 1.0, 5.0)))
        [said] = [p for p in check_mission(impossible) if "no shape of the mission" in p]
        assert "triangle_sides's inverse kinematics find none, e.g. for d12 = 1, d23 = 1, d31 = 5" in said
    finally:
        user.unregister_cluster("triangle_sides")
