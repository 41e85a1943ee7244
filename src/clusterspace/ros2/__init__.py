"""ROS 2 over Zenoh: run missions live against robots that speak ``rmw_zenoh``, or against a simulated fleet.

* :mod:`.wire` — rmw_zenoh's wire format as pure functions (key expressions, liveliness tokens,
  attachments, CDR messages via ``rosbags``);
* :mod:`.node` — a small ROS 2 node over one Zenoh session;
* :mod:`.config` — ``bridge.yaml``: topics per robot, target, e-stop, monitoring, watchdog, transport;
* :mod:`.bridge` — the live control loop (``clusterspace bridge``);
* :mod:`.fleet` — simulated robots and target as ROS 2 nodes (``clusterspace fleet``);
* :mod:`.commands` — the command-line entry points (also ``python -m clusterspace.ros2.bridge`` etc.).

Needs the ``ros2`` extra (``eclipse-zenoh`` and ``rosbags``). See ``docs/ros2.md``.
"""

from __future__ import annotations

__all__: list[str] = []
