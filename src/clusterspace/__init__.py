"""clusterspace: cluster space control for teams of mobile robots.

The few names a user needs::

    import clusterspace as cs
    tri = cs.cluster("triangle")
    C = tri.forward(R)          # robot poses (..., 9) -> cluster state (..., 9)
"""

from __future__ import annotations

from clusterspace.angles import parse_angle, wrap
from clusterspace.clusters import ClusterDefinition, cluster
from clusterspace.errors import ClusterspaceError, MissionError, SingularConfigurationError

__all__ = [
    "ClusterDefinition",
    "ClusterspaceError",
    "MissionError",
    "SingularConfigurationError",
    "__version__",
    "cluster",
    "parse_angle",
    "wrap",
]

__version__ = "0.1.0"
