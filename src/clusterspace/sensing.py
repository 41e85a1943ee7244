"""The tracker (the paper's UWB system and radio link) and the target-tracking filter.

The tracker measures the pose of every tracked body — the robots, the target, moving obstacles — at a
fixed rate, with Gaussian position and heading noise, a latency, and optional dropouts. The controller
sees only these measurements; metrics use the truth.

Randomness is explicit and per episode: each episode draws its noise from its own
``numpy.random.Generator`` in fixed blocks of ticks, so an episode's measurements do not depend on
which other episodes run beside it in a batch.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.robots import RobotParams, integrate, limit_commands

__all__ = ["MeasurementNoise", "PoseFilter", "TargetFilter", "TrackerParams", "TruthHistory"]

Array = NDArray[np.float64]

#: Ticks of noise drawn at once per episode (fixed, so that draws never depend on the batch).
NOISE_BLOCK = 256


@dataclasses.dataclass(frozen=True)
class TrackerParams:
    """The tracker and radio link."""

    rate: float = 10.0               # Hz: measurements per second; the control loop runs at this rate
    position_noise: float = 0.05     # m, 1σ per axis
    heading_noise: float = 0.02      # rad, 1σ
    latency: float = 0.1             # s, from the instant measured to the controller receiving it
    dropout: float = 0.0             # probability that one body's measurement is lost at a tick
    stale_timeout: float = 0.5       # s: older measurements make the controller stop the robots

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate must be a positive number of Hz, got {self.rate!r}")
        for name in ("position_noise", "heading_noise", "latency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout must be a probability in [0, 1), got {self.dropout!r}")
        if not (math.isfinite(self.stale_timeout) and self.stale_timeout > 0):
            raise ValueError(f"stale_timeout must be a positive number of seconds, "
                             f"got {self.stale_timeout!r}")

    @property
    def period(self) -> float:
        """Control and measurement period (s)."""
        return 1.0 / self.rate


class TruthHistory:
    """A ring buffer of true poses at the physics rate, read back with a latency by interpolation.

    ``poses`` are ``(B, m, 3)``: B episodes, m tracked bodies. :meth:`delayed` returns the poses
    ``latency`` seconds before the newest sample, linearly interpolated between physics samples (yaw along
    the shorter arc); before the first sample it returns the first (bodies are at rest before t = 0).
    """

    def __init__(self, initial: Array, dt: float, latency: float) -> None:
        self.dt = dt
        lag = latency / dt
        self._whole = math.floor(lag + 1e-9)
        self._frac = max(lag - self._whole, 0.0)
        size = self._whole + 2
        self._buffer = np.repeat(np.asarray(initial, dtype=np.float64)[None], size, axis=0)
        self._newest = 0

    def push(self, poses: Array) -> None:
        """Record the poses of the newest physics step."""
        self._newest = (self._newest + 1) % self._buffer.shape[0]
        self._buffer[self._newest] = poses

    def delayed(self) -> Array:
        """Poses ``(B, m, 3)`` one latency before the newest sample."""
        size = self._buffer.shape[0]
        a = self._buffer[(self._newest - self._whole) % size]
        if self._frac == 0.0:
            same: Array = a.copy()
            return same
        b = self._buffer[(self._newest - self._whole - 1) % size]
        out: Array = a + self._frac * (b - a)
        out[..., 2] = wrap(a[..., 2] + self._frac * wrap(b[..., 2] - a[..., 2]))
        return out


class MeasurementNoise:
    """Per-episode noise and dropout draws for the tracker, served one tick at a time.

    ``generators`` holds one ``numpy.random.Generator`` per episode; ``bodies`` is m. Each episode draws
    ``(NOISE_BLOCK, m, 3)`` standard normals and then ``(NOISE_BLOCK, m)`` uniforms per block.
    """

    def __init__(self, generators: Sequence[np.random.Generator], bodies: int,
                 params: TrackerParams) -> None:
        self._generators = list(generators)
        self._bodies = bodies
        self._params = params
        self._scale = np.array([params.position_noise, params.position_noise, params.heading_noise])
        self._tick = NOISE_BLOCK

    def _refill(self) -> None:
        normals, uniforms = [], []
        for g in self._generators:
            normals.append(g.standard_normal((NOISE_BLOCK, self._bodies, 3)))
            uniforms.append(g.random((NOISE_BLOCK, self._bodies)))
        self._normals = np.stack(normals, axis=1) * self._scale  # (block, B, m, 3)
        self._lost = np.stack(uniforms, axis=1) < self._params.dropout  # (block, B, m)
        self._tick = 0

    def next(self) -> tuple[Array, NDArray[np.bool_]]:
        """Noise ``(B, m, 3)`` and the dropout mask ``(B, m)`` (True: measurement lost) of one tick."""
        if self._tick == NOISE_BLOCK:
            self._refill()
        k = self._tick
        self._tick += 1
        return self._normals[k], self._lost[k]


class TargetFilter:
    """Constant-velocity Kalman filter of a tracked body's position and velocity (batch ``B``), with
    manoeuvre detection.

    State ``(x, y, vx, vy)`` per episode. ``process_noise`` is the white-acceleration spectral density
    (m²/s³) and is kept small, so that a target at constant velocity is estimated smoothly; a target that
    starts, stops or turns is caught by a manoeuvre detector: an exponentially weighted mean of the
    normalised innovations (time constant ``window``, s) per axis. When it exceeds ``threshold`` the
    velocity variance is raised by ``(manoeuvre_speed)²`` so that the filter re-learns the velocity within a
    few measurements. ``measurement_noise`` is the position σ (m). :meth:`estimate` extrapolates past the
    last measurement time (the controller passes the tracker latency, so the estimate is for *now*).
    """

    def __init__(self, batch: int, process_noise: float, measurement_noise: float, *,
                 window: float = 0.5, threshold: float = 1.0, manoeuvre_speed: float = 0.2) -> None:
        self.q = process_noise
        self.r = max(measurement_noise, 1e-4) ** 2
        self.window = window
        self.threshold = threshold
        self.boost = manoeuvre_speed**2
        self.x = np.zeros((batch, 4))
        self.P = np.zeros((batch, 4, 4))
        self.bias = np.zeros((batch, 2))
        self.initialised = np.zeros(batch, dtype=bool)
        self._dt = 0.0
        self._model: tuple[float, Array, Array] | None = None

    def _transition(self, dt: float) -> tuple[Array, Array]:
        """The constant-velocity transition ``F`` and process noise ``Q`` for a step of ``dt`` (built
        once per step length: the control loop always predicts by its period)."""
        if self._model is None or self._model[0] != dt:
            F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)
            Q1 = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * self.q
            Q = np.zeros((4, 4))
            Q[np.ix_([0, 2], [0, 2])] = Q1
            Q[np.ix_([1, 3], [1, 3])] = Q1
            self._model = (dt, F, Q)
        return self._model[1], self._model[2]

    def predict(self, dt: float) -> None:
        """Propagate the state and covariance by ``dt`` seconds."""
        self._dt = dt
        F, Q = self._transition(dt)
        self.x = self.x @ F.T
        self.P = F @ self.P @ F.T + Q

    def update(self, z: Array, valid: NDArray[np.bool_]) -> None:
        """Fuse position measurements ``z`` ``(B, 2)`` where ``valid`` ``(B,)``."""
        new = valid & ~self.initialised
        if new.any():
            self.x[new] = np.concatenate([z[new], np.zeros((int(new.sum()), 2))], axis=1)
            self.P[new] = np.diag([self.r, self.r, self.boost, self.boost])
            self.initialised |= new
        fuse = valid & ~new
        if not fuse.any():
            return
        P = self.P[fuse]
        innovation = z[fuse] - self.x[fuse, :2]
        S = P[:, :2, :2] + self.r * np.eye(2)
        # Manoeuvre detection on the normalised innovation of each axis.
        beta = min(1.0, self._dt / self.window) if self._dt > 0 else 1.0
        normalised = innovation / np.sqrt(np.stack([S[:, 0, 0], S[:, 1, 1]], axis=-1))
        bias = (1 - beta) * self.bias[fuse] + beta * normalised
        manoeuvre = np.abs(bias) > self.threshold                          # (b, 2)
        if manoeuvre.any():
            P[:, 2, 2] += np.where(manoeuvre[:, 0], self.boost, 0.0)
            P[:, 3, 3] += np.where(manoeuvre[:, 1], self.boost, 0.0)
            bias = np.where(manoeuvre, 0.0, bias)
            S = P[:, :2, :2] + self.r * np.eye(2)
        self.bias[fuse] = bias
        K = P[:, :, :2] @ np.linalg.inv(S)                                 # (b, 4, 2)
        self.x[fuse] += np.einsum("bij,bj->bi", K, innovation)
        self.P[fuse] = P - K @ P[:, :2, :]

    def estimate(self, ahead: float) -> tuple[Array, Array]:
        """Position ``(B, 2)`` extrapolated ``ahead`` seconds, and velocity ``(B, 2)``."""
        return self.x[:, :2] + ahead * self.x[:, 2:], self.x[:, 2:].copy()

    def moving(self, sigmas: float = 2.0) -> NDArray[np.bool_]:
        """``(B,)``: the estimated speed exceeds ``sigmas`` standard deviations of its uncertainty."""
        speed = np.hypot(self.x[:, 2], self.x[:, 3])
        spread = np.sqrt(np.maximum(self.P[:, 2, 2] + self.P[:, 3, 3], 0.0) / 2)
        result: NDArray[np.bool_] = self.initialised & (speed > sigmas * spread)
        return result


class PoseFilter:
    """A fixed-gain observer of the robots' poses that predicts with the commands it sent.

    Between measurements the estimate moves as the robots were told to (with their speed and acceleration
    limits); each measurement corrects it by a fraction ``1 - exp(-dt/τ)`` of the innovation. The
    innovation compares a measurement with the estimate of ``latency`` ago (rounded to whole ticks), so a
    late measurement does not pull the estimate back in time. With ``τ = 0`` the estimate is the latest
    measurement plus the motion commanded since it was taken (pure latency compensation); with no latency
    either, it is the latest measurement. Poses are ``(B, n, 3)``; commands are body velocities
    ``(B, n, 3)``.
    """

    def __init__(self, batch: int, n: int, robots: RobotParams, dt: float, latency: float,
                 time_constant: float) -> None:
        self.robots = robots
        self.dt = dt
        self.gain = 1.0 if time_constant <= 0 else 1.0 - math.exp(-dt / time_constant)
        self.lag = round(latency / dt)
        self.estimate = np.zeros((batch, n, 3))
        self.velocity = np.zeros((batch, n, 3))
        self.history = np.zeros((self.lag + 1, batch, n, 3))
        self.newest = 0
        self.initialised = np.zeros((batch, n), dtype=bool)

    def predict(self, command: Array) -> None:
        """Advance the estimate over one tick in which the robots were sent ``command``."""
        self.velocity = limit_commands(command, self.velocity, self.robots, self.dt)
        self.estimate = integrate(self.estimate, self.velocity, self.dt)
        self.newest = (self.newest + 1) % self.history.shape[0]
        self.history[self.newest] = self.estimate

    def correct(self, measured: Array, fresh: NDArray[np.bool_]) -> Array:
        """Fuse measurements ``(B, n, 3)`` where ``fresh`` ``(B, n)``; return the estimate now."""
        new = fresh & ~self.initialised
        if new.any():
            self.estimate[new] = measured[new]
            self.history[:, new] = measured[new]
            self.initialised |= new
        update = fresh & ~new
        if update.any():
            past = self.history[(self.newest - self.lag) % self.history.shape[0]]
            innovation = np.where(update[..., None], measured - past, 0.0)
            innovation[..., 2] = wrap(innovation[..., 2])
            self.estimate = self.estimate + self.gain * innovation
            self.estimate[..., 2] = wrap(self.estimate[..., 2])
            # Shift the stored past by the same correction, so later innovations stay consistent.
            self.history += self.gain * innovation
            self.history[..., 2] = wrap(self.history[..., 2])
        return self.estimate
