"""Assertion helpers and strategies shared by the tests."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from clusterspace.angles import wrap


def assert_close(actual: ArrayLike, expected: ArrayLike, *, atol: float, rtol: float = 0.0,
                 angular: ArrayLike | None = None) -> None:
    """Assert ``actual ≈ expected`` elementwise; NaN anywhere fails; ``angular`` entries compare mod 2π."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"shape {a.shape} != {e.shape}"
    assert np.all(np.isfinite(a)), f"non-finite values in actual: {a}"
    assert np.all(np.isfinite(e)), f"non-finite values in expected: {e}"
    diff = a - e
    if angular is not None:
        mask = np.broadcast_to(np.asarray(angular, dtype=bool), diff.shape)
        diff = np.where(mask, wrap(diff), diff)
    bound = atol + rtol * np.abs(e)
    worst = np.unravel_index(np.argmax(np.abs(diff) - bound), diff.shape)
    assert np.all(np.abs(diff) <= bound), (
        f"max excess at {tuple(int(i) for i in worst)}: actual {a[worst]!r}, expected {e[worst]!r}, "
        f"|diff| {abs(diff[worst]):.3e} > {bound[worst]:.3e}")


def robot_angular(n: int) -> NDArray[np.bool_]:
    """Which robot-space entries of ``n`` robots are angles (every third: the headings)."""
    return np.array([False, False, True] * n)


ROBOT_ANGULAR = robot_angular(3)

coordinate = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
yaw = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)


def triangle_poses(min_separation: float = 0.05) -> st.SearchStrategy[NDArray[np.float64]]:
    """Robot poses (9,) of three robots with p, q and |robot 1 - centroid| above ``min_separation``.

    Both orientations of the triangle (robot 3 left or right of the line from robot 1 to robot 2) are
    drawn, as are collinear formations that are not singular.
    """
    def ok(R: NDArray[np.float64]) -> bool:
        r1, r2, r3 = R[0:2], R[3:5], R[6:8]
        return bool(min(np.linalg.norm(r2 - r1), np.linalg.norm(r3 - r1),
                        np.linalg.norm(r1 - (r1 + r2 + r3) / 3)) > min_separation)

    return st.tuples(*([coordinate, coordinate, yaw] * 3)).map(np.array).filter(ok)


def triangle_states(min_size: float = 0.05) -> st.SearchStrategy[NDArray[np.float64]]:
    """Cluster states (9,) of the triangle away from its singularities, any angles (unwrapped)."""
    length = st.floats(min_size, 10.0)
    angle = st.floats(-2 * math.pi, 2 * math.pi)

    def ok(C: NDArray[np.float64]) -> bool:
        p, q, b = C[6], C[7], C[8]
        return bool(math.sqrt(max(p * p + q * q + 2 * p * q * math.cos(b), 0.0)) / 3 > min_size)

    return st.tuples(coordinate, coordinate, angle, angle, angle, angle, length, length,
                     angle).map(np.array).filter(ok)


def central_difference(f: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64],
                       angular: ArrayLike, h: float = 1e-6) -> NDArray[np.float64]:
    """d f / d x ``(m, m)`` by central differences; ``angular`` outputs are differenced modulo 2π."""
    mask = np.asarray(angular, dtype=bool)
    columns = []
    for k in range(x.size):
        step = np.zeros_like(x)
        step[k] = h
        d = f(x + step) - f(x - step)
        columns.append(np.where(mask, wrap(d), d) / (2 * h))
    return np.stack(columns, axis=-1)


def rigid_motion(R: NDArray[np.float64], alpha: float, shift: tuple[float, float]) -> NDArray[np.float64]:
    """Robot poses ``(..., 3n)`` rotated by ``alpha`` (CCW) about the origin, then translated by ``shift``."""
    c, s = math.cos(alpha), math.sin(alpha)
    out = R.copy()
    x, y = R[..., 0::3], R[..., 1::3]
    out[..., 0::3] = c * x - s * y + shift[0]
    out[..., 1::3] = s * x + c * y + shift[1]
    out[..., 2::3] = R[..., 2::3] + alpha
    return out
