"""clusterspace: cluster space control for teams of mobile robots.

The few names a user needs::

    import clusterspace as cs
    tri = cs.cluster("triangle")
    C = tri.forward(R)          # robot poses (..., 9) -> cluster state (..., 9)
    res = cs.simulate(cs.load_mission("escort"))
    res.metrics["tracking_rmse_x"]
"""

from __future__ import annotations

from clusterspace.angles import parse_angle, wrap
from clusterspace.batch import BatchResult, simulate_batch
from clusterspace.clusters import ClusterDefinition, cluster
from clusterspace.config import load_mission
from clusterspace.errors import (
    ClusterspaceError,
    InverseKinematicsError,
    MissionError,
    SingularConfigurationError,
)
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.sim import episode_metrics, run_episodes, simulate

__all__ = [
    "BatchResult",
    "ClusterDefinition",
    "ClusterspaceError",
    "InverseKinematicsError",
    "Mission",
    "MissionError",
    "SimResult",
    "SingularConfigurationError",
    "__version__",
    "cluster",
    "episode_metrics",
    "load_mission",
    "parse_angle",
    "run_episodes",
    "simulate",
    "simulate_batch",
    "wrap",
]

__version__ = "0.1.0"
