"""The bridge's defences, piece by piece: plausibility gates on poses, sequence tracking from the messages
taken, rate-limited warnings, and what the log says when the robots stop (issue 16)."""

from __future__ import annotations

import logging
import math
from typing import Any

import pytest

from clusterspace.io.missions import load_mission
from clusterspace.ros2 import bridge as bridge_module
from clusterspace.ros2.bridge import PoseGates, _SafetyLog, body_names
from clusterspace.ros2.config import default_bridge_config, parse_bridge_config
from clusterspace.ros2.middleware import Receiver, Rejected
from clusterspace.ros2.node import RESYNC, Sequences
from clusterspace.ros2.wire import Codec
from clusterspace.status import Safety

GID, OTHER = bytes(range(16)), bytes(16)
MISSION = load_mission("escort")
NOW_NS = 1_700_000_000_000_000_000


# -- sequence numbers ------------------------------------------------------------------------------

def test_a_dropped_message_does_not_move_the_sequence_on() -> None:
    seq = Sequences()
    assert seq.late(GID, 7) is None
    seq.taken(GID, 7)
    assert seq.late(GID, 10**9) is None      # a garbage payload a billion ahead: asked, delivered, dropped
    for k in range(8, 100):                    # ... so it was never taken: the genuine ones keep coming
        assert seq.late(GID, k) is None
        seq.taken(GID, k)


def test_duplicates_and_reordering_are_late_per_publisher() -> None:
    seq = Sequences()
    seq.taken(GID, 5)
    assert seq.late(GID, 5) == 5
    assert seq.late(GID, 3) == 5
    assert seq.late(OTHER, 1) is None          # another publisher has its own sequence


def test_after_resync_late_messages_in_a_row_the_publisher_is_followed_again() -> None:
    seq = Sequences()
    seq.taken(GID, 10**9)                      # a forged message that was taken (or a restart)
    verdicts = [seq.late(GID, k) for k in range(1, RESYNC + 1)]
    assert verdicts[:-1] == [10**9] * (RESYNC - 1)
    assert verdicts[-1] is None                # let through ...
    seq.taken(GID, RESYNC)
    assert seq.late(GID, RESYNC + 1) is None   # ... and the sequence follows the genuine publisher


# -- plausibility gates ----------------------------------------------------------------------------

def gates(text: str = "") -> PoseGates:
    config = parse_bridge_config(text, MISSION) if text else default_bridge_config(MISSION)
    names = body_names(config)
    speeds = [MISSION.robots.max_speed] * 3 + [MISSION.control.gate_speed]
    return PoseGates(names, speeds, MISSION.tracker.position_noise, config, MISSION.tracker.period)


def rejected(g: PoseGates, index: int, pose: tuple[float, float, float], stamp: int, now: float,
             wall: int = NOW_NS) -> str | None:
    try:
        g.check(index, pose, stamp, now, wall)
    except Rejected as exc:
        return exc.reason
    return None


def test_the_first_pose_inside_the_workspace_is_taken_and_outside_never() -> None:
    g = gates()
    assert rejected(g, 0, (1e300, 0.0, 0.0), 0, 0.0) == "outside the workspace"
    assert rejected(g, 0, (1e150, -1e150, 0.0), 0, 0.0) == "outside the workspace"
    assert rejected(g, 0, (0.8, 1.6, 0.0), 0, 0.0) is None
    assert rejected(g, 0, (-2e4, 0.0, 0.0), 0, 100.0) == "outside the workspace"   # even when stale


def test_a_jump_faster_than_the_robot_is_implausible_until_it_has_been_stale() -> None:
    g = gates()
    assert rejected(g, 0, (0.0, 0.0, 0.0), 0, 0.0) is None
    # max_speed 0.5 m/s, noise 0.05 m: within 0.1 s (+ a control period) a robot moves about 0.52 m.
    assert rejected(g, 0, (0.3, 0.0, 0.0), 0, 0.1) is None
    assert rejected(g, 0, (3.0, 0.0, 0.0), 0, 0.2) == "implausible"
    assert rejected(g, 0, (3.0, 0.0, 0.0), 0, 0.4) == "implausible"   # the last pose taken is the reference
    assert rejected(g, 0, (3.0, 0.0, 0.0), 0, 0.1 + 0.5 + 0.01) is None   # stale: re-acquired where it is
    assert rejected(g, 3, (900.0, 0.0, 0.0), 0, 0.0) is None               # the target has its own reference


def test_stamps_ahead_of_the_clock_too_old_or_going_back_are_dropped() -> None:
    g = gates()
    second = 1_000_000_000
    assert rejected(g, 0, (0.0, 0.0, 0.0), NOW_NS + 2 * second, 0.0) == "stamp ahead"
    assert rejected(g, 0, (0.0, 0.0, 0.0), NOW_NS - 2 * second, 0.0) == "stamp too old"
    assert rejected(g, 0, (0.0, 0.0, 0.0), NOW_NS, 0.0) is None
    assert rejected(g, 0, (0.0, 0.0, 0.0), NOW_NS - second // 10, 0.1) == "stamp out of order"
    assert rejected(g, 0, (0.0, 0.0, 0.0), 0, 0.2) is None          # unstamped (0): the stamp checks skip
    # The stamps' interval counts too: two poses that arrive together, stamped 0.1 s apart.
    assert rejected(g, 1, (0.0, 0.0, 0.0), NOW_NS, 5.0) is None
    assert rejected(g, 1, (0.5, 0.0, 0.0), NOW_NS + second // 2, 5.001, NOW_NS + second // 2) is None


def test_the_clock_check_can_be_switched_off_and_the_workspace_set() -> None:
    g = gates("gates: {max_clock_offset: null, workspace: [[-50, -50], [50, 50]]}")
    assert rejected(g, 0, (0.0, 0.0, 0.0), NOW_NS + 10**12, 0.0) is None   # an unsynchronised clock
    assert rejected(g, 1, (60.0, 0.0, 0.0), 0, 0.0) == "outside the workspace"


def test_a_non_finite_pose_is_rejected_by_the_callback() -> None:
    codec = Codec()
    message = codec.pose_message("nav_msgs/msg/Odometry", 0, "map", "robot1", (math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="not finite"):
        Codec.pose_of(message)


# -- counting and logging --------------------------------------------------------------------------

def test_receiver_counts_rejections_by_reason_and_says_whether_it_took_the_message() -> None:
    codec = Codec()
    receiver = Receiver("test", codec)
    payload = codec.serialize(codec.bool_message(True), "std_msgs/msg/Bool")

    def reject(message: object, attachment: object) -> None:
        raise Rejected("implausible", "no")

    assert receiver.deliver("/t", "std_msgs/msg/Bool", payload, None, lambda m, a: None) is True
    assert receiver.deliver("/t", "std_msgs/msg/Bool", payload, None, reject) is False
    assert receiver.deliver("/t", "std_msgs/msg/Bool", b"\x00\x01\x00\x00garbage", None, reject) is False
    assert receiver.summary() == "/t: implausible 1, /t: payload 1"


class FakeNode:
    def __init__(self, problem: str | None) -> None:
        self.problem = problem

    def link_problem(self, topic: str) -> str | None:
        return self.problem


def test_the_bridge_says_why_it_stops_once_then_every_ten_seconds_and_when_it_resumes(
        caplog: pytest.LogCaptureFixture) -> None:
    config = default_bridge_config(MISSION)
    log = _SafetyLog(FakeNode("nothing is connected: ..."), config)  # type: ignore[arg-type]
    names = body_names(config)
    with caplog.at_level(logging.WARNING, "clusterspace.ros2"):
        log.tick(0.0, Safety.waiting, 0, f"no pose yet from {names[0]}")
        for k in range(1, 300):                # 30 s stale, the age in the reason growing every tick
            log.tick(k * 0.1, Safety.stale, 2, f"the pose of {names[2]} is {k * 0.1:.2f} s old")
        log.tick(30.0, Safety.ok, -1, "")
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == ("t = 0.0 s: stopping every robot: no pose yet from robot 1 (/robot1/odom); nothing "
                        "is "
                        "connected: ...")
    assert lines[1].startswith("t = 0.1 s: stopping every robot: the pose of robot 3 (/robot3/odom) is")
    still = [line for line in lines if "still stopping" in line]
    assert len(still) == 2                     # at 10.1 s and 20.1 s
    assert lines[-1] == "t = 30.0 s: resuming control (after 29.9 s stale)"
    assert len(lines) == 5


def test_a_bridge_without_a_router_says_that_nothing_is_connected_and_to_what(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    """No router at the endpoint: the bridge's first warning names it (not only "no pose yet")."""
    import socket

    with socket.socket() as s:      # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    from clusterspace.ros2.transport import Transport

    config = default_bridge_config(MISSION, Transport(connect=(f"tcp/127.0.0.1:{port}",),
                                                      listen=("tcp/127.0.0.1:0",)))
    out: list[str] = []

    class Out:
        def write(self, text: str) -> Any:
            out.append(text)

        def flush(self) -> None:
            pass

    with caplog.at_level(logging.WARNING, "clusterspace.ros2"):
        summary = bridge_module.run_bridge(MISSION, config, duration=0.3, out=Out())  # type: ignore[arg-type]
    first = caplog.records[0].getMessage()
    assert "no pose yet from robot 1 (/robot1/odom)" in first
    assert ("nothing is connected: this peer reaches no Zenoh router or peer (it tried "
            f"tcp/127.0.0.1:{port}") in first
    assert summary.safety_ticks["waiting"] == summary.ticks
