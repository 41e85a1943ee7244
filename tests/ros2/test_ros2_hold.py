"""What the controller believes it sent is what the bridge sent (issue 26).

The bridge drives the simulated fleet over Zenoh (a router, the fleet in its own process, the bridge in
this one with a hook that reads its controller after every tick); the test engages the bridge's e-stop
topic while the cluster moves, then releases it. Every tick the bridge sent something to the robots: the
controller's commands, or zero while it held them. The velocity the controller's observer and safety
filter predict the robots with must be what the robots' limit model (``robots.limit_commands``, the
fleet's physics) makes of what was sent, tick by tick: a controller that is not told of a hold goes on
predicting the motion it commanded, which did not happen.
"""

from __future__ import annotations

import io
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from clusterspace import load_mission
from clusterspace.robots import limit_commands
from clusterspace.ros2.bridge import run_bridge
from clusterspace.ros2.config import default_bridge_config
from clusterspace.ros2.transport import Transport
from helpers import Processes, until, zenoh_node

pytestmark = pytest.mark.slow


class Beliefs:
    """A bridge hook that keeps, per tick, what was sent and the velocity the controller predicts the
    robots had over the last period (its observer's, which its safety filter starts from)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple[float, Any, Any, str]] = []

    def before(self, t: float, controller: Any) -> None:
        pass

    def after(self, t: float, controller: Any, obstacles: Any, body: Any, safety: Any, running: bool) -> None:
        believed = controller._state.estimate_velocity[0].copy()   # white box: the prediction itself
        with self.lock:
            self.rows.append((t, np.array(body, dtype=float), believed, safety.name))

    def moving(self) -> int:
        with self.lock:
            return sum(1 for _, body, _, safety in self.rows
                       if safety == "ok" and abs(body[:, 0]).max() > 0.1)


def test_the_controller_predicts_the_robots_from_what_the_bridge_sent(
        router: str, procs: Processes, tmp_path: Path) -> None:
    mission = load_mission("move")
    procs.start("-m", "clusterspace", "fleet", "move", "--connect", router, cwd=tmp_path)
    config = default_bridge_config(mission, Transport(connect=(router,), listen=("tcp/127.0.0.1:0",)))
    beliefs, stop = Beliefs(), threading.Event()
    bridge = threading.Thread(target=run_bridge, args=(mission, config),
                              kwargs={"duration": 60.0, "stop": stop, "hook": beliefs, "out": io.StringIO()})
    with zenoh_node(router) as node:
        estop = node.publisher("/clusterspace/estop", "std_msgs/msg/Bool")
        bridge.start()
        try:
            until(lambda: beliefs.moving() > 15, 60, "the cluster moving under control")
            estop.publish(node.codec.bool_message(True))
            time.sleep(1.5)
            estop.publish(node.codec.bool_message(False))
            time.sleep(2.5)
        finally:
            stop.set()
            bridge.join(timeout=30)
    with beliefs.lock:
        rows = list(beliefs.rows)
    safety = [s for *_, s in rows]
    assert "estop" in safety, safety
    assert safety[-1] == "ok", safety
    limits, dt = mission.robots.limits(), mission.tracker.period
    robots = np.zeros_like(rows[0][1])          # the robots' velocities: at rest before the first command
    gaps = []
    for (t, _, believed, state), (_, sent, _, _) in zip(rows[1:], rows, strict=False):
        limit_commands(np.ascontiguousarray(sent), robots, limits, dt)   # what the last command made of them
        gaps.append((float(np.abs(believed - robots).max()), t, state))
    worst = max(gaps)
    assert worst[0] < 1e-9, f"the controller predicted {worst[0]:.3f} m/s (or rad/s) off what was sent, " \
                            f"at t = {worst[1]:.1f} s ({worst[2]})"
