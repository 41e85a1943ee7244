"""The node interface that the bridge and the fleet use, and the choice of middleware behind it.

Two implementations speak ROS 2: :class:`clusterspace.ros2.node.Node` (rmw_zenoh's protocol over a Zenoh
session, no ROS installation) and :class:`clusterspace.ros2.dds.DdsNode` (real rclpy on a DDS middleware,
Fast DDS by default; the ``dds`` extra). :func:`clusterspace.ros2.nodes.open_node` picks one from
``Transport.middleware`` (:mod:`clusterspace.ros2.transport`; ``transport:`` in bridge.yaml, ``--transport``
on the command line) and imports rclpy only for ``dds``.

Both move CDR bytes and decode them with the same :class:`~clusterspace.ros2.wire.Codec`, so a message is
built, checked and counted the same way whichever middleware carries it (:class:`Receiver`).
"""

from __future__ import annotations

import abc
import collections
import logging
import threading
from collections.abc import Callable
from types import TracebackType
from typing import Protocol, Self

from clusterspace.clock import Throttle
from clusterspace.ros2.transport import Transport
from clusterspace.ros2.wire import Attachment, Codec, QoS, WireError

__all__ = ["DEFAULT_QOS", "SENSOR_QOS", "Callback", "Receiver", "Rejected", "RosNode", "RosPublisher"]

log = logging.getLogger("clusterspace.ros2")


#: ``callback(message, attachment)``: a decoded message and, where the middleware reports them, its
#: sequence number and source timestamp (see :class:`~clusterspace.ros2.wire.Attachment`).
Callback = Callable[[object, "Attachment | None"], None]


class Rejected(WireError):
    """A message that decodes but that a subscriber will not take (the callback raises it): ``reason``
    counts it (``"implausible"``, ``"outside the workspace"``, ...); the text says why."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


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


class Receiver:
    """Decodes what a subscription receives and counts what it rejects, for either middleware.

    ``errors`` counts rejected messages by ``"<topic>: <reason>"`` (reasons: ``attachment``, ``payload``,
    ``out of order``, ``rejected``, and those of :class:`Rejected`); each kind is logged at WARNING on the
    ``clusterspace.ros2`` logger once, then at most every 10 s with the count since (:class:`Throttle`).
    """

    def __init__(self, node: str, codec: Codec) -> None:
        self.node, self.codec = node, codec
        self.errors: collections.Counter[str] = collections.Counter()
        self._lock = threading.Lock()
        self._throttle = Throttle(log)

    def deliver(self, topic: str, typename: str, payload: bytes, attachment: Attachment | None,
                callback: Callback) -> bool:
        """Decode ``payload`` and call ``callback``; returns whether the message was taken (it decoded and
        the callback did not reject it). Never raises (it runs on a middleware thread)."""
        try:
            message = self.codec.deserialize(payload, typename)
        except WireError as exc:
            self.count(topic, "payload", exc)
            return False
        try:
            callback(message, attachment)
        except Rejected as exc:
            self.count(topic, exc.reason, exc)
            return False
        except Exception as exc:  # never let a bad message kill the middleware's callback thread
            self.count(topic, "rejected", exc)
            return False
        return True

    def count(self, topic: str, reason: str, detail: object) -> None:
        key = f"{topic}: {reason}"
        with self._lock:
            self.errors[key] += 1
            count = self.errors[key]
        self._throttle.warn(key, f"{self.node}: {key} message #{count} dropped: {detail}")

    def summary(self) -> str:
        """``"none"`` or ``"<topic>: <reason> N, ..."``."""
        with self._lock:
            items = sorted(self.errors.items())
        return ", ".join(f"{k} {v}" for k, v in items) or "none"


class RosNode(abc.ABC):
    """A ROS 2 node with publishers and subscriptions of CDR messages, on either middleware. Use as a
    context manager: leaving the ``with`` block closes every entity and the middleware's session.

    Both middlewares' nodes share their name, namespace, transport and codec, and the :class:`Receiver`
    that counts what they reject (``errors``)."""

    def __init__(self, name: str, transport: Transport, namespace: str, codec: Codec) -> None:
        self.name, self.namespace, self.transport, self.codec = name, namespace, transport, codec
        self._receiver = Receiver(name, codec)
        self.errors = self._receiver.errors
        self._closed = False

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    @abc.abstractmethod
    def publisher(self, topic: str, typename: str, qos: QoS = DEFAULT_QOS) -> RosPublisher:
        """A publisher of ``typename`` messages (``"geometry_msgs/msg/Twist"``) on ``topic``."""

    @abc.abstractmethod
    def subscribe(self, topic: str, typename: str, callback: Callback, qos: QoS = DEFAULT_QOS) -> str:
        """Call ``callback(message, attachment)`` for every valid message on ``topic`` (on a middleware
        thread); returns the fully qualified topic. Malformed messages, and those the callback raises on,
        are counted."""

    @abc.abstractmethod
    def link_problem(self, topic: str) -> str | None:
        """Why ``topic`` may be receiving nothing, when the middleware can tell (nothing is connected, no
        publisher is discovered), else None."""

    def close(self) -> None:
        """Close every entity and the session, once (:meth:`_close`)."""
        if not self._closed:
            self._closed = True
            self._close()

    @abc.abstractmethod
    def _close(self) -> None: ...

    def error_summary(self) -> str:
        """``"none"`` or ``"<topic>: <reason> N, ..."``."""
        return self._receiver.summary()

