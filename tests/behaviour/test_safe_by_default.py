"""Safe by default: hard cases built to break the safety filter, and a randomized study (the batch engine)
in which no robot enters an avoidance region."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from clusterspace.avoidance import ObstacleField
from clusterspace.io.missions import load_mission
from clusterspace.missions import Mission, Obstacle, WaypointPath
from clusterspace.sim import simulate
from clusterspace.studies.safety import GROUPS, run_study, summarise, without_filter

FIELD = ObstacleField(detection=1.5, avoidance=0.5)


def safe(metrics: dict[str, Any]) -> None:
    """No region entered, no two bodies overlapping, every figure finite."""
    assert not metrics["entered_avoidance_region"], metrics["obstacle_clearance"]
    assert metrics["min_body_gap"] >= 0.0, metrics["min_body_gap"]
    assert metrics["failure"] is None


def obstacle_move(*obstacles: Obstacle, **changes: object) -> Mission:
    return load_mission("obstacle").replace(obstacles=obstacles, **changes)


def test_an_obstacle_driving_straight_at_a_robot() -> None:
    # The built-in move; an obstacle comes head-on at robot 1 along its lane at 0.15 m/s.
    m = obstacle_move(Obstacle(FIELD, position=(4.0, 1.35), velocity=(-0.15, 0.0)))
    metrics = simulate(m).metrics
    safe(metrics)
    assert metrics["obstacle_clearance"][0] < 1.0        # it did come close


def test_robots_2_and_3_swapping_places() -> None:
    # The move starts with robots 2 and 3 on each other's side (β = -60° for a +60° shape): they cross.
    base = load_mission("move")
    one, two, three = base.initial_poses
    metrics = simulate(base.replace(initial_poses=(one, three, two))).metrics
    safe(metrics)
    assert metrics["final_position_error"] < 0.2


def test_the_target_turning_into_a_robot() -> None:
    # The escort's target turns 90° toward robot 1's side as the formation follows it.
    base = load_mission("escort")
    target = WaypointPath(((0.0, 0.0), (4.0, 0.0), (4.0, 8.0)), speed=0.15, start_time=30.0)
    metrics = simulate(base.replace(target=target, duration=140.0)).metrics
    safe(metrics)


def test_two_obstacles_closing_a_gap() -> None:
    # Two obstacles close the corridor the move drives through, from either side.
    m = obstacle_move(Obstacle(FIELD, position=(0.0, 4.5), velocity=(0.0, -0.08)),
                      Obstacle(FIELD, position=(0.0, -1.8), velocity=(0.0, 0.08)))
    safe(simulate(m).metrics)


def test_an_obstacle_parked_on_the_targets_path() -> None:
    base = load_mission("escort")
    m = base.replace(obstacles=(Obstacle(FIELD, position=(8.0, 0.0)),), duration=200.0)
    metrics = simulate(m).metrics
    safe(metrics)


def test_a_robot_stalled_beside_the_target_turns_away_from_it_and_is_not_run_over() -> None:
    # The escort with a noisy, late tracker (0.1 m, 0.4 s; seed 170 of docs/batch.md's study): robot 3 is
    # held below the target's path facing away from its place. Turning the shorter way would swing the
    # point ahead of its axle toward the target, which the filter forbids: it stood there while the target
    # passed over it, 0.47 m away. Turning the other way it drives off, and stays beyond the filter's
    # contact distance (r + offset + margin = 0.6 m) of the target.
    base = load_mission("escort")
    m = base.replace(tracker=dataclasses.replace(base.tracker, position_noise=0.1, latency=0.4),
                     duration=260.0, seed=170)
    metrics = simulate(m).metrics
    safe(metrics)
    assert metrics["min_target_distance"] > 0.6
    assert metrics["longest_stall"] < 10.0


def test_the_formation_reshapes_to_pass_an_obstacle_where_a_place_will_be() -> None:
    # An obstacle 0.9 m beside the escort's path, where robot 3's place passes: the formation turns and
    # widens so that the obstacle goes through its middle, and the escort is kept; with the field alone
    # robot 3 is held beside the obstacle and the tracking is worse.
    base = load_mission("escort").replace(obstacles=(Obstacle(FIELD, position=(6.0, -0.9)),), duration=200.0)
    on = simulate(base).metrics
    off = simulate(base.replace(reshape=dataclasses.replace(base.reshape, enabled=False))).metrics
    safe(on)
    assert on["reshaped_time"] > 10.0
    assert off["reshaped_time"] == 0.0
    assert on["tracking_rmse"] < 0.1 < off["tracking_rmse"]
    assert on["stalled_time"] < off["stalled_time"]


def test_the_metrics_say_how_often_and_how_much_the_filter_changed_the_commands() -> None:
    """The obstacle head-on at robot 1: the filter changes commands on some ticks, by at most what the
    robots' limits allow in a tick; with the filter off it changes none; replayed from the log (the
    per-tick change recorded), the same figures."""
    from clusterspace.metrics import compute_metrics

    m = obstacle_move(Obstacle(FIELD, position=(4.0, 1.35), velocity=(-0.15, 0.0)), duration=60.0)
    on = simulate(m)
    metrics = on.metrics
    changed = on.safety_change > 0.0
    assert metrics["safety_filtered_ticks"] == int(changed.sum()) > 0
    assert metrics["safety_max_change"] == pytest.approx(float(on.safety_change.max()))
    assert metrics["safety_mean_change"] == pytest.approx(float(on.safety_change[changed].mean()))
    assert 0.0 < metrics["safety_mean_change"] <= metrics["safety_max_change"]
    limits = m.robots.limits()
    steered = math.hypot(limits.max_speed, m.safety.offset * limits.max_turn_rate)   # the fastest it moves
    assert metrics["safety_max_change"] <= 2.0 * steered
    replayed = compute_metrics(on)
    assert {k: replayed[k] for k in metrics if k.startswith("safety_")} == \
        {k: metrics[k] for k in metrics if k.startswith("safety_")}
    off = simulate(m.replace(safety=dataclasses.replace(m.safety, enabled=False)))
    assert off.metrics["safety_filtered_ticks"] == 0
    assert off.metrics["safety_mean_change"] is None
    assert off.metrics["safety_max_change"] is None
    assert not off.safety_change.any()


def test_far_from_everything_the_formation_is_not_reshaped() -> None:
    metrics = simulate(load_mission("escort")).metrics
    assert metrics["reshaped_time"] == 0.0


def test_a_randomized_study_enters_no_region_and_overlaps_no_bodies() -> None:
    study = run_study(1000, seed=2)
    rows = summarise(study)
    assert rows["all"]["episodes"] == 1000
    assert {g[0] for g in GROUPS} <= set(rows)
    assert rows["all"]["region_entries"] == 0
    assert rows["all"]["body_overlaps"] == 0
    assert rows["all"]["min_body_gap"] >= 0.0
    # The study does exercise the filter: robots come close and some episodes stall.
    assert rows["all"]["min_clearance"] < 0.3
    assert rows["all"]["stalled_episodes"] > 0


def test_without_the_filter_the_same_study_hits_things() -> None:
    # The figures above are the filter's: switched off, the field and the reshaping alone let bodies overlap.
    rows = summarise(run_study(200, seed=2, change=without_filter))
    assert rows["all"]["body_overlaps"] > 0
    assert rows["all"]["min_body_gap"] < -0.1


@pytest.mark.parametrize("name", ["escort", "patrol", "oriented_escort", "entrapment", "patrol_hexagon"])
def test_far_from_everything_the_filter_changes_nothing(name: str) -> None:
    m = load_mission(name)
    on = simulate(m, duration=80.0).metrics
    off = simulate(without_filter(m), duration=80.0).metrics
    assert on["position_rmse"] == pytest.approx(off["position_rmse"], rel=0.05)
