"""One bad message never stops a robot team: a live bridge and fleet on loopback, with injected messages.

The fleet publishes every body's pose; the test node then publishes, on robot 1's pose topic, absurd poses
(finite but far outside the workspace, and a jump no robot can make), and garbage payloads that carry the
fleet's GID with a sequence number a billion ahead (the poisoned sequence number of issue 16), then a
plausible-looking pose with such a number. The bridge must drop them all, keep its sequence tracking on
the fleet's genuine messages, and keep controlling every robot: stopped at most while the gates say so,
and moving again within a second of valid data.
"""

from __future__ import annotations

import csv
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from clusterspace.ros2.wire import Attachment, encode_attachment, topic_keyexpr
from clusterspace.status import Safety, Status
from helpers import Processes, Watch, moving, until, zenoh_node

pytestmark = pytest.mark.slow

ODOMETRY = "nav_msgs/msg/Odometry"
RESUME = 1.0   # s: control of every robot resumes within this of valid data


class Fleet:
    """The fleet's genuine publications on robot 1's pose topic: its GID and last sequence number."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.gid: bytes | None = None
        self.sequence = 0

    def on_pose(self, message: object, attachment: Attachment | None) -> None:
        if attachment is not None:
            with self.lock:
                self.gid, self.sequence = attachment.gid, max(self.sequence, attachment.sequence_number)


def test_absurd_poses_and_poisoned_sequence_numbers_do_not_stop_the_team(
        router: str, mission: Path, procs: Processes, tmp_path: Path) -> None:
    fleet = procs.start("-m", "clusterspace", "fleet", str(mission), "--connect", router, cwd=tmp_path)
    with zenoh_node(router) as node:
        watch = Watch(node, 3)
        genuine = Fleet()
        node.subscribe("/robot1/odom", ODOMETRY, genuine.on_pose)
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--connect", router, "--duration",
                             "40", "--log", "bridge.csv", cwd=tmp_path)
        until(lambda: moving(watch, range(3), time.monotonic() - 0.5), 30,
              "the bridge controlling every robot")
        until(lambda: genuine.gid is not None, 5, "a pose of robot 1 from the fleet")
        assert genuine.gid is not None
        injector = node.publisher("/robot1/odom", ODOMETRY)
        key = topic_keyexpr(0, "/robot1/odom", ODOMETRY)
        codec = node.codec

        def pose(x: float, y: float) -> object:
            return codec.pose_message(ODOMETRY, time.time_ns(), "map", "robot1", (x, y, 0.0))

        def poisoned(payload: bytes) -> None:
            with genuine.lock:
                sequence = genuine.sequence + 10**9
            node.session.put(key, payload, attachment=encode_attachment(
                Attachment(sequence, time.time_ns(), genuine.gid)))

        for _ in range(3):                                 # x = 1e300: finite, far outside the workspace
            injector.publish(pose(1e300, 0.0))
            injector.publish(pose(1e150, -1e150))
            injector.publish(pose(500.0, 500.0))           # inside the workspace: a jump no robot can make
            poisoned(b"\x00\x01\x00\x00garbage")           # a garbage payload with the fleet's GID
            poisoned(codec.serialize(pose(800.0, 800.0), ODOMETRY))   # a pose that decodes, but implausible
            time.sleep(0.1)
        done = time.monotonic()
        # Valid data never stopped coming: every robot is controlled within a second of the injection's end
        # (the absurd poses were dropped before they reached the controller), and stays so.
        until(lambda: moving(watch, range(3), done), RESUME, "every robot moving again after the injection")
        time.sleep(2.0)
        for i in range(3):
            assert moving(watch, range(i, i + 1), time.monotonic() - 0.5), f"robot {i + 1} stopped later"
        bridge.send_signal(signal.SIGTERM)
        out, err = bridge.communicate(timeout=15)
    assert bridge.returncode == 0, err
    fleet.send_signal(signal.SIGTERM)
    fleet.communicate(timeout=10)

    # Every injected message was dropped, by the gate that applies; none was taken as out of order.
    assert "/robot1/odom: outside the workspace 6" in out, out
    assert "/robot1/odom: implausible 6" in out, out
    assert "/robot1/odom: payload 3" in out, out
    assert "out of order" not in out, out
    # The bridge's log: robot 1's genuine poses kept the controller out of stale, singular and near
    # singular throughout, and the bridge stopped no robot once control had started.
    with open(tmp_path / "bridge.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["safety"] for r in rows} <= set(Safety.__members__)   # names, not numbers
    assert {r["status"] for r in rows} <= set(Status.__members__)
    started = next(i for i, r in enumerate(rows) if r["safety"] == "ok")
    controlled = rows[started:]
    stops = [(r["t"], r["safety"]) for r in controlled if r["safety"] != "ok"]
    assert len(stops) <= 2, stops                      # a late tick on a busy machine, at most
    assert not [r["t"] for r in controlled if r["status"] in ("stale", "singular", "near_singular")]
    assert np.isfinite([float(r["xc"]) for r in controlled]).all()
