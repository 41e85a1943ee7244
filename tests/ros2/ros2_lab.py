"""A small ROS 2 "lab" written with plain rclpy and its own message classes, to test clusterspace against.

Nothing here imports clusterspace: these are the robots and tools of somebody else's lab, run as separate
processes by tests/test_ros2_dds.py. The domain and discovery come from the environment
(``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``), as for any ROS 2 program.

``robots``: differential-drive robots that integrate the ``geometry_msgs/Twist`` they receive on
``/<name>/cmd_vel`` (stopping when the last one is older than 0.5 s) and publish ``nav_msgs/Odometry`` on
``/<name>/odom`` at 20 Hz; optionally a static target on ``/target/odom``. On SIGINT or SIGTERM it prints
one JSON line: per robot, the Twists received and the last one.

``listen``: subscribes to ``/robot<i>/odom`` of n robots and sends a constant Twist to ``/robot1/cmd_vel``
for a few seconds from the first message, then prints one JSON line: per robot, the Odometry messages
received and the last pose.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Callable

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions

RATE = 20.0        # Hz, odometry
CMD_TIMEOUT = 0.5  # s


def yaw_of(message: Odometry) -> float:
    q = message.pose.pose.orientation
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odometry(name: str, x: float, y: float, yaw: float, stamp: object) -> Odometry:
    message = Odometry()
    message.header.stamp = stamp
    message.header.frame_id = "map"
    message.child_frame_id = f"{name}/base_link"
    message.pose.pose.position.x, message.pose.pose.position.y = x, y
    message.pose.pose.orientation.z, message.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return message


class Robots(Node):
    def __init__(self, robots: dict[str, list[float]], target: list[float] | None,
                 best_effort: set[str]) -> None:
        super().__init__("lab_robots_" + "_".join(robots))
        self.poses = robots
        self.twist = {name: (0.0, 0.0) for name in robots}
        self.arrived = {name: -math.inf for name in robots}
        self.received = {name: 0 for name in robots}
        self.last: dict[str, list[float] | None] = {name: None for name in robots}
        self.odom = {}
        for name in robots:
            qos = qos_profile_sensor_data if name in best_effort else QoSProfile(depth=10)
            self.odom[name] = self.create_publisher(Odometry, f"/{name}/odom", qos)
            self.create_subscription(Twist, f"/{name}/cmd_vel", self._on_twist(name), 10)
        self.target = target
        self.target_pub = self.create_publisher(Odometry, "/target/odom", 10) if target else None
        self.tick = time.monotonic()
        self.create_timer(1.0 / RATE, self._step)

    def _on_twist(self, name: str) -> Callable[[Twist], None]:
        def on_twist(message: Twist) -> None:
            self.twist[name] = (message.linear.x, message.angular.z)
            self.arrived[name] = time.monotonic()
            self.received[name] += 1
            self.last[name] = [message.linear.x, message.linear.y, message.angular.z]
        return on_twist

    def _step(self) -> None:
        now = time.monotonic()
        dt, self.tick = now - self.tick, now
        stamp = self.get_clock().now().to_msg()
        for name, pose in self.poses.items():
            v, w = self.twist[name] if now - self.arrived[name] <= CMD_TIMEOUT else (0.0, 0.0)
            pose[0] += v * math.cos(pose[2]) * dt
            pose[1] += v * math.sin(pose[2]) * dt
            pose[2] = math.atan2(math.sin(pose[2] + w * dt), math.cos(pose[2] + w * dt))
            self.odom[name].publish(odometry(name, *pose, stamp))
        if self.target_pub is not None and self.target is not None:
            self.target_pub.publish(odometry("target", self.target[0], self.target[1], 0.0, stamp))

    def report(self) -> dict[str, object]:
        return {name: {"received": self.received[name], "last": self.last[name]} for name in self.poses}


class Listener(Node):
    def __init__(self, robots: int, command: list[float]) -> None:
        super().__init__("lab_listener")
        self.seen: dict[str, dict[str, object]] = {}
        for i in range(1, robots + 1):
            self.create_subscription(Odometry, f"/robot{i}/odom", self._on_odom(str(i)), 10)
        self.cmd = self.create_publisher(Twist, "/robot1/cmd_vel", 10)
        self.command = command
        self.create_timer(0.1, self._send)

    def _on_odom(self, key: str) -> Callable[[Odometry], None]:
        def on_odom(message: Odometry) -> None:
            entry = self.seen.setdefault(key, {"received": 0, "first": None})
            pose = [message.pose.pose.position.x, message.pose.pose.position.y, yaw_of(message)]
            entry["received"] = int(entry["received"]) + 1  # type: ignore[call-overload]
            entry["first"] = entry["first"] or pose
            entry["last"] = pose
            entry["frame"] = message.header.frame_id
        return on_odom

    def _send(self) -> None:
        message = Twist()
        message.linear.x, message.angular.z = self.command[0], self.command[2]
        self.cmd.publish(message)


#: s a listener waits for the first Odometry message.
STARTUP = 30.0


def _pose(text: str) -> tuple[str, list[float]]:
    name, _, numbers = text.partition(":")
    return name, [float(v) for v in numbers.split(",")]


def main() -> int:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="mode", required=True)
    robots = sub.add_parser("robots")
    robots.add_argument("--robot", action="append", type=_pose, required=True, metavar="NAME:X,Y,YAW")
    robots.add_argument("--target", metavar="X,Y")
    robots.add_argument("--best-effort", action="append", default=[], metavar="NAME")
    listen = sub.add_parser("listen")
    listen.add_argument("--robots", type=int, required=True)
    listen.add_argument("--seconds", type=float, required=True,
                        help="how long to listen after the first message")
    listen.add_argument("--cmd", default="0.2,0,0.1")
    args = parser.parse_args()

    # SIGINT and SIGTERM end the spin between callbacks (rclpy's own handlers shut the context down, and a
    # timer callback running at that moment fails to publish).
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stopped: list[int] = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda received, _frame: stopped.append(received))
    if args.mode == "robots":
        target = [float(v) for v in args.target.split(",")] if args.target else None
        node: Robots | Listener = Robots(dict(args.robot), target, set(args.best_effort))
        print("ready", flush=True)
        while not stopped and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
        print(json.dumps(node.report()), flush=True)
    else:
        node = Listener(args.robots, [float(v) for v in args.cmd.split(",")])
        # --seconds from the first message on: the fleet may still be starting (slower on a loaded machine).
        end = time.monotonic() + STARTUP
        first = False
        while time.monotonic() < end and not stopped and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if node.seen and not first:
                first, end = True, time.monotonic() + args.seconds
        print(json.dumps(node.seen), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
