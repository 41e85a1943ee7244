"""The result of a simulated (or replayed) run: arrays over time, and its metrics.

Shapes use T control ticks and n robots. Truth arrays come from the simulated world; ``measured_*`` are what
the controller received (NaN where a measurement was lost).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace.clusters import ClusterDefinition
from clusterspace.missions import Mission

__all__ = ["ENDINGS", "SimResult"]

#: How a run ends: it ran to its duration, it stopped on an error, or SIGINT/SIGTERM stopped it.
ENDINGS = ("completed", "failed", "interrupted")

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True, eq=False)
class SimResult:
    """One run. Use :attr:`metrics` for figures and :mod:`clusterspace.viz` for plots."""

    mission: Mission
    definition: ClusterDefinition
    t: Array                     # (T,) s
    robots: Array                # (T, 3n) true poses
    target: Array                # (T, 2) true target position (NaN without a target)
    cluster: Array               # (T, 3n) true cluster state (forward kinematics of the truth)
    desired: Array               # (T, 3n) desired cluster state
    desired_velocity: Array      # (T, 3n) desired cluster velocity (feed-forward)
    measured_robots: Array       # (T, 3n) measured poses (NaN where lost)
    measured_target: Array       # (T, 2) measured target position (NaN where lost / no target)
    obstacles: Array             # (T, k, 2) true obstacle positions
    measured_obstacles: Array    # (T, k, 2) measured obstacle positions (NaN where lost)
    target_estimate: Array       # (T, 4) filtered target (x, y, vx, vy) for now (latency compensated)
    commands: Array              # (T, n, 3) body commands (v_forward, v_lateral, ω) sent to the robots
    status: NDArray[np.int8]     # (T,) index into clusterspace.status.STATUS_NAMES
    condition: Array             # (T,) κ_F of J at the measured configuration
    stalled: NDArray[np.bool_]   # (T, n) robots held in a local minimum of the avoidance field
    reshaped: NDArray[np.bool_]  # (T,) the formation turned or scaled to pass (clusterspace.reshape)
    safety_change: Array         # (T,) m/s: how much the safety filter changed the commands (0: not at all)
    metrics: dict[str, Any]
    failure: str | None = None   # why the run stopped early, if it did
    #: "simulated", or "live" for a run on robots (a bridge's run.mcap replayed): there is no truth then,
    #: and ``robots``/``target`` hold the measured poses, so "tracking" figures are measured ones.
    origin: str = "simulated"
    ended: str = "completed"     # how it ended: one of ENDINGS

    @property
    def n_robots(self) -> int:
        return self.definition.n_robots

    @property
    def poses(self) -> Array:
        """True poses reshaped ``(T, n, 3)``."""
        return self.robots.reshape(len(self.t), self.n_robots, 3)

    def plot_paths(self, **kwargs: Any) -> Any:
        """Figure like the paper's Figs. 6-7 (delegates to :func:`clusterspace.viz.plot_paths`)."""
        from clusterspace import viz

        return viz.plot_paths(self, **kwargs)

    def plot_errors(self, **kwargs: Any) -> Any:
        """Cluster-variable errors over time (delegates to :func:`clusterspace.viz.plot_errors`)."""
        from clusterspace import viz

        return viz.plot_errors(self, **kwargs)
