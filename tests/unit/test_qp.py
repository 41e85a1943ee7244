"""The safety filter's solver (qp.py): the nearest feasible point against an enumeration of active sets,
the sparse sums against the dense ones to the bit, hand-made cases."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.qp import EPSILON, SOFTNESS, _dot, scratch, solve, support
from helpers import assert_close

Array = NDArray[np.float64]


def solve_rows(rows: Array, lower: Array, nominal: Array) -> tuple[bool, Array]:
    n = rows.shape[1] // 2
    ws = scratch(1, rows.shape[0], 2 * n, 2 * n)
    rows, lower, nominal = (np.array(a, dtype=np.float64) for a in (rows, lower, nominal))  # C-contiguous
    ok = solve(rows, lower, rows.shape[0], nominal, ws, 0, 0, 0)
    return ok, ws.z[0, :2 * n].copy()


def brute_force(rows: Array, lower: Array, nominal: Array) -> Array | None:
    """The nearest point by enumerating the active sets (small problems only)."""
    from itertools import combinations

    best, best_cost = None, math.inf
    m, nv = rows.shape
    for size in range(0, min(m, nv) + 1):
        for active in combinations(range(m), size):
            A = rows[list(active)]
            if size:
                gram = A @ A.T
                if abs(np.linalg.det(gram)) < 1e-12:
                    continue
                mu = np.linalg.solve(gram, lower[list(active)] - A @ nominal)
                if np.any(mu < -1e-12):
                    continue
                z = nominal + A.T @ mu
            else:
                z = nominal.copy()
            if np.all(rows @ z >= lower - 1e-9):
                cost = float(np.sum((z - nominal) ** 2))
                if cost < best_cost:
                    best, best_cost = z, cost
    return best


#: Coefficients either zero or of a size a constraint row has (no 1e-308 next to 1).
coefficient = st.one_of(st.just(0.0), st.floats(0.05, 1.0), st.floats(-1.0, -0.05))
problems = st.integers(1, 6).flatmap(lambda m: st.tuples(
    st.lists(st.lists(coefficient, min_size=4, max_size=4), min_size=m, max_size=m),
    st.lists(st.floats(-1, 1), min_size=m, max_size=m),
    st.lists(st.floats(-1, 1), min_size=4, max_size=4)))


@settings(max_examples=300, deadline=None)
@given(problems)
def test_solve_finds_the_nearest_feasible_point_or_says_there_is_none(problem: tuple[list[list[float]], ...]
                                                                      ) -> None:
    rows, lower, nominal = (np.array(x, dtype=np.float64) for x in problem)
    norms = np.linalg.norm(rows, axis=1)
    assume(np.all(norms > 0.1))
    ok, z = solve_rows(rows, lower, nominal)
    expected = brute_force(rows, lower, nominal)
    assume(expected is None or np.linalg.norm(expected) < 50.0)   # nearly parallel rows: ill-posed
    assert np.all(np.isfinite(z))
    if expected is None:
        # The enumeration misses optima whose active rows are nearly parallel (their Gram determinant under
        # its cut-off): those lie far out, as the ones assumed away above (e.g. one at |z| = 2491 that
        # meets every row to 5e-9).
        assume(not ok or np.linalg.norm(z) < 50.0)
        assert not ok
    else:
        assert ok
        assert np.all(rows @ z >= lower - 1e-7)
        assert_close(z, expected, atol=1e-6)


#: Constraint rows of 5 robots (10 columns) that involve one or two of them, some entries exactly zero.
sparse_rows = st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4),
                                 st.lists(coefficient, min_size=4, max_size=4)), min_size=2, max_size=6)


@settings(max_examples=300, deadline=None)
@given(sparse_rows, st.integers(0, 6))
def test_row_dot_products_over_shared_robots_are_the_dense_ones_to_the_bit(
        spec: list[tuple[int, int, list[float]]], slack: int) -> None:
    rows = np.zeros((len(spec), 10))
    for k, (i, j, values) in enumerate(spec):
        rows[k, 2 * i:2 * i + 2] = values[:2]
        rows[k, 2 * j:2 * j + 2] += values[2:] if j != i else 0.0
    m = rows.shape[0]
    slack = min(slack, m)
    # The rows as the solver sees them with ``slack`` implicit slack columns: SOFTNESS on a row's own one.
    dense = np.hstack([rows, SOFTNESS * np.eye(m)[:, :slack]])
    columns, width = np.zeros((m, 10), dtype=np.int64), np.zeros(m, dtype=np.int64)
    norm, robots = np.zeros(m), np.zeros((m, 2), dtype=np.int64)
    support(rows, 0, m, columns, width, norm, robots, slack)
    for a in range(m):
        involved = sorted({c // 2 for c in np.flatnonzero(rows[a])})
        assert robots[a].tolist() == [*involved, -1, -1][:2]
        size = 0.0
        for c in range(dense.shape[1]):
            size += dense[a, c] * dense[a, c]
        assert norm[a] == max(math.sqrt(size), EPSILON)
        for b in range(m):
            total = 0.0
            for c in range(dense.shape[1]):   # the dense sum, column by column
                total += dense[a, c] * dense[b, c]
            assert _dot(rows, a, b, robots, slack) == total


def test_solve_returns_the_nominal_when_it_is_feasible_and_detects_contradictions() -> None:
    rows = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    ok, z = solve_rows(rows, np.array([-1.0, -1.0]), np.array([0.3, 0.2, -0.5, 0.1]))
    assert ok
    assert z.tolist() == [0.3, 0.2, -0.5, 0.1]
    ok, _ = solve_rows(np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]]), np.array([0.5, 0.0]), np.zeros(4))
    assert not ok                                          # x ≥ 0.5 and x ≤ 0
