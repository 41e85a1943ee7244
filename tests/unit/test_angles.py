"""Angles: the wrap kernel (a ufunc, and what kernels call on scalars) and mission-file angle parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from clusterspace.angles import angle_difference, parse_angle, wrap

TWO_PI = 2.0 * math.pi
#: The double just below -π: x + π is -ulp(π), whose remainder mod 2π rounds up to 2π.
BELOW_MINUS_PI = float(np.nextafter(-math.pi, -math.inf))


@given(st.floats(-1e4, 1e4))
@example(BELOW_MINUS_PI)
@example(-math.pi)
@example(math.pi)
@example(3 * math.pi - 1e-15)
def test_wrap_is_in_the_half_open_interval_and_the_same_angle(a: float) -> None:
    w = float(wrap(a))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(st.floats(-1e4, 1e4))
def test_wrap_is_bit_identical_to_the_remainder_formula_wherever_that_is_in_range(a: float) -> None:
    # The fast path (no remainder for x + π in [0, 2π)) must give the very bits of (a + π) % 2π - π, the
    # formula of the engine before the kernels.
    formula = (a + math.pi) % TWO_PI - math.pi
    if formula < math.pi:
        assert float(wrap(a)).hex() == formula.hex()
    else:  # the remainder rounded up to 2π: the same angle, reported as -π
        assert float(wrap(a)) == -math.pi


def test_wrap_of_the_double_below_minus_pi_is_minus_pi_not_plus_pi() -> None:
    assert (BELOW_MINUS_PI + math.pi) % TWO_PI - math.pi == math.pi     # the formula leaves the interval
    assert float(wrap(BELOW_MINUS_PI)) == -math.pi
    assert wrap(np.array([BELOW_MINUS_PI])).tolist() == [-math.pi]


def test_wrap_broadcasts_and_keeps_nan() -> None:
    out = wrap(np.array([[0.0, math.pi, 3 * math.pi / 2], [-math.pi, 7.0, -7.0]]))
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out, [[0.0, -math.pi, -math.pi / 2], [-math.pi, 7.0 - TWO_PI, -7.0 + TWO_PI]],
                               rtol=0, atol=1e-15)
    assert math.isnan(float(wrap(math.nan)))
    with np.errstate(invalid="ignore"):              # inf % 2π is numpy's "invalid value", as np.remainder
        assert math.isnan(float(wrap(math.inf)))


@given(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0))
def test_angle_difference_is_the_wrapped_difference(a: float, b: float) -> None:
    d = float(angle_difference(a, b))
    assert -math.pi <= d < math.pi
    assert d == float(wrap(a - b))
    assert math.isclose(math.cos(d), math.cos(a - b), abs_tol=1e-9)
    assert math.isclose(math.sin(d), math.sin(a - b), abs_tol=1e-9)


def test_angle_difference_takes_the_short_way_round() -> None:
    assert float(angle_difference(math.radians(179), math.radians(-179))) == pytest.approx(math.radians(-2),
                                                                                        abs=1e-12)
    assert float(angle_difference(math.radians(-179), math.radians(179))) == pytest.approx(math.radians(2),
                                                                                        abs=1e-12)


@pytest.mark.parametrize(("text", "expected"), [
    ("60deg", math.pi / 3), ("-30 deg", -math.pi / 6), ("1.5rad", 1.5), ("0.25", 0.25), (" +.5rad ", 0.5),
    (2, 2.0), (0.5, 0.5), ("1e-1rad", 0.1),
])
def test_parse_angle(text: object, expected: float) -> None:
    value = parse_angle(text)
    assert isinstance(value, float)
    assert value == pytest.approx(expected, rel=1e-15, abs=1e-15)


def test_parse_rate_accepts_per_second() -> None:
    assert parse_angle("6deg/s", rate=True) == pytest.approx(math.radians(6), rel=1e-15)
    assert parse_angle("0.1rad / s", rate=True) == pytest.approx(0.1, rel=1e-15)
    assert parse_angle("6deg", rate=True) == pytest.approx(math.radians(6), rel=1e-15)


@pytest.mark.parametrize("bad", ["sixty", "60 degrees", "60deg/s", True, None, [1.0], "nan", "inf",
                                 math.nan, math.inf, "1e999deg"])
def test_parse_angle_rejects(bad: object) -> None:
    with pytest.raises(ValueError, match="angle"):
        parse_angle(bad)


def test_parse_angle_error_names_the_accepted_forms() -> None:
    with pytest.raises(ValueError, match=r'"60deg" or "1\.05rad"'):
        parse_angle("60 degrees")
    with pytest.raises(ValueError, match=r'"6deg/s" or "0\.1rad/s"'):
        parse_angle("6 deg per s", rate=True)
