"""Inverse kinematics by Newton's method, for clusters without a closed-form inverse (kernels).

:func:`solve` finds robot poses ``R`` with ``C(R) = C`` (angles modulo 2π) by damped Newton iteration
``R ← R - s J(R)⁻¹ (C(R) - C)`` from a guess. A step is halved (up to :data:`LINE_SEARCH_HALVINGS`
times) until it lowers the residual's 2-norm without changing the sign of det J, so the iterates never
cross the singular surface det J = 0 and the solution keeps the branch of the guess (e.g. the
handedness of a formation). When Newton from the guess fails, it walks from the guess's own cluster
state to ``C`` in :data:`CONTINUATION_STAGES` stages, solving at each. It stops when every residual
entry is at most :data:`NEWTON_TOLERANCE` times ``max(1, max |C|)``.

``forward`` and ``jacobian`` are the cluster's compiled functions (first-class functions of the
signatures of :mod:`clusterspace.clusters.abi`). The linear algebra (LU factorisation with partial
pivoting) is written here too, so that the kernels need nothing but the caller's scratch vector
(:func:`work_size`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap

__all__ = ["CONTINUATION_STAGES", "NEWTON_MAX_ITERATIONS", "NEWTON_TOLERANCE", "apply_inverse",
           "invert_jacobian", "solve", "work_size"]

Array = NDArray[np.float64]

#: Newton stops when every |C(R) - C| entry is at most this times max(1, max |C|) (m or rad).
NEWTON_TOLERANCE = 1e-12
#: Newton iterations per attempt (the direct attempt and each continuation stage).
NEWTON_MAX_ITERATIONS = 50
#: Stages of the continuation tried when Newton from the guess fails, along the straight path in
#: cluster space from the guess's own cluster state to the requested one.
CONTINUATION_STAGES = 8
#: Halvings of a Newton step before the iteration gives up.
LINE_SEARCH_HALVINGS = 30


def work_size(size: int) -> int:
    """Scratch floats the kernels of this module need for 3n = ``size``."""
    return 4 * size * size + 12 * size


@kernel()
def lu_factor(A: Array, pivots: Array) -> float:
    """LU factorisation of ``A (m, m)`` in place with partial pivoting; ``pivots (m,)`` receive the row
    swaps (as floats). Returns the sign of det A (0 when A is singular)."""
    m = A.shape[0]
    sign = 1.0
    for k in range(m):
        best, row = abs(A[k, k]), k
        for r in range(k + 1, m):
            if abs(A[r, k]) > best:
                best, row = abs(A[r, k]), r
        pivots[k] = row
        if not best > 0.0:  # zero (or NaN) pivot: singular
            return 0.0
        if row != k:
            sign = -sign
            for c in range(m):
                A[k, c], A[row, c] = A[row, c], A[k, c]
        if A[k, k] < 0.0:
            sign = -sign
        for r in range(k + 1, m):
            factor = A[r, k] / A[k, k]
            A[r, k] = factor
            for c in range(k + 1, m):
                A[r, c] -= factor * A[k, c]
    return sign


@kernel()
def lu_solve(LU: Array, pivots: Array, b: Array, x: Array) -> None:
    """``x = A⁻¹ b`` from :func:`lu_factor`'s output (``x`` may be ``b``)."""
    m = LU.shape[0]
    for i in range(m):
        x[i] = b[i]
    for k in range(m):
        p = int(pivots[k])
        if p != k:
            x[k], x[p] = x[p], x[k]
    for r in range(m):
        for c in range(r):
            x[r] -= LU[r, c] * x[c]
    for r in range(m - 1, -1, -1):
        for c in range(r + 1, m):
            x[r] -= LU[r, c] * x[c]
        x[r] /= LU[r, r]


@kernel()
def _residual(forward: Any, angular: NDArray[np.bool_], R: Array, C: Array,
              out: Array) -> tuple[float, float]:
    """``out = C(R) - C`` (angles wrapped); returns its largest magnitude and its 2-norm (both NaN when
    an entry is not finite)."""
    forward(R, out)
    largest, total = 0.0, 0.0
    finite = True
    for k in range(C.shape[0]):
        d = out[k] - C[k]
        if angular[k]:
            d = wrap(d)
        out[k] = d
        finite = finite and math.isfinite(d)
        largest = max(largest, abs(d))
        total += d * d
    if not finite:
        return math.nan, math.nan
    return largest, math.sqrt(total)


@kernel()
def _factor_at(jacobian: Any, R: Array, J: Array, LU: Array, pivots: Array) -> float:
    """``J = J(R)``, ``LU`` its factorisation; returns the sign of det J."""
    jacobian(R, J)
    m = J.shape[0]
    for r in range(m):
        for c in range(m):
            LU[r, c] = J[r, c]
    return lu_factor(LU, pivots)


@kernel()
def _iterate(forward: Any, jacobian: Any, angular: NDArray[np.bool_], C: Array, R: Array,
             work: Array) -> float:
    """Newton from ``R`` toward ``C`` (``R`` updated in place); returns the largest residual."""
    m = C.shape[0]
    scale_c = 1.0
    for k in range(m):
        scale_c = max(scale_c, abs(C[k]))
    tolerance = NEWTON_TOLERANCE * scale_c
    mm = m * m
    J = work[0:mm].reshape(m, m)
    LU = work[mm:2 * mm].reshape(m, m)
    LU_next = work[2 * mm:3 * mm].reshape(m, m)
    J_next = work[3 * mm:4 * mm].reshape(m, m)
    base = 4 * mm
    res, res_next = work[base:base + m], work[base + m:base + 2 * m]
    step, candidate = work[base + 2 * m:base + 3 * m], work[base + 3 * m:base + 4 * m]
    pivots, pivots_next = work[base + 4 * m:base + 5 * m], work[base + 5 * m:base + 6 * m]
    err, norm = _residual(forward, angular, R, C, res)
    side = _factor_at(jacobian, R, J, LU, pivots)
    if side == 0.0:
        return err
    for _ in range(NEWTON_MAX_ITERATIONS):
        if err <= tolerance or not math.isfinite(err):
            break
        lu_solve(LU, pivots, res, step)
        scale = 1.0
        accepted = False
        for _ in range(LINE_SEARCH_HALVINGS + 1):
            for k in range(m):
                candidate[k] = R[k] - scale * step[k]
            c_err, c_norm = _residual(forward, angular, candidate, C, res_next)
            c_side = _factor_at(jacobian, candidate, J_next, LU_next, pivots_next)
            if c_norm < norm and c_side == side:
                for k in range(m):
                    R[k], res[k], pivots[k] = candidate[k], res_next[k], pivots_next[k]
                    for c in range(m):
                        J[k, c], LU[k, c] = J_next[k, c], LU_next[k, c]
                err, norm = c_err, c_norm
                accepted = True
                break
            scale /= 2.0
        if not accepted:
            break
    return err


@kernel()
def solve(forward: Any, jacobian: Any, angular: NDArray[np.bool_], C: Array, guess: Array, out: Array,
          work: Array) -> float:
    """Robot poses ``out (3n,)`` with ``C(out) = C`` by Newton from ``guess`` (see the module
    docstring), from the cluster's ``forward`` and ``jacobian`` functions. Returns the largest
    residual; where Newton did not converge, ``out`` is NaN."""
    m = C.shape[0]
    scale_c = 1.0
    for k in range(m):
        scale_c = max(scale_c, abs(C[k]))
    tolerance = NEWTON_TOLERANCE * scale_c
    for k in range(m):
        out[k] = guess[k]
    inner = work[6 * m:]
    err = _iterate(forward, jacobian, angular, C, out, inner)
    if err <= tolerance:
        return err
    # Continuation from the guess's own cluster state C0 toward C.
    C0, delta, stage, R = work[0:m], work[m:2 * m], work[2 * m:3 * m], work[3 * m:4 * m]
    forward(guess, C0)
    for k in range(m):
        d = C[k] - C0[k]
        if angular[k]:
            d = wrap(d)
        delta[k] = d
        R[k] = guess[k]
    stage_err = math.inf
    for s in range(1, CONTINUATION_STAGES + 1):
        for k in range(m):
            stage[k] = C0[k] + (s / CONTINUATION_STAGES) * delta[k]
        stage_err = _iterate(forward, jacobian, angular, stage, R, inner)
    if stage_err <= tolerance or stage_err < err:
        err = stage_err
        for k in range(m):
            out[k] = R[k]
    if not err <= tolerance:
        for k in range(m):
            out[k] = math.nan
    return err


@kernel()
def invert_jacobian(jacobian: Any, R: Array, out: Array, work: Array) -> None:
    """``out = J(R)⁻¹ (3n, 3n)`` (NaN where J is singular)."""
    m = R.shape[0]
    mm = m * m
    LU = work[0:mm].reshape(m, m)
    J = work[mm:2 * mm].reshape(m, m)
    pivots, e, column = (work[2 * mm:2 * mm + m], work[2 * mm + m:2 * mm + 2 * m],
                         work[2 * mm + 2 * m:2 * mm + 3 * m])
    if _factor_at(jacobian, R, J, LU, pivots) == 0.0:
        for r in range(m):
            for c in range(m):
                out[r, c] = math.nan
        return
    for c in range(m):
        for k in range(m):
            e[k] = 1.0 if k == c else 0.0
        lu_solve(LU, pivots, e, column)
        for k in range(m):
            out[k, c] = column[k]


@kernel()
def apply_inverse(jacobian: Any, R: Array, u: Array, out: Array, work: Array) -> float:
    """``out = J(R)⁻¹ u``; returns ‖J(R)⁻¹‖²_F (inf and NaN velocities where J is singular)."""
    m = R.shape[0]
    mm = m * m
    LU = work[0:mm].reshape(m, m)
    J = work[mm:2 * mm].reshape(m, m)
    pivots, e, column = (work[2 * mm:2 * mm + m], work[2 * mm + m:2 * mm + 2 * m],
                         work[2 * mm + 2 * m:2 * mm + 3 * m])
    if _factor_at(jacobian, R, J, LU, pivots) == 0.0:
        for k in range(m):
            out[k] = math.nan
        return math.inf
    lu_solve(LU, pivots, u, out)
    total = 0.0
    for c in range(m):
        for k in range(m):
            e[k] = 1.0 if k == c else 0.0
        lu_solve(LU, pivots, e, column)
        for k in range(m):
            total += column[k] * column[k]
    return total
