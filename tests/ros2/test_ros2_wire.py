"""rmw_zenoh's wire format: key expressions, liveliness tokens, attachments and CDR bytes, pinned against
the examples of ros2/rmw_zenoh docs/design.md and independently published type hashes."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

zenoh = pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from clusterspace.ros2 import wire  # noqa: E402
from clusterspace.ros2.wire import Attachment, Codec, QoS, WireError  # noqa: E402

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"


# -- key expressions (docs/design.md, "Topic and Service name mapping to Zenoh key expressions") -----

def test_topic_keyexpr_matches_the_design_doc() -> None:
    assert wire.topic_keyexpr(0, "/chatter", "std_msgs/msg/String") == (
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    assert wire.topic_keyexpr(0, "/robot1/chatter", "std_msgs/msg/String") == (
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")


def test_cmd_vel_keyexpr_jazzy_and_humble() -> None:
    assert wire.topic_keyexpr(3, "/robot2/cmd_vel", "geometry_msgs/msg/Twist") == (
        f"3/robot2/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    assert wire.topic_keyexpr(0, "/robot2/cmd_vel", "geometry_msgs/msg/Twist", humble=True) == (
        "0/robot2/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported")


def test_dds_type_name_and_mangling() -> None:
    assert wire.dds_type_name("nav_msgs/msg/Odometry") == "nav_msgs::msg::dds_::Odometry_"
    assert wire.mangle("/") == "%"
    assert wire.mangle("/robot1/odom") == "%robot1%odom"
    with pytest.raises(WireError, match="geometry_msgs/msg/Twist"):
        wire.dds_type_name("Twist")


def test_fully_qualified_names() -> None:
    assert wire.fully_qualified("/robot1/odom") == "/robot1/odom"
    assert wire.fully_qualified("odom", "/robot1") == "/robot1/odom"
    assert wire.fully_qualified("cmd_vel") == "/cmd_vel"
    for bad in ("", "/", "robot 1/odom", "/robot1//odom", "/robot1/", "1robot"):
        with pytest.raises(WireError, match="expected a ROS topic name"):
            wire.fully_qualified(bad)


# -- liveliness tokens (docs/design.md, "Graph Cache": the demo_nodes_cpp examples) -------------------

def test_node_token_matches_the_design_doc() -> None:
    assert wire.node_liveliness_keyexpr(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener") == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener")


def test_subscription_and_publisher_tokens_match_the_design_doc() -> None:
    sub = wire.liveliness_keyexpr(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "MS", "/", "listener",
                                  "/chatter", "std_msgs/msg/String", QoS(depth=10))
    assert sub == ("@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
                   f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,")
    pub = wire.liveliness_keyexpr(2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", "/", "talker",
                                  "/chatter", "std_msgs/msg/String", QoS(depth=7))
    assert pub == ("@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
                   f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,")


def test_namespaced_humble_token() -> None:
    token = wire.liveliness_keyexpr(0, "0123abcd", 0, 3, "MP", "/fleet", "bridge", "/fleet/robot1/cmd_vel",
                                    "geometry_msgs/msg/Twist", QoS(reliability=2, depth=5), humble=True)
    assert token == ("@ros2_lv/0/0123abcd/0/3/MP/%/%fleet/bridge/%fleet%robot1%cmd_vel/"
                     "geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported/2::,5:,:,:,,")


def test_qos_chunk_leaves_rmw_zenoh_defaults_empty() -> None:
    assert wire.qos_keyexpr(QoS()) == "::,10:,:,:,,"
    assert wire.qos_keyexpr(QoS(depth=42)) == "::,:,:,:,,"
    assert wire.qos_keyexpr(QoS(reliability=2, durability=1, history=2, depth=1)) == "2:1:2,1:,:,:,,"


def test_token_rejects_bad_parts() -> None:
    with pytest.raises(WireError, match="domain"):
        wire.node_liveliness_keyexpr(233, "ab", 0, "/", "n")
    with pytest.raises(WireError, match="session id"):
        wire.node_liveliness_keyexpr(0, "AB-1", 0, "/", "n")
    with pytest.raises(WireError, match="node name"):
        wire.node_liveliness_keyexpr(0, "ab", 0, "/", "my/node")


# -- type hashes --------------------------------------------------------------------------------------

@pytest.mark.parametrize("store", [Stores.ROS2_JAZZY, Stores.ROS2_HUMBLE])
@pytest.mark.parametrize("typename", sorted(wire.KNOWN_TYPE_HASHES))
def test_known_hashes_are_reproduced_by_rosbags(typename: str, store: Stores) -> None:
    assert get_typestore(store).hash_rihs01(typename) == wire.KNOWN_TYPE_HASHES[typename]


def test_type_hash_known_answers() -> None:
    assert wire.KNOWN_TYPE_HASHES["std_msgs/msg/String"] == STRING_HASH
    assert wire.type_hash("geometry_msgs/msg/Twist") == TWIST_HASH
    assert wire.type_hash("geometry_msgs/msg/Twist", humble=True) == "TypeHashNotSupported"
    # Not in the table: hashed by rosbags (REP-2011).
    vector = wire.type_hash("geometry_msgs/msg/Vector3")
    assert vector == "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"


# -- attachments (docs/design.md, "Publishers") ---------------------------------------------------------

def test_attachment_known_bytes() -> None:
    data = wire.encode_attachment(Attachment(1, 2, bytes(range(16))))
    assert data.hex() == ("0100000000000000" "0200000000000000" "10" "000102030405060708090a0b0c0d0e0f")
    assert len(data) == wire.ATTACHMENT_SIZE == 33


def test_attachment_is_zenoh_ext_serialization_of_int64_int64_bytes() -> None:
    from zenoh import ext

    a = Attachment(123456789, 1_700_000_000_123_456_789, bytes(range(100, 116)))
    expected = ext.z_serialize((ext.Int64(a.sequence_number), ext.Int64(a.source_timestamp), a.gid))
    assert wire.encode_attachment(a) == expected.to_bytes()


INT64 = st.integers(-(2**63), 2**63 - 1)


@given(INT64, INT64, st.binary(min_size=16, max_size=16))
def test_attachment_round_trip(sequence: int, stamp: int, gid: bytes) -> None:
    a = Attachment(sequence, stamp, gid)
    assert wire.decode_attachment(wire.encode_attachment(a)) == a


@pytest.mark.parametrize("data", [b"", bytes(32), bytes(34), struct.pack("<qqB", 1, 2, 24) + bytes(16)])
def test_malformed_attachments_raise(data: bytes) -> None:
    with pytest.raises(WireError):
        wire.decode_attachment(data)


def test_gid_is_16_stable_bytes() -> None:
    gid = wire.entity_gid("@ros2_lv/0/ab/0/1/MP/%/%/n/%t/std_msgs::msg::dds_::String_/x/::,10:,:,:,,")
    assert len(gid) == 16
    assert gid == wire.entity_gid("@ros2_lv/0/ab/0/1/MP/%/%/n/%t/std_msgs::msg::dds_::String_/x/::,10:,:,:,,")
    assert gid != wire.entity_gid("@ros2_lv/0/ab/0/2/MP/%/%/n/%t/std_msgs::msg::dds_::String_/x/::,10:,:,:,,")


# -- CDR payloads ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("humble", [False, True])
def test_twist_cdr_known_bytes(humble: bool) -> None:
    codec = Codec(humble)
    data = codec.serialize(codec.twist(1.0, 0.0, 0.5), "geometry_msgs/msg/Twist")
    # CDR little-endian encapsulation header, then six float64: linear (1, 0, 0), angular (0, 0, 0.5).
    assert data == bytes([0, 1, 0, 0]) + struct.pack("<6d", 1.0, 0.0, 0.0, 0.0, 0.0, 0.5)
    assert codec.twist_of(codec.deserialize(data, "geometry_msgs/msg/Twist")) == (1.0, 0.0, 0.5)


def test_bool_and_array_cdr_known_bytes() -> None:
    codec = Codec()
    assert codec.serialize(codec.bool_message(True), "std_msgs/msg/Bool").hex() == "0001000001"
    data = codec.serialize(codec.float64_array("t,a", [1.0, 2.0]), "std_msgs/msg/Float64MultiArray")
    assert data.hex() == ("00010000" "01000000" "04000000" "742c6100" "02000000" "02000000" "00000000"
                          "02000000" "00000000" "000000000000f03f" "0000000000000040")


@pytest.mark.parametrize("typename", sorted(wire.POSE_TYPES.values()))
@given(x=st.floats(-100, 100), y=st.floats(-100, 100), yaw=st.floats(-3.14, 3.14))
def test_pose_round_trip(typename: str, x: float, y: float, yaw: float) -> None:
    codec = Codec()
    message = codec.pose_message(typename, 1_700_000_000_250_000_000, "map", "robot1", (x, y, yaw))
    back = codec.pose_of(codec.deserialize(codec.serialize(message, typename), typename))
    assert back[:2] == (x, y)
    assert math.isclose(back[2], yaw, abs_tol=1e-12)


def test_odometry_stamp_and_twist() -> None:
    codec = Codec()
    typename = "nav_msgs/msg/Odometry"
    message = codec.pose_message(typename, 1_700_000_000_250_000_000, "map", "robot1", (1, 2, 0.3),
                                 (0.4, 0.0, -0.1))
    back = codec.deserialize(codec.serialize(message, typename), typename)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1_700_000_000, 250_000_000)  # type: ignore[attr-defined]
    assert codec.twist_of(back.twist.twist) == (0.4, 0.0, -0.1)  # type: ignore[attr-defined]


def test_malformed_payloads_raise_wire_error() -> None:
    codec = Codec()
    for data in (b"", b"\x00\x01\x00\x00\x01", b"garbage"):
        with pytest.raises(WireError, match="cannot deserialize"):
            codec.deserialize(data, "nav_msgs/msg/Odometry")
    nan = codec.pose_message("geometry_msgs/msg/PoseStamped", 0, "map", "r", (np.nan, 0.0, 0.0))
    with pytest.raises(WireError, match="not finite"):
        codec.pose_of(nan)
    with pytest.raises(WireError, match="not finite"):
        codec.twist_of(codec.twist(0.0, 0.0, math.inf))
    with pytest.raises(WireError, match="Twist"):
        codec.twist_of(codec.bool_message(True))


def test_trailing_alignment_padding_is_accepted_and_garbage_is_not() -> None:
    """A Float64MultiArray with one labelled dimension and empty data as rclpy (Fast DDS) serializes it:
    36 bytes, the last 4 uninitialised padding for the absent first float64; a Bool padded to 8 bytes."""
    codec = Codec()
    typename = "std_msgs/msg/Float64MultiArray"
    data = bytes.fromhex("00010000" "01000000" "04000000" "742c6100" "00000000" "00000000" "00000000"
                         "00000000" "69417272")
    message = codec.deserialize(data, typename)
    assert message.layout.dim[0].label == "t,a"  # type: ignore[attr-defined]
    assert len(message.data) == 0  # type: ignore[attr-defined]
    assert codec.serialize(message, typename) == data[:32]
    flag = codec.deserialize(bytes.fromhex("0001000001560000"), "std_msgs/msg/Bool")
    assert flag.data is True  # type: ignore[attr-defined]
    for bad in (data + bytes(8),        # more than any alignment could add
                data[:-1],              # a length that is not a multiple of 4
                data + b"\x00\x00\x00",
                data[:30]):             # cut short
        with pytest.raises(WireError, match="cannot deserialize"):
            codec.deserialize(bad, typename)
