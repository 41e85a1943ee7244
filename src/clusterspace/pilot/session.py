"""The pilot's side of a live session: the pages' messages, checked; the controller's hook, tick by tick;
and the state the pages see.

:class:`Pilot` is shared by the web server's thread (messages from the pages: :meth:`Pilot.handle`) and the
thread that runs the control ticks (:meth:`Pilot.command` before a tick, :meth:`Pilot.observe` after it),
under one lock. Its rules, which ``docs/pilot.md`` documents:

- **One pilot.** The first page to connect pilots; any other watches until it sends ``claim``. Only the
  pilot's ``input``, ``mode``, ``speed`` and ``start`` messages are taken; any page can engage or release
  the e-stop.
- **Deadman.** The desired state moves only while the pilot holds an input: axes that have not been
  re-sent for ``input_timeout`` count as released, and on release the desired state holds.
- **Heartbeat.** When the pilot's page has sent nothing for ``heartbeat_timeout`` (it closed, hung or
  lost the network) or no page pilots, the desired state holds (safety ``heartbeat``), and with
  ``stop_on_silence`` (real robots) the controller is stopped: zero commands.
- **E-stop.** Latches until a page releases it: the controller is stopped (status ``stopped``) and the
  desired state holds.
- **Clock.** The mission clock starts when the first page connects (:attr:`Pilot.started`): a simulation
  is not stepped before, a bridge steps its controller at t = 0 with nobody piloting (zero commands).
- **Hold.** A session starts by holding the cluster where it is measured: every desired variable is the
  controller's estimate of the cluster (taken at the first measurement, and again when the controller
  runs after a stop), and the controller is stopped until there is one. The hold ends when the pilot
  takes control: an input that moves a variable the pilot owns, or a ``start`` message. Then the pilot's
  variables start from the hold, the mission's go back to its profile, and a move's path starts from the
  cluster measured then (:meth:`Hook.restart_path`).
- **Bad messages** are answered with a reason and counted by kind, never raised.

Its timeouts and speed setting are those of its :class:`~clusterspace.pilot.reference.PilotParams`.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace.clusters import ClusterDefinition
from clusterspace.missions import Mission
from clusterspace.pilot.reference import (
    GROUPS,
    Axes,
    PilotParams,
    describe,
    envelope,
    govern,
    group_mask,
    mode_name,
    parse_mode,
    rates,
)
from clusterspace.status import Safety, Status

__all__ = ["MessageError", "Pages", "Pilot", "check_keys", "listed", "measured", "page_message", "tick_state"]

Array = NDArray[np.float64]

#: Message types a live session takes, and the keys each may have besides "type".
MESSAGES: dict[str, tuple[str, ...]] = {
    "heartbeat": (), "claim": (), "input": ("axes",), "estop": ("on",), "mode": ("mode",),
    "speed": ("value",), "start": (),
}


class MessageError(ValueError):
    """A message that was refused: ``kind`` counts it, the text says why."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind


class Hook(Protocol):
    """What the pilot drives: :class:`~clusterspace.control.controller.ClusterController` (real robots) or
    :class:`~clusterspace.sim.live.LiveSession` (simulation); ``estimate (n, 3)`` and ``cluster (3n,)`` are
    the controller's estimates of the last step."""

    def override(self, owned: ArrayLike, desired: ArrayLike, velocity: ArrayLike) -> None: ...

    def stop(self, on: bool = True) -> None: ...

    def restart_path(self) -> None: ...

    @property
    def estimate(self) -> Array: ...

    @property
    def cluster(self) -> Array: ...


def measured(hook: Hook) -> Array | None:
    """The cluster state ``(3n,)`` the controller estimated at its last step, or None when it has not
    measured every robot or the configuration is singular."""
    cluster = np.asarray(hook.cluster, dtype=np.float64)
    if np.all(np.isfinite(hook.estimate)) and np.all(np.isfinite(cluster)):
        return cluster.copy()
    return None


def listed(values: ArrayLike) -> list[Any]:
    """A JSON-ready list of floats (nested like ``values``), NaN and inf as None."""
    array = np.asarray(values, dtype=np.float64)
    return [listed(row) for row in array] if array.ndim > 1 else [
        float(v) if math.isfinite(v) else None for v in array]


def world_info(mission: Mission, definition: ClusterDefinition) -> dict[str, Any]:
    """What a page is told of a session's mission, cluster and fixed world (the ``hello`` message)."""
    from clusterspace.viz.style import robot_hex_colors

    def field(f: Any) -> dict[str, float] | None:
        return None if f is None else {"detection": f.detection, "avoidance": f.avoidance, "nu": f.nu,
                                       "xi": f.xi}

    m = mission
    return {"mission": {"name": m.name, "type": m.mission.type, "description": m.description},
            "cluster": describe(definition), "groups": list(GROUPS),
            "mission_keeps": dict(zip(GROUPS, m.mission.kind.keeps, strict=True)), "rate": m.tracker.rate,
            "radius": m.robots.radius, "max_speed": m.robots.max_speed,
            "holonomic": m.robots.model == "holonomic",
            "colors": robot_hex_colors(definition.n_robots),
            "target_field": field(m.avoidance.target) if m.target is not None else None,
            "obstacle_fields": [field(ob.field) for ob in m.obstacles],
            "robot_field": field(m.avoidance.robots)}


def tick_state(definition: ClusterDefinition, tick: Mapping[str, Any]) -> dict[str, Any]:
    """The part of the pages' state that is the tick's: its time, the cluster's measured and desired
    variables by name, the robots' poses and the desired ones (the ghost), the target, the obstacles, the
    commands, the controller's status and κ_F (JSON-ready: NaN as None). ``tick``: a row of the recorded
    channels (:mod:`clusterspace.channels`; ``cluster``, ``desired``, ``robots``, ``target``, ``obstacles``,
    ``commands``, ``status``, ``condition`` are read)."""
    robots = np.asarray(tick["robots"], dtype=float).reshape(-1)
    desired = np.asarray(tick["desired"], dtype=float)
    guess = robots if np.all(np.isfinite(robots)) else None
    with np.errstate(all="ignore"):
        ghost, _ = definition.raw_inverse(desired, guess) if np.all(np.isfinite(desired)) else (
            np.full(definition.size, np.nan), None)
    target = np.asarray(tick["target"], dtype=float)
    return {
        "t": float(tick["t"]),
        "cluster": dict(zip(definition.variables, listed(tick["cluster"]), strict=True)),
        "desired": dict(zip(definition.variables, listed(desired), strict=True)),
        "robots": listed(robots.reshape(-1, 3)), "ghost": listed(np.asarray(ghost).reshape(-1, 3)),
        "target": listed(target) if np.all(np.isfinite(target)) else None,
        "obstacles": listed(np.asarray(tick["obstacles"], dtype=float).reshape(-1, 2)),
        "commands": listed(np.asarray(tick["commands"], dtype=float).reshape(-1, 3)),
        "status": Status(int(tick["status"])).name, "condition": listed([tick["condition"]])[0],
    }


def page_message(message: object) -> dict[str, Any]:
    """A page's message (parsed JSON), refused unless it is a JSON object whose ``type`` is a string."""
    if not isinstance(message, dict):
        raise MessageError("format", f"a message is a JSON object, got {type(message).__name__}")
    if not isinstance(message.get("type"), str):
        raise MessageError("type", f"a message's type is a string, got {type(message.get('type')).__name__}")
    return message


def check_keys(message: dict[str, Any], allowed: tuple[str, ...]) -> None:
    """Refuse a message with keys besides "type" and ``allowed``."""
    extra = set(message) - {"type", *allowed}
    if extra:
        raise MessageError("key", f"{message['type']}: unknown key(s) {', '.join(sorted(map(str, extra)))}")


class Pages:
    """What the web server talks to, live (:class:`Pilot`) or in a replay: the lock, the connected pages,
    the refused messages counted by kind and the state of the last tick. Subclasses write
    ``_handle(client, message)``. ``clock``: monotonic seconds."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.lock = threading.Lock()
        self.clock = clock
        self.clients: dict[int, float] = {}            # client id -> when it last sent anything
        self.rejected: collections.Counter[str] = collections.Counter()
        self._next_client = 1
        self._snapshot: dict[str, Any] = {}

    def connect(self) -> int:
        """A new page; returns its client id."""
        with self.lock:
            return self._add_client()

    def _add_client(self) -> int:
        client, self._next_client = self._next_client, self._next_client + 1
        self.clients[client] = self.clock()
        return client

    def disconnect(self, client: int) -> None:
        with self.lock:
            self.clients.pop(client, None)

    def reject(self, error: MessageError) -> dict[str, Any]:
        """Count a refused message; the reply to send."""
        with self.lock:
            self.rejected[error.kind] += 1
            return {"type": "error", "kind": error.kind, "reason": str(error),
                    "rejected": sum(self.rejected.values())}

    def handle(self, client: int, message: object) -> dict[str, Any] | None:
        """Take one message of ``client`` (parsed JSON); returns a reply for it, or None. A refused message
        is counted and answered with its reason."""
        try:
            return self._handle(client, message)
        except MessageError as exc:
            return self.reject(exc)

    def _handle(self, client: int, message: object) -> dict[str, Any] | None:
        raise NotImplementedError

    def snapshot(self) -> dict[str, Any]:
        """The state of the last tick (``{}`` before the first)."""
        with self.lock:
            return dict(self._snapshot)


def _number(value: object, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MessageError("type", f"{name} must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise MessageError("range", f"{name} must be in [{low:g}, {high:g}], got {value!r}")
    return float(value)


class Pilot(Pages):
    """The pilot of ``mission`` (cluster ``definition``) for a session whose ticks come from ``source``
    (``"sim"`` or ``"bridge"``). ``groups``: what the pilot owns at the start (default
    :attr:`~clusterspace.missions.MissionType.pilot`); ``stop_on_silence``: stop the controller when
    the heartbeat is lost (real robots); ``clock``: monotonic seconds; ``params``: its tuning (the
    defaults)."""

    def __init__(self, mission: Mission, definition: ClusterDefinition, *, source: str,
                 groups: tuple[str, ...] | None = None, stop_on_silence: bool = False,
                 clock: Callable[[], float] = time.monotonic, params: PilotParams | None = None) -> None:
        super().__init__(clock)
        self.mission, self.definition, self.source = mission, definition, source
        self.stop_on_silence = stop_on_silence
        self.params = params or PilotParams()
        self.envelope = envelope(mission, self.params)
        self.dt = mission.tracker.period
        self.groups = mission.mission.kind.pilot if groups is None else groups
        self.owned = group_mask(definition, self.groups)
        self.values = np.zeros(definition.size)       # the pilot's desired values of what it owns
        self.taken = np.zeros(definition.size, dtype=bool)  # values taken over from the last desired
        self.started = threading.Event()              # set when the first page connects: the clock runs
        self.waiting = True                           # holding the measured cluster until the pilot starts
        self.hold: Array | None = None                # ... that cluster state (3n,)
        self.start_asked = False                      # a start message came
        self.stopped = True                           # the controller was stopped at the last tick
        self.speed = self.params.default_speed
        self.estop = False
        self.axes, self.axes_time = Axes(), -math.inf
        self.pilot: int | None = None
        self.limit = ""
        self.rate = np.zeros(definition.size)
        self.sign: float | None = None
        self.silent = True
        self.world = world_info(mission, definition)   # once: it imports matplotlib for the colours

    # -- the pages ----------------------------------------------------------------------------------
    def hello(self, client: int) -> dict[str, Any]:
        """What a page is told when it connects: the mission, the cluster, the world's fixed parts."""
        with self.lock:
            return {**self.world, "type": "hello", "client": client,
                    "pilot": self.pilot == client, "source": self.source, "mode": mode_name(self.groups),
                    "heartbeat_timeout": self.params.heartbeat_timeout,
                    "input_timeout": self.params.input_timeout, "speed": self.speed,
                    "speed_range": list(self.params.speed_range), "messages": sorted(MESSAGES)}

    def connect(self) -> int:
        """A new page; returns its client id (the first becomes the pilot)."""
        with self.lock:
            client = self._add_client()
            if self.pilot is None:
                self.pilot = client
            self.started.set()
            return client

    def disconnect(self, client: int) -> None:
        with self.lock:
            self.clients.pop(client, None)
            if self.pilot == client:
                self.pilot = None
                self.axes = Axes()

    def _handle(self, client: int, message: object) -> dict[str, Any] | None:
        message = page_message(message)
        kind = message.get("type")
        if kind not in MESSAGES:
            raise MessageError("type", f"unknown message type {kind!r}: expected one of "
                               f"{', '.join(sorted(MESSAGES))}")
        check_keys(message, MESSAGES[kind])
        with self.lock:
            self.clients[client] = self.clock()
            if kind == "heartbeat":
                return None
            if kind == "claim":
                self.pilot = client
                self.axes = Axes()
                return {"type": "pilot", "client": client, "pilot": True}
            if kind == "estop":
                on = message.get("on")
                if not isinstance(on, bool):
                    raise MessageError("type", f"estop: on must be true or false, got {on!r}")
                self.estop = on
                return None
            if self.pilot != client:
                raise MessageError("pilot", f"{kind}: this page is not the pilot (send claim to take over)")
            if kind == "input":
                self.axes, self.axes_time = self._axes(message.get("axes")), self.clock()
            elif kind == "start":
                self.start_asked = True
            elif kind == "mode":
                name = message.get("mode")
                if not isinstance(name, str):
                    raise MessageError("type", f"mode: mode must be a string, got {name!r}")
                try:
                    self.groups = parse_mode(name)
                except ValueError as exc:
                    raise MessageError("range", str(exc)) from None
                self.owned = group_mask(self.definition, self.groups)
                self.taken &= self.owned
            else:
                self.speed = _number(message.get("value"), "speed: value", *self.params.speed_range)
        return None

    def _axes(self, axes: object) -> Axes:
        if not isinstance(axes, dict):
            raise MessageError("type", f"input: axes must be an object, got {axes!r}")
        names = {"x", "y", "turn", "scale", "shape"}
        extra = set(axes) - names
        if extra:
            raise MessageError("key", f"input: unknown axis(es) {', '.join(sorted(map(str, extra)))}; "
                               f"expected {', '.join(sorted(names))}")
        shape = axes.get("shape", {})
        if not isinstance(shape, dict):
            raise MessageError("type", f"input: axes.shape must be an object, got {shape!r}")
        unknown = set(shape) - set(self.definition.shape_variables)
        if unknown:
            known = ", ".join(self.definition.shape_variables)
            raise MessageError("key", f"input: {', '.join(sorted(map(str, unknown)))} is not a shape "
                               f"variable of {self.definition.name} ({known})")
        return Axes(**{name: _number(axes.get(name, 0.0), f"input: axes.{name}", -1.0, 1.0)
                       for name in ("x", "y", "turn", "scale")},
                    shape={k: _number(v, f"input: axes.shape.{k}", -1.0, 1.0) for k, v in shape.items()})

    def set_estop(self, on: bool) -> None:
        """Engage or release the e-stop (``POST /api/estop``)."""
        with self.lock:
            self.estop = bool(on)

    # -- the ticks ----------------------------------------------------------------------------------
    def command(self, hook: Hook, last_desired: Array | None) -> None:
        """Before a tick: set ``hook``'s override and stop from the pilot's state and inputs;
        ``last_desired (3n,)``: the desired state of the last tick (None before the first)."""
        with self.lock:
            now = self.clock()
            seen = self.clients.get(self.pilot, -math.inf) if self.pilot is not None else -math.inf
            self.silent = now - seen > self.params.heartbeat_timeout
            axes = self.axes
            if self.silent or self.estop or now - self.axes_time > self.params.input_timeout:
                axes = Axes()
            owned = self.owned
            stop = self.estop or (self.stop_on_silence and self.silent)
            if self.waiting and not self._start(hook, last_desired, axes, stop):
                if self.hold is None:   # nothing measured yet: nothing to hold, so nothing moves
                    hook.override(np.zeros_like(owned), self.values, self.rate)
                    stop = True
                else:
                    hook.override(np.ones_like(owned), self.hold, np.zeros(self.definition.size))
                self.stopped = stop
                hook.stop(stop)
                return
            if last_desired is None or not np.all(np.isfinite(last_desired[owned])):
                hook.override(np.zeros_like(owned), self.values, self.rate)
            else:
                take = owned & ~self.taken
                self.values[take] = last_desired[take]
                self.taken |= owned
                base = np.where(owned, self.values, last_desired)
                if self.sign is None:
                    self.sign = self.definition.turn_direction(base) or 1.0
                asked = rates(self.definition, self.envelope, axes, base, self.speed, self.sign)
                governed = govern(self.definition, self.envelope, base, asked, self.dt, owned)
                self.values[owned] = governed.desired[owned]
                self.rate, self.limit = governed.rate, governed.limit
                hook.override(owned, self.values, self.rate)
            self.stopped = stop
            hook.stop(stop)

    def _start(self, hook: Hook, last_desired: Array | None, axes: Axes, stop: bool) -> bool:
        """While the session holds: take the hold from the last step's measurement (the first, and again
        when the controller runs after a stop: the robots may have been moved meanwhile), and end it
        (returns True) when the pilot starts: a ``start`` message, or ``axes`` that move a variable the
        pilot owns. ``stop``: whether this tick stops the controller."""
        cluster = measured(hook) if last_desired is not None else None
        if cluster is not None and (self.hold is None or (self.stopped and not stop)):
            self.hold = cluster
        acts = False
        if self.hold is not None and axes.held:
            sign = self.definition.turn_direction(self.hold) or 1.0
            asked = rates(self.definition, self.envelope, axes, self.hold, self.speed, sign)
            acts = bool(np.any(asked[self.owned] != 0.0))
        if not (acts or self.start_asked):
            return False
        self.waiting = self.start_asked = False
        hook.restart_path()
        return True

    def inputs(self, t: float) -> dict[str, Any]:
        """The pilot's inputs at tick ``t`` (the ``/pilot/input`` channel of run.mcap)."""
        with self.lock:
            a = self.axes
            axes = {"x": a.x, "y": a.y, "turn": a.turn, "scale": a.scale, "shape": dict(a.shape)}
            return {"t": t, "mode": mode_name(self.groups), "axes": axes, "hold": self.waiting,
                    "held": a.held and not self.silent and not self.estop, "speed": self.speed,
                    "estop": self.estop, "heartbeat": not self.silent, "limit": self.limit,
                    "rate": listed(self.rate)}

    def observe(self, tick: Mapping[str, Any], safety: Safety = Safety.ok) -> dict[str, Any]:
        """After a tick: the state the pages see (``GET /api/state``), from the tick's arrays (the keyword
        arguments of ``RunRecorder.log_tick``) and the safety state of the robots' link (``ok`` in
        simulation; a bridge's). ``safety`` in the state is ``estop``, else ``heartbeat``, else that."""
        d = self.definition
        with self.lock:
            # The pilot's own reasons first: a bridge reports the stop they cause as "stopped".
            state = Safety.estop if self.estop else Safety.heartbeat if self.silent else safety
            snapshot = {
                "type": "state", **tick_state(d, tick), "source": self.source, "mode": mode_name(self.groups),
                "owned": [v for v, o in zip(d.variables, self.owned, strict=True) if o],
                "safety": state.name, "estop": self.estop, "hold": self.waiting,
                "condition_limit": self.envelope.condition_limit,
                "condition_threshold": self.mission.control.condition_threshold,
                "limit": self.limit, "speed": self.speed, "pilot": self.pilot, "heartbeat": not self.silent,
                "clients": len(self.clients), "rejected": dict(self.rejected),
            }
            self._snapshot = snapshot
            return snapshot
