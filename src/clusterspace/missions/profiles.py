"""The profile manager of Fig. 2: the paper's Table I as a kernel.

The profile manager turns the mission type, its parameters, the time and the estimated target state
into the desired cluster state ``C_d`` and velocity ``Ċ_d`` ``(3n,)``:

=================  =====================  ==============================  ==========================
mission            centroid (xc, yc)      orientation θc                  shape
=================  =====================  ==============================  ==========================
``escort``         at the target          constant                        constant
``patrol``         at the target          θ0 + ω·t                        constant
``oriented_escort`` at the target         along the target velocity       constant
``entrapment``     at the target          constant                        shape -> final_shape
``move``           to a goal / waypoints  goal's θc                       constant
=================  =====================  ==============================  ==========================

Oriented escort: θc is measured clockwise from +y (eq. 5, see ``docs/kinematics.md``), so robot 1 leads
along the target velocity ``(Vx, Vy)`` when ``θc = atan2(Vx, Vy)`` — the paper's Table I prints
``atan2(Vy, Vx)``, which matches eq. 5 only at 45° headings. The desired θc turns toward that heading at
most at ``turn_rate`` (with that rate as feed-forward), and holds while the target is not known to move:
its estimated speed is below ``min_speed`` or within ``control.motion_sigmas`` standard deviations of zero.

A move path runs from where the cluster starts (its ``origin``, per episode: the initial poses in a
simulation, where the robots are first measured by a live controller) to the first waypoint, then along
the waypoints (and the goal) shared by all episodes, at ``speed``, its time counted from when it left the
origin; without a speed it is a step to the end. Episodes of a batch may each have their own goal
(``goal`` per episode, no waypoints).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.clusters import ClusterDefinition
from clusterspace.missions.spec import MissionSpec, WaypointPath, check_spec, path_state
from clusterspace.missions.types import MISSION_TYPES
from clusterspace.scalars import clip, hypot, maximum

__all__ = ["ENTRAPMENT", "ESCORT", "MOVE", "ORIENTED_ESCORT", "PATROL", "ProfileModel", "desired",
           "desired_series", "profile_model"]

Array = NDArray[np.float64]

#: The kinds of the kernel, one per mission type (MissionType.profile).
ESCORT, PATROL, ORIENTED_ESCORT, ENTRAPMENT, MOVE = (kind.profile for kind in MISSION_TYPES.values())


class ProfileModel(NamedTuple):
    """The kernels' view of a :class:`~clusterspace.missions.MissionSpec`."""

    kind: int                       # ESCORT ... MOVE
    orientation: float              # rad
    rate: float                     # rad/s
    shape: Array                    # shape variables, in the definition's order
    shape_index: NDArray[np.int64]  # their positions in the cluster vector
    final_shape: Array
    has_final: bool
    contract_start: float           # s
    contract_time: float            # s
    headings: Array                 # (n,) φi of holonomic robots
    has_headings: bool
    min_speed: float                # m/s
    turn_rate: float                # rad/s
    speed: float                    # m/s along a move path
    has_speed: bool
    has_waypoints: bool
    episode_goals: bool             # each episode has its own goal (no waypoints)
    goal_theta: float               # rad: θc of a move
    points: Array                   # (P, 2) the shared part of a move path
    s: Array                        # (P,) its arc length


def profile_model(spec: MissionSpec, definition: ClusterDefinition, episode_goals: bool) -> ProfileModel:
    """The model of ``spec`` for a cluster of ``definition``; ParameterError when the shape (or the
    headings) do not fit the definition (the kernels would read or write past the cluster vector)."""
    check_spec(spec, definition)
    n = definition.n_robots
    points: list[tuple[float, float]] = [tuple(p) for p in (spec.waypoints or ())]  # type: ignore[misc]
    if spec.goal is not None:
        points.append((spec.goal[0], spec.goal[1]))
    path_points, path_s = np.zeros((1, 2)), np.zeros(1)
    if points:   # a move's path
        path_points, path_s = WaypointPath(tuple((float(x), float(y)) for x, y in points),
                                           spec.speed or 1.0).arrays
    return ProfileModel(
        kind=spec.kind.profile, orientation=spec.orientation, rate=spec.rate or 0.0,
        shape=np.asarray(spec.shape, dtype=np.float64),
        shape_index=np.array([definition.index(v) for v in definition.shape_variables], dtype=np.int64),
        final_shape=np.asarray(spec.final_shape or spec.shape, dtype=np.float64),
        has_final=spec.final_shape is not None, contract_start=spec.contract_start or 0.0,
        contract_time=spec.contract_time or 1.0,
        headings=np.asarray(spec.headings or (0.0,) * n, dtype=np.float64),
        has_headings=spec.headings is not None,
        min_speed=spec.min_speed or 0.0, turn_rate=spec.turn_rate or 0.0, speed=spec.speed or 0.0,
        has_speed=spec.speed is not None, has_waypoints=bool(spec.waypoints), episode_goals=episode_goals,
        goal_theta=spec.goal[2] if spec.goal is not None else spec.orientation,
        points=np.ascontiguousarray(path_points), s=np.ascontiguousarray(path_s))


@kernel(inline=True)
def _move(model: ProfileModel, t: float, origin: Array, goal: Array, C: Array, Cdot: Array) -> None:
    """The desired centroid and its velocity of a move ``t`` (s) after it left ``origin``, and θc."""
    speed = model.speed
    if model.episode_goals and not model.has_waypoints:  # a straight path (or step) to this episode's goal
        if not model.has_speed:
            C[0], C[1] = goal[0], goal[1]
        else:
            l0, l1 = goal[0] - origin[0], goal[1] - origin[1]
            length = hypot(l0, l1)
            travelled = min(speed * t, length)
            size = maximum(length, 1e-300)
            d0, d1 = l0 / size, l1 / size
            C[0] = origin[0] + travelled * d0
            C[1] = origin[1] + travelled * d1
            if speed * t < length:
                Cdot[0], Cdot[1] = speed * d0, speed * d1
        C[2] = goal[2]
        return
    points = model.points
    if not model.has_speed:
        last = points.shape[0] - 1
        C[0], C[1] = points[last, 0], points[last, 1]
    else:
        l0, l1 = points[0, 0] - origin[0], points[0, 1] - origin[1]
        lead_length = hypot(l0, l1)
        lead_time = lead_length / speed
        sp0, sp1, sv0, sv1 = path_state(points, model.s, speed, 0.0, t - lead_time)
        size = maximum(lead_length, 1e-300)
        d0, d1 = l0 / size, l1 / size
        if t < lead_time:
            C[0] = origin[0] + speed * t * d0
            C[1] = origin[1] + speed * t * d1
            Cdot[0], Cdot[1] = speed * d0, speed * d1
        else:
            C[0], C[1], Cdot[0], Cdot[1] = sp0, sp1, sv0, sv1
    C[2] = goal[2] if model.episode_goals else model.goal_theta


@kernel(inline=True)
def desired(model: ProfileModel, t: float, dt: float, px: float, py: float, vx: float, vy: float,
            moving: bool, origin: Array, start: float, goal: Array, orientation: Array, C: Array,
            Cdot: Array) -> None:
    """The desired state ``C (3n,)`` and velocity ``Cdot (3n,)`` at time ``t`` (s), ``dt`` (s) after the
    previous call, from the target estimate ``(px, py, vx, vy)`` (``moving``: known to move; ignored by
    ``move``). ``origin (3,)``, ``start`` (s) and ``goal (3,)``: where and when this episode's move path
    starts, and its own goal; ``orientation (1,)``: the held θc of the oriented escort, updated."""
    for j in range(C.shape[0]):
        C[j] = 0.0
        Cdot[j] = 0.0
    kind = model.kind
    if kind == MOVE:
        _move(model, t - start, origin, goal, C, Cdot)
    else:
        C[0], C[1] = px, py
        Cdot[0], Cdot[1] = vx, vy
        if kind == PATROL:
            C[2] = wrap(model.orientation + model.rate * t)
            Cdot[2] = model.rate
        elif kind == ORIENTED_ESCORT:
            speed = hypot(vx, vy)
            heading = math.atan2(vx, vy)  # clockwise from +y
            limit = model.turn_rate * dt
            step = clip(wrap(heading - orientation[0]), -model.turn_rate * dt, limit)
            if not (moving and speed >= model.min_speed):
                step = 0.0
            orientation[0] = wrap(orientation[0] + step)
            C[2] = orientation[0]
            Cdot[2] = step / dt if dt > 0 else 0.0
        else:
            C[2] = model.orientation
    progress = (t - model.contract_start) / model.contract_time if model.has_final else 0.0
    for j in range(model.shape_index.size):
        value, rate = model.shape[j], 0.0
        if model.has_final:
            final = model.final_shape[j]
            if progress >= 1:
                value = final
            elif progress > 0:
                rate = (final - value) / model.contract_time
                value = value + progress * (final - value)
        C[model.shape_index[j]] = value
        Cdot[model.shape_index[j]] = rate
    if model.has_headings:
        for i in range(model.headings.shape[0]):
            C[3 + i] = model.headings[i]


@kernel()
def desired_series(model: ProfileModel, t: Array, target: Array, origin: Array, goal: Array,
                   orientation: Array, C: Array, Cdot: Array) -> None:
    """:func:`desired` at the increasing times ``t (T,)`` in turn, from the target's state ``target (T, 4)``
    ``(x, y, vx, vy)`` (moving while its speed is not zero), into ``C (T, 3n)`` and ``Cdot (T, 3n)``: the
    profile a mission asks of a perfectly tracked target (what :mod:`clusterspace.preflight` checks the
    robots' limits against)."""
    previous = t[0]
    for i in range(t.shape[0]):
        moving = target[i, 2] != 0.0 or target[i, 3] != 0.0
        desired(model, t[i], t[i] - previous, target[i, 0], target[i, 1], target[i, 2], target[i, 3], moving,
                origin, 0.0, goal, orientation, C[i], Cdot[i])
        previous = t[i]

