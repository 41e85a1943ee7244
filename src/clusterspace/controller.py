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
from clusterspace.avoidance import ObstacleField, avoidance_velocity, barrier_speed_limit
from clusterspace.clusters import ClusterDefinition, cluster
from clusterspace.control import PIDState, formation_scale, gain_vector, pid_step
from clusterspace.missions import Mission, ProfileState, desired_state
from clusterspace.robots import heading_control
from clusterspace.sensing import PoseFilter, TargetFilter

__all__ = ["ClusterController", "ControlOutput"]

Array = NDArray[np.float64]

OK, HELD, STALE, NEAR_SINGULAR, SINGULAR = range(5)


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


class ClusterController:
    """The controller of one mission for ``batch`` episodes, run at the tracker rate.

    ``step`` takes measured robot poses ``(B, n, 3)`` and, when the mission has a target, its measured
    position ``(B, 2)``; entries that are NaN count as lost this tick.
    """

    def __init__(self, mission: Mission, batch: int = 1,
                 definition: ClusterDefinition | None = None) -> None:
        self.mission = mission
        self.definition = definition or cluster(mission.cluster)
        d = self.definition
        self.batch = batch
        self.dt = mission.tracker.period
        self.n = d.n_robots
        self.holonomic = mission.robots.model == "holonomic"
        self.gains = gain_vector(mission.control, d.variables, d.shape_variables, self.n, self.holonomic)
        self.angular = d.angular
        self.shape_index = np.array([d.index(v) for v in d.shape_variables], dtype=np.intp)
        self.pid = PIDState.zeros(batch, d.size)
        self.saturated = np.zeros(batch, dtype=bool)
        self.poses = np.full((batch, self.n, 3), np.nan)
        self.observer = PoseFilter(batch, self.n, mission.robots, self.dt, mission.tracker.latency,
                                   mission.control.estimator_time_constant)
        self.last_body = np.zeros((batch, self.n, 3))
        self.pose_age = np.full((batch, self.n), np.inf)
        self.target_age = np.full(batch, np.inf)
        self.has_target = mission.target is not None
        self.target_filter = TargetFilter(batch, mission.control.target_process_noise,
                                          mission.tracker.position_noise)
        self.profile = ProfileState(orientation=np.full(batch, mission.mission.orientation))
        if mission.mission.type == "move":
            start = np.asarray(mission.initial_poses, dtype=np.float64).reshape(1, -1)
            origin = d.raw_forward(np.broadcast_to(start, (batch, d.size)))
            self.profile.origin = origin[:, :3].copy()
        self.fields: list[ObstacleField] = []
        if self.has_target and mission.avoidance.target is not None:
            self.fields.append(mission.avoidance.target)

    # -- measurement bookkeeping -----------------------------------------------------------------
    def _hold(self, robots: Array, target: Array | None) -> Array:
        """Update held measurements and ages; returns the target positions fed to the filter."""
        fresh = np.all(np.isfinite(robots), axis=-1)                   # (B, n)
        self.observer.predict(self.last_body)
        estimate = self.observer.correct(np.where(fresh[..., None], robots, 0.0), fresh)
        self.poses = np.where(self.observer.initialised[..., None], estimate, np.nan)
        self.pose_age = np.where(fresh, 0.0, self.pose_age + self.dt)
        if not self.has_target:
            return np.zeros((self.batch, 2))
        assert target is not None, "this mission has a target: pass its measurement"
        seen = np.all(np.isfinite(target), axis=-1)
        self.target_age = np.where(seen, 0.0, self.target_age + self.dt)
        self.target_filter.predict(self.dt)
        self.target_filter.update(np.where(seen[:, None], target, 0.0), seen)
        return target

    def step(self, t: float, robots: Array, target: Array | None = None) -> ControlOutput:
        """One control tick at time ``t`` (s) from measurements; see the module docstring."""
        d, m = self.definition, self.mission
        lost_any = ~np.all(np.isfinite(robots), axis=(-1, -2))
        self._hold(robots, target)
        if self.has_target:
            lost_any |= ~np.all(np.isfinite(target), axis=-1)  # type: ignore[arg-type]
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
        moving = self.target_filter.moving()
        target_estimate = np.concatenate([position, velocity], axis=1)
        Cd, Cd_dot = desired_state(m.mission, self.shape_index, self.n, d.size, t, self.dt, position,
                                   velocity, moving, self.profile)
        error = Cd - C
        error[:, self.angular] = wrap(error[:, self.angular])
        if not self.holonomic:
            error[:, 3:3 + self.n] = 0.0
            Cd_dot = Cd_dot.copy()
            Cd_dot[:, 3:3 + self.n] = 0.0
        active = ~(stale | singular)
        cmd = pid_step(self.pid, error, Cd_dot, self.gains, self.angular, self.dt, m.control, active,
                       self.saturated)

        with np.errstate(all="ignore"):
            Ji = d.raw_inverse_jacobian(C)
            J = d.raw_jacobian(R)
            condition = np.sqrt(np.sum(J * J, axis=(-1, -2)) * np.sum(Ji * Ji, axis=(-1, -2)))
        condition = np.where(np.isfinite(condition), condition, np.inf)
        near = condition > m.control.condition_threshold
        cmd = cmd * np.where(near, m.control.condition_threshold / condition, 1.0)[:, None]
        status[near & (status == OK)] = NEAR_SINGULAR
        with np.errstate(all="ignore"):
            rdot = np.einsum("bij,bj->bi", Ji, cmd).reshape(self.batch, self.n, 3)

        # Avoidance (eqs. 29-30, sign corrected), capped at the robots' top speed.
        vmax = m.robots.max_speed
        xy = self.poses[..., :2]
        push = np.zeros((self.batch, self.n, 2))
        centers = [position] * len(self.fields)
        for center, field in zip(centers, self.fields, strict=True):
            push += avoidance_velocity(xy, center[:, None, :], field, m.avoidance.gain, vmax)
        push_speed = np.hypot(push[..., 0], push[..., 1])
        push *= np.minimum(1.0, vmax / np.maximum(push_speed, 1e-300))[..., None]

        # One scale for the whole cluster command keeps the formation (Sec. "Saturation").
        scale = formation_scale(rdot[..., :2], push, vmax)
        if self.holonomic:
            spin = np.max(np.abs(rdot[..., 2]), axis=-1)
            scale = np.minimum(scale, np.where(spin > 0, m.robots.max_turn_rate / np.maximum(spin, 1e-300),
                                               1.0))
        self.saturated = scale < 1.0 - 1e-9
        world = np.empty((self.batch, self.n, 3))
        world[..., :2] = scale[:, None, None] * rdot[..., :2] + push
        world[..., 2] = scale[:, None] * rdot[..., 2]

        barriers = [barrier_speed_limit(xy, center[:, None, :], field, m.avoidance.margin,
                                        m.avoidance.barrier_rate)
                    for center, field in zip(centers, self.fields, strict=True)]
        if self.holonomic:
            for normal, bound in barriers:
                along = np.sum(normal * world[..., :2], axis=-1)
                world[..., :2] += np.maximum(bound - along, 0.0)[..., None] * normal
        body = heading_control(self.poses, world, m.robots)
        if not self.holonomic:
            heading = np.stack([np.cos(self.poses[..., 2]), np.sin(self.poses[..., 2])], axis=-1)
            v = body[..., 0]
            for normal, bound in barriers:
                # The robot moves along its heading: keep v (h·n) >= bound.
                hn = np.sum(heading * normal, axis=-1)
                limit = bound / np.where(np.abs(hn) > 1e-6, hn, 1.0)
                v = np.where(hn > 1e-6, np.maximum(v, limit), v)
                v = np.where(hn < -1e-6, np.minimum(v, limit), v)
                v = np.where((np.abs(hn) <= 1e-6) & (bound > 0), 0.0, v)
            body[..., 0] = v
        body[..., :2] *= np.minimum(1.0, vmax / np.maximum(np.hypot(body[..., 0], body[..., 1]),
                                                            1e-300))[..., None]
        body[..., 2] = np.clip(body[..., 2], -m.robots.max_turn_rate, m.robots.max_turn_rate)

        bad = ~np.all(np.isfinite(body), axis=(-1, -2))
        singular |= bad
        status[singular & ~stale] = SINGULAR
        halt = stale | singular
        body = np.where(halt[:, None, None], 0.0, body)
        world = np.where(halt[:, None, None], 0.0, world)
        C = np.where(singular[:, None], np.nan, C)
        self.last_body = body
        return ControlOutput(body=body, velocity=world, cluster=C, desired=Cd, desired_velocity=Cd_dot,
                             target_estimate=target_estimate, status=status, condition=condition)
