"""The simulation loop: robots, target, tracker and controller wired together (paper Sec. IV).

:func:`simulate` runs one mission and returns a :class:`~clusterspace.result.SimResult` of arrays. The
world advances at the physics rate (exact unicycle/holonomic integration with speed and acceleration
limits); the tracker samples the truth with latency, noise and dropouts at the control rate; the
controller sees only the measurements.

Internally every array carries a leading batch axis of episodes, so the same loop serves one episode and
many (see :func:`run_episodes`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from clusterspace.clusters import ClusterDefinition, cluster
from clusterspace.controller import ClusterController
from clusterspace.metrics import compute_metrics
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.robots import integrate, limit_commands
from clusterspace.sensing import MeasurementNoise, TruthHistory

__all__ = ["run_episodes", "simulate"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]


def _target_bodies(mission: Mission, t: float, batch: int) -> Array:
    """True target pose ``(B, 1, 3)`` at ``t``: position, and heading along its velocity."""
    assert mission.target is not None
    position, velocity = mission.target.state(t)
    heading = math.atan2(velocity[1], velocity[0]) if np.any(velocity) else 0.0
    body = np.array([position[0], position[1], heading])
    return np.broadcast_to(body, (batch, 1, 3))


def run_episodes(mission: Mission, seeds: Sequence[int], *, duration: float | None = None,
                 progress: Progress | None = None) -> list[SimResult]:
    """Simulate ``mission`` once per seed, all episodes stepping together; one result per seed."""
    definition = cluster(mission.cluster)
    batch = len(seeds)
    n = definition.n_robots
    if len(mission.initial_poses) != n:
        raise ValueError(f"{mission.cluster} needs {n} initial poses, got {len(mission.initial_poses)}")
    duration = mission.duration if duration is None else duration
    tracker = mission.tracker
    dt = tracker.period
    substeps = max(1, math.ceil(mission.physics_rate / tracker.rate - 1e-9))
    dt_phys = dt / substeps
    ticks = math.floor(duration * tracker.rate + 1e-9) + 1
    has_target = mission.target is not None

    poses = np.broadcast_to(np.asarray(mission.initial_poses, dtype=np.float64), (batch, n, 3)).copy()
    body_velocity = np.zeros((batch, n, 3))

    def bodies(t: float) -> Array:
        return np.concatenate([poses, _target_bodies(mission, t, batch)], axis=1) if has_target else poses

    history = TruthHistory(bodies(0.0), dt_phys, tracker.latency)
    generators = [np.random.default_rng(seed) for seed in seeds]
    noise = MeasurementNoise(generators, n + int(has_target), tracker)
    controller = ClusterController(mission, batch, definition)

    rec = _Recorder(ticks, batch, definition)
    failure: str | None = None
    k = 0
    try:
        for k in range(ticks):
            t = k * dt
            measured = history.delayed()
            offsets, lost = noise.next()
            measured = measured + offsets
            measured[lost] = np.nan
            target_meas = measured[:, n, :2] if has_target else None
            out = controller.step(t, measured[:, :n], target_meas)
            rec.record(k, t, poses, bodies(t)[:, n, :2] if has_target else None, measured, out)
            for s in range(substeps):
                body_velocity = limit_commands(out.body, body_velocity, mission.robots, dt_phys)
                poses = integrate(poses, body_velocity, dt_phys)
                history.push(bodies(t + (s + 1) * dt_phys))
            if progress is not None:
                progress(k + 1, ticks)
        k = ticks
    except KeyboardInterrupt:
        failure = f"interrupted at t = {k * dt:.2f} s"
    except (FloatingPointError, ValueError, ArithmeticError) as exc:
        failure = f"stopped at t = {k * dt:.2f} s: {type(exc).__name__}: {exc}"
    return rec.results(mission, seeds, definition, k, failure)


def simulate(mission: Mission, seed: int | None = None, *, duration: float | None = None,
             progress: Progress | None = None) -> SimResult:
    """Run ``mission`` once. ``seed`` overrides the mission's; ``duration`` (s) overrides its duration.

    Returns a :class:`SimResult`; ``result.metrics`` holds the figures written to ``metrics.json``. A run
    that fails part-way returns what it has, with the reason in ``result.failure``.
    """
    return run_episodes(mission, [mission.seed if seed is None else seed], duration=duration,
                        progress=progress)[0]


class _Recorder:
    """Preallocated per-tick arrays of a batch of episodes."""

    def __init__(self, ticks: int, batch: int, definition: ClusterDefinition) -> None:
        n, size = definition.n_robots, definition.size
        self.t = np.zeros(ticks)
        self.robots = np.zeros((ticks, batch, size))
        self.target = np.full((ticks, batch, 2), np.nan)
        self.desired = np.zeros((ticks, batch, size))
        self.desired_velocity = np.zeros((ticks, batch, size))
        self.measured_robots = np.zeros((ticks, batch, size))
        self.measured_target = np.full((ticks, batch, 2), np.nan)
        self.target_estimate = np.zeros((ticks, batch, 4))
        self.commands = np.zeros((ticks, batch, n, 3))
        self.status = np.zeros((ticks, batch), dtype=np.int8)
        self.condition = np.zeros((ticks, batch))
        self.n = n

    def record(self, k: int, t: float, poses: Array, target: Array | None, measured: Array,
               out: object) -> None:
        from clusterspace.controller import ControlOutput

        assert isinstance(out, ControlOutput)
        batch = poses.shape[0]
        self.t[k] = t
        self.robots[k] = poses.reshape(batch, -1)
        if target is not None:
            self.target[k] = target
            self.measured_target[k] = measured[:, self.n, :2]
        self.measured_robots[k] = measured[:, :self.n].reshape(batch, -1)
        self.desired[k] = out.desired
        self.desired_velocity[k] = out.desired_velocity
        self.target_estimate[k] = out.target_estimate
        self.commands[k] = out.body
        self.status[k] = out.status
        self.condition[k] = out.condition

    def results(self, mission: Mission, seeds: Sequence[int], definition: ClusterDefinition, ticks: int,
                failure: str | None) -> list[SimResult]:
        out = []
        for b, seed in enumerate(seeds):
            robots = self.robots[:ticks, b]
            with np.errstate(all="ignore"):
                cluster_state = definition.wrap_cluster(definition.raw_forward(robots))
            res = SimResult(
                mission=mission if seed == mission.seed else mission.replace(seed=int(seed)),
                definition=definition, t=self.t[:ticks].copy(), robots=robots.copy(),
                target=self.target[:ticks, b].copy(), cluster=cluster_state,
                desired=self.desired[:ticks, b].copy(),
                desired_velocity=self.desired_velocity[:ticks, b].copy(),
                measured_robots=self.measured_robots[:ticks, b].copy(),
                measured_target=self.measured_target[:ticks, b].copy(),
                target_estimate=self.target_estimate[:ticks, b].copy(),
                commands=self.commands[:ticks, b].copy(), status=self.status[:ticks, b].copy(),
                condition=self.condition[:ticks, b].copy(), metrics={}, failure=failure)
            res.metrics.update(compute_metrics(res))
            out.append(res)
        return out
