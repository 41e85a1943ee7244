"""The simulation loop: the world, the tracker and the controller wired together, per episode (kernels).

At every control tick of an episode: the tracker reports every body (:func:`~clusterspace.sim.world.sense`),
the controller steps on what it reports (:func:`clusterspace.control.step.step`), the tick is scored
(:func:`clusterspace.metrics.score`) and/or recorded (:class:`Record`), and the world advances through
its physics steps (:func:`~clusterspace.sim.world.advance`). :func:`run` runs every episode of a batch
over a block of ticks; :func:`clusterspace._jit.split` runs slices of the batch on parallel threads.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.control.step import Model, State, Tick, step
from clusterspace.metrics import Score, ScoreModel, score
from clusterspace.scalars import copy1, copy2
from clusterspace.sim.world import Tables, WorldModel, WorldState, advance, bodies, sense

__all__ = ["Loop", "Record", "record_arrays", "run"]

Array = NDArray[np.float64]


class Record(NamedTuple):
    """Every tick of every episode, episode-major ``(B, T, ...)``: the array fields of
    :class:`~clusterspace.result.SimResult` but the cluster state (formed from the truth afterwards)."""

    robots: Array                  # (B, T, 3n) true poses
    target: Array                  # (B, T, 2)
    obstacles: Array               # (B, T, k, 2)
    desired: Array                 # (B, T, 3n)
    desired_velocity: Array        # (B, T, 3n)
    measured_robots: Array         # (B, T, 3n)
    measured_target: Array         # (B, T, 2)
    measured_obstacles: Array      # (B, T, k, 2)
    target_estimate: Array         # (B, T, 4)
    commands: Array                # (B, T, n, 3)
    status: NDArray[np.int8]       # (B, T)
    condition: Array               # (B, T)
    stalled: NDArray[np.bool_]     # (B, T, n)
    reshaped: NDArray[np.bool_]    # (B, T)
    safety_change: Array           # (B, T)


def record_arrays(batch: int, ticks: int, n: int, k: int) -> Record:
    """An empty record of ``ticks`` ticks (0: record nothing)."""
    size = 3 * n
    return Record(
        robots=np.zeros((batch, ticks, size)), target=np.full((batch, ticks, 2), np.nan),
        obstacles=np.zeros((batch, ticks, k, 2)), desired=np.zeros((batch, ticks, size)),
        desired_velocity=np.zeros((batch, ticks, size)), measured_robots=np.zeros((batch, ticks, size)),
        measured_target=np.full((batch, ticks, 2), np.nan), measured_obstacles=np.zeros((batch, ticks, k, 2)),
        target_estimate=np.zeros((batch, ticks, 4)), commands=np.zeros((batch, ticks, n, 3)),
        status=np.zeros((batch, ticks), dtype=np.int8), condition=np.zeros((batch, ticks)),
        stalled=np.zeros((batch, ticks, n), dtype=bool), reshaped=np.zeros((batch, ticks), dtype=bool),
        safety_change=np.zeros((batch, ticks)))


class Loop(NamedTuple):
    """Everything the loop reads and writes but the tables of moving bodies (leading axis: episodes)."""

    model: Model                   # the controller's constants ...
    state: State                   # ... its memory ...
    tick: Tick                     # ... and its inputs, outputs and scratch
    world: WorldModel
    truth: WorldState
    normals: Array                 # (B, NOISE_BLOCK, m, 3) this block's tracker noise ...
    uniforms: Array                # (B, NOISE_BLOCK, m) ... and dropout draws
    measured: Array                # (B, m, 3) scratch: what the tracker reports
    bodies: Array                  # (B, m, 3) scratch: the true bodies at the tick
    record: Record                 # (B, T, ...) or T = 0: nothing recorded
    scoring: ScoreModel
    score: Score


@kernel(inline=True)
def _record(b: int, tick: int, n: int, has_target: bool, truth: Array, measured: Array, io: Tick,
            rec: Record) -> None:
    """Tick ``tick`` of episode ``b`` into the record."""
    for i in range(n):
        for c in range(3):
            rec.robots[b, tick, 3 * i + c] = truth[i, c]
            rec.measured_robots[b, tick, 3 * i + c] = measured[i, c]
    first = n
    if has_target:
        rec.target[b, tick, 0], rec.target[b, tick, 1] = truth[n, 0], truth[n, 1]
        rec.measured_target[b, tick, 0], rec.measured_target[b, tick, 1] = measured[n, 0], measured[n, 1]
        first += 1
    for o in range(rec.obstacles.shape[2]):
        rec.obstacles[b, tick, o, 0], rec.obstacles[b, tick, o, 1] = truth[first + o, 0], truth[first + o, 1]
        rec.measured_obstacles[b, tick, o, 0] = measured[first + o, 0]
        rec.measured_obstacles[b, tick, o, 1] = measured[first + o, 1]
    copy1(rec.desired[b, tick], io.desired[b])
    copy1(rec.desired_velocity[b, tick], io.desired_velocity[b])
    copy1(rec.target_estimate[b, tick], io.target_estimate[b])
    copy2(rec.commands[b, tick], io.body[b])
    rec.status[b, tick] = io.status[b]
    rec.condition[b, tick] = io.condition[b]
    copy1(rec.stalled[b, tick], io.stalled[b])
    rec.reshaped[b, tick] = io.reshaped[b]
    rec.safety_change[b, tick] = io.safety_change[b]


@kernel()
def run(slot: int, start: int, stop: int, first: int, noise_row: int, table_row: int, count: int, lp: Loop,
        tb: Tables, recording: bool) -> None:
    """Episodes ``start .. stop``, one after the other in the controller's scratch ``slot``, over the
    ``count`` ticks ``first ...`` (rows ``noise_row ...`` of the noise block, ``table_row ...`` of the
    tables), scored and, with ``recording``, recorded; :func:`clusterspace._jit.split` runs slices of a batch
    on parallel threads, each slice in its own slot.

    The episode's ticks are written here, not in a kernel of their own: numba links a called kernel's
    code into its caller's and optimises and emits all of it again, which cost a cold start 10 s."""
    model, io, wm, ws = lp.model, lp.tick, lp.world, lp.truth
    n = lp.state.estimate.shape[1]
    k = io.obstacles.shape[1]
    first_obstacle = n + (1 if wm.has_target else 0)
    for b in range(start, stop):
        measured, truth = lp.measured[b], lp.bodies[b]
        for j in range(count):
            tick, row = first + j, table_row + j
            sense(b, wm, ws, lp.normals[b, noise_row + j], lp.uniforms[b, noise_row + j], measured)
            copy2(io.robots[b], measured[:n])
            if wm.has_target:
                io.target_measured[b, 0], io.target_measured[b, 1] = measured[n, 0], measured[n, 1]
            for o in range(k):
                io.obstacles[b, o, 0] = measured[first_obstacle + o, 0]
                io.obstacles[b, o, 1] = measured[first_obstacle + o, 1]
            t = tb.t[row]
            step(b, slot, t, model, lp.state, io)
            bodies(b, wm, ws, tb, row, -1, truth)
            score(b, tick, t, lp.scoring, model.kin, lp.score, truth, measured, io.desired[b],
                  int(io.status[b]), io.stalled[b], io.reshaped[b], io.condition[b], io.safety_change[b])
            if recording:
                _record(b, tick, n, wm.has_target, truth, measured, io, lp.record)
            advance(b, wm, ws, tb, row, io.body[b])
