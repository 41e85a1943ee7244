"""Angle wrapping and mission-file angle parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clusterspace.angles import angle_difference, parse_angle, wrap


@given(st.floats(-1e4, 1e4))
def test_wrap_range_and_equivalence(a: float) -> None:
    w = wrap(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_broadcasts_and_difference_takes_short_way() -> None:
    assert wrap(np.array([0.0, math.pi, 3 * math.pi / 2])).tolist() == pytest.approx(
        [0.0, -math.pi, -math.pi / 2])
    assert angle_difference(math.radians(179), math.radians(-179)) == pytest.approx(
        math.radians(-2))


@pytest.mark.parametrize(("text", "expected"), [
    ("60deg", math.pi / 3), ("-30 deg", -math.pi / 6), ("1.5rad", 1.5), ("0.25", 0.25),
    (2, 2.0), (0.5, 0.5), ("1e-1rad", 0.1),
])
def test_parse_angle(text: object, expected: float) -> None:
    assert parse_angle(text) == pytest.approx(expected)


def test_parse_rate_accepts_per_second() -> None:
    assert parse_angle("6deg/s", rate=True) == pytest.approx(math.radians(6))
    assert parse_angle("6deg", rate=True) == pytest.approx(math.radians(6))


@pytest.mark.parametrize("bad", ["sixty", "60 degrees", "60deg/s", True, None, [1.0], "nan", "inf"])
def test_parse_angle_rejects(bad: object) -> None:
    with pytest.raises(ValueError, match="angle"):
        parse_angle(bad)
