"""The safety filter (safety.py): the discrete braking barrier, the constraint rows and the stage —
properties (hypothesis) and hand-made cases. Its solver: test_qp.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.avoidance import ObstacleField, field_rows
from clusterspace.parameters import ParameterError
from clusterspace.qp import ACCURACY
from clusterspace.robots import RobotParams, limit_commands
from clusterspace.safety import (
    FILTERED,
    INFEASIBLE,
    NOMINAL,
    OCTAGON,
    TOLERANCE,
    SafetyModel,
    SafetyParams,
    barrier_bound,
    barrier_count,
    barrier_rows,
    contact,
    filter_commands,
    limit_rows,
    row_count,
    safety_model,
    workspace,
)
from helpers import assert_close

Array = NDArray[np.float64]
DT = 0.1
DIFF = RobotParams(max_speed=0.5, max_turn_rate=2.0)
HOLO = RobotParams(model="holonomic", max_speed=0.5, max_turn_rate=2.0)
FIELD = ObstacleField(1.5, 0.5)


def model_of(kind: RobotParams = DIFF, **params: object) -> SafetyModel:
    return safety_model(SafetyParams(**params), kind.radius, kind.limits(), DT)  # type: ignore[arg-type]


# -- the barrier bound -----------------------------------------------------------------------------

def next_h(model: SafetyModel, gap: float, closing: float, next_closing: float, braking: float) -> float:
    """H at the next tick in the worst case the bound allows for: the closing speed moving evenly from
    ``closing`` to ``next_closing`` when it falls, at once when it rises."""
    travel = DT * (0.5 * (closing + next_closing) if next_closing <= closing else next_closing)
    k = 2.0 * model.deceleration * braking
    return math.sqrt(k * max(gap - travel, 0.0)) - next_closing


@settings(max_examples=300)
@given(st.floats(0.0, 3.0), st.floats(-1.0, 1.0), st.floats(0.05, 1.0))
def test_barrier_bound_is_the_largest_closing_speed_that_keeps_h_decaying_at_most_by_lambda(
        gap: float, closing: float, braking: float) -> None:
    model = model_of()
    k = 2.0 * model.deceleration * braking
    h = math.sqrt(k * gap) - closing
    s = barrier_bound(gap, closing, braking, model, DT)
    assert math.isfinite(s)
    target = (1.0 - model.decay) * h
    assert next_h(model, gap, closing, s, braking) == pytest.approx(target, abs=1e-9)  # it binds at s*
    assert next_h(model, gap, closing, s - 1e-3, braking) > target                      # slower: allowed
    assert next_h(model, gap, closing, s + 1e-3, braking) < target                      # faster: not


def test_barrier_bound_is_continuous_at_the_two_regimes() -> None:
    model = model_of()
    gaps = np.linspace(0.0, 2.0, 401)
    for closing in (-0.4, 0.0, 0.2, 0.6):
        bounds = np.array([barrier_bound(g, closing, 0.3, model, DT) for g in gaps])
        assert np.all(np.abs(np.diff(bounds)) < 0.05), closing


def test_barrier_bound_inside_contact_asks_the_pair_to_open() -> None:
    model = model_of()
    assert barrier_bound(-0.1, 0.0, 0.3, model, DT) == pytest.approx(model.decay * -0.1 / DT)
    assert barrier_bound(-0.1, 0.3, 0.3, model, DT) < 0.0
    # Already opening faster than asked: keep opening, at most decayed.
    assert barrier_bound(-0.01, -0.4, 0.3, model, DT) == pytest.approx((1.0 - model.decay) * -0.4)


def test_barrier_bound_far_away_allows_any_speed_and_a_fast_approach_must_brake() -> None:
    model = model_of()
    assert barrier_bound(50.0, 0.5, 0.3, model, DT) > 1.0     # faster than two robots close
    near = barrier_bound(0.2, 0.5, 0.3, model, DT)
    assert near < 0.5                                     # too fast for the gap: brake
    assert near > 0.5 - 0.3 * DT - 0.2                    # ... but not more than the robots can


# -- the rows --------------------------------------------------------------------------------------

def rows_for(model: SafetyModel, robots: RobotParams, poses: Array, velocity: Array, centers: Array,
             center_velocity: Array, fields: Array) -> tuple[Array, Array, int]:
    n = poses.shape[0]
    size = row_count(n, centers.shape[0], model.robots, robots.model == "holonomic")
    rows, lower = np.zeros((size, 2 * n)), np.zeros(size)
    m = barrier_rows(model, robots.limits(), DT, poses, velocity, centers, center_velocity, fields, rows,
                     lower,
                     np.zeros((n, 6)))
    return rows, lower, m


def test_rows_of_a_robot_driving_at_a_static_obstacle() -> None:
    model = model_of()
    poses = np.array([[-1.0, 0.0, 0.0]])                  # facing the obstacle at the origin
    velocity = np.array([[0.4, 0.0, 0.0]])
    rows, lower, m = rows_for(model, DIFF, poses, velocity, np.zeros((1, 2)), np.zeros((1, 2)),
                              field_rows([FIELD]))
    assert m == 1
    # The steered point is 0.1 m ahead: 0.9 m from the centre, 0.9 - 0.5 - 0.1 - 0.1 = 0.2 m from contact.
    gap = 0.9 - FIELD.avoidance - model.offset - model.margin
    assert_close(rows[0], [-1.0, 0.0], atol=1e-15)        # n·ṗ with n = -x: -v
    # A differential-drive robot counts on the smaller of its linear and its steered point's turning
    # deceleration (its heading may turn while it brakes).
    braking = min(model.braking, model.turning)
    assert lower[0] == pytest.approx(-barrier_bound(gap, 0.4, braking, model, DT), rel=1e-12)


def test_rows_skip_what_cannot_bind_and_unseen_or_unknown_bodies() -> None:
    model = model_of()
    poses = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    centers = np.array([[30.0, 30.0], [np.nan, np.nan]])
    _, _, m = rows_for(model, DIFF, poses, np.zeros((3, 3)), centers, np.zeros((2, 2)),
                       field_rows([FIELD, FIELD]))
    assert m == 0


def test_rows_of_a_robot_pair_and_a_moving_obstacle_use_the_relative_velocity() -> None:
    model = model_of(HOLO)
    poses = np.array([[0.0, 0.0, 0.0], [0.8, 0.0, 0.0]])   # holonomic: the centres are steered
    velocity = np.array([[0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]])
    rows, lower, m = rows_for(model, HOLO, poses, velocity, np.array([[0.0, 0.65]]), np.array([[0.0, -0.1]]),
                              field_rows([FIELD]))
    assert m >= 2                                          # the pair first, then robot 1 and the obstacle
    gap = 0.8 - model.contact
    assert_close(rows[0], [-1.0, 0.0, 1.0, 0.0], atol=1e-15)   # n from robot 2 to robot 1 = -x
    assert lower[0] == pytest.approx(-barrier_bound(gap, 0.4, 2 * model.braking, model, DT), rel=1e-12)
    # Robot 1 against the obstacle coming down at it: n = -y, closing = n·(w - ṗ) = 0.1.
    assert_close(rows[1], [0.0, -1.0, 0.0, 0.0], atol=1e-15)
    gap = 0.65 - FIELD.avoidance - model.margin
    assert lower[1] == pytest.approx(0.1 - barrier_bound(gap, 0.1, model.braking, model, DT), rel=1e-12)


def test_rows_that_cannot_bind_this_tick_are_left_out() -> None:
    model = model_of()
    # Two robots at rest 3 m apart: the barrier allows far more closing than a tick's acceleration gives.
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi]])
    assert rows_for(model, DIFF, poses, np.zeros((2, 3)), np.zeros((0, 2)), np.zeros((0, 2)),
                    np.zeros((0, 4)))[2] == 0


def test_contact_is_two_bodies_two_offsets_and_the_margin() -> None:
    assert contact(SafetyParams(), 0.26, holonomic=False) == pytest.approx(2 * (0.26 + 0.1) + 0.1)
    assert contact(SafetyParams(margin=0.0), 0.26, holonomic=True) == pytest.approx(0.52)


def test_limit_rows_are_the_robots_limits_around_the_velocity_now() -> None:
    model = model_of()
    limits = DIFF.limits()
    rows, lower = np.zeros((5, 4)), np.zeros(5)
    rows[0] = [0.6, 0.8, 0.0, 0.0]                       # a barrier row of robot 1 only
    velocity = np.array([[0.45, 0.0, 1.9], [0.1, 0.0, 0.0]])
    assert limit_rows(model, limits, DT, velocity, rows, lower, 1) == 5
    step, turn = limits.max_acceleration * DT, limits.max_angular_acceleration * DT
    # v in [0.45 - step, 0.45 + step]; offset·ω in offset·[1.9 - turn, 2.0]; robot 2 keeps its command.
    assert_close(rows[1:], [[1, 0, 0, 0], [-1, 0, 0, 0], [0, 1, 0, 0], [0, -1, 0, 0]], atol=0.0)
    assert_close(lower[1:], [0.45 - step, -(0.45 + step), 0.1 * (1.9 - turn), -0.1 * 2.0], atol=1e-15)


# -- the stage -------------------------------------------------------------------------------------

class Stage:
    """:func:`filter_commands` for ``n`` robots and the given fields."""

    def __init__(self, kind: RobotParams, n: int, fields: list[ObstacleField], **params: object) -> None:
        self.limits = kind.limits()
        self.model = model_of(kind, **params)
        self.fields = field_rows(fields)
        self.ws = workspace(1, n, row_count(n, len(fields), self.model.robots, kind.model == "holonomic"),
                            barrier_count(n, len(fields), self.model.robots))

    def __call__(self, poses: Array, velocity: Array, body: Array, centers: Array,
                 center_velocity: Array | None = None) -> tuple[int, Array]:
        out = np.array(body, dtype=np.float64)
        cv = np.zeros_like(centers) if center_velocity is None else center_velocity
        result = filter_commands(self.model, self.limits, DT, np.asarray(poses, dtype=np.float64),
                                 np.asarray(velocity, dtype=np.float64), out,
                                 np.asarray(centers, dtype=np.float64), np.asarray(cv, dtype=np.float64),
                                 self.fields, self.ws, 0)
        return int(result), out

    def satisfied(self, poses: Array, velocity: Array, body: Array, centers: Array,
                  center_velocity: Array | None = None) -> bool:
        """Whether ``body``, as reached from ``velocity`` within the robots' limits, meets every barrier
        row, to the solver's accuracy (:data:`clusterspace.qp.ACCURACY`, m/s relative to the row's size)."""
        cv = np.zeros_like(centers) if center_velocity is None else center_velocity
        n = poses.shape[0]
        rows, lower = np.zeros((self.ws.rows.shape[1], 2 * n)), np.zeros(self.ws.rows.shape[1])
        m = barrier_rows(self.model, self.limits, DT, poses, velocity, centers, cv, self.fields, rows, lower,
                         np.zeros((n, 6)))
        reach = velocity.copy()
        limit_commands(np.array(body, dtype=np.float64), reach, self.limits, DT)
        z = np.zeros(2 * n)
        for i in range(n):
            z[2 * i] = reach[i, 0]
            z[2 * i + 1] = reach[i, 1] if self.limits.holonomic else self.model.offset * reach[i, 2]
        return bool(np.all(rows[:m] @ z >= lower[:m] - ACCURACY * (1.0 + np.abs(lower[:m]))))


# Found by hypothesis: a holonomic robot at full speed was outside the octagon of the filter's limit rows,
# which were widened to its velocity; a command between the octagon and the speed circle was clipped by the
# robot's limits, and what it reached broke a row (by 1.6e-6 and 3.8e-5 m/s). The rows now keep only what
# braking needs.
@pytest.mark.parametrize(("poses", "now", "nominal", "center"), [
    ([(0.0, 1.0, 0.0), (0.0, 0.0, 0.0), (0.0, -1.0, 3.0)], [(0.0, 0.0), (0.5, 0.0), (0.0, -0.5)],
     [(0.0, 0.0), (0.5, 0.0), (0.0, 0.0)], (0.0, 2.0)),
    ([(0.0, 1.0, 0.0), (0.0, 0.0, 2.0), (0.0, -1.0, 1.5)], [(0.0, 0.0), (-0.5, 0.0), (0.0, -0.5)],
     [(0.0, 0.0), (-0.5, 0.25), (0.0, -0.5)], (1.0, 0.0)),
])
def test_a_holonomic_robot_at_full_speed_reaches_what_the_filter_commanded(
        poses: list[tuple[float, float, float]], now: list[tuple[float, float]],
        nominal: list[tuple[float, float]], center: tuple[float, float]) -> None:
    stage = Stage(HOLO, 3, [FIELD])
    velocity = np.array([[vx, vy, 0.0] for vx, vy in now])
    body = np.array([[vx, vy, 0.0] for vx, vy in nominal])
    centers = np.array([center])
    result, out = stage(np.array(poses), velocity, body, centers, np.zeros((1, 2)))
    assert result == FILTERED
    assert stage.satisfied(np.array(poses), velocity, out, centers, np.zeros((1, 2)))


def test_a_safe_command_is_returned_unchanged() -> None:
    stage = Stage(DIFF, 2, [FIELD])
    poses = np.array([[-4.0, 0.0, 0.0], [4.0, 3.0, 1.0]])
    velocity = np.array([[0.3, 0.0, 0.0], [0.1, 0.0, 0.2]])
    body = np.array([[0.32, 0.0, 0.1], [0.12, 0.0, 0.25]])
    result, out = stage(poses, velocity, body, np.zeros((1, 2)))
    assert result == NOMINAL
    assert out.tolist() == body.tolist()


def test_a_robot_driving_at_an_obstacle_is_slowed_just_enough() -> None:
    stage = Stage(DIFF, 1, [FIELD])
    poses, velocity = np.array([[-1.3, 0.0, 0.0]]), np.array([[0.35, 0.0, 0.0]])
    body = np.array([[0.5, 0.0, 0.0]])
    result, out = stage(poses, velocity, body, np.zeros((1, 2)))
    assert result == FILTERED
    assert out[0, 0] < 0.35                               # it brakes ...
    assert out[0, 0] >= 0.35 - DIFF.max_acceleration * DT - 1e-12  # ... within its limits
    assert out[0, 2] == 0.0                               # facing the obstacle: turning does not help
    assert stage.satisfied(poses, velocity, out, np.zeros((1, 2)))
    # The bound binds: a little faster breaks it.
    assert not stage.satisfied(poses, velocity, out + np.array([[1e-3, 0.0, 0.0]]), np.zeros((1, 2)))


def test_two_robots_driving_at_each_other_both_brake() -> None:
    stage = Stage(HOLO, 2, [])
    poses = np.array([[-0.8, 0.0, 0.0], [0.8, 0.0, math.pi]])   # facing each other
    velocity = np.array([[0.4, 0.0, 0.0], [0.4, 0.0, 0.0]])
    result, out = stage(poses, velocity, velocity.copy(), np.zeros((0, 2)))
    assert result == FILTERED
    assert out[0, 0] < 0.4
    assert out[1, 0] < 0.4
    assert out[0, 0] == pytest.approx(out[1, 0], abs=1e-9)      # symmetric
    assert stage.satisfied(poses, velocity, out, np.zeros((0, 2)))


def test_robot_robot_constraints_can_be_switched_off() -> None:
    stage = Stage(HOLO, 2, [], robots=False)
    poses = np.array([[-0.6, 0.0, 0.0], [0.6, 0.0, math.pi]])
    velocity = np.array([[0.4, 0.0, 0.0], [0.4, 0.0, 0.0]])
    assert stage(poses, velocity, velocity.copy(), np.zeros((0, 2)))[0] == NOMINAL
    off = Stage(HOLO, 2, [FIELD], enabled=False)
    assert off(poses, velocity, velocity.copy(), np.zeros((1, 2)))[0] == NOMINAL


def test_no_safe_command_is_reported_and_the_least_unsafe_one_returned() -> None:
    # Robot 1 between two obstacles closing on it faster than it can move: no command is safe.
    stage = Stage(HOLO, 1, [FIELD, FIELD])
    poses, velocity = np.array([[0.0, 0.0, 0.0]]), np.zeros((1, 3))
    centers = np.array([[-0.75, 0.0], [0.75, 0.0]])
    result, out = stage(poses, velocity, np.array([[0.5, 0.0, 0.0]]), centers,
                        np.array([[0.4, 0.0], [-0.4, 0.0]]))
    assert result == INFEASIBLE
    assert np.all(np.isfinite(out))
    assert abs(out[0, 0]) <= HOLO.max_acceleration * DT + 1e-9   # within its limits: it cannot do more
    assert abs(out[0, 0]) < 0.5                              # and not the nominal that drives into one


def test_where_no_command_is_safe_only_the_constraints_that_cannot_hold_are_broken() -> None:
    # Robot 1 between two obstacles closing on it faster than it can move: no command is safe. Robot 2,
    # far from it, drives at a third obstacle: its constraint can hold, and it gets the command it would
    # get alone (a common relaxation of every constraint would let it close in too).
    stage = Stage(HOLO, 2, [FIELD, FIELD, FIELD])
    poses, velocity = np.array([[0.0, 0.0, 0.0], [8.7, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.0], [0.35, 0, 0]])
    centers = np.array([[-0.75, 0.0], [0.75, 0.0], [10.0, 0.0]])
    result, out = stage(poses, velocity, np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]), centers,
                        np.array([[0.4, 0.0], [-0.4, 0.0], [0.0, 0.0]]))
    assert result == INFEASIBLE
    alone = Stage(HOLO, 1, [FIELD])
    result, by_itself = alone(poses[1:], velocity[1:], np.array([[0.5, 0.0, 0.0]]), centers[2:])
    assert result == FILTERED
    assert by_itself[0, 0] < 0.5 - 0.05                     # the filter slows it down ...
    assert_close(out[1], by_itself[0], atol=1e-6)            # ... as much in the crowd as alone


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-math.pi, math.pi)), min_size=3,
                max_size=3),
       st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-2.0, 2.0)), min_size=3, max_size=3),
       st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-2.0, 2.0)), min_size=3, max_size=3),
       st.tuples(st.floats(-3, 3), st.floats(-3, 3)), st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
       st.booleans())
# Found in CI: two coincident robots and a third beside them give more binding rows than variables; the
# solver must not let its active set outgrow them (it wrote past its arrays, and the process aborted).
@example([(-1.0, 0.0, 0.0), (-1.0, 0.0, 1.0), (-0.5, 5.960464477539063e-08, 0.0)], [(0.0, 0.0)] * 3,
         [(0.0, 0.0)] * 3, (0.0, 0.0), (0.0, 0.0), True)
# Found by hypothesis: two coincident robots beside an obstacle; the active set grew ill-conditioned and the
# solver said "solved" for a point 1e11 m/s off its active rows, and the filter commanded it.
@example([(0.0, 0.0, 1e-06), (1.0, 0.0, 1.0), (0.0, 0.0, 1e-06)], [(0.0, 0.0), (0.0, 0.0), (0.0, 1.5)],
         [(0.0, 0.0)] * 3, (0.0, 1.0), (0.0, 0.0), False)
def test_the_filter_meets_every_constraint_when_it_can_and_never_returns_nan(
        poses: list[tuple[float, float, float]], now: list[tuple[float, float]],
        nominal: list[tuple[float, float]], center: tuple[float, float], center_velocity: tuple[float, float],
        holonomic: bool) -> None:
    robots = HOLO if holonomic else DIFF
    stage = Stage(robots, 3, [FIELD])
    P = np.array(poses)
    velocity = np.array([[v, 0.0, w] for v, w in now])
    if holonomic:
        velocity = np.array([[v, w / 4.0, 0.0] for v, w in now])
    velocity = velocity.copy()
    limit_commands(velocity.copy(), velocity, robots.limits(), 1e9)   # a velocity within the limits
    body = np.array([[v, 0.0, w] for v, w in nominal])
    if holonomic:
        body = np.array([[v, w / 4.0, 0.0] for v, w in nominal])
    centers, cv = np.array([center]), np.array([center_velocity])
    result, out = stage(P, velocity, body, centers, cv)
    assert np.all(np.isfinite(out))
    if result == NOMINAL:
        assert out.tolist() == body.tolist()
    if result in (NOMINAL, FILTERED):  # what the robots reach from the command within their limits is safe
        assert stage.satisfied(P, velocity, out, centers, cv)


def test_coincident_robots_and_a_robot_on_an_obstacle_give_finite_commands() -> None:
    for robots in (DIFF, HOLO):
        stage = Stage(robots, 2, [FIELD])
        poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        _, out = stage(poses, np.zeros((2, 3)), np.array([[0.3, 0.0, 0.5], [0.2, 0.0, -0.4]]),
                       np.zeros((1, 2)))
        assert np.all(np.isfinite(out))


@settings(max_examples=100, deadline=None)
@given(st.floats(-1.6, -1.0), st.floats(0.0, 0.5), st.floats(-1e-4, 1e-4))
def test_the_filter_is_continuous_in_its_inputs(x: float, v: float, dx: float) -> None:
    stage = Stage(DIFF, 1, [FIELD])
    body = np.array([[0.5, 0.0, 0.3]])
    velocity = np.array([[v, 0.0, 0.2]])
    _, a = stage(np.array([[x, 0.05, 0.0]]), velocity, body, np.zeros((1, 2)))
    _, b = stage(np.array([[x + dx, 0.05, 0.0]]), velocity, body, np.zeros((1, 2)))
    # What the robot reaches is continuous (a nominal command beyond its acceleration and the filtered one
    # at the acceleration limit reach the same velocity: hypothesis found a 0.31 m/s jump of the commands).
    reach_a, reach_b = velocity.copy(), velocity.copy()
    limit_commands(a, reach_a, DIFF.limits(), DT)
    limit_commands(b, reach_b, DIFF.limits(), DT)
    # The solver's tolerance is on the steered point's velocity (v, offset·ω): ω carries it over the offset.
    assert np.max(np.abs(reach_a - reach_b)) <= 200 * abs(dx) + 2 * TOLERANCE / SafetyParams().offset


# -- parameters ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "field"), [
    ({"margin": -0.1}, "margin"), ({"offset": 0.0}, "offset"), ({"rate": 0.0}, "rate"),
    ({"deceleration": 1.0}, "deceleration"), ({"deceleration": 0.0}, "deceleration"),
    ({"enabled": "yes"}, "enabled")])
def test_safety_params_validation(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ParameterError, match=f"^{field}: expected"):
        SafetyParams(**kwargs)  # type: ignore[arg-type]


def test_safety_model_of_holonomic_robots_steers_their_centres() -> None:
    model = model_of(HOLO)
    assert model.offset == 0.0
    assert model.braking == pytest.approx(HOLO.max_acceleration * OCTAGON)
    assert model.contact == pytest.approx(2 * HOLO.radius + SafetyParams().margin)
    assert TOLERANCE < 1e-6
