"""Checks of a mission before it runs: what a valid mission file can still ask that the robots cannot do.

The parser rejects what is malformed or singular; :func:`check_mission` looks at what is well-formed but
will make the run go wrong, and says why, in one line per problem (``clusterspace validate`` and
``clusterspace run`` print them as warnings):

- a robot whose place in the formation lies inside the target's avoidance region (plus the safety
  margin) — always so when the cluster's frame sits on a robot (``triangle_leader``, the tutorial's
  ``leader_offset``) and the mission puts the frame on the target: the robot is driven at the target,
  against its avoidance region, and stalls there, while the formation never forms;
- a robot whose place lies inside the target's detection region: the field pushes it out of formation
  all the time;
- two robots whose places are closer than two robot radii (``robots.radius``): their bodies overlap;
- a profile faster than the robots: the speed (and, for differential drive, the turn rate) each robot
  needs to hold its place while the formation follows the target, turns (``patrol``, ``oriented_escort``)
  and changes shape (``entrapment``) or moves, against ``robots.max_speed`` and ``robots.max_turn_rate``
  (:func:`required_motion`).

The places are the inverse kinematics of the desired cluster state with the frame at the origin, for
every orientation the mission asks for (sampled round the circle for ``patrol`` and ``oriented_escort``)
and every shape (sampled along an ``entrapment``'s contraction).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

from clusterspace.avoidance import ellipsoidal_distance
from clusterspace.channels import record_bytes
from clusterspace.errors import ClusterspaceError
from clusterspace.missions import Mission

__all__ = ["check_mission", "formation_places", "required_motion"]

Array = NDArray[np.float64]

#: Below this distance (m) from the frame's origin a robot's place counts as on the origin.
_ON_ORIGIN = 1e-6


def _orientations(mission: Mission) -> list[float]:
    spec = mission.mission
    if spec.kind.turns:   # every orientation occurs
        return list(np.linspace(-math.pi, math.pi, 36, endpoint=False))
    return [spec.orientation] + ([spec.goal[2]] if spec.goal is not None else [])


def _shapes(mission: Mission) -> list[tuple[float, ...]]:
    spec = mission.mission
    if spec.final_shape is None:
        return [spec.shape]
    start, end = np.asarray(spec.shape), np.asarray(spec.final_shape)
    return [tuple(start + s * (end - start)) for s in np.linspace(0.0, 1.0, 11)]


def formation_places(mission: Mission) -> Array:
    """The robots' places ``(K, n, 2)`` (m) relative to the origin of the cluster frame, ``(xc, yc)``,
    for each of K desired orientations and shapes of the mission (the ones whose inverse kinematics
    exist)."""
    definition = mission.definition()
    n = definition.n_robots
    places = []
    for thetac, shape in itertools.product(_orientations(mission), _shapes(mission)):
        state = np.zeros(definition.size)
        state[2] = thetac
        state[3 + n:] = shape
        try:
            poses = definition.inverse(state)
        except (ClusterspaceError, ValueError):   # a shape on the way that has no configuration
            continue
        places.append(np.asarray(poses, dtype=np.float64).reshape(n, 3)[:, :2])
    return np.array(places).reshape(-1, n, 2)


#: At most this many instants of a profile are checked (:func:`required_motion`).
_SAMPLES = 4000
#: A change of a robot's direction of travel by more than this between two instants is a corner of a path
#: (the robot stops and turns there), not a turn rate its limits must meet.
_CORNER = math.radians(45.0)
#: s: a differential-drive robot's turn rate is what its direction of travel turns over this long, so that
#: a step of its velocity (the target starting or stopping) is not taken for a turn.
_TURN_WINDOW = 2.0
#: ... counted only where the robot moves at least this fraction of its top speed (slower, it turns on the
#: spot at no cost to its place).
_TURNING_SPEED = 0.2


def required_motion(mission: Mission) -> tuple[Array, Array, Array]:
    """What the mission's profile asks of each robot when the target is where its path says: at the times
    ``t (T,)`` (s; every control tick, or at most :data:`_SAMPLES` instants) the speed ``(T, n)`` (m/s) of
    each robot's place in the desired formation, and its turn rate ``(T, n)`` (rad/s): for differential
    drive the rate its direction of travel turns, sustained over :data:`_TURN_WINDOW` while it moves at
    :data:`_TURNING_SPEED` of its top speed or faster (0 elsewhere, and across a corner of a path, where it
    stops and turns), for holonomic robots the rate of its heading. NaN where the formation has no
    configuration."""
    from clusterspace.missions.profiles import desired_series, profile_model

    definition = mission.definition()
    n, size = definition.n_robots, definition.size
    step = max(mission.tracker.period, mission.duration / _SAMPLES)
    t = np.arange(0.0, mission.duration + 0.5 * step, step)
    target = np.zeros((len(t), 4))
    if mission.target is not None:
        position, velocity = mission.target.state(t)
        target = np.ascontiguousarray(np.concatenate([position, velocity], axis=-1))
    origin = np.zeros(3)
    if not mission.mission.kind.follows_target:   # the profile starts where the cluster does
        origin = definition.raw_forward(np.asarray(mission.initial_poses, dtype=np.float64).ravel())[:3]
    C, Cdot = np.zeros((len(t), size)), np.zeros((len(t), size))
    desired_series(profile_model(mission.mission, definition, False), t, target, origin, np.zeros(3),
                   np.array([mission.mission.orientation]), C, Cdot)
    with np.errstate(all="ignore"):
        R, _ = definition.raw_inverse(C)
        rdot = np.einsum("tij,tj->ti", definition.raw_inverse_jacobian(C, guess=R), Cdot)
    velocity = rdot.reshape(-1, n, 3)
    speed = np.hypot(velocity[..., 0], velocity[..., 1])
    if mission.robots.model == "holonomic":
        return t, speed, np.abs(velocity[..., 2])
    turn = np.zeros_like(speed)
    w = max(1, round(_TURN_WINDOW / step))
    if len(t) > w:
        heading = np.exp(1j * np.arctan2(velocity[..., 1], velocity[..., 0]))
        steps = np.abs(np.angle(heading[1:] * np.conj(heading[:-1])))
        smooth = np.lib.stride_tricks.sliding_window_view(steps, w, axis=0).max(axis=-1) <= _CORNER
        fast = speed >= _TURNING_SPEED * mission.robots.max_speed
        moving = np.lib.stride_tricks.sliding_window_view(fast, w + 1, axis=0).all(axis=-1)
        change = np.abs(np.angle(heading[w:] * np.conj(heading[:-w])))
        turn[w:] = np.where(smooth & moving, change / (w * step), 0.0)
    return t, speed, turn


def _feasibility(mission: Mission) -> list[str]:
    """The robots' limits against :func:`required_motion`, a warning each that the profile exceeds."""
    t, speed, turn = required_motion(mission)
    robots = mission.robots
    holonomic = robots.model == "holonomic"
    problems = []
    asked = f"to keep its place in the {mission.mission.type}'s formation"
    for need, limit, key, unit, what in ((speed, robots.max_speed, "max_speed", "m/s", "speed"),
                                         (turn, robots.max_turn_rate, "max_turn_rate", "rad/s",
                                          "heading rate" if holonomic else "turn rate")):
        peak = np.nanmax(need, axis=0, initial=0.0)
        over = np.flatnonzero(peak > limit * (1.0 + 1e-9))
        if over.size == 0:
            continue
        worst = int(over[np.argmax(peak[over])])
        when = float(t[int(np.nanargmax(need[:, worst]))])
        others = f" (and {over.size - 1} other robot{'s' * (over.size > 2)})" if over.size > 1 else ""
        problems.append(
            f"robot {worst + 1}{others} needs a {what} of up to {peak[worst]:.3g} {unit} {asked} (at t = "
            f"{when:.3g} s), more than robots.{key} = {limit:.3g} {unit}: the formation cannot keep up and "
            f"tracks poorly; slow the mission down or make the formation smaller")
    return problems


def check_mission(mission: Mission) -> list[str]:
    """One line per problem of ``mission`` that the parser cannot reject (see the module doc); empty when
    there is none."""
    places = formation_places(mission)
    spec = mission.mission
    name = mission.cluster if mission.cluster_size is None else f"{mission.cluster}({mission.cluster_size})"
    if len(places) == 0:   # every desired shape: the inverse kinematics found no robot poses
        shape = ", ".join(f"{v} = {x:g}" for v, x in zip(mission.definition().shape_variables, spec.shape,
                                                        strict=True))
        impossible = (f"no shape of the mission has robot poses that make it ({name}'s inverse kinematics "
                      f"find none, e.g. for {shape}): the formation can never form, and the robots chase it "
                      "while every tick is ok; choose a shape the robots can take")
        return [impossible, *_tracker(mission), *_memory(mission)]
    problems: list[str] = []
    field = mission.avoidance.target
    if spec.kind.follows_target and field is not None:
        # The mission puts the frame's origin on the target: a place's eq. 27 distance from the origin is
        # the robot's distance from the target when it stands there.
        d = ellipsoidal_distance(places[..., 0], places[..., 1], 0.0, 0.0, field.nu, field.xi).min(axis=0)
        keep_out = field.avoidance + (mission.safety.margin if mission.safety.enabled else 0.0)
        for i, distance in enumerate(d, start=1):
            if distance < _ON_ORIGIN:
                problems.append(
                    f"robot {i} sits at the origin of the {name} cluster's frame (xc, yc), which "
                    f"{spec.kind.article()} mission puts on the target: the robot is driven at "
                    f"the target, against its avoidance region (r = {field.avoidance:g} m), and stalls "
                    f"there; "
                    f"the formation never forms. Use a cluster whose frame is not on a robot (such as "
                    f"triangle, framed at the centroid), or avoidance.target: null if the target is not a "
                    f"body")
            elif distance < keep_out:
                problems.append(
                    f"robot {i}'s place in the formation is {distance:.3g} m from the target, inside its "
                    f"avoidance region and safety margin (r + margin = {keep_out:g} m): the robot cannot "
                    f"reach it and the formation never forms; make the formation larger (mission.shape)")
            elif distance < field.detection:
                problems.append(
                    f"robot {i}'s place in the formation is {distance:.3g} m from the target, inside its "
                    f"detection region (R = {field.detection:g} m): the field pushes the robot out of "
                    f"formation all the time; make the formation larger (mission.shape) or R smaller")
    contact = 2 * mission.robots.radius
    for i, j in itertools.combinations(range(places.shape[1]), 2):
        gap = float(np.hypot(*(places[:, i] - places[:, j]).T).min())
        if gap < contact:
            problems.append(
                f"robots {i + 1} and {j + 1} are {gap:.3g} m apart in the formation, less than two "
                f"robot radii (2 × robots.radius = {contact:g} m): their bodies would overlap")
    return problems + _feasibility(mission) + _tracker(mission) + _memory(mission)


def _tracker(mission: Mission) -> list[str]:
    """A warning when the tracker is too slow or too late for the safety filter: the filter checks its
    constraints at the ticks, and when a robot at full speed goes farther than its body's radius between
    two measurements (plus their latency), two robots closing on each other can meet between two ticks
    unseen (docs/safety.md, "Assumptions of the guarantee"). At 0.1–0.5 Hz robots of the built-ins (0.5
    m/s, bodies of 0.26 m) collided with no ``unsafe`` tick."""
    safety, tracker, speed = mission.safety, mission.tracker, mission.robots.max_speed
    radius = mission.robots.radius
    reach = speed * (tracker.period + tracker.latency)
    if not safety.enabled or reach <= radius + 1e-9:
        return []
    slack = radius - speed * tracker.latency   # what the latency leaves of the radius, m
    fix = (f"raise tracker.rate to at least {speed / slack:.3g} Hz" if slack > 0 else
           "the latency alone uses it up: lower tracker.latency")
    return [f"between measurements a robot moves up to {reach:.3g} m (robots.max_speed {speed:g} m/s × "
            f"(1 / tracker.rate {tracker.rate:g} Hz + tracker.latency {tracker.latency:g} s)), more than its "
            f"body's radius ({radius:g} m): two robots can meet between two ticks, where the safety filter "
            f"does not look, and it cannot promise that bodies stay apart ({fix}, or lower "
            "robots.max_speed)"]


#: Bytes of a recorded run above which preflight says how much memory it takes.
_LARGE_RECORD = 4 * 2**30


def _memory(mission: Mission) -> list[str]:
    """A warning when a recorded run (``run``, ``simulate``) of ``mission`` holds more than a few GB."""
    n, k = len(mission.initial_poses), len(mission.obstacles)
    size = record_bytes(n, k, mission.ticks())
    if size <= _LARGE_RECORD:
        return []
    return [f"a recorded run of {n} robots and {k} obstacles over {mission.ticks():,} ticks holds about "
            f"{size / 2**30:.1f} GiB of memory (the trajectory of every channel): shorten the duration, "
            "lower tracker.rate, or run it with `batch`, which keeps no trajectory"]
