"""The tracker: the paper's UWB system and radio link.

The tracker measures the pose of every tracked body — the robots, the target, the obstacles — at a fixed
rate, with Gaussian position and heading noise, a latency, and optional dropouts. The controller sees
only these measurements; metrics use the truth.

Truth is kept at the physics rate in a ring (``history (H, m, 3)``, newest at index ``newest``) and read
back one latency late by interpolation (:func:`delayed`); :func:`measure` adds the noise. Randomness is
explicit and per episode: each episode draws its noise from its own ``numpy.random.Generator`` in
blocks of :data:`NOISE_BLOCK` ticks (:func:`draw_noise`), so an episode's measurements do not depend on
which other episodes run beside it in a batch.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel, split
from clusterspace.angles import wrap
from clusterspace.parameters import MAX_RATE, MAX_TIME, MIN_POSITIVE, angle, number, validate
from clusterspace.scalars import copy2

__all__ = ["NOISE_BLOCK", "TrackerParams", "delayed", "draw_noise", "history_lag", "measure"]

Array = NDArray[np.float64]

#: Ticks of noise drawn at once per episode (fixed, so that draws never depend on the batch).
NOISE_BLOCK = 256


@dataclasses.dataclass(frozen=True)
class TrackerParams:
    """The tracker and radio link."""

    rate: float = number(10.0, "Hz", "measurements per second; the control loop runs at this rate",
                         sign="positive", low=0.1, high=MAX_RATE,
                         why="at least 0.1 Hz: a control period of more than 10 s steers nothing")
    position_noise: float = number(0.05, "m", "standard deviation of the Gaussian noise on each position "
                                   "coordinate", sign="non-negative", high=100.0,
                                   why="100 m is worse than any tracker a formation can be steered with")
    heading_noise: float = angle(0.02, "standard deviation of the Gaussian noise on each yaw",
                                 sign="non-negative", high=math.pi,
                                 why="π: a heading known to no better than half a turn")
    latency: float = number(0.1, "s", "age of a measurement when the controller receives it; the controller "
                            "compensates it (the target estimate is extrapolated, the robot pose observer "
                            "compares against its estimate of `latency` ago)", sign="non-negative", high=5.0,
                            why="a measurement 5 s old cannot steer a robot (and the simulator keeps "
                                "latency × physics_rate steps of history)")
    dropout: float = number(0.0, "", "chance that one body's measurement is lost at one tick (independently "
                            "per body and tick)", sign="non-negative", below=1.0,
                            words="a probability in [0, 1)",
                            why="a probability: at 1 nothing is ever measured")
    stale_timeout: float = number(0.5, "s", "when any robot's or the target's last measurement is older than "
                                  "this, the controller stops the robots (status `stale`)", sign="positive",
                                  low=MIN_POSITIVE, high=MAX_TIME)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def period(self) -> float:
        """Control and measurement period (s)."""
        return 1.0 / self.rate


def history_lag(latency: float, dt: float) -> tuple[int, float]:
    """The latency in physics steps of ``dt``: whole steps and the fraction of one (for :func:`delayed`)."""
    lag = latency / dt
    whole = math.floor(lag + 1e-9)
    return whole, max(lag - whole, 0.0)


@kernel()
def delayed(history: Array, newest: int, whole: int, frac: float, out: Array) -> None:
    """The poses ``out (m, 3)`` one latency (``whole`` + ``frac`` physics steps) before the newest sample of
    the ring ``history (H, m, 3)``, linearly interpolated (yaw along the shorter arc); the ring starts
    filled with the first sample (bodies are at rest before t = 0)."""
    size = history.shape[0]
    a = history[(newest - whole) % size]
    if frac == 0.0:
        copy2(out, a)
        return
    b = history[(newest - whole - 1) % size]
    for j in range(out.shape[0]):
        out[j, 0] = a[j, 0] + frac * (b[j, 0] - a[j, 0])
        out[j, 1] = a[j, 1] + frac * (b[j, 1] - a[j, 1])
        out[j, 2] = wrap(a[j, 2] + frac * wrap(b[j, 2] - a[j, 2]))


@kernel()
def measure(poses: Array, normals: Array, uniforms: Array, position_noise: float, heading_noise: float,
            dropout: float) -> None:
    """Delayed true poses ``(m, 3)`` turned into measurements in place: Gaussian noise (``normals (m, 3)``
    standard normals) scaled by the σ of position and yaw; NaN where a body's measurement is lost
    (``uniforms (m,)`` below ``dropout``)."""
    for body in range(poses.shape[0]):
        lost = uniforms[body] < dropout
        for c in range(3):
            sigma = heading_noise if c == 2 else position_noise
            poses[body, c] = math.nan if lost else poses[body, c] + normals[body, c] * sigma


def _draw(slot: int, start: int, stop: int, generators: Sequence[np.random.Generator], normals: Array,
          uniforms: Array) -> None:
    for b in range(start, stop):
        generators[b].standard_normal(out=normals[b])
        generators[b].random(out=uniforms[b])


def draw_noise(generators: Sequence[np.random.Generator], normals: Array, uniforms: Array) -> None:
    """The next block of every episode's noise: ``normals (B, NOISE_BLOCK, m, 3)`` standard normals, then
    ``uniforms (B, NOISE_BLOCK, m)`` in [0, 1), each episode from its own generator in that order (a
    generator fills ``out`` with the numbers it would return), split over threads."""
    split(_draw, len(generators), generators, normals, uniforms, minimum=8)
