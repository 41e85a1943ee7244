"""A ROS 2 node on DDS through real rclpy: the ``dds`` implementation of
:class:`~clusterspace.ros2.middleware.RosNode` (``--transport dds``).

:class:`DdsNode` owns one rclpy context (its own DDS participant on ``Transport.domain_id``), one rclpy
node and a single-threaded executor spinning on a background thread, where subscription callbacks run.
Messages cross rclpy as CDR bytes: publishers are handed the bytes of our
:class:`~clusterspace.ros2.wire.Codec` (``Publisher.publish(bytes)``) and subscriptions are ``raw=True``,
so decoding, validation and the counting of malformed messages are the ones the Zenoh node uses
(:class:`~clusterspace.ros2.middleware.Receiver`). rclpy's message classes are imported only for their
type support. ``benchmarks/bench_ros2_codec.py`` measures why: raw bytes are cheaper in both directions
(docs/ros2.md has the figures).

rclpy comes from the ``dds`` extra (``pip install 'clusterspace[dds]'``: Jazzy's wheels with Fast DDS)
or from a sourced ROS 2 installation; it is imported when the first :class:`DdsNode` is made, never by
``import clusterspace``. rclpy's own signal handlers are not installed (the commands handle SIGINT and
SIGTERM, and send zero commands), nor its log files (``--disable-external-lib-logs``). Discovery follows
the usual ROS 2 environment: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (``LOCALHOST``, ``SUBNET``, ``OFF``),
``ROS_STATIC_PEERS``, and ``RMW_IMPLEMENTATION`` to choose another installed DDS.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import logging
import os
import threading
import types
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from clusterspace.errors import ClusterspaceError
from clusterspace.ros2.middleware import DEFAULT_QOS, Callback, RosNode
from clusterspace.ros2.wire import Attachment, Codec, QoS, fully_qualified, split_typename

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

    from clusterspace.ros2.transport import Transport

__all__ = ["DdsNode", "DdsUnavailableError", "message_class", "qos_profile", "quiet_rosidl", "rclpy_module"]

log = logging.getLogger("clusterspace.ros2")

#: What the one-line error says when rclpy is missing.
INSTALL_HINT = ("install ROS 2's rclpy with pip install 'clusterspace[dds]' (the Jazzy wheels), or source "
                "a ROS 2 installation (docs/ros2.md, 'Robots on DDS')")
#: The environment variable ros-wheels-bootstrapper sets once it has put the ROS libraries on
#: LD_LIBRARY_PATH and re-executed Python.
BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
#: The message of lark 0.12's import-time warnings (filtered by :func:`quiet_rosidl` and in pytest).
LARK_WARNING = r"module 'sre_(parse|constants)' is deprecated"
#: How long the executor waits per spin, s: the most a close waits for the callback thread.
SPIN_TIMEOUT = 0.05


class DdsUnavailableError(ClusterspaceError):
    """rclpy cannot be imported or cannot start: the message says how to install it."""


@contextlib.contextmanager
def quiet_rosidl() -> Iterator[None]:
    """A ``with`` block in which lark 0.12's ``DeprecationWarning: module 'sre_parse' is deprecated`` (and
    its twin for ``sre_constants``) is ignored, and nothing else: rosidl's type-support import pulls in
    lark the first time a message type is used, and the warning would reach users who run with
    ``-W error`` or ``-X dev``."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", LARK_WARNING, DeprecationWarning)
        yield


def _first_line(exc: BaseException) -> str:
    """The first line of ``exc``'s message (its type's name when it has none)."""
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


@functools.cache
def rclpy_module() -> types.ModuleType:
    """rclpy with its submodules, imported once; raises :class:`DdsUnavailableError` (one line)."""
    try:
        with quiet_rosidl():
            import rclpy
            import rclpy.executors
            import rclpy.node
            import rclpy.qos
            import rclpy.signals
            with contextlib.suppress(ImportError):  # what every type support imports first, lark with it
                importlib.import_module("rosidl_generator_py")
    except ImportError as exc:
        first = _first_line(exc)
        if os.environ.get(BOOTSTRAP_GUARD) and "cannot open shared object" in first:
            raise DdsUnavailableError(
                f"--transport dds: cannot load rclpy ({first}): {BOOTSTRAP_GUARD} is set in the environment "
                "but the ROS libraries are not on LD_LIBRARY_PATH; unset it and run again") from None
        raise DdsUnavailableError(f"--transport dds needs rclpy ({first}): {INSTALL_HINT}") from None
    return rclpy


def message_class(typename: str) -> Any:
    """rclpy's message class of ``typename`` (``"nav_msgs/msg/Odometry"`` -> ``nav_msgs.msg.Odometry``);
    raises :class:`DdsUnavailableError` when its package is not installed."""
    package, kind, name = split_typename(typename)
    try:
        with quiet_rosidl():
            return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise DdsUnavailableError(f"--transport dds: the ROS 2 message type {typename} is not installed (pip "
                                  f"install ros-jazzy-{package.replace('_', '-')}, or source a ROS 2 "
                                  "installation that has it)") from None


def qos_profile(qos: QoS) -> QoSProfile:
    """rclpy's QoS profile of a :class:`~clusterspace.ros2.wire.QoS`: the two share rmw's numbering
    (reliability 1 reliable / 2 best effort, durability 1 transient local / 2 volatile, history 1 keep
    last / 2 keep all); deadline, lifespan and liveliness stay rmw's defaults."""
    q = rclpy_module().qos
    profile: QoSProfile = q.QoSProfile(reliability=q.ReliabilityPolicy(qos.reliability),
                                       durability=q.DurabilityPolicy(qos.durability),
                                       history=q.HistoryPolicy(qos.history), depth=qos.depth)
    return profile


class DdsPublisher:
    """A ROS 2 publisher on DDS: ``publish(message)`` hands rclpy the message's CDR bytes."""

    def __init__(self, publisher: Any, codec: Codec, topic: str, typename: str) -> None:
        self._publisher, self._codec = publisher, codec
        self.topic, self.typename = topic, typename

    def publish(self, message: object) -> None:
        self._publisher.publish(self._codec.serialize(message, self.typename))


class DdsNode(RosNode):
    """One ROS 2 node on its own rclpy context (DDS participant). Use as a context manager.

    ``errors`` counts rejected messages as :class:`~clusterspace.ros2.middleware.Receiver` does (over DDS
    the reasons are ``payload`` and ``rejected``: the middleware orders and deduplicates samples
    itself). Callbacks get an :class:`~clusterspace.ros2.wire.Attachment` with the publication sequence
    number and source timestamp rclpy reports, and an empty GID (rclpy does not report it).
    """

    def __init__(self, name: str, transport: Transport, namespace: str = "/") -> None:
        fully_qualified("x", namespace)  # the same names as the Zenoh node accepts
        r = rclpy_module()
        # DDS carries no type hashes: the Jazzy definitions serve every distro.
        super().__init__(name, transport, namespace, Codec())
        self._stop = threading.Event()
        self.context = r.Context()
        try:
            r.init(args=["--ros-args", "--disable-external-lib-logs"], context=self.context,
                   domain_id=transport.domain_id, signal_handler_options=r.signals.SignalHandlerOptions.NO)
        except Exception as exc:  # rclpy raises RCLError (no middleware, a bad RMW_IMPLEMENTATION, ...)
            raise DdsUnavailableError(f"--transport dds: rclpy cannot start ({_first_line(exc)}); "
                                      f"{INSTALL_HINT}") from None
        try:
            with quiet_rosidl():
                self.node = r.node.Node(name, namespace=namespace, context=self.context, enable_rosout=False,
                                        start_parameter_services=False, use_global_arguments=False)
            self._executor = r.executors.SingleThreadedExecutor(context=self.context)
            self._executor.add_node(self.node)
        except BaseException:
            self.context.try_shutdown()
            raise
        self._thread = threading.Thread(target=self._spin, name=f"rclpy {name}", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            except Exception as exc:  # the context went away under us: stop receiving (poses go stale)
                if not self._stop.is_set():
                    log.error("%s: rclpy executor stopped: %s: %s", self.name, type(exc).__name__, exc)
                return

    def _close(self) -> None:
        """Stop the executor thread, destroy the node and shut the context down (the participant leaves
        the graph)."""
        self._stop.set()
        self._thread.join()
        try:
            self._executor.shutdown()
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()

    def publisher(self, topic: str, typename: str, qos: QoS = DEFAULT_QOS) -> DdsPublisher:
        name = fully_qualified(topic, self.namespace)
        with quiet_rosidl():
            publisher = self.node.create_publisher(message_class(typename), name, qos_profile(qos))
        return DdsPublisher(publisher, self.codec, name, typename)

    def subscribe(self, topic: str, typename: str, callback: Callback, qos: QoS = DEFAULT_QOS) -> str:
        """Call ``callback(message, attachment)`` for every valid message on ``topic`` (on the executor
        thread); returns the fully qualified topic name."""
        name = fully_qualified(topic, self.namespace)
        receiver = self._receiver

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            attachment = Attachment(int(info.get("publication_sequence_number") or 0),
                                    int(info.get("source_timestamp") or 0), b"")
            receiver.deliver(name, typename, data, attachment, callback)

        with quiet_rosidl():
            self.node.create_subscription(message_class(typename), name, on_message, qos_profile(qos),
                                          raw=True)
        return name

    def link_problem(self, topic: str) -> str | None:
        """``"no publisher ... discovered"`` when DDS discovery has found no publisher of ``topic``."""
        name = fully_qualified(topic, self.namespace)
        try:
            if self.node.count_publishers(name):
                return None
        except Exception:  # the context is shutting down: nothing to say
            return None
        return (f"no publisher of {name} has been discovered on DDS domain {self.transport.domain_id} "
                "(is the robot's driver running, on this ROS_DOMAIN_ID and discovery range?)")
