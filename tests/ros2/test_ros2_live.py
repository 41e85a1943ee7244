"""The distributed system end to end: a Zenoh router, simulated robots, the bridge, each its own process.

A router (``python -m clusterspace router``) listens on a free port of 127.0.0.1 without multicast
scouting; the fleet and the bridge are ``python -m`` subprocesses; the test itself is one more ROS 2
node that watches the commands, the monitoring topics and the ROS graph. Every wait has a timeout.
"""

from __future__ import annotations

import csv
import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from clusterspace.ros2.wire import Attachment, encode_attachment, topic_keyexpr  # noqa: E402
from helpers import Processes, Watch, moving, until  # noqa: E402
from helpers import zenoh_node as _test_node  # noqa: E402

pytestmark = pytest.mark.slow

TIMEOUT = 0.5        # s, the bridge's watchdog.pose_timeout (its default)
SLACK = 0.6          # s, scheduling and transport allowance on top of it

def test_mission_end_to_end(router: str, mission: Path, procs: Processes, tmp_path: Path) -> None:
    """The escort runs live: the centroid tracks the target, the graph shows the bridge's entities,
    malformed messages are counted without stopping the loop, and the duration ends the run cleanly."""
    fleet_a = procs.start("-m", "clusterspace", "fleet", str(mission), "--robots", "1,2,target",
                          "--connect", router, cwd=tmp_path)
    fleet_b = procs.start("-m", "clusterspace", "fleet", str(mission), "--robots", "3", "--connect", router,
                          cwd=tmp_path)
    cluster_states: list[tuple[str, list[float]]] = []
    tokens: list[str] = []
    with _test_node(router) as node:
        node.subscribe("/clusterspace/cluster_state", "std_msgs/msg/Float64MultiArray",
                       lambda m, a: cluster_states.append((m.layout.dim[0].label,  # type: ignore[attr-defined]
                                                           list(m.data))))  # type: ignore[attr-defined]
        graph = node.session.liveliness().declare_subscriber(
            "@ros2_lv/0/**", lambda s: tokens.append(str(s.key_expr)), history=True)
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--connect", router,
                             "--duration", "20", "--log", "bridge.csv", "--mcap", "run.mcap", cwd=tmp_path)
        # Malformed messages on a pose topic: a bad attachment, then a good attachment with garbage CDR.
        key = topic_keyexpr(0, "/robot1/odom", "nav_msgs/msg/Odometry")
        until(lambda: len(cluster_states) > 20, 15, "the bridge's cluster state")
        for i in range(3):
            node.session.put(key, b"\x00\x01\x00\x00garbage", attachment=b"bad")
            node.session.put(key, b"\x00\x01\x00\x00garbage",
                             attachment=encode_attachment(Attachment(i + 1, time.time_ns(), bytes(16))))
        out, err = bridge.communicate(timeout=40)
        graph.undeclare()
    assert bridge.returncode == 0, err
    for p in (fleet_a, fleet_b):
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=10) == 0

    # Tracking after the transient, from the bridge's log (cluster state vs desired, safety ok).
    with open(tmp_path / "bridge.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 195
    late = [r for r in rows if float(r["t"]) >= 12 and r["safety"] == "ok"]
    assert len(late) > 60
    ex = np.array([float(r["desired_xc"]) - float(r["xc"]) for r in late])
    ey = np.array([float(r["desired_yc"]) - float(r["yc"]) for r in late])
    assert np.sqrt(np.mean(ex**2)) < 0.05
    assert np.sqrt(np.mean(ey**2)) < 0.05
    shape = np.array([[float(r["p"]), float(r["q"])] for r in late])
    np.testing.assert_allclose(shape, 2.0, atol=0.15)
    assert "centroid error RMS x / y (desired − measured centroid)" in out   # not the paper's tracking error
    assert "tracking RMSE" not in out
    assert "/robot1/odom: attachment 3" in out
    assert "/robot1/odom: payload 3" in out

    # The live run's MCAP log: one tick record per control tick, matching the CSV log.
    from mcap.reader import make_reader

    with open(tmp_path / "run.mcap", "rb") as f:
        messages = make_reader(f).iter_messages(topics=["/clusterspace/tick"])
        ticks = [json.loads(m.data) for _, _, m in messages]
    assert len(ticks) == len(rows)
    assert ticks[-1]["t"] == pytest.approx(float(rows[-1]["t"]), abs=1e-3)
    from clusterspace.io.mcap import read_mcap

    assert read_mcap(tmp_path / "run.mcap")[0].origin == "live"   # replay calls its figures measured

    # Monitoring: the documented layout.
    label, data = cluster_states[-1]
    assert label == "t,status,safety,xc,yc,thetac,phi1,phi2,phi3,p,q,beta"
    assert len(data) == 12

    # The ROS graph (what `ros2 node list` / `ros2 topic list` read).
    assert any(t.endswith("/NN/%/%/clusterspace_bridge") for t in tokens)
    assert any("/MP/%/%/clusterspace_bridge/%robot1%cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45" in t
               for t in tokens)
    assert any("/MS/%/%/clusterspace_fleet_3/%robot3%cmd_vel/" in t for t in tokens)
    assert any("/MP/%/%/clusterspace_fleet_1_2_target/%target%odom/nav_msgs::msg::dds_::Odometry_/" in t
               for t in tokens)


def test_estop_and_sigterm_send_zero_commands(router: str, mission: Path, procs: Processes,
                                              tmp_path: Path) -> None:
    procs.start("-m", "clusterspace", "fleet", str(mission), "--connect", router, cwd=tmp_path)
    with _test_node(router) as node:
        watch = Watch(node, 3)
        estop = node.publisher("/clusterspace/estop", "std_msgs/msg/Bool")
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--connect", router,
                             cwd=tmp_path)
        start = time.monotonic()
        until(lambda: moving(watch, range(3), start), 15, "non-zero commands to every robot")

        estop.publish(node.codec.bool_message(True))
        pressed = time.monotonic()
        time.sleep(0.5)
        for i in range(3):
            late = watch.since(i, pressed + 0.3)
            assert late, f"robot {i + 1} got no command after the e-stop"
            assert all(c == (0.0, 0.0, 0.0) for c in late)
        estop.publish(node.codec.bool_message(False))
        released = time.monotonic()
        until(lambda: moving(watch, range(3), released), 5, "commands after the e-stop is released")

        signalled = time.monotonic()
        bridge.send_signal(signal.SIGTERM)
        out, err = bridge.communicate(timeout=10)
        time.sleep(0.2)
        assert bridge.returncode == 0, err
        for i in range(3):
            after = watch.since(i, signalled)
            assert after, f"robot {i + 1} got nothing after SIGTERM"
            assert after[-1] == (0.0, 0.0, 0.0)
        assert "estop" in out


def test_watchdog_stops_everyone_when_a_robot_dies(router: str, mission: Path, procs: Processes,
                                                   tmp_path: Path) -> None:
    procs.start("-m", "clusterspace", "fleet", str(mission), "--robots", "1,2,target", "--connect", router,
                cwd=tmp_path)
    robot3 = procs.start("-m", "clusterspace", "fleet", str(mission), "--robots", "3", "--connect", router,
                         cwd=tmp_path)
    with _test_node(router) as node:
        watch = Watch(node, 2)
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--connect", router,
                             cwd=tmp_path)
        start = time.monotonic()
        until(lambda: moving(watch, range(2), start), 15, "non-zero commands to robots 1 and 2")
        robot3.kill()  # a crash: no goodbye
        killed = time.monotonic()
        robot3.communicate(timeout=10)
        time.sleep(TIMEOUT + SLACK + 1.0)
        for i in range(2):
            late = watch.since(i, killed + TIMEOUT + SLACK)
            assert len(late) >= 5, f"robot {i + 1} stopped receiving commands"
            assert all(c == (0.0, 0.0, 0.0) for c in late), f"robot {i + 1} still driven after robot 3 died"
        bridge.send_signal(signal.SIGTERM)
        out, err = bridge.communicate(timeout=10)
    assert bridge.returncode == 0, err
    assert "stale" in out
