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
from clusterspace.clusters import ClusterDefinition, cluster
from clusterspace.control.controller import ClusterController
from clusterspace.errors import (
    ClusterspaceError,
    InverseKinematicsError,
    MissionError,
    SingularConfigurationError,
)
from clusterspace.io.missions import load_mission
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.sim import episode_metrics, run_episodes, simulate
from clusterspace.sim.batch import BatchResult, simulate_batch

__all__ = [
    "BatchResult",
    "ClusterController",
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
