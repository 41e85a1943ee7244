"""Every mission type works for every built-in cluster definition, and the shipped 4- and 6-robot missions
track their target like the triangle does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.clusters import polygon
from clusterspace.io.missions import load_mission
from clusterspace.missions import MissionSpec
from clusterspace.sim import simulate

#: A regular, non-singular shape per definition, in its own shape variables.
SHAPES: dict[str, tuple[str, int | None, tuple[float, ...]]] = {
    "pair": ("pair", None, (2.4,)),
    "triangle": ("triangle", None, (2.0, 2.0, math.pi / 3)),
    "triangle_leader": ("triangle_leader", None, (2.0, 2.0, math.pi / 3)),
    "square": ("square", None, (1.77, 1.77, math.pi / 2, 1.77, math.pi)),
    "polygon:5": ("polygon", 5, polygon.regular_shape(5, 1.5)),
}
SPECS = {
    "escort": {},
    "patrol": {"rate": math.radians(6)},
    "oriented_escort": {"orientation": math.pi / 2},
    "entrapment": {"final": 0.9, "contract_time": 20.0, "contract_start": 40.0},  # robots stay outside R
    "move": {"goal": (4.0, 1.0, 0.5), "speed": 0.2},
}


def mission_for(label: str, kind: str) -> cs.Mission:
    name, n, shape = SHAPES[label]
    definition = cs.cluster(name, n=n)
    options = dict(SPECS[kind])
    final = options.pop("final", None)
    if final is not None:  # contract the lengths, keep the angles
        options["final_shape"] = tuple(v * final if definition.units[definition.index(k)] == "m" else v
                                       for k, v in zip(definition.shape_variables, shape, strict=True))
    spec = MissionSpec(type=kind, shape=shape, **options)  # type: ignore[arg-type]
    # Start in a rough, rotated and shrunk version of the formation, 3 m from the target.
    state = np.zeros(definition.size)
    state[:3] = (-3.0, -2.0, 0.7)
    state[3 + definition.n_robots:] = shape
    lengths = np.array([u == "m" for u in definition.units])
    lengths[:3] = False
    state[lengths] *= 0.7
    start = definition.inverse(state).reshape(-1, 3)
    base = load_mission("escort") if kind != "move" else load_mission("move")
    if name == "triangle_leader":
        # Its frame sits on robot 1, so "centroid at the target" puts robot 1 on it: the target is then a
        # point to follow (a leader tracking a waypoint), not an obstacle.
        base = base.replace(avoidance=dataclasses.replace(base.avoidance, target=None))
    return base.replace(cluster=name, cluster_size=n, mission=spec, duration=100.0,
                        initial_poses=tuple(tuple(map(float, p)) for p in start),
                        metrics=type(base.metrics)(transient=60.0))


@pytest.mark.parametrize("kind", list(SPECS))
@pytest.mark.parametrize("label", list(SHAPES))
def test_mission_type_works_for_cluster(label: str, kind: str) -> None:
    res = simulate(mission_for(label, kind))
    m = res.metrics
    assert res.failure is None
    assert np.all(np.isfinite(res.commands))
    assert m["entered_avoidance_region"] is False
    assert m["settling_time"] is not None
    final = res.cluster[-1] - res.desired[-1]
    final[res.definition.angular] = cs.wrap(final[res.definition.angular])
    shape = [res.definition.index(v) for v in res.definition.shape_variables]
    assert np.abs(final[shape]).max() < 0.1
    if kind == "move":
        assert m["final_position_error"] < 0.1
    else:
        assert m["tracking_rmse"] < 0.1
    if kind == "patrol":
        after = res.t >= 60
        slope = np.polyfit(res.t[after], np.unwrap(res.cluster[after, 2]), 1)[0]
        assert slope == pytest.approx(math.radians(6), rel=0.02)


@pytest.mark.parametrize("name", ["escort_square", "patrol_hexagon"])
def test_shipped_many_robot_missions_track_their_target(name: str) -> None:
    res = simulate(load_mission(name))
    m = res.metrics
    assert res.n_robots == (4 if name == "escort_square" else 6)
    # The same kind of bounds as the triangle's (paper Sec. IV-B figures).
    assert m["tracking_rmse_x"] <= 0.027
    assert m["tracking_rmse_y"] <= 0.027
    assert m["min_target_distance"] > 0.4
    assert all(v < 0.05 for v in m["shape_rmse"].values())
    assert m["min_robot_separation"] > 1.0
