"""The simulation loop: robots, target, obstacles, tracker and controller wired together (paper Sec. IV).

:func:`simulate` runs one mission and returns a :class:`~clusterspace.result.SimResult` of arrays. The
world advances at the physics rate (exact unicycle/holonomic integration with speed and acceleration
limits); the tracker samples the truth with latency, noise and dropouts at the control rate; the
controller sees only the measurements.

Every array carries a leading batch axis of episodes, so the same loop serves one episode and many:
:func:`run_episodes` steps episodes that differ in seed — and, optionally, in their initial poses,
obstacle placements and move goals — together.

Two engines run the same loop: ``"plain"`` (this module, numpy broadcasting over the batch: the
reference) and ``"compiled"`` (:mod:`clusterspace.compiled`, numba kernels over episodes in parallel,
imported only when used). ``engine="auto"`` (the default) takes the compiled one when numba is installed
and the mission is supported, else the plain one; both return the same results to rounding.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from clusterspace.clusters import ClusterDefinition
from clusterspace.controller import ClusterController, ControlOutput
from clusterspace.metrics import compute_metrics
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.robots import integrate, limit_commands
from clusterspace.sensing import MeasurementNoise, TruthHistory

if TYPE_CHECKING:
    from clusterspace.compiled import CompiledRun

__all__ = ["episode_metrics", "run_episodes", "simulate"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
Observer = Callable[[dict[str, Any]], None]
Engine = Literal["auto", "plain", "compiled"]
ENGINES: tuple[Engine, ...] = ("auto", "plain", "compiled")


def _use_compiled(engine: str, mission: Mission) -> bool:
    """Whether ``engine`` runs ``mission`` compiled; ``"compiled"`` raises ``ValueError`` naming what
    the compiled engine does not support."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "plain":
        return False
    if importlib.util.find_spec("numba") is None:
        if engine == "compiled":
            raise ValueError("engine 'compiled' needs numba (pip install numba)")
        return False
    from clusterspace.compiled import unsupported

    reason = unsupported(mission)
    if reason is not None and engine == "compiled":
        raise ValueError(f"engine 'compiled' does not support {reason}; use engine='plain' or 'auto'")
    return reason is None


@dataclasses.dataclass(frozen=True)
class _World:
    """What may differ between the episodes of one batch, as arrays over episodes."""

    initial_poses: Array          # (B, n, 3)
    obstacle_start: Array         # (B, k, 2) static / constant-velocity obstacles at t = 0
    obstacle_velocity: Array      # (B, k, 2)
    goals: Array | None           # (B, 3) move goals, or None to use the mission's


def _batch_world(base: Mission, missions: Sequence[Mission]) -> _World:
    """Check that ``missions`` differ only in what a batch can vary, and stack those parts."""
    variable = {"initial_poses", "obstacles", "mission", "seed", "name", "description", "source"}
    for other in missions:
        for field in dataclasses.fields(Mission):
            if field.name not in variable and getattr(other, field.name) != getattr(base, field.name):
                raise ValueError(f"episodes of one batch must share {field.name!r}; mission "
                                 f"{other.name!r} differs from {base.name!r}")
        if dataclasses.replace(other.mission, goal=base.mission.goal) != base.mission:
            raise ValueError("episodes of one batch may differ in the move goal only, not the mission spec")
        if len(other.obstacles) != len(base.obstacles) or any(
                a.field != b.field or (a.path != b.path) for a, b in zip(other.obstacles, base.obstacles,
                                                                          strict=True)):
            raise ValueError("episodes of one batch may move obstacles (position, velocity) but must share "
                             "their number, fields and paths")
    poses = np.array([m.initial_poses for m in missions], dtype=np.float64)
    k = len(base.obstacles)
    start = np.array([[ob.position for ob in m.obstacles] for m in missions],
                     dtype=np.float64).reshape(len(missions), k, 2)
    velocity = np.array([[ob.velocity for ob in m.obstacles] for m in missions],
                        dtype=np.float64).reshape(len(missions), k, 2)
    goals = None
    if base.mission.type == "move" and base.mission.goal is not None and any(
            m.mission.goal != base.mission.goal for m in missions):
        goals = np.array([m.mission.goal for m in missions], dtype=np.float64)
    return _World(poses, start, velocity, goals)


def _prepare(mission: Mission | Sequence[Mission], seeds: Sequence[int],
             duration: float | None) -> tuple[list[Mission], _World, int, int]:
    """The episodes' missions, what differs between them, the number of control ticks and the physics
    substeps per tick."""
    missions = [mission] * len(seeds) if isinstance(mission, Mission) else list(mission)
    if len(missions) != len(seeds):
        raise ValueError(f"got {len(missions)} missions for {len(seeds)} seeds")
    base = missions[0]
    n = base.definition().n_robots
    for m in missions:
        if len(m.initial_poses) != n:
            raise ValueError(f"{m.cluster} needs {n} initial poses, got {len(m.initial_poses)}")
    world = _batch_world(base, missions)
    duration = base.duration if duration is None else duration
    substeps = max(1, math.ceil(base.physics_rate / base.tracker.rate - 1e-9))
    ticks = math.floor(duration * base.tracker.rate + 1e-9) + 1
    return missions, world, ticks, substeps


def episode_metrics(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                    duration: float | None = None, progress: Progress | None = None,
                    engine: Engine = "auto") -> list[dict[str, Any]]:
    """The metrics of :func:`run_episodes` (one dict per seed, the keys of ``metrics.json``) without the
    trajectories. On the compiled engine the loop accumulates them tick by tick and keeps no per-tick
    arrays, so memory does not grow with the duration; the plain engine computes them from its results."""
    first = mission if isinstance(mission, Mission) else mission[0]
    if not _use_compiled(engine, first):
        return [r.metrics for r in run_episodes(mission, seeds, duration=duration, progress=progress,
                                                engine="plain")]
    missions, world, ticks, substeps = _prepare(mission, seeds, duration)
    run = _compiled_run(missions, seeds, world, ticks, substeps, progress, record=False)
    assert run.metrics is not None
    return run.metrics


def run_episodes(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                 duration: float | None = None, progress: Progress | None = None,
                 engine: Engine = "auto", observer: Observer | None = None) -> list[SimResult]:
    """Simulate episodes together, one per seed; returns one result per seed.

    ``mission`` is one mission for every episode, or one per episode differing only in initial poses,
    obstacle positions/velocities and move goal (anything else raises ``ValueError``). ``engine``
    chooses the loop (see the module docstring); the compiled one calls ``progress`` once per block of
    :data:`~clusterspace.sensing.NOISE_BLOCK` ticks rather than every tick. ``observer`` is called after
    every tick with the first episode's arrays of that tick (the keyword arguments of
    :meth:`clusterspace.recording.RunRecorder.log_tick`); it needs the plain engine.
    """
    missions, world, ticks, substeps = _prepare(mission, seeds, duration)
    base = missions[0]
    definition = base.definition()
    batch, n, k = len(seeds), definition.n_robots, len(base.obstacles)
    tracker = base.tracker
    dt = tracker.period
    dt_phys = dt / substeps
    has_target = base.target is not None
    moving_paths = [i for i, ob in enumerate(base.obstacles) if ob.path is not None]
    if observer is not None and engine == "compiled":
        raise ValueError("a per-tick observer needs the plain engine (the compiled loop does not call back)")
    if observer is None and _use_compiled(engine, base):
        return _compiled_results(missions, seeds, world, definition, ticks, substeps, progress)

    poses = world.initial_poses.copy()
    body_velocity = np.zeros((batch, n, 3))

    def target_body(t: float) -> Array:
        assert base.target is not None
        position, velocity = base.target.state(t)
        heading = math.atan2(velocity[1], velocity[0]) if np.any(velocity) else 0.0
        return np.broadcast_to(np.array([position[0], position[1], heading]), (batch, 1, 3))

    def obstacle_positions(t: float) -> Array:
        positions = world.obstacle_start + t * world.obstacle_velocity
        for i in moving_paths:
            positions[:, i] = base.obstacles[i].state(t)[0]
        return positions

    def bodies(t: float) -> Array:
        parts = [poses]
        if has_target:
            parts.append(target_body(t))
        if k:
            parts.append(np.concatenate([obstacle_positions(t), np.zeros((batch, k, 1))], axis=-1))
        return np.concatenate(parts, axis=1)

    history = TruthHistory(bodies(0.0), dt_phys, tracker.latency)
    noise = MeasurementNoise([np.random.default_rng(seed) for seed in seeds], n + int(has_target) + k,
                             tracker)
    controller = ClusterController(base, batch, definition, initial_poses=world.initial_poses,
                                   goals=world.goals)
    rec = _Recorder(ticks, batch, definition, k)
    failure: str | None = None
    k_tick = 0
    try:
        for k_tick in range(ticks):
            t = k_tick * dt
            offsets, lost = noise.next()
            measured = history.delayed() + offsets
            measured[lost] = np.nan
            target_meas = measured[:, n, :2] if has_target else None
            obstacle_meas = measured[:, n + int(has_target):, :2] if k else None
            out = controller.step(t, measured[:, :n], target_meas, obstacle_meas)
            truth = bodies(t)
            rec.record(k_tick, t, truth, measured, out, has_target)
            if observer is not None:
                observer(rec.tick(k_tick, definition))
            for s in range(substeps):
                body_velocity = limit_commands(out.body, body_velocity, base.robots, dt_phys)
                poses = integrate(poses, body_velocity, dt_phys)
                history.push(bodies(t + (s + 1) * dt_phys))
            if progress is not None:
                progress(k_tick + 1, ticks)
        k_tick = ticks
    except KeyboardInterrupt:
        failure = f"interrupted at t = {k_tick * dt:.2f} s"
    except (ValueError, ArithmeticError) as exc:
        failure = f"stopped at t = {k_tick * dt:.2f} s: {type(exc).__name__}: {exc}"
    return rec.results(missions, seeds, definition, k_tick, failure)


def simulate(mission: Mission, seed: int | None = None, *, duration: float | None = None,
             progress: Progress | None = None, engine: Engine = "auto",
             observer: Observer | None = None) -> SimResult:
    """Run ``mission`` once. ``seed`` overrides the mission's; ``duration`` (s) overrides its duration.

    Returns a :class:`SimResult`; ``result.metrics`` holds the figures written to ``metrics.json``. A run
    that fails part-way returns what it has, with the reason in ``result.failure``. ``engine`` and
    ``observer`` as in :func:`run_episodes`.
    """
    return run_episodes(mission, [mission.seed if seed is None else seed], duration=duration,
                        progress=progress, engine=engine, observer=observer)[0]


def _compiled_run(missions: Sequence[Mission], seeds: Sequence[int], world: _World, ticks: int,
                  substeps: int, progress: Progress | None, record: bool) -> CompiledRun:
    """The episodes on the compiled engine (:func:`clusterspace.compiled.run_compiled`)."""
    from clusterspace.compiled import run_compiled

    return run_compiled(missions[0], missions, seeds, ticks=ticks, substeps=substeps,
                        initial_poses=world.initial_poses, obstacle_start=world.obstacle_start,
                        obstacle_velocity=world.obstacle_velocity, goals=world.goals, progress=progress,
                        record=record)


def _compiled_results(missions: Sequence[Mission], seeds: Sequence[int], world: _World,
                      definition: ClusterDefinition, ticks: int, substeps: int,
                      progress: Progress | None) -> list[SimResult]:
    """run_episodes on the compiled engine: the kernels record episode-major arrays, viewed per episode."""
    run = _compiled_run(missions, seeds, world, ticks, substeps, progress, record=True)
    rec, t = run.record, run.t   # the record's fields are SimResult's array fields, episode-major
    return [_result(mission, seed, definition, t, run.failure,
                    **{name: getattr(rec, name)[b, :t.size] for name in rec._fields})
            for b, (mission, seed) in enumerate(zip(missions, seeds, strict=True))]


def _result(mission: Mission, seed: int, definition: ClusterDefinition, t: Array, failure: str | None,
            **arrays: Any) -> SimResult:
    """One episode's :class:`SimResult` (with its metrics) from its recorded arrays."""
    with np.errstate(all="ignore"):
        cluster_state = definition.wrap_cluster(definition.raw_forward(arrays["robots"]))
    res = SimResult(mission=mission if seed == mission.seed else mission.replace(seed=int(seed)),
                    definition=definition, t=t, cluster=cluster_state, metrics={}, failure=failure,
                    **arrays)
    res.metrics.update(compute_metrics(res))
    return res


class _Recorder:
    """Preallocated per-tick arrays of a batch of episodes."""

    def __init__(self, ticks: int, batch: int, definition: ClusterDefinition, k: int) -> None:
        n, size = definition.n_robots, definition.size
        self.n, self.k = n, k
        self.t = np.zeros(ticks)
        self.robots = np.zeros((ticks, batch, size))
        self.target = np.full((ticks, batch, 2), np.nan)
        self.obstacles = np.zeros((ticks, batch, k, 2))
        self.desired = np.zeros((ticks, batch, size))
        self.desired_velocity = np.zeros((ticks, batch, size))
        self.measured_robots = np.zeros((ticks, batch, size))
        self.measured_target = np.full((ticks, batch, 2), np.nan)
        self.measured_obstacles = np.zeros((ticks, batch, k, 2))
        self.target_estimate = np.zeros((ticks, batch, 4))
        self.commands = np.zeros((ticks, batch, n, 3))
        self.status = np.zeros((ticks, batch), dtype=np.int8)
        self.condition = np.zeros((ticks, batch))
        self.stalled = np.zeros((ticks, batch, n), dtype=bool)

    def tick(self, i: int, definition: ClusterDefinition) -> dict[str, Any]:
        """Episode 0's arrays of tick ``i``, as keyword arguments of ``RunRecorder.log_tick``."""
        with np.errstate(all="ignore"):
            cluster = definition.wrap_cluster(definition.raw_forward(self.robots[i, 0]))
        return {"t": float(self.t[i]), "robots": self.robots[i, 0], "measured": self.measured_robots[i, 0],
                "target": self.target[i, 0], "measured_target": self.measured_target[i, 0],
                "target_estimate": self.target_estimate[i, 0], "cluster": cluster,
                "desired": self.desired[i, 0], "desired_velocity": self.desired_velocity[i, 0],
                "commands": self.commands[i, 0], "status": int(self.status[i, 0]),
                "condition": float(self.condition[i, 0]), "obstacles": self.obstacles[i, 0],
                "measured_obstacles": self.measured_obstacles[i, 0], "stalled": self.stalled[i, 0]}

    def record(self, i: int, t: float, truth: Array, measured: Array, out: ControlOutput,
               has_target: bool) -> None:
        n, batch = self.n, truth.shape[0]
        self.t[i] = t
        self.robots[i] = truth[:, :n].reshape(batch, -1)
        self.measured_robots[i] = measured[:, :n].reshape(batch, -1)
        if has_target:
            self.target[i] = truth[:, n, :2]
            self.measured_target[i] = measured[:, n, :2]
        if self.k:
            self.obstacles[i] = truth[:, -self.k:, :2]
            self.measured_obstacles[i] = measured[:, -self.k:, :2]
        self.desired[i] = out.desired
        self.desired_velocity[i] = out.desired_velocity
        self.target_estimate[i] = out.target_estimate
        self.commands[i] = out.body
        self.status[i] = out.status
        self.condition[i] = out.condition
        self.stalled[i] = out.stalled

    def results(self, missions: Sequence[Mission], seeds: Sequence[int], definition: ClusterDefinition,
                ticks: int, failure: str | None) -> list[SimResult]:
        out = []
        for b, (mission, seed) in enumerate(zip(missions, seeds, strict=True)):
            out.append(_result(
                mission, seed, definition, self.t[:ticks].copy(), failure,
                robots=self.robots[:ticks, b].copy(), target=self.target[:ticks, b].copy(),
                desired=self.desired[:ticks, b].copy(),
                desired_velocity=self.desired_velocity[:ticks, b].copy(),
                measured_robots=self.measured_robots[:ticks, b].copy(),
                measured_target=self.measured_target[:ticks, b].copy(),
                obstacles=self.obstacles[:ticks, b].copy(),
                measured_obstacles=self.measured_obstacles[:ticks, b].copy(),
                target_estimate=self.target_estimate[:ticks, b].copy(),
                commands=self.commands[:ticks, b].copy(), status=self.status[:ticks, b].copy(),
                condition=self.condition[:ticks, b].copy(), stalled=self.stalled[:ticks, b].copy()))
        return out
