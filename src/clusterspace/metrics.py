"""Tracking, shape and safety figures of a simulated (or logged) run."""

from __future__ import annotations

import dataclasses
import math

__all__ = ["MetricsParams"]


@dataclasses.dataclass(frozen=True)
class MetricsParams:
    """How a run is scored."""

    transient: float = 0.0              # s: left out of the tracking statistics
    settling_position: float = 0.1      # m: |centroid error| and |shape length error| tolerance
    settling_angle: float = 0.1         # rad: orientation and shape angle tolerance

    def __post_init__(self) -> None:
        if not (math.isfinite(self.transient) and self.transient >= 0):
            raise ValueError(f"transient must be a non-negative number of seconds, got {self.transient!r}")
        for name in ("settling_position", "settling_angle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
