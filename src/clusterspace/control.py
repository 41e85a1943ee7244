"""Cluster-space PID (paper Fig. 2) and saturation that preserves the formation.

The controller works on cluster-space vectors ``(..., 3n)``. Gains are given per variable group —
*position* (xc, yc), *orientation* (θc and, for holonomic robots, the relative yaws φi) and *shape* —
and expanded to one gain per cluster variable by :func:`gain_vector`.

The PID is velocity-level, like the paper's: it outputs a commanded cluster velocity

    Ċ_cmd = Ċ_d + Kp e + Ki ∫e dt + Kd ė_f,    e = C_d - C (angles wrapped),

where Ċ_d is the desired cluster velocity (feed-forward) and ė_f the error derivative through a first-order
low-pass filter. The integrator is clamped (anti-windup) and frozen while the command is saturated (and,
in the controller, while a robot is inside an avoidance field).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap

__all__ = [
    "ControlParams",
    "Gains",
    "PIDState",
    "formation_scale",
    "gain_vector",
    "pid_step",
]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class Gains:
    """PID gains of one variable group (units per the group's variables, per second)."""

    kp: float            # 1/s
    ki: float = 0.0      # 1/s²
    kd: float = 0.0      # dimensionless

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"gain {name} must be a non-negative number, got {value!r}")


@dataclasses.dataclass(frozen=True)
class ControlParams:
    """Controller settings: gains per group, anti-windup, filters and singularity handling."""

    position: Gains = Gains(kp=0.8, ki=0.05, kd=0.0)
    orientation: Gains = Gains(kp=0.6, ki=0.02, kd=0.0)
    shape: Gains = Gains(kp=0.6, ki=0.02, kd=0.0)
    integral_limit: float = 0.05         # |Ki ∫e| at most this (units of the variable per second)
    derivative_filter: float = 0.5       # s: time constant of the derivative's low-pass filter
    condition_threshold: float = 200.0   # κ_F(J) above which commands are scaled down
    target_process_noise: float = 1e-6   # m²/s³: white-acceleration density of the target filter
    estimator_time_constant: float = 1.0  # s: robot pose observer (0: measurements + latency compensation)

    def __post_init__(self) -> None:
        for name in ("integral_limit", "derivative_filter", "condition_threshold", "target_process_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.estimator_time_constant) and self.estimator_time_constant >= 0):
            raise ValueError(f"estimator_time_constant must be a non-negative number of seconds, "
                             f"got {self.estimator_time_constant!r}")


def gain_vector(params: ControlParams, variables: tuple[str, ...], shape_variables: tuple[str, ...],
                n_robots: int, regulate_headings: bool) -> tuple[Array, Array, Array]:
    """``(kp, ki, kd)`` each ``(3n,)``: the group gains spread over the cluster variables.

    Variables 0-1 are the position, 2 the orientation, 3 .. 3+n the relative yaws φi (regulated with the
    orientation gains only when ``regulate_headings``; zero otherwise), the rest the shape.
    """
    size = len(variables)
    kp, ki, kd = np.zeros(size), np.zeros(size), np.zeros(size)
    for k, name in enumerate(variables):
        if k < 2:
            g = params.position
        elif k == 2:
            g = params.orientation
        elif k < 3 + n_robots:
            if not regulate_headings:
                continue
            g = params.orientation
        elif name in shape_variables:
            g = params.shape
        else:  # pragma: no cover - every definition lists its shape variables
            continue
        kp[k], ki[k], kd[k] = g.kp, g.ki, g.kd
    return kp, ki, kd


@dataclasses.dataclass
class PIDState:
    """The PID's memory, per episode ``(B, 3n)``: integral, previous error, filtered derivative."""

    integral: Array
    previous_error: Array
    derivative: Array
    started: NDArray[np.bool_]

    @classmethod
    def zeros(cls, batch: int, size: int) -> PIDState:
        return cls(np.zeros((batch, size)), np.zeros((batch, size)), np.zeros((batch, size)),
                   np.zeros(batch, dtype=bool))


def pid_step(state: PIDState, error: Array, desired_velocity: Array, gains: tuple[Array, Array, Array],
             angular: NDArray[np.bool_], dt: float, params: ControlParams, active: NDArray[np.bool_],
             frozen: NDArray[np.bool_]) -> Array:
    """One PID step; updates ``state`` in place where ``active`` ``(B,)`` and returns Ċ_cmd ``(B, 3n)``.

    ``error`` is ``C_d - C`` (angular entries already wrapped); ``frozen`` ``(B,)`` stops the integrator
    (the previous command was saturated). Inactive episodes keep their state and get a zero command.
    """
    kp, ki, kd = gains
    diff = error - state.previous_error
    diff = np.where(angular, wrap(diff), diff)
    raw_rate = np.where(state.started[:, None], diff / dt, 0.0)
    alpha = dt / (params.derivative_filter + dt)
    derivative = state.derivative + alpha * (raw_rate - state.derivative)
    integrate = (active & ~frozen)[:, None]
    integral = state.integral + np.where(integrate, error * dt, 0.0)
    # Anti-windup: clamp the integral term's contribution to ±integral_limit.
    limit = np.where(ki > 0, params.integral_limit / np.where(ki > 0, ki, 1.0), 0.0)
    integral = np.clip(integral, -limit, limit)
    command = desired_velocity + kp * error + ki * integral + kd * derivative
    keep = active[:, None]
    state.integral = np.where(keep, integral, state.integral)
    state.derivative = np.where(keep, derivative, state.derivative)
    state.previous_error = np.where(keep, error, state.previous_error)
    state.started = active.copy()  # a paused episode restarts its derivative from zero (no kick)
    result: Array = np.where(keep, command, 0.0)
    return result


def formation_scale(cluster_velocity: Array, extra: Array, max_speed: float) -> Array:
    """The largest ``s`` in [0, 1] per episode with ``|s·u_i + a_i| <= max_speed`` for every robot.

    ``cluster_velocity`` ``(B, n, 2)`` are the robots' inverse-Jacobian velocities u_i, ``extra``
    ``(B, n, 2)`` velocities added unscaled (avoidance, already at most ``max_speed``). Scaling every
    robot's cluster velocity by one ``s`` keeps the commanded cluster motion's direction: the formation
    is preserved rather than distorted by clipping robots one by one. Returns ``(B,)``.
    """
    u, a = cluster_velocity, extra
    uu = np.sum(u * u, axis=-1)
    ua = np.sum(u * a, axis=-1)
    slack = max_speed**2 - np.sum(a * a, axis=-1)
    disc = np.maximum(ua * ua + uu * np.maximum(slack, 0.0), 0.0)
    s = np.where(uu > 1e-18, (-ua + np.sqrt(disc)) / np.maximum(uu, 1e-18), 1.0)
    result: Array = np.clip(np.min(s, axis=-1), 0.0, 1.0)
    return result
