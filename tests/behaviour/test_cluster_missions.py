"""Every mission type works for every cluster definition — the built-ins, polygon(4, 6, 12) and both
clusters of the user tutorial (docs/clusters.md) — on the one compiled engine, and the shipped 4- and
6-robot missions track their target like the triangle does."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.clusters import polygon, user
from clusterspace.io.missions import load_mission
from clusterspace.missions import MetricsParams, MissionSpec
from clusterspace.sim import run_episodes, simulate
from helpers import tutorial

#: A regular, non-singular shape per definition, in its own shape variables.
SHAPES: dict[str, tuple[str, int | None, tuple[float, ...]]] = {
    "pair": ("pair", None, (2.4,)),
    "triangle": ("triangle", None, (2.0, 2.0, math.pi / 3)),
    "triangle_leader": ("triangle_leader", None, (2.0, 2.0, math.pi / 3)),
    "square": ("square", None, (1.77, 1.77, math.pi / 2, 1.77, math.pi)),
    "polygon:4": ("polygon", 4, polygon.regular_shape(4, 1.5)),
    "polygon:5": ("polygon", 5, polygon.regular_shape(5, 1.5)),
    "polygon:6": ("polygon", 6, polygon.regular_shape(6, 1.6)),
    "polygon:12": ("polygon", 12, polygon.regular_shape(12, 2.2)),
    "leader_offset": ("leader_offset", None, (2.0, 1.0, 1.0)),         # tutorial: closed-form inverse
    "triangle_sides": ("triangle_sides", None, (2.0, 2.0, 2.0)),       # tutorial: Newton's inverse
}
#: Clusters whose frame sits on a robot: "centroid at the target" puts that robot on it.
ON_A_ROBOT = ("triangle_leader", "leader_offset")


@pytest.fixture(scope="module", autouse=True)
def tutorial_clusters() -> Iterator[None]:
    """The tutorial's user clusters, registered under their names for this module."""
    for name in ("leader", "sides"):
        user.register_cluster(tutorial()[name], replace=True)
    yield
    for name in ("leader_offset", "triangle_sides"):
        user.unregister_cluster(name)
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
    if kind == "oriented_escort" and definition.n_robots > 6:
        # 12 robots 2.2 m out turning at the default 10 °/s would move at 0.38 m/s of their 0.5 m/s just
        # to follow the heading estimate of a slow target: a large formation turns more slowly.
        options["turn_rate"] = math.radians(3)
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
    if name in ON_A_ROBOT:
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
    last = res.t >= res.t[-1] - 10.0   # the last 10 s: the formation holds its shape (the median, as an
    # oriented escort of a slow target turns θc with the noise of its heading estimate)
    error = res.cluster[last] - res.desired[last]
    error[:, res.definition.angular] = cs.wrap(error[:, res.definition.angular])
    shape = [res.definition.index(v) for v in res.definition.shape_variables]
    assert np.median(np.abs(error[:, shape]), axis=0).max() < 0.1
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


@pytest.mark.parametrize("label", ["polygon:12", "triangle_sides"])
def test_the_episodes_of_a_batch_share_scratch_without_a_trace(label: str) -> None:
    """A batch's episodes share the kinematics' and the safety filter's scratch, one slot per thread that
    steps them (each slot steps several, a block of ticks at a time): each still equals its run alone, with
    the filter at work (and, for triangle_sides, Newton's inverse)."""
    mission = mission_for(label, "escort").replace(duration=20.0, metrics=MetricsParams(transient=10.0))
    seeds = [1, 2, 3, 4, 5]
    batch = run_episodes(mission, seeds)
    for seed, result in zip(seeds, batch, strict=True):
        single = simulate(mission, seed=seed)
        np.testing.assert_array_equal(result.commands, single.commands)
        assert result.metrics == single.metrics
    assert not np.array_equal(batch[0].commands, batch[1].commands)
    unfiltered = simulate(mission.replace(safety=dataclasses.replace(mission.safety, enabled=False)), seed=1)
    assert not np.array_equal(unfiltered.commands, batch[0].commands)   # the filter changed commands
