"""The simulated world: the truth of every tracked body, its physics, and what the tracker reports of it.

Bodies are the robots (n), then the target (if any), then the obstacles (k): ``m = n + [target] + k``
tracked bodies, each a pose ``(x, y, θ)`` (obstacles: θ = 0; the target: its heading of motion). The
robots move with the commands they are sent, through their speed and acceleration limits, integrated
exactly at the physics rate (``substeps`` per control tick); the target and obstacles on paths follow
tables of their poses (:func:`tables`, computed ahead per block of ticks), the other obstacles move with
constant velocity from their start. The truth of every physics step goes into a ring from which the
tracker reads it one latency late (:mod:`clusterspace.sensing.tracker`).

The same kernels run the simulator's episodes and ``clusterspace fleet`` (simulated robots on ROS 2).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.missions import Mission, Obstacle, WaypointPath
from clusterspace.robots import Limits, integrate, limit_commands
from clusterspace.scalars import copy1, copy2
from clusterspace.sensing.tracker import delayed, history_lag, measure

__all__ = ["Tables", "WorldModel", "WorldState", "advance", "bodies", "sense", "tables", "world"]

Array = NDArray[np.float64]


class WorldModel(NamedTuple):
    """The world's constants."""

    limits: Limits
    dt: float                      # s, one physics step
    substeps: int                  # physics steps per control tick
    whole: int                     # the tracker latency in physics steps ...
    frac: float                    # ... and the fraction of one
    position_noise: float          # m, 1σ
    heading_noise: float           # rad, 1σ
    dropout: float
    has_target: bool
    on_path: NDArray[np.bool_]     # (k,) obstacles that follow a path (the others: start + t·velocity)


class WorldState(NamedTuple):
    """The truth, per episode (leading axis B)."""

    poses: Array                   # (B, n, 3) robots
    velocity: Array                # (B, n, 3) their body velocities
    history: Array                 # (B, H, m, 3) ring of the true bodies at every physics step
    newest: NDArray[np.int64]      # (B,) its newest entry
    obstacle_start: Array          # (B, k, 2) constant-velocity obstacles at t = 0
    obstacle_velocity: Array       # (B, k, 2)


class Tables(NamedTuple):
    """The bodies that move on their own over a block of L ticks, shared by every episode."""

    t: Array                       # (L,) tick times
    target: Array                  # (L, 3) the target's pose at the ticks ...
    target_steps: Array            # (L, S, 3) ... and after each physics step
    obstacles: Array               # (L, k, 2) obstacles on paths at the ticks ...
    obstacle_steps: Array          # (L, S, k, 2) ... and after each physics step
    step_t: Array                  # (L, S) the times after each physics step


def world(mission: Mission, initial_poses: Array, obstacle_start: Array, obstacle_velocity: Array, *,
          target: WaypointPath | bool | None = True, obstacles: tuple[Obstacle, ...] | None = None
          ) -> tuple[WorldModel, WorldState]:
    """The world of ``mission`` for B episodes with robots at ``initial_poses (B, n, 3)`` and the
    constant-velocity obstacles' ``obstacle_start``/``obstacle_velocity (B, k, 2)``. ``target`` (the
    mission's by default; None: no target) and ``obstacles`` (default the mission's) choose other bodies,
    e.g. the ones one process of ``clusterspace fleet`` simulates."""
    target = mission.target if target is True else (target or None)
    obstacles = mission.obstacles if obstacles is None else obstacles
    tracker = mission.tracker
    substeps = mission.substeps
    dt = tracker.period / substeps
    whole, frac = history_lag(tracker.latency, dt)
    model = WorldModel(mission.robots.limits(), dt, substeps, whole, frac, tracker.position_noise,
                       tracker.heading_noise, tracker.dropout, target is not None,
                       np.array([ob.path is not None for ob in obstacles], dtype=bool))
    batch, n = initial_poses.shape[:2]
    k = len(obstacles)
    start = np.array(obstacle_start, dtype=np.float64).reshape(batch, k, 2)
    first = tables(target, obstacles, np.zeros(1), substeps, dt)
    bodies0 = np.zeros((batch, n + int(target is not None) + k, 3))
    bodies0[:, :n] = initial_poses
    if target is not None:
        bodies0[:, n] = first.target[0]
    for j in range(k):
        bodies0[:, -k + j, :2] = first.obstacles[0, j] if model.on_path[j] else start[:, j]
    state = WorldState(
        poses=np.array(initial_poses, dtype=np.float64), velocity=np.zeros((batch, n, 3)),
        history=np.repeat(bodies0[:, None], whole + 2, axis=1), newest=np.zeros(batch, dtype=np.int64),
        obstacle_start=start,
        obstacle_velocity=np.array(obstacle_velocity, dtype=np.float64).reshape(batch, k, 2))
    return model, state


def tables(target: WaypointPath | None, obstacles: tuple[Obstacle, ...] | list[Obstacle], t: Array,
           substeps: int, dt: float) -> Tables:
    """The target's and the path obstacles' poses at the tick times ``t (L,)`` and after each of the
    ``substeps`` physics steps of ``dt`` s that follow each."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    step_t = np.ascontiguousarray(t[:, None] + (np.arange(substeps) + 1) * dt)
    k = len(obstacles)
    path_at, path_steps = np.zeros((t.size, k, 2)), np.zeros((t.size, substeps, k, 2))
    for j, ob in enumerate(obstacles):
        if ob.path is not None:
            path_at[:, j] = ob.path.state(t)[0]
            path_steps[:, :, j] = ob.path.state(step_t)[0]
    if target is not None:
        at, steps = target.poses(t), target.poses(step_t)
    else:
        at, steps = np.zeros((t.size, 3)), np.zeros((t.size, substeps, 3))
    return Tables(t, np.ascontiguousarray(at), np.ascontiguousarray(steps), path_at, path_steps, step_t)


@kernel(inline=True)
def bodies(b: int, model: WorldModel, st: WorldState, tb: Tables, row: int, sub: int, out: Array) -> None:
    """The true poses of every tracked body ``out (m, 3)`` of episode ``b`` at tick ``row`` of the tables
    (``sub < 0``), or after its physics step ``sub``."""
    poses = st.poses[b]
    n = poses.shape[0]
    copy2(out[:n], poses)
    first = n
    if model.has_target:
        copy1(out[n], tb.target[row] if sub < 0 else tb.target_steps[row, sub])
        first += 1
    t = tb.t[row] if sub < 0 else tb.step_t[row, sub]
    for j in range(model.on_path.size):
        if model.on_path[j]:
            p = tb.obstacles[row, j] if sub < 0 else tb.obstacle_steps[row, sub, j]
            out[first + j, 0], out[first + j, 1] = p[0], p[1]
        else:
            out[first + j, 0] = st.obstacle_start[b, j, 0] + t * st.obstacle_velocity[b, j, 0]
            out[first + j, 1] = st.obstacle_start[b, j, 1] + t * st.obstacle_velocity[b, j, 1]
        out[first + j, 2] = 0.0


@kernel(inline=True)
def sense(b: int, model: WorldModel, st: WorldState, normals: Array, uniforms: Array, out: Array) -> None:
    """What the tracker reports of every body now, ``out (m, 3)``: the truth one latency ago with noise
    (``normals (m, 3)``, ``uniforms (m,)`` of this tick), NaN where lost."""
    delayed(st.history[b], st.newest[b], model.whole, model.frac, out)
    measure(out, normals, uniforms, model.position_noise, model.heading_noise, model.dropout)


@kernel(inline=True)
def advance(b: int, model: WorldModel, st: WorldState, tb: Tables, row: int, command: Array) -> None:
    """Run the physics over the control tick at ``row``: the robots of episode ``b`` move with ``command
    (n, 3)`` through their limits, and every step's truth goes into the history ring."""
    history = st.history[b]
    size = history.shape[0]
    for s in range(model.substeps):
        limit_commands(command, st.velocity[b], model.limits, model.dt)
        integrate(st.poses[b], st.velocity[b], model.dt)
        newest = (st.newest[b] + 1) % size
        st.newest[b] = newest
        bodies(b, model, st, tb, row, s, history[newest])

