"""clusterspace against a real ROS 2 on DDS (Fast DDS, rclpy from the dds extra), each part its own process.

The "lab" (tests/ros2_lab.py) is plain rclpy with its own message classes and no clusterspace: robots
that integrate the Twist they receive and publish Odometry, a target, and a listener. The bridge and the
fleet run as ``python -m`` subprocesses with ``--transport dds``; the test itself is one more node (our
:class:`~clusterspace.ros2.dds.DdsNode`, i.e. rclpy) that watches the commands. Every test has a ROS
domain of its own and discovery limited to this host; every wait has a timeout.
"""

from __future__ import annotations

import contextlib
import csv
import json
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from helpers import (
    LIVE_MISSION,
    PilotPage,
    Poses,
    Processes,
    Watch,
    dds_environment,
    moving,
    pilot_state,
    require_rclpy,
    until,
)

require_rclpy()

from clusterspace.ros2.dds import DdsNode, message_class  # noqa: E402
from clusterspace.ros2.transport import Transport  # noqa: E402

pytestmark = pytest.mark.slow

LAB = str(Path(__file__).with_name("ros2_lab.py"))
TIMEOUT = 0.5        # s, the bridge's watchdog.pose_timeout (its default)
SLACK = 0.6          # s, scheduling and transport allowance on top of it
ZERO = (0.0, 0.0, 0.0)


@pytest.fixture
def env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """This test's domain and localhost discovery, for the subprocesses and the test's own node."""
    values = dds_environment()
    for key, value in values.items():
        monkeypatch.setenv(key, value)
    return values


@pytest.fixture
def procs(env: dict[str, str]) -> Iterator[Processes]:
    group = Processes(env)
    try:
        yield group
    finally:
        group.close()


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    path = tmp_path / "live.yaml"
    path.write_text(LIVE_MISSION)
    return path


def _test_node(env: dict[str, str]) -> DdsNode:
    return DdsNode("clusterspace_test", Transport(middleware="dds", domain_id=int(env["ROS_DOMAIN_ID"])))


def _report(process: object) -> dict[str, dict[str, object]]:
    """The JSON line a lab process prints last (after SIGTERM, or when it is done)."""
    import subprocess

    assert isinstance(process, subprocess.Popen)
    out, err = process.communicate(timeout=15)
    assert process.returncode == 0, err
    report: dict[str, dict[str, object]] = json.loads(out.strip().splitlines()[-1])
    return report


def test_escort_against_a_ros2_lab(env: dict[str, str], mission: Path, procs: Processes,
                                   tmp_path: Path) -> None:
    """``bridge --transport dds`` with nothing configured drives plain-rclpy robots (one of them publishing
    best-effort odometry) through the escort: it tracks, stops everyone while a robot's process is
    stopped and resumes when it continues, counts malformed messages, and leaves every robot on zero."""
    lab = procs.start(LAB, "robots", "--robot", "robot1:0.8,1.6,0", "--robot", "robot2:-1.5,-0.3,0",
                      "--target", "0,0", "--best-effort", "robot2", cwd=tmp_path)
    robot3 = procs.start(LAB, "robots", "--robot", "robot3:0.6,-1.6,1.57", cwd=tmp_path)
    states: list[list[float]] = []
    lock = threading.Lock()

    def on_state(message: object, attachment: object) -> None:
        with lock:
            states.append(list(message.data))  # type: ignore[attr-defined]

    def mission_time() -> float:
        with lock:
            return states[-1][0] if states else -1.0

    with _test_node(env) as node:
        watch = Watch(node, 3)
        node.subscribe("/clusterspace/cluster_state", "std_msgs/msg/Float64MultiArray", on_state)
        garbage = node.node.create_publisher(message_class("nav_msgs/msg/Odometry"), "/robot1/odom", 10)
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--transport", "dds",
                             "--duration", "26", "--log", "bridge.csv", "--mcap", "run.mcap", cwd=tmp_path)
        until(lambda: mission_time() >= 2.0, 20, "the bridge's cluster state")
        assert ("clusterspace_bridge", "/") in node.node.get_node_names_and_namespaces()  # `ros2 node list`
        until(lambda: garbage.get_subscription_count() >= 1, 10, "the bridge to subscribe to /robot1/odom")
        for _ in range(3):
            garbage.publish(b"\x00\x01\x00\x00garbage")

        until(lambda: mission_time() >= 18.0, 30, "mission time 18 s")
        robot3.send_signal(signal.SIGSTOP)  # robot 3's process freezes: its odometry stops
        stopped = time.monotonic()
        time.sleep(TIMEOUT + SLACK + 1.0)
        for i in range(2):
            late = watch.since(i, stopped + TIMEOUT + SLACK)
            assert len(late) >= 5, f"robot {i + 1} stopped receiving commands"
            assert all(c == ZERO for c in late), f"robot {i + 1} still driven while robot 3 is stopped"
        robot3.send_signal(signal.SIGCONT)
        continued = time.monotonic()
        until(lambda: moving(watch, range(3), continued), 5, "commands after robot 3 continues")

        out, err = bridge.communicate(timeout=40)
        ended = time.monotonic()
        assert bridge.returncode == 0, err
        time.sleep(0.5)
        for i in range(3):
            assert watch.since(i, continued)[-1] == ZERO, f"robot {i + 1}'s last command is not zero"
            assert not watch.since(i, ended + 0.2), "commands after the bridge ended"
    lab.send_signal(signal.SIGTERM)
    robot3.send_signal(signal.SIGTERM)
    at_robots = {**_report(lab), **_report(robot3)}
    for name in ("robot1", "robot2", "robot3"):
        assert int(at_robots[name]["received"]) > 150, name  # type: ignore[call-overload]
        assert at_robots[name]["last"] == list(ZERO), f"{name} was left moving"

    with open(tmp_path / "bridge.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 255
    settled = [r for r in rows if 12 <= float(r["t"]) < 18 and r["safety"] == "ok"]
    assert len(settled) > 50
    ex = np.array([float(r["desired_xc"]) - float(r["xc"]) for r in settled])
    ey = np.array([float(r["desired_yc"]) - float(r["yc"]) for r in settled])
    assert np.sqrt(np.mean(ex**2)) < 0.05
    assert np.sqrt(np.mean(ey**2)) < 0.05
    shape = np.array([[float(r["p"]), float(r["q"])] for r in settled])
    np.testing.assert_allclose(shape, 2.0, atol=0.15)
    assert "stale" in out
    assert "/robot1/odom: payload 3" in out

    from mcap.reader import make_reader

    with open(tmp_path / "run.mcap", "rb") as f:
        messages = make_reader(f).iter_messages(topics=["/clusterspace/tick"])
        ticks = [json.loads(m.data) for _, _, m in messages]
    assert len(ticks) == len(rows)


def test_fleet_estop_and_sigterm_over_dds(env: dict[str, str], mission: Path, procs: Processes,
                                          tmp_path: Path) -> None:
    """``fleet --transport dds --domain D`` serves a plain rclpy listener (Odometry out, Twist in); then the
    bridge drives it, obeys the e-stop and leaves zero commands on SIGTERM."""
    domain = env["ROS_DOMAIN_ID"]
    other = str(int(domain) % 200 + 1)
    # The fleet's environment names another domain: --domain must win.
    fleet = procs.start("-m", "clusterspace", "fleet", str(mission), "--transport", "dds",
                        "--domain", domain, cwd=tmp_path, env={"ROS_DOMAIN_ID": other})
    listener = procs.start(LAB, "listen", "--robots", "3", "--seconds", "5", "--cmd", "0.3,0,0.2",
                           cwd=tmp_path)
    seen = _report(listener)
    for i, start in zip("123", ((0.8, 1.6), (-1.5, -0.3), (0.6, -1.6)), strict=True):
        assert int(seen[i]["received"]) >= 15, f"robot {i}: {seen[i]}"  # type: ignore[call-overload]
        assert seen[i]["frame"] == "map"
        first = np.asarray(seen[i]["first"])
        assert np.hypot(*(first[:2] - start)) < 0.1, f"robot {i} did not start at its initial pose"
    moved = np.hypot(*(np.asarray(seen["1"]["last"])[:2] - np.asarray(seen["1"]["first"])[:2]))
    assert moved > 0.2, "robot 1 did not follow the listener's Twist"
    assert np.hypot(*(np.asarray(seen["2"]["last"])[:2] - (-1.5, -0.3))) < 0.1

    with _test_node(env) as node:
        watch = Watch(node, 3)
        estop = node.publisher("/clusterspace/estop", "std_msgs/msg/Bool")
        bridge = procs.start("-m", "clusterspace", "bridge", str(mission), "--transport", "dds",
                             cwd=tmp_path)
        start = time.monotonic()
        until(lambda: moving(watch, range(3), start), 20, "non-zero commands to every robot")

        estop.publish(node.codec.bool_message(True))
        pressed = time.monotonic()
        time.sleep(0.6)
        for i in range(3):
            late = watch.since(i, pressed + 0.3)
            assert late, f"robot {i + 1} got no command after the e-stop"
            assert all(c == ZERO for c in late)
        estop.publish(node.codec.bool_message(False))
        released = time.monotonic()
        until(lambda: moving(watch, range(3), released), 5, "commands after the e-stop is released")

        signalled = time.monotonic()
        bridge.send_signal(signal.SIGTERM)
        out, err = bridge.communicate(timeout=10)
        time.sleep(0.3)
        assert bridge.returncode == 0, err
        for i in range(3):
            after = watch.since(i, signalled)
            assert after, f"robot {i + 1} got nothing after SIGTERM"
            assert after[-1] == ZERO
        assert "estop" in out
    fleet.send_signal(signal.SIGTERM)
    out, err = fleet.communicate(timeout=10)
    assert fleet.returncode == 0, err
    received = [int(out.split(f"robot {i} ")[1].split(",")[0].split(";")[0]) for i in (1, 2, 3)]
    # Robot 1 got the listener's Twists (10 Hz for 5 s; fewer reach it on a loaded machine) on top of the
    # bridge's, which every robot got.
    assert received[0] >= max(received[1:]) + 10, out
    assert min(received[1:]) >= 5, out  # the bridge's (10 Hz for a second or two)
    assert "rejected messages: none" in out


#: Issue 30: an independent fleet whose robots stand 4.3 m (along +x) from the move mission's initial
#: poses, (-6, 1.2), (-7, -0.6), (-5, -0.6): their centroid is at (-1.7, 0), the file's start at (-6, 0).
AWAY = ("--robot", "robot1:-1.7,1.2,0", "--robot", "robot2:-2.7,-0.6,0", "--robot", "robot3:-0.7,-0.6,0")
AWAY_CENTROID = (-1.7, 0.0)


def test_the_pilot_holds_robots_that_stand_away_from_the_missions_start(
        env: dict[str, str], procs: Processes, tmp_path: Path) -> None:
    """``pilot move --bridge --transport dds`` against plain-rclpy robots standing away from the mission's
    initial poses: with the page open and no key pressed it holds the cluster where it is measured (every
    command zero, no robot moves); an arrow key drives the centroid from there, not from the file's
    start."""
    lab = procs.start(LAB, "robots", *AWAY, cwd=tmp_path)
    with _test_node(env) as node, contextlib.ExitStack() as pages:
        watch, poses = Watch(node, 3), Poses(node, 3)
        pilot, url = procs.pilot("move", "--bridge", "--transport", "dds", cwd=tmp_path)
        until(lambda: pilot_state(url).get("cluster", {}).get("xc") is not None, 30, "the measured cluster")
        page = PilotPage(url, pages)
        page.beating.set()
        until(lambda: pilot_state(url)["safety"] == "ok", 15, "the page's heartbeat")
        opened = time.monotonic()
        time.sleep(6.0)                                   # issue 30: 1.4 m in 6 s with no key pressed
        state = pilot_state(url)
        for i in range(3):
            commands = np.array(watch.since(i, opened))
            assert len(commands) > 40, f"robot {i + 1} got no commands"
            assert np.abs(commands).max() < 0.01, f"robot {i + 1} was driven with no key pressed"
            odometry = poses.since(i, opened)
            assert len(odometry) > 40
            assert np.ptp(odometry[:, :2], axis=0).max() < 0.005, f"robot {i + 1} moved"
        assert state["hold"] is True
        assert state["status"] == "ok"
        assert state["desired"]["xc"] == pytest.approx(AWAY_CENTROID[0], abs=0.02)
        assert state["desired"]["yc"] == pytest.approx(AWAY_CENTROID[1], abs=0.02)

        page.sending = {"type": "input", "axes": {"x": 1.0}}    # → held: the centroid along +x
        pressed = time.monotonic()
        time.sleep(3.0)
        page.sending = None
        driven = pilot_state(url)
        assert driven["hold"] is False
        assert driven["desired"]["xc"] > AWAY_CENTROID[0] + 0.3          # from where the robots stood
        assert driven["desired"]["yc"] == pytest.approx(AWAY_CENTROID[1], abs=0.02)
        x = np.mean([poses.since(i, pressed)[-1, 0] for i in range(3)])
        assert x > AWAY_CENTROID[0] + 0.1                                 # ... and the robots followed

        pilot.send_signal(signal.SIGTERM)
        _, err = pilot.communicate(timeout=20)
        assert pilot.returncode == 0, err
    lab.send_signal(signal.SIGTERM)
    assert all(robot["last"] == list(ZERO) for robot in _report(lab).values())


def test_a_bridge_move_starts_its_path_from_where_the_robots_stand(
        env: dict[str, str], procs: Processes, tmp_path: Path) -> None:
    """``bridge move --transport dds`` against the same robots: the path starts at the measured cluster
    (the first tick every robot is measured) and runs at the mission's 0.2 m/s toward the goal from
    there; the robots never head back toward the file's start."""
    lab = procs.start(LAB, "robots", *AWAY, cwd=tmp_path)
    bridge = procs.start("-m", "clusterspace", "bridge", "move", "--transport", "dds", "--duration", "8",
                         "--log", "bridge.csv", cwd=tmp_path)
    out, err = bridge.communicate(timeout=120)
    assert bridge.returncode == 0, err
    lab.send_signal(signal.SIGTERM)
    _report(lab)
    with open(tmp_path / "bridge.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["safety"] == "ok"]
    assert len(rows) > 40, out
    t = np.array([float(r["t"]) for r in rows])
    xc, yc = (np.array([float(r[v]) for r in rows]) for v in ("xc", "yc"))
    desired = np.array([float(r["desired_xc"]) for r in rows])
    assert xc[0] == pytest.approx(AWAY_CENTROID[0], abs=0.02)
    np.testing.assert_allclose(desired, xc[0] + 0.2 * (t - t[0]), atol=1e-3)   # the path, from there
    assert xc.min() > AWAY_CENTROID[0] - 0.1                                   # never back toward -6 m
    assert xc[-1] > AWAY_CENTROID[0] + 0.5
    assert np.abs(yc).max() < 0.1
