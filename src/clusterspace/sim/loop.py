"""The simulation loop: the world, the tracker and the controller wired together, per episode (kernels).

At every control tick of an episode: the tracker reports every body (:func:`~clusterspace.sim.world.sense`),
the controller steps on what it reports (:func:`clusterspace.control.step.step`), the tick is scored
(:func:`clusterspace.metrics.score`) and/or recorded (:class:`Record`), and the world advances through
its physics steps (:func:`~clusterspace.sim.world.advance`). :func:`run` runs every episode of a batch
over a block of ticks; :func:`clusterspace._jit.split` runs slices of the batch on parallel threads.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.channels import CHANNELS, Channel, dtype, shape, width
from clusterspace.control.step import Model, State, Tick, step
from clusterspace.metrics import Score, ScoreModel, score
from clusterspace.scalars import copy2
from clusterspace.sim.world import Tables, WorldModel, WorldState, advance, bodies, sense

__all__ = ["Loop", "Record", "named", "record_arrays", "run", "sources"]

Array = NDArray[np.float64]


class Record(NamedTuple):
    """Every tick of every episode, episode-major: one array ``(B, T, width)`` per recorded channel
    (:data:`clusterspace.channels.CHANNELS` but the derived cluster state), grouped by where the loop
    takes it from and its kind, each group in the table's order (:func:`named` gives them by name)."""

    world: tuple[Array, ...]       # the bodies' channels (truth, measured), float
    floats: tuple[Array, ...]      # the Tick fields' channels, by kind
    bools: tuple[NDArray[np.bool_], ...]
    statuses: tuple[NDArray[np.int8], ...]
    first_body: NDArray[np.int64]  # (W,) each world channel's first body row ...
    bodies: NDArray[np.int64]      # (W,) ... its number of bodies ...
    coordinates: NDArray[np.int64]  # (W,) ... and of coordinates per body
    measured: NDArray[np.bool_]    # (W,) whether it is what the tracker reported (else the truth)


class Sources(NamedTuple):
    """The Tick fields of the recorded channels, as ``(B, width)`` views, grouped as in :class:`Record`."""

    floats: tuple[Array, ...]
    bools: tuple[NDArray[np.bool_], ...]
    statuses: tuple[NDArray[np.int8], ...]


#: The recorded channels by group: the bodies' (world) and the Tick fields' by kind.
_WORLD = tuple(c for c in CHANNELS if c.source in ("truth", "measured"))
_TICK = {kind: tuple(c for c in CHANNELS if c.source == "tick" and c.kind == kind)
         for kind in ("float", "bool", "status")}


def record_arrays(batch: int, ticks: int, n: int, k: int, has_target: bool = True) -> Record:
    """An empty record of ``ticks`` ticks (0: record nothing) of ``batch`` episodes of ``n`` robots and ``k``
    obstacles (bodies never measured, and the target of a mission without one, stay NaN)."""
    def arrays(group: tuple[Channel, ...]) -> tuple[Any, ...]:
        return tuple(np.full((batch, ticks, width(c, n, k)), np.nan if c.kind == "float" else 0,
                             dtype=dtype(c)) for c in group)

    rows = {"robots": (0, n), "target": (n, int(has_target)), "obstacles": (n + int(has_target), k)}
    return Record(arrays(_WORLD), arrays(_TICK["float"]), arrays(_TICK["bool"]), arrays(_TICK["status"]),
                  np.array([rows[c.bodies][0] for c in _WORLD], dtype=np.int64),
                  np.array([rows[c.bodies][1] for c in _WORLD], dtype=np.int64),
                  np.array([width(c, 1, 1) for c in _WORLD], dtype=np.int64),
                  np.array([c.source == "measured" for c in _WORLD]))


def sources(io: Tick) -> Sources:
    """The recorded Tick fields of ``io``, as :class:`Sources`."""
    def views(group: tuple[Channel, ...]) -> tuple[Any, ...]:
        return tuple(np.ascontiguousarray(getattr(io, c.field or c.name)).reshape(len(io.status), -1)
                     for c in group)

    return Sources(views(_TICK["float"]), views(_TICK["bool"]), views(_TICK["status"]))


def named(record: Record, n: int, k: int) -> dict[str, NDArray[Any]]:
    """The record's arrays by channel name, each ``(B, T, *shape)`` (views)."""
    out: dict[str, NDArray[Any]] = {}
    groups: tuple[tuple[tuple[Channel, ...], tuple[NDArray[Any], ...]], ...] = (
        (_WORLD, record.world), (_TICK["float"], record.floats), (_TICK["bool"], record.bools),
        (_TICK["status"], record.statuses))
    for group, arrays in groups:
        for channel, array in zip(group, arrays, strict=True):
            out[channel.name] = array.reshape(*array.shape[:2], *shape(channel, n, k))
    return out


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
    sources: Sources               # the Tick fields recorded
    scoring: ScoreModel
    score: Score


@kernel(inline=True)
def _record(b: int, row: int, truth: Array, measured: Array, rec: Record, src: Sources) -> None:
    """The tick of episode ``b`` into row ``row`` of the record: every channel of the table."""
    for c in range(len(rec.world)):
        seen, out = measured if rec.measured[c] else truth, rec.world[c]
        j = 0
        for body in range(rec.first_body[c], rec.first_body[c] + rec.bodies[c]):
            for column in range(rec.coordinates[c]):
                out[b, row, j] = seen[body, column]
                j += 1
    for c in range(len(rec.floats)):
        for j in range(src.floats[c].shape[1]):
            rec.floats[c][b, row, j] = src.floats[c][b, j]
    for c in range(len(rec.bools)):
        for j in range(src.bools[c].shape[1]):
            rec.bools[c][b, row, j] = src.bools[c][b, j]
    for c in range(len(rec.statuses)):
        for j in range(src.statuses[c].shape[1]):
            rec.statuses[c][b, row, j] = src.statuses[c][b, j]


@kernel()
def run(slot: int, start: int, stop: int, first: int, noise_row: int, table_row: int, count: int, lp: Loop,
        tb: Tables, recording: bool, record_row: int = 0) -> None:
    """Episodes ``start .. stop``, one after the other in the controller's scratch ``slot``, over the
    ``count`` ticks ``first ...`` (rows ``noise_row ...`` of the noise block, ``table_row ...`` of the
    tables), scored and, with ``recording``, recorded from row ``record_row`` of the record on;
    :func:`clusterspace._jit.split` runs slices of a batch on parallel threads, each slice in its own
    slot.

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
                _record(b, record_row + j, truth, measured, lp.record, lp.sources)
            advance(b, wm, ws, tb, row, io.body[b])
