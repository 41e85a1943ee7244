"""bridge.yaml parsing: defaults, strict one-line errors, and the commands' error handling."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from clusterspace.cli import main
from clusterspace.errors import MissionError
from clusterspace.io.missions import load_mission
from clusterspace.ros2 import commands
from clusterspace.ros2.config import default_bridge_config, load_bridge_config, parse_bridge_config
from clusterspace.ros2.fleet import parse_selection

ESCORT = load_mission("escort")
MOVE = load_mission("move")


def test_defaults() -> None:
    config = parse_bridge_config("", ESCORT, "b.yaml")
    assert [r.pose_topic for r in config.robots] == ["/robot1/odom", "/robot2/odom", "/robot3/odom"]
    assert [r.cmd_vel_topic for r in config.robots] == [f"/robot{i}/cmd_vel" for i in (1, 2, 3)]
    assert config.target is not None
    assert config.target.pose_topic == "/target/odom"
    assert config.transport.connect == ("tcp/localhost:7447",)
    assert config.transport.mode == "peer"
    assert not config.transport.humble
    assert config.watchdog.pose_timeout == 0.5
    assert default_bridge_config(MOVE).target is None


def test_full_file() -> None:
    text = """
ros: {domain_id: 7, humble: true, namespace: /lab, node_name: cs_bridge}
zenoh: {mode: client, connect: tcp/10.0.0.2:7447}
robots:
  - {pose_topic: /vicon/r1, pose_type: pose_stamped, cmd_vel_topic: r1/cmd_vel}
  - {pose_topic: odom2}
  - {}
target: {pose_topic: /vicon/target, pose_type: pose_stamped}
estop_topic: stop
watchdog: {pose_timeout: 0.3, max_lag: 0.05}
"""
    config = parse_bridge_config(text, ESCORT, "b.yaml")
    assert (config.transport.domain_id, config.transport.humble, config.transport.mode) == (7, True, "client")
    assert config.transport.connect == ("tcp/10.0.0.2:7447",)
    r1, r2, r3 = config.robots
    assert (r1.pose_topic, r1.pose_type, r1.cmd_vel_topic) == (
        "/vicon/r1", "geometry_msgs/msg/PoseStamped", "/lab/r1/cmd_vel")
    assert (r2.pose_topic, r2.pose_type, r2.cmd_vel_topic) == ("/lab/odom2", "nav_msgs/msg/Odometry",
                                                               "/robot2/cmd_vel")
    assert r3.pose_topic == "/robot3/odom"
    assert (config.estop_topic, config.node_name) == ("/lab/stop", "cs_bridge")
    assert config.watchdog.max_lag == 0.05


@pytest.mark.parametrize(("text", "message"), [
    ("robot: []", "b.yaml: robot: unknown key; did you mean 'robots'?"),
    ("robots: [{}, {}]", "b.yaml: robots: expected a list of 3 robots (the mission has 3), got 2 items"),
    ("robots: [{pose_type: odom}, {}, {}]", "b.yaml: robots[0].pose_type: expected one of odometry, "
                                            "pose_stamped, got 'odom' (did you mean 'odometry'?)"),
    ("robots: [{pose_topic: /a b}, {}, {}]", "b.yaml: robots[0].pose_topic: expected a ROS topic name"),
    ("watchdog: {pose_timeout: 0}", "b.yaml: watchdog.pose_timeout: expected a positive number (s), at least "
                                    "0.001 and at most 3600, got 0"),
    ("zenoh: {connect: [garbage]}",
     "b.yaml: zenoh.connect[0]: expected a Zenoh endpoint <protocol>/<address>"),
    ("gates: {workspace: [[0, 0], [1, 1]]}", "b.yaml: gates.workspace: expected a workspace that holds the "
                                             "mission's poses, target and obstacles"),
    ("gates: {workspace: [[1, 0], [0, 1]]}", "b.yaml: gates.workspace: expected [[x_min, y_min], [x_max, "
                                             "y_max]]"),
    ("gates: {max_clock_offset: -1}", "b.yaml: gates.max_clock_offset: expected a non-negative number (s)"),
    ("ros: {domain_id: 300}", "b.yaml: ros.domain_id: expected a ROS domain id 0..232, got 300"),
    ("zenoh: {mode: router}", "b.yaml: zenoh.mode: expected one of peer, client, got 'router'"),
    ("zenoh: {connect: [7447]}", "b.yaml: zenoh.connect[0]: expected an endpoint like tcp/localhost:7447"),
    ("target: {pose_topic: /t}\nrobots: {}", "b.yaml: robots: expected a list of 3 robots"),
    ("estop_topic: 3", "b.yaml: estop_topic: expected a ROS topic name (letters, digits, _ and / separators, "
                       "e.g. /robot1/odom), got 3"),
    ("watchdog: null", "b.yaml: watchdog: expected a mapping with keys pose_timeout, max_lag, got null"),
    ("gates: {max_clock_offset: null}\nzenoh: {config_file: missing.json5}",
     "b.yaml: zenoh.config_file: expected an existing Zenoh JSON5 configuration file, got 'missing.json5'"),
    ("ros: {node_name: 3x}", "b.yaml: ros.node_name: expected a node name (letters, digits and _), got '3x'"),
    ("ros: {namespace: lab}", "b.yaml: ros.namespace: expected a namespace like / or /fleet, got 'lab'"),
    # issue 28: each passed the check, then failed as the session opened (a zenoh.ZError traceback), or
    # let one topic drive three robots or stop the robots with their own commands
    ("zenoh: {listen: [tcp/localhost]}", "b.yaml: zenoh.listen[0]: expected a Zenoh endpoint"),
    ("zenoh: {listen: ['tcp/127.0.0.1:99999']}", "b.yaml: zenoh.listen[0]: expected a Zenoh endpoint"),
    ("zenoh: {connect: ['foo/bar:1']}", "b.yaml: zenoh.connect[0]: expected a Zenoh endpoint"),
    ("zenoh: {connect: ['tcp/[::zz]:1']}", "b.yaml: zenoh.connect[0]: expected a Zenoh endpoint"),
    ("robots: [{cmd_vel_topic: /all}, {cmd_vel_topic: /all}, {}]",
     "b.yaml: robots[1].cmd_vel_topic: expected a command topic of this robot's own (robot 1 has it)"),
    ("estop_topic: /robot2/cmd_vel", "b.yaml: estop_topic: expected a topic of its own"),
])
def test_errors_are_one_line(text: str, message: str) -> None:
    with pytest.raises(MissionError) as info:
        parse_bridge_config(text, ESCORT, "b.yaml")
    assert str(info.value).startswith(message)
    assert "\n" not in str(info.value)


def test_a_zenoh_file_that_is_not_json5_is_said_before_the_session(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "z.json5").write_text("{ mode: 'peer', connect: [ }")
    (tmp_path / "bridge.yaml").write_text("zenoh: {config_file: z.json5}\n")
    with pytest.raises(MissionError, match=r"bridge.yaml: zenoh.config_file: expected a Zenoh JSON5 "
                                           r"configuration Zenoh takes"):
        load_bridge_config(tmp_path / "bridge.yaml", ESCORT)
    (tmp_path / "z.json5").write_text("{ mode: 'peer' }")
    assert main(["bridge", "escort", "--robots", str(tmp_path / "bridge.yaml"), "--connect",
                 "tcp/127.0.0.1:7447"]) == 2     # once the file was dropped without a word
    err = capsys.readouterr().err
    assert "--connect: " in err
    assert "names zenoh.config_file" in err
    assert err.count("\n") == 1


def test_target_for_a_move_mission_is_an_error() -> None:
    with pytest.raises(MissionError, match="target: expected no target"):
        parse_bridge_config("target: {pose_topic: /t}", MOVE, "b.yaml")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="does not exist"):
        load_bridge_config(tmp_path / "nope.yaml", ESCORT)


def test_selection() -> None:
    assert parse_selection("all", ESCORT).label == "1_2_3_target"
    s = parse_selection("3, target", ESCORT)
    assert (s.robots, s.target, s.obstacles) == ((2,), True, ())
    with pytest.raises(ValueError, match=r"expected robot numbers 1\.\.3"):
        parse_selection("4", ESCORT)
    with pytest.raises(ValueError, match="has no target"):
        parse_selection("target", MOVE)


@pytest.mark.parametrize("command", ["bridge", "fleet"])
def test_commands_report_user_errors_in_one_line(command: str, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main([command, str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("clusterspace: error: ")
    assert err.count("\n") == 1
    bad = tmp_path / "bridge.yaml"
    bad.write_text("watchdog: {timeout: 1}\n")
    option = "--robots" if command == "bridge" else "--config"
    assert main([command, "escort", option, str(bad)]) == 2
    err = capsys.readouterr().err
    assert "watchdog.timeout: unknown key; did you mean 'pose_timeout'?" in err
    assert err.count("\n") == 1


def test_add_commands_builds_both_subcommands() -> None:
    import argparse

    parser = argparse.ArgumentParser(prog="clusterspace")
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_commands(sub)
    args = parser.parse_args(["fleet", "escort", "--robots", "1,2", "--connect", "tcp/127.0.0.1:1"])
    assert (args.command, args.robots, args.connect) == ("fleet", "1,2", ["tcp/127.0.0.1:1"])
    args = parser.parse_args(["bridge", "escort", "--robots", "b.yaml", "--duration", "3"])
    assert (args.robots, args.duration) == ("b.yaml", 3.0)


# -- the middleware: transport: in bridge.yaml, --transport, and the dds extra's errors ------------------

def test_transport_key() -> None:
    assert parse_bridge_config("", ESCORT, "b.yaml").transport.middleware == "zenoh"
    config = parse_bridge_config("transport: dds\nros: {domain_id: 9}", ESCORT, "b.yaml")
    assert (config.transport.middleware, config.transport.domain_id) == ("dds", 9)


@pytest.mark.parametrize(("text", "message"), [
    ("transport: udp", "b.yaml: transport: expected one of zenoh, dds, got 'udp'"),
    ("transport: dds\nros: {humble: true}", "b.yaml: ros.humble: expected false with transport: dds"),
])
def test_transport_errors_are_one_line(text: str, message: str) -> None:
    with pytest.raises(MissionError) as info:
        parse_bridge_config(text, ESCORT, "b.yaml")
    assert str(info.value).startswith(message)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("option", [["--connect", "tcp/127.0.0.1:7447"], ["--humble"]])
@pytest.mark.parametrize("command", ["bridge", "fleet"])
def test_zenoh_options_with_dds_are_user_errors(command: str, option: list[str],
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main([command, "escort", "--transport", "dds", *option]) == 2
    err = capsys.readouterr().err
    assert err == f"clusterspace: error: {option[0]} applies to --transport zenoh only (this run uses dds)\n"


@pytest.mark.parametrize("command", [["bridge", "escort"], ["pilot", "escort", "--bridge"]])
def test_missing_rclpy_is_a_one_line_error_that_says_how_to_install(
        command: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """... said before anything compiles (every kernel counted as not compiled yet: a compile's notice
    would come first)."""
    import clusterspace._jit as jit
    from clusterspace.ros2 import dds

    monkeypatch.setitem(sys.modules, "rclpy", None)  # what `import rclpy` meets without the dds extra
    monkeypatch.setattr(jit, "needs_compile", lambda name: True)
    dds.rclpy_module.cache_clear()
    try:
        assert main([*command, "--transport", "dds", "--duration", "1"]) == 2
    finally:
        dds.rclpy_module.cache_clear()
    err = capsys.readouterr().err
    assert err.startswith("clusterspace: error: --transport dds needs rclpy (")
    assert "pip install 'clusterspace[dds]'" in err
    assert err.count("\n") == 1


def test_bootstrap_guard_without_the_library_path_is_explained(tmp_path: Path) -> None:
    """ros-wheels-bootstrapper's guard variable set without its LD_LIBRARY_PATH: rclpy cannot load."""
    pytest.importorskip("ros_wheels_bootstrapper", reason="only the dds extra's wheels have the guard")
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    env["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] = "1"
    run = subprocess.run([sys.executable, "-m", "clusterspace", "bridge", "escort", "--transport", "dds",
                          "--duration", "1"], env=env, cwd=tmp_path, capture_output=True, text=True,
                         timeout=60, check=False)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1, run.stderr
    assert "_ROS_WHEELS_BOOTSTRAP_COMPLETE is set" in run.stderr
    assert "unset it" in run.stderr


def test_rclpy_is_imported_only_when_dds_is_chosen() -> None:
    code = ("import sys, clusterspace, clusterspace.cli, clusterspace.ros2.bridge, clusterspace.ros2.fleet, "
            "clusterspace.ros2.middleware, clusterspace.ros2.dds; print(sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('rclpy', 'rosidl_parser', 'lark')))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert run.stdout.strip() == "[]"
