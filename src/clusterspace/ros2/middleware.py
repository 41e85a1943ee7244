"""The node interface that the bridge and the fleet use, and the choice of middleware behind it.

Two implementations speak ROS 2: :class:`clusterspace.ros2.node.Node` (rmw_zenoh's protocol over a Zenoh
session, no ROS installation) and :class:`clusterspace.ros2.dds.DdsNode` (real rclpy on a DDS middleware,
Fast DDS by default; the ``dds`` extra). :func:`open_node` picks one from ``Transport.middleware``
(``transport:`` in bridge.yaml, ``--transport`` on the command line) and imports rclpy only for ``dds``.

Both move CDR bytes and decode them with the same :class:`~clusterspace.ros2.wire.Codec`, so a message is
built, checked and counted the same way whichever middleware carries it (:class:`Receiver`).
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable
from types import TracebackType
from typing import TYPE_CHECKING, Literal, Protocol

from clusterspace.ros2.wire import Attachment, Codec, QoS, WireError

if TYPE_CHECKING:
    from clusterspace.ros2.node import Transport

__all__ = ["DEFAULT_QOS", "MIDDLEWARES", "SENSOR_QOS", "Callback", "Middleware", "Receiver", "RosNode",
           "RosPublisher", "open_node"]

log = logging.getLogger("clusterspace.ros2")

Middleware = Literal["zenoh", "dds"]
#: The middlewares ``--transport`` and bridge.yaml's ``transport`` accept; the first is the default.
MIDDLEWARES: tuple[Middleware, ...] = ("zenoh", "dds")

#: ``callback(message, attachment)``: a decoded message and, where the middleware reports them, its
#: sequence number and source timestamp (see :class:`~clusterspace.ros2.wire.Attachment`).
Callback = Callable[[object, "Attachment | None"], None]

#: Reliable, volatile, keep last 10: rclcpp's and rclpy's default.
DEFAULT_QOS = QoS()
#: Best effort, volatile, keep last 5: rclpy's ``qos_profile_sensor_data``. A best-effort subscription
#: matches reliable and best-effort publishers alike (a reliable one would not match a best-effort
#: odometry publisher on DDS), and a pose is worth only its newest sample.
SENSOR_QOS = QoS(reliability=2, depth=5)


class RosPublisher(Protocol):
    """What :meth:`RosNode.publisher` returns."""

    topic: str      # fully qualified
    typename: str   # e.g. geometry_msgs/msg/Twist

    def publish(self, message: object) -> None:
        """Serialize ``message`` (built with the node's ``codec``) and send it."""


class RosNode(Protocol):
    """A ROS 2 node with publishers and subscriptions of CDR messages. Use as a context manager: leaving
    the ``with`` block closes every entity and the middleware's session."""

    name: str
    codec: Codec
    errors: collections.Counter[str]

    def publisher(self, topic: str, typename: str, qos: QoS = DEFAULT_QOS) -> RosPublisher:
        """A publisher of ``typename`` messages (``"geometry_msgs/msg/Twist"``) on ``topic``."""

    def subscribe(self, topic: str, typename: str, callback: Callback, qos: QoS = DEFAULT_QOS) -> str:
        """Call ``callback`` for every valid message on ``topic`` (on a middleware thread); returns the
        fully qualified topic. Malformed messages, and those the callback raises on, are counted."""

    def error_summary(self) -> str:
        """``"none"`` or ``"<topic>: <reason> N, ..."``."""

    def close(self) -> None:
        """Close every entity and the session (idempotent)."""

    def __enter__(self) -> RosNode: ...

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None: ...


class Receiver:
    """Decodes what a subscription receives and counts what it rejects, for either middleware.

    ``errors`` counts rejected messages by ``"<topic>: <reason>"`` (reasons: ``attachment``, ``payload``,
    ``out of order``, ``rejected``); the first three of each kind, and then every 100th, are logged at
    WARNING on the ``clusterspace.ros2`` logger.
    """

    def __init__(self, node: str, codec: Codec) -> None:
        self.node, self.codec = node, codec
        self.errors: collections.Counter[str] = collections.Counter()
        self._lock = threading.Lock()

    def deliver(self, topic: str, typename: str, payload: bytes, attachment: Attachment | None,
                callback: Callback) -> None:
        """Decode ``payload`` and call ``callback``; never raises (it runs on a middleware thread)."""
        try:
            message = self.codec.deserialize(payload, typename)
        except WireError as exc:
            self.count(topic, "payload", exc)
            return
        try:
            callback(message, attachment)
        except Exception as exc:  # never let a bad message kill the middleware's callback thread
            self.count(topic, "rejected", exc)

    def count(self, topic: str, reason: str, detail: object) -> None:
        key = f"{topic}: {reason}"
        with self._lock:
            self.errors[key] += 1
            count = self.errors[key]
        if count <= 3 or count % 100 == 0:
            log.warning("%s: %s message #%d dropped: %s", self.node, key, count, detail)

    def summary(self) -> str:
        """``"none"`` or ``"<topic>: <reason> N, ..."``."""
        with self._lock:
            items = sorted(self.errors.items())
        return ", ".join(f"{k} {v}" for k, v in items) or "none"


def open_node(name: str, transport: Transport, namespace: str = "/") -> RosNode:
    """A node on the middleware ``transport.middleware`` names: a Zenoh session (``zenoh``) or an rclpy
    node on its own context (``dds``; raises :class:`~clusterspace.ros2.dds.DdsUnavailableError`, a
    one-line user error, when rclpy cannot be imported)."""
    if transport.middleware == "dds":
        from clusterspace.ros2.dds import DdsNode

        return DdsNode(name, transport, namespace)
    from clusterspace.ros2.node import Node

    return Node(name, transport, namespace)
