"""The controller's estimators: a Kalman filter per tracked body (target, obstacles) and the robots'
pose observer. Kernels on one episode's arrays (:mod:`clusterspace._jit`).

**Target filter.** Constant-velocity Kalman filter of a body's position and velocity, state
``x = (x, y, vx, vy)``, covariance ``P (4, 4)``. The white-acceleration density ``q`` is kept small, so
that a target at constant velocity is estimated smoothly; a target that starts, stops or turns is
caught by a manoeuvre detector: an exponentially weighted mean of the normalised innovations
(``bias (2,)``, weight ``beta`` per update) per axis. When it exceeds ``threshold`` the velocity variance
is raised by ``boost`` = (manoeuvre speed)², so that the filter re-learns the velocity within a few
measurements. The controller extrapolates the estimate by the tracker latency, so that it is for *now*.

**Pose observer.** A fixed-gain observer of the robots' poses that predicts with the commands it sent:
between measurements the estimate moves as the robots were told to (with their speed and acceleration
limits); each measurement corrects it by a fraction ``gain = 1 - exp(-dt/τ)`` of the innovation. The
innovation compares a measurement with the estimate of ``lag`` ticks ago (the latency rounded to whole
ticks), so a late measurement does not pull the estimate back in time. With ``τ = 0`` the estimate is
the latest measurement plus the motion commanded since it was taken (pure latency compensation); with
no latency either, it is the latest measurement.

**Outliers and re-acquisition.** Both estimators gate what they fuse (:func:`plausible`): a measurement
farther from its estimate than the body could have moved since its last accepted measurement — at twice
its top speed (robots ``max_speed``, for the observer also over its time constant, which it lags by; the
target and obstacles ``control.gate_speed``), plus :data:`GATE_SIGMAS` σ of tracker noise — is dropped
as lost. A body whose measurements have all been dropped for longer than the stale timeout is
re-acquired from its next one, and an estimate that is not finite restarts from the next measurement:
one absurd measurement never holds an estimate, and through it the controller, for good. The observer
also re-acquires a robot from a measurement that follows dropped or lost ones and is plausible only over
that gap (farther from the estimate than one tick allows): correcting a fraction of it would leave the
estimate where the outliers put it, and the next measurements outliers again.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from clusterspace._jit import kernel
from clusterspace.angles import wrap
from clusterspace.robots import Limits, integrate, limit_commands
from clusterspace.scalars import copy2, hypot, maximum

__all__ = ["FUSE", "REJECT", "RESTART", "ObserverModel", "TargetModel", "filter_gate", "observe",
           "observer_model", "plausible", "target_model", "target_moving", "target_predict", "target_update"]

#: Standard deviations of tracker noise (per axis) that a measurement may stray beyond the motion a gate
#: allows: a Gaussian error beyond 6 σ√2 in distance happens once in ~10⁸ measurements.
GATE_SIGMAS = 6.0
#: What :func:`filter_gate` says of a measurement.
FUSE, REJECT, RESTART = 0, 1, 2

Array = NDArray[np.float64]


@kernel()
def plausible(dx: float, dy: float, speed: float, elapsed: float, sigma: float) -> bool:
    """Whether a body no faster than ``speed`` (m/s), measured with noise ``sigma`` (m per axis), can be
    ``(dx, dy)`` (m) from where it was ``elapsed`` s before: ``|d| ≤ speed·elapsed + GATE_SIGMAS·√2·σ``
    (plus a millimetre). Not for NaN or an infinite displacement."""
    reach = speed * elapsed + GATE_SIGMAS * math.sqrt(2.0) * sigma + 1e-3
    return abs(dx) <= reach and abs(dy) <= reach and dx * dx + dy * dy <= reach * reach  # no overflow


class TargetModel(NamedTuple):
    """The target filter's constants (:func:`target_model`)."""

    q: float               # m²/s³: white-acceleration spectral density
    r: float               # m²: measurement variance
    boost: float           # m²/s²: velocity variance added on a manoeuvre
    threshold: float       # manoeuvre threshold of the normalised innovation's mean
    beta: float            # weight of one update in that mean
    motion_sigmas: float   # a body moves when its speed exceeds this many σ of its estimate
    gate_speed: float = math.inf   # m/s: the fastest the body moves (inf: no outlier gate)
    stale: float = math.inf        # s: a body unseen this long is re-acquired from its next measurement


def target_model(process_noise: float, measurement_noise: float, window: float, threshold: float,
                 manoeuvre_speed: float, motion_sigmas: float, dt: float, *, gate_speed: float = math.inf,
                 stale: float = math.inf) -> TargetModel:
    """The filter of a body measured every ``dt`` s with position noise σ ``measurement_noise`` (m); the
    manoeuvre detector's mean has time constant ``window`` (s); ``gate_speed`` (m/s) and ``stale`` (s)
    as in :func:`filter_gate`."""
    return TargetModel(process_noise, max(measurement_noise, 1e-4) ** 2, manoeuvre_speed**2, threshold,
                       min(1.0, dt / window), motion_sigmas, gate_speed, stale)


@kernel()
def filter_gate(x: Array, P: Array, initialised: bool, z0: float, z1: float, age: float, dt: float,
                model: TargetModel) -> int:
    """What to do with the finite measurement ``(z0, z1)`` of a body whose filter (already predicted to
    now) holds ``x``, ``P``, last updated ``age`` s before the previous tick: :data:`FUSE` it (also to start
    the filter); :data:`REJECT` it as an outlier, farther from the prediction than twice ``gate_speed``
    over ``age + dt`` allows (:func:`plausible`); or :data:`RESTART` the filter from it, when its state is
    not finite or an outlier comes once the body is stale (it moved; the estimate did not follow)."""
    if not initialised:
        return FUSE
    for i in range(4):
        if not math.isfinite(x[i]):
            return RESTART
        for j in range(4):
            if not math.isfinite(P[i, j]):
                return RESTART
    if plausible(z0 - x[0], z1 - x[1], 2.0 * model.gate_speed, age + dt, math.sqrt(model.r)):
        return FUSE
    return RESTART if age > model.stale else REJECT


@kernel()
def target_predict(x: Array, P: Array, dt: float, q: float) -> None:
    """Propagate ``x (4,)`` and ``P (4, 4)`` by ``dt`` s (P ← F P Fᵀ + Q)."""
    x[0] = x[0] + dt * x[2]
    x[1] = x[1] + dt * x[3]
    for c in range(4):  # F P (rows 2 and 3 are unchanged), then (F P) Fᵀ (columns 2 and 3 are)
        P[0, c] = P[0, c] + dt * P[2, c]
        P[1, c] = P[1, c] + dt * P[3, c]
    for r in range(4):
        P[r, 0] = P[r, 0] + dt * P[r, 2]
        P[r, 1] = P[r, 1] + dt * P[r, 3]
    q00 = dt**3 / 3 * q
    q02 = dt**2 / 2 * q
    q22 = dt * q
    P[0, 0] += q00
    P[1, 1] += q00
    P[0, 2] += q02
    P[2, 0] += q02
    P[1, 3] += q02
    P[3, 1] += q02
    P[2, 2] += q22
    P[3, 3] += q22


@kernel()
def target_update(x: Array, P: Array, bias: Array, initialised: bool, z0: float, z1: float,
                  model: TargetModel) -> bool:
    """Fuse a position measurement ``(z0, z1)`` (m); the first one starts the filter at rest. Returns
    whether the filter is initialised (always True)."""
    r, boost = model.r, model.boost
    if not initialised:
        x[0], x[1], x[2], x[3] = z0, z1, 0.0, 0.0
        for i in range(4):
            for j in range(4):
                P[i, j] = 0.0
        P[0, 0], P[1, 1], P[2, 2], P[3, 3] = r, r, boost, boost
        return True
    i0, i1 = z0 - x[0], z1 - x[1]
    beta = model.beta
    b0 = (1 - beta) * bias[0] + beta * (i0 / math.sqrt(P[0, 0] + r))
    b1 = (1 - beta) * bias[1] + beta * (i1 / math.sqrt(P[1, 1] + r))
    if abs(b0) > model.threshold:
        P[2, 2] += boost
        b0 = 0.0
    if abs(b1) > model.threshold:
        P[3, 3] += boost
        b1 = 0.0
    bias[0], bias[1] = b0, b1
    s00, s01, s10, s11 = P[0, 0] + r, P[0, 1], P[1, 0], P[1, 1] + r
    det = s00 * s11 - s01 * s10
    a00, a01, a10, a11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    p00, p01, p02, p03 = P[0, 0], P[0, 1], P[0, 2], P[0, 3]
    p10, p11, p12, p13 = P[1, 0], P[1, 1], P[1, 2], P[1, 3]
    for row in range(4):
        k0 = P[row, 0] * a00 + P[row, 1] * a10
        k1 = P[row, 0] * a01 + P[row, 1] * a11
        x[row] += k0 * i0 + k1 * i1
        P[row, 0] = P[row, 0] - (k0 * p00 + k1 * p10)
        P[row, 1] = P[row, 1] - (k0 * p01 + k1 * p11)
        P[row, 2] = P[row, 2] - (k0 * p02 + k1 * p12)
        P[row, 3] = P[row, 3] - (k0 * p03 + k1 * p13)
    return True


@kernel()
def target_moving(x: Array, P: Array, initialised: bool, sigmas: float) -> bool:
    """Whether the estimated speed exceeds ``sigmas`` standard deviations of its uncertainty."""
    spread = math.sqrt(maximum(P[2, 2] + P[3, 3], 0.0) / 2)
    return initialised and hypot(x[2], x[3]) > sigmas * spread


class ObserverModel(NamedTuple):
    """The pose observer's constants (:func:`observer_model`)."""

    gain: float                # fraction of an innovation applied
    lag: int                   # ticks: the latency rounded to whole ticks
    gate_speed: float = math.inf   # m/s: twice the robots' top speed (inf: no outlier gate)
    settle: float = 0.0        # s: the time constant, over which the estimate may lag a robot
    sigma: float = 0.0         # m: the tracker's position noise
    stale: float = math.inf    # s: a robot unseen this long is re-acquired from its next measurement


def observer_model(time_constant: float, dt: float, latency: float, *, max_speed: float = math.inf,
                   noise: float = 0.0, stale: float = math.inf) -> ObserverModel:
    """The observer with correction time constant ``time_constant`` (s; 0: measurements replace the
    estimate) at a control period ``dt`` and tracker ``latency`` (s), of robots no faster than
    ``max_speed`` (m/s) measured with position noise ``noise`` (m), re-acquired after ``stale`` s."""
    return ObserverModel(1.0 if time_constant <= 0 else 1.0 - math.exp(-dt / time_constant),
                         round(latency / dt), 2.0 * max_speed, time_constant, noise, stale)


@kernel(inline=True)
def observe(estimate: Array, velocity: Array, history: Array, initialised: NDArray[np.bool_], newest: int,
            measured: Array, sent: Array, fresh: NDArray[np.bool_], update: NDArray[np.bool_], limits: Limits,
            model: ObserverModel, dt: float, age: Array) -> int:
    """One tick of the observer of n robots: predict ``estimate (n, 3)`` with the commands ``sent (n, 3)``
    at the last tick (``velocity (n, 3)``: the velocities it predicts), then fuse the measurements
    ``measured (n, 3)`` (NaN: lost) of the robots last measured ``age (n,)`` s before the previous tick.
    ``history (lag + 1, n, 3)`` is the ring of past estimates, newest at ``newest``; a robot's first
    measurement initialises it, and so does one that follows only outliers for longer than
    ``model.stale``, or an estimate that is not finite. Writes ``fresh (n,)`` (measured and taken this
    tick) and ``update (n,)`` (taken and corrected; fresh but not updated: initialised) and returns the new
    ``newest``."""
    n = estimate.shape[0]
    limit_commands(sent, velocity, limits, dt)
    integrate(estimate, velocity, dt)
    size = len(history)   # the ring's length (an int: shape entries are untyped)
    newest = (newest + 1) % size
    copy2(history[newest], estimate)
    past = (newest - model.lag) % size
    any_update = False
    for i in range(n):
        fresh[i] = (math.isfinite(measured[i, 0]) and math.isfinite(measured[i, 1])
                    and math.isfinite(measured[i, 2]))
        known = initialised[i] and (math.isfinite(estimate[i, 0]) and math.isfinite(estimate[i, 1])
                                    and math.isfinite(estimate[i, 2]))
        if fresh[i] and known:
            dx, dy = measured[i, 0] - history[past, i, 0], measured[i, 1] - history[past, i, 1]
            if not plausible(dx, dy, model.gate_speed, age[i] + dt + model.settle, model.sigma):
                if age[i] > model.stale:
                    known = False   # outliers for longer than the stale timeout: it moved; re-acquire it
                else:
                    fresh[i] = False   # an outlier: as if lost
            elif age[i] > 0.0 and not plausible(dx, dy, model.gate_speed, dt + model.settle, model.sigma):
                # Plausible only over the time it was unseen: the estimate is where outliers put it, or the
                # robot moved; either way a fraction of the innovation would leave it there (and the next
                # measurements outliers again): re-acquire it from this one.
                known = False
        initialised[i] = initialised[i] and known
        update[i] = fresh[i] and initialised[i]
        any_update = any_update or update[i]
        if fresh[i] and not initialised[i]:
            for c in range(3):
                estimate[i, c] = measured[i, c]
                for h in range(size):
                    history[h, i, c] = measured[i, c]
            initialised[i] = True
    if any_update:
        gain = model.gain
        for i in range(n):
            i0 = measured[i, 0] - history[past, i, 0] if update[i] else 0.0
            i1 = measured[i, 1] - history[past, i, 1] if update[i] else 0.0
            i2 = wrap(measured[i, 2] - history[past, i, 2] if update[i] else 0.0)
            estimate[i, 0] = estimate[i, 0] + gain * i0
            estimate[i, 1] = estimate[i, 1] + gain * i1
            estimate[i, 2] = wrap(estimate[i, 2] + gain * i2)
            # Shift the stored past by the same correction, so later innovations stay consistent.
            for h in range(size):
                history[h, i, 0] += gain * i0
                history[h, i, 1] += gain * i1
                history[h, i, 2] = wrap(history[h, i, 2] + gain * i2)
    return newest
