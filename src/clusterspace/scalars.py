"""Scalar kernels with numpy's semantics, and copies of small arrays, for the other kernels.

``maximum``/``minimum``/``clip`` propagate NaN as ``np.maximum``/``np.minimum``/``np.clip`` do (Python's
``max``/``min`` do not); ``hypot`` is ``sqrt(a² + b²)``, within an ulp of ``np.hypot`` for the magnitudes
of a simulation (metres, m/s) at a fraction of the cost of libm's correctly rounded one. ``copy1`` and
``copy2`` assign vectors and matrices element by element: an array assignment needs numba's runtime,
which the kernels do without (:mod:`clusterspace._jit`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel

__all__ = ["TINY", "clip", "copy1", "copy2", "fill2", "hypot", "maximum", "minimum", "scale_to"]

Array = NDArray[np.float64]

#: The floor of a norm that is divided by (keeps 0/0 out of direction vectors).
TINY = 1e-300


@kernel()
def hypot(a: float, b: float) -> float:
    """``sqrt(a² + b²)``."""
    return math.sqrt(a * a + b * b)


@kernel()
def maximum(a: float, b: float) -> float:
    """``np.maximum``: NaN if either is NaN."""
    return a if (a >= b or a != a) else b


@kernel()
def minimum(a: float, b: float) -> float:
    """``np.minimum``: NaN if either is NaN."""
    return a if (a <= b or a != a) else b


@kernel()
def clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` (NaN stays NaN)."""
    m = x if (x > lo or x != x) else lo
    return m if (m < hi or m != m) else hi


@kernel()
def scale_to(x: float, y: float, limit: float) -> tuple[float, float]:
    """The planar vector ``(x, y)`` scaled down, keeping its direction, to a length of at most ``limit``."""
    factor = minimum(1.0, limit / maximum(hypot(x, y), TINY))
    return x * factor, y * factor


@kernel()
def copy1(dst: Array, src: Array) -> None:
    """``dst[:] = src`` for vectors."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@kernel()
def copy2(dst: Array, src: Array) -> None:
    """``dst[:, :] = src`` for matrices."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@kernel()
def fill2(dst: Array, value: float) -> None:
    """``dst[:, :] = value`` for matrices."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = value
