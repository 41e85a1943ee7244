"""Latency of the live bridge end to end: a pose published -> the Twist computed from it, at the robot.

For each transport (``zenoh``, ``dds``) and cluster size (3 robots: the triangle; 24: ``polygon``), this
runs ``clusterspace bridge`` as a subprocess on an escort mission at 30 Hz (for zenoh, with a router
subprocess) against this process, which plays every robot and the target through the same transport: it
publishes all their poses (``nav_msgs/Odometry``) together, 30 times a second on average at random
instants (a Poisson process, so that about a third of the ticks find no new pose), and records every
``geometry_msgs/Twist`` that arrives and every monitoring message (``/clusterspace/cluster_state``: the
tick's mission time and controller status).

The bridge samples its inbox at the start of each tick, so how long a pose waits for the next tick depends
only on when it was published (up to a period, 33 ms at 30 Hz). What is measured excludes that wait: the
latency of tick k is *Twist received - b_k*, where b_k is the latest moment a pose could be published and
still be used by tick k. The ticks are periodic, b_k = S + k/30 s; S is fitted from the controller status
of every tick (``held`` when no new pose had arrived since the previous tick; ``ok``, ``near_singular``
and ``stalled`` when one had) against the random publication instants. Twists are assigned to ticks by
the bridge's source timestamps (rmw_zenoh attachment / DDS sample info). The figure is what a lab sees
when its tracker publishes just in time: pose transport, the bridge's wake-up, controller, limits and
publication of every robot's Twist, and Twist transport, with this process's own callback time (one
process receives all n robots' Twists).

Run from the repository root: ``.venv/bin/python benchmarks/bench_ros2_latency.py [--seconds 20]
[--sizes 3,24] [--transports zenoh,dds]`` (dds needs the ``dds`` extra). Figures are printed, never
asserted.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from clusterspace.clusters import polygon
from clusterspace.ros2.middleware import Callback
from clusterspace.ros2.nodes import open_node
from clusterspace.ros2.transport import Transport
from clusterspace.ros2.wire import Attachment
from clusterspace.status import Status

RATE = 30.0
PERIOD = 1.0 / RATE
#: Controller status codes of the monitoring topics (docs/ros2.md): ``held`` means a measurement was lost
#: this tick; ``stale``, ``singular`` and ``stopped`` say nothing about it; every other code means all were
#: fresh.
HELD, UNKNOWN = Status.held, (Status.stale, Status.singular, Status.stopped)
WARM_UP = 3.0  # s of mission time not scored (discovery, the first poses, the controller's first calls)


def mission_text(n: int) -> str:
    """An escort of a static target at 30 Hz; n = 3 is the triangle, larger n a regular polygon."""
    if n == 3:
        cluster, shape = "triangle", "{p: 2.0, q: 2.0, beta: 60deg}"
        radius = 2.0 / math.sqrt(3.0)
    else:
        radius = 0.4 * n / math.pi + 1.2  # neighbours about 0.8 m apart
        names = polygon.definition(n).shape_variables
        values = polygon.regular_shape(n, radius)
        cluster = f"{{name: polygon, n: {n}}}"
        shape = "{" + ", ".join(f"{k}: {float(v):.12g}" for k, v in zip(names, values, strict=True)) + "}"
    poses = "\n".join(f"    - [{p[0]:.6f}, {p[1]:.6f}, 0.0]" for p in formation(n, radius))
    return f"""\
name: latency_{n}
description: Latency benchmark, {n} robots escorting a static target at 30 Hz.
duration: 600
seed: 1
cluster: {cluster}
robots:
  model: differential_drive
  max_speed: 0.5
  max_turn_rate: 2.0
  initial_poses:
{poses}
target:
  position: [0.0, 0.0]
tracker: {{rate: {RATE:g}, position_noise: 0.0, heading_noise: 0.0, latency: 0.0}}
mission:
  type: escort
  shape: {shape}
  orientation: 0deg
"""


def formation(n: int, radius: float) -> list[tuple[float, float]]:
    """Robot i at angle 2πi/n counter-clockwise from +y (robot 1 due north), as the polygon orders them."""
    angles = 2 * math.pi * np.arange(n) / n
    return [(float(-radius * math.sin(a)), float(radius * math.cos(a))) for a in angles]


class Recorder:
    """Arrival (monotonic s) and bridge source timestamp (ns) of every Twist and monitoring message."""

    def __init__(self, n: int) -> None:
        self.lock = threading.Lock()
        self.twists: list[list[tuple[float, int]]] = [[] for _ in range(n)]
        self.ticks: list[tuple[float, int, float, int, int]] = []  # arrival, stamp, t, status, safety

    def on_twist(self, i: int) -> Callback:
        def callback(message: object, attachment: Attachment | None) -> None:
            arrived = time.monotonic()
            assert attachment is not None
            with self.lock:
                self.twists[i].append((arrived, attachment.source_timestamp))
        return callback

    def on_state(self, message: object, attachment: Attachment | None) -> None:
        arrived = time.monotonic()
        assert attachment is not None
        data = message.data  # type: ignore[attr-defined]
        with self.lock:
            self.ticks.append((arrived, attachment.source_timestamp, float(data[0]), int(data[1]),
                               int(data[2])))


def fit_start(published: np.ndarray, k: np.ndarray, fresh: np.ndarray, guess: float) -> tuple[float, int]:
    """The S (monotonic s) for which 'some pose batch was published in (S + (k-1)T, S + kT]' agrees with
    ``fresh`` on the most ticks; returns S and the number of ticks that disagree."""
    best = (math.inf, guess)
    for start in np.arange(guess - 2 * PERIOD, guess + PERIOD, 5e-5):
        hi = np.searchsorted(published, start + k * PERIOD, side="right")
        lo = np.searchsorted(published, start + (k - 1) * PERIOD, side="right")
        wrong = int(np.count_nonzero((hi > lo) != fresh))
        best = min(best, (wrong, float(start)))
    return best[1], int(best[0])


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_case(transport: str, n: int, seconds: float, workdir: Path) -> str:
    mission = workdir / f"latency_{n}.yaml"
    mission.write_text(mission_text(n))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    router = None
    if transport == "zenoh":
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        router = subprocess.Popen([sys.executable, "-m", "clusterspace", "router", "--listen", endpoint],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        time.sleep(1.0)
        node_transport = Transport(connect=(endpoint,), listen=("tcp/127.0.0.1:0",))
        options = ["--connect", endpoint]
    else:
        domain = 150 + os.getpid() % 80
        env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        node_transport = Transport(middleware="dds", domain_id=domain)
        options = ["--transport", "dds"]
    recorder = Recorder(n)
    radius = 2.0 / math.sqrt(3.0) if n == 3 else 0.4 * n / math.pi + 1.2
    rng = np.random.default_rng(n)
    published: list[float] = []
    try:
        with open_node("latency_robots", node_transport) as node:
            bodies = [(f"/robot{i + 1}/odom", (x, y, 0.0)) for i, (x, y) in enumerate(formation(n, radius))]
            bodies.append(("/target/odom", (0.0, 0.0, 0.0)))
            pubs = [(node.publisher(topic, "nav_msgs/msg/Odometry"),
                     node.codec.pose_message("nav_msgs/msg/Odometry", 0, "map", topic.strip("/"), pose))
                    for topic, pose in bodies]
            for i in range(n):
                node.subscribe(f"/robot{i + 1}/cmd_vel", "geometry_msgs/msg/Twist", recorder.on_twist(i))
            node.subscribe("/clusterspace/cluster_state", "std_msgs/msg/Float64MultiArray", recorder.on_state)
            command = [sys.executable, "-m", "clusterspace", "bridge", str(mission), *options,
                       "--duration", f"{seconds + WARM_UP:g}"]
            bridge = subprocess.Popen(command, env=env, cwd=workdir, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
            at = time.monotonic() + 0.5
            while bridge.poll() is None:
                at += rng.exponential(PERIOD)
                time.sleep(max(0.0, at - time.monotonic()))
                published.append(time.monotonic())
                for publisher, message in pubs:
                    publisher.publish(message)
            out, err = bridge.communicate()
            time.sleep(0.3)
    finally:
        if router is not None:
            router.terminate()
            router.wait(timeout=10)
    if bridge.returncode != 0:
        return f"{transport:<6}{n:>4} robots: the bridge failed: {err.strip().splitlines()[-1:]}"

    ticks = np.array([row for row in recorder.ticks], dtype=np.float64)
    ticks = ticks[np.argsort(ticks[:, 1])]
    k = np.rint(ticks[:, 2] / PERIOD).astype(np.int64)
    scored = (ticks[:, 2] >= WARM_UP) & ~np.isin(ticks[:, 3], UNKNOWN)
    guess = float(np.median(ticks[scored, 0] - k[scored] * PERIOD)) - 0.002
    start, wrong = fit_start(np.asarray(published), k[scored], ticks[scored, 3] != HELD, guess)
    latencies = []
    for i in range(n):
        twists = np.asarray(recorder.twists[i], dtype=np.float64)
        index = np.searchsorted(ticks[:, 1], twists[:, 1])   # the tick whose monitoring follows the Twist
        keep = index < len(ticks)
        index, arrived = index[keep], twists[keep, 0]
        keep = ticks[index, 2] >= WARM_UP
        latencies.append(arrived[keep] - (start + k[index[keep]] * PERIOD))
    ms = np.concatenate(latencies) * 1e3
    behind = int(np.count_nonzero(ticks[:, 4] == 3))
    held = int(np.count_nonzero(ticks[scored, 3] == HELD))
    summary = next((line.strip() for line in out.splitlines() if "ticks by safety state" in line), "")
    return (f"{transport:<6}{n:>4} robots: {ms.size:>6} Twists over {int(scored.sum())} ticks; latency p50 "
            f"{np.percentile(ms, 50):5.2f} ms, p95 {np.percentile(ms, 95):5.2f} ms, max {ms.max():6.2f} ms "
            f"(fit: {wrong}/{int(scored.sum())} ticks disagree, {held} held; {behind} ticks behind; "
            f"{summary})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="scored seconds per case (default 20)")
    parser.add_argument("--sizes", default="3,24")
    parser.add_argument("--transports", default="zenoh,dds")
    args = parser.parse_args()
    print(f"bridge at {RATE:g} Hz; pose -> Twist at the robot, the wait for the next tick excluded")
    with tempfile.TemporaryDirectory() as tmp:
        for transport in args.transports.split(","):
            for n in (int(v) for v in args.sizes.split(",")):
                print(run_case(transport, n, args.seconds, Path(tmp)), flush=True)


if __name__ == "__main__":
    main()
