"""Our codec, type hashes and QoS mapping against real rclpy (the dds extra).

* Bytes: every message type the bridge and the fleet use, built with our codec and with rclpy's message
  classes from the same values, serializes to the same CDR field bytes (alignment padding, which rclpy
  leaves uninitialised, is ignored; ours is zero), and each side decodes the other's bytes to the same
  values. Where a byte is padding comes from an independent walk of the CDR layout below.
* Type hashes: ``wire.type_hash`` equals the RIHS01 hash rclpy reports for a live publisher.
* QoS: ``dds.qos_profile`` maps our QoS onto rclpy's policies.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from helpers import dds_environment, require_rclpy

rclpy = require_rclpy()

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.typesys.store import Nodetype  # noqa: E402

from clusterspace.ros2 import dds, wire  # noqa: E402
from clusterspace.ros2.middleware import DEFAULT_QOS, SENSOR_QOS  # noqa: E402
from clusterspace.ros2.wire import Codec, QoS, WireError  # noqa: E402

CODEC = Codec()
STORE = CODEC.store
#: Every type on the wire: the pose types, the commands, monitoring and the e-stop.
TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Twist",
         "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Bool")
SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
         "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8}


def field_spans(typename: str, message: object) -> list[tuple[int, int]]:
    """The byte ranges ``[start, end)`` of every field of ``message`` in its CDR payload (header
    included), walking the message definition with CDR's alignment rules: every other byte is padding."""
    spans: list[tuple[int, int]] = []

    def aligned(pos: int, size: int) -> int:
        return -(-pos // size) * size

    def walk(node: tuple[Any, Any], value: Any, pos: int) -> int:
        kind, detail = node
        if kind == Nodetype.BASE:
            name = detail[0]
            if name == "string":
                pos = aligned(pos, 4)
                end = pos + 4 + len(value.encode()) + 1
            else:
                pos = aligned(pos, SIZES[name])
                end = pos + SIZES[name]
            spans.append((pos, end))
            return end
        if kind == Nodetype.NAME:
            for field, child in STORE.fielddefs[detail][1]:
                pos = walk(child, getattr(value, field), pos)
            return pos
        if kind == Nodetype.SEQUENCE:
            pos = aligned(pos, 4)
            spans.append((pos, pos + 4))
            pos += 4
        assert kind in (Nodetype.SEQUENCE, Nodetype.ARRAY), kind
        for item in value:
            pos = walk(detail[0], item, pos)
        return pos

    end = walk((Nodetype.NAME, typename), message, 0)
    return [(0, 4)] + [(4 + a, 4 + b) for a, b in spans] + [(4 + end, 4 + end)]


def to_rclpy(typename: str, message: Any) -> Any:
    """The rclpy message with the values of a codec (rosbags) message."""
    cls = dds.message_class(typename)
    out = cls()
    for field, (kind, detail) in STORE.fielddefs[typename][1]:
        value = getattr(message, field)
        if kind == Nodetype.NAME:
            value = to_rclpy(detail, value)
        elif kind in (Nodetype.SEQUENCE, Nodetype.ARRAY):
            item_kind, item_detail = detail[0]
            if item_kind == Nodetype.NAME:
                value = [to_rclpy(item_detail, v) for v in value]
            else:
                value = [float(v) for v in value]
        setattr(out, field, value)
    return out


def values(typename: str, message: Any) -> Iterator[tuple[str, Any]]:
    """Every leaf ``(path, value)`` of a codec or rclpy message, in definition order."""
    for field, (kind, detail) in STORE.fielddefs[typename][1]:
        value = getattr(message, field)
        if kind == Nodetype.NAME:
            yield from ((f"{field}.{p}", v) for p, v in values(detail, value))
        elif kind in (Nodetype.SEQUENCE, Nodetype.ARRAY) and detail[0][0] == Nodetype.NAME:
            for i, item in enumerate(value):
                yield from ((f"{field}[{i}].{p}", v) for p, v in values(detail[0][1], item))
        elif kind in (Nodetype.SEQUENCE, Nodetype.ARRAY):
            yield field, [float(v) for v in value]
        else:
            yield field, value


def assert_same_bytes(typename: str, ours: bytes, theirs: bytes, message: object) -> None:
    spans = field_spans(typename, message)
    assert len(ours) == spans[-1][1], "our payload is exactly the fields and their alignment"
    assert 0 <= len(theirs) - len(ours) <= wire.MAX_PADDING
    covered = np.zeros(len(ours), dtype=bool)
    for a, b in spans:
        covered[a:b] = True
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs[:len(ours)], np.uint8)
    differ = np.flatnonzero(covered & (a != b))
    assert differ.size == 0, f"{typename}: field bytes differ at {differ.tolist()}"
    assert not a[~covered].any(), "our padding is zero"


def messages(frame: str, child: str, pose: tuple[float, float, float], labels: str,
             data: list[float]) -> dict[str, object]:
    return {
        "nav_msgs/msg/Odometry": CODEC.pose_message("nav_msgs/msg/Odometry", 1_700_000_000_250_000_001, frame,
                                                    child, pose, (0.4, -0.05, 0.3)),
        "geometry_msgs/msg/PoseStamped": CODEC.pose_message("geometry_msgs/msg/PoseStamped", 12_000_000_007,
                                                            frame, child, pose),
        "geometry_msgs/msg/Twist": CODEC.twist(pose[0], pose[1], pose[2]),
        "std_msgs/msg/Float64MultiArray": CODEC.float64_array(labels, data),
        "std_msgs/msg/Bool": CODEC.bool_message(bool(data)),
    }


NAME = st.text(st.characters(min_codepoint=97, max_codepoint=122), max_size=13)
FINITE = st.floats(-1e3, 1e3, allow_nan=False)


@given(frame=NAME, child=NAME, x=FINITE, y=FINITE, yaw=st.floats(-3.1, 3.1), labels=NAME,
       data=st.lists(FINITE, max_size=5))
def test_codec_and_rclpy_agree_both_ways(frame: str, child: str, x: float, y: float, yaw: float, labels: str,
                                         data: list[float]) -> None:
    for typename, ours in messages(frame, child, (x, y, yaw), labels, data).items():
        cls = dds.message_class(typename)
        theirs = to_rclpy(typename, ours)
        ours_bytes, theirs_bytes = CODEC.serialize(ours, typename), bytes(serialize_message(theirs))
        assert_same_bytes(typename, ours_bytes, theirs_bytes, ours)
        expected = list(values(typename, ours))
        assert list(values(typename, deserialize_message(ours_bytes, cls))) == expected   # ours -> rclpy
        assert list(values(typename, CODEC.deserialize(theirs_bytes, typename))) == expected  # rclpy -> ours


def test_empty_float64_array_as_rclpy_serializes_it() -> None:
    """The issue's 36 bytes: one labelled dimension and no data, 4 bytes of padding after the length of
    the empty float64[] (aligned for its absent first element)."""
    cls = dds.message_class("std_msgs/msg/Float64MultiArray")
    dim = dds.message_class("std_msgs/msg/MultiArrayDimension")(label="t,a", size=0, stride=0)
    data = bytes(serialize_message(cls(layout=dds.message_class("std_msgs/msg/MultiArrayLayout")(dim=[dim]))))
    assert len(data) == 36
    message = CODEC.deserialize(data, "std_msgs/msg/Float64MultiArray")
    assert message.layout.dim[0].label == "t,a"  # type: ignore[attr-defined]
    assert len(message.data) == 0  # type: ignore[attr-defined]
    assert len(CODEC.serialize(message, "std_msgs/msg/Float64MultiArray")) == 32


@pytest.mark.parametrize("typename", TYPES)
def test_padding_accepted_garbage_rejected(typename: str) -> None:
    """rclpy's bytes decode; the same bytes with a word of garbage more, or one byte less, do not."""
    ours = messages("map", "robot1", (1.0, 2.0, 0.5), "a", [])[typename]
    data = bytes(serialize_message(to_rclpy(typename, ours)))
    CODEC.deserialize(data, typename)
    shorter = data[:-1] if len(data) % 4 == 0 else data + b"\x00"  # not a multiple of 4, or cut short
    for bad in (data + b"\xde\xad\xbe\xef\xde\xad\xbe\xef", shorter, data[: len(data) // 2]):
        with pytest.raises(WireError, match="cannot deserialize"):
            CODEC.deserialize(bad, typename)


@pytest.fixture
def node(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """A plain rclpy node on a context of its own, on a domain of its own, discovering only this host."""
    env = dds_environment()
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    from rclpy.node import Node

    with dds.quiet_rosidl():
        node = Node("clusterspace_hash_check", context=context, enable_rosout=False,
                    start_parameter_services=False)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


@pytest.mark.parametrize("typename", [*TYPES, "std_msgs/msg/String"])
def test_type_hashes_equal_rclpy_runtime_hashes(typename: str, node: Any) -> None:
    topic = "/hash/" + typename.split("/")[-1].lower()
    node.create_publisher(dds.message_class(typename), topic, 1)
    (info,) = node.get_publishers_info_by_topic(topic)
    assert str(info.topic_type_hash) == wire.type_hash(typename)
    assert str(info.topic_type_hash) == wire.KNOWN_TYPE_HASHES[typename]


def test_qos_profile_maps_onto_rclpy_policies() -> None:
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        QoSProfile,
        ReliabilityPolicy,
        qos_profile_sensor_data,
    )

    def policies(p: QoSProfile) -> tuple[object, ...]:
        return p.reliability, p.durability, p.history, p.depth

    assert policies(dds.qos_profile(DEFAULT_QOS)) == policies(QoSProfile(depth=10))
    assert policies(dds.qos_profile(SENSOR_QOS)) == policies(qos_profile_sensor_data)
    assert policies(dds.qos_profile(QoS(reliability=1, durability=1, history=2, depth=3))) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_ALL, 3)


def test_message_class_errors_are_one_line() -> None:
    with pytest.raises(dds.DdsUnavailableError, match=r"ros-jazzy-sensor-msgs"):
        dds.message_class("sensor_msgs/msg/NoSuchImage")
    with pytest.raises(WireError, match="geometry_msgs/msg/Twist"):
        dds.message_class("Twist")
