"""The live bridge: a mission's :class:`~clusterspace.ClusterController` driving ROS 2 robots.

At the mission's control rate (``tracker.rate``) the bridge takes the newest pose of every robot, of the
target and of the obstacles that arrived since the previous tick (bodies with no new pose are NaN: the
controller holds and ages them, exactly as in the simulator), calls ``ClusterController(mission).step``
and publishes each robot's ``geometry_msgs/Twist``, once per tick: the controller's commands as they are
(within the robots' speed and turn limits; their acceleration limits are the robots' own, which the
controller predicts them with). It also publishes the measured and desired cluster states for monitoring
(``std_msgs/Float64MultiArray``, see :func:`monitoring_labels`). It ticks on
:func:`clusterspace.clock.ticks`: a stalled tick skips the ticks it missed, and the mission time is the
clock's.

Plausibility gates (:class:`PoseGates`, ``gates`` in bridge.yaml): a pose reaches the controller only
when it is finite, inside the workspace, stamped sanely (not ahead of this computer's clock, nor older than
the watchdog allows, by more than ``gates.max_clock_offset``; not older than the body's last pose) and no
farther from the body's last pose than it can move — ``robots.max_speed`` for a robot, ``control.gate_speed``
for the target and obstacles, plus 6 σ of ``tracker.position_noise`` (the law of
:func:`clusterspace.sensing.filters.plausible`). Anything else is dropped and counted; the watchdog then
sees that body's pose age grow, and once it has been stale the body is taken again from its next pose
inside the workspace (it may really have moved). A publisher's sequence number is tracked only from the
messages that pass (:mod:`.node`).

Safety (the :class:`~clusterspace.status.Safety` state of every tick): every robot gets a zero Twist
while any pose has not arrived yet or is older than ``watchdog.pose_timeout`` (wall clock), while the
e-stop topic (``std_msgs/Bool``) last said ``true``, when the controller is stopped (the pilot), when a
tick's commands are ready later than ``watchdog.max_lag`` after its deadline (the loop fell behind), and if
the controller raises. The bridge sends nothing the controller does not know of: it decides the first
four before the step and stops the controller for it (:meth:`~clusterspace.ClusterController.stop`:
zero commands, status ``stopped``, the PID paused), and after a late or failed step it tells the
controller that zero was sent (:meth:`~clusterspace.ClusterController.sent_zero`). So the controller's
observer and safety filter predict the robots from what they were sent. The log says why once when it
stops the robots, then every 10 s while they stay stopped, and when control resumes. On leaving — the
duration is over, Ctrl-C or SIGTERM (set ``stop``) — it sends zero commands before closing the session.

Run it with ``clusterspace bridge MISSION --robots bridge.yaml`` or ``python -m clusterspace bridge``.
"""

from __future__ import annotations

import collections
import contextlib
import csv
import dataclasses
import logging
import math
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

import numpy as np
from numpy.typing import NDArray

from clusterspace.channels import columns, csv_cells
from clusterspace.clock import ticks
from clusterspace.control.controller import ClusterController
from clusterspace.missions import Mission
from clusterspace.ros2.config import BridgeConfig, check_run
from clusterspace.ros2.middleware import SENSOR_QOS, Callback, Rejected, RosNode, RosPublisher
from clusterspace.ros2.nodes import open_node
from clusterspace.ros2.wire import Attachment, Codec, QoS, WireError
from clusterspace.sensing.filters import plausible
from clusterspace.status import Safety

if TYPE_CHECKING:
    from clusterspace.io.mcap import RunRecorder

__all__ = ["PoseGates", "TickHook", "run_bridge"]

Array = NDArray[np.float64]
log = logging.getLogger("clusterspace.ros2")

#: Zero commands sent on shutdown (a few, in case one is lost).
SHUTDOWN_REPEATS = 3
#: s between the log lines that say the robots are still stopped.
STILL_STOPPED_EVERY = 10.0


def monitoring_labels(variables: Sequence[str]) -> str:
    """The label of the monitoring arrays' one dimension: ``"t,status,safety,<variables>"``.

    ``data`` holds the mission time (s), the controller's status and the bridge's safety state as their
    codes (:class:`~clusterspace.status.Status`, :class:`~clusterspace.status.Safety`), then the 3n cluster
    variables in the cluster definition's order (SI units, radians).
    """
    return ",".join(("t", "status", "safety", *variables))


class TickHook(Protocol):
    """What drives a bridge run besides its mission, around every tick (``clusterspace pilot --bridge``)."""

    def before(self, t: float, controller: ClusterController) -> None:
        """Before the tick at mission time ``t``: e.g. set the controller's override and stop."""

    def after(self, t: float, controller: ClusterController, obstacles: Array | None, body: Array,
              safety: Safety, running: bool) -> None:
        """After it: the controller's outputs, the obstacles measured this tick (NaN: not arrived), the
        commands sent, the safety state and whether the mission clock runs (the tick is recorded)."""


class PoseGates:
    """The plausibility gates of the poses of ``m`` bodies (robots first): :meth:`check` raises
    :class:`~clusterspace.ros2.middleware.Rejected` for a pose the controller must not see (see the module
    doc). Thread-safe: the middleware calls it from its threads."""

    def __init__(self, names: list[str], speeds: list[float], noise: float, config: BridgeConfig,
                 period: float) -> None:
        self.names, self.speeds, self.noise, self.period = names, speeds, noise, period
        self.workspace, self.clock = config.gates.workspace, config.gates.max_clock_offset
        self.timeout = config.watchdog.pose_timeout
        m = len(names)
        self._lock = threading.Lock()
        self._pose = np.full((m, 2), np.nan)       # the last pose taken
        self._arrived = np.full(m, -np.inf)        # monotonic s
        self._stamp = np.zeros(m, dtype=np.int64)  # ns, 0: unstamped

    def check(self, index: int, pose: tuple[float, float, float], stamp: int, now: float,
              wall: int) -> None:
        """Take ``pose`` (stamped ``stamp`` ns, 0: unstamped) of body ``index``, arrived at monotonic
        ``now`` s and wall clock ``wall`` ns, or raise ``Rejected``."""
        x, y, _ = pose
        name = self.names[index]
        (x0, y0), (x1, y1) = self.workspace
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise Rejected("outside the workspace", f"{name} at ({x:.4g}, {y:.4g}) m, outside "
                                                    f"gates.workspace "
                           f"[[{x0:g}, {y0:g}], [{x1:g}, {y1:g}]]")
        if stamp and self.clock is not None:
            ahead = (stamp - wall) / 1e9
            if ahead > self.clock:
                raise Rejected("stamp ahead", f"{name}: stamped {ahead:.3g} s ahead of this clock (more than "
                               f"gates.max_clock_offset {self.clock:g} s: are the clocks synchronised?)")
            if -ahead > self.timeout + self.clock:
                raise Rejected("stamp too old", f"{name}: stamped {-ahead:.3g} s ago (watchdog.pose_timeout "
                               f"{self.timeout:g} s + gates.max_clock_offset {self.clock:g} s)")
        with self._lock:
            last, reacquire = self._stamp[index], now - self._arrived[index] > self.timeout
            if stamp and last and stamp < last and not reacquire:
                raise Rejected("stamp out of order", f"{name}: stamped {(last - stamp) / 1e9:.3g} s before "
                               "its last pose")
            elapsed = max(now - self._arrived[index], (stamp - last) / 1e9 if stamp and last else 0.0)
            dx, dy = x - self._pose[index, 0], y - self._pose[index, 1]
            if not reacquire and not plausible(dx, dy, self.speeds[index], elapsed + self.period, self.noise):
                raise Rejected("implausible", f"{name} jumped {math.hypot(dx, dy):.4g} m in {elapsed:.3g} s "
                               f"(faster than {self.speeds[index]:g} m/s)")
            self._pose[index] = x, y
            self._arrived[index], self._stamp[index] = now, stamp


def body_names(config: BridgeConfig) -> list[str]:
    """``"robot 1 (/robot1/odom)"``, ..., ``"the target (/target/odom)"``, ``"obstacle 1 (...)"``: every
    tracked body, as the log names it."""
    labels = [f"robot {i + 1}" for i in range(len(config.robots))]
    labels += ["the target"] if config.target else []
    labels += [f"obstacle {j + 1}" for j in range(len(config.obstacles))]
    return [f"{label} ({body.pose_topic})" for label, body in zip(labels, config.bodies, strict=True)]


class _Inbox:
    """The newest pose of each tracked body and when it arrived (monotonic s), filled by the middleware's
    threads."""

    def __init__(self, count: int) -> None:
        self._lock = threading.Lock()
        self._poses = np.full((count, 3), np.nan)
        self._arrived = np.full(count, -np.inf)
        self._fresh = np.zeros(count, dtype=bool)

    def put(self, index: int, pose: tuple[float, float, float]) -> None:
        with self._lock:
            self._poses[index] = pose
            self._arrived[index] = time.monotonic()
            self._fresh[index] = True

    def take(self, now: float) -> tuple[Array, Array]:
        """Poses ``(m, 3)`` that arrived since the last call (NaN otherwise) and every pose's age ``(m,)``."""
        with self._lock:
            poses = np.where(self._fresh[:, None], self._poses, np.nan)
            ages = now - self._arrived
            self._fresh[:] = False
        return poses, ages


@dataclasses.dataclass(frozen=True)
class BridgeSummary:
    """What a bridge run did."""

    ticks: int
    duration: float                      # s of mission time run
    safety_ticks: dict[str, int]         # ticks per Safety state, by name
    #: (x, y) m, after the transient: RMS of the desired centroid (for a target mission, the filtered
    #: target estimate) minus the measured centroid, over the ticks the controller ran. Not the paper's
    #: tracking error, which compares the measured centroid with the measured target.
    tracking_rmse: tuple[float, float] | None
    errors: str                          # rejected messages per topic and reason

    def text(self, name: str) -> str:
        rmse = ("n/a" if self.tracking_rmse is None
                else f"{self.tracking_rmse[0]:.4f} m / {self.tracking_rmse[1]:.4f} m")
        stops = ", ".join(f"{k} {v}" for k, v in self.safety_ticks.items() if v) or "none"
        return (f"bridge {name}: {self.ticks} ticks, {self.duration:.1f} s live\n"
                f"  {'centroid error RMS x / y (desired − measured centroid)':<56} {rmse}\n"
                f"  {'ticks by safety state':<56} {stops}\n"
                f"  {'rejected messages':<56} {self.errors}")


class _Bridge:
    """The per-run state: node entities, inbox, controller and the last commands sent."""

    def __init__(self, mission: Mission, config: BridgeConfig, node: RosNode) -> None:
        self.node = node
        self.controller = ClusterController(mission)
        self.n = self.controller.n
        self.bodies = config.bodies
        self.names = body_names(config)
        gate_speed = mission.control.gate_speed
        self.gates = PoseGates(self.names, [mission.robots.max_speed] * self.n
                               + [gate_speed] * (len(self.bodies) - self.n), mission.tracker.position_noise,
                               config, mission.tracker.period)
        self.inbox = _Inbox(len(self.bodies))
        self.estop = False
        for i, body in enumerate(self.bodies):
            node.subscribe(body.pose_topic, body.pose_type, self._pose_callback(i), SENSOR_QOS)
        node.subscribe(config.estop_topic, "std_msgs/msg/Bool", self._on_estop, QoS(depth=5))
        self.commands: list[RosPublisher] = []
        for body in config.robots:
            assert body.cmd_vel_topic is not None
            self.commands.append(node.publisher(body.cmd_vel_topic, "geometry_msgs/msg/Twist"))
        self.cluster_pub = node.publisher(config.cluster_topic, "std_msgs/msg/Float64MultiArray")
        self.desired_pub = node.publisher(config.desired_topic, "std_msgs/msg/Float64MultiArray")
        self.labels = monitoring_labels(self.controller.definition.variables)

    def _pose_callback(self, index: int) -> Callback:
        def on_pose(message: object, attachment: Attachment | None) -> None:
            try:
                pose = Codec.pose_of(message)
            except WireError as exc:
                raise Rejected("not finite" if "finite" in str(exc) else "not a pose", str(exc)) from None
            self.gates.check(index, pose, Codec.stamp_of(message), time.monotonic(), time.time_ns())
            self.inbox.put(index, pose)
        return on_pose

    def _on_estop(self, message: object, attachment: Attachment | None) -> None:
        value = getattr(message, "data", None)
        if not isinstance(value, bool):
            raise TypeError(f"expected std_msgs/Bool, got {type(message).__name__}")
        if value != self.estop:
            log.warning("e-stop %s", "engaged: stopping every robot" if value else "released")
        self.estop = value

    def send(self, body: Array) -> None:
        codec = self.node.codec
        for publisher, (v, vl, w) in zip(self.commands, body, strict=True):
            publisher.publish(codec.twist(v, vl, w))

    def monitor(self, t: float, stepped: bool, safety: Safety) -> None:
        c, unknown = self.controller, np.full(self.controller.definition.size, np.nan)
        head = [t, float(c.status) if stepped else math.nan, float(safety)]
        for publisher, values in ((self.cluster_pub, c.cluster), (self.desired_pub, c.desired)):
            publisher.publish(self.node.codec.float64_array(self.labels,
                                                            [*head, *(values if stepped else unknown)]))


def _safety(ages: Array, estop: bool, config: BridgeConfig, names: Sequence[str]) -> tuple[Safety, int, str]:
    """The safety state of a tick before its step (the e-stop, the poses' ages), the body it is about (-1:
    none) and a reason for the log."""
    if estop:
        return Safety.estop, -1, "e-stop"
    never = ~np.isfinite(ages)
    if never.any():
        i = int(np.argmax(never))
        return Safety.waiting, i, f"no pose yet from {names[i]}"
    old = ages > config.watchdog.pose_timeout
    if old.any():
        i = int(np.argmax(ages))
        return Safety.stale, i, f"the pose of {names[i]} is {ages[i]:.2f} s old"
    return Safety.ok, -1, ""


class _SafetyLog:
    """Says why the robots are stopped once, then every :data:`STILL_STOPPED_EVERY` s while they stay so,
    and when control resumes: not a line per tick. Its times are the bridge's, from its first tick (the
    mission time, unless the mission clock started later)."""

    def __init__(self, node: RosNode, config: BridgeConfig) -> None:
        self.node, self.bodies = node, config.bodies
        self.state: tuple[Safety, int] = (Safety.ok, -1)
        self.since, self.said = 0.0, 0.0

    def tick(self, t: float, safety: Safety, body: int, reason: str) -> None:
        state = (safety, body)
        if state == self.state:
            if safety != Safety.ok and t - self.said >= STILL_STOPPED_EVERY:
                log.warning("t = %.1f s: still stopping every robot (%s for %.1f s): %s", t,
                            safety.name, t - self.since, reason)
                self.said = t
            return
        if safety == Safety.ok:
            log.warning("t = %.1f s: resuming control (after %.1f s %s)", t, t - self.since,
                        self.state[0].name)
        else:
            link = (self.node.link_problem(self.bodies[body].pose_topic)
                    if safety in (Safety.waiting, Safety.stale) and body >= 0 else None)
            log.warning("t = %.1f s: stopping every robot: %s%s", t, reason, f"; {link}" if link else "")
        self.state, self.since, self.said = state, t, t


def run_bridge(mission: Mission, config: BridgeConfig, *, duration: float | None = None,
               log_path: str | Path | None = None, stop: threading.Event | None = None,
               out: TextIO | None = None, recorder: RunRecorder | None = None,
               hook: TickHook | None = None, start: threading.Event | None = None) -> BridgeSummary:
    """Run ``mission`` live against the robots of ``config`` for ``duration`` s (the mission's by
    default) or until ``stop`` is set; returns a :class:`BridgeSummary` (also printed to ``out``).

    The mission clock starts at the first tick, or with ``start`` at the first tick after it is set
    (``clusterspace pilot --bridge``: when the first page connects). Before that the bridge ticks as
    usual at t = 0 — its watchdogs on, the controller stepped on the poses — but records, logs and counts
    nothing; ``duration`` is mission time.

    ``log_path`` receives one CSV row per tick: mission time, lag, controller status, safety state, the
    measured and desired cluster states, and every robot's command. ``recorder`` (a
    :class:`~clusterspace.io.mcap.RunRecorder`) logs every tick to ``run.mcap`` and/or the live Foxglove
    view; live, the robots' "truth" channel carries the measured poses (there is no other truth).
    ``hook`` is called before and after every tick (:class:`TickHook`).
    """
    duration = mission.duration if duration is None else duration
    check_run(config, mission, duration)
    stop = stop or threading.Event()
    period = mission.tracker.period
    transient = mission.metrics.transient
    counts: collections.Counter[Safety] = collections.Counter()
    errors: list[Array] = []
    ran = 0
    with contextlib.ExitStack() as stack:
        writer = (csv.writer(stack.enter_context(open(log_path, "w", newline="", encoding="utf-8")))
                  if log_path else None)
        node = stack.enter_context(open_node(config.node_name, config.transport, config.namespace))
        bridge = _Bridge(mission, config, node)
        if writer:   # the columns of a simulated run's trajectory.csv, then the bridge's own
            writer.writerow([*columns(bridge.controller.definition), "lag", "safety"])
        safety_log = _SafetyLog(node, config)
        began: float | None = None   # the clock's time when the mission clock started
        try:
            for tick in ticks(period, stop, duration=duration if start is None else None):
                if began is None and (start is None or start.is_set()):
                    began = tick.t
                running = began is not None
                t = tick.t - began if began is not None else 0.0
                if t > duration + 1e-9:
                    break
                poses, ages = bridge.inbox.take(time.monotonic())
                robots = poses[:bridge.n]
                target = poses[bridge.n, :2] if config.target else None
                first_obstacle = bridge.n + int(config.target is not None)
                obstacles = poses[first_obstacle:, :2] if config.obstacles else None
                controller = bridge.controller
                if hook is not None:
                    hook.before(t, controller)
                requested = controller.stopping
                safety, body_index, reason = _safety(ages, bridge.estop, config, bridge.names)
                if safety == Safety.ok and requested:
                    safety, reason = Safety.stopped, "the controller is stopped (the pilot's e-stop or page)"
                controller.stop(safety != Safety.ok)   # a hold is the controller's: it knows what is sent
                try:
                    body = controller.step(t, robots, target, obstacles)
                    stepped = True
                except Exception as exc:  # a controller bug must stop the robots, not the loop
                    body, stepped = np.zeros((bridge.n, 3)), False
                    safety, body_index, reason = Safety.fault, -1, f"{type(exc).__name__}: {exc}"
                finally:
                    controller.stop(requested)
                lag = time.monotonic() - tick.deadline
                if lag > config.watchdog.max_lag and safety == Safety.ok:
                    body = np.zeros((bridge.n, 3))
                    safety, body_index, reason = Safety.behind, -1, f"tick {lag:.3f} s late"
                if safety in (Safety.fault, Safety.behind):   # zeros the controller did not command
                    controller.sent_zero()
                bridge.send(body)
                bridge.monitor(t, stepped, safety)
                safety_log.tick(tick.t, safety, body_index, reason)
                if hook is not None and stepped:
                    hook.after(t, controller, obstacles, body, safety, running)
                if not running:
                    continue
                counts[safety] += 1
                ran += 1
                if stepped:
                    row = controller.row(t, robots, target, obstacles)
                    row["commands"] = body   # what was sent
                    if recorder is not None:
                        recorder.log_tick(row)
                    if safety == Safety.ok and t >= transient:
                        errors.append(controller.desired[:2] - controller.cluster[:2])
                    if writer:
                        writer.writerow([*csv_cells(row), f"{lag:.4f}", safety.name])
        finally:
            for _ in range(SHUTDOWN_REPEATS):
                bridge.send(np.zeros((bridge.n, 3)))
                time.sleep(0.02)
        error_text = node.error_summary()
    finite = [e for e in errors if np.all(np.isfinite(e))]
    rms = np.sqrt(np.mean(np.square(finite), axis=0)) if finite else None
    summary = BridgeSummary(ticks=ran, duration=max(ran - 1, 0) * period,
                            safety_ticks={s.name: counts[s] for s in Safety},
                            tracking_rmse=None if rms is None else (float(rms[0]), float(rms[1])),
                            errors=error_text)
    print(summary.text(mission.name), file=out or sys.stdout, flush=True)
    return summary

