"""Fuzzers of what reaches the bridge from the network (issue 16): attachments, CDR payloads and pose
messages of any value, through the same code as a live subscription (attachment decoding, sequence
tracking, :class:`~clusterspace.ros2.middleware.Receiver`, the bridge's plausibility gates), and the
controller stepped on whatever passes. Nothing raises, nothing unplausible reaches the controller, and
once valid measurements return the controller controls again.

Fixed budgets in CI; ``CLUSTERSPACE_FUZZ_SECONDS`` for a longer run (see tests/cli/test_fuzz.py).
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
from hypothesis import strategies as st

from clusterspace.control.controller import ClusterController
from clusterspace.io.missions import load_mission
from clusterspace.ros2.bridge import PoseGates, body_names
from clusterspace.ros2.config import default_bridge_config
from clusterspace.ros2.middleware import Receiver
from clusterspace.ros2.node import Sequences
from clusterspace.ros2.wire import (
    ATTACHMENT_SIZE,
    Attachment,
    Codec,
    WireError,
    decode_attachment,
    encode_attachment,
)
from clusterspace.status import STATUS_NAMES
from helpers import fuzz

MISSION = load_mission("escort")
ODOMETRY = "nav_msgs/msg/Odometry"
CODEC = Codec()
GID = bytes(range(16))

FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1e-320, 1e150, 1e300, -1e300, 500.0, 1e4, -1e4, 1e4 + 1]),
                   st.floats(-5.0, 5.0))
#: Header stamps (ns): unset, any time a Time message holds, and around now (ahead, behind, in order).
STAMPS = st.one_of(st.just(0), st.integers(0, 2**31 * 10**9 - 1),
                   st.integers(-5 * 10**9, 5 * 10**9).map(lambda d: time.time_ns() + d))


@st.composite
def payloads(draw: st.DrawFn) -> bytes:
    """CDR bytes of an Odometry of any values, perhaps cut, flipped or extended; or any bytes."""
    kind = draw(st.sampled_from(["pose", "pose", "damaged", "bytes"]))
    if kind == "bytes":
        return draw(st.binary(max_size=400))
    x, y, yaw = draw(FLOATS), draw(FLOATS), draw(FLOATS)
    try:
        message = CODEC.pose_message(ODOMETRY, draw(STAMPS), "map", "robot1", (x, y, yaw))
    except (ValueError, OverflowError):
        message = CODEC.pose_message(ODOMETRY, 0, "map", "robot1", (x, y, 0.0))
    data = bytearray(CODEC.serialize(message, ODOMETRY))
    if kind == "damaged":
        at = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["cut", "flip", "extend"]))
        if op == "cut":
            del data[at:]
        elif op == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        else:
            data += draw(st.binary(min_size=1, max_size=16))
    return bytes(data)


ATTACHMENTS = st.one_of(
    st.none(), st.binary(max_size=40), st.binary(min_size=ATTACHMENT_SIZE, max_size=ATTACHMENT_SIZE),
    st.builds(lambda seq, stamp, gid: encode_attachment(Attachment(seq, stamp, gid)),
              st.integers(-(2**63), 2**63 - 1), st.integers(-(2**63), 2**63 - 1),
              st.sampled_from([GID, bytes(16)])))

def test_fuzz_wire_messages_into_the_bridge() -> None:
    """What a subscription of the bridge does with each sample: never raises, and every pose it takes is
    finite, inside the workspace and a plausible step from the last one."""
    fuzz(_wire_messages, {"messages": st.lists(st.tuples(ATTACHMENTS, payloads()), min_size=1, max_size=20)},
         300)


def _wire_messages(messages: list[tuple[bytes | None, bytes]]) -> None:
    config = default_bridge_config(MISSION)
    gates = PoseGates(body_names(config), [MISSION.robots.max_speed] * 4, MISSION.tracker.position_noise,
                      config, MISSION.tracker.period)
    receiver, sequences = Receiver("fuzz", CODEC), Sequences()
    taken: list[tuple[float, int, tuple[float, float, float]]] = []   # (arrival s, stamp ns, pose)
    now = [100.0]

    def on_pose(message: object, attachment: Attachment | None) -> None:
        pose, stamp = Codec.pose_of(message), Codec.stamp_of(message)
        gates.check(0, pose, stamp, now[0], time.time_ns())
        taken.append((now[0], stamp, pose))

    for raw_attachment, payload in messages:
        now[0] += 0.1
        attachment = None
        if raw_attachment is not None:
            try:
                attachment = decode_attachment(raw_attachment)
            except WireError:
                continue
        if attachment is not None and sequences.late(attachment.gid, attachment.sequence_number) is not None:
            continue
        taken_now = receiver.deliver("/robot1/odom", ODOMETRY, payload, attachment, on_pose)
        if taken_now and attachment is not None:
            sequences.taken(attachment.gid, attachment.sequence_number)
    (x0, y0), (x1, y1) = config.gates.workspace
    for _, _, (x, y, yaw) in taken:
        assert all(math.isfinite(v) for v in (x, y, yaw))
        assert x0 <= x <= x1
        assert y0 <= y <= y1
    timeout, speed = config.watchdog.pose_timeout, MISSION.robots.max_speed
    sigma = MISSION.tracker.position_noise
    for (ta, sa, (xa, ya, _)), (tb, sb, (xb, yb, _)) in itertools.pairwise(taken):
        if tb - ta > timeout:
            continue                                      # re-acquired after being stale: any step
        elapsed = max(tb - ta, (sb - sa) / 1e9 if sa and sb else 0.0)
        reach = speed * (elapsed + MISSION.tracker.period) + 6 * math.sqrt(2) * sigma + 1e-3
        assert math.hypot(xb - xa, yb - ya) <= reach * (1 + 1e-12), (ta, tb, xa, ya, xb, yb)


MEASUREMENTS = st.one_of(FLOATS, st.just(math.nan))
def test_fuzz_the_controller_recovers_once_valid_measurements_return() -> None:
    """Any measurements at all (finite, absurd, NaN, inf) for a while, then valid ones: the controller
    never raises, never commands anything but finite values within the limits, and is in control within a
    second of valid data (issue 16): no longer stale, singular or holding, though the safety filter may
    still find no safe command (`unsafe`) while the re-acquired estimates settle; `ok` within two."""
    fuzz(_controller_recovers, {"garbage": st.lists(st.tuples(st.lists(MEASUREMENTS, min_size=9, max_size=9),
                                                              st.lists(MEASUREMENTS, min_size=2, max_size=2)),
                                                    min_size=1, max_size=30)}, 40)


def _controller_recovers(garbage: list[tuple[list[float], list[float]]]) -> None:
    c = ClusterController(MISSION)
    dt, limits = MISSION.tracker.period, MISSION.robots
    poses = np.array(MISSION.initial_poses)
    target = np.array(MISSION.target.waypoints[0])
    k = 0
    with np.errstate(all="ignore"):   # interpreted (CLUSTERSPACE_JIT=0), numpy warns on the values themselves
        for robots, goal in garbage:
            body = c.step(k * dt, np.array(robots).reshape(3, 3), np.array(goal))
            k += 1
            assert np.isfinite(body).all()
            assert np.all(np.hypot(body[:, 0], body[:, 1]) <= limits.max_speed + 1e-9)
        statuses = []
        for _ in range(math.ceil(2.0 / dt)):
            body = c.step(k * dt, poses, target)
            k += 1
            assert np.isfinite(body).all()
            statuses.append(STATUS_NAMES[c.status])
    assert not {"stale", "singular", "held"} & set(statuses[math.ceil(1.0 / dt) - 1:]), statuses
    assert statuses[-1] == "ok", statuses
    assert np.isfinite(c.cluster).all()

