"""The safety filter's solver: the point nearest a nominal one that meets linear constraints
``rows · z ≥ lower``, exactly (kernels).

:func:`solve` is the dual active-set method of Goldfarb and Idnani for a strictly convex QP whose Hessian is
the identity: start from the nominal point (the unconstrained optimum), add the most violated constraint,
step along its projection onto the null space of the active ones, drop constraints whose multipliers reach
zero. It ends at the exact optimum in finitely many steps, or proves the constraints infeasible.

The rows are those of :mod:`clusterspace.safety`, two columns per robot: a row involves one or two robots,
so its sums run over its non-zero columns only, and the dot products of two rows over the robots both
involve (:func:`support`); the Cholesky factor of the active rows' Gram matrix is kept from one step to the
next, recomputed from the first row that changed (:func:`_directions`). That is the dense arithmetic in the
same order: skipped terms are exact zeros. Rows may have a slack variable each, implicit (not a column of
``rows``): how the filter finds the least unsafe command when no command is safe.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.scalars import maximum, minimum

__all__ = ["EPSILON", "SOFTNESS", "TOLERANCE", "Scratch", "scratch", "solve", "support", "violation"]

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Bools = NDArray[np.bool_]

#: A constraint violated by less than this (m/s, relative to its size) counts as satisfied.
TOLERANCE = 1e-9
#: The solver's directions and multipliers below this are zero.
EPSILON = 1e-12
#: A solution off a row by more than this (m/s, relative to its size) is no solution (round-off).
ACCURACY = 1e-6
#: A row's slack variable's coefficient: m/s of barrier violation that weighs as much as 1 m/s of change
#: to the commands when no command is safe (:func:`clusterspace.safety._soften`): violations kept small first.
SOFTNESS = 0.001


class Scratch(NamedTuple):
    """The solver's scratch, per slot (leading axis S, each solve starting afresh): m rows, nc columns,
    nv = nc + the most slack variables."""

    z: Array             # (S, nv) the solution
    columns: Ints        # (S, m, nc) each row's non-zero columns, ascending ...
    width: Ints          # (S, m) ... how many ...
    norm: Array          # (S, m) ... its length ...
    robots: Ints         # (S, m, 2) ... and the robots it involves, ascending, −1 for none (:func:`support`)
    active: Ints         # (S, nv) the active constraints' rows
    is_active: Bools     # (S, m)
    multiplier: Array    # (S, nv)
    gram: Array          # (S, nv, nv) the Cholesky factor of the active rows' Gram matrix (lower triangle)
    direction: Array     # (S, nv)
    dual: Array          # (S, nv)


def scratch(slots: int, rows: int, nc: int, nv: int) -> Scratch:
    """Scratch for ``slots`` solves at a time of at most ``rows`` rows over ``nc`` columns and ``nv``
    variables (:class:`Scratch`)."""

    def z(*shape: int) -> Array:
        return np.zeros((slots, *shape))

    def ints(*shape: int) -> Ints:
        return np.zeros((slots, *shape), dtype=np.int64)

    return Scratch(z=z(nv), columns=ints(rows, nc), width=ints(rows), norm=z(rows), robots=ints(rows, 2),
                   active=ints(nv), is_active=np.zeros((slots, rows), dtype=np.bool_), multiplier=z(nv),
                   gram=z(nv, nv), direction=z(nv), dual=z(nv))


@kernel()
def support(rows: Array, start: int, stop: int, columns: Ints, width: Ints, norm: Array, robots: Ints,
             slack: int) -> None:
    """The non-zero columns of each row ``start ≤ k < stop``, ascending, as ``columns[k, :width[k]]``, its
    length ``norm[k]`` (at least :data:`EPSILON`; with its slack coefficient :data:`SOFTNESS` if
    ``k < slack``) and the robots of those columns, ``robots[k]`` (the lower first; −1 where there is none).
    A row involves one or two robots of many: the solver's sums run over these columns or robots only, in
    the order of the dense sums, which skipping exact zeros does not change."""
    for k in range(start, stop):
        w = 0
        size = 0.0
        robots[k, 0], robots[k, 1] = -1, -1
        for c in range(rows.shape[1]):
            if rows[k, c] != 0.0:
                columns[k, w] = c
                w += 1
                size += rows[k, c] * rows[k, c]
                if robots[k, 0] < 0:
                    robots[k, 0] = c // 2
                elif robots[k, 0] != c // 2:
                    robots[k, 1] = c // 2
        if k < slack:
            size += SOFTNESS * SOFTNESS
        width[k] = w
        norm[k] = maximum(math.sqrt(size), EPSILON)


@kernel()
def violation(rows: Array, lower: Array, k: int, z: Array, columns: Ints, width: Ints, slack: int) -> float:
    """How much row ``k`` (its columns from :func:`support`) is violated at ``z`` (≤ 0: satisfied); a row
    ``k < slack`` has its slack variable ``z[nc + k]`` (coefficient :data:`SOFTNESS`) too."""
    along = 0.0
    for w in range(width[k]):
        c = columns[k, w]
        along += rows[k, c] * z[c]
    if k < slack:
        along += SOFTNESS * z[rows.shape[1] + k]
    return float(lower[k]) - along


@kernel()
def _dot(rows: Array, i: int, j: int, robots: Ints, slack: int) -> float:
    """``rows[i] · rows[j]`` over the robots both involve (:func:`support`), ascending: the columns where
    either row is zero add exact zeros to the dense sum; then a row's own slack coefficient, the last."""
    acc = 0.0
    for a in range(2):
        r = robots[i, a]
        if r >= 0 and (r == robots[j, 0] or r == robots[j, 1]):
            acc += rows[i, 2 * r] * rows[j, 2 * r]
            acc += rows[i, 2 * r + 1] * rows[j, 2 * r + 1]
    if i == j and i < slack:
        acc += SOFTNESS * SOFTNESS
    return acc


@kernel()
def _directions(rows: Array, active: Ints, q: int, factored: int, p: int, slack: int, columns: Ints,
                width: Ints, robots: Ints, factor: Array, direction: Array, dual: Array) -> bool:
    """For the active rows ``N`` and the new row ``a = rows[p]``: ``dual = (NᵀN)⁻¹ Nᵀ a`` and the primal
    direction ``direction = a − N dual`` (``a`` projected onto the null space of the active rows), rows
    ``k < slack`` with their slack coefficient (:func:`solve`) in both. The rows ``[:factored]`` of
    ``factor``, the Cholesky factor of ``NᵀN``, are those of the same leading active rows at an earlier call
    (a Cholesky row depends on the rows above it only); the rest are computed here. False when the active
    rows are numerically dependent."""
    for i in range(factored, q):
        ai = active[i]
        for j in range(i):
            acc = _dot(rows, ai, active[j], robots, slack)
            for k in range(j):
                acc -= factor[i, k] * factor[j, k]
            factor[i, j] = acc / factor[j, j]
        total = _dot(rows, ai, ai, robots, slack)
        for k in range(i):
            total -= factor[i, k] * factor[i, k]
        if total <= EPSILON:
            return False
        factor[i, i] = math.sqrt(total)
    for i in range(q):  # forward: L y = Nᵀ a
        acc = _dot(rows, active[i], p, robots, slack)
        for k in range(i):
            acc -= factor[i, k] * dual[k]
        dual[i] = acc / factor[i, i]
    for i in range(q - 1, -1, -1):  # back: Lᵀ dual = y
        acc = dual[i]
        for k in range(i + 1, q):
            acc -= factor[k, i] * dual[k]
        dual[i] = acc / factor[i, i]
    nc = rows.shape[1]
    for c in range(nc):
        direction[c] = rows[p, c]
    for k in range(slack):   # the slack variables' part: a row's own slack only
        direction[nc + k] = SOFTNESS if k == p else 0.0
    for i in range(q):
        ai = active[i]
        for w in range(width[ai]):
            c = columns[ai, w]
            direction[c] -= dual[i] * rows[ai, c]
        if ai < slack:
            direction[nc + ai] -= dual[i] * SOFTNESS
    return True


@kernel()
def _holds(rows: Array, lower: Array, active: Ints, q: int, z: Array, columns: Ints, width: Ints,
           slack: int) -> bool:
    """Whether ``z`` meets the ``q`` active rows to within :data:`ACCURACY` (relative to their size); the
    others were just found within :data:`TOLERANCE`."""
    for i in range(q):
        k = active[i]
        if violation(rows, lower, k, z, columns, width, slack) > ACCURACY * (1.0 + abs(lower[k])):
            return False
    return True


@kernel()
def solve(rows: Array, lower: Array, m: int, nominal: Array, qp: Scratch, slot: int, supported: int,
          slack: int) -> bool:
    """The point ``qp.z[slot][:nc]`` nearest ``nominal`` with ``rows[:m] · z ≥ lower[:m]`` (Goldfarb-Idnani
    dual active set, identity Hessian); returns False when the rows are infeasible, or round-off left the
    point off a row (:func:`_holds`; ``z`` is then the last iterate). With ``slack``, rows ``k < slack``
    have a slack variable ``z[nc + k]`` too (coefficient :data:`SOFTNESS`, nominal 0:
    :func:`clusterspace.safety._soften`). The first ``supported`` rows already have their :func:`support`
    in ``qp``."""
    z, active, is_active, mu = qp.z[slot], qp.active[slot], qp.is_active[slot], qp.multiplier[slot]
    factor, direction, dual = qp.gram[slot], qp.direction[slot], qp.dual[slot]
    columns, width, norm, robots = qp.columns[slot], qp.width[slot], qp.norm[slot], qp.robots[slot]
    nc = rows.shape[1]
    nv = nc + slack
    support(rows, supported, m, columns, width, norm, robots, slack)
    for c in range(nc):
        z[c] = nominal[c]
    for c in range(nc, nv):
        z[c] = 0.0
    for k in range(m):
        is_active[k] = False
    q = 0
    factored = 0  # the leading rows of the active set's Cholesky factor that are up to date
    for _ in range(4 * m + 8):
        p, worst = -1, 0.0
        for k in range(m):  # the most violated row, by distance
            if is_active[k]:
                continue
            gap = violation(rows, lower, k, z, columns, width, slack)
            if not gap > TOLERANCE * (1.0 + abs(lower[k])):
                continue
            distance = gap / norm[k]
            if distance > worst:
                p, worst = k, distance
        if p < 0:  # the active rows too: an ill-conditioned active set can leave them far from equality
            return _holds(rows, lower, active, q, z, columns, width, slack)
        added = 0.0  # the new row's multiplier
        joined = False
        for _inner in range(nv + 2):
            if not _directions(rows, active, q, factored, p, slack, columns, width, robots, factor, direction,
                               dual):
                return False
            factored = q
            along = 0.0
            for c in range(nv):
                along += direction[c] * direction[c]
            # With nv rows active the null space is empty: what is left of the direction is round-off.
            full = (violation(rows, lower, p, z, columns, width, slack) / along if along > EPSILON and q < nv
                    else math.inf)
            partial, drop = math.inf, -1
            for i in range(q):
                if dual[i] > EPSILON and mu[i] / dual[i] < partial:
                    partial, drop = mu[i] / dual[i], i
            step = minimum(full, partial)
            if not math.isfinite(step):
                return False  # no direction and nothing to drop: infeasible
            if math.isfinite(full):
                for c in range(nv):
                    z[c] += step * direction[c]
            for i in range(q):
                mu[i] -= step * dual[i]
            added += step
            if step == full:  # the row is satisfied with equality: it joins the active set
                active[q], mu[q] = p, added
                is_active[p] = True
                q += 1
                joined = True
                break
            is_active[active[drop]] = False  # a multiplier reached zero: that row leaves
            for i in range(drop, q - 1):
                active[i], mu[i] = active[i + 1], mu[i + 1]
            q -= 1
            factored = min(factored, drop)
        if not joined:
            return False
    return False
