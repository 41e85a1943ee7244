"""Simulated robots, target and obstacles as ROS 2 nodes: the hardware side of the bridge, without hardware.

Each selected robot subscribes to its ``geometry_msgs/Twist`` command topic and moves in the
simulator's world (:mod:`clusterspace.sim.world`: the robots' limits and exact integration at the
mission's physics rate); the target and the obstacles follow their mission paths. Every body publishes
its pose (``nav_msgs/Odometry`` or ``geometry_msgs/PoseStamped``, per the bridge configuration) at the
tracker rate with the mission's tracker model: the pose of ``tracker.latency`` ago, Gaussian noise and
dropouts, drawn from a generator seeded by the mission seed and the selection. It ticks on
:func:`clusterspace.clock.ticks`: after a stall the target and obstacles are where the mission time says,
and the robots have lost the motion of the ticks skipped.

A robot whose last command is older than ``cmd_timeout`` stops, as real robot bases do. Run the bodies
in one process or several (``--robots 1,2,target`` and ``--robots 3``), e.g. to kill one robot's
process and watch the bridge's watchdog stop the others. Run it with ``clusterspace fleet MISSION`` or
``python -m clusterspace fleet``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from clusterspace.clock import ticks
from clusterspace.missions import Mission
from clusterspace.ros2.config import BodyTopics, BridgeConfig, check_run
from clusterspace.ros2.middleware import Callback, RosPublisher
from clusterspace.ros2.nodes import open_node
from clusterspace.ros2.wire import Attachment, Codec, QoS
from clusterspace.sensing.tracker import NOISE_BLOCK, draw_noise
from clusterspace.sim.world import advance, sense, tables, world

__all__ = ["parse_selection", "run_fleet"]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class Selection:
    """Which bodies one fleet process simulates (0-based robot and obstacle indices)."""

    robots: tuple[int, ...]
    target: bool
    obstacles: tuple[int, ...]

    @property
    def label(self) -> str:
        """``"1_2_target"``: the selection as a node-name suffix."""
        parts = [str(i + 1) for i in self.robots] + (["target"] if self.target else [])
        parts += [f"obstacle{j + 1}" for j in self.obstacles]
        return "_".join(parts)


def parse_selection(text: str, mission: Mission) -> Selection:
    """``"all"`` (default), or a comma-separated list of robot numbers (1-based), ``target``,
    ``obstacles`` (all of them) and ``obstacle<j>``, e.g. ``"1,2,target"``."""
    n, k = len(mission.initial_poses), len(mission.obstacles)
    has_target = mission.target is not None
    words = [w.strip() for w in text.split(",") if w.strip()]
    if not words:
        raise ValueError(f"--robots expects e.g. all, 1,2 or 3,target, got {text!r}")
    robots: set[int] = set()
    obstacles: set[int] = set()
    target = False
    for word in words:
        if word == "all":
            robots |= set(range(n))
            obstacles |= set(range(k))
            target = target or has_target
        elif word == "target":
            if not has_target:
                raise ValueError(f"--robots: the {mission.mission.type} mission has no target")
            target = True
        elif word == "obstacles":
            obstacles |= set(range(k))
        elif word.startswith("obstacle") and word[8:].isdigit() and 1 <= int(word[8:]) <= k:
            obstacles.add(int(word[8:]) - 1)
        elif word.isdigit() and 1 <= int(word) <= n:
            robots.add(int(word) - 1)
        else:
            raise ValueError(f"--robots: expected robot numbers 1..{n}, target, obstacles or obstacle1..{k}, "
                             f"got {word!r}")
    return Selection(tuple(sorted(robots)), target, tuple(sorted(obstacles)))


class _Commands:
    """The newest Twist per simulated robot and when it arrived (monotonic s)."""

    def __init__(self, count: int) -> None:
        self._lock = threading.Lock()
        self.body = np.zeros((count, 3))
        self.arrived = np.full(count, -np.inf)
        self.received = np.zeros(count, dtype=np.int64)

    def callback(self, index: int) -> Callback:
        def on_twist(message: object, attachment: Attachment | None) -> None:
            command = Codec.twist_of(message)
            with self._lock:
                self.body[index] = command
                self.arrived[index] = time.monotonic()
                self.received[index] += 1
        return on_twist

    def current(self, now: float, timeout: float) -> Array:
        with self._lock:
            live = (now - self.arrived) <= timeout
            return np.where(live[:, None], self.body, 0.0)


def run_fleet(mission: Mission, config: BridgeConfig, selection: Selection, *,
              duration: float | None = None, seed: int | None = None, cmd_timeout: float = 0.5,
              stop: threading.Event | None = None, out: TextIO | None = None) -> int:
    """Simulate the ``selection`` of the mission's bodies until ``stop`` is set (or ``duration`` s);
    returns the number of tracker ticks run."""
    check_run(config, mission, duration)
    if not (math.isfinite(cmd_timeout) and cmd_timeout > 0):
        raise ValueError(f"--cmd-timeout must be positive, got {cmd_timeout}")
    stop = stop or threading.Event()
    tracker = mission.tracker
    period = tracker.period
    robots_sel = list(selection.robots)
    poses = np.array([mission.initial_poses[i] for i in robots_sel], dtype=np.float64).reshape(1, -1, 3)
    topics: list[BodyTopics] = [config.robots[i] for i in robots_sel]
    if selection.target:
        assert config.target is not None
        topics.append(config.target)
    topics += [config.obstacles[j] for j in selection.obstacles]
    obstacles = tuple(mission.obstacles[j] for j in selection.obstacles)
    target = mission.target if selection.target else None
    model, state = world(mission, poses, np.array([[ob.position for ob in obstacles]]).reshape(1, -1, 2),
                         np.array([[ob.velocity for ob in obstacles]]).reshape(1, -1, 2), target=target,
                         obstacles=obstacles)
    m = len(topics)
    base_seed = mission.seed if seed is None else seed
    generators = [np.random.default_rng([base_seed, *[i + 1 for i in robots_sel], 100 * selection.target,
                                         *[1000 + j for j in selection.obstacles]])]
    normals, uniforms = np.empty((1, NOISE_BLOCK, m, 3)), np.empty((1, NOISE_BLOCK, m))
    measured = np.empty((m, 3))
    commands = _Commands(len(robots_sel))
    count = 0
    with open_node(f"clusterspace_fleet_{selection.label}", config.transport, config.namespace) as node:
        publishers: list[RosPublisher] = [node.publisher(b.pose_topic, b.pose_type, QoS(depth=5))
                                       for b in topics]
        for index, i in enumerate(robots_sel):
            cmd_topic = config.robots[i].cmd_vel_topic
            assert cmd_topic is not None
            node.subscribe(cmd_topic, "geometry_msgs/msg/Twist", commands.callback(index))
        for tick in ticks(period, stop, duration=duration):
            row = count % NOISE_BLOCK
            if row == 0:
                draw_noise(generators, normals, uniforms)
            sense(0, model, state, normals[0, row], uniforms[0, row], measured)
            stamp = time.time_ns() - round(tracker.latency * 1e9)
            for b, (publisher, body) in enumerate(zip(publishers, topics, strict=True)):
                if not np.all(np.isfinite(measured[b])):
                    continue  # lost
                twist = state.velocity[0, b] if b < len(robots_sel) else (0.0, 0.0, 0.0)
                child = body.pose_topic.strip("/")
                publisher.publish(node.codec.pose_message(body.pose_type, stamp, "map", child, measured[b],
                                                          twist))
            command = np.ascontiguousarray(commands.current(time.monotonic(), cmd_timeout))
            advance(0, model, state, tables(target, obstacles, np.array([tick.t]), model.substeps, model.dt),
                    0, command)
            count += 1
        received = ", ".join(f"robot {i + 1} {int(c)}"
                             for i, c in zip(robots_sel, commands.received, strict=True)) or "none"
        print(f"fleet {mission.name} ({selection.label}): {count} ticks; commands received: {received}; "
              f"rejected messages: {node.error_summary()}", file=out or sys.stdout, flush=True)
    return count

