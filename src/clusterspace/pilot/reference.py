"""What the pilot's inputs ask of the desired cluster state, within the robots' limits and clear of
singular shapes (the functional core of the pilot; no I/O).

The pilot owns some of the cluster variables, in three groups (:data:`GROUPS`): the ``centroid``
(``xc, yc``), the ``orientation`` (``θc``) and the ``shape`` (the definition's shape variables); the
mission's profile keeps the rest. Its inputs are axes in [-1, 1] (:class:`Axes`): ``x``, ``y`` move the
centroid in the world frame, ``turn`` turns the formation counter-clockwise, ``scale`` grows every length
of the shape together, and one axis per shape variable changes it alone. :func:`rates` turns them into a
desired cluster velocity at the set speed, and :func:`govern` takes one control period of it:

1. the robot velocities it asks for, ``J⁻¹ Ċ`` (:func:`clusterspace.clusters.abi.robot_velocity`, the
   controller's), are scaled by one factor so that no robot is asked more than
   :attr:`Envelope.max_speed` (:func:`clusterspace.control.pid.formation_scale`, the controller's);
2. a step that would take the desired shape past :attr:`Envelope.condition_limit` of the controller's
   κ_F = ‖J‖_F ‖J⁻¹‖_F, onto one of the definition's singular configurations, or bring two robots
   closer than :attr:`Envelope.min_separation`, is refused (first without its shape part, then whole)
   unless it moves away from that limit.

This is a reference for the controller, not a control law: the controller of the mission (its PID,
saturation, avoidance and safety layer) tracks it, with the pilot's rate as its feed-forward.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.clusters import ClusterDefinition, abi
from clusterspace.control.pid import formation_scale
from clusterspace.missions import Mission

__all__ = ["GROUPS", "Axes", "Envelope", "PilotParams", "describe", "envelope", "govern", "group_mask",
           "mode_name", "parse_mode", "prepare", "rates"]

Array = NDArray[np.float64]

#: The groups of cluster variables a pilot can own, in the order mode names list them.
GROUPS = ("centroid", "orientation", "shape")
#: The mode in which the pilot owns nothing.
MISSION_MODE = "mission"


@dataclasses.dataclass(frozen=True)
class PilotParams:
    """The pilot's tuning (``docs/pilot.md``): how fast its inputs move the desired state, how far it keeps
    the desired state from the robots' limits and from singular shapes, and when a silent page or an input
    that is not re-sent holds it. :class:`~clusterspace.pilot.session.Pilot` reads it, and its page is told
    the timeouts and the speed range."""

    #: of the robots' max_speed (and max_turn_rate): the most the pilot's motion asks of any robot; the
    #: rest is the controller's, to correct errors
    speed_fraction: float = 0.8
    #: of control.condition_threshold: κ_F above which a shape change that raises it is refused, well
    #: before the controller scales its commands down (at the threshold)
    condition_fraction: float = 0.5
    clearance: float = 0.2               # m kept between two robots' bodies by a shape change
    turn_rate: float = 0.6               # rad/s of θc at full input and full speed
    length_rate: float = 0.5             # m/s of a length shape variable at full input and full speed
    angle_rate: float = 0.5              # rad/s of an angle shape variable, likewise
    scale_rate: float = 0.25             # 1/s: the scale axis changes every length by this of itself
    #: s without a message from the pilot's page after which the pilot counts as gone (5 of its
    #: heartbeats, sent every 100 ms)
    heartbeat_timeout: float = 0.5
    #: s after which axes that were not sent again count as released (a page re-sends held inputs every
    #: 50 ms): a lost key-up cannot keep the cluster moving
    input_timeout: float = 0.3
    speed_range: tuple[float, float] = (0.05, 1.0)   # the speed setting's range: a fraction of full speed
    default_speed: float = 0.4           # the speed setting a session starts with


def group_mask(definition: ClusterDefinition, groups: Iterable[str]) -> NDArray[np.bool_]:
    """The cluster variables ``(3n,)`` of ``groups`` (names from :data:`GROUPS`)."""
    mask = np.zeros(definition.size, dtype=bool)
    for group in groups:
        if group == "centroid":
            mask[:2] = True
        elif group == "orientation":
            mask[2] = True
        elif group == "shape":
            mask[[definition.index(v) for v in definition.shape_variables]] = True
        else:
            raise ValueError(f"unknown group {group!r}: expected one of {', '.join(GROUPS)}")
    return mask


def mode_name(groups: Iterable[str]) -> str:
    """``"centroid+shape"``, ...: the groups in :data:`GROUPS` order, or ``"mission"`` for none."""
    chosen = set(groups)
    return "+".join(g for g in GROUPS if g in chosen) or MISSION_MODE


def parse_mode(name: str) -> tuple[str, ...]:
    """The groups of a mode name (:func:`mode_name`); ValueError naming what is wrong."""
    if name == MISSION_MODE:
        return ()
    parts = name.split("+")
    unknown = [p for p in parts if p not in GROUPS]
    if unknown or len(set(parts)) != len(parts):
        raise ValueError(f"mode {name!r}: expected {MISSION_MODE!r} or groups from {', '.join(GROUPS)} "
                         "joined by '+', each once")
    return tuple(g for g in GROUPS if g in parts)


@dataclasses.dataclass(frozen=True)
class Envelope:
    """Where and how fast the pilot may take the desired state."""

    max_speed: float          # m/s: robot speed the pilot's motion may ask of any robot
    max_turn_rate: float      # rad/s: likewise for holonomic robots' yaw rates
    holonomic: bool
    condition_limit: float    # κ_F above which shape changes that raise it are refused
    min_separation: float     # m: robot centres closer than this refuse changes that bring them closer
    speed: float              # m/s: the centroid's speed at full input and full speed setting
    params: PilotParams       # the rates of the other variables


def envelope(mission: Mission, params: PilotParams | None = None) -> Envelope:
    """The envelope of ``mission``'s robots and controller, with the pilot's ``params`` (the defaults)."""
    robots, p = mission.robots, params or PilotParams()
    return Envelope(max_speed=p.speed_fraction * robots.max_speed,
                    max_turn_rate=p.speed_fraction * robots.max_turn_rate,
                    holonomic=robots.model == "holonomic",
                    condition_limit=p.condition_fraction * mission.control.condition_threshold,
                    min_separation=2 * robots.radius + p.clearance, speed=robots.max_speed, params=p)


@dataclasses.dataclass(frozen=True)
class Axes:
    """The pilot's inputs, each in [-1, 1] (0: not held)."""

    x: float = 0.0            # centroid along world +x
    y: float = 0.0            # centroid along world +y
    turn: float = 0.0         # the formation counter-clockwise
    scale: float = 0.0        # every length of the shape, together
    shape: Mapping[str, float] = dataclasses.field(default_factory=dict)  # one shape variable each

    @property
    def held(self) -> bool:
        """Whether any input is away from zero."""
        return any(v != 0.0 for v in (self.x, self.y, self.turn, self.scale, *self.shape.values()))


def rates(definition: ClusterDefinition, env: Envelope, axes: Axes, C: Array, speed: float,
          sign: float) -> Array:
    """The desired cluster velocity ``(3n,)`` the axes ask for at the cluster state ``C`` and the speed
    setting ``speed`` in (0, 1]; ``sign``: how θc turns the formation
    (:meth:`~clusterspace.clusters.ClusterDefinition.turn_direction`; +1 where it does not turn it
    rigidly)."""
    p, rate = env.params, np.zeros(definition.size)
    rate[0], rate[1] = axes.x * speed * env.speed, axes.y * speed * env.speed
    rate[2] = sign * axes.turn * speed * p.turn_rate
    for j in (definition.index(v) for v in definition.shape_variables):
        if definition.units[j] == "m":
            rate[j] += axes.scale * speed * p.scale_rate * C[j]
    for name, value in axes.shape.items():
        j = definition.index(name)
        rate[j] += value * speed * (p.length_rate if definition.units[j] == "m" else p.angle_rate)
    return rate


@dataclasses.dataclass(frozen=True)
class Governed:
    """One period of the pilot's motion."""

    desired: Array            # (3n,) the desired state after the period
    rate: Array               # (3n,) the rate taken (its feed-forward)
    limit: str                # "" or what held the motion back: speed, condition, separation, singular
    condition: float          # κ_F of the desired state after the period


def _measure(definition: ClusterDefinition, C: Array, guess: Array | None
             ) -> tuple[float, float, Array | None]:
    """κ_F and the smallest robot separation of the cluster state ``C``, and its robot poses (None where
    ``C`` or its poses are singular)."""
    if any(bool(mask) for _, mask in definition.cluster_singularities(C)):
        return math.inf, 0.0, None
    R, _ = definition.raw_inverse(C, guess)
    if not np.all(np.isfinite(R)) or any(bool(mask) for _, mask in definition.robot_singularities(R)):
        return math.inf, 0.0, None
    size = definition.size
    condition = abi.robot_velocity(definition.kinematics, np.ascontiguousarray(R), np.ascontiguousarray(C),
                                   np.zeros(size), np.zeros(size), np.zeros(abi.work_size(size)))
    xy = R.reshape(-1, 3)[:, :2]
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1)[np.triu_indices(len(xy), 1)]
    return float(condition), float(gaps.min()), R


def _badness(env: Envelope, condition: float, separation: float) -> tuple[float, str]:
    """How far outside the envelope a state is (above 1: outside; larger is worse) and which limit."""
    by_condition = condition / env.condition_limit
    by_separation = env.min_separation / max(separation, 1e-12)
    return (by_condition, "condition") if by_condition >= by_separation else (by_separation, "separation")


def govern(definition: ClusterDefinition, env: Envelope, C: Array, rate: Array, dt: float,
           owned: NDArray[np.bool_]) -> Governed:
    """One period ``dt`` of the pilot's ``rate (3n,)`` from the desired state ``C (3n,)``, for the variables
    ``owned (3n,)`` (the others keep their values and get no rate). See the module doc for the limits."""
    rate = np.where(owned, rate, 0.0)
    condition, separation, R = _measure(definition, C, None)
    if not rate.any():
        return Governed(C.copy(), rate, "", condition)
    if R is None:
        return Governed(C.copy(), np.zeros_like(rate), "singular", condition)
    size = definition.size
    rdot = np.zeros(size)
    abi.robot_velocity(definition.kinematics, np.ascontiguousarray(R), np.ascontiguousarray(C), rate, rdot,
                       np.zeros(abi.work_size(size)))
    scale = formation_scale(rdot, env.max_speed, env.max_turn_rate, env.holonomic)
    limit = "speed" if scale < 1.0 - 1e-9 else ""
    rate = rate * scale
    now, _ = _badness(env, condition, separation)
    shape = group_mask(definition, ["shape"])
    reason = ""
    for attempt in (rate, np.where(shape, 0.0, rate)):   # the whole step, then without its shape part
        if not attempt.any():
            break
        candidate = C + attempt * dt
        turned = definition.angular & (attempt != 0.0)
        candidate[turned] = wrap(candidate[turned])
        cond, sep, after = _measure(definition, candidate, R)
        if after is None:
            reason = "singular"
            continue
        bad, which = _badness(env, cond, sep)
        if bad <= 1.0 or bad <= now:
            return Governed(candidate, attempt, limit if attempt is rate else reason, cond)
        reason = which
    return Governed(C.copy(), np.zeros_like(rate), reason, condition)


def prepare(definition: ClusterDefinition) -> None:
    """Compile (or load) the kernels :func:`govern` calls, for ``definition``'s arrays: done before a
    session starts, so that its first ticks do not wait for them."""
    size = definition.size
    zeros = np.zeros(size)
    abi.robot_velocity(definition.kinematics, zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(),
                       np.zeros(abi.work_size(size)))
    formation_scale(zeros.copy(), 1.0, 1.0, False)


def describe(definition: ClusterDefinition) -> dict[str, list[str] | int | str]:
    """What the page needs to know of a cluster definition."""
    return {"name": definition.name, "n": definition.n_robots, "variables": list(definition.variables),
            "units": list(definition.units), "shape_variables": list(definition.shape_variables),
            "headings": list(definition.heading_variables)}
