"""Raw bytes or rclpy's message classes for ``--transport dds``: what a message costs each way.

The bridge over DDS can either (raw) build messages with our codec (``clusterspace.ros2.wire.Codec``,
rosbags), serialize them to CDR and hand rclpy the bytes (``Publisher.publish(bytes)``; subscriptions
with ``raw=True`` hand back bytes that the codec decodes), or (typed) build rclpy's own message objects
and let rclpy convert them (``Publisher.publish(msg)``; subscriptions deliver rclpy objects). Per message
type the bridge and the fleet use, this prints the microseconds of:

* ``send``: building the message from numbers and publishing it on a Fast DDS publisher that has one
  matched subscription (in another context of this process, never spun, so its cost is not counted);
* ``receive``: turning the CDR bytes that arrive into the numbers the bridge uses — ``Codec.deserialize``
  then ``pose_of``/``twist_of`` (raw), or ``rclpy.serialization.deserialize_message`` then the same readers
  (typed: what rclpy's typed take does after the middleware hands it the bytes).

Run: ``.venv/bin/python benchmarks/bench_ros2_codec.py`` (needs the ``dds`` extra). Best of 5 rounds.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable

import numpy as np

from clusterspace.ros2.wire import Codec

ROUNDS, CALLS = 5, 3000


def best_us(function: Callable[[], object], calls: int = CALLS) -> float:
    best = float("inf")
    for _ in range(ROUNDS):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def row(name: str, figures: np.ndarray) -> str:
    return f"{name:<32}" + "".join(f"{v:>{w}.1f}" for v, w in zip(figures, (10, 12, 10, 12), strict=True))


def main() -> None:
    with warnings.catch_warnings():  # lark 0.12 (rosidl_parser) imports the deprecated sre_parse
        warnings.filterwarnings("ignore", "module 'sre_(parse|constants)' is deprecated", DeprecationWarning)
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.serialization import deserialize_message, serialize_message
        from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension

        contexts = [rclpy.Context(), rclpy.Context()]
        domain = 100 + os.getpid() % 100
        for context in contexts:
            rclpy.init(context=context, domain_id=domain,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        sender = Node("bench_sender", context=contexts[0])
        receiver = Node("bench_receiver", context=contexts[1])

    codec = Codec()
    pose, velocity, labels = (1.0, 2.0, 0.3), (0.4, 0.0, -0.1), "t,status,safety," + ",".join("v" * 9)
    values = list(np.linspace(0.0, 1.0, 12))

    def typed_twist() -> Twist:
        m = Twist()
        m.linear.x, m.linear.y, m.angular.z = 0.4, 0.0, -0.1
        return m

    def typed_odometry() -> Odometry:
        m = Odometry()
        m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_000, 250_000_000
        m.header.frame_id, m.child_frame_id = "map", "robot1/odom"
        m.pose.pose.position.x, m.pose.pose.position.y = pose[0], pose[1]
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = np.sin(pose[2] / 2), np.cos(pose[2] / 2)
        m.twist.twist.linear.x, m.twist.twist.angular.z = velocity[0], velocity[2]
        return m

    def typed_array() -> Float64MultiArray:
        m = Float64MultiArray()
        m.layout.dim = [MultiArrayDimension(label=labels, size=len(values), stride=len(values))]
        m.data = values
        return m

    cases: list[tuple[str, type, Callable[[], object], Callable[[], object], Callable[[object], object]]] = [
        ("geometry_msgs/msg/Twist", Twist, lambda: codec.twist(0.4, 0.0, -0.1), typed_twist, codec.twist_of),
        ("nav_msgs/msg/Odometry", Odometry,
         lambda: codec.pose_message("nav_msgs/msg/Odometry", 1_700_000_000_250_000_000, "map", "robot1/odom",
                                    pose, velocity),
         typed_odometry, codec.pose_of),
        ("std_msgs/msg/Float64MultiArray", Float64MultiArray, lambda: codec.float64_array(labels, values),
         typed_array, lambda m: m.data[0]),  # type: ignore[attr-defined]
        ("std_msgs/msg/Bool", Bool, lambda: codec.bool_message(True), lambda: Bool(data=True),
         lambda m: m.data),  # type: ignore[attr-defined]
    ]
    print(f"per message, µs (best of {ROUNDS} x {CALLS} calls); Fast DDS, one matched subscription")
    print(f"{'type':<32}{'send raw':>10}{'send typed':>12}{'recv raw':>10}{'recv typed':>12}")
    totals = np.zeros(4)
    for typename, cls, build_raw, build_typed, read in cases:
        publisher = sender.create_publisher(cls, "/bench/" + typename.split("/")[-1].lower(), 10)
        receiver.create_subscription(cls, publisher.topic_name, lambda m: None, 10, raw=True)
        deadline = time.monotonic() + 5
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        wire = serialize_message(build_typed())
        p, t, b_raw, b_typed, r = publisher, typename, build_raw, build_typed, read
        figures = np.array([
            best_us(lambda: p.publish(codec.serialize(b_raw(), t))),  # noqa: B023 - called right here
            best_us(lambda: p.publish(b_typed())),  # noqa: B023
            best_us(lambda: r(codec.deserialize(wire, t))),  # noqa: B023
            best_us(lambda: r(deserialize_message(wire, cls))),  # noqa: B023
        ])
        totals += figures
        print(row(typename, figures))
    print(row("sum of the four", totals))
    sender.destroy_node()
    receiver.destroy_node()
    for context in contexts:
        context.shutdown()


if __name__ == "__main__":
    main()
