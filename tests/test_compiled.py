"""The compiled engine against the plain one (the reference): same runs, same metrics, same commands.

The first test run on a machine compiles the kernels (about half a minute on two cores); numba caches
them beside the modules, so later runs load them in a fraction of a second.
"""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

pytest.importorskip("numba")

import clusterspace as cs
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.compiled import CompiledController
from clusterspace.controller import ClusterController
from clusterspace.missions import Obstacle, WaypointPath
from clusterspace.robots import RobotParams
from clusterspace.sensing import TrackerParams
from clusterspace.sim import episode_metrics, run_episodes, simulate

ARRAYS = ("robots", "cluster", "desired", "desired_velocity", "commands", "target_estimate", "condition")


def assert_same_metrics(actual: dict[str, Any], expected: dict[str, Any], rel: float = 1e-6) -> None:
    assert actual.keys() == expected.keys()
    for key, value in expected.items():
        got = actual[key]
        if isinstance(value, float):
            assert got == pytest.approx(value, rel=rel, abs=1e-12), key
        elif isinstance(value, dict):
            assert got.keys() == value.keys(), key
            for name in value:
                if isinstance(value[name], float):
                    assert got[name] == pytest.approx(value[name], rel=rel, abs=1e-12), (key, name)
                else:
                    assert got[name] == value[name], (key, name)
        elif isinstance(value, list):
            assert got == pytest.approx(value, rel=rel, abs=1e-12), key
        else:
            assert got == value, key


def assert_same_run(compiled: cs.SimResult, plain: cs.SimResult, atol: float = 1e-6) -> None:
    assert compiled.failure == plain.failure
    np.testing.assert_array_equal(compiled.t, plain.t)
    np.testing.assert_array_equal(compiled.status, plain.status)
    np.testing.assert_array_equal(compiled.stalled, plain.stalled)
    # Measurements are the truth plus the same noise draws: equal up to the (tiny) trajectory difference.
    np.testing.assert_allclose(compiled.measured_robots, plain.measured_robots, rtol=0, atol=atol)
    np.testing.assert_allclose(compiled.measured_target, plain.measured_target, rtol=0, atol=atol)
    np.testing.assert_allclose(compiled.measured_obstacles, plain.measured_obstacles, rtol=0, atol=atol)
    for name in ARRAYS:
        a, e = getattr(compiled, name), getattr(plain, name)
        finite = np.isfinite(e)
        np.testing.assert_array_equal(np.isfinite(a), finite, err_msg=name)
        np.testing.assert_allclose(a[finite], e[finite], rtol=1e-9, atol=atol, err_msg=name)
    assert_same_metrics(compiled.metrics, plain.metrics)


def both(mission: cs.Mission, seed: int | None = None, duration: float = 40.0
         ) -> tuple[cs.SimResult, cs.SimResult]:
    return (simulate(mission, seed, duration=duration, engine="compiled"),
            simulate(mission, seed, duration=duration, engine="plain"))


@pytest.mark.parametrize("name", ["escort", "patrol", "oriented_escort", "entrapment", "move", "obstacle",
                                  "obstacle_split", "escort_square"])
def test_builtin_missions_match_the_plain_engine(name: str) -> None:
    mission = cs.load_mission(name)
    # Long enough for each mission's event: the target sets off (30 s), the contraction starts (50 s),
    # the obstacle is passed (~30 s).
    duration = {"entrapment": 60.0, "oriented_escort": 45.0, "obstacle": 45.0,
                "obstacle_split": 45.0}.get(name, 35.0)
    assert_same_run(*both(mission, duration=duration))


@pytest.mark.parametrize("seed", [0, 7, 12345])
def test_several_seeds_in_one_batch_match_single_plain_runs(seed: int) -> None:
    mission = cs.load_mission("patrol")
    batch = run_episodes(mission, [seed, seed + 1, seed + 2], duration=20.0, engine="compiled")
    for k, result in enumerate(batch):
        assert result.mission.seed == seed + k
        assert_same_run(result, simulate(mission, seed + k, duration=20.0, engine="plain"))


def test_a_batch_equals_single_compiled_runs() -> None:
    mission = cs.load_mission("escort")
    seeds = list(range(6))
    batch = run_episodes(mission, seeds, duration=20.0, engine="compiled")
    for seed, result in zip(seeds, batch, strict=True):
        single = simulate(mission, seed, duration=20.0, engine="compiled")
        np.testing.assert_array_equal(result.robots, single.robots)
        np.testing.assert_array_equal(result.commands, single.commands)
        assert result.metrics == single.metrics


def test_episodes_differing_in_poses_obstacles_and_goals_match() -> None:
    base = cs.load_mission("obstacle")
    spec = base.mission
    others = [base.replace(initial_poses=tuple((x, y + dy, a) for x, y, a in base.initial_poses),
                           obstacles=(Obstacle(field=base.obstacles[0].field, position=(0.5, dy),
                                               velocity=(0.0, 0.02 * dy)),),
                           mission=type(spec)(type="move", shape=spec.shape, goal=(6.0, 1.0 + dy, 1.0),
                                              speed=spec.speed))
              for dy in (0.0, 0.4, -0.3)]
    compiled = run_episodes(others, [1, 2, 3], duration=30.0, engine="compiled")
    plain = run_episodes(others, [1, 2, 3], duration=30.0, engine="plain")
    for a, e in zip(compiled, plain, strict=True):
        assert_same_run(a, e)


def test_dropouts_match() -> None:
    mission = cs.load_mission("escort").replace(tracker=TrackerParams(dropout=0.2))
    compiled, plain = both(mission, duration=30.0)
    assert plain.metrics["status_ticks"]["held"] > 50
    assert_same_run(compiled, plain)


def test_stale_measurements_match() -> None:
    mission = cs.load_mission("escort").replace(tracker=TrackerParams(dropout=0.8, stale_timeout=0.3))
    compiled, plain = both(mission, duration=20.0)
    assert plain.metrics["status_ticks"]["stale"] > 10
    assert_same_run(compiled, plain)


def test_holonomic_robots_match() -> None:
    mission = cs.load_mission("escort").replace(robots=RobotParams(model="holonomic", max_speed=0.5,
                                                                   max_turn_rate=2.0))
    assert_same_run(*both(mission, duration=30.0))


def test_a_50_hz_loop_matches() -> None:
    mission = cs.load_mission("escort").replace(tracker=TrackerParams(rate=50.0))
    assert_same_run(*both(mission, duration=20.0))


def test_robot_robot_avoidance_matches() -> None:
    mission = cs.load_mission("move")
    spec = mission.mission
    tight = mission.replace(mission=type(spec)(type="move", shape=(1.0, 1.0, spec.shape[2]),
                                               goal=spec.goal, speed=spec.speed),
                            avoidance=AvoidanceParams(robots=ObstacleField(detection=1.2, avoidance=0.3)))
    compiled, plain = both(tight, duration=30.0)
    # The robots press against each other's fields at full turn rate: rounding grows a little faster.
    assert_same_run(compiled, plain, atol=1e-5)


def test_moving_obstacles_match() -> None:
    mission = cs.load_mission("obstacle")
    field = mission.obstacles[0].field
    moving = mission.replace(obstacles=(
        Obstacle(field=field, position=(2.0, -2.0), velocity=(-0.05, 0.06)),
        Obstacle(field=field, path=WaypointPath(((1.0, 4.0), (-1.0, -3.0)), speed=0.1, start_time=5.0),
                 position=(1.0, 4.0))))
    assert_same_run(*both(moving, duration=45.0))


def test_other_clusters_match() -> None:
    # The pair escorts the target; the leader-follower triangle moves (escorting, its leader would have
    # to sit on the target: its stall escape then turns on a knife edge that rounding decides).
    escort, move = cs.load_mission("escort"), cs.load_mission("move")
    pair = escort.replace(cluster="pair", initial_poses=escort.initial_poses[:2],
                          mission=type(escort.mission)(type="escort", shape=(2.0,)))
    leader = move.replace(cluster="triangle_leader")
    for mission in (pair, leader):
        assert_same_run(*both(mission, duration=25.0))


def assert_identical_metrics(actual: dict[str, Any], expected: dict[str, Any]) -> None:
    """Same keys in the same order (the CSV columns), same types, values to rounding."""
    assert list(actual) == list(expected)
    for key, value in expected.items():
        assert type(actual[key]) is type(value), key
    assert_same_metrics(actual, expected, rel=1e-9)


LOOP_METRICS_CASES = {
    "escort": (cs.load_mission("escort"), 60.0),        # tracking after the 40 s transient
    "patrol": (cs.load_mission("patrol"), 60.0),
    "entrapment": (cs.load_mission("entrapment"), 70.0),
    "move": (cs.load_mission("move"), 40.0),            # no target: final position error
    "obstacle": (cs.load_mission("obstacle"), 45.0),    # clearances, deformation and recovery
    "obstacle_split": (cs.load_mission("obstacle_split"), 45.0),
    "escort_square": (cs.load_mission("escort_square"), 60.0),
    "dropouts": (cs.load_mission("escort").replace(tracker=TrackerParams(dropout=0.2)), 50.0),
    "stale": (cs.load_mission("escort").replace(tracker=TrackerParams(dropout=0.8, stale_timeout=0.3)), 20.0),
    "never_settles": (cs.load_mission("move"), 4.0),
    "settles_at_the_end": (cs.load_mission("move"), 12.0),
}


@pytest.mark.parametrize("case", sorted(LOOP_METRICS_CASES))
def test_metrics_accumulated_in_the_loop_equal_those_of_the_recorded_run(case: str) -> None:
    """episode_metrics (no per-tick arrays: the kernel accumulates) gives compute_metrics of the run."""
    mission, duration = LOOP_METRICS_CASES[case]
    seeds = [1, 2]
    recorded = run_episodes(mission, seeds, duration=duration, engine="compiled")
    accumulated = episode_metrics(mission, seeds, duration=duration, engine="compiled")
    for result, metrics in zip(recorded, accumulated, strict=True):
        assert_identical_metrics(metrics, result.metrics)
    first = recorded[0].metrics
    if case == "never_settles":
        assert first["settling_time"] is None
        assert first["deformed_time"] is None
    if case == "settles_at_the_end":  # inside for less than settling_hold when the run ends
        assert first["settling_time"] is not None
        assert first["duration"] - first["settling_time"] < mission.metrics.settling_hold
    if case == "obstacle":
        assert first["deformed_time"] > 0
        assert first["obstacle_clearance"][0] > 0
    if case == "stale":
        assert first["status_ticks"]["stale"] > 10


def test_the_plain_engine_gives_the_same_metrics_without_trajectories() -> None:
    mission = cs.load_mission("obstacle")
    plain = episode_metrics(mission, [3], duration=30.0, engine="plain")[0]
    assert_same_metrics(episode_metrics(mission, [3], duration=30.0, engine="compiled")[0], plain)


def test_metrics_without_trajectories_keep_no_per_tick_arrays() -> None:
    from clusterspace.compiled import run_compiled

    mission = cs.load_mission("escort")
    poses = np.array([mission.initial_poses] * 2, dtype=np.float64)
    run = run_compiled(mission, [mission] * 2, [1, 2], ticks=301, substeps=10, initial_poses=poses,
                       obstacle_start=np.zeros((2, 0, 2)), obstacle_velocity=np.zeros((2, 0, 2)),
                       goals=None, record=False)
    assert all(getattr(run.record, name).shape[1] == 0 for name in run.record._fields)
    assert run.metrics is not None
    assert [m["ticks"] for m in run.metrics] == [301, 301]


def test_auto_falls_back_to_plain_for_polygon_and_compiled_refuses_it() -> None:
    mission = cs.load_mission("patrol_hexagon")
    auto = simulate(mission, duration=3.0)
    plain = simulate(mission, duration=3.0, engine="plain")
    np.testing.assert_array_equal(auto.robots, plain.robots)
    with pytest.raises(ValueError, match="'polygon' cluster"):
        simulate(mission, duration=3.0, engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate(mission, duration=3.0, engine="fast")  # type: ignore[arg-type]


def test_auto_runs_compiled_for_a_supported_mission() -> None:
    mission = cs.load_mission("escort")
    auto = simulate(mission, duration=5.0)
    compiled = simulate(mission, duration=5.0, engine="compiled")
    np.testing.assert_array_equal(auto.robots, compiled.robots)


@pytest.mark.parametrize("name", ["escort", "obstacle"])
def test_the_compiled_controller_matches_the_plain_one_over_a_run(name: str) -> None:
    mission = cs.load_mission(name).replace(tracker=TrackerParams(dropout=0.1))
    run = simulate(mission, duration=40.0, engine="plain")
    n = mission.definition().n_robots
    plain = ClusterController(mission, 1)
    compiled = CompiledController(mission)
    for k, t in enumerate(run.t):
        robots = run.measured_robots[k].reshape(n, 3)
        target = run.measured_target[k] if mission.target is not None else None
        obstacles = run.measured_obstacles[k] if mission.obstacles else None
        expected = plain.step(float(t), robots[None], None if target is None else target[None],
                              None if obstacles is None else obstacles[None])
        body = compiled.step(float(t), robots, target, obstacles)
        np.testing.assert_allclose(body, expected.body[0], rtol=0, atol=1e-9, err_msg=f"tick {k}")
        assert compiled.status == expected.status[0]
        np.testing.assert_allclose(compiled.desired, expected.desired[0], rtol=0, atol=1e-9)
        assert math.isclose(compiled.condition, expected.condition[0], rel_tol=1e-9)


def test_the_compiled_controller_checks_its_inputs() -> None:
    controller = CompiledController(cs.load_mission("escort"))
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        controller.step(0.0, np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="has a target"):
        controller.step(0.0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="does not support"):
        CompiledController(cs.load_mission("patrol_hexagon"))


def test_importing_clusterspace_does_not_import_numba() -> None:
    code = ("import sys, clusterspace as cs; cs.simulate(cs.load_mission('escort'), duration=1.0, "
            "engine='plain'); print('numba' in sys.modules, 'clusterspace.compiled' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.split() == ["False", "False"]
