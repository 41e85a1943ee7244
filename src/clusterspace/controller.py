"""The cluster-space controller of Fig. 2: measurements in, robot commands out.

:class:`ClusterController` is what a control loop calls — the simulator at every tick, and a live bridge
to real robots. Per call it

1. holds the last valid measurement of every body and ages it (lost measurements are *held*; too old
   ones make it *stop* the robots);
2. filters the target (constant-velocity Kalman filter) and compensates the tracker latency;
3. asks the profile manager for the desired cluster state and velocity (Table I);
4. runs the cluster-space PID on the wrapped errors and maps the commanded cluster velocity to robot
   velocities with the inverse Jacobian, scaled down near singularities;
5. adds the potential-field avoidance velocities (eqs. 27-30), scales the cluster part so that no robot
   exceeds its limits (the formation is preserved), applies the safety layer, and
6. for differential drive, closes the inner heading loop (φi are not regulated).

Everything broadcasts over a batch of B episodes; one episode is B = 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.avoidance import FieldArray, avoidance_velocity, barrier_speed_limit
from clusterspace.clusters import ClusterDefinition
from clusterspace.control import PIDState, formation_scale, gain_vector, pid_step
from clusterspace.missions import Mission, ProfileState, desired_state
from clusterspace.result import HELD, NEAR_SINGULAR, OK, SINGULAR, STALE, STALLED
from clusterspace.robots import cap_norm, heading_control, limit_speed
from clusterspace.sensing import PoseFilter, TargetFilter

__all__ = ["ClusterController", "ControlOutput"]

Array = NDArray[np.float64]

#: A robot held in a field that covered less than this fraction of the ground its top speed would cover
#: in ``avoidance.stall_time`` is in a local minimum (measured on the randomised safety study of
#: tests/test_obstacles.py: 0.05 left 30 of 200 scenarios short of the goal after 70 s, 0.4 left 7).
STALL_FRACTION = 0.4


@dataclasses.dataclass(frozen=True)
class ControlOutput:
    """One controller step for B episodes."""

    body: Array                 # (B, n, 3) commands (v_forward, v_lateral, ω) to send to the robots
    velocity: Array             # (B, n, 3) the commanded world velocities (ẋ, ẏ, θ̇) behind them
    cluster: Array              # (B, 3n) measured cluster state (NaN where it could not be formed)
    desired: Array              # (B, 3n) desired cluster state
    desired_velocity: Array     # (B, 3n) desired cluster velocity
    target_estimate: Array      # (B, 4) filtered target (x, y, vx, vy) now
    status: NDArray[np.int8]    # (B,) see clusterspace.result.STATUS_NAMES
    condition: Array            # (B,) κ_F = ||J||_F ||J⁻¹||_F at the measured configuration
    stalled: NDArray[np.bool_]  # (B, n) robots held in a local minimum of the avoidance field


class ClusterController:
    """The controller of one mission for ``batch`` episodes, run at the tracker rate.

    ``step`` takes measured robot poses ``(B, n, 3)``, the target's measured position ``(B, 2)`` when the
    mission has a target, and the obstacles' measured positions ``(B, k, 2)`` when it has obstacles;
    entries that are NaN count as lost this tick. ``goals`` ``(B, 3)`` optionally gives each episode its
    own move goal.
    """

    def __init__(self, mission: Mission, batch: int = 1, definition: ClusterDefinition | None = None,
                 *, initial_poses: Array | None = None, goals: Array | None = None) -> None:
        self.mission = mission
        self.definition = definition or mission.definition()
        d = self.definition
        self.batch = batch
        self.dt = mission.tracker.period
        self.n = d.n_robots
        self._self_pair = np.eye(self.n, dtype=bool)[None, :, :, None]   # robot i vs itself
        self.holonomic = mission.robots.model == "holonomic"
        self.gains = gain_vector(mission.control, d.variables, d.shape_variables, self.n, self.holonomic)
        self.angular = d.angular
        self.shape_index = np.array([d.index(v) for v in d.shape_variables], dtype=np.intp)
        self.pid = PIDState.zeros(batch, d.size)
        self.saturated = np.zeros(batch, dtype=bool)
        self.avoiding: NDArray[np.bool_] = np.zeros(batch, dtype=bool)
        self.poses = np.full((batch, self.n, 3), np.nan)
        self.observer = PoseFilter(batch, self.n, mission.robots, self.dt, mission.tracker.latency,
                                   mission.control.estimator_time_constant)
        self.last_body = np.zeros((batch, self.n, 3))
        self.pose_age = np.full((batch, self.n), np.inf)
        self.target_age = np.full(batch, np.inf)
        self.has_target = mission.target is not None
        control = mission.control
        self.target_filter = TargetFilter(batch, control.target_process_noise, mission.tracker.position_noise)
        self.k = len(mission.obstacles)
        self.obstacle_filter = TargetFilter(batch * self.k, control.target_process_noise,
                                            mission.tracker.position_noise)
        self.profile = ProfileState(orientation=np.full(batch, mission.mission.orientation))
        if mission.mission.type == "move":
            start = (np.asarray(mission.initial_poses, dtype=np.float64).reshape(1, -1)
                     if initial_poses is None else np.asarray(initial_poses).reshape(batch, -1))
            origin = d.raw_forward(np.broadcast_to(start, (batch, d.size)))
            self.profile.origin = origin[:, :3].copy()
            self.profile.goal = None if goals is None else np.asarray(goals, dtype=np.float64)
        fields = []
        self.target_field = self.has_target and mission.avoidance.target is not None
        if self.target_field:
            fields.append(mission.avoidance.target)
        fields += [ob.field for ob in mission.obstacles]
        self.fields = FieldArray.stack([f for f in fields if f is not None])
        # Where each robot was over the last stall_time (a ring of estimated positions).
        window = max(1, round(mission.avoidance.stall_time / self.dt))
        self.trail = np.full((window, batch, self.n, 2), np.nan)
        self.trail_index = 0

    # -- measurement bookkeeping -----------------------------------------------------------------
    def _hold(self, robots: Array, target: Array | None, obstacles: Array | None) -> None:
        """Update the pose observer, the target and obstacle filters, and the measurement ages."""
        fresh = np.all(np.isfinite(robots), axis=-1)                   # (B, n)
        self.observer.predict(self.last_body)
        estimate = self.observer.correct(np.where(fresh[..., None], robots, 0.0), fresh)
        self.poses = np.where(self.observer.initialised[..., None], estimate, np.nan)
        self.pose_age = np.where(fresh, 0.0, self.pose_age + self.dt)
        if self.has_target:
            if target is None:
                raise ValueError("this mission has a target: pass its measured position (B, 2)")
            seen = np.all(np.isfinite(target), axis=-1)
            self.target_age = np.where(seen, 0.0, self.target_age + self.dt)
            self.target_filter.predict(self.dt)
            self.target_filter.update(np.where(seen[:, None], target, 0.0), seen)
        if self.k:
            if obstacles is None:
                raise ValueError(f"this mission has {self.k} obstacles: pass their positions (B, k, 2)")
            flat = obstacles.reshape(-1, 2)
            seen = np.all(np.isfinite(flat), axis=-1)
            self.obstacle_filter.predict(self.dt)
            self.obstacle_filter.update(np.where(seen[:, None], flat, 0.0), seen)

    def _centers(self, target_position: Array, target_velocity: Array) -> tuple[Array, Array]:
        """Field centres and their velocities ``(B, m, 2)``: the target (if it has a field), then the
        obstacles (NaN where never seen)."""
        positions = [target_position[:, None, :]] if self.target_field else []
        velocities = [target_velocity[:, None, :]] if self.target_field else []
        if self.k:
            position, velocity = self.obstacle_filter.estimate(self.mission.tracker.latency)
            known = self.obstacle_filter.initialised[:, None]
            positions.append(np.where(known, position, np.nan).reshape(self.batch, self.k, 2))
            velocities.append(np.where(known, velocity, 0.0).reshape(self.batch, self.k, 2))
        if not positions:
            return np.zeros((self.batch, 0, 2)), np.zeros((self.batch, 0, 2))
        return np.concatenate(positions, axis=1), np.concatenate(velocities, axis=1)

    def _avoidance(self, xy: Array, centers: Array, center_velocity: Array
                   ) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
        """Avoidance push ``(B, n, 2)`` and the safety constraints (normals ``(B, n, M, 2)``, bounds
        ``(B, n, M)``) from every field; also whether each robot is inside any detection region.

        The constraints are on the velocity relative to a moving obstacle: ``n·(u - v_obstacle) >= b``,
        i.e. ``n·u >= b + n·v_obstacle``."""
        m = self.mission
        vmax, gain = m.robots.max_speed, m.avoidance.gain
        own = xy[:, :, None, :]                                       # (B, n, 1, 2)
        known = np.all(np.isfinite(centers), axis=-1)[:, None, :]     # (B, 1, m)
        c = np.where(known[..., None], centers[:, None, :, :], 1e9)   # unseen obstacles: far away
        push = avoidance_velocity(own, c, self.fields, gain, vmax)    # (B, n, m, 2)
        normal, bound = barrier_speed_limit(own, c, self.fields, m.avoidance.margin, m.avoidance.barrier_rate)
        near: NDArray[np.bool_] = np.any(np.isfinite(bound), axis=-1)  # -inf: outside detection
        bound = bound + np.sum(normal * center_velocity[:, None, :, :], axis=-1)
        total = push.sum(axis=2)
        robots = m.avoidance.robots
        if robots is not None:
            others = xy[:, None, :, :]                                # (B, 1, n, 2)
            self_pair = self._self_pair
            rpush = avoidance_velocity(own, others, robots, gain, vmax)
            total += np.where(self_pair, 0.0, rpush).sum(axis=2)
            rnormal, rbound = barrier_speed_limit(own, others, robots, m.avoidance.margin,
                                                  m.avoidance.barrier_rate)
            normal = np.concatenate([normal, rnormal], axis=2)
            bound = np.concatenate([bound, np.where(self_pair[..., 0], -np.inf, rbound)], axis=2)
        return cap_norm(total, vmax), normal, bound, near

    def _escape(self, xy: Array, push: Array, world: Array, goal_xy: Array,
                near: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Detect robots held in a local minimum of the field and make them circulate round it.

        A robot inside a detection region that has made almost no ground over the last ``stall_time``
        (net displacement below 40 % of what its top speed would cover) while it is far from its place in
        the formation is stalled; it gets a tangential velocity (the push turned by ±90°, toward the side
        of its goal) of half its top speed until it is free.
        """
        m = self.mission
        vmax = m.robots.max_speed
        window = self.trail.shape[0]
        past = self.trail[self.trail_index].copy()                     # stall_time ago (NaN at first)
        self.trail[self.trail_index] = xy
        self.trail_index = (self.trail_index + 1) % window
        with np.errstate(invalid="ignore"):
            ground = np.hypot(*np.moveaxis(xy - past, -1, 0))
            slow = ground < STALL_FRACTION * vmax * window * self.dt
        to_goal = goal_xy - xy
        far = np.hypot(to_goal[..., 0], to_goal[..., 1]) > 0.5
        stalled: NDArray[np.bool_] = near & far & slow
        if not (m.avoidance.escape and stalled.any()):
            return stalled
        tangent = np.stack([-push[..., 1], push[..., 0]], axis=-1)
        side = np.sign(np.sum(tangent * to_goal, axis=-1))
        side = np.where(side == 0, 1.0, side)
        size = np.maximum(np.hypot(tangent[..., 0], tangent[..., 1]), 1e-300)
        escape = 0.5 * vmax * side[..., None] * tangent / size[..., None]
        world[..., :2] += np.where(stalled[..., None], escape, 0.0)
        return stalled

    def step(self, t: float, robots: Array, target: Array | None = None,
             obstacles: Array | None = None) -> ControlOutput:
        """One control tick at time ``t`` (s) from measurements; see the module docstring."""
        d, m = self.definition, self.mission
        lost_any = ~np.all(np.isfinite(robots), axis=(-1, -2))
        self._hold(robots, target, obstacles)
        if target is not None and self.has_target:
            lost_any |= ~np.all(np.isfinite(target), axis=-1)
        timeout = m.tracker.stale_timeout
        stale = np.any(self.pose_age > timeout, axis=-1)
        if self.has_target:
            stale |= self.target_age > timeout
        status = np.where(lost_any, HELD, OK).astype(np.int8)
        status[stale] = STALE

        R = np.where(np.isfinite(self.poses), self.poses, 0.0).reshape(self.batch, d.size)
        singular = np.zeros(self.batch, dtype=bool)
        for _, mask in d.robot_singularities(R):
            singular |= mask
        C = d.raw_forward(R)
        C[:, self.angular] = wrap(C[:, self.angular])

        position, velocity = self.target_filter.estimate(m.tracker.latency)
        target_estimate = np.concatenate([position, velocity], axis=1)
        moving = self.target_filter.moving()
        Cd, Cd_dot = desired_state(m.mission, self.shape_index, self.n, d.size, t, self.dt, position,
                                   velocity, moving, self.profile)
        error = Cd - C
        error[:, self.angular] = wrap(error[:, self.angular])
        if not self.holonomic:
            error[:, 3:3 + self.n] = 0.0
            Cd_dot = Cd_dot.copy()
            Cd_dot[:, 3:3 + self.n] = 0.0
        active = ~(stale | singular)
        # The integrator pauses while the command saturates and while any robot is inside an avoidance
        # field (a deliberate deformation, not a steady-state error to integrate away).
        cmd = pid_step(self.pid, error, Cd_dot, self.gains, self.angular, self.dt, m.control, active,
                       self.saturated | self.avoiding)

        with np.errstate(all="ignore"):
            Ji = d.raw_inverse_jacobian(C)
            J = d.raw_jacobian(R)
            condition = np.sqrt(np.sum(J * J, axis=(-1, -2)) * np.sum(Ji * Ji, axis=(-1, -2)))
        condition = np.where(np.isfinite(condition), condition, np.inf)
        near_singular = condition > m.control.condition_threshold
        cmd = cmd * np.where(near_singular, m.control.condition_threshold / condition, 1.0)[:, None]
        status[near_singular & (status == OK)] = NEAR_SINGULAR
        with np.errstate(all="ignore"):
            rdot = np.einsum("bij,bj->bi", Ji, cmd).reshape(self.batch, self.n, 3)

        # Avoidance (eqs. 29-30, sign corrected), capped at the robots' top speed.
        vmax = m.robots.max_speed
        xy = self.poses[..., :2]
        push, normal, bound, near = self._avoidance(xy, *self._centers(position, velocity))
        self.avoiding = np.asarray(near.any(axis=-1))

        # One scale for the whole cluster command keeps the formation (docs/missions.md, "Saturation").
        scale = formation_scale(rdot[..., :2], push, vmax)
        if self.holonomic:
            spin = np.max(np.abs(rdot[..., 2]), axis=-1)
            scale = np.minimum(scale, np.where(spin > 0, m.robots.max_turn_rate / np.maximum(spin, 1e-300),
                                               1.0))
        self.saturated = scale < 1.0 - 1e-9
        world = np.empty((self.batch, self.n, 3))
        world[..., :2] = scale[:, None, None] * rdot[..., :2] + push
        world[..., 2] = scale[:, None] * rdot[..., 2]
        if near.any():  # where each robot belongs: only the stall detector needs it, inside a field
            with np.errstate(all="ignore"):
                goal_xy = d.raw_inverse(Cd).reshape(self.batch, self.n, 3)[..., :2]
        else:
            goal_xy = xy
        stalled = self._escape(xy, push, world, goal_xy, near)
        status[stalled.any(axis=-1) & (status == OK)] = STALLED

        if self.holonomic:
            for _ in range(3):  # the safety layer: push velocities back into every half-plane n·u >= b
                along = np.sum(normal * world[:, :, None, :2], axis=-1)
                world[..., :2] += np.sum(np.maximum(bound - along, 0.0)[..., None] * normal, axis=2)
        body = heading_control(self.poses, world, m.robots)
        if not self.holonomic:
            body[..., 0] = _barrier_forward_speed(body[..., 0], self.poses[..., 2], normal, bound)
        body = limit_speed(body, m.robots)

        bad = ~np.all(np.isfinite(body), axis=(-1, -2))
        singular |= bad
        status[singular & ~stale] = SINGULAR
        halt = stale | singular
        body = np.where(halt[:, None, None], 0.0, body)
        world = np.where(halt[:, None, None], 0.0, world)
        C = np.where(singular[:, None], np.nan, C)
        self.last_body = body
        return ControlOutput(body=body, velocity=world, cluster=C, desired=Cd, desired_velocity=Cd_dot,
                             target_estimate=target_estimate, status=status, condition=condition,
                             stalled=stalled)


def _barrier_forward_speed(v: Array, theta: Array, normal: Array, bound: Array) -> Array:
    """A differential-drive robot moves along its heading h, so its velocity is v·h: keep every
    constraint ``v (h·n) >= b`` by clipping v (``(B, n)``; constraints ``(B, n, M)``)."""
    heading = np.stack([np.cos(theta), np.sin(theta)], axis=-1)[:, :, None, :]
    hn = np.sum(heading * normal, axis=-1)
    eps = 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = bound / np.where(np.abs(hn) > eps, hn, 1.0)
    lower = np.max(np.where(hn > eps, ratio, -np.inf), axis=-1, initial=-np.inf)
    upper = np.min(np.where(hn < -eps, ratio, np.inf), axis=-1, initial=np.inf)
    blocked = np.any((np.abs(hn) <= eps) & (bound > 0), axis=-1) | (lower > upper)
    result: Array = np.where(blocked, 0.0, np.clip(v, lower, upper))
    return result
