"""clusterspace: cluster space control for teams of mobile robots.

The few names a user needs::

    import clusterspace as cs
    tri = cs.cluster("triangle")
    C = tri.forward(R)          # robot poses (..., 9) -> cluster state (..., 9)
    res = cs.simulate(cs.load_mission("escort"))
    res.metrics["tracking_rmse_x"]

The names are imported on first use: ``import clusterspace`` (and ``clusterspace --help``) stays quick,
numba and the kernels load when something needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from clusterspace._version import __version__
from clusterspace.errors import (
    ClusterspaceError,
    InverseKinematicsError,
    MissionError,
    SingularConfigurationError,
)

if TYPE_CHECKING:
    from clusterspace.angles import parse_angle, wrap
    from clusterspace.clusters import ClusterDefinition, cluster
    from clusterspace.control.controller import ClusterController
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


#: Where each public name lives (imported on first access).
_LAZY = {
    "parse_angle": "clusterspace.angles", "wrap": "clusterspace.angles",
    "ClusterDefinition": "clusterspace.clusters", "cluster": "clusterspace.clusters",
    "ClusterController": "clusterspace.control.controller", "load_mission": "clusterspace.io.missions",
    "Mission": "clusterspace.missions", "SimResult": "clusterspace.result",
    "episode_metrics": "clusterspace.sim", "run_episodes": "clusterspace.sim", "simulate": "clusterspace.sim",
    "BatchResult": "clusterspace.sim.batch", "simulate_batch": "clusterspace.sim.batch",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'clusterspace' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
