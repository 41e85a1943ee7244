"""Robot-level potential-field obstacle avoidance (paper Sec. III-B, eqs. 27-30) and a safety layer.

For a robot at ``(x, y)`` and an obstacle at ``(xa, ya)``:

- eq. 27: the ellipsoidal distance ``d = sqrt(((x - xa)/ν)² + ((y - ya)/ξ)²)``, ν, ξ > 0;
- eq. 28: the potential ``V = (min{0, (d² - R²)/(d² - r²)})²`` with detection radius R and avoidance
  radius r, R > r > 0: zero outside R, growing without bound as d -> r from outside;
- eqs. 29-30: the robot's command is its inverse-Jacobian velocity plus an avoidance velocity built from
  the gradient of V with gains ``(k_ax, k_ay)``.

**Sign correction (eqs. 29-30).** Between r and R the potential falls as d grows, so ∂V/∂x points *toward*
the obstacle; the printed ``+ k_ax ∂V/∂x`` would drive the robot into it. The avoidance velocity is
``-(k_ax ∂V/∂x, k_ay ∂V/∂y)`` (descent of V). ``tests/test_avoidance.py`` checks the gradient against finite
differences and that the command points away from the obstacle.

**Bounded commands.** The field is infinite at r, so the avoidance velocity is capped at the robot's top
speed, keeping its direction. Eq. 28 is zero *inside* r (the min picks 0 there); a robot that is somehow
inside r gets the maximal outward command instead, never NaN.

**Safety layer (beyond the paper).** The potential alone cannot guarantee that a robot never enters r
when its measured position is noisy and late. :func:`barrier_speed_limit` limits the approach speed so
that the distance margin ``d - (r + margin)`` can only shrink exponentially (a discrete control-barrier
condition); see ``docs/avoidance.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from clusterspace.robots import cap_norm

__all__ = [
    "AvoidanceParams",
    "FieldArray",
    "ObstacleField",
    "avoidance_velocity",
    "barrier_speed_limit",
    "ellipsoidal_distance",
    "potential",
    "potential_gradient",
]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class ObstacleField:
    """The eq. 27-28 field of one obstacle (or of the target)."""

    detection: float          # R, m: the field is zero outside
    avoidance: float          # r, m: the region no robot may enter
    nu: float = 1.0           # ν, eq. 27: scale of the x axis of the ellipsoidal distance
    xi: float = 1.0           # ξ, eq. 27: scale of the y axis

    def __post_init__(self) -> None:
        if not (math.isfinite(self.avoidance) and self.avoidance > 0):
            raise ValueError(f"avoidance radius r must be positive, got {self.avoidance!r}")
        if not (math.isfinite(self.detection) and self.detection > self.avoidance):
            raise ValueError(f"detection radius R must be greater than the avoidance radius r = "
                             f"{self.avoidance}, got {self.detection!r}")
        for name in ("nu", "xi"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")


@dataclasses.dataclass(frozen=True)
class AvoidanceParams:
    """Avoidance settings of a mission."""

    target: ObstacleField | None = ObstacleField(detection=1.0, avoidance=0.4)  # around the target
    gain: tuple[float, float] = (0.5, 0.5)   # (k_ax, k_ay), m²/s: eqs. 29-30
    margin: float = 0.15                     # m: the safety layer keeps d >= r + margin as measured
    barrier_rate: float = 1.0                # 1/s: how fast the safety margin may be used up
    robots: ObstacleField | None = None      # robot-robot avoidance field around every robot (optional)
    stall_time: float = 3.0                  # s: a robot held this long in a field is in a local minimum
    escape: bool = True                      # resolve local minima by circulating round the obstacle

    def __post_init__(self) -> None:
        if len(self.gain) != 2 or not all(math.isfinite(g) and g >= 0 for g in self.gain):
            raise ValueError(f"gain must be two non-negative numbers [k_ax, k_ay], got {self.gain!r}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"margin must be a non-negative distance, got {self.margin!r}")
        if not (math.isfinite(self.barrier_rate) and self.barrier_rate > 0):
            raise ValueError(f"barrier_rate must be positive, got {self.barrier_rate!r}")
        if not (math.isfinite(self.stall_time) and self.stall_time > 0):
            raise ValueError(f"stall_time must be a positive number of seconds, got {self.stall_time!r}")


@dataclasses.dataclass(frozen=True, eq=False)
class FieldArray:
    """Several fields stacked for broadcasting: each attribute ``(m,)`` (or any shape that broadcasts
    against the batch of distances). Every function that takes an :class:`ObstacleField` takes this too,
    so all obstacles are handled in one vectorised call."""

    detection: Array
    avoidance: Array
    nu: Array
    xi: Array

    @classmethod
    def stack(cls, fields: Sequence[ObstacleField]) -> FieldArray:
        return cls(*(np.array([getattr(f, name) for f in fields], dtype=np.float64)
                     for name in ("detection", "avoidance", "nu", "xi")))


Field = ObstacleField | FieldArray


def _inverse_squares(field: Field) -> Array:
    """``(1/ν², 1/ξ²)`` with a trailing axis of 2, broadcastable against positions ``(..., 2)``."""
    result: Array = np.stack(np.broadcast_arrays(1.0 / np.asarray(field.nu) ** 2,
                                                 1.0 / np.asarray(field.xi) ** 2), axis=-1)
    return result


def ellipsoidal_distance(position: Array, center: Array, nu: float | Array, xi: float | Array) -> Array:
    """Eq. 27: ``d_ai`` (...,) of positions ``(..., 2)`` from obstacle centres ``(..., 2)``."""
    dx = (position[..., 0] - center[..., 0]) / nu
    dy = (position[..., 1] - center[..., 1]) / xi
    result: Array = np.sqrt(dx * dx + dy * dy)
    return result


def potential(d: Array, detection: float | Array, avoidance: float | Array) -> Array:
    """Eq. 28: ``V = (min{0, (d² - R²)/(d² - r²)})²``; ``inf`` at and inside r (see module doc)."""
    d2 = np.asarray(d, dtype=np.float64) ** 2
    R2, r2 = np.asarray(detection) ** 2, np.asarray(avoidance) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.minimum(0.0, (d2 - R2) / (d2 - r2))
    return np.where(d2 <= r2, np.inf, ratio * ratio)


def potential_gradient(position: Array, center: Array, field: Field) -> Array:
    """Analytic ``(∂V/∂x, ∂V/∂y)`` ``(..., 2)`` of eq. 28 for robots strictly between r and R; 0 outside R.

    With ``u = d² - R²`` and ``w = d² - r²``: ``∂V/∂(d²) = 2 (u/w) (R² - r²)/w²`` and
    ``∂(d²)/∂x = 2 (x - xa)/ν²``, ``∂(d²)/∂y = 2 (y - ya)/ξ²``. At or inside r the value is NaN-free but
    meaningless (set to 0); :func:`avoidance_velocity` handles that region.
    """
    rel = position - center
    scale = _inverse_squares(field)
    d2 = np.sum(rel * rel * scale, axis=-1)
    R2, r2 = np.asarray(field.detection) ** 2, np.asarray(field.avoidance) ** 2
    active = (d2 > r2) & (d2 < R2)
    w = np.where(active, d2 - r2, 1.0)
    dV_dd2 = np.where(active, 2.0 * (d2 - R2) * (R2 - r2) / w**3, 0.0)
    gradient: Array = (2.0 * dV_dd2)[..., None] * rel * scale
    return gradient


def avoidance_velocity(position: Array, center: Array, field: Field,
                       gain: tuple[float, float], max_speed: float) -> Array:
    """Avoidance velocity ``(..., 2)`` (m/s) of robots at ``position`` from one obstacle at ``center``.

    ``-(k_ax ∂V/∂x, k_ay ∂V/∂y)`` (eqs. 29-30, sign corrected), capped at ``max_speed`` keeping its
    direction; at or inside the avoidance radius, ``max_speed`` straight away from the obstacle along the
    outward normal of the ellipse (the +x direction if exactly at the centre).
    """
    grad = potential_gradient(position, center, field)
    push = cap_norm(-np.array(gain) * grad, max_speed)
    rel = position - center
    normal = rel * _inverse_squares(field)
    size = np.hypot(normal[..., 0], normal[..., 1])
    outward = np.where((size > 0)[..., None], normal / np.maximum(size, 1e-300)[..., None],
                       np.array([1.0, 0.0]))
    inside = ellipsoidal_distance(position, center, field.nu, field.xi) <= field.avoidance
    return np.where(inside[..., None], max_speed * outward, push)


def barrier_speed_limit(position: Array, center: Array, field: Field, margin: float,
                        rate: float) -> tuple[Array, Array]:
    """The safety layer's constraint on a robot's velocity near one obstacle.

    Returns ``(n, b)``: the unit outward normal ``n`` ``(..., 2)`` of the ellipsoidal distance and the
    bound ``b`` (...,) such that a velocity ``u`` is admissible when ``n · u >= b``, where
    ``b = -rate · (d - r - margin) / |∇d|``: the margin above ``r + margin`` may shrink at most
    exponentially, at ``rate`` (1/s). Inside ``r + margin`` the bound is positive and asks the robot to move
    out. ``b`` is ``-inf`` outside the detection radius (no constraint).
    """
    rel = position - center
    inv2 = _inverse_squares(field)
    d = ellipsoidal_distance(position, center, field.nu, field.xi)
    grad = rel * inv2 / np.maximum(d, 1e-12)[..., None]      # ∇d
    gnorm = np.hypot(grad[..., 0], grad[..., 1])
    normal = np.where((gnorm > 0)[..., None], grad / np.maximum(gnorm, 1e-300)[..., None],
                      np.array([1.0, 0.0]))
    bound = -rate * (d - field.avoidance - margin) / np.maximum(gnorm, 1e-12)
    return normal, np.where(d < field.detection, bound, -np.inf)
