"""Running missions: one episode, many episodes together, or their metrics only (paper Sec. IV).

:func:`simulate` runs one mission and returns a :class:`~clusterspace.result.SimResult` of arrays.
:func:`run_episodes` steps episodes that differ in seed — and, optionally, in their initial poses,
obstacle placements and move goals — together, in parallel over numba's threads; :func:`episode_metrics`
does the same keeping no per-tick arrays (memory independent of the duration). Every one runs the kernels
of :mod:`clusterspace.sim.loop` — slices of the batch on parallel threads — in blocks of
:data:`~clusterspace.sensing.NOISE_BLOCK` ticks (the noise of a block is drawn at once).
:class:`clusterspace.sim.live.LiveSession` runs the same kernels one tick at a time (``run --live``,
``clusterspace pilot``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import specialised, split
from clusterspace.clusters import ClusterDefinition
from clusterspace.control import step as control
from clusterspace.errors import Interrupted
from clusterspace.metrics import episode_metrics as finish_metrics
from clusterspace.metrics import new_score, score_model
from clusterspace.missions import Mission
from clusterspace.parameters import ParameterError, field_spec
from clusterspace.result import SimResult
from clusterspace.sensing.tracker import NOISE_BLOCK, draw_noise
from clusterspace.sim import loop
from clusterspace.sim.world import Tables, tables, world

__all__ = ["TABLE_BLOCK", "Progress", "block_tables", "build_loop", "episode_metrics", "result",
           "run_episodes", "simulate", "tick_times"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]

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


def check_run(mission: Mission, seeds: object, duration: object) -> list[int]:
    """``seeds`` (a sequence of integers) and ``duration`` (s, or None: the mission's) of a run of
    ``mission``, checked as a mission file's ``seed`` and ``duration`` are (ParameterError naming the
    field); returns the seeds as a list."""
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Sequence | np.ndarray):
        raise ParameterError("seeds", "a sequence of integer seeds", seeds)
    listed = [s.item() if isinstance(s, np.integer) else s for s in seeds]
    if not listed:
        raise ParameterError("seeds", "at least one seed", seeds)
    spec = field_spec(Mission, "seed")    # an integer in [0, 2⁶³ − 1]
    for seed in listed:
        if spec.problem(seed) is not None:
            raise ParameterError("seed", spec.expected, seed)
    if duration is not None:   # the duration's spec and the mission's rule on ticks (a run may be shorter
        spec = field_spec(Mission, "duration")   # than the mission's transient: its statistics are empty)
        if spec.problem(duration) is not None:
            raise ParameterError("duration", spec.expected, duration)
        expected = mission.tick_limit(float(duration))   # type: ignore[arg-type]
        if expected is not None:
            raise ParameterError("duration", expected, duration)
    return listed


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
    if base.mission.goal is not None and any(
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


def build_loop(batch: _Batch, definition: ClusterDefinition, ticks: int) -> loop.Loop:
    """The loop's arrays for the episodes of ``batch``, recording ``ticks`` ticks (0: none)."""
    base = batch.missions[0]
    B, n, k = len(batch.seeds), definition.n_robots, len(base.obstacles)
    model, state, io = control.build(base, definition, B, batch.initial_poses, batch.goals)
    wm, ws = world(base, batch.initial_poses, batch.obstacle_start, batch.obstacle_velocity)
    m = ws.history.shape[2]
    return loop.Loop(model, state, io, wm, ws, np.empty((B, NOISE_BLOCK, m, 3)),
                     np.empty((B, NOISE_BLOCK, m)), np.zeros((B, m, 3)), np.zeros((B, m, 3)),
                     loop.record_arrays(B, ticks, n, k, base.target is not None), loop.sources(io),
                     score_model(base, definition), new_score(B, definition.size, k))


def block_tables(mission: Mission, lp: loop.Loop, first: int, ticks: int) -> Tables:
    """The tables of the moving bodies for the ``ticks`` ticks from tick ``first``."""
    t = tick_times(first + ticks, mission.tracker.period)[first:]
    return tables(mission.target, mission.obstacles, t, lp.world.substeps, lp.world.dt)


def _run(batch: _Batch, duration: float | None, progress: Progress | None, recording: bool,
         definition: ClusterDefinition, partial: bool = True) -> _Run:
    """Run the episodes of ``batch``. With ``partial``, an interruption (SIGINT, SIGTERM) or an error
    part-way ends the run with what it has (``failure`` says why); without, an interruption propagates."""
    base = batch.missions[0]
    B = len(batch.seeds)
    ticks = base.ticks(duration)
    dt = base.tracker.period
    lp = build_loop(batch, definition, ticks if recording else 0)
    generators = [np.random.default_rng(seed) for seed in batch.seeds]
    done, failure = 0, None
    try:
        for chunk in range(0, ticks, TABLE_BLOCK):  # the tables of up to TABLE_BLOCK ticks at once
            tb = block_tables(base, lp, chunk, min(TABLE_BLOCK, ticks - chunk))
            run = specialised(loop.run, 0, 0, B, 0, 0, 0, 0, lp, tb, recording, 0)
            while done < min(ticks, chunk + TABLE_BLOCK):
                draw_noise(generators, lp.normals, lp.uniforms)
                count = min(NOISE_BLOCK, ticks - done)
                split(run, B, done, 0, done - chunk, count, lp, tb, recording, done, minimum=1,
                      slots=len(lp.tick.safety.rows))
                done += count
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
    end = (done - 1) * dt if done else 0.0
    metrics = [finish_metrics(lp.score, b, mission, definition, end, done, dt, failure)
               for b, mission in enumerate(batch.missions)]
    return _Run(lp.record, tick_times(done, dt), failure, metrics, ended)


def tick_times(ticks: int, dt: float) -> Array:
    """The times of the first ``ticks`` ticks (s)."""
    return np.arange(ticks, dtype=np.float64) * dt


def result(mission: Mission, definition: ClusterDefinition, t: Array, arrays: dict[str, Any],
           metrics: dict[str, Any], failure: str | None, ended: str = "completed") -> SimResult:
    """The result of one episode from its recorded channels ``arrays`` (by name,
    :func:`clusterspace.sim.loop.named`), the derived cluster state formed from the true poses."""
    with np.errstate(all="ignore"):
        cluster = definition.wrap_cluster(definition.raw_forward(arrays["robots"]))
    return SimResult(mission=mission, definition=definition, t=t, metrics=metrics, failure=failure,
                     ended=ended, **{**arrays, "cluster": cluster})


def episode_metrics(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                    duration: float | None = None, progress: Progress | None = None) -> list[dict[str, Any]]:
    """The metrics of :func:`run_episodes` without the trajectories.

    The loop accumulates them tick by tick and keeps no per-tick arrays, so memory does not grow with the
    duration.

    Parameters
    ----------
    mission, seeds, duration, progress
        As in :func:`run_episodes`.

    Returns
    -------
    list of dict
        One dict per seed, the keys of ``metrics.json``.

    Raises
    ------
    ValueError, clusterspace.parameters.ParameterError
        As in :func:`run_episodes`.
    """
    batch = _batch(mission, seeds)
    return _run(batch, duration, progress, False, batch.missions[0].definition(), partial=False).metrics


def run_episodes(mission: Mission | Sequence[Mission], seeds: Sequence[int], *,
                 duration: float | None = None, progress: Progress | None = None) -> list[SimResult]:
    """Simulate episodes together, one per seed.

    (A live run, one tick at a time with inputs between ticks, is :class:`clusterspace.sim.live.LiveSession`.)

    Parameters
    ----------
    mission : Mission or sequence of Mission
        One mission for every episode, or one per episode differing only in initial poses, obstacle
        positions/velocities and move goal.
    seeds : sequence of int
        One seed per episode (each in [0, 2⁶³ − 1]).
    duration : float, optional
        The simulated time (s); default the mission's.
    progress : callable, optional
        Called after every block of ticks with ``(done, total)``.

    Returns
    -------
    list of SimResult
        One result per seed, in order.

    Raises
    ------
    ValueError
        When the missions differ in anything else than what a batch varies.
    clusterspace.parameters.ParameterError
        For a seed or a duration that a mission file would reject (naming ``seed`` or ``duration``).
    """
    seeds = check_run(mission if isinstance(mission, Mission) else mission[0], seeds, duration)
    batch = _batch(mission, seeds)
    definition = batch.missions[0].definition()
    run = _run(batch, duration, progress, True, definition)
    arrays = loop.named(run.record, definition.n_robots, len(batch.missions[0].obstacles))
    return [result(episode if seed == episode.seed else episode.replace(seed=seed), definition, run.t,
                   {name: array[b, :run.t.size] for name, array in arrays.items()},
                   run.metrics[b], run.failure, run.ended)
            for b, (episode, seed) in enumerate(zip(batch.missions, batch.seeds, strict=True))]


def simulate(mission: Mission, seed: int | None = None, *, duration: float | None = None,
             progress: Progress | None = None) -> SimResult:
    """Run ``mission`` once.

    A run that is interrupted returns what it has, with the reason in ``result.failure``.

    Parameters
    ----------
    mission : Mission
        What to run (:func:`clusterspace.load_mission`).
    seed : int, optional
        The seed of the tracker's noise and dropouts; default the mission's.
    duration : float, optional
        The simulated time (s); default the mission's duration.
    progress : callable, optional
        Called after every block of ticks with ``(done, total)``, as in :func:`run_episodes`.

    Returns
    -------
    SimResult
        The run's arrays; ``result.metrics`` holds the figures written to ``metrics.json``.

    Raises
    ------
    clusterspace.parameters.ParameterError
        For a seed or a duration that a mission file would reject (naming ``seed`` or ``duration``).

    Examples
    --------
    >>> import clusterspace as cs
    >>> result = cs.simulate(cs.load_mission("escort"), duration=2.0)
    >>> result.t.shape, result.robots.shape, result.poses.shape
    ((21,), (21, 9), (21, 3, 3))
    >>> result.ended, result.failure
    ('completed', None)
    >>> sorted(result.metrics)[:3]
    [...]
    """
    return run_episodes(mission, [mission.seed if seed is None else seed], duration=duration,
                        progress=progress)[0]
