"""The ``rmw_zenoh`` wire format, as pure functions: key expressions, liveliness tokens, attachments, CDR.

``rmw_zenoh_cpp`` (the tier-1 Zenoh middleware of ROS 2) maps ROS 2 entities onto Zenoh as follows
(ros2/rmw_zenoh ``docs/design.md``, sections "Topic and Service name mapping to Zenoh key expressions",
"Graph Cache" and "Publishers"; ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``, ``qos.cpp`` and
``attachment_helpers.cpp``):

* a topic is the key expression ``<domain_id>/<fully qualified name without the leading />/<DDS type
  name>/<type hash>``, e.g. ``0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45…``; Humble
  has no type hashes and uses the constant ``TypeHashNotSupported`` (rmw_zenoh PR #388);
* every node, publisher and subscription holds a liveliness token
  ``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node name>``
  (``/<topic>/<type>/<hash>/<qos>`` appended for publishers and subscriptions), names *mangled* by
  replacing every ``/`` with ``%``; this is what ``ros2 topic list`` / ``ros2 node list`` read;
* a message is a Zenoh ``put`` of its CDR serialization (4-byte encapsulation header, then the body)
  with a 33-byte attachment: sequence number (int64 LE), source timestamp (int64 LE, ns since the UNIX
  epoch), the GID length as one byte (16) and the 16-byte publisher GID.

Nothing here does I/O; :mod:`clusterspace.ros2.node` puts these bytes on a Zenoh session.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import re
import struct
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

__all__ = ["ATTACHMENT_SIZE", "KNOWN_TYPE_HASHES", "MAX_PADDING", "POSE_TYPES", "Attachment", "Codec",
           "EntityKind", "QoS", "WireError", "dds_type_name", "decode_attachment", "encode_attachment",
           "entity_gid", "fully_qualified", "liveliness_keyexpr", "mangle", "node_liveliness_keyexpr",
           "qos_keyexpr", "split_typename", "topic_keyexpr", "type_hash"]

#: The hermetic admin space of rmw_zenoh's liveliness tokens.
ADMIN_SPACE = "@ros2_lv"
#: The type hash that rmw_zenoh on Humble puts where later distributions put the RIHS01 hash.
HUMBLE_TYPE_HASH = "TypeHashNotSupported"
#: Bytes of a publication attachment: int64 sequence, int64 timestamp, 1-byte length, 16-byte GID.
ATTACHMENT_SIZE = 8 + 8 + 1 + 16
GID_SIZE = 16
#: Trailing bytes a CDR payload may carry after its last field: alignment to 8, the widest primitive.
MAX_PADDING = 7

EntityKind = Literal["NN", "MP", "MS"]

#: The pose messages the bridge reads and the fleet writes (``pose_type`` in bridge.yaml).
POSE_TYPES: dict[str, str] = {
    "odometry": "nav_msgs/msg/Odometry",
    "pose_stamped": "geometry_msgs/msg/PoseStamped",
}

#: RIHS01 type hashes (REP-2011: sha256 of the canonical JSON type description) of the types we use, as
#: published by independent sources; ``rosbags``' ``Typestore.hash_rihs01`` reproduces each one (pinned in
#: tests/test_ros2_wire.py), so other types are hashed with it.
KNOWN_TYPE_HASHES: dict[str, str] = {
    # ros2/rmw_zenoh docs/design.md, the `chatter` key expression example.
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    # `ros2 topic info --verbose /cmd_vel` on Jazzy ("Topic type hash"), quoted in public tutorials.
    "geometry_msgs/msg/Twist": "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    # Golden-hash tests of public ROS 2 client libraries (Jazzy interface definitions).
    "nav_msgs/msg/Odometry": "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "geometry_msgs/msg/PoseStamped":
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "std_msgs/msg/Float64MultiArray":
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    "std_msgs/msg/Bool": "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
}

_NAME = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


class WireError(ValueError):
    """Bytes or names that do not follow the wire format (a malformed message, a bad topic name)."""


# -- names -------------------------------------------------------------------------------------------

def fully_qualified(name: str, namespace: str = "/") -> str:
    """The fully qualified ROS name of ``name`` (``"/robot1/odom"``): absolute names are kept, relative
    ones are put under ``namespace``. Raises :class:`WireError` for a name ROS 2 would reject."""
    if not namespace.startswith("/") or (namespace != "/" and not _NAME.match(namespace)):
        raise WireError(f"expected a namespace like / or /fleet, got {namespace!r}")
    if not _NAME.match(name):
        raise WireError(f"expected a ROS topic name (letters, digits, _ and / separators, e.g. "
                        f"/robot1/odom), got {name!r}")
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def mangle(name: str) -> str:
    """A name with every ``/`` replaced by ``%`` (rmw_zenoh ``mangle_name``): ``"/"`` -> ``"%"``."""
    return name.replace("/", "%")


def split_typename(typename: str) -> tuple[str, str, str]:
    """``"geometry_msgs/msg/Twist"`` -> ``("geometry_msgs", "msg", "Twist")``; :class:`WireError` for
    anything else."""
    parts = typename.split("/")
    if len(parts) != 3 or not all(parts):
        raise WireError(f"expected a type name like geometry_msgs/msg/Twist, got {typename!r}")
    return parts[0], parts[1], parts[2]


def dds_type_name(typename: str) -> str:
    """The DDS type name of a ROS 2 type (as rmw_zenoh names it in key expressions):
    ``"geometry_msgs/msg/Twist"`` -> ``"geometry_msgs::msg::dds_::Twist_"``."""
    package, kind, name = split_typename(typename)
    return f"{package}::{kind}::dds_::{name}_"


def type_hash(typename: str, humble: bool = False) -> str:
    """The type hash of a key expression: ``TypeHashNotSupported`` on Humble, else ``RIHS01_<sha256>``."""
    if humble:
        return HUMBLE_TYPE_HASH
    return KNOWN_TYPE_HASHES.get(typename) or _typestore(False).hash_rihs01(typename)


def topic_keyexpr(domain_id: int, topic: str, typename: str, humble: bool = False) -> str:
    """The Zenoh key expression of a topic: ``<domain>/<topic without leading />/<dds type>/<hash>``.

    ``topic`` is fully qualified (see :func:`fully_qualified`), e.g.
    ``topic_keyexpr(0, "/chatter", "std_msgs/msg/String")`` ->
    ``"0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66…1a18"``.
    """
    _check_domain(domain_id)
    return f"{domain_id}/{topic.strip('/')}/{dds_type_name(typename)}/{type_hash(typename, humble)}"


@dataclasses.dataclass(frozen=True)
class QoS:
    """The QoS a liveliness token advertises (rmw numbering: reliability 1 reliable / 2 best effort,
    durability 1 transient local / 2 volatile, history 1 keep last / 2 keep all)."""

    reliability: int = 1
    durability: int = 2
    history: int = 1
    depth: int = 10


#: rmw_zenoh's default QoS (qos.cpp): fields equal to it are left empty in the token.
_DEFAULT_QOS = QoS(reliability=1, durability=2, history=1, depth=42)


def qos_keyexpr(qos: QoS) -> str:
    """The compact QoS chunk of a liveliness token (rmw_zenoh ``qos_to_keyexpr``): fields equal to
    rmw_zenoh's defaults are empty, deadline, lifespan and liveliness are the defaults (infinite,
    automatic). ``QoS()`` (reliable, volatile, keep last 10) -> ``"::,10:,:,:,,"``."""
    def field(value: int, default: int) -> str:
        return "" if value == default else str(value)

    d = _DEFAULT_QOS
    return (f"{field(qos.reliability, d.reliability)}:{field(qos.durability, d.durability)}:"
            f"{field(qos.history, d.history)},{field(qos.depth, d.depth)}:,:,:,,")


def node_liveliness_keyexpr(domain_id: int, zid: str, node_id: int, namespace: str, node: str,
                            enclave: str = "/") -> str:
    """The liveliness token of a node: ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<ns>/<name>``."""
    return _token(domain_id, zid, node_id, node_id, "NN", namespace, node, enclave)


def liveliness_keyexpr(domain_id: int, zid: str, node_id: int, entity_id: int, kind: EntityKind,
                       namespace: str, node: str, topic: str, typename: str, qos: QoS,
                       humble: bool = False, enclave: str = "/") -> str:
    """The liveliness token of a publisher (``MP``) or subscription (``MS``) on ``topic``::

        @ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<ns>/<node>/<topic>/<dds type>/<hash>/<qos>

    with the enclave, namespace and topic mangled (``/`` -> ``%``).
    """
    base = _token(domain_id, zid, node_id, entity_id, kind, namespace, node, enclave)
    return (f"{base}/{mangle(topic)}/{mangle(dds_type_name(typename))}/{type_hash(typename, humble)}/"
            f"{qos_keyexpr(qos)}")


def _token(domain_id: int, zid: str, node_id: int, entity_id: int, kind: str, namespace: str, node: str,
           enclave: str) -> str:
    _check_domain(domain_id)
    if not re.fullmatch(r"[0-9a-f]+", zid):
        raise WireError(f"expected a Zenoh session id in lowercase hex, got {zid!r}")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", node):
        raise WireError(f"expected a node name (letters, digits and _), got {node!r}")
    return (f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/"
            f"{mangle(namespace)}/{node}")


def _check_domain(domain_id: int) -> None:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise WireError(f"expected a ROS domain id 0..232, got {domain_id!r}")


# -- attachments -------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Attachment:
    """The metadata rmw_zenoh attaches to every publication."""

    sequence_number: int   # 1, 2, ... per publisher
    source_timestamp: int  # ns since the UNIX epoch
    gid: bytes             # 16 bytes: the publisher's GID


def encode_attachment(attachment: Attachment) -> bytes:
    """The 33 attachment bytes: ``<q`` sequence, ``<q`` timestamp, ``0x10``, 16 GID bytes.

    (This is the zenoh-ext serialization of ``(int64, int64, uint8[16])`` that rmw_zenoh writes.)
    """
    if len(attachment.gid) != GID_SIZE:
        raise WireError(f"expected a {GID_SIZE}-byte GID, got {len(attachment.gid)} bytes")
    return struct.pack("<qqB", attachment.sequence_number, attachment.source_timestamp,
                       GID_SIZE) + bytes(attachment.gid)


def decode_attachment(data: bytes) -> Attachment:
    """Parse a publication attachment; raises :class:`WireError` unless it is exactly the 33-byte layout."""
    if len(data) != ATTACHMENT_SIZE:
        raise WireError(f"expected a {ATTACHMENT_SIZE}-byte attachment, got {len(data)} bytes")
    sequence, stamp, size = struct.unpack_from("<qqB", data)
    if size != GID_SIZE:
        raise WireError(f"expected a GID length of {GID_SIZE}, got {size}")
    return Attachment(sequence, stamp, bytes(data[17:]))


def entity_gid(liveliness: str) -> bytes:
    """A 16-byte GID for the entity with liveliness token ``liveliness``: the first 16 bytes of its
    sha256. (rmw_zenoh uses XXH3-128 of the same string; the GID only has to be unique and stable, and
    receivers never recompute it.)"""
    return hashlib.sha256(liveliness.encode()).digest()[:GID_SIZE]


# -- messages ----------------------------------------------------------------------------------------

@functools.cache
def _typestore(humble: bool) -> Typestore:
    return get_typestore(Stores.ROS2_HUMBLE if humble else Stores.ROS2_JAZZY)


class Codec:
    """CDR (de)serialization of the few message types the bridge uses, with ``rosbags``' type store of
    Humble or Jazzy. Poses are ``(x, y, yaw)`` (m, m, rad; yaw from the quaternion, REP 103)."""

    def __init__(self, humble: bool = False) -> None:
        self.store = _typestore(humble)
        t = self.store.types
        self._time, self._header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self._vector, self._point = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Point"]
        self._quaternion, self._pose = t["geometry_msgs/msg/Quaternion"], t["geometry_msgs/msg/Pose"]
        self._twist = t["geometry_msgs/msg/Twist"]

    def serialize(self, message: object, typename: str) -> bytes:
        return bytes(self.store.serialize_cdr(message, typename))

    def deserialize(self, data: bytes, typename: str) -> object:
        """The message in ``data``; any malformed payload raises :class:`WireError`.

        Up to :data:`MAX_PADDING` bytes may follow the message when the payload length is a multiple of
        4: the alignment padding that Fast DDS (and so rclpy) leaves after the last field, e.g. 4 bytes
        after an empty ``float64[]`` (aligned for its absent first element) and 3 after a ``bool``. More,
        or a payload that stops early, is an error.
        """
        view = memoryview(data)
        if len(view) < 4 or bytes(view[:2]) not in (b"\x00\x00", b"\x00\x01"):
            raise WireError(f"cannot deserialize {len(data)} bytes as {typename}: expected a CDR "
                            "encapsulation header (00 00 or 00 01)")
        try:
            definition = self.store.get_msgdef(typename)
            read = definition.deserialize_cdr_le if view[1] else definition.deserialize_cdr_be
            message, end = read(view[4:], 0, definition.cls, self.store)
        except Exception as exc:  # rosbags raises assorted errors (struct, index, its own) on bad bytes
            raise WireError(f"cannot deserialize {len(data)} bytes as {typename}: {type(exc).__name__}"
                            f"{': ' + str(exc) if str(exc) else ''}") from None
        trailing = len(view) - 4 - end
        if trailing < 0 or (trailing and (trailing > MAX_PADDING or len(view) % 4)):
            raise WireError(f"cannot deserialize {len(data)} bytes as {typename}: {trailing} bytes after "
                            f"the message (alignment padding is at most {MAX_PADDING}, to a multiple of 4)")
        return message

    # builders
    def twist(self, forward: float, lateral: float, omega: float) -> Any:
        """``geometry_msgs/Twist`` with linear (forward, lateral, 0) and angular (0, 0, omega)."""
        return self._twist(linear=self._vector(x=float(forward), y=float(lateral), z=0.0),
                           angular=self._vector(x=0.0, y=0.0, z=float(omega)))

    def _stamp(self, stamp_ns: int, frame: str) -> Any:
        return self._header(stamp=self._time(sec=int(stamp_ns // 1_000_000_000),
                                             nanosec=int(stamp_ns % 1_000_000_000)), frame_id=frame)

    def _pose_of(self, x: float, y: float, yaw: float) -> Any:
        quaternion = self._quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        return self._pose(position=self._point(x=float(x), y=float(y), z=0.0), orientation=quaternion)

    def pose_message(self, typename: str, stamp_ns: int, frame: str, child: str,
                     pose: Sequence[float], velocity: Sequence[float] = (0.0, 0.0, 0.0)) -> object:
        """A ``nav_msgs/Odometry`` (pose, body twist ``velocity``) or ``geometry_msgs/PoseStamped``."""
        x, y, yaw = (float(v) for v in pose)
        if typename == "geometry_msgs/msg/PoseStamped":
            return self.store.types[typename](header=self._stamp(stamp_ns, frame),
                                              pose=self._pose_of(x, y, yaw))
        if typename != "nav_msgs/msg/Odometry":
            raise WireError(f"expected a pose type ({', '.join(POSE_TYPES.values())}), got {typename!r}")
        t = self.store.types
        vf, vl, w = (float(v) for v in velocity)
        return t[typename](
            header=self._stamp(stamp_ns, frame), child_frame_id=child,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=self._pose_of(x, y, yaw),
                                                            covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=self.twist(vf, vl, w),
                                                              covariance=np.zeros(36)))

    def float64_array(self, labels: str, values: Sequence[float]) -> object:
        """``std_msgs/Float64MultiArray``: one dimension whose label lists the values' names."""
        t = self.store.types
        data = np.asarray(values, dtype=np.float64)
        dim = t["std_msgs/msg/MultiArrayDimension"](label=labels, size=data.size, stride=data.size)
        return t["std_msgs/msg/Float64MultiArray"](
            layout=t["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0), data=data)

    def bool_message(self, value: bool) -> object:
        return self.store.types["std_msgs/msg/Bool"](data=bool(value))

    # readers
    @staticmethod
    def pose_of(message: object) -> tuple[float, float, float]:
        """``(x, y, yaw)`` of an Odometry or PoseStamped; raises :class:`WireError` for NaN or another
        type."""
        pose = getattr(message, "pose", None)
        pose = getattr(pose, "pose", pose)  # Odometry.pose is a PoseWithCovariance
        try:
            p, q = pose.position, pose.orientation  # type: ignore[union-attr]
            x, y = float(p.x), float(p.y)
            yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        except AttributeError:
            raise WireError(f"expected an Odometry or PoseStamped, got {type(message).__name__}") from None
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise WireError(f"pose is not finite: ({x}, {y}, {yaw})")
        return x, y, yaw

    @staticmethod
    def stamp_of(message: object) -> int:
        """The header stamp of an Odometry or PoseStamped in ns since the UNIX epoch; 0 when it has none
        (ROS's "unset" time, which many drivers send)."""
        stamp = getattr(getattr(message, "header", None), "stamp", None)
        try:
            return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[union-attr]
        except (AttributeError, TypeError, ValueError, OverflowError):
            return 0

    @staticmethod
    def twist_of(message: object) -> tuple[float, float, float]:
        """``(linear.x, linear.y, angular.z)`` of a Twist; raises :class:`WireError` for NaN."""
        try:
            values = (float(message.linear.x), float(message.linear.y),  # type: ignore[attr-defined]
                      float(message.angular.z))  # type: ignore[attr-defined]
        except AttributeError:
            raise WireError(f"expected a Twist, got {type(message).__name__}") from None
        if not all(math.isfinite(v) for v in values):
            raise WireError(f"twist is not finite: {values}")
        return values
