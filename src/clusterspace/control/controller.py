"""The controller a live loop calls: measured poses in, robot commands out.

:class:`ClusterController` runs :func:`clusterspace.control.step.step` — the same kernel as the
simulator's — for one episode at the mission's control rate: a bridge to real robots, the pilot, or a
script of your own. A call takes a few microseconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace._jit import specialised
from clusterspace.channels import CHANNELS, dtype, empty_row, shape
from clusterspace.clusters import ClusterDefinition
from clusterspace.control import step as control
from clusterspace.missions import Mission
from clusterspace.status import Status

__all__ = ["ClusterController"]

Array = NDArray[np.float64]


class ClusterController:
    """The Fig. 2 controller of ``mission`` for one cluster.

    :meth:`step` takes the measured robot poses ``(n, 3)``, the target's measured position ``(2,)`` when
    the mission has a target and the obstacles' ``(k, 2)`` when it has obstacles — NaN entries count as
    lost this tick — and returns the body commands ``(n, 3)`` ``(v_forward, v_lateral, ω)``. After a step,
    :attr:`status`, :attr:`condition`, :attr:`cluster`, :attr:`desired`, :attr:`desired_velocity`,
    :attr:`target_estimate`, :attr:`velocity` and :attr:`stalled` describe it (views, overwritten by the
    next step). A move mission's path starts where and when every robot is first measured (the robots
    stand where they stand, not necessarily at the mission file's initial poses); ``initial_poses``
    makes it start there instead, at time 0, as in a simulation.

    :meth:`override` and :meth:`stop` are the pilot's hook (``clusterspace pilot``): desired cluster
    variables set from outside instead of by the mission's profile, and a stop request;
    :meth:`restart_path` starts a move's path again from where the cluster is next measured.

    The controller predicts its robots from the commands it returned (its pose observer, and the safety
    filter's acceleration limits, start from them), so send the robots exactly those. A caller that must
    hold the robots instead (a watchdog, an e-stop) stops the controller for the step (:meth:`stop`), and
    one that sends zero instead of a step's commands (the step raised, or came too late) says so
    (:meth:`sent_zero`).

    Parameters
    ----------
    mission : Mission
        The mission: its cluster, robots, gains, profile, obstacles and control rate (``tracker.rate``).
    initial_poses : array_like, optional
        Robot poses ``(n, 3)`` (m, rad) where a move's path starts, at time 0 (default: where every robot
        is first measured).
    definition : ClusterDefinition, optional
        The cluster definition (default ``mission.definition()``).
    """

    def __init__(self, mission: Mission, *, initial_poses: ArrayLike | None = None,
                 definition: ClusterDefinition | None = None) -> None:
        self.mission = mission
        self.definition = definition or mission.definition()
        d = self.definition
        self.n, self.k = d.n_robots, len(mission.obstacles)
        self.has_target = mission.target is not None
        poses = np.asarray(mission.initial_poses if initial_poses is None else initial_poses,
                           dtype=np.float64).reshape(1, self.n, 3)
        self._model, self._state, self._tick = control.build(mission, d, 1, poses,
                                                             measured_origin=initial_poses is None)
        self._no_target = np.full(2, np.nan)
        self._no_obstacles = np.zeros((0, 2))
        self._step = specialised(control.step_one, 0.0, self._model, self._state, self._tick,
                                 np.zeros((self.n, 3)),
                                 self._no_target, np.zeros((self.k, 2)))

    @staticmethod
    def _input(values: ArrayLike) -> Array:
        """``values`` as the kernel takes them: a C-contiguous, writable float64 array."""
        array = np.ascontiguousarray(values, dtype=np.float64)
        return array if array.flags.writeable else array.copy()

    def step(self, t: float, robots: ArrayLike, target: ArrayLike | None = None,
             obstacles: ArrayLike | None = None) -> Array:
        """One control tick at time ``t`` (s): measurements in, body commands out.

        Parameters
        ----------
        t : float
            The time of the tick (s).
        robots : array_like
            The measured robot poses ``(n, 3)`` ``(x, y, θ)`` (m, rad); NaN entries count as lost this tick.
        target : array_like, optional
            The target's measured position ``(2,)`` (m): required when the mission has a target.
        obstacles : array_like, optional
            The obstacles' measured positions ``(k, 2)`` (m): required when the mission has obstacles.

        Returns
        -------
        numpy.ndarray
            The body commands ``(n, 3)`` ``(v_forward, v_lateral, ω)`` (m/s, m/s, rad/s), a new array.

        Raises
        ------
        ValueError
            When ``robots``, ``target`` or ``obstacles`` has another shape, or one the mission needs is
            missing.

        Examples
        --------
        >>> import clusterspace as cs
        >>> mission = cs.load_mission("escort")
        >>> controller = cs.ClusterController(mission, initial_poses=mission.initial_poses)
        >>> commands = controller.step(0.0, mission.initial_poses, target=mission.target.waypoints[0])
        >>> commands.shape, controller.status.name
        ((3, 3), 'ok')
        """
        measured = self._input(robots)
        if measured.shape != (self.n, 3):
            raise ValueError(f"robots must be the measured poses (n, 3) = ({self.n}, 3), "
                             f"got {measured.shape}")
        if self.has_target:
            if target is None:
                raise ValueError("this mission has a target: pass its measured position (2,)")
            target_xy = self._input(target)
            if target_xy.shape != (2,):
                raise ValueError(f"target must be a position (2,), got {target_xy.shape}")
        else:
            target_xy = self._no_target
        if self.k:
            if obstacles is None:
                raise ValueError(f"this mission has {self.k} obstacles: pass their positions (k, 2)")
            obstacle_xy = self._input(obstacles)
            if obstacle_xy.shape != (self.k, 2):
                raise ValueError(f"obstacles must be positions (k, 2) = ({self.k}, 2), "
                                 f"got {obstacle_xy.shape}")
        else:
            obstacle_xy = self._no_obstacles
        self._step(float(t), self._model, self._state, self._tick, measured, target_xy, obstacle_xy)
        body: Array = self._tick.body[0].copy()
        return body

    def row(self, t: float, robots: ArrayLike, target: ArrayLike | None = None,
            obstacles: ArrayLike | None = None) -> dict[str, Any]:
        """The last step as a *row*: ``t`` and every recorded channel (:mod:`clusterspace.channels`).

        As :class:`~clusterspace.sim.live.LiveSession` steps give them, from the measurements the step took:
        on real robots there is no other truth, so the truth channels hold the measurements and ``cluster``
        the controller's estimate.

        Parameters
        ----------
        t, robots, target, obstacles
            The step's time (s) and measurements, as :meth:`step` took them.

        Returns
        -------
        dict of str to object
            ``t`` (s) and every channel by name (new arrays).
        """
        n, k = self.n, self.k
        row: dict[str, Any] = {"t": float(t), **empty_row(n, k)}
        for channel in CHANNELS:
            if channel.source == "tick":
                row[channel.name] = np.array(getattr(self._tick, channel.field or channel.name)[0],
                                             dtype=dtype(channel)).reshape(shape(channel, n, k))
        poses = np.array(robots, dtype=np.float64).reshape(-1)
        row["robots"], row["measured_robots"] = poses, poses.copy()
        if target is not None:
            row["target"] = np.array(target, dtype=np.float64).reshape(2)
            row["measured_target"] = row["target"].copy()
        if obstacles is not None:
            row["obstacles"] = np.array(obstacles, dtype=np.float64).reshape(k, 2)
            row["measured_obstacles"] = row["obstacles"].copy()
        row["cluster"] = self.cluster.copy()
        return row

    def override(self, owned: ArrayLike, desired: ArrayLike, velocity: ArrayLike) -> None:
        """Desired cluster variables set from outside instead of by the mission's profile, from the next step.

        An all-False ``owned`` gives them back (:func:`clusterspace.control.step.set_override`).

        Parameters
        ----------
        owned : array_like
            ``(3n,)`` bool: the cluster variables that take their desired value and rate from here.
        desired : array_like
            Their desired values ``(3n,)`` (m, rad).
        velocity : array_like
            Their desired rates ``(3n,)`` (m/s, rad/s).
        """
        control.set_override(self._tick, owned, desired, velocity, variables=self.definition.variables)

    def stop(self, on: bool = True) -> None:
        """Request or release a stop.

        While it is on, every step commands zero velocity to every robot (status ``stopped``) and the PID is
        paused.

        Parameters
        ----------
        on : bool, optional
            True (default) requests the stop, False releases it.
        """
        self._tick.stop[0] = bool(on)

    def sent_zero(self) -> None:
        """Every robot was sent zero instead of the last step's commands.

        The next step predicts the robots from that.
        """
        self._state.sent[0] = 0.0

    @property
    def stopping(self) -> bool:
        """Whether a stop is requested (:meth:`stop`)."""
        return bool(self._tick.stop[0])

    def restart_path(self) -> None:
        """A move's path starts again from where the cluster is next measured (every robot).

        Its time starts from then (:func:`clusterspace.control.step.restart_path`); no effect on other
        missions.
        """
        control.restart_path(self._state)

    @property
    def origin(self) -> Array:
        """Where a move's path starts, ``(xc, yc, θc)`` ``(3,)``, and :attr:`origin_time`, when."""
        value: Array = self._state.origin[0]
        return value

    @property
    def origin_time(self) -> float:
        """The time (s) a move's path started from :attr:`origin`.

        NaN while it is still to be measured.
        """
        return math.nan if self._state.origin_pending[0] else float(self._state.origin_time[0])

    @property
    def status(self) -> Status:
        """The status of the last step."""
        return Status(int(self._tick.status[0]))

    @property
    def condition(self) -> float:
        """κ_F = ‖J‖_F ‖J⁻¹‖_F at the estimated configuration of the last step."""
        return float(self._tick.condition[0])

    @property
    def cluster(self) -> Array:
        """The estimated cluster state ``(3n,)`` (NaN where singular)."""
        value: Array = self._tick.cluster[0]
        return value

    @property
    def estimate(self) -> Array:
        """The estimated robot poses ``(n, 3)`` (the pose observer's; NaN for robots never measured)."""
        value: Array = self._tick.poses[0]
        return value

    @property
    def desired(self) -> Array:
        """Desired cluster state ``(3n,)``."""
        value: Array = self._tick.desired[0]
        return value

    @property
    def desired_velocity(self) -> Array:
        """Desired cluster velocity ``(3n,)``."""
        value: Array = self._tick.desired_velocity[0]
        return value

    @property
    def target_estimate(self) -> Array:
        """Filtered target ``(x, y, vx, vy)``, latency compensated."""
        value: Array = self._tick.target_estimate[0]
        return value

    @property
    def velocity(self) -> Array:
        """The commanded world velocities ``(n, 3)`` ``(ẋ, ẏ, θ̇)`` behind the commands."""
        value: Array = self._tick.world[0]
        return value

    @property
    def stalled(self) -> NDArray[np.bool_]:
        """Robots held in a local minimum of the avoidance field ``(n,)``."""
        value: NDArray[np.bool_] = self._tick.stalled[0]
        return value

    @property
    def reshaped(self) -> bool:
        """Whether the formation is turned or scaled to pass an obstacle (:mod:`clusterspace.reshape`)."""
        return bool(self._tick.reshaped[0])

    @property
    def safety_change(self) -> float:
        """How much the safety filter changed the commands this tick (m/s, 0: not at all).

        See :func:`clusterspace.safety.command_change`.
        """
        return float(self._tick.safety_change[0])
