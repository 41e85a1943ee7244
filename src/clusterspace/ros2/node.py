"""A small ROS 2 node over one Zenoh session, speaking rmw_zenoh's wire format (:mod:`.wire`): the
``zenoh`` implementation of :class:`~clusterspace.ros2.middleware.RosNode`.

:class:`Node` opens the session, announces itself with liveliness tokens (so ``ros2 node list`` and
``ros2 topic list`` on an ``rmw_zenoh`` system see it), and makes publishers (CDR payload, attachment
with sequence number, timestamp and GID) and subscriptions (attachment and CDR decoded; malformed,
duplicated or out-of-order messages are counted and logged, never raised into Zenoh's threads). A
publisher's sequence number is tracked from the messages that were taken (decoded and accepted by the
subscriber), so a garbage message carrying a publisher's GID and a sequence number far ahead does not
make its genuine messages "out of order"; and after :data:`RESYNC` out-of-order messages in a row from
one publisher, the tracking follows it again (it restarted, or a forged message was taken). It is a
context manager: leaving the ``with`` block closes every entity and the session (an open Zenoh session
keeps the interpreter from exiting).
"""

from __future__ import annotations

import contextlib
import json
import threading
import time

import zenoh

from clusterspace.ros2.middleware import DEFAULT_QOS, Callback, RosNode
from clusterspace.ros2.transport import Transport, load_zenoh_file
from clusterspace.ros2.wire import (
    Attachment,
    Codec,
    EntityKind,
    QoS,
    WireError,
    decode_attachment,
    encode_attachment,
    entity_gid,
    fully_qualified,
    liveliness_keyexpr,
    node_liveliness_keyexpr,
    topic_keyexpr,
)

__all__ = ["RESYNC", "Callback", "Node", "Publisher", "Sequences"]

#: Out-of-order messages in a row from one publisher after which its sequence is followed again.
RESYNC = 5


class Sequences:
    """The sequence numbers of the publishers on one subscription (by GID), from the messages taken.

    :meth:`late` is asked before a message is delivered, :meth:`taken` told after it was taken (decoded
    and accepted), so that nothing a message that is dropped carries — a garbage payload with a
    publisher's GID and a sequence number far ahead — holds back that publisher's later messages. After
    :data:`RESYNC` late messages in a row from one publisher, the next is let through: it restarted, or a
    forged message was taken. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: dict[bytes, int] = {}
        self._behind: dict[bytes, int] = {}

    def late(self, gid: bytes, sequence: int) -> int | None:
        """The sequence number taken last from ``gid`` when ``sequence`` is not after it (drop the
        message), else None (deliver it)."""
        with self._lock:
            previous = self._last.get(gid)
            if previous is None or sequence > previous:
                return None
            self._behind[gid] = self._behind.get(gid, 0) + 1
            return previous if self._behind[gid] < RESYNC else None

    def taken(self, gid: bytes, sequence: int) -> None:
        """A message of ``gid`` numbered ``sequence`` was taken: the publisher's sequence moves on to it."""
        with self._lock:
            self._last[gid], self._behind[gid] = sequence, 0


class Publisher:
    """A ROS 2 publisher: ``publish(message)`` puts its CDR bytes with rmw_zenoh's attachment."""

    def __init__(self, node: Node, publisher: zenoh.Publisher, topic: str, typename: str, gid: bytes) -> None:
        self._node, self._publisher = node, publisher
        self.topic, self.typename, self.gid = topic, typename, gid
        self.sequence_number = 0
        self._lock = threading.Lock()

    def publish(self, message: object) -> None:
        payload = self._node.codec.serialize(message, self.typename)
        with self._lock:
            self.sequence_number += 1
            attachment = encode_attachment(Attachment(self.sequence_number, time.time_ns(), self.gid))
            self._publisher.put(payload, attachment=attachment)


class Node(RosNode):
    """One ROS 2 node on its own Zenoh session. Use as a context manager.

    ``errors`` counts rejected messages by ``"<topic>: <reason>"`` (see
    :class:`~clusterspace.ros2.middleware.Receiver`; Zenoh adds the reasons ``attachment`` and ``out of
    order``).
    """

    def __init__(self, name: str, transport: Transport, namespace: str = "/") -> None:
        super().__init__(name, transport, namespace, Codec(transport.humble))
        self._entities: list[zenoh.Publisher | zenoh.Subscriber[None] | zenoh.LivelinessToken] = []
        self._next_id = 1
        try:
            self.session = zenoh.open(session_config(transport))
        except zenoh.ZError as exc:   # e.g. an address that does not resolve, a port that is taken
            detail = " ".join(str(exc).split())[:200]
            raise WireError(f"cannot open the Zenoh session (connect {', '.join(transport.connect)}, listen "
                            f"{', '.join(transport.listen)}"
                            + (f", {transport.config_file}" if transport.config_file else "")
                            + f"): {detail}") from None
        try:
            self.zid = str(self.session.zid())
            self.node_id = 0
            token = node_liveliness_keyexpr(transport.domain_id, self.zid, self.node_id, namespace, name)
            self._entities.append(self.session.liveliness().declare_token(token))
        except BaseException:
            self.session.close()  # type: ignore[no-untyped-call]
            raise

    def _close(self) -> None:
        """Undeclare every entity (its liveliness token disappears from the graph) and close the session."""
        try:
            for entity in reversed(self._entities):
                with contextlib.suppress(zenoh.ZError):  # already undeclared, or the session is closed
                    entity.undeclare()  # type: ignore[no-untyped-call]
        finally:
            self.session.close()  # type: ignore[no-untyped-call]

    def _declare(self, entity: zenoh.Publisher | zenoh.Subscriber[None], token: str) -> None:
        """Keep ``entity`` and its liveliness token ``token`` (undeclaring ``entity`` if the token fails)."""
        try:
            live = self.session.liveliness().declare_token(token)
        except BaseException:
            entity.undeclare()  # type: ignore[no-untyped-call]
            raise
        self._entities += [entity, live]

    def _entity(self, kind: EntityKind, topic: str, typename: str, qos: QoS) -> tuple[str, str, str]:
        """Fully qualified topic, its key expression and a new liveliness token for an entity."""
        name = fully_qualified(topic, self.namespace)
        t = self.transport
        key = topic_keyexpr(t.domain_id, name, typename, t.humble)
        entity_id = self._next_id
        self._next_id += 1
        token = liveliness_keyexpr(t.domain_id, self.zid, self.node_id, entity_id, kind, self.namespace,
                                   self.name, name, typename, qos, t.humble)
        return name, key, token

    def publisher(self, topic: str, typename: str, qos: QoS = DEFAULT_QOS) -> Publisher:
        name, key, token = self._entity("MP", topic, typename, qos)
        publisher = self.session.declare_publisher(key)
        self._declare(publisher, token)
        return Publisher(self, publisher, name, typename, entity_gid(token))

    def subscribe(self, topic: str, typename: str, callback: Callback, qos: QoS = DEFAULT_QOS) -> str:
        """Call ``callback(message, attachment)`` for every valid message on ``topic``; returns the fully
        qualified topic name. The callback runs on a Zenoh thread; a :class:`WireError` (or any other
        exception) it raises counts the message as ``rejected``."""
        name, key, token = self._entity("MS", topic, typename, qos)
        sequences = Sequences()

        def handler(sample: zenoh.Sample) -> None:
            attachment = None
            try:
                if sample.attachment is not None:
                    attachment = decode_attachment(sample.attachment.to_bytes())
            except WireError as exc:
                self._receiver.count(name, "attachment", exc)
                return
            if attachment is not None:
                previous = sequences.late(attachment.gid, attachment.sequence_number)
                if previous is not None:
                    self._receiver.count(name, "out of order",
                                         f"sequence {attachment.sequence_number} after {previous}")
                    return
            if self._receiver.deliver(name, typename, sample.payload.to_bytes(), attachment, callback) \
                    and attachment is not None:
                sequences.taken(attachment.gid, attachment.sequence_number)

        self._declare(self.session.declare_subscriber(key, handler), token)
        return name

    def link_problem(self, topic: str) -> str | None:
        """``"nothing is connected ..."`` when the session reaches no Zenoh router or peer, else None."""
        info = self.session.info
        if list(info.routers_zid()) or list(info.peers_zid()):
            return None
        t = self.transport
        where = (f"the configuration {t.config_file}" if t.config_file is not None
                 else ", ".join(t.connect) or "no endpoint")
        return (f"nothing is connected: this {t.mode} reaches no Zenoh router or peer (it tried {where}; is "
                "a router running, e.g. `clusterspace router` or `ros2 run rmw_zenoh_cpp rmw_zenohd`?)")


def session_config(transport: Transport) -> zenoh.Config:
    """The Zenoh configuration of a session with ``transport``'s settings."""
    if transport.config_file is not None:
        return load_zenoh_file(transport.config_file)
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(transport.mode))
    config.insert_json5("connect/endpoints", json.dumps(list(transport.connect)))
    listen = list(transport.listen) if transport.mode == "peer" else []
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config
