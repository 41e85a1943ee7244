"""Robot models: differential-drive (unicycle) and holonomic, with speed and acceleration limits.

Array convention: robot poses are ``(n, 3)`` as ``(x, y, θ)`` (m, m, rad) — the robot-space vector
``(3n,)`` reshaped; body velocities are ``(n, 3)`` as ``(v_forward, v_lateral, ω)`` (m/s, m/s, rad/s)
in the robot's frame — a ROS ``geometry_msgs/Twist`` (linear.x, linear.y, angular.z). A
differential-drive robot's lateral velocity is always 0.

Default limits follow the Pioneer 3-DX (MobileRobots Inc., the paper's robots, Fig. 5): its data sheet
gives a top speed of 1.2 m/s and a rotation speed of 300 °/s; the accelerations default to 0.3 m/s² and
100 °/s², the defaults of the robot's ARIA controller. Missions usually set lower speeds (the paper's
experiments move slowly); the built-in missions use 0.5 m/s and 2 rad/s.

The kernels work on one episode's arrays in place (:mod:`clusterspace._jit`); :class:`Limits` is what
they read of :class:`RobotParams`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.parameters import MAX_GAIN, MAX_SPEED, MIN_POSITIVE, choice, flag, number, rate, validate
from clusterspace.scalars import clip, hypot, maximum, scale_to

__all__ = ["Limits", "RobotParams", "heading_loop", "integrate", "limit_commands", "limit_speed"]

Array = NDArray[np.float64]
Model = Literal["differential_drive", "holonomic"]
MODELS: tuple[Model, ...] = ("differential_drive", "holonomic")


class Limits(NamedTuple):
    """The kernels' view of :class:`RobotParams`."""

    max_speed: float
    max_turn_rate: float
    max_acceleration: float
    max_angular_acceleration: float
    heading_gain: float
    holonomic: bool
    allow_reverse: bool


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Limits and inner-loop settings of every robot in the cluster (all robots alike)."""

    model: Model = choice("differential_drive", MODELS,
                          "differential drive: unicycle, no lateral velocity, an inner heading loop per "
                          "robot, φi not regulated (paper Sec. II-C). Holonomic: the world velocity is "
                          "applied directly and φi are regulated")
    radius: float = number(0.26, "m", "radius of the circle that holds each robot's body, about its centre "
                           "(0.26 m: a Pioneer 3-DX's circumscribed radius); two robots are in contact when "
                           "their centres are 2·radius apart. Figures and the MCAP scene draw it to scale",
                           sign="positive", low=MIN_POSITIVE, high=100.0,
                           why="a body between 1 mm and 100 m across is a mobile robot")
    max_speed: float = number(1.2, "m/s", "limit on the magnitude of each robot's linear velocity (forward "
                              "and lateral together); also the cap of the avoidance velocity and the bound "
                              "of the formation-preserving scaling", sign="positive", low=MIN_POSITIVE,
                              high=MAX_SPEED)
    max_turn_rate: float = rate(math.radians(300.0), "limit on the magnitude of each robot's yaw rate ω",
                                sign="positive", low=MIN_POSITIVE)
    max_acceleration: float = number(0.3, "m/s²", "limit on the change of the linear body velocity (as a "
                                     "vector) per second", sign="positive", low=MIN_POSITIVE,
                                     high=1000.0, why="1000 m/s² is 100 g, more than any wheel can grip")
    max_angular_acceleration: float = rate(math.radians(100.0), "limit on the change of ω per second "
                                           "(read like a rate: a number is rad/s², \"100deg\" or "
                                           "\"100deg/s\" is 100 °/s²)",
                                           sign="positive", unit="rad/s²", low=MIN_POSITIVE, high=10000.0,
                                           why="10,000 rad/s² reaches the fastest turn rate in 10 ms")
    heading_gain: float = number(3.0, "1/s", "differential drive: inner heading loop ω = k (ψ − θ), ψ the "
                                 "direction of the desired velocity; unused by holonomic robots",
                                 sign="positive", low=MIN_POSITIVE, high=MAX_GAIN)
    allow_reverse: bool = flag(True, "differential drive: a robot may face ψ + π and back up when that needs "
                               "the smaller turn; with false it only drives forward")

    def __post_init__(self) -> None:
        validate(self)

    def limits(self) -> Limits:
        """What the kernels read."""
        return Limits(self.max_speed, self.max_turn_rate, self.max_acceleration,
                      self.max_angular_acceleration, self.heading_gain, self.model == "holonomic",
                      self.allow_reverse)


@kernel()
def limit_speed(v: float, lateral: float, omega: float, limits: Limits) -> tuple[float, float, float]:
    """A body command with its linear velocity capped at ``max_speed`` (keeping its direction) and
    ``|ω|`` at ``max_turn_rate``."""
    v, lateral = scale_to(v, lateral, limits.max_speed)
    return v, lateral, clip(omega, -limits.max_turn_rate, limits.max_turn_rate)


@kernel()
def limit_commands(command: Array, velocity: Array, limits: Limits, dt: float) -> None:
    """``velocity (n, 3)``, the body velocities now, moved toward ``command (n, 3)`` within the limits
    over a step ``dt`` (s), in place.

    The command is first limited by :func:`limit_speed`; then the change of the linear velocity
    ``(v_forward, v_lateral)`` is limited to ``max_acceleration · dt`` (as a vector, keeping its
    direction) and that of ω to ``max_angular_acceleration · dt``.
    """
    step = limits.max_acceleration * dt
    dw = limits.max_angular_acceleration * dt
    for i in range(command.shape[0]):
        v, lateral, omega = limit_speed(command[i, 0], command[i, 1], command[i, 2], limits)
        p0, p1, p2 = velocity[i, 0], velocity[i, 1], velocity[i, 2]
        c0, c1 = scale_to(v - p0, lateral - p1, step)
        velocity[i, 0] = p0 + c0
        velocity[i, 1] = p1 + c1
        velocity[i, 2] = clip(omega, p2 - dw, p2 + dw)


@kernel()
def integrate(poses: Array, body: Array, dt: float) -> None:
    """Poses ``(n, 3)`` moved in place with constant body velocities ``(n, 3)`` for ``dt`` (s).

    Exact for a constant body twist ``(v_forward, v_lateral, ω)`` (a circular arc; a straight line when
    ω = 0), so it serves both models: the chord of the arc is ``dt·sinc(Δ/2)·(vf, vl)`` rotated by
    ``θ + Δ/2`` with Δ = ω dt, well conditioned as Δ -> 0. Yaws are wrapped to [-π, π).
    """
    for i in range(poses.shape[0]):
        theta = poses[i, 2]
        vf, vl, omega = body[i, 0], body[i, 1], body[i, 2]
        half = 0.5 * omega * dt
        y = math.pi * (half / math.pi)  # np.sinc(half / π), as numpy computes it
        if y == 0.0:
            y = 2.220446049250313e-16
        scale = dt * (math.sin(y) / y)
        mid = theta + half
        c, s = math.cos(mid), math.sin(mid)
        poses[i, 0] = poses[i, 0] + scale * (vf * c - vl * s)
        poses[i, 1] = poses[i, 1] + scale * (vf * s + vl * c)
        poses[i, 2] = wrap(theta + 2.0 * half)


#: rad: a turn larger than this goes the way a stalled robot keeps (heading_loop's ``turn``); smaller
#: corrections go the shorter way, so that a robot facing its way does not spin round for a degree.
SWEEP = math.pi / 4


@kernel(inline=True)
def _turned(error: float, turn: float) -> float:
    """The heading error ``error`` (rad, within ±π) the way ``turn`` asks (+1 / −1; 0: the shorter way)."""
    if turn != 0.0 and abs(error) > SWEEP and error * turn < 0.0:
        return error + turn * 2.0 * math.pi
    return error


@kernel()
def heading_loop(theta: float, wx: float, wy: float, wz: float, limits: Limits,
                 turn: float = 0.0) -> tuple[float, float, float]:
    """The inner heading loop (paper Sec. II-C): a desired world velocity ``(ẋ, ẏ, θ̇)`` of a robot of
    yaw ``theta`` as a body command ``(v_forward, v_lateral, ω)``, before limits.

    Differential drive (``v_lateral = 0``, θ̇ ignored: the cluster does not regulate φi): the robot
    turns toward the desired direction ψ = atan2(ẏ, ẋ) with ``ω = k (ψ - θ)`` and drives with the
    projection ``v = ẋ cos θ + ẏ sin θ``, so it never moves across the desired direction. With
    ``allow_reverse`` it may face ψ + π instead and back up, whichever needs the smaller turn. With
    ``turn`` = ±1 a turn of more than :data:`SWEEP` goes only that way (counterclockwise / clockwise), the
    long way round if need be (a stalled robot whose shorter turn would swing the point ahead of its axle
    into what holds it: :func:`clusterspace.avoidance.stall`). A robot asked to stand still does not turn.
    Holonomic: the world velocity rotated into the body frame, ω = θ̇.
    """
    c, s = math.cos(theta), math.sin(theta)
    forward = wx * c + wy * s
    if limits.holonomic:
        return forward, -wx * s + wy * c, wz
    error = wrap(math.atan2(wy, wx) - theta)
    if limits.allow_reverse:
        flipped = _turned(wrap(error + math.pi), turn)   # facing ψ + π
        error = _turned(error, turn)
        if abs(flipped) < abs(error):
            error = flipped
    else:
        error = _turned(error, turn)
        forward = maximum(forward, 0.0)
    omega = limits.heading_gain * error if hypot(wx, wy) > 1e-9 else 0.0
    return forward, 0.0, omega
