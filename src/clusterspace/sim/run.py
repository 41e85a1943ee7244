"""Running missions: one episode, many episodes together, or their metrics only (paper Sec. IV).

:func:`simulate` runs one mission and returns a :class:`~clusterspace.result.SimResult` of arrays.
:func:`run_episodes` steps episodes that differ in seed — and, optionally, in their initial poses,
obstacle placements and move goals — together, in parallel over numba's threads; :func:`episode_metrics`
does the same keeping no per-tick arrays (memory independent of the duration). Every one runs the kernels
of :mod:`clusterspace.sim.loop` — slices of the batch on parallel threads — in blocks of
:data:`~clusterspace.sensing.NOISE_BLOCK` ticks (the noise of a block is drawn at once); with an
``observer`` the blocks are run one tick at a time and the observer sees each tick as it is computed
(``run --live``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import specialised, split
from clusterspace.clusters import ClusterDefinition
from clusterspace.control import step as control
from clusterspace.errors import Interrupted
from clusterspace.metrics import episode_metrics as finish_metrics
from clusterspace.metrics import new_score, score_model
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.sensing.tracker import NOISE_BLOCK, draw_noise
from clusterspace.sim import loop
from clusterspace.sim.world import tables, world

__all__ = ["Observer", "Progress", "episode_metrics", "run_episodes", "simulate"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
Observer = Callable[[dict[str, Any]], None]

#: Ticks whose tables of moving bodies are computed at once (a multiple of NOISE_BLOCK).
TABLE_BLOCK = 64 * NOISE_BLOCK


@dataclasses.dataclass(frozen=True)
class _Batch:
    """The episodes of one run: what may differ between them, as arrays over episodes."""

    missions: list[Mission]
    seeds: list[int]
    initial_poses: Array          # (B, n, 3)
    obstacle_start: Array         # (B, k, 2) static / constant-velocity obstacles at t = 0
    obstacle_velocity: Array      # (B, k, 2)
    goals: Array | None           # (B, 3) move goals, or None to use the mission's


def _batch(mission: Mission | Sequence[Mission], seeds: Sequence[int]) -> _Batch:
    """Check that the episodes' missions differ only in what a batch can vary, and stack those parts."""
    missions = [mission] * len(seeds) if isinstance(mission, Mission) else list(mission)
    if len(missions) != len(seeds):
        raise ValueError(f"got {len(missions)} missions for {len(seeds)} seeds")
    base = missions[0]
    n = base.definition().n_robots
    variable = {"initial_poses", "obstacles", "mission", "seed", "name", "description", "source"}
    for other in missions:
        if len(other.initial_poses) != n:
            raise ValueError(f"{other.cluster} needs {n} initial poses, got {len(other.initial_poses)}")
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
    k = len(base.obstacles)
    goals = None
    if base.mission.type == "move" and base.mission.goal is not None and any(
            m.mission.goal != base.mission.goal for m in missions):
        goals = np.array([m.mission.goal for m in missions], dtype=np.float64)
    return _Batch(missions, [int(s) for s in seeds],
                  np.array([m.initial_poses for m in missions], dtype=np.float64).reshape(-1, n, 3),
                  np.array([[ob.position for ob in m.obstacles] for m in missions],
                           dtype=np.float64).reshape(len(missions), k, 2),
                  np.array([[ob.velocity for ob in m.obstacles] for m in missions],
                           dtype=np.float64).reshape(len(missions), k, 2), goals)


@dataclasses.dataclass
class _Run:
    """What :func:`_run` returns."""

    record: loop.Record            # (B, T, ...); T = 0 when not recording
    t: Array                       # (done,) the tick times run
    failure: str | None
    metrics: list[dict[str, Any]]  # per episode
    ended: str                     # one of result.ENDINGS


def _run(batch: _Batch, duration: float | None, progress: Progress | None, recording: bool,
         observer: Observer | None, definition: ClusterDefinition, partial: bool = True) -> _Run:
    """Run the episodes of ``batch``. With ``partial``, an interruption (SIGINT, SIGTERM) or an error part-way
    ends the run with what it has (``failure`` says why); without, an interruption propagates."""
    base = batch.missions[0]
    B, n, k = len(batch.seeds), definition.n_robots, len(base.obstacles)
    ticks = base.ticks(duration)
    dt = base.tracker.period
    model, state, io = control.build(base, definition, B, batch.initial_poses, batch.goals)
    wm, ws = world(base, batch.initial_poses, batch.obstacle_start, batch.obstacle_velocity)
    m = ws.history.shape[2]
    sc = new_score(B, definition.size, k)
    lp = loop.Loop(model, state, io, wm, ws, np.empty((B, NOISE_BLOCK, m, 3)), np.empty((B, NOISE_BLOCK, m)),
                   np.zeros((B, m, 3)), np.zeros((B, m, 3)),
                   loop.record_arrays(B, ticks if recording else 0, n, k), score_model(base, definition), sc)
    generators = [np.random.default_rng(seed) for seed in batch.seeds]
    t = cast(Array, np.arange(ticks) * dt)
    done, failure = 0, None
    try:
        for chunk in range(0, ticks, TABLE_BLOCK):  # the tables of up to TABLE_BLOCK ticks at once
            tb = tables(base.target, base.obstacles, t[chunk:chunk + TABLE_BLOCK], wm.substeps, wm.dt)
            run = specialised(loop.run, 0, B, 0, 0, 0, 0, lp, tb, recording)
            while done < min(ticks, chunk + TABLE_BLOCK):
                draw_noise(generators, lp.normals, lp.uniforms)
                count = min(NOISE_BLOCK, ticks - done)
                if observer is None:
                    split(run, B, done, 0, done - chunk, count, lp, tb, recording, minimum=1)
                    done += count
                else:
                    for j in range(count):
                        run(0, B, done, j, done - chunk, 1, lp, tb, recording)
                        observer(_tick(lp.record, done, float(t[done]), definition))
                        done += 1
                if progress is not None:
                    progress(done, ticks)
    except KeyboardInterrupt as exc:
        if not partial:
            raise
        failure, ended = f"interrupted ({Interrupted.name_of(exc)}) at t = {done * dt:.2f} s", "interrupted"
    except Exception as exc:  # a fault of the engine: keep the ticks that ran, say where it stopped
        failure, ended = f"failed at t = {done * dt:.2f} s: {type(exc).__name__}: {exc}", "failed"
    else:
        ended = "completed"
    end = float(t[done - 1]) if done else 0.0
    metrics = [finish_metrics(sc, b, mission, definition, end, done, dt, failure)
               for b, mission in enumerate(batch.missions)]
    return _Run(lp.record, t[:done], failure, metrics, ended)


def _tick(record: loop.Record, i: int, t: float, definition: ClusterDefinition) -> dict[str, Any]:
    """Episode 0's arrays of tick ``i``, as keyword arguments of ``RunRecorder.log_tick``."""
    robots = record.robots[0, i]
    return {"t": t, "robots": robots, "measured": record.measured_robots[0, i], "target": record.target[0, i],
            "measured_target": record.measured_target[0, i], "target_estimate": record.target_estimate[0, i],
            "cluster": definition.wrap_cluster(definition.raw_forward(robots)),
            "desired": record.desired[0, i],
            "desired_velocity": record.desired_velocity[0, i], "commands": record.commands[0, i],
            "status": int(record.status[0, i]), "condition": float(record.condition[0, i]),
            "obstacles": record.obstacles[0, i], "measured_obstacles": record.measured_obstacles[0, i],
            "stalled": record.stalled[0, i]}


def episode_metrics(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                    duration: float | None = None, progress: Progress | None = None) -> list[dict[str, Any]]:
    """The metrics of :func:`run_episodes` (one dict per seed, the keys of ``metrics.json``) without the
    trajectories: the loop accumulates them tick by tick and keeps no per-tick arrays, so memory does not
    grow with the duration."""
    batch = _batch(mission, seeds)
    return _run(batch, duration, progress, False, None, batch.missions[0].definition(), partial=False).metrics


def run_episodes(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                 duration: float | None = None, progress: Progress | None = None,
                 observer: Observer | None = None) -> list[SimResult]:
    """Simulate episodes together, one per seed; returns one result per seed.

    ``mission`` is one mission for every episode, or one per episode differing only in initial poses,
    obstacle positions/velocities and move goal (anything else raises ``ValueError``). ``progress`` is
    called after every block of ticks with ``(done, total)``; ``observer`` after every tick with the first
    episode's arrays of that tick (the keyword arguments of
    :meth:`clusterspace.io.mcap.RunRecorder.log_tick`).
    """
    batch = _batch(mission, seeds)
    definition = batch.missions[0].definition()
    run = _run(batch, duration, progress, True, observer, definition)
    results = []
    for b, (episode, seed) in enumerate(zip(batch.missions, batch.seeds, strict=True)):
        arrays = {name: getattr(run.record, name)[b, :run.t.size] for name in run.record._fields}
        with np.errstate(all="ignore"):
            cluster = definition.wrap_cluster(definition.raw_forward(arrays["robots"]))
        results.append(SimResult(
            mission=episode if seed == episode.seed else episode.replace(seed=seed), definition=definition,
            t=run.t, cluster=cluster, metrics=run.metrics[b], failure=run.failure, ended=run.ended, **arrays))
    return results


def simulate(mission: Mission, seed: int | None = None, *, duration: float | None = None,
             progress: Progress | None = None, observer: Observer | None = None) -> SimResult:
    """Run ``mission`` once. ``seed`` overrides the mission's; ``duration`` (s) overrides its duration.

    Returns a :class:`SimResult`; ``result.metrics`` holds the figures written to ``metrics.json``. A run
    that is interrupted returns what it has, with the reason in ``result.failure``. ``progress`` and
    ``observer`` as in :func:`run_episodes`.
    """
    return run_episodes(mission, [mission.seed if seed is None else seed], duration=duration,
                        progress=progress, observer=observer)[0]
