"""One tick of the cluster-space controller of Fig. 2, in named stages (kernels).

Measurements in, robot commands out. :func:`step` runs, for one episode ``b`` of a batch:

1. :func:`estimate` — the pose observer, the target and obstacle filters, and the measurements' ages
   (a lost measurement is *held*: the estimators predict through it; a too old one makes the controller
   *stop* the robots);
2. :func:`configuration` — the cluster state C of the estimated robot poses, and whether they are
   singular;
3. :func:`take_origin` — where and when a move's path starts, when it starts from the measurement (a live
   controller's); :func:`target` — the filtered target, latency compensated;
4. the profile manager (:func:`clusterspace.missions.profiles.desired`, Table I), :func:`override` (the
   desired variables a pilot owns), :func:`centers` (the bodies' estimates), the reshape stage
   (:func:`clusterspace.reshape.reference`: the formation turned and scaled to pass what it cannot pass
   as it is) and :func:`errors` (from that reference);
5. the PID (:func:`clusterspace.control.pid.pid`), frozen while saturated or avoiding;
6. :func:`robot_velocities` — the inverse Jacobian, scaled down near singularities (κ_F);
7. :func:`clusterspace.avoidance.fields` — the eq. 27-30 pushes;
8. :func:`saturate` — one scale for the whole cluster command, so the formation is preserved, then the
   pushes;
9. :func:`clusterspace.avoidance.stall` — local-minimum detection and escape;
10. :func:`commands` — the inner heading loop and the robots' speed and turn limits;
11. :func:`clusterspace.safety.filter_commands` — the joint safety filter (bodies apart, robots out of the
    avoidance regions, within the robots' limits), and how much it changed the commands
    (``Tick.safety_change``, :func:`clusterspace.safety.command_change`);
12. :func:`halt` — zero commands when the measurements are stale or the configuration singular, and
    :func:`stopped` when a stop is requested. The commands are what is sent (``State.sent``): the next
    tick's observer applies the robots' limits to them once, for the velocity it predicts the robots with
    and the safety filter starts from.

The pilot's hook (``clusterspace pilot``, :meth:`~clusterspace.control.controller.ClusterController.override`
and ``stop``) is two inputs of :class:`Tick`: ``override`` (B, 3n) marks the cluster variables whose desired
value and rate come from ``override_desired`` and ``override_velocity`` instead of the profile, and
``stop`` (B,) zeroes every command (status ``stopped``) and pauses the PID. Both are False unless set.

:class:`Model` holds what is constant over a run, :class:`State` what the controller remembers per episode
and :class:`Tick` its inputs, outputs and scratch; each has a leading axis of episodes. :func:`build`
makes all three for a mission.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace._jit import kernel, threads
from clusterspace.angles import wrap
from clusterspace.avoidance import FieldModel, ObstacleField, field_rows, fields, stall
from clusterspace.clusters import ClusterDefinition, abi
from clusterspace.control.pid import PIDModel, formation_scale, pid, pid_model, pid_restart
from clusterspace.missions import Mission
from clusterspace.missions.profiles import ProfileModel, desired, profile_model
from clusterspace.reshape import ReshapeModel, due, reference, reshape_model
from clusterspace.robots import Limits, heading_loop, limit_speed
from clusterspace.safety import (
    INFEASIBLE,
    NOMINAL,
    SafetyModel,
    Workspace,
    barrier_count,
    command_change,
    contact,
    crowding,
    filter_commands,
    row_count,
    safety_model,
    workspace,
)
from clusterspace.scalars import copy2, fill2, scale_to
from clusterspace.sensing.filters import (
    REJECT,
    RESTART,
    ObserverModel,
    TargetModel,
    filter_gate,
    observe,
    observer_model,
    target_model,
    target_moving,
    target_predict,
    target_update,
)
from clusterspace.status import HELD, NEAR_SINGULAR, OK, SINGULAR, STALE, STALLED, STOPPED, UNSAFE

__all__ = ["Model", "State", "Tick", "build", "restart_path", "set_override", "step"]

Array = NDArray[np.float64]
Bools = NDArray[np.bool_]


class Model(NamedTuple):
    """What the controller of a mission reads, constant over a run."""

    kin: abi.Kinematics
    limits: Limits
    dt: float                      # s, the control period
    latency: float                 # s, the tracker latency the estimates are extrapolated by
    stale_timeout: float           # s
    observer: ObserverModel
    target: TargetModel
    pid: PIDModel
    profile: ProfileModel
    fields: FieldModel
    reshape: ReshapeModel
    safety: SafetyModel
    condition_threshold: float
    has_target: bool
    target_field: bool             # the target has an avoidance field (the first of fields.fields)


class State(NamedTuple):
    """What the controller remembers, per episode (leading axis B)."""

    estimate: Array                # (B, n, 3) pose observer
    estimate_velocity: Array       # (B, n, 3) the body velocities it predicts the robots have now
    estimate_history: Array        # (B, lag + 1, n, 3) its past estimates (a ring)
    estimate_newest: NDArray[np.int64]  # (B,) the ring's newest entry
    estimated: Bools               # (B, n) robots measured at least once
    sent: Array                    # (B, n, 3) the last body commands, as sent
    pose_age: Array                # (B, n) s since each robot was last measured
    target_age: Array              # (B,) s since the target was
    obstacle_age: Array            # (B, k) s since each obstacle was
    filter_x: Array                # (B, 1 + k, 4) target (0) and obstacle filters
    filter_P: Array                # (B, 1 + k, 4, 4)
    filter_bias: Array             # (B, 1 + k, 2)
    filtered: Bools                # (B, 1 + k) filters started
    integral: Array                # (B, 3n) PID
    previous: Array                # (B, 3n)
    derivative: Array              # (B, 3n)
    started: Bools                 # (B,) the PID ran at the last tick
    saturated: Bools               # (B,) the last command was scaled down
    avoiding: Bools                # (B,) a robot was inside a detection region
    orientation: Array             # (B, 1) held θc of the oriented escort
    origin: Array                  # (B, 3) where a move's path starts (xc, yc, θc) ...
    origin_time: Array             # (B,) ... and when (s): its path's time runs from then
    origin_pending: Bools          # (B,) the origin is still to be measured (:func:`take_origin`)
    goal: Array                    # (B, 3) per-episode move goals
    trail: Array                   # (B, W, n, 2) positions over the stall window
    escaping: Array                # (B, n) the side a robot goes round an obstacle (+1/-1; 0: it does not)
    escape_time: Array             # (B, n) s it has gone round on that side
    turning: Array                 # (B, n) the way a stalled robot turns (+1/-1; 0: either)
    trail_index: NDArray[np.int64]  # (B,) its oldest entry
    reshape_applied: Array         # (B, 2) the formation's turn (rad) and scale now (reshape.reference)
    reshape_chosen: Array          # (B, 2) ... and the last ones chosen
    reshape_clock: Array           # (B, 1) ticks to the next choice
    reshape_rate: Array            # (B, 3) the smoothed rates of (xc, yc, θc) it predicts with


class Tick(NamedTuple):
    """A tick's inputs, outputs and scratch, per episode (leading axis B), but the scratch of the kinematics
    and the safety filter: per slot (leading axis S, at most B: one for each thread that steps episodes at
    the same time, :func:`clusterspace._jit.split`)."""

    robots: Array                  # (B, n, 3) measured poses (NaN: lost) — inputs
    target_measured: Array         # (B, 2)
    obstacles: Array               # (B, k, 2)
    override: Bools                # (B, 3n) desired variables set by a pilot, not the profile ...
    override_desired: Array        # (B, 3n) ... their desired values ...
    override_velocity: Array       # (B, 3n) ... and rates
    stop: Bools                    # (B,) a stop request: zero commands
    desired: Array                 # (B, 3n) desired cluster state — outputs
    desired_velocity: Array        # (B, 3n)
    reference: Array               # (B, 3n) what the PID tracks: the desired state reshaped ...
    reference_velocity: Array      # (B, 3n) ... and its rate
    reshaped: Bools                # (B,) the reference differs from the desired state
    target_estimate: Array         # (B, 4) filtered target (x, y, vx, vy) now
    body: Array                    # (B, n, 3) commands (v_forward, v_lateral, ω)
    world: Array                   # (B, n, 3) the world velocities behind them
    cluster: Array                 # (B, 3n) estimated cluster state (NaN where singular)
    stalled: Bools                 # (B, n)
    status: NDArray[np.int8]       # (B,)
    condition: Array               # (B,) κ_F
    poses: Array                   # (B, n, 3) scratch: the estimated poses (NaN: never measured)
    R: Array                       # (B, 3n)
    error: Array                   # (B, 3n)
    command: Array                 # (B, 3n) the PID's cluster velocity
    rdot: Array                    # (B, 3n) robot velocities from J⁻¹
    goal: Array                    # (B, 3n) robot poses of the desired state (the reference, for the stall)
    places: Array                  # (B, n, 2) scratch of the reshape stage
    push: Array                    # (B, n, 2)
    crowd: Array                   # (B, n, 2) away from the robots crowding each one (avoidance.fields)
    near: Bools                    # (B, n)
    centers: Array                 # (B, F, 2) field centres
    center_velocity: Array         # (B, F, 2)
    center_course: Array           # (B, F, 2) ... the same where the filter knows the body moves, else 0
    fresh: Bools                   # (B, n)
    update: Bools                  # (B, n)
    work: Array                    # (S, abi.work_size) the kinematics' scratch, per slot (S: see step)
    guard: NDArray[np.int8]        # (B,) what the safety filter did (safety.NOMINAL, FILTERED, INFEASIBLE)
    safety_change: Array           # (B,) m/s: how much it changed the commands (safety.command_change)
    nominal: Array                 # (B, n, 3) scratch: the commands before the filter
    safety: Workspace              # the safety filter's scratch, per slot


def build(mission: Mission, definition: ClusterDefinition, batch: int, initial_poses: Array,
          goals: Array | None = None, *, measured_origin: bool = False) -> tuple[Model, State, Tick]:
    """The controller of ``mission`` for ``batch`` episodes starting at ``initial_poses (B, n, 3)`` (the
    origin of a move at time 0), with per-episode move ``goals (B, 3)`` or the mission's. With
    ``measured_origin`` a move's path starts instead where and when the robots are first measured
    (:func:`take_origin`): what a live controller does, whose robots stand where they stand."""
    n, size, k = definition.n_robots, definition.size, len(mission.obstacles)
    tracker, control, avoidance = mission.tracker, mission.control, mission.avoidance
    dt = tracker.period
    holonomic = mission.robots.model == "holonomic"
    observer = observer_model(control.estimator_time_constant, dt, tracker.latency,
                              max_speed=mission.robots.max_speed, noise=tracker.position_noise,
                              stale=tracker.stale_timeout)
    target_field = mission.target is not None and avoidance.target is not None
    field_list = (([cast(ObstacleField, avoidance.target)] if target_field else [])
                  + [ob.field for ob in mission.obstacles])
    model = Model(
        kin=definition.kinematics, limits=mission.robots.limits(), dt=dt, latency=tracker.latency,
        stale_timeout=tracker.stale_timeout, observer=observer,
        target=target_model(control.target_process_noise, tracker.position_noise, control.manoeuvre_window,
                            control.manoeuvre_threshold, control.manoeuvre_speed, control.motion_sigmas, dt,
                            gate_speed=control.gate_speed, stale=tracker.stale_timeout),
        pid=pid_model(control, definition.variables, definition.shape_variables, n, holonomic, dt,
                      definition.angular),
        profile=profile_model(mission.mission, definition, goals is not None),
        fields=FieldModel(
            fields=field_rows(field_list), robot_field=field_rows([avoidance.robots])[0] if avoidance.robots
            else np.zeros(4), has_robot_field=avoidance.robots is not None, gain_x=avoidance.gain[0],
            gain_y=avoidance.gain[1], escape=avoidance.escape, stall_fraction=avoidance.stall_fraction,
            stall_distance=avoidance.stall_distance, escape_speed=avoidance.escape_speed,
            crowd=crowding(mission.safety, mission.robots.radius, holonomic)),
        reshape=reshape_model(mission.reshape, definition,
                              np.asarray(initial_poses, dtype=np.float64).reshape(batch, size)[0],
                              field_rows(field_list), target_field,
                              contact(mission.safety, mission.robots.radius, holonomic),
                              0.0 if holonomic else mission.safety.offset, mission.safety.margin, dt),
        safety=safety_model(mission.safety, mission.robots.radius, mission.robots.limits(), dt),
        condition_threshold=control.condition_threshold, has_target=mission.target is not None,
        target_field=target_field)
    window = max(1, round(avoidance.stall_time / dt))
    origin = np.zeros((batch, 3))
    if not mission.mission.kind.follows_target:   # a move's path starts where the cluster does
        poses = np.asarray(initial_poses, dtype=np.float64).reshape(batch, size)
        origin = definition.raw_forward(poses)[:, :3]
    state = State(
        estimate=np.zeros((batch, n, 3)), estimate_velocity=np.zeros((batch, n, 3)),
        estimate_history=np.zeros((batch, observer.lag + 1, n, 3)),
        estimate_newest=np.zeros(batch, dtype=np.int64), estimated=np.zeros((batch, n), dtype=bool),
        sent=np.zeros((batch, n, 3)), pose_age=np.full((batch, n), np.inf),
        target_age=np.full(batch, np.inf), obstacle_age=np.full((batch, k), np.inf),
        filter_x=np.zeros((batch, 1 + k, 4)), filter_P=np.zeros((batch, 1 + k, 4, 4)),
        filter_bias=np.zeros((batch, 1 + k, 2)), filtered=np.zeros((batch, 1 + k), dtype=bool),
        integral=np.zeros((batch, size)), previous=np.zeros((batch, size)),
        derivative=np.zeros((batch, size)),
        started=np.zeros(batch, dtype=bool), saturated=np.zeros(batch, dtype=bool),
        avoiding=np.zeros(batch, dtype=bool), orientation=np.full((batch, 1), mission.mission.orientation),
        origin=np.ascontiguousarray(origin), origin_time=np.zeros(batch),
        origin_pending=np.full(batch, measured_origin),
        goal=np.zeros((batch, 3)) if goals is None else np.array(goals, dtype=np.float64).reshape(batch, 3),
        trail=np.full((batch, window, n, 2), np.nan), trail_index=np.zeros(batch, dtype=np.int64),
        escaping=np.zeros((batch, n)), escape_time=np.zeros((batch, n)), turning=np.zeros((batch, n)),
        reshape_applied=np.tile([0.0, 1.0], (batch, 1)), reshape_chosen=np.tile([0.0, 1.0], (batch, 1)),
        reshape_clock=np.zeros((batch, 1)), reshape_rate=np.zeros((batch, 3)))
    count = len(field_list)
    rows = row_count(n, count, mission.safety.robots, holonomic)
    slots = min(batch, threads())

    def z(*shape: int) -> Array:
        return np.zeros((batch, *shape))

    def flags(*shape: int) -> Bools:
        return np.zeros((batch, *shape), dtype=bool)

    tick = Tick(
        robots=z(n, 3), target_measured=z(2), obstacles=z(k, 2), override=flags(size),
        override_desired=z(size), override_velocity=z(size), stop=flags(), desired=z(size),
        desired_velocity=z(size), reference=z(size), reference_velocity=z(size), reshaped=flags(),
        target_estimate=z(4), body=z(n, 3), world=z(n, 3), cluster=z(size), stalled=flags(n),
        status=np.zeros(batch, dtype=np.int8), condition=z(), poses=z(n, 3), R=z(size), error=z(size),
        command=z(size), rdot=z(size), goal=z(size), places=z(n, 2), push=z(n, 2), crowd=z(n, 2),
        near=flags(n),
        centers=z(count, 2),
        center_velocity=z(count, 2), center_course=z(count, 2), fresh=flags(n), update=flags(n),
        work=np.zeros((slots, abi.work_size(size))), guard=np.zeros(batch, dtype=np.int8),
        safety_change=z(), nominal=z(n, 3),
        safety=workspace(slots, n, rows, barrier_count(n, count, mission.safety.robots)))
    return model, state, tick


def set_override(io: Tick, owned: ArrayLike, desired: ArrayLike, velocity: ArrayLike, b: int = 0,
                 variables: Sequence[str] = ()) -> None:
    """Set the pilot's hook of episode ``b`` for the next ticks: the cluster variables where ``owned (3n,)``
    is True take their desired value and rate from ``desired (3n,)`` and ``velocity (3n,)`` (finite where
    owned); an all-False ``owned`` gives every variable back to the profile. ValueError on a bad shape
    (naming ``variables``, the cluster's, when given) or a non-finite owned value."""
    size = io.override.shape[1]
    mask = np.asarray(owned, dtype=bool)
    values = np.asarray(desired, dtype=np.float64)
    rates = np.asarray(velocity, dtype=np.float64)
    order = f" ordered ({', '.join(variables)})" if variables else ""
    for name, array in (("owned", mask), ("desired", values), ("velocity", rates)):
        if array.shape != (size,):
            raise ValueError(f"override: {name} must have shape (3n,) = ({size},){order}, got {array.shape}")
    if not (np.all(np.isfinite(values[mask])) and np.all(np.isfinite(rates[mask]))):
        raise ValueError("override: the desired values and rates of the owned variables must be finite")
    io.override_desired[b] = np.where(mask, values, 0.0)
    io.override_velocity[b] = np.where(mask, rates, 0.0)
    io.override[b] = mask


def restart_path(st: State, b: int = 0) -> None:
    """Start episode ``b``'s move path again from where its robots are next measured: the next tick at
    which every robot is measured takes the origin and the time the path runs from (:func:`take_origin`).
    No effect on other mission types, whose profiles have no origin."""
    st.origin_pending[b] = True


# -- the stages ------------------------------------------------------------------------------------

@kernel(inline=True)
def estimate(b: int, model: Model, st: State, io: Tick) -> bool:
    """Observer, filters and measurement ages; returns whether any robot's or the target's measurement was
    lost (or dropped as an outlier) this tick. A robot whose estimate starts (or starts again) restarts
    the PID: its memory is of errors of a configuration that was not there."""
    dt = model.dt
    st.estimate_newest[b] = observe(st.estimate[b], st.estimate_velocity[b], st.estimate_history[b],
                                    st.estimated[b], st.estimate_newest[b], io.robots[b], st.sent[b],
                                    io.fresh[b], io.update[b], model.limits, model.observer, dt,
                                    st.pose_age[b])
    lost_any = False
    for i in range(io.fresh.shape[1]):
        lost_any = lost_any or not io.fresh[b, i]
        st.pose_age[b, i] = 0.0 if io.fresh[b, i] else st.pose_age[b, i] + dt
        if io.fresh[b, i] and not io.update[b, i]:
            pid_restart(st.integral[b], st.previous[b], st.derivative[b])
            st.started[b] = False
    q = model.target.q
    for j in range(1 + io.obstacles.shape[1]):   # the target (0, when the mission has one), the obstacles
        if j == 0 and not model.has_target:
            continue
        z0 = io.target_measured[b, 0] if j == 0 else io.obstacles[b, j - 1, 0]
        z1 = io.target_measured[b, 1] if j == 0 else io.obstacles[b, j - 1, 1]
        age = st.target_age[b] if j == 0 else st.obstacle_age[b, j - 1]
        target_predict(st.filter_x[b, j], st.filter_P[b, j], dt, q)
        seen = math.isfinite(z0) and math.isfinite(z1)
        if seen:
            verdict = filter_gate(st.filter_x[b, j], st.filter_P[b, j], st.filtered[b, j], z0, z1, age, dt,
                                  model.target)
            if verdict == RESTART:
                st.filtered[b, j] = False   # the update starts the filter again from this measurement
            seen = verdict != REJECT
        if seen:
            st.filtered[b, j] = target_update(st.filter_x[b, j], st.filter_P[b, j], st.filter_bias[b, j],
                                              st.filtered[b, j], z0, z1, model.target)
        if j == 0:
            lost_any = lost_any or not seen
            st.target_age[b] = 0.0 if seen else age + dt
        else:
            st.obstacle_age[b, j - 1] = 0.0 if seen else age + dt
    return lost_any


@kernel(inline=True)
def configuration(b: int, model: Model, st: State, io: Tick) -> bool:
    """The estimated poses (NaN for robots never measured), their robot-space vector R (0 where NaN) and
    cluster state C (angles wrapped); returns whether R is singular."""
    poses, R, C = io.poses[b], io.R[b], io.cluster[b]
    for i in range(poses.shape[0]):
        for c in range(3):
            poses[i, c] = st.estimate[b, i, c] if st.estimated[b, i] else math.nan
            R[3 * i + c] = poses[i, c] if math.isfinite(poses[i, c]) else 0.0
    singular = abi.robot_singular(model.kin, R) != 0
    abi.forward(model.kin, R, C)
    for j in range(C.shape[0]):
        if model.pid.angular[j]:
            C[j] = wrap(C[j])
    return singular


@kernel(inline=True)
def take_origin(b: int, t: float, model: Model, st: State, io: Tick, singular: bool) -> None:
    """A move's origin from the measurement: while ``st.origin_pending``, the first tick at which every
    robot's estimate is current (measured within ``stale_timeout``) and not singular sets ``st.origin`` to
    the estimated (xc, yc, θc) and ``st.origin_time`` to ``t``: the path starts where the cluster stands,
    then."""
    if not st.origin_pending[b] or singular:
        return
    for i in range(st.pose_age.shape[1]):
        if not (st.estimated[b, i] and st.pose_age[b, i] <= model.stale_timeout):
            return
    C, origin = io.cluster[b], st.origin[b]
    origin[0], origin[1], origin[2] = C[0], C[1], C[2]
    st.origin_time[b] = t
    st.origin_pending[b] = False


@kernel(inline=True)
def target(b: int, model: Model, st: State, io: Tick) -> tuple[float, float, float, float, bool]:
    """The target's filtered position extrapolated by the latency, its velocity, and whether it is known
    to move; also written to ``io.target_estimate``."""
    x = st.filter_x[b, 0]
    px, py, vx, vy = x[0] + model.latency * x[2], x[1] + model.latency * x[3], x[2], x[3]
    out = io.target_estimate[b]
    out[0], out[1], out[2], out[3] = px, py, vx, vy
    moving = target_moving(x, st.filter_P[b, 0], st.filtered[b, 0], model.target.motion_sigmas)
    return px, py, vx, vy, moving


@kernel(inline=True)
def override(b: int, io: Tick) -> None:
    """The pilot's hook: the desired values and rates of the variables marked in ``io.override`` replace
    the profile's."""
    Cd, Cdot = io.desired[b], io.desired_velocity[b]
    for j in range(Cd.shape[0]):
        if io.override[b, j]:
            Cd[j] = io.override_desired[b, j]
            Cdot[j] = io.override_velocity[b, j]


@kernel(inline=True)
def errors(b: int, model: Model, io: Tick) -> None:
    """``error = C_r - C`` from the reference C_r (angles wrapped); for differential drive the φi are not
    regulated (their error and feed-forward, desired and reference, are zero)."""
    Cr, C, error = io.reference[b], io.cluster[b], io.error[b]
    for j in range(C.shape[0]):
        error[j] = Cr[j] - C[j]
        if model.pid.angular[j]:
            error[j] = wrap(error[j])
    if not model.limits.holonomic:
        for i in range(io.poses.shape[1]):
            error[3 + i] = 0.0
            io.desired_velocity[b, 3 + i] = 0.0
            io.reference_velocity[b, 3 + i] = 0.0


@kernel(inline=True)
def robot_velocities(b: int, slot: int, model: Model, io: Tick) -> tuple[float, bool]:
    """``rdot = J⁻¹ · command``, scaled by ``condition_threshold / κ_F`` when κ_F exceeds the threshold;
    returns κ_F and whether it did."""
    rdot = io.rdot[b]
    condition = abi.robot_velocity(model.kin, io.R[b], io.cluster[b], io.command[b], rdot, io.work[slot])
    threshold = model.condition_threshold
    if condition > threshold:
        factor = threshold / condition
        for j in range(rdot.shape[0]):
            rdot[j] = rdot[j] * factor
        return condition, True
    return condition, False


@kernel(inline=True)
def centers(b: int, model: Model, st: State, io: Tick, px: float, py: float, vx: float, vy: float) -> None:
    """The field centres and their velocities: the target's (if it has a field), then the obstacles'
    latency-compensated estimates (NaN where an obstacle was never measured); and their courses, the
    velocities where the filter knows the body moves (its speed beyond ``control.motion_sigmas`` of its
    uncertainty) and zero where it does not (when the reshape stage is on)."""
    out, velocity, course = io.centers[b], io.center_velocity[b], io.center_course[b]
    m = 0
    if model.target_field:
        out[0, 0], out[0, 1], velocity[0, 0], velocity[0, 1] = px, py, vx, vy
        m = 1
    for j in range(io.obstacles.shape[1]):
        xo = st.filter_x[b, j + 1]
        if st.filtered[b, j + 1]:
            out[m + j, 0] = xo[0] + model.latency * xo[2]
            out[m + j, 1] = xo[1] + model.latency * xo[3]
            velocity[m + j, 0], velocity[m + j, 1] = xo[2], xo[3]
        else:
            out[m + j, 0], out[m + j, 1] = math.nan, math.nan
            velocity[m + j, 0], velocity[m + j, 1] = 0.0, 0.0
    for j in range(out.shape[0] if model.reshape.enabled else 0):   # only the reshape stage reads them
        f = j + 1 - m   # its filter: the target's is 0, obstacle o's is o + 1
        moving = target_moving(st.filter_x[b, f], st.filter_P[b, f], st.filtered[b, f],
                               model.target.motion_sigmas)
        course[j, 0] = velocity[j, 0] if moving else 0.0
        course[j, 1] = velocity[j, 1] if moving else 0.0


@kernel(inline=True)
def saturate(b: int, model: Model, io: Tick) -> bool:
    """The world velocities ``s·(J⁻¹ u) + push``: the one formation-preserving scale ``s`` of the cluster
    command, then each robot's push, the sum capped at the top speed (keeping its direction); returns
    whether the cluster command was scaled down."""
    limits = model.limits
    rdot, push, world = io.rdot[b], io.push[b], io.world[b]
    scale = formation_scale(rdot, limits.max_speed, limits.max_turn_rate, limits.holonomic)
    for i in range(world.shape[0]):
        world[i, 0], world[i, 1] = scale_to(scale * rdot[3 * i] + push[i, 0],
                                            scale * rdot[3 * i + 1] + push[i, 1], limits.max_speed)
        world[i, 2] = scale * rdot[3 * i + 2]
    return scale < 1.0 - 1e-9


@kernel(inline=True)
def commands(b: int, model: Model, st: State, io: Tick) -> None:
    """World velocities to body commands: the inner heading loop (turning the way a stalled robot keeps)
    and the robots' speed and turn limits."""
    limits = model.limits
    world, body, poses = io.world[b], io.body[b], io.poses[b]
    for i in range(world.shape[0]):
        v, lateral, omega = heading_loop(poses[i, 2], world[i, 0], world[i, 1], world[i, 2], limits,
                                         st.turning[b, i])
        body[i, 0], body[i, 1], body[i, 2] = limit_speed(v, lateral, omega, limits)


@kernel(inline=True)
def halt(b: int, io: Tick, stale: bool, singular: bool, status: int) -> int:
    """Zero commands when stale or singular (a non-finite command counts as singular); returns the
    status."""
    body = io.body[b]
    for i in range(body.shape[0]):
        for c in range(3):
            singular = singular or not math.isfinite(body[i, c])
    if singular and not stale:
        status = SINGULAR
    if stale or singular:
        fill2(body, 0.0)
        fill2(io.world[b], 0.0)
    if singular:
        C = io.cluster[b]
        for j in range(C.shape[0]):
            C[j] = math.nan
    return status


@kernel(inline=True)
def stopped(b: int, io: Tick) -> int:
    """A stop request: zero commands to every robot; returns the status ``stopped``."""
    fill2(io.body[b], 0.0)
    fill2(io.world[b], 0.0)
    return STOPPED


@kernel(inline=True)
def step(b: int, slot: int, t: float, model: Model, st: State, io: Tick) -> None:
    """One control tick at time ``t`` (s) of episode ``b`` from ``io.robots``, ``io.target_measured`` and
    ``io.obstacles``; writes the outputs of :class:`Tick` at ``[b]``. The kinematics and the safety filter
    work in their scratch ``[slot]`` (``io.work``, ``io.safety``): one slot per thread that steps episodes
    at the same time, each tick's use starting afresh."""
    lost_any = estimate(b, model, st, io)
    stale = False
    for i in range(st.pose_age.shape[1]):
        stale = stale or st.pose_age[b, i] > model.stale_timeout
    if model.has_target:
        stale = stale or st.target_age[b] > model.stale_timeout
    status = STALE if stale else (HELD if lost_any else OK)

    singular = configuration(b, model, st, io)
    take_origin(b, t, model, st, io, singular)
    px, py, vx, vy, moving = target(b, model, st, io)
    desired(model.profile, t, model.dt, px, py, vx, vy, moving, st.origin[b], st.origin_time[b], st.goal[b],
            st.orientation[b], io.desired[b], io.desired_velocity[b])
    override(b, io)
    centers(b, model, st, io, px, py, vx, vy)
    search = due(model.reshape, st.reshape_clock[b])
    if search:  # the places of the desired state
        abi.inverse(model.kin, io.desired[b], io.R[b], io.goal[b], io.work[slot])
    io.reshaped[b] = reference(model.reshape, model.dt, search, io.desired[b], io.desired_velocity[b],
                               io.override[b], io.goal[b], io.places[b], io.centers[b], io.center_course[b],
                               model.fields.fields, st.reshape_applied[b], st.reshape_chosen[b],
                               st.reshape_rate[b], io.reference[b], io.reference_velocity[b])
    errors(b, model, io)
    active = not (stale or singular or io.stop[b])
    # The integrator pauses while the command saturates and while any robot is inside an avoidance field
    # (a deliberate deformation, not a steady-state error to integrate away).
    pid(model.pid, io.error[b], io.reference_velocity[b], st.integral[b], st.previous[b], st.derivative[b],
        st.started[b], active, active and not (st.saturated[b] or st.avoiding[b]), model.dt, io.command[b])
    st.started[b] = active  # a paused episode restarts its derivative from zero (no kick)
    if singular:  # no velocities from a singular configuration (it is halted below)
        condition, near_singular = math.inf, False
        for j in range(io.rdot.shape[1]):
            io.rdot[b, j] = 0.0
    else:
        condition, near_singular = robot_velocities(b, slot, model, io)
    if near_singular and status == OK:
        status = NEAR_SINGULAR

    limits = model.limits
    st.avoiding[b] = fields(model.fields, limits.max_speed, io.poses[b], io.centers[b], io.push[b],
                            io.near[b],
                            io.crowd[b])
    st.saturated[b] = saturate(b, model, io)
    crowded = False
    for i in range(io.crowd.shape[1]):
        crowded = crowded or io.crowd[b, i, 0] != 0.0 or io.crowd[b, i, 1] != 0.0
    if st.avoiding[b] or crowded:  # where each robot belongs: the stall detector needs it near or crowded
        abi.inverse(model.kin, io.reference[b], io.R[b], io.goal[b], io.work[slot])
    index = st.trail_index[b]
    if stall(model.fields, limits.max_speed, model.dt, io.poses[b], io.goal[b], io.push[b], io.near[b],
             io.crowd[b], st.trail[b], index, io.world[b], io.stalled[b], st.escaping[b], st.escape_time[b],
             st.turning[b]) and status == OK:
        status = STALLED
    st.trail_index[b] = (index + 1) % st.trail.shape[1]

    commands(b, model, st, io)
    copy2(io.nominal[b], io.body[b])
    guard = filter_commands(model.safety, limits, model.dt, io.poses[b], st.estimate_velocity[b],
                            io.body[b], io.centers[b], io.center_velocity[b], model.fields.fields, io.safety,
                            slot)
    io.guard[b] = guard
    io.safety_change[b] = (0.0 if guard == NOMINAL else
                           command_change(io.nominal[b], io.body[b], model.safety.offset, limits.holonomic))
    if guard == INFEASIBLE and status != STALE:
        status = UNSAFE
    status = halt(b, io, stale, singular, status)
    if io.stop[b]:
        status = stopped(b, io)
    copy2(st.sent[b], io.body[b])
    io.status[b] = status
    io.condition[b] = condition


@kernel()
def step_one(t: float, model: Model, st: State, io: Tick, robots: Array, target_measured: Array,
             obstacles: Array) -> None:
    """:func:`step` of episode 0 from the caller's measurements (what a live loop calls)."""
    copy2(io.robots[0], robots)
    io.target_measured[0, 0], io.target_measured[0, 1] = target_measured[0], target_measured[1]
    copy2(io.obstacles[0], obstacles)
    step(0, 0, t, model, st, io)

