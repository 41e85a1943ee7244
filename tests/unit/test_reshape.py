"""The reshape stage (clusterspace.reshape): its geometric model of the clusters, the choice it makes and
the reference it hands the PID."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from clusterspace import reshape as rs
from clusterspace.clusters import cluster as get_cluster
from clusterspace.io.missions import load_mission
from clusterspace.reshape import ReshapeParams, reshape_model

CLUSTERS = ["pair", "triangle", "triangle_leader", "square"]


def _definition(name: str):  # type: ignore[no-untyped-def]
    return get_cluster("polygon", n=6) if name == "polygon6" else get_cluster(name)


def _places(definition, C):  # type: ignore[no-untyped-def]
    poses = definition.raw_inverse(C)[0]
    return poses.reshape(-1, 3)[:, :2]


@pytest.mark.parametrize("name", [*CLUSTERS, "polygon6"])
def test_places_turn_rigidly_about_the_origin_and_scale_with_the_lengths(name: str) -> None:
    # The stage's prediction: turning θc by δ turns every place by direction·δ about (xc, yc), and scaling
    # the length shape variables by s scales every place about it — exact for every built-in cluster.
    d = _definition(name)
    rng = np.random.default_rng(3)
    poses = rng.normal(size=d.size) * 2.0
    C = d.raw_forward(poses)
    direction = d.turn_direction(C)
    assert direction in (-1.0, 1.0)
    model = reshape_model(ReshapeParams(), d, poses, np.array([[1.5, 0.5, 1.0, 1.0]]), False, 0.82, 0.1,
                          0.1, 0.1)
    base = _places(d, C) - C[:2]
    for delta, scale in ((0.4, 1.0), (-1.2, 1.0), (0.0, 0.7), (0.3, 1.4)):
        turned = C.copy()
        turned[2] += delta
        turned[model.lengths] *= scale
        c, s = math.cos(direction * delta), math.sin(direction * delta)
        expected = scale * base @ np.array([[c, s], [-s, c]])
        np.testing.assert_allclose(_places(d, turned) - C[:2], expected, atol=1e-9)


def test_the_triangle_turns_clockwise_as_thetac_grows() -> None:
    # θc = 0 puts robot 1 on +y, θc = 90° on +x (the built-in move's goal): clockwise.
    d = get_cluster("triangle")
    poses = np.array([0.0, 1.155, 0.0, -1.0, -0.577, 0.0, 1.0, -0.577, 0.0])
    assert d.turn_direction(d.raw_forward(poses)) == -1.0


def _escort_model(**changes: object) -> tuple[rs.ReshapeModel, np.ndarray]:
    d = get_cluster("triangle")
    C = np.array([0.0, 0.0, 0.0, 0, 0, 0, 2.0, 2.0, math.radians(60)])
    poses = d.raw_inverse(C)[0]
    fields = np.array([[1.0, 0.4, 1.0, 1.0], [1.5, 0.5, 1.0, 1.0]])   # the target's, an obstacle's
    params = dataclasses.replace(ReshapeParams(), **changes)
    return reshape_model(params, d, poses, fields, True, 0.82, 0.1, 0.1, 0.1), C


def _choose(model: rs.ReshapeModel, C: np.ndarray, obstacle: tuple[float, float],
            applied: tuple[float, float] = (0.0, 1.0)) -> np.ndarray:
    d = get_cluster("triangle")
    places = np.ascontiguousarray(_places(d, C))
    rate = np.array([0.1, 0.0, 0.0])                              # the target drives along +x
    centers = np.array([[C[0], C[1]], list(obstacle)])
    velocity = np.array([[0.1, 0.0], [0.0, 0.0]])
    fields = np.array([[1.0, 0.4, 1.0, 1.0], [1.5, 0.5, 1.0, 1.0]])
    chosen = np.array(applied, dtype=np.float64)
    rs._choose(model, places, C, rate, centers, velocity, fields, np.array(applied, dtype=np.float64), chosen)
    return chosen


def test_a_clear_way_is_no_reshape() -> None:
    model, C = _escort_model()
    chosen = _choose(model, C, (3.0, -3.0))                      # 3 m beside the path: clear
    assert tuple(chosen) == (0.0, 1.0)


def test_an_obstacle_where_robot_3_will_be_is_passed_by_a_clear_reshape() -> None:
    # 0.9 m beside the path, 2.4 m ahead: robot 3's place (1, -0.58) runs into it within seconds; turned
    # by ±60° and widened the formation lets it through its middle.
    model, C = _escort_model()
    chosen = _choose(model, C, (2.4, -0.9))
    assert tuple(chosen) != (0.0, 1.0)
    assert _hard(model, C, (2.4, -0.9), 0.0, 1.0) > model.clear
    assert _hard(model, C, (2.4, -0.9), chosen[0], chosen[1]) <= model.clear


def _hard(model: rs.ReshapeModel, C: np.ndarray, obstacle: tuple[float, float], turn: float,
          scale: float) -> float:
    """The hard cost of a reshape from the mission's shape (the escort of a target driving along +x)."""
    places = np.ascontiguousarray(_places(get_cluster("triangle"), C) - C[:2])
    radius = max(math.hypot(*p) for p in places) * model.largest
    centers = np.array([[0.0, 0.0], list(obstacle)])
    velocity = np.array([[0.1, 0.0], [0.0, 0.0]])
    fields = np.array([[1.0, 0.4, 1.0, 1.0], [1.5, 0.5, 1.0, 1.0]])
    return float(rs._cost(model, places, radius, model.longest, 0.0, 0.0, 0.1, 0.0, 0.0, centers, velocity,
                          fields, np.array([0.0, 1.0]), turn, scale)[0])


@pytest.mark.parametrize(("obstacle", "largest"), [((2.4, -1.1), 1.5), ((0.8, 0.0), 2.5)])
def test_with_no_clear_candidate_the_formation_stays_as_it_is(obstacle: tuple[float, float],
                                                              largest: float) -> None:
    # 1.1 m beside the path there is no room for a place between the obstacle's contact distance and the
    # target's, and at most 1.5 times wider no place passes outside it either; on the target itself there
    # is no room at all: no reshape for nothing.
    model, C = _escort_model(largest=largest)
    chosen = _choose(model, C, obstacle)
    assert tuple(chosen) == (0.0, 1.0)


def test_an_obstacle_too_near_the_path_to_pass_beside_passes_through_a_wider_formation() -> None:
    # The same obstacle 1.1 m beside the path: with the default scales (up to 2.5) the formation widens so
    # that the obstacle passes between the target and the robots.
    model, C = _escort_model()
    chosen = _choose(model, C, (2.4, -1.1))
    assert chosen[1] >= 2.0
    assert _hard(model, C, (2.4, -1.1), chosen[0], chosen[1]) <= model.clear


def _reference(model: rs.ReshapeModel, C: np.ndarray, applied: np.ndarray, chosen: np.ndarray,
               owned: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
    out, out_rate = np.zeros(9), np.zeros(9)
    rate = np.array([0.1, 0.0, 0.0, 0, 0, 0, 0.0, 0.0, 0.0])
    reshaped = rs.reference(model, 0.1, False, C, rate, np.zeros(9, dtype=bool) if owned is None else owned,
                            np.zeros(9), np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((2, 2)),
                            np.zeros((2, 4)), applied, chosen, np.zeros(3), out, out_rate)
    return out, out_rate, bool(reshaped)


def test_the_reference_moves_toward_the_choice_at_the_rates_and_back_exactly() -> None:
    model, C = _escort_model()
    applied, chosen = np.array([0.0, 1.0]), np.array([math.radians(45), 0.7])
    out, out_rate, reshaped = _reference(model, C, applied, chosen)
    assert reshaped
    assert applied[0] == pytest.approx(0.3 * 0.1)
    assert applied[1] == pytest.approx(1.0 - 0.1 * 0.1)
    assert out[2] == pytest.approx(applied[0])
    assert out_rate[2] == pytest.approx(0.3)
    np.testing.assert_allclose(out[6:8], applied[1] * C[6:8])
    assert out[8] == C[8]                                              # β is an angle: not scaled
    np.testing.assert_allclose(out_rate[6:8], -0.1 * C[6:8])
    chosen[:] = (0.0, 1.0)
    for _ in range(200):
        out, out_rate, reshaped = _reference(model, C, applied, chosen)
    assert not reshaped
    assert tuple(applied) == (0.0, 1.0)
    assert np.array_equal(out, C)                                      # bit for bit


def test_a_pilot_s_variables_are_not_reshaped() -> None:
    model, C = _escort_model()
    owned = np.zeros(9, dtype=bool)
    owned[2] = True                                                    # the pilot holds θc
    applied, chosen = np.array([0.0, 1.0]), np.array([math.radians(45), 0.7])
    out, _, _ = _reference(model, C, applied, chosen, owned)
    assert out[2] == C[2]
    assert applied[0] == 0.0
    assert out[6] < C[6]                                               # the shape still scales


def test_switched_off_or_without_bodies_it_is_the_desired_state() -> None:
    off, C = _escort_model(enabled=False)
    applied, chosen = np.array([0.0, 1.0]), np.array([0.5, 0.7])
    out, _, reshaped = _reference(off, C, applied, chosen)
    assert not reshaped
    assert np.array_equal(out, C)
    d = get_cluster("triangle")
    bare = reshape_model(ReshapeParams(), d, d.raw_inverse(C)[0], np.zeros((0, 4)), False, 0.82, 0.1, 0.1,
                         0.1)
    assert not bare.enabled
    target_only = reshape_model(ReshapeParams(), d, d.raw_inverse(C)[0], np.array([[1.0, 0.4, 1.0, 1.0]]),
                                True, 0.82, 0.1, 0.1, 0.1)
    assert not target_only.enabled                    # the escorted target moves with the formation


def test_the_built_in_paper_missions_switch_it_off() -> None:
    for name in ("obstacle", "obstacle_split"):
        assert not load_mission(name).reshape.enabled
    assert load_mission("escort").reshape.enabled
