"""ROS 2: run missions live against robots on Zenoh (``rmw_zenoh``) or DDS (rclpy), or a simulated fleet.

* :mod:`.wire` — rmw_zenoh's wire format as pure functions (key expressions, liveliness tokens,
  attachments, CDR messages via ``rosbags``);
* :mod:`.middleware` — the node interface the bridge and the fleet use, and :func:`~.middleware.open_node`,
  which picks the middleware (``--transport zenoh|dds``);
* :mod:`.node` — a small ROS 2 node over one Zenoh session (``zenoh``, no ROS installation needed);
* :mod:`.dds` — a ROS 2 node on real rclpy (``dds``; the ``dds`` extra, imported only when chosen);
* :mod:`.config` — ``bridge.yaml``: topics per robot, target, e-stop, monitoring, watchdog, transport;
* :mod:`.bridge` — the live control loop (``clusterspace bridge``);
* :mod:`.fleet` — simulated robots and target as ROS 2 nodes (``clusterspace fleet``);
* :mod:`.commands` — the command-line entry points (``clusterspace bridge``, ``fleet``, ``router``).

Zenoh needs ``eclipse-zenoh`` and ``rosbags`` (installed with clusterspace); DDS also needs rclpy
(``pip install 'clusterspace[dds]'``). See ``docs/ros2.md``.
"""

from __future__ import annotations

__all__: list[str] = []
