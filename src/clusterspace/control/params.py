"""The controller's settings: PID gains per variable group, and the settings of its filters and of its
singularity handling (the ``control:`` section of a mission file)."""

from __future__ import annotations

import dataclasses

from clusterspace.parameters import MAX_GAIN, MAX_SPEED, MAX_TIME, MIN_POSITIVE, number, validate

__all__ = ["ControlParams", "Gains"]


@dataclasses.dataclass(frozen=True)
class Gains:
    """PID gains of one variable group (units per the group's variables, per second)."""

    kp: float = number(dataclasses.MISSING, "1/s", "proportional gain", sign="non-negative", high=MAX_GAIN)
    ki: float = number(0.0, "1/s²", "integral gain", sign="non-negative", high=MAX_GAIN)
    kd: float = number(0.0, "", "derivative gain", sign="non-negative", high=MAX_GAIN)

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class ControlParams:
    """Controller settings: gains per group, anti-windup, filters and singularity handling."""

    position: Gains = dataclasses.field(default=Gains(kp=0.8, ki=0.05, kd=0.0),
                                        metadata={"doc": "gains of xc, yc"})
    orientation: Gains = dataclasses.field(default=Gains(kp=0.6, ki=0.02, kd=0.0),
                                           metadata={"doc": "gains of θc (and, holonomic, the φi)"})
    shape: Gains = dataclasses.field(default=Gains(kp=0.6, ki=0.02, kd=0.0),
                                     metadata={"doc": "gains of the shape variables"})
    integral_limit: float = number(0.05, "", "bound on the magnitude of each variable's integral term "
                                   "Ki ∫e dt (in the variable's unit per second)", sign="positive",
                                   high=1000.0, why="1000 m/s or rad/s is more than any robot's limit")
    derivative_filter: float = number(0.5, "s", "time constant of the low-pass filter on the error "
                                      "derivative", sign="positive", low=MIN_POSITIVE, high=MAX_TIME)
    condition_threshold: float = number(200.0, "", "when κ_F = ‖J‖_F ‖J⁻¹‖_F at the estimated configuration "
                                        "exceeds it, Ċ_cmd is multiplied by condition_threshold / κ_F "
                                        "(status `near_singular`)", sign="positive", low=1.0, high=1e12,
                                        why="κ_F is at least 1, and above 1e12 the inverse Jacobian has "
                                            "no significant digits")
    target_process_noise: float = number(1e-6, "m²/s³", "white-acceleration spectral density of the "
                                         "constant-velocity Kalman filters of the target and the obstacles",
                                         sign="positive", low=1e-12, high=1000.0,
                                         why="from a body that never accelerates to one that jumps about")
    manoeuvre_window: float = number(0.5, "s", "time constant of the filters' manoeuvre detector (the mean "
                                     "of the normalised innovations)", sign="positive", low=MIN_POSITIVE,
                                     high=MAX_TIME)
    manoeuvre_threshold: float = number(1.0, "", "a manoeuvre is detected when that mean exceeds this",
                                        sign="positive", low=MIN_POSITIVE, high=MAX_GAIN)
    manoeuvre_speed: float = number(0.2, "m/s", "on a manoeuvre the filter's velocity variance grows by the "
                                    "square of this", sign="positive", low=MIN_POSITIVE, high=MAX_SPEED)
    motion_sigmas: float = number(2.0, "", "the target counts as moving when its estimated speed exceeds "
                                  "this many standard deviations of the estimate (oriented escort)",
                                  sign="positive", low=MIN_POSITIVE, high=MAX_GAIN)
    estimator_time_constant: float = number(1.0, "s", "the robot pose observer corrects by a fraction "
                                            "1 − exp(−dt/τ) of each innovation; 0: each measurement replaces "
                                            "the estimate, moved on by the motion predicted over the latency",
                                            sign="non-negative", high=MAX_TIME)
    gate_speed: float = number(10.0, "m/s", "the fastest the target and the obstacles can move: a "
                               "measurement of one farther from its estimate than twice this speed over the "
                               "time since its last accepted measurement, plus 6 σ of tracker noise, is "
                               "dropped as an outlier (robots: twice robots.max_speed); a body whose "
                               "measurements are all dropped for tracker.stale_timeout is re-acquired from "
                               "its next one", sign="positive", low=MIN_POSITIVE, high=MAX_SPEED)

    def __post_init__(self) -> None:
        validate(self)
