"""The loops that run a piloted session's control ticks, each in its own thread: a simulation
(:func:`run_simulation`, the simulator's kernels a tick at a time through
:class:`~clusterspace.sim.live.LiveSession`) or real robots (:func:`run_robots`, the ROS 2 bridge with
the pilot as its :class:`~clusterspace.ros2.bridge.TickHook`).

Both call :meth:`Pilot.command <clusterspace.pilot.session.Pilot.command>` before every tick and
:meth:`Pilot.observe <clusterspace.pilot.session.Pilot.observe>` after it, hand the state to ``publish``
(the web server's broadcast), and record every tick to ``run.mcap`` with the pilot's inputs on
:data:`INPUT_TOPIC`. The mission clock starts when the first page connects
(:attr:`Pilot.started <clusterspace.pilot.session.Pilot.started>`): the simulation waits for it; the
bridge runs before it at t = 0, its robots at zero commands (nobody pilots), and records from it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from clusterspace.pilot.session import Pilot

if TYPE_CHECKING:
    from clusterspace.control.controller import ClusterController
    from clusterspace.io.mcap import RunRecorder
    from clusterspace.ros2.config import BridgeConfig
    from clusterspace.sim.live import LiveSession

__all__ = ["INPUT_SCHEMA", "INPUT_TOPIC", "Publish", "run_robots", "run_simulation"]

Array = NDArray[np.float64]
Publish = Callable[[dict[str, Any]], None]

#: The run.mcap channel of the pilot's inputs, one message per tick.
INPUT_TOPIC = "/pilot/input"
_AXIS = {"type": "number", "minimum": -1, "maximum": 1}
#: Its JSON Schema.
INPUT_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "t": {"type": "number"}, "mode": {"type": "string"},
        "axes": {"type": "object", "properties": {
            "x": _AXIS, "y": _AXIS, "turn": _AXIS, "scale": _AXIS,
            "shape": {"type": "object", "additionalProperties": _AXIS}}},
        "hold": {"type": "boolean"}, "held": {"type": "boolean"}, "speed": {"type": "number"},
        "estop": {"type": "boolean"},
        "heartbeat": {"type": "boolean"}, "limit": {"type": "string"},
        "rate": {"type": "array", "items": {"type": ["number", "null"]}},
    },
    "required": ["t", "mode", "axes", "held", "estop", "heartbeat"],
}
#: Ticks further behind their schedule than this (s) are not caught up: the schedule moves on.
MAX_BEHIND = 0.5
#: The duration of a bridge run with no --duration (s): until stopped.
UNTIL_STOPPED = 1e9


def _input_log(recorder: RunRecorder | None) -> Publish:
    """What logs the pilot's inputs on :data:`INPUT_TOPIC` of a recorder's file (nothing without one)."""
    if recorder is None:
        return lambda inputs: None
    import foxglove

    channel = foxglove.Channel(INPUT_TOPIC, schema=INPUT_SCHEMA, context=recorder.context)
    return lambda inputs: channel.log(inputs, log_time=round(inputs["t"] * 1e9))


def run_simulation(session: LiveSession, pilot: Pilot, publish: Publish, stop: threading.Event, *,
                   recorder: RunRecorder | None = None, duration: float | None = None) -> None:
    """Step ``session`` in real time until ``stop`` is set (or for ``duration`` s of mission time), from
    when the first page connects."""
    log_inputs = _input_log(recorder)
    while not pilot.started.wait(0.05):
        if stop.is_set():
            return
    start = time.monotonic()
    last: Array | None = None
    while not stop.is_set() and (duration is None or session.t <= duration + 1e-9):
        delay = start + session.t - time.monotonic()
        if delay > 0 and stop.wait(delay):
            break
        if delay < -MAX_BEHIND:   # a long stall (the machine was busy): move the schedule, do not burst
            start -= delay
        pilot.command(session, last)
        tick = session.step()
        last = tick["desired"]
        if recorder is not None:
            recorder.log_tick(tick)
        log_inputs(pilot.inputs(tick["t"]))
        publish(pilot.observe(tick))


class _BridgeHook:
    """The pilot as the bridge's :class:`~clusterspace.ros2.bridge.TickHook`."""

    def __init__(self, pilot: Pilot, publish: Publish, log_inputs: Publish) -> None:
        self.pilot, self.publish, self.log_inputs = pilot, publish, log_inputs
        self.last: Array | None = None

    def before(self, t: float, controller: ClusterController) -> None:
        self.pilot.command(controller, self.last)

    def after(self, t: float, controller: ClusterController, obstacles: Array | None, body: Array,
              safety: int, running: bool) -> None:
        from clusterspace.ros2.bridge import SAFETY_NAMES

        self.last = controller.desired.copy()
        target = controller.target_estimate[:2] if controller.has_target else np.full(2, np.nan)
        tick = {"t": t, "cluster": controller.cluster, "desired": controller.desired,
                "robots": controller.estimate, "target": target,
                "obstacles": obstacles if obstacles is not None else np.zeros((0, 2)), "commands": body,
                "status": controller.status, "condition": controller.condition}
        if running:
            self.log_inputs(self.pilot.inputs(t))
        self.publish(self.pilot.observe(tick, SAFETY_NAMES[safety]))


def run_robots(pilot: Pilot, config: BridgeConfig, publish: Publish, stop: threading.Event, *,
               recorder: RunRecorder | None = None, duration: float | None = None) -> None:
    """Run the ROS 2 bridge of ``config`` with the pilot until ``stop`` is set (or for ``duration`` s of
    mission time, from when the first page connects); the bridge's watchdogs stay on, and it sends zero
    commands when it ends."""
    from clusterspace.ros2.bridge import run_bridge

    run_bridge(pilot.mission, config, duration=UNTIL_STOPPED if duration is None else duration, stop=stop,
               recorder=recorder, hook=_BridgeHook(pilot, publish, _input_log(recorder)), start=pilot.started)
