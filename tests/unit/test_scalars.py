"""Scalar kernels with numpy's semantics (NaN propagates) and the small copies the other kernels use."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clusterspace.scalars import TINY, clip, copy1, copy2, fill2, hypot, maximum, minimum, scale_to
from helpers import assert_close

#: Any double, including NaN and the infinities.
anything = st.floats(allow_nan=True, allow_infinity=True)
#: The magnitudes of a simulation (m, m/s), where squaring neither underflows nor overflows.
physical = st.one_of(st.just(0.0), st.floats(1e-100, 1e6), st.floats(-1e6, -1e-100))


def same(a: float, b: float) -> bool:
    """Equal values (0.0 == -0.0), or both NaN."""
    return (math.isnan(a) and math.isnan(b)) or a == b


@given(anything, anything)
def test_maximum_and_minimum_are_numpys(a: float, b: float) -> None:
    assert same(maximum(a, b), float(np.maximum(a, b)))
    assert same(minimum(a, b), float(np.minimum(a, b)))


def test_nan_propagates_where_pythons_max_and_min_would_drop_it() -> None:
    assert max(1.0, math.nan) == 1.0                 # Python: depends on the order
    assert math.isnan(maximum(1.0, math.nan))
    assert math.isnan(maximum(math.nan, 1.0))
    assert math.isnan(minimum(1.0, math.nan))
    assert math.isnan(minimum(math.nan, 1.0))


@given(anything, st.floats(-1e3, 1e3), st.floats(0.0, 1e3))
def test_clip_is_numpys(x: float, lo: float, width: float) -> None:
    hi = lo + width
    assert same(clip(x, lo, hi), float(np.clip(x, lo, hi)))


@given(physical, physical)
def test_hypot_is_within_two_ulp_of_numpys(a: float, b: float) -> None:
    expected = float(np.hypot(a, b))
    assert abs(hypot(a, b) - expected) <= 2 * math.ulp(expected)
    assert hypot(0.0, 0.0) == 0.0


@given(physical, physical, st.one_of(st.just(0.0), st.floats(1e-6, 1e3)))
def test_scale_to_caps_the_length_and_keeps_the_direction(x: float, y: float, limit: float) -> None:
    sx, sy = scale_to(x, y, limit)
    length = math.hypot(x, y)
    assert math.hypot(sx, sy) <= limit * (1 + 1e-12) + 1e-300
    if length <= limit:
        assert (sx, sy) == (x, y)                     # factor min(1, ...) = 1: exactly unchanged
    else:
        assert math.hypot(sx, sy) == pytest.approx(limit, rel=1e-12)
        assert abs(sx * y - sy * x) <= 1e-9 * length * limit    # parallel ...
        assert sx * x + sy * y >= 0.0                            # ... and the same way round


def test_scale_to_of_the_zero_vector_is_zero_not_nan() -> None:
    assert scale_to(0.0, 0.0, 1.0) == (0.0, 0.0)
    assert scale_to(0.0, 0.0, 0.0) == (0.0, 0.0)
    assert TINY > 0.0


def test_copies_and_fill_write_every_element() -> None:
    src1 = np.array([1.0, -2.0, 3.5])
    dst1 = np.full(3, np.nan)
    copy1(dst1, src1)
    np.testing.assert_array_equal(dst1, src1)
    src2 = np.arange(6.0).reshape(2, 3)
    dst2 = np.full((2, 3), np.nan)
    copy2(dst2, src2)
    np.testing.assert_array_equal(dst2, src2)
    fill2(dst2, -0.5)
    assert_close(dst2, np.full((2, 3), -0.5), atol=0.0)
    np.testing.assert_array_equal(src2, np.arange(6.0).reshape(2, 3))   # the source is untouched
