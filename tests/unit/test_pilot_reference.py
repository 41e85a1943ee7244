"""The pilot's reference generator (``pilot/reference.py``): modes, rates, and the limits of ``govern``:
the robots' speed, the singular shapes (κ_F), the robots' separation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.io.missions import load_mission
from clusterspace.missions import MISSION_TYPES
from clusterspace.pilot.reference import (
    GROUPS,
    Axes,
    Envelope,
    envelope,
    govern,
    group_mask,
    mode_name,
    parse_mode,
    rates,
)

TRIANGLE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0, math.pi / 3])


@pytest.fixture(scope="module")
def tri() -> cs.ClusterDefinition:
    return cs.cluster("triangle")


@pytest.fixture(scope="module")
def env() -> Envelope:
    return envelope(load_mission("escort"))


def _speeds(d: cs.ClusterDefinition, C: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Every robot's linear speed for the cluster velocity ``rate`` at ``C`` (numpy, J⁻¹ of the API)."""
    rdot = d.inverse_jacobian(C) @ rate
    return np.hypot(rdot[0::3], rdot[1::3])


def _separation(d: cs.ClusterDefinition, C: np.ndarray) -> float:
    xy = d.inverse(C).reshape(-1, 3)[:, :2]
    return min(float(np.linalg.norm(a - b)) for a, b in itertools.combinations(xy, 2))


def test_mode_names_round_trip_and_bad_ones_are_refused() -> None:
    for k in range(len(GROUPS) + 1):
        for groups in itertools.combinations(GROUPS, k):
            assert parse_mode(mode_name(groups)) == groups
    assert mode_name(()) == "mission"
    assert mode_name(["shape", "centroid"]) == "centroid+shape"
    for bad in ("", "centroid+centroid", "centroid+warp", "Centroid"):
        with pytest.raises(ValueError, match="mode"):
            parse_mode(bad)


def test_the_help_line_can_say_what_every_mission_type_keeps_of_every_group() -> None:
    for kind in MISSION_TYPES.values():
        assert len(kind.keeps) == len(GROUPS)
        assert all(kind.keeps)


def test_groups_are_the_centroid_the_orientation_and_the_shape_variables(tri: cs.ClusterDefinition) -> None:
    assert list(np.flatnonzero(group_mask(tri, ["centroid"]))) == [0, 1]
    assert list(np.flatnonzero(group_mask(tri, ["orientation"]))) == [2]
    assert list(np.flatnonzero(group_mask(tri, ["shape"]))) == [tri.index(v) for v in ("p", "q", "beta")]
    with pytest.raises(ValueError, match="unknown group"):
        group_mask(tri, ["headings"])


@pytest.mark.parametrize(("name", "n"),
                         [("triangle", None), ("pair", None), ("square", None), ("polygon", 5)])
def test_turn_sign_is_the_sense_robot_1_turns_about_the_centroid(name: str, n: int | None) -> None:
    d = cs.cluster(name, n=n) if n else cs.cluster(name)
    C = np.zeros(d.size)
    for v in d.shape_variables:
        j = d.index(v)
        C[j] = 2.0 if d.units[j] == "m" else 2 * math.pi / max(d.n_robots, 3)
    if name == "triangle":
        C = TRIANGLE.copy()
    sign = d.turn_direction(C)
    # turn the formation by a small +sign·δ of θc: robot 1's bearing from the centroid grows (CCW)
    before, after = d.inverse(C), d.inverse(C + np.eye(d.size)[2] * sign * 1e-3)
    bearing = [math.atan2(R[1] - C[1], R[0] - C[0]) for R in (before, after)]
    assert bearing[1] > bearing[0]
    assert sign == -1.0           # every built-in measures θc clockwise (eq. 5)


def test_rates_follow_the_axes_at_the_set_speed(tri: cs.ClusterDefinition, env: Envelope) -> None:
    rate = rates(tri, env, Axes(x=1.0, y=-0.5, turn=1.0, scale=1.0, shape={"beta": -1.0}), TRIANGLE, 0.5,
                 -1.0)
    assert rate[0] == pytest.approx(0.5 * env.speed)
    assert rate[1] == pytest.approx(-0.25 * env.speed)
    assert rate[2] < 0                                # counter-clockwise: θc decreases
    assert rate[6] > 0                                # p and q grow together, in proportion
    assert rate[6] == pytest.approx(rate[7])
    assert rate[8] < 0
    np.testing.assert_array_equal(rate[3:6], 0.0)     # the headings are never the pilot's
    assert not Axes().held
    assert Axes(shape={"p": 0.5}).held


def test_govern_keeps_every_robot_within_the_envelope_speed(tri: cs.ClusterDefinition,
                                                           env: Envelope) -> None:
    owned = group_mask(tri, GROUPS)
    fast = np.zeros(9)
    fast[[0, 2, 6]] = 5.0, 3.0, 2.0                 # far beyond what the robots can do
    g = govern(tri, env, TRIANGLE, fast, 0.1, owned)
    assert g.limit == "speed"
    assert _speeds(tri, TRIANGLE, g.rate).max() == pytest.approx(env.max_speed, rel=1e-6)
    np.testing.assert_allclose(g.rate / np.linalg.norm(g.rate), fast / np.linalg.norm(fast))  # one scale
    np.testing.assert_allclose(g.desired, TRIANGLE + 0.1 * g.rate)
    slow = np.zeros(9)
    slow[0] = 0.1
    assert govern(tri, env, TRIANGLE, slow, 0.1, owned).limit == ""


def test_govern_moves_only_what_the_pilot_owns(tri: cs.ClusterDefinition, env: Envelope) -> None:
    rate = np.full(9, 0.05)
    g = govern(tri, env, TRIANGLE, rate, 0.1, group_mask(tri, ["orientation"]))
    changed = np.flatnonzero(g.desired != TRIANGLE)
    assert list(changed) == [2]


def test_shrinking_stops_short_of_the_robots_touching_and_grows_again(tri: cs.ClusterDefinition,
                                                                     env: Envelope) -> None:
    owned = group_mask(tri, ["shape"])
    C = TRIANGLE.copy()
    limits = set()
    for _ in range(400):
        g = govern(tri, env, C, rates(tri, env, Axes(scale=-1.0), C, 1.0, -1.0), 0.1, owned)
        C, limits = g.desired, limits | {g.limit}
    assert "separation" in limits
    assert _separation(tri, C) >= env.min_separation * (1 - 1e-9)
    assert _separation(tri, C) < env.min_separation + 0.1           # it got close, then held
    grown = govern(tri, env, C, rates(tri, env, Axes(scale=1.0), C, 1.0, -1.0), 0.1, owned)
    assert grown.desired[6] > C[6]                                  # away from the limit is allowed


def test_opening_beta_stops_before_the_singular_straight_line(tri: cs.ClusterDefinition,
                                                             env: Envelope) -> None:
    owned = group_mask(tri, ["shape"])
    C = TRIANGLE.copy()
    C[6] = C[7] = 4.0                                               # large enough to meet κ_F first
    limits = set()
    for _ in range(600):
        g = govern(tri, env, C, rates(tri, env, Axes(shape={"beta": 1.0}), C, 1.0, -1.0), 0.1, owned)
        C, limits = g.desired, limits | {g.limit}
    R = tri.inverse(C)
    assert not any(bool(mask) for _, mask in tri.robot_singularities(R))
    assert C[8] < math.pi - 0.05                                    # β = π is a straight line
    assert g.condition <= env.condition_limit * (1 + 1e-9) or _separation(tri, C) >= env.min_separation
    assert limits & {"condition", "separation"}


def test_a_state_outside_the_envelope_may_only_move_back_in(tri: cs.ClusterDefinition,
                                                           env: Envelope) -> None:
    owned = group_mask(tri, ["shape"])
    C = TRIANGLE.copy()
    C[6] = C[7] = 0.5                                               # robots 0.5 m apart: too close
    tighter = govern(tri, env, C, rates(tri, env, Axes(scale=-1.0), C, 1.0, -1.0), 0.1, owned)
    np.testing.assert_array_equal(tighter.desired, C)
    assert tighter.limit == "separation"
    wider = govern(tri, env, C, rates(tri, env, Axes(scale=1.0), C, 1.0, -1.0), 0.1, owned)
    assert wider.desired[6] > C[6]


def test_a_singular_desired_state_holds(tri: cs.ClusterDefinition, env: Envelope) -> None:
    C = TRIANGLE.copy()
    C[6] = 0.0                                                      # p = 0: robots 1 and 2 coincide
    rate = np.zeros(9)
    rate[0] = 0.2
    g = govern(tri, env, C, rate, 0.1, group_mask(tri, GROUPS))
    assert g.limit == "singular"
    np.testing.assert_array_equal(g.desired, C)
    np.testing.assert_array_equal(g.rate, 0.0)
