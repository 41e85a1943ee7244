"""The controller's settings: PID gains per variable group, and the settings of its filters and of its
singularity handling (the ``control:`` section of a mission file)."""

from __future__ import annotations

import dataclasses

from clusterspace.parameters import number, validate

__all__ = ["ControlParams", "Gains"]


@dataclasses.dataclass(frozen=True)
class Gains:
    """PID gains of one variable group (units per the group's variables, per second)."""

    kp: float = number(dataclasses.MISSING, "1/s", "proportional gain", sign="non-negative")
    ki: float = number(0.0, "1/s²", "integral gain", sign="non-negative")
    kd: float = number(0.0, "", "derivative gain", sign="non-negative")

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
                                   "Ki ∫e dt (in the variable's unit per second)", sign="positive")
    derivative_filter: float = number(0.5, "s", "time constant of the low-pass filter on the error "
                                      "derivative", sign="positive")
    condition_threshold: float = number(200.0, "", "when κ_F = ‖J‖_F ‖J⁻¹‖_F at the estimated configuration "
                                        "exceeds it, Ċ_cmd is multiplied by condition_threshold / κ_F "
                                        "(status `near_singular`)", sign="positive")
    target_process_noise: float = number(1e-6, "m²/s³", "white-acceleration spectral density of the "
                                         "constant-velocity Kalman filters of the target and the obstacles",
                                         sign="positive")
    manoeuvre_window: float = number(0.5, "s", "time constant of the filters' manoeuvre detector (the mean "
                                     "of the normalised innovations)", sign="positive")
    manoeuvre_threshold: float = number(1.0, "", "a manoeuvre is detected when that mean exceeds this",
                                        sign="positive")
    manoeuvre_speed: float = number(0.2, "m/s", "on a manoeuvre the filter's velocity variance grows by the "
                                    "square of this", sign="positive")
    motion_sigmas: float = number(2.0, "", "the target counts as moving when its estimated speed exceeds "
                                  "this many standard deviations of the estimate (oriented escort)",
                                  sign="positive")
    estimator_time_constant: float = number(1.0, "s", "the robot pose observer corrects by a fraction "
                                            "1 − exp(−dt/τ) of each innovation; 0: each measurement replaces "
                                            "the estimate, moved on by the motion predicted over the latency",
                                            sign="non-negative")

    def __post_init__(self) -> None:
        validate(self)
