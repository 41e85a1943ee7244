"""The controller tick (control/step.py) and ClusterController on small hand-made situations: the status
codes and what the robots are told to do in each, the PID's pauses and freezes, the safety filter in the
tick, the formation-preserving scale, and the stall detector."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

import clusterspace as cs
from clusterspace._jit import threads
from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.control import ControlParams, Gains
from clusterspace.control import step as control
from clusterspace.control.pid import formation_scale
from clusterspace.missions import Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.robots import Limits, RobotParams, heading_loop, limit_speed
from clusterspace.safety import FILTERED, NOMINAL, SafetyParams
from clusterspace.sensing import TrackerParams
from clusterspace.status import HELD, NEAR_SINGULAR, OK, SINGULAR, STALE, STALLED, STATUS_NAMES, UNSAFE
from helpers import assert_close

Array = NDArray[np.float64]
SHAPE = (2.0, 2.0, math.pi / 3)
#: An equilateral triangle of side ~2.08 about the origin, robot 1 due +y (θc = 0), all facing +x.
POSES = ((0.0, 1.2, 0.0), (-1.04, -0.6, 0.0), (1.04, -0.6, 0.0))
DT = 0.1
#: Exact measurements, no latency, and an observer whose estimate is the latest measurement.
EXACT = TrackerParams(position_noise=0.0, heading_noise=0.0, latency=0.0)
DIRECT = ControlParams(estimator_time_constant=0.0)
NO_TARGET = np.full(2, np.nan)


def mission(spec: MissionSpec | None = None, **kwargs: object) -> Mission:
    """A triangle mission (by default a move to a goal 5 m away along +x, no speed: a step)."""
    values: dict[str, object] = {
        "name": "stages", "initial_poses": POSES, "duration": 10.0, "tracker": EXACT, "control": DIRECT,
        "robots": RobotParams(max_speed=0.5, max_turn_rate=2.0),
        "mission": spec or MissionSpec("move", SHAPE, goal=(5.0, 0.0, 0.0))}
    values.update(kwargs)
    return Mission(**values)  # type: ignore[arg-type]


def escort(**kwargs: object) -> Mission:
    """An escort of a target standing at the origin, without a target field."""
    kwargs.setdefault("avoidance", AvoidanceParams(target=None))
    return mission(MissionSpec("escort", SHAPE), target=WaypointPath(((0.0, 0.0),)), **kwargs)


class Tick:
    """One episode of the controller of ``m``: the Model, State and Tick of :func:`control.build`, stepped
    with :func:`control.step_one` (what ClusterController calls)."""

    def __init__(self, m: Mission, limits: Limits | None = None) -> None:
        self.mission, self.definition = m, m.definition()
        self.model, self.state, self.io = control.build(m, self.definition, 1,
                                                        np.array(m.initial_poses, dtype=np.float64)[None])
        if limits is not None:   # beyond what a mission may ask (RobotParams' ranges), to isolate a stage
            self.model = self.model._replace(limits=limits)
        self.k = len(m.obstacles)
        self.t = 0.0

    def __call__(self, robots: ArrayLike = POSES, target: ArrayLike = (0.0, 0.0),
                 obstacles: ArrayLike | None = None) -> int:
        """Step with the measured ``robots (n, 3)``, ``target (2,)`` and ``obstacles (k, 2)``; returns the
        status."""
        measured = np.array(robots, dtype=np.float64)
        target_xy = np.array(target, dtype=np.float64) if self.model.has_target else NO_TARGET
        obstacle_xy = np.array(obstacles if obstacles is not None else np.zeros((self.k, 2)),
                               dtype=np.float64).reshape(self.k, 2)
        # Interpreted (CLUSTERSPACE_JIT=0) the kernels' arithmetic is numpy scalars', which warns at a
        # singular configuration where the compiled kernels (numpy's error model) quietly give inf or NaN.
        with np.errstate(divide="ignore", invalid="ignore"):
            control.step_one(self.t, self.model, self.state, self.io, measured, target_xy, obstacle_xy)
        self.t += DT
        return int(self.io.status[0])

    @property
    def body(self) -> Array:
        body: Array = self.io.body[0].copy()
        return body

    @property
    def world(self) -> Array:
        world: Array = self.io.world[0].copy()
        return world


def lost(robot: int) -> Array:
    """POSES with robot ``robot``'s measurement lost."""
    poses = np.array(POSES)
    poses[robot] = np.nan
    return poses


# -- ok, held, stale -------------------------------------------------------------------------------

def test_fresh_measurements_give_ok_and_finite_commands() -> None:
    tick = Tick(mission())
    assert tick() == OK
    assert np.all(np.isfinite(tick.body))
    assert np.any(tick.body != 0.0)
    assert tick.body[:, 1].tolist() == [0.0, 0.0, 0.0]            # differential drive: no lateral
    assert_close(tick.io.cluster[0], tick.definition.forward(np.array(POSES).ravel()), atol=1e-12,
                 angular=tick.definition.angular)


def test_a_lost_robot_is_held_then_stale_and_the_robots_stop() -> None:
    tick = Tick(mission())
    tick()
    age = 0.0
    statuses = []
    for _ in range(8):
        statuses.append(tick(lost(1)))
        age += DT                                                  # the controller's own sum of dt
        if age > 0.5:                                              # tracker.stale_timeout
            assert statuses[-1] == STALE
            assert tick.body.tolist() == [[0.0] * 3] * 3
            assert tick.world.tolist() == [[0.0] * 3] * 3
            assert not tick.state.started[0]                       # the PID paused
        else:
            assert statuses[-1] == HELD
            assert np.all(np.isfinite(tick.body))
            assert np.any(tick.body != 0.0)                        # predicting through the loss
    assert statuses.count(HELD) == 5
    assert statuses.count(STALE) == 3
    assert tick() == OK                                            # a fresh measurement: back to normal
    assert np.any(tick.body != 0.0)


def test_a_held_robot_is_predicted_with_the_commands_sent() -> None:
    tick = Tick(mission())
    tick()
    sent = tick.body
    tick(lost(2))
    # The estimate of robot 3 moved as it was told to (from rest, within the acceleration limit).
    limits = tick.model.limits
    v = min(math.hypot(sent[2, 0], sent[2, 1]), limits.max_acceleration * DT)
    half = 0.5 * DT * float(np.clip(sent[2, 2], -limits.max_angular_acceleration * DT,
                                    limits.max_angular_acceleration * DT))
    chord = v * DT * (math.sin(half) / half if half else 1.0)        # of the arc it was told to drive
    moved = tick.state.estimate[0, 2]
    assert math.hypot(moved[0] - POSES[2][0], moved[1] - POSES[2][1]) == pytest.approx(chord, rel=1e-9)
    assert moved[2] == pytest.approx(POSES[2][2] + 2 * half, abs=1e-12)
    assert_close(tick.state.estimate[0, :2], np.array(POSES)[:2], atol=1e-12)   # the others: measured


def test_a_lost_or_never_seen_target_is_held_then_stale() -> None:
    tick = Tick(escort())
    assert tick(target=NO_TARGET) == STALE                         # never measured: infinitely old
    assert tick.body.tolist() == [[0.0] * 3] * 3
    assert tick() == OK
    assert tick(target=NO_TARGET) == HELD
    for _ in range(6):
        status = tick(target=NO_TARGET)
    assert status == STALE
    assert tick.body.tolist() == [[0.0] * 3] * 3


def test_the_target_estimate_is_extrapolated_by_the_latency() -> None:
    tick = Tick(escort(tracker=TrackerParams(position_noise=0.0, heading_noise=0.0, latency=0.3)))
    for k in range(40):
        tick(target=(0.05 * k, 0.0))                               # 0.5 m/s along +x, as measured
    x = tick.state.filter_x[0, 0]
    assert_close(tick.io.target_estimate[0], [x[0] + 0.3 * x[2], x[1] + 0.3 * x[3], x[2], x[3]], atol=1e-15)
    assert x[2] == pytest.approx(0.5, abs=0.01)
    assert_close(tick.io.desired[0, :2], tick.io.target_estimate[0, :2], atol=0.0)   # the escort's centroid
    assert_close(tick.io.desired_velocity[0, :2], x[2:], atol=0.0)


# -- singular, near singular -----------------------------------------------------------------------

@pytest.mark.parametrize("poses", [
    ((0.0, 1.2, 0.0), (0.0, 1.2, 0.0), (1.04, -0.6, 0.0)),     # p = 0: robots 1 and 2 together
    ((0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),     # robot 1 at the centroid
])
def test_a_singular_measured_configuration_stops_the_robots(poses: tuple[tuple[float, ...], ...]) -> None:
    # Robots fast enough that the jump into the singular configuration and back passes the outlier gate.
    tick = Tick(mission(robots=RobotParams(max_speed=100.0, max_turn_rate=2.0)))
    tick()
    integral = tick.state.integral[0].copy()
    assert tick(poses) == SINGULAR
    assert tick.body.tolist() == [[0.0] * 3] * 3
    assert tick.world.tolist() == [[0.0] * 3] * 3
    assert np.isnan(tick.io.cluster[0]).all()
    assert tick.io.condition[0] == np.inf    # no velocities are formed from a singular configuration
    assert not tick.state.started[0]
    np.testing.assert_array_equal(tick.state.integral[0], integral)    # the PID kept its state
    assert tick() == OK


def test_stale_wins_over_singular() -> None:
    tick = Tick(escort())
    assert tick(((0.0, 1.2, 0.0), (0.0, 1.2, 0.0), (1.04, -0.6, 0.0)), target=NO_TARGET) == STALE


@pytest.mark.parametrize(("stale", "singular", "status", "expected"), [
    (False, False, OK, OK), (False, False, HELD, HELD), (False, True, HELD, SINGULAR),
    (True, True, STALE, STALE), (True, False, STALE, STALE), (False, True, NEAR_SINGULAR, SINGULAR)])
def test_halt_stage(stale: bool, singular: bool, status: int, expected: int) -> None:
    tick = Tick(mission())
    tick()
    body = tick.body
    assert control.halt(0, tick.io, stale, singular, status) == expected
    stopped = stale or singular
    assert np.all(tick.body == 0.0) if stopped else np.array_equal(tick.body, body)
    assert np.isnan(tick.io.cluster[0]).all() == singular


def test_a_non_finite_command_counts_as_singular() -> None:
    tick = Tick(mission())
    tick()
    tick.io.body[0, 1, 2] = np.inf
    assert control.halt(0, tick.io, False, False, OK) == SINGULAR
    assert np.all(tick.body == 0.0)


NEAR = ((0.0, 0.004, 0.0), (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))   # robot 1 just off the centroid


def test_near_singular_commands_are_scaled_by_threshold_over_condition() -> None:
    fast = RobotParams().limits()._replace(max_speed=1e6, max_turn_rate=1e6)   # nothing saturates
    scaled = Tick(mission(initial_poses=NEAR), fast)
    unscaled = Tick(mission(initial_poses=NEAR, control=ControlParams(
        estimator_time_constant=0.0, condition_threshold=1e12)), fast)
    assert scaled(NEAR) == NEAR_SINGULAR
    assert unscaled(NEAR) == OK
    condition = float(scaled.io.condition[0])
    assert condition > 200.0
    assert condition == float(unscaled.io.condition[0])
    # κ_F of the definition's numpy API (J⁻¹ by another route: they agree to ~κ·eps·|C| at κ ~ 1.5e5).
    assert condition == pytest.approx(float(tick_condition(NEAR)), rel=1e-3)
    assert_close(scaled.world, unscaled.world * (200.0 / condition), atol=1e-12, rtol=1e-9)
    assert np.any(unscaled.world != 0.0)


def tick_condition(poses: tuple[tuple[float, ...], ...]) -> float:
    """κ_F = ‖J‖_F ‖J⁻¹‖_F of the triangle at ``poses``."""
    return float(cs.cluster("triangle").condition_number(np.array(poses).ravel()))


def test_held_is_reported_over_near_singular() -> None:
    # The code (and the engine before it) reports a lost measurement over the scaling near a singularity.
    poses = np.array(NEAR)
    tick = Tick(mission(initial_poses=NEAR))
    tick(poses)
    poses[2] = np.nan
    assert tick(poses) == HELD
    assert float(tick.io.condition[0]) > 200.0


# -- the PID in the tick ---------------------------------------------------------------------------

def test_the_integrator_freezes_while_the_command_is_saturated() -> None:
    tick = Tick(mission())                                          # a 5 m step: saturated
    tick()
    first = tick.state.integral[0].copy()
    assert_close(first[:2], tick.io.error[0, :2] * DT, atol=1e-15)   # the first tick integrates ...
    assert tick.state.saturated[0]
    for _ in range(3):
        tick()
        np.testing.assert_array_equal(tick.state.integral[0], first)    # ... then it is frozen


def test_the_integrator_runs_when_unsaturated() -> None:
    tick = Tick(mission(MissionSpec("move", SHAPE, goal=(0.05, 0.0, 0.0))))   # 5 cm away
    for k in range(1, 4):
        tick()
        assert not tick.state.saturated[0]
        assert_close(tick.state.integral[0, :2], k * tick.io.error[0, :2] * DT, atol=1e-15)


def test_the_integrator_freezes_while_a_robot_is_in_a_field() -> None:
    obstacle = Obstacle(ObstacleField(detection=1.5, avoidance=0.5), position=(2.0, 1.2))   # 2 m from robot 1
    tick = Tick(mission(MissionSpec("move", SHAPE, goal=(0.05, 0.0, 0.0)), obstacles=(obstacle,),
                        avoidance=AvoidanceParams(gain=(0.0, 0.0))))
    tick(obstacles=[[2.0, 1.2]])
    assert not tick.state.avoiding[0]
    tick(obstacles=[[1.0, 1.2]])                                    # now 1 m from robot 1: inside R
    assert tick.state.avoiding[0]
    assert not tick.state.saturated[0]
    frozen = tick.state.integral[0].copy()
    assert_close(frozen[:2], 2 * tick.io.error[0, :2] * DT, atol=1e-15)   # both ticks integrated
    tick(obstacles=[[1.0, 1.2]])
    np.testing.assert_array_equal(tick.state.integral[0], frozen)


@pytest.mark.parametrize("pause", ["singular", "stale"])
def test_no_derivative_kick_after_a_pause(pause: str) -> None:
    gains = ControlParams(estimator_time_constant=0.0, position=Gains(kp=0.8, ki=0.0, kd=1.0))
    alpha = DT / (gains.derivative_filter + DT)
    moved = np.array(POSES) + np.array([0.5, 0.0, 0.0])                    # the robots are 0.5 m further on
    fast = RobotParams(max_speed=100.0, max_turn_rate=2.0)   # the 0.5 m jump passes the outlier gate
    paused, straight = (Tick(mission(control=gains, robots=fast)), Tick(mission(control=gains, robots=fast)))
    for tick in (paused, straight):
        for _ in range(3):
            tick()
    if pause == "singular":
        assert paused(((0.0, 1.2, 0.0), (0.0, 1.2, 0.0), (1.04, -0.6, 0.0))) == SINGULAR
    else:
        for _ in range(7):
            status = paused(lost(0))
        assert status == STALE
    before = paused.state.derivative[0].copy()
    assert paused(moved) == OK
    # Resumed: a raw derivative of zero, so the filtered one only decays (no kick from the jump).
    assert_close(paused.state.derivative[0], (1 - alpha) * before, atol=1e-12)
    # Without a pause the same jump is differentiated: α · Δe / dt with Δe = -0.5 in xc.
    straight(moved)
    assert straight.state.derivative[0, 0] == pytest.approx(alpha * -0.5 / DT, rel=1e-9)


def test_differential_drive_does_not_regulate_the_relative_headings() -> None:
    # Its robots face every way (φi = θi + θc differ from the desired 0) and take no headings (a rule of
    # Mission, as of mission files): the φi errors are zero.
    turned = tuple((x, y, yaw) for (x, y, _), yaw in zip(POSES, (0.5, -0.5, 1.0), strict=True))
    diff = Tick(mission(initial_poses=turned))
    diff()
    assert diff.io.error[0, 3:6].tolist() == [0.0, 0.0, 0.0]
    assert diff.io.desired_velocity[0, 3:6].tolist() == [0.0, 0.0, 0.0]
    headings = MissionSpec("move", SHAPE, goal=(0.0, 0.0, 0.0), headings=(0.5, -0.5, 1.0))
    holo = Tick(mission(headings, robots=RobotParams(model="holonomic", max_speed=0.5, max_turn_rate=2.0)))
    holo()
    assert_close(holo.io.error[0, 3:6], [0.5, -0.5, 1.0], atol=1e-12)   # all yaws 0 and θc = 0: φi = 0


# -- the formation-preserving scale, the safety layer ----------------------------------------------

def test_saturated_commands_keep_every_robot_within_max_speed_along_the_cluster_command() -> None:
    tick = Tick(mission())
    tick()
    rdot, push = tick.io.rdot[0], tick.io.push[0]
    s = float(formation_scale(rdot, 0.5, 2.0, False))
    assert 0.0 < s < 1.0
    assert_close(tick.world[:, :2], s * rdot.reshape(3, 3)[:, :2] + push, atol=1e-15)
    assert np.max(np.hypot(tick.world[:, 0], tick.world[:, 1])) == pytest.approx(0.5, rel=1e-12)


def test_a_robot_pushed_at_full_speed_does_not_stop_the_formation() -> None:
    """The pushes come after the formation's scale: robot 1 pushed at the top speed along its cluster
    velocity keeps the others moving at theirs, and its own command is capped at the top speed."""
    tick = Tick(mission(obstacles=(Obstacle(ObstacleField(1.5, 0.5)),)))
    tick(obstacles=[(-0.6, 1.2)])   # 0.6 m behind robot 1, on the way it goes
    rdot, push = tick.io.rdot[0].reshape(3, 3)[:, :2], tick.io.push[0]
    assert np.hypot(*push[0]) == pytest.approx(0.5, rel=1e-9)      # robot 1 is pushed at the top speed
    assert np.all(push[1:] == 0.0)
    s = float(formation_scale(tick.io.rdot[0], 0.5, 2.0, False))
    assert s > 0.1
    assert_close(tick.world[1:, :2], s * rdot[1:], atol=1e-15)
    assert np.hypot(*tick.world[0, :2]) <= 0.5 * (1 + 1e-12)


def in_field_mission(robots: RobotParams) -> Mission:
    """Robot 1 at (-1, 0.1) facing +x, 1 m from an obstacle at the origin (R = 1.5, r = 0.5), on a 5 m step
    toward +x; no push (gains 0) so that only the safety filter acts."""
    return mission(MissionSpec("move", SHAPE, goal=(5.0, 0.0, math.pi / 2)), robots=robots,
                   initial_poses=IN_FIELD, obstacles=(Obstacle(ObstacleField(1.5, 0.5)),),
                   avoidance=AvoidanceParams(gain=(0.0, 0.0)))


IN_FIELD = ((-1.0, 0.1, 0.0), (-3.0, 1.1, 0.0), (-3.0, -0.9, 0.0))


@pytest.mark.parametrize("model", ["differential_drive", "holonomic"])
def test_the_safety_filter_slows_a_robot_driving_at_an_obstacle_and_leaves_the_others(model: str) -> None:
    robots = RobotParams(model=model, max_speed=0.5, max_turn_rate=2.0)  # type: ignore[arg-type]
    tick, free = Tick(in_field_mission(robots)), Tick(in_field_mission(robots).replace(
        safety=SafetyParams(enabled=False)))
    guards = []
    for _ in range(15):                                             # the robots speed up toward +x
        for t in (tick, free):
            t(IN_FIELD, obstacles=[[0.0, 0.0]])
        guards.append(int(tick.io.guard[0]))
    assert FILTERED in guards
    assert tick.body[0, 0] < free.body[0, 0]                        # robot 1, facing the obstacle, slower
    assert_close(tick.body[1:], free.body[1:], atol=0.0)            # the others: the nominal commands
    assert tick.io.status[0] == OK                                  # filtering is not a fault


def test_the_safety_filter_leaves_a_safe_tick_alone() -> None:
    tick = Tick(mission())
    assert tick() == OK
    assert tick.io.guard[0] == NOMINAL
    world = tick.world
    for i in range(3):
        v, lateral, omega = heading_loop(0.0, world[i, 0], world[i, 1], world[i, 2], tick.model.limits)
        assert_close(tick.body[i], limit_speed(v, lateral, omega, tick.model.limits), atol=1e-15)


def test_the_robots_expected_velocity_follows_their_limits() -> None:
    tick = Tick(mission())
    tick()
    step = tick.model.limits.max_acceleration * DT
    sent = tick.body
    assert_close(tick.state.sent[0], sent, atol=0.0)                # what it sent is what it commanded
    tick()
    # From rest, each robot reached the speed of what it was sent within one tick's acceleration: the
    # velocity the next tick's observer and safety filter start from.
    expected = np.sign(sent[:, 0]) * np.minimum(np.abs(sent[:, 0]), step)
    assert_close(tick.state.estimate_velocity[0, :, 0], expected, atol=1e-15)


def test_no_safe_command_is_unsafe_below_stale_and_singular() -> None:
    # Robots 1 and 2 measured on top of each other, driving apart is not possible within a tick: unsafe.
    poses = ((0.0, 0.0, 0.0), (0.1, 0.0, math.pi), (1.04, -1.6, 0.0))
    tick = Tick(mission(initial_poses=((-1.0, 0.0, 0.0), (1.0, 0.0, math.pi), (1.04, -1.6, 0.0))))
    statuses = [tick(poses) for _ in range(3)]
    assert UNSAFE in statuses or SINGULAR in statuses
    assert np.all(np.isfinite(tick.body))
    assert STATUS_NAMES[UNSAFE] == "unsafe"


# -- the stall detector ----------------------------------------------------------------------------

def stall_mission(escape: bool) -> Mission:
    return in_field_mission(RobotParams(max_speed=0.5, max_turn_rate=2.0)).replace(
        avoidance=AvoidanceParams(gain=(0.5, 0.5), stall_time=0.5, escape=escape, escape_speed=0.5))


def test_a_robot_held_in_a_field_is_stalled_once_the_window_is_filled_and_escapes() -> None:
    escaping, reporting = Tick(stall_mission(True)), Tick(stall_mission(False))
    window = escaping.state.trail.shape[1]
    assert window == 5                                              # stall_time / dt
    for k in range(window + 2):                                     # the robots do not move
        statuses = [tick(IN_FIELD, obstacles=[[0.0, 0.0]]) for tick in (escaping, reporting)]
        if k < window:
            assert statuses == [OK, OK]
            assert not escaping.io.stalled[0].any()
        else:
            assert statuses == [STALLED, STALLED]
            assert escaping.io.stalled[0].tolist() == [True, False, False]
            assert reporting.io.stalled[0].tolist() == [True, False, False]
    # The escape: nothing into the obstacle (against the push), and escape_speed · max_speed at right
    # angles to the push, toward robot 1's place.
    push = escaping.io.push[0, 0]
    normal = push / math.hypot(*push)
    tangent = np.array([-normal[1], normal[0]])
    place = escaping.io.goal[0, :2] - np.array(IN_FIELD[0][:2])
    world, nominal = escaping.world[0, :2], reporting.world[0, :2]
    assert float(world @ normal) >= max(float(nominal @ normal), 0.0) - 1e-12
    along = float((world - nominal) @ tangent)
    assert abs(along) == pytest.approx(0.25, rel=1e-12)
    assert along * float(place @ tangent) > 0.0
    assert_close(escaping.world[1:], reporting.world[1:], atol=0.0)
    assert STATUS_NAMES[STALLED] == "stalled"


# -- ClusterController ---------------------------------------------------------------------------

def test_cluster_controller_is_the_same_tick() -> None:
    m = escort()
    controller, tick = cs.ClusterController(m), Tick(m)
    rng = np.random.default_rng(4)
    for k in range(12):
        robots = np.array(POSES) + rng.normal(0.0, 0.02, (3, 3))
        if k == 5:
            robots[1] = np.nan
        target = np.array([0.01 * k, 0.0])
        body = controller.step(k * DT, robots, target)
        status = tick(robots, target)
        np.testing.assert_array_equal(body, tick.body)
        assert controller.status == status
        assert controller.condition == float(tick.io.condition[0])
        np.testing.assert_array_equal(controller.velocity, tick.world)
        np.testing.assert_array_equal(controller.desired, tick.io.desired[0])
    assert controller.status == OK
    body = controller.step(2.0, POSES, (0.0, 0.0))
    body[:] = 99.0                                                  # a new array, not a view
    assert not np.any(controller.step(2.1, POSES, (0.0, 0.0)) == 99.0)


def test_a_controller_told_of_zeros_sent_predicts_the_robots_at_rest() -> None:
    """What a bridge does when it sends zero instead of a step's commands (the step came too late or
    raised): the next step's observer predicts the robots from zero, not from the commands it returned."""
    told, untold = cs.ClusterController(mission()), cs.ClusterController(mission())
    for c in (told, untold):
        assert np.abs(c.step(0.0, POSES)).max() > 0.1                  # it commanded motion
    told.sent_zero()
    for c in (told, untold):
        c.step(DT, POSES)
    np.testing.assert_array_equal(told._state.estimate_velocity[0], 0.0)   # white box: the prediction
    assert np.abs(untold._state.estimate_velocity[0]).max() > 0.01


def test_cluster_controller_checks_its_inputs() -> None:
    controller = cs.ClusterController(escort())
    with pytest.raises(ValueError, match=r"the measured poses \(n, 3\) = \(3, 3\), got \(2, 3\)"):
        controller.step(0.0, np.zeros((2, 3)), (0.0, 0.0))
    with pytest.raises(ValueError, match="this mission has a target"):
        controller.step(0.0, POSES)
    with pytest.raises(ValueError, match=r"target must be a position \(2,\), got \(3,\)"):
        controller.step(0.0, POSES, (0.0, 0.0, 0.0))
    with_obstacle = cs.ClusterController(in_field_mission(RobotParams()))
    with pytest.raises(ValueError, match="this mission has 1 obstacles"):
        with_obstacle.step(0.0, IN_FIELD)
    with pytest.raises(ValueError, match=r"obstacles must be positions \(k, 2\) = \(1, 2\), got \(2, 2\)"):
        with_obstacle.step(0.0, IN_FIELD, obstacles=np.zeros((2, 2)))
    assert with_obstacle.step(0.0, IN_FIELD, obstacles=[[0.0, 0.0]]).shape == (3, 3)


def arrays_of(value: object) -> list[NDArray[np.generic]]:
    """Every array of a (nested) tuple of arrays."""
    if isinstance(value, tuple):
        return [a for item in value for a in arrays_of(item)]
    assert isinstance(value, np.ndarray)
    return [value]


def test_the_scratch_of_a_batch_is_one_slot_per_thread_not_per_episode() -> None:
    m = escort()
    poses = np.tile(np.asarray(POSES), (50, 1, 1))
    _, _, io = control.build(m, m.definition(), 50, poses)
    slots = min(50, threads())
    assert io.work.shape[0] == slots
    assert all(len(a) == slots for a in arrays_of(io.safety))
    assert io.body.shape[0] == 50                     # the episodes' inputs and outputs stay per episode
    _, _, one = control.build(m, m.definition(), 1, poses[:1])
    assert one.work.shape[0] == 1
    assert all(len(a) == 1 for a in arrays_of(one.safety))


def test_a_live_move_starts_its_path_where_and_when_the_robots_are_first_measured() -> None:
    """ClusterController's move path starts from the measured cluster (4 m from the mission's initial
    poses here), at the first tick every robot is measured (the third, at 0.2 s), not from the file's
    start; restart_path starts it again from where the cluster is measured next. With initial_poses given, it
    starts there at time 0, as in a simulation."""
    m = mission(MissionSpec("move", SHAPE, goal=(10.0, 0.0, 0.0), speed=0.5))
    away = np.array(POSES) + np.array([4.0, 0.0, 0.0])
    measured_centroid = away[:, :2].mean(axis=0)
    live = cs.ClusterController(m)
    partial = away.copy()
    partial[2] = np.nan                                        # robot 3 not yet seen
    for k in range(2):
        live.step(k * DT, partial)
        assert math.isnan(live.origin_time)
    live.step(2 * DT, away)
    assert live.origin_time == pytest.approx(2 * DT)
    assert_close(live.origin[:2], measured_centroid, atol=1e-9)
    assert_close(live.desired[:2], measured_centroid, atol=1e-9)   # no jump: the path starts there
    for k in range(3, 13):
        live.step(k * DT, away)
    assert_close(live.desired[:2], measured_centroid + np.array([0.5 * 1.0, 0.0]), atol=1e-9)   # 1 s along +x
    live.restart_path()                                  # the robots stayed: the path starts there again
    live.step(1.3, away)
    assert live.origin_time == pytest.approx(1.3)
    assert_close(live.desired[:2], measured_centroid, atol=1e-9)

    simulated = cs.ClusterController(m, initial_poses=POSES)   # the file's start, at time 0
    simulated.step(2 * DT, away)
    assert simulated.origin_time == 0.0
    assert_close(simulated.desired[:2], [0.5 * 2 * DT, 0.0], atol=1e-9)
