"""The controller leaves ``singular`` and ``near_singular`` by itself once valid measurements return
(issue 16): the estimators drop outliers, re-acquire a body whose measurements were all dropped for the
stale timeout, and restart from a state that is not finite; a restarted estimate restarts the PID."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from clusterspace.control import ControlParams, Gains
from clusterspace.control.controller import ClusterController
from clusterspace.io.missions import load_mission
from clusterspace.missions import Mission
from clusterspace.sensing.filters import FUSE, REJECT, RESTART, filter_gate, plausible, target_model
from clusterspace.status import STATUS_NAMES

ESCORT = load_mission("escort")
DT = ESCORT.tracker.period
STALE_TICKS = math.ceil(ESCORT.tracker.stale_timeout / DT)


def run(mission: Mission, ticks: int, robots: object = None, target: object = None,
        obstacles: object = None) -> tuple[list[str], ClusterController]:
    """Step a controller at rest at the mission's initial poses; ``robots(k, poses)`` etc. change what is
    measured at tick k. Returns the status names and the controller."""
    c = ClusterController(mission)
    poses = np.array(mission.initial_poses, dtype=float)
    goal = np.array(mission.target.waypoints[0]) if mission.target is not None else None
    places = np.array([o.position for o in mission.obstacles]).reshape(-1, 2)
    statuses = []
    for k in range(ticks):
        p = robots(k, poses.copy()) if robots else poses
        g = target(k, goal.copy()) if target and goal is not None else goal
        o = obstacles(k, places.copy()) if obstacles else (places if mission.obstacles else None)
        with np.errstate(all="ignore"):   # interpreted, numpy warns on the absurd values themselves
            c.step(k * DT, p, g, o)
        statuses.append(STATUS_NAMES[c.status])
    return statuses, c


def runs(statuses: list[str]) -> list[tuple[str, int]]:
    return [(s, len(list(g))) for s, g in itertools.groupby(statuses)]


@pytest.mark.parametrize("absurd", [1e300, 1e150, 1e6])
def test_an_absurd_pose_for_three_ticks_is_held_not_singular(absurd: float) -> None:
    def robots(k: int, p: np.ndarray) -> np.ndarray:
        if 50 <= k < 53:
            p[0, 0] = absurd
        return p

    statuses, c = run(ESCORT, 80, robots)
    _, clean = run(ESCORT, 80)
    assert statuses[50:53] == ["held"] * 3        # dropped as outliers: the observer predicts through them
    assert set(statuses[53:]) == {"ok"}
    np.testing.assert_allclose(c.cluster, clean.cluster, atol=0.05)   # the formation, not 1e300


def test_an_absurd_first_pose_is_re_acquired_once_valid_poses_have_come_for_the_stale_timeout() -> None:
    def robots(k: int, p: np.ndarray) -> np.ndarray:
        if k < 3:
            p[0, 0] = 1e300
        return p

    statuses, c = run(ESCORT, 40, robots)
    assert statuses[0] == "singular"              # the only estimate there is, at first
    recovered = statuses.index("ok")
    assert recovered <= 3 + STALE_TICKS + 2, runs(statuses)   # within the stale timeout of valid data
    assert set(statuses[recovered:]) == {"ok"}
    assert np.isfinite(c.cluster).all()


def test_a_robot_that_really_moved_is_re_acquired_after_the_stale_timeout() -> None:
    def robots(k: int, p: np.ndarray) -> np.ndarray:
        if k >= 60:
            p[1, 0] += 5.0                        # relocalised 5 m away, for good
        return p

    statuses, c = run(ESCORT, 90, robots)
    commanded = c.velocity.copy()   # the world velocities behind the last commands
    held = runs(statuses[60:])
    assert held[0][0] == "held"
    assert held[0][1] <= STALE_TICKS
    # In control again: robot 2, relocalised 1 m from robot 3 and (in this open-loop test) never moving,
    # is held by it for the safety filter and the stall detector (status `stalled`), which is all that is
    # left: the controller commands the robots again.
    assert set(statuses[-15:]) <= {"ok", "stalled"}
    assert np.all(np.isfinite(commanded))
    assert np.abs(commanded).max() > 0.01


@pytest.mark.parametrize("off", [1.7, 1.95, 2.1])
def test_a_wrong_first_pose_near_the_truth_is_re_acquired_not_corrected_by_fractions(off: float) -> None:
    """A first pose of robot 3 ``off`` m from the truth (found by the fuzzer): valid poses are outliers at
    first, then plausible over the time since; taken as a fraction of the innovation they would leave the
    estimate where the bad pose was, and the next ones outliers again (held on and off for seconds)."""
    def robots(k: int, p: np.ndarray) -> np.ndarray:
        if k == 0:
            p[2, :2] += off * np.array([-math.sqrt(0.5), math.sqrt(0.5)])
        return p

    statuses, c = run(ESCORT, 30, robots)
    assert set(statuses[1 + STALE_TICKS + 1:]) == {"ok"}, runs(statuses)   # within the stale timeout
    _, clean = run(ESCORT, 30)
    np.testing.assert_allclose(c.cluster, clean.cluster, atol=0.05)   # where the robots are, not the bad pose


@pytest.mark.parametrize("absurd", [1e300, 1e6, 50.0])
def test_an_absurd_target_measurement_is_dropped(absurd: float) -> None:
    def target(k: int, g: np.ndarray) -> np.ndarray:
        if 50 <= k < 53:
            g[0] = absurd
        return g

    statuses, c = run(ESCORT, 70, target=target)
    assert statuses[50:53] == ["held"] * 3
    assert set(statuses[53:]) == {"ok"}
    assert np.abs(c.target_estimate[:2] - ESCORT.target.waypoints[0]).max() < 0.1   # not driven away


def test_an_absurd_obstacle_measurement_is_dropped() -> None:
    mission = load_mission("obstacle")

    def obstacles(k: int, o: np.ndarray) -> np.ndarray:
        if 20 <= k < 23:
            o[0] = (1e300, -1e300)
        return o

    _, c = run(mission, 40, obstacles=obstacles)
    _, clean = run(mission, 40)
    np.testing.assert_allclose(c.velocity, clean.velocity, atol=1e-12)   # as if never measured so


def test_a_restarted_estimate_restarts_the_pid() -> None:
    gains = ControlParams(position=Gains(kp=0.8, ki=0.05, kd=1.0))
    mission = ESCORT.replace(control=gains)

    def robots(k: int, p: np.ndarray) -> np.ndarray:
        if k < 2:
            p[0, 0] = 1e6                          # the first poses of robot 1 are absurd: a huge error
        return p

    _, c = run(mission, 3 + STALE_TICKS + 3, robots)
    state = c._state
    assert np.isfinite(state.integral).all()
    assert np.abs(state.derivative).max() < 10.0   # not the derivative of a 1e6 m error


def test_plausible_is_the_one_law_of_a_jump() -> None:
    assert plausible(0.5, 0.0, 1.0, 0.5, 0.0)
    assert not plausible(0.6, 0.0, 1.0, 0.5, 0.0)
    assert plausible(0.5 + 6 * math.sqrt(2) * 0.05, 0.0, 1.0, 0.5, 0.05)   # 6 σ√2 of noise on top
    for bad in (math.nan, math.inf, 1e300):
        assert not plausible(bad, 0.0, 1.0, 0.5, 0.05)
    assert plausible(1e300, 0.0, math.inf, 0.5, 0.0)    # no gate: any finite jump


def test_filter_gate_fuses_rejects_and_restarts() -> None:
    model = target_model(1e-6, 0.05, 0.5, 1.0, 0.2, 2.0, 0.1, gate_speed=10.0, stale=0.5)
    x, P = np.zeros(4), np.eye(4) * 0.01
    assert filter_gate(x, P, False, 1e6, 0.0, math.inf, 0.1, model) == FUSE       # starts the filter
    assert filter_gate(x, P, True, 0.5, 0.0, 0.0, 0.1, model) == FUSE
    assert filter_gate(x, P, True, 100.0, 0.0, 0.0, 0.1, model) == REJECT
    assert filter_gate(x, P, True, 100.0, 0.0, 0.6, 0.1, model) == RESTART         # stale: it moved
    x[2] = math.nan
    assert filter_gate(x, P, True, 0.0, 0.0, 0.0, 0.1, model) == RESTART           # not finite


def test_nothing_changes_for_measurements_that_pass_the_gates() -> None:
    """The measurements of a noisy run with dropouts give the same commands with the gates as without."""
    import dataclasses

    from clusterspace.sim import simulate

    mission = ESCORT.replace(duration=30.0, tracker=dataclasses.replace(ESCORT.tracker, dropout=0.2),
                             metrics=dataclasses.replace(ESCORT.metrics, transient=0.0))
    result = simulate(mission)
    gated, open_ = ClusterController(mission), ClusterController(mission)
    m = open_._model
    open_._model = m._replace(observer=m.observer._replace(gate_speed=math.inf),
                              target=m.target._replace(gate_speed=math.inf))
    n = len(mission.initial_poses)
    for k, t in enumerate(result.t):
        poses = result.measured_robots[k].reshape(n, 3)
        a = gated.step(t, poses, result.measured_target[k])
        b = open_.step(t, poses, result.measured_target[k])
        np.testing.assert_array_equal(a, b)
    assert "held" in {STATUS_NAMES[int(s)] for s in result.status}       # the dropouts were there
