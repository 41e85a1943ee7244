"""Cluster-space PID (paper Fig. 2) and the saturation that preserves the formation (kernels).

The PID is velocity-level, like the paper's: it outputs a commanded cluster velocity

    Ċ_cmd = Ċ_d + Kp e + Ki ∫e dt + Kd ė_f,    e = C_d - C (angles wrapped),

where Ċ_d is the desired cluster velocity (feed-forward) and ė_f the error derivative through a first-order
low-pass filter. The integrator is clamped (anti-windup) and frozen while the command is saturated (and,
in the controller, while a robot is inside an avoidance field). Gains are given per variable group —
*position* (xc, yc), *orientation* (θc and, for holonomic robots, the relative yaws φi) and *shape* —
and spread over the cluster variables by :func:`pid_model`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.control.params import ControlParams
from clusterspace.scalars import clip, hypot, maximum, minimum

__all__ = ["PIDModel", "formation_scale", "pid", "pid_model", "pid_restart"]

Array = NDArray[np.float64]


class PIDModel(NamedTuple):
    """Per-variable gains ``(3n,)`` and the PID's constants."""

    kp: Array
    ki: Array
    kd: Array
    integral_limit: Array      # (3n,) bound on |∫e| (the integral term's bound over ki)
    angular: NDArray[np.bool_]
    alpha: float               # weight of a new derivative sample in the low-pass filter


def pid_model(params: ControlParams, variables: tuple[str, ...], shape_variables: tuple[str, ...],
              n_robots: int, regulate_headings: bool, dt: float, angular: NDArray[np.bool_]) -> PIDModel:
    """The group gains spread over the cluster variables: 0-1 position, 2 orientation, 3 .. 3+n the
    relative yaws φi (the orientation gains, only when ``regulate_headings``; zero otherwise), the shape
    variables the shape gains."""
    size = len(variables)
    kp, ki, kd = np.zeros(size), np.zeros(size), np.zeros(size)
    for k, name in enumerate(variables):
        if k < 2:
            g = params.position
        elif k == 2 or (k < 3 + n_robots and regulate_headings):
            g = params.orientation
        elif k >= 3 + n_robots and name in shape_variables:
            g = params.shape
        else:
            continue
        kp[k], ki[k], kd[k] = g.kp, g.ki, g.kd
    limit = np.where(ki > 0, params.integral_limit / np.where(ki > 0, ki, 1.0), 0.0)
    return PIDModel(kp, ki, kd, limit, np.ascontiguousarray(angular), dt / (params.derivative_filter + dt))


@kernel(inline=True)
def pid(model: PIDModel, error: Array, feed_forward: Array, integral: Array, previous: Array,
        derivative: Array, started: bool, active: bool, integrate: bool, dt: float, command: Array) -> None:
    """One PID step into ``command (3n,)``; the state (``integral``, ``previous`` error, filtered
    ``derivative``, each ``(3n,)``) is updated only when ``active`` (an inactive step commands zero). The
    derivative of the first step after an inactive one (``started`` False) is zero: no derivative kick;
    ``integrate`` False freezes the integrator."""
    for j in range(error.shape[0]):
        diff = error[j] - previous[j]
        if model.angular[j]:
            diff = wrap(diff)
        raw_rate = diff / dt if started else 0.0
        new_derivative = derivative[j] + model.alpha * (raw_rate - derivative[j])
        new_integral = integral[j] + (error[j] * dt if integrate else 0.0)
        new_integral = clip(new_integral, -model.integral_limit[j], model.integral_limit[j])
        value = (feed_forward[j] + model.kp[j] * error[j] + model.ki[j] * new_integral
                 + model.kd[j] * new_derivative)
        if active:
            integral[j] = new_integral
            derivative[j] = new_derivative
            previous[j] = error[j]
            command[j] = value
        else:
            command[j] = 0.0


@kernel()
def pid_restart(integral: Array, previous: Array, derivative: Array) -> None:
    """Forget every variable's integral, previous error and filtered derivative (each ``(3n,)``)."""
    for j in range(integral.shape[0]):
        integral[j], previous[j], derivative[j] = 0.0, 0.0, 0.0


@kernel()
def formation_scale(rdot: Array, max_speed: float, max_turn_rate: float, holonomic: bool) -> float:
    """The largest ``s`` in [0, 1] with ``|s·u_i| <= max_speed`` for every robot i.

    ``rdot (3n,)`` holds the robots' inverse-Jacobian velocities u_i. Scaling every robot's cluster
    velocity by one ``s`` keeps the commanded cluster motion's direction: the formation is preserved rather
    than distorted by clipping robots one by one. The avoidance pushes are added after the scale, robot by
    robot (:func:`clusterspace.control.step.saturate`): a robot pushed at full speed must not stop the
    whole formation. For holonomic robots ``s`` also keeps every yaw rate within ``max_turn_rate``.
    """
    fastest, spin = 0.0, 0.0
    for i in range(rdot.shape[0] // 3):
        fastest = maximum(fastest, hypot(rdot[3 * i], rdot[3 * i + 1]))
        spin = maximum(spin, abs(rdot[3 * i + 2]))
    scale = minimum(1.0, max_speed / fastest) if fastest > 0.0 else 1.0
    if holonomic and spin > 0.0:
        scale = minimum(scale, max_turn_rate / spin)
    return scale
