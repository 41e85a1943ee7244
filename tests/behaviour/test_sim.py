"""Behavioural tests of whole missions on fixed seeds: the paper's figures, every mission type, safety,
saturation, dropouts, latency and failure handling."""

from __future__ import annotations

import math

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.io.missions import load_mission
from clusterspace.robots import RobotParams
from clusterspace.sensing import TrackerParams
from clusterspace.sensing.tracker import NOISE_BLOCK
from clusterspace.sim import run_episodes, simulate
from clusterspace.status import STATUS_NAMES

TRI = cs.cluster("triangle")


@pytest.fixture(scope="module")
def escort() -> cs.SimResult:
    return simulate(load_mission("escort"))


@pytest.fixture(scope="module")
def patrol() -> cs.SimResult:
    return simulate(load_mission("patrol"))


def test_escort_meets_the_papers_tracking_figures(escort: cs.SimResult) -> None:
    m = escort.metrics
    # Paper Sec. IV-B: escort RMS tracking error x 0.027 m, y 0.063 m after the transient.
    assert m["tracking_rmse_x"] <= 0.027
    assert m["tracking_rmse_y"] <= 0.063
    assert m["failure"] is None


def test_patrol_meets_the_papers_tracking_figures(patrol: cs.SimResult) -> None:
    m = patrol.metrics
    # Paper Sec. IV-B: patrol RMS tracking error x 0.023 m, y 0.013 m.
    assert m["tracking_rmse_x"] <= 0.023
    assert m["tracking_rmse_y"] <= 0.013


@pytest.mark.parametrize("name", ["escort", "patrol"])
def test_no_robot_enters_the_target_avoidance_radius(name: str, escort: cs.SimResult,
                                                     patrol: cs.SimResult) -> None:
    res = escort if name == "escort" else patrol
    r = res.mission.avoidance.target.avoidance  # type: ignore[union-attr]
    distance = np.hypot(*(res.poses[..., :2] - res.target[:, None, :]).transpose(2, 0, 1))
    assert distance.min() > r
    assert res.metrics["min_target_distance"] == pytest.approx(distance.min())


def test_escort_keeps_the_commanded_shape_and_orientation(escort: cs.SimResult) -> None:
    after = escort.t >= 40
    C = escort.cluster[after]
    assert np.abs(C[:, 6:8] - 2.0).max() < 0.15
    assert np.abs(cs.wrap(C[:, 8] - math.pi / 3)).max() < 0.1
    assert np.abs(cs.wrap(C[:, 2])).max() < 0.1
    assert escort.metrics["settling_time"] < 40


def test_patrol_theta_c_advances_at_omega(patrol: cs.SimResult) -> None:
    omega = patrol.mission.mission.rate
    after = patrol.t >= 40
    theta = np.unwrap(patrol.cluster[after, 2])
    slope = np.polyfit(patrol.t[after], theta, 1)[0]
    assert slope == pytest.approx(omega, rel=0.01)
    assert omega == pytest.approx(math.radians(6))


def test_oriented_escort_leads_with_robot_1() -> None:
    res = simulate(load_mission("oriented_escort"))
    assert res.mission.target is not None
    _, velocity = res.mission.target.state(res.t)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    # Straight segments, well after the start and each corner.
    steady = ((res.t > 60) & (res.t < 145)) | ((res.t > 175) & (res.t < 245))
    assert np.all(speed[steady] > 0)
    ahead = res.poses[steady, 0, :2] - res.target[steady]
    along = np.sum(ahead * velocity[steady], axis=1) / speed[steady]
    # Robot 1 sits 2/sqrt(3) m from the centroid: it must be ahead along the velocity by nearly that.
    assert along.min() > 0.9
    assert res.metrics["min_target_distance"] > 0.4


def test_entrapment_contracts_from_shape_to_final_shape() -> None:
    res = simulate(load_mission("entrapment"))
    p = res.cluster[:, TRI.index("p")]
    assert abs(np.mean(p[(res.t > 40) & (res.t < 50)]) - 4.0) < 0.1
    assert abs(np.mean(p[res.t > 120]) - 2.0) < 0.05
    mid = np.argmin(np.abs(res.t - 80.0))  # halfway through the contraction: p_d = 3
    assert res.desired[mid, TRI.index("p")] == pytest.approx(3.0, abs=1e-9)
    assert abs(p[mid] - 3.0) < 0.15
    assert res.metrics["min_target_distance"] > 0.4


def test_move_reaches_its_goal_pose() -> None:
    mission = load_mission("move")
    res = simulate(mission)
    goal = mission.mission.goal
    assert goal is not None
    final = res.cluster[-1]
    assert math.hypot(final[0] - goal[0], final[1] - goal[1]) < 0.1
    assert abs(cs.wrap(final[2] - goal[2])) < 0.1
    assert res.metrics["final_position_error"] < 0.1


def test_any_start_pose_never_passes_a_robot_through_the_target() -> None:
    mission = load_mission("escort")
    rng = np.random.default_rng(2024)
    for _ in range(8):
        poses = tuple((float(x), float(y), float(a)) for x, y, a in
                      zip(rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3), strict=True))
        res = simulate(mission.replace(initial_poses=poses), duration=50)
        assert res.failure is None
        assert res.metrics["min_target_distance"] > 0.4, poses
        assert res.metrics["settling_time"] is not None
        assert res.metrics["settling_time"] < 45


def test_robot_between_others_at_the_centroid_is_handled() -> None:
    # Robot 1 on the segment between robots 2 and 3: κ ≈ 0, θc undefined, J near singular.
    mission = load_mission("escort").replace(initial_poses=((0.0, -3.0, 0.0), (-1.0, -3.0, 0.0),
                                                            (1.0, -3.0, 0.0)))
    res = simulate(mission, duration=50)
    assert np.all(np.isfinite(res.commands))
    assert res.metrics["status_ticks"]["near_singular"] > 0
    assert res.metrics["settling_time"] is not None
    assert res.metrics["min_target_distance"] > 0.4


def test_saturation_scales_the_cluster_command_and_keeps_the_shape() -> None:
    # Step the goal 10 m away with slow robots: the command saturates for most of the way.
    mission = load_mission("move")
    spec = mission.mission
    fast = mission.replace(mission=type(spec)(type="move", shape=spec.shape, goal=(4.0, 0.0, 0.0)),
                           robots=RobotParams(max_speed=0.25, max_turn_rate=2.0), duration=80)
    res = simulate(fast)
    speed = np.abs(res.commands[..., 0])
    moving = (res.t > 5) & (res.t < 30)
    assert speed[moving].max() == pytest.approx(0.25, abs=1e-9)   # at the limit ...
    assert speed[moving].max() <= 0.25 + 1e-12                     # ... never beyond
    shape = res.cluster[moving][:, 6:9] - np.array(spec.shape)
    assert np.abs(shape[:, :2]).max() < 0.1                        # p, q held while saturated
    assert np.abs(cs.wrap(shape[:, 2])).max() < 0.1


def test_dropouts_hold_the_last_measurement_and_never_produce_nan() -> None:
    mission = load_mission("escort")
    lossy = mission.replace(tracker=TrackerParams(rate=10, position_noise=0.05, heading_noise=0.02,
                                                  latency=0.1, dropout=0.3))
    res = simulate(lossy, duration=120)
    assert np.all(np.isfinite(res.commands))
    assert res.metrics["status_ticks"]["held"] > 100
    assert np.isnan(res.measured_robots).any()
    assert res.metrics["tracking_rmse"] < 0.05
    assert res.metrics["min_target_distance"] > 0.4


def test_stale_measurements_stop_the_robots() -> None:
    mission = load_mission("escort")
    blind = mission.replace(tracker=TrackerParams(rate=10, position_noise=0.05, heading_noise=0.02,
                                                  latency=0.1, dropout=0.8, stale_timeout=0.3))
    res = simulate(blind, duration=60)
    stale = res.status == STATUS_NAMES.index("stale")
    assert stale.sum() > 10
    assert np.all(res.commands[stale] == 0.0)
    assert np.all(np.isfinite(res.commands))


def test_large_latency_stays_stable_and_safe() -> None:
    mission = load_mission("escort")
    late = mission.replace(tracker=TrackerParams(rate=10, position_noise=0.05, heading_noise=0.02,
                                                 latency=0.5))
    res = simulate(late, duration=150)
    assert res.metrics["tracking_rmse"] < 0.1
    assert res.metrics["min_target_distance"] > 0.4


def test_holonomic_robots_also_regulate_their_relative_yaws() -> None:
    mission = load_mission("escort").replace(robots=RobotParams(model="holonomic", max_speed=0.5,
                                                                max_turn_rate=2.0))
    res = simulate(mission, duration=120)
    assert res.metrics["tracking_rmse"] < 0.05
    after = res.t > 40
    assert np.abs(cs.wrap(res.cluster[after, 3:6])).max() < 0.1   # φi -> 0 (default headings)
    assert np.any(res.commands[..., 1] != 0.0)                      # lateral motion is used


def test_same_seed_same_run_and_another_seed_differs() -> None:
    mission = load_mission("escort")
    a = simulate(mission, duration=20)
    b = simulate(mission, duration=20)
    c = simulate(mission, seed=mission.seed + 1, duration=20)
    np.testing.assert_array_equal(a.robots, b.robots)
    assert not np.array_equal(a.robots, c.robots)
    assert c.mission.seed == mission.seed + 1


def test_batched_episodes_equal_single_runs() -> None:
    mission = load_mission("patrol")
    batch = run_episodes(mission, [3, 4, 5], duration=30)
    single = simulate(mission, seed=4, duration=30)
    np.testing.assert_allclose(batch[1].robots, single.robots, rtol=0, atol=1e-12)
    assert batch[1].metrics.keys() == single.metrics.keys()
    for key, value in single.metrics.items():
        if isinstance(value, float):
            assert batch[1].metrics[key] == pytest.approx(value, rel=1e-9), key
        else:
            assert batch[1].metrics[key] == value, key


def test_a_run_interrupted_part_way_keeps_what_it_has() -> None:
    def interrupt(done: int, total: int) -> None:
        if done >= NOISE_BLOCK:
            raise KeyboardInterrupt

    res = simulate(load_mission("escort"), progress=interrupt)
    assert res.failure == f"interrupted (SIGINT) at t = {NOISE_BLOCK * 0.1:.2f} s"
    assert res.ended == "interrupted"
    assert len(res.t) == NOISE_BLOCK
    assert res.metrics["failure"] == res.failure
    assert res.metrics["ticks"] == NOISE_BLOCK
    assert res.metrics["min_target_distance"] is not None
