"""Opening a ROS 2 node on the middleware a :class:`~clusterspace.ros2.transport.Transport` names: what the
bridge and the fleet start with. Above both middlewares (:mod:`clusterspace.ros2.node`,
:mod:`clusterspace.ros2.dds`), so that neither imports the other."""

from __future__ import annotations

from clusterspace.ros2.middleware import RosNode
from clusterspace.ros2.transport import Transport

__all__ = ["open_node"]


def open_node(name: str, transport: Transport, namespace: str = "/") -> RosNode:
    """A node on the middleware ``transport.middleware`` names: a Zenoh session (``zenoh``) or an rclpy
    node on its own context (``dds``; raises :class:`~clusterspace.ros2.dds.DdsUnavailableError`, a
    one-line user error, when rclpy cannot be imported)."""
    if transport.middleware == "dds":
        from clusterspace.ros2.dds import DdsNode

        return DdsNode(name, transport, namespace)
    from clusterspace.ros2.node import Node

    return Node(name, transport, namespace)
