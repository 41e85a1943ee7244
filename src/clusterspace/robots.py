"""Robot models: differential-drive (unicycle) and holonomic, with speed and acceleration limits.

Array convention: robot poses are ``(..., n, 3)`` as ``(x, y, θ)`` (m, m, rad) — the robot-space vector
``(..., 3n)`` reshaped; body velocities are ``(..., n, 3)`` as ``(v_forward, v_lateral, ω)`` (m/s, m/s,
rad/s) in the robot's frame — a ROS ``geometry_msgs/Twist`` (linear.x, linear.y, angular.z). A
differential-drive robot's lateral velocity is always 0. Every function broadcasts over leading batch
axes.

Default limits follow the Pioneer 3-DX (MobileRobots Inc., the paper's robots, Fig. 5): its data sheet
gives a top speed of 1.2 m/s and a rotation speed of 300 °/s; the accelerations default to 0.3 m/s² and
100 °/s², the defaults of the robot's ARIA controller. Missions usually set lower speeds (the paper's
experiments move slowly); the built-in missions use 0.5 m/s and 2 rad/s.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap

__all__ = ["MODELS", "RobotParams", "cap_norm", "heading_control", "integrate", "limit_commands",
           "limit_speed"]

Array = NDArray[np.float64]
Model = Literal["differential_drive", "holonomic"]
MODELS: tuple[Model, ...] = ("differential_drive", "holonomic")


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Limits and inner-loop settings of every robot in the cluster (all robots alike)."""

    model: Model = "differential_drive"
    max_speed: float = 1.2                              # m/s, |(v_forward, v_lateral)|
    max_turn_rate: float = math.radians(300.0)          # rad/s, |ω|
    max_acceleration: float = 0.3                       # m/s², of the linear body velocity
    max_angular_acceleration: float = math.radians(100.0)  # rad/s²
    heading_gain: float = 3.0                           # 1/s, inner heading loop ω = k (ψ - θ)
    allow_reverse: bool = True                          # differential drive may drive backwards

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"robot model must be one of {', '.join(MODELS)}, got {self.model!r}")
        for name in ("max_speed", "max_turn_rate", "max_acceleration", "max_angular_acceleration",
                     "heading_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def heading_control(poses: Array, velocity: Array, params: RobotParams) -> Array:
    """Turn desired world velocities into body commands; the inner heading loop (paper Sec. II-C).

    ``poses`` ``(..., n, 3)``; ``velocity`` ``(..., n, 3)`` the desired ``(ẋ, ẏ, θ̇)`` of each robot in the
    world frame. Returns body commands ``(..., n, 3)`` = ``(v_forward, v_lateral, ω)`` before limits
    (see :func:`limit_commands`).

    Differential drive (``v_lateral = 0``, θ̇ ignored: the cluster does not regulate φi): the robot
    turns toward the desired direction ψ = atan2(ẏ, ẋ) with ``ω = k (ψ - θ)`` and drives with the
    projection ``v = ẋ cos θ + ẏ sin θ``, so it never moves across the desired direction. With
    ``allow_reverse`` it may face ψ + π instead and back up, whichever needs the smaller turn. A robot asked
    to stand still does not turn. Holonomic: the world velocity rotated into the body frame, ω = θ̇.
    """
    theta = poses[..., 2]
    vx, vy = velocity[..., 0], velocity[..., 1]
    c, s = np.cos(theta), np.sin(theta)
    forward = vx * c + vy * s
    if params.model == "holonomic":
        return np.stack([forward, -vx * s + vy * c, velocity[..., 2]], axis=-1)
    error = wrap(np.arctan2(vy, vx) - theta)
    if params.allow_reverse:
        error = np.where(np.abs(error) > math.pi / 2, wrap(error + math.pi), error)
    else:
        forward = np.maximum(forward, 0.0)
    moving = np.hypot(vx, vy) > 1e-9
    omega = np.where(moving, params.heading_gain * error, 0.0)
    return np.stack([forward, np.zeros_like(forward), omega], axis=-1)


def cap_norm(v: Array, limit: float) -> Array:
    """Planar vectors ``v`` ``(..., 2)`` scaled down, keeping their direction, to a length of at most
    ``limit`` (a new array)."""
    size = np.hypot(v[..., 0], v[..., 1])
    capped: Array = v * np.minimum(1.0, limit / np.maximum(size, 1e-300))[..., None]
    return capped


def limit_speed(command: Array, params: RobotParams) -> Array:
    """Body commands ``(..., 3)`` with the linear velocity capped at ``max_speed`` (keeping its direction)
    and ``|ω|`` at ``max_turn_rate`` (a new array)."""
    out = np.array(command, dtype=np.float64, copy=True)
    out[..., :2] = cap_norm(out[..., :2], params.max_speed)
    out[..., 2] = np.clip(out[..., 2], -params.max_turn_rate, params.max_turn_rate)
    return out


def limit_commands(command: Array, previous: Array, params: RobotParams, dt: float) -> Array:
    """Body commands ``(..., n, 3)`` after speed and acceleration limits over a step ``dt`` (s).

    The linear velocity ``(v_forward, v_lateral)`` is limited in magnitude to ``max_speed`` keeping its
    direction, and ``|ω|`` to ``max_turn_rate``; then the change from ``previous`` (the body velocity now)
    is limited to ``max_acceleration · dt`` (linear, as a vector) and ``max_angular_acceleration · dt``.
    """
    out = limit_speed(command, params)
    change = cap_norm(out[..., :2] - previous[..., :2], params.max_acceleration * dt)
    out[..., :2] = previous[..., :2] + change
    dw = params.max_angular_acceleration * dt
    out[..., 2] = np.clip(out[..., 2], previous[..., 2] - dw, previous[..., 2] + dw)
    return out


def integrate(poses: Array, body: Array, dt: float) -> Array:
    """Poses ``(..., n, 3)`` after moving with constant body velocity ``(..., n, 3)`` for ``dt`` (s).

    Exact for a constant body twist ``(v_forward, v_lateral, ω)`` (a circular arc; a straight line when
    ω = 0), so it serves both models. Yaws are wrapped to [-π, π).
    """
    theta = poses[..., 2]
    vf, vl, omega = body[..., 0], body[..., 1], body[..., 2]
    # The chord of the arc is dt·sinc(Δ/2)·(vf, vl) rotated by θ + Δ/2: exact, well conditioned as Δ -> 0.
    half = 0.5 * omega * dt
    scale = dt * np.sinc(half / math.pi)
    mid = theta + half
    c, s = np.cos(mid), np.sin(mid)
    return np.stack([poses[..., 0] + scale * (vf * c - vl * s),
                     poses[..., 1] + scale * (vf * s + vl * c),
                     wrap(theta + 2.0 * half)], axis=-1)
