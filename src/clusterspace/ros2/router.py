"""``python -m clusterspace.ros2.router``: a Zenoh router for machines without ROS 2 (see
:func:`clusterspace.ros2.commands.router_main`)."""

from __future__ import annotations

import sys

__all__: list[str] = []

if __name__ == "__main__":  # pragma: no cover
    from clusterspace.ros2.commands import router_main

    sys.exit(router_main())
