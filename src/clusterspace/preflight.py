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
- two robots whose places are closer than two robot radii (``robots.radius``): their bodies overlap.

The places are the inverse kinematics of the desired cluster state with the frame at the origin, for
every orientation the mission asks for (sampled round the circle for ``patrol`` and ``oriented_escort``)
and every shape (sampled along an ``entrapment``'s contraction).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

from clusterspace.errors import ClusterspaceError
from clusterspace.missions import Mission

__all__ = ["check_mission", "formation_places"]

Array = NDArray[np.float64]

#: Below this distance (m) from the frame's origin a robot's place counts as on the origin.
_ON_ORIGIN = 1e-6


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _orientations(mission: Mission) -> list[float]:
    spec = mission.mission
    if spec.type in ("patrol", "oriented_escort"):   # θc turns: every orientation occurs
        return list(np.linspace(-math.pi, math.pi, 36, endpoint=False))
    if spec.type == "move" and spec.goal is not None:
        return [spec.orientation, spec.goal[2]]
    return [spec.orientation]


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


def check_mission(mission: Mission) -> list[str]:
    """One line per problem of ``mission`` that the parser cannot reject (see the module doc); empty when
    there is none."""
    places = formation_places(mission)
    if len(places) == 0:
        return []
    problems = []
    spec = mission.mission
    field = mission.avoidance.target
    name = mission.cluster if mission.cluster_size is None else f"{mission.cluster}({mission.cluster_size})"
    if spec.type != "move" and field is not None:
        # The mission puts the frame's origin on the target: a place's eq. 27 distance from the origin is
        # the robot's distance from the target when it stands there.
        d = np.hypot(places[..., 0] / field.nu, places[..., 1] / field.xi).min(axis=0)
        keep_out = field.avoidance + (mission.safety.margin if mission.safety.enabled else 0.0)
        for i, distance in enumerate(d, start=1):
            if distance < _ON_ORIGIN:
                problems.append(
                    f"robot {i} sits at the origin of the {name} cluster's frame (xc, yc), which "
                    f"{_article(spec.type)} {spec.type} mission puts on the target: the robot is driven at "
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
    return problems
