"""Run logs in MCAP, readable by Foxglove with no set-up, and the live Foxglove WebSocket view.

Every run writes ``run.mcap`` beside ``metrics.json``. Channels (``log_time`` is the run's time, ns):

- ``/robots/truth``, ``/robots/measured`` (``foxglove.PosesInFrame``, frame ``world``): the true robot
  poses and what the tracker reported (lost measurements omitted);
- ``/target`` (``foxglove.PoseInFrame``): the true target, with a target;
- ``/scene`` (``foxglove.SceneUpdate``): the robots to scale (discs of ``robots.radius`` with heading
  arrows), the formation polygon, the target and the obstacles with their detection and avoidance
  regions, as a 3D scene;
- ``/cluster/state``, ``/cluster/desired`` (JSON, with a JSON Schema): the cluster state with named
  variables and units;
- ``/commands`` (JSON): the body commands (v, v_lateral, ω) of every robot and the controller status;
- ``/clusterspace/tick`` (JSON): every array of the result at that tick, for ``clusterspace replay``.

The file's metadata record ``clusterspace`` holds the version, the mission exactly as run
(:func:`clusterspace.io.missions.dump_mission`), the text of the mission file it came from, its source,
seed and origin (``simulated``, or ``live`` for a bridge's log, whose "truth" is measured), so
:func:`read_mcap` can rebuild the :class:`~clusterspace.result.SimResult` and its metrics. A last
metadata record ``clusterspace.end``, written when the log is closed, says how the run ended (``state``:
completed, failed, interrupted; ``ticks``; ``t``; ``reason``): a log without it, or with fewer ticks than
it says, is truncated, and :func:`read_mcap` says so. The file is written under the name ``<name>.part``
and takes its name when it is closed.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from clusterspace._version import __version__
from clusterspace.avoidance import ObstacleField
from clusterspace.channels import CHANNELS, Channel, empty_row, shape
from clusterspace.clusters import ClusterDefinition
from clusterspace.errors import EmptyRunError, MissionError, OutputError
from clusterspace.missions import Mission
from clusterspace.result import SimResult
from clusterspace.status import STATUS_NAMES

__all__ = ["TICK_SCHEMA", "LiveView", "RunRecorder", "read_mcap", "write_mcap"]

#: The name of the metadata record that closes a complete log.
END_RECORD = "clusterspace.end"
#: How the failure of a replayed truncated log begins.
TRUNCATED = "the log is truncated"

Array = NDArray[np.float64]


_NUMBERS = {"type": "array", "items": {"type": ["number", "null"]}}


def _json_schema(channel: Channel) -> dict[str, Any]:
    """How a channel is written in a ``/clusterspace/tick`` message: a status by name, a flag (or a list
    of them), a number or a list of numbers (flattened; NaN as null)."""
    if channel.kind == "status":
        return {"type": "string", "enum": list(STATUS_NAMES)}
    if channel.kind == "bool":
        return {"type": "boolean"} if not channel.shape else {"type": "array", "items": {"type": "boolean"}}
    return {"type": ["number", "null"]} if not channel.shape else _NUMBERS


#: The channels every ``/clusterspace/tick`` message has; a log from before a channel existed lacks it,
#: and it is replayed as unknown (:func:`clusterspace.channels.empty_row`).
_REQUIRED = ("status", "robots", "cluster", "desired", "commands")
#: JSON Schema of the ``/clusterspace/tick`` messages: ``t`` and every channel of
#: :data:`clusterspace.channels.CHANNELS` (NaN is written as null).
TICK_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"t": {"type": "number"}, **{c.name: _json_schema(c) for c in CHANNELS}},
    "required": ["t", *_REQUIRED],
    "additionalProperties": False,
}
_STATE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"variables": {"type": "array", "items": {"type": "string"}},
                   "units": {"type": "array", "items": {"type": "string"}},
                   "values": _NUMBERS, "by_name": {"type": "object"}},
    "required": ["variables", "values"],
}
_COMMAND_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"v_forward": _NUMBERS, "v_lateral": _NUMBERS, "omega": _NUMBERS,
                   "status": {"type": "string"}},
    "required": ["v_forward", "v_lateral", "omega"],
}
_COLORS = [(0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (0.12, 0.47, 0.71), (1.0, 0.5, 0.05),
           (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5)]


def _list(values: Array) -> list[float | None]:
    return [None if not math.isfinite(v) else float(v) for v in np.asarray(values, dtype=float).ravel()]


class RunRecorder:
    """Logs a run tick by tick to an MCAP file and/or a live Foxglove server (a context manager).

    ``mcap_path`` None: no file (written as ``<mcap_path>.part`` until :meth:`close`); ``live``: a
    :class:`LiveView` to publish to as well. ``origin``: ``"simulated"`` (the robots' truth is logged) or
    ``"live"`` (robots on ROS 2: the poses logged as truth are the measured ones), kept in the file's
    metadata for :func:`read_mcap`.
    """

    def __init__(self, mission: Mission, definition: ClusterDefinition, *, mcap_path: Path | None = None,
                 live: LiveView | None = None, mission_text: str | None = None,
                 origin: str = "simulated") -> None:
        import foxglove
        from foxglove.channels import PoseInFrameChannel, PosesInFrameChannel, SceneUpdateChannel

        self.mission, self.definition = mission, definition
        self.context = live.context if live is not None else foxglove.Context()
        self.writer = None
        self.path = mcap_path
        self.ticks, self.t = 0, 0.0
        if mcap_path is not None:
            from clusterspace.io.missions import dump_mission

            self.writer = foxglove.open_mcap(str(self._partial), allow_overwrite=True, context=self.context)
            self.writer.write_metadata("clusterspace", {
                "version": __version__, "mission": mission.name, "source": mission.source,
                "seed": str(mission.seed), "mission_yaml": dump_mission(mission),
                "mission_file": mission_text or "", "origin": origin})
        ctx = self.context
        self.truth = PosesInFrameChannel("/robots/truth", context=ctx)
        self.measured = PosesInFrameChannel("/robots/measured", context=ctx)
        self.target = PoseInFrameChannel("/target", context=ctx)
        self.scene = SceneUpdateChannel("/scene", context=ctx)
        self.state = foxglove.Channel("/cluster/state", schema=_STATE_SCHEMA, context=ctx)
        self.desired = foxglove.Channel("/cluster/desired", schema=_STATE_SCHEMA, context=ctx)
        self.commands = foxglove.Channel("/commands", schema=_COMMAND_SCHEMA, context=ctx)
        self.tick = foxglove.Channel("/clusterspace/tick", schema=TICK_SCHEMA, context=ctx)

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        if kind is None:
            self.close()
        else:
            self.close("interrupted" if issubclass(kind, KeyboardInterrupt) else "failed", f"{kind.__name__}")

    @property
    def _partial(self) -> Path:
        assert self.path is not None
        return self.path.with_name(self.path.name + ".part")

    def close(self, state: str = "completed", reason: str | None = None) -> None:
        """Finish the MCAP file with its end record (``state``: how the run ended, ``reason``) and give it
        its name (the live view stays up until it is stopped). Idempotent."""
        if self.writer is None:
            return
        writer, self.writer = self.writer, None
        writer.write_metadata(END_RECORD, {"state": state, "ticks": str(self.ticks), "t": repr(self.t),
                                           "reason": reason or ""})
        writer.close()
        os.replace(self._partial, self.path)  # type: ignore[arg-type]

    # -- messages ----------------------------------------------------------------------------------
    @staticmethod
    def _pose(x: float, y: float, yaw: float) -> Any:
        from foxglove.messages import Pose, Quaternion, Vector3

        return Pose(position=Vector3(x=float(x), y=float(y), z=0.0),
                    orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))

    def _stamp(self, t: float) -> Any:
        from foxglove.messages import Timestamp

        sec = math.floor(t)
        return Timestamp(sec=sec, nsec=round((t - sec) * 1e9) % 1_000_000_000)

    def _rings(self, center: Array, field: ObstacleField) -> list[Any]:
        """The detection (grey) and avoidance (red) regions of ``field`` around ``center``."""
        from foxglove.messages import Color, LinePrimitive, LinePrimitiveLineType, Point3

        a = np.linspace(0, 2 * math.pi, 48, endpoint=False)
        return [LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=self._pose(0, 0, 0), thickness=0.02,
                              scale_invariant=False, color=color,
                              points=[Point3(x=float(center[0] + radius * field.nu * math.cos(u)),
                                             y=float(center[1] + radius * field.xi * math.sin(u)), z=0.0)
                                      for u in a])
                for radius, color in ((field.detection, Color(r=0.4, g=0.4, b=0.4, a=0.6)),
                                      (field.avoidance, Color(r=0.8, g=0.1, b=0.1, a=0.9)))]

    def _scene(self, t: float, poses: Array, target: Array, obstacles: Array, status: int) -> Any:
        """The 3D scene of one tick, to scale: each robot a disc of diameter ``2·robots.radius`` with an
        arrow along its heading; the target (gold) and the obstacles (grey) discs of the robots' radius,
        never wider than their avoidance regions; the regions as rings."""
        from foxglove.messages import (
            ArrowPrimitive,
            Color,
            CylinderPrimitive,
            LinePrimitive,
            LinePrimitiveLineType,
            Point3,
            SceneEntity,
            SceneUpdate,
            TextPrimitive,
            Vector3,
        )

        stamp = self._stamp(t)
        entities = []
        radius = float(self.mission.robots.radius)
        height = 0.5 * radius

        def disc(x: float, y: float, r: float, color: Any) -> Any:
            return CylinderPrimitive(pose=self._pose(x, y, 0.0), size=Vector3(x=2 * r, y=2 * r, z=height),
                                     bottom_scale=1.0, top_scale=1.0, color=color)

        def body(field: ObstacleField | None) -> float:
            return radius if field is None else min(radius, field.avoidance * min(field.nu, field.xi))

        colors = [_COLORS[i % len(_COLORS)] for i in range(len(poses))]
        robots = [disc(p[0], p[1], radius, Color(r=c[0], g=c[1], b=c[2], a=1.0))
                  for p, c in zip(poses, colors, strict=True)]
        headings = [ArrowPrimitive(pose=self._pose(*p), shaft_length=1.2 * radius,
                                   shaft_diameter=0.15 * radius, head_length=0.5 * radius,
                                   head_diameter=0.4 * radius,
                                   color=Color(r=0.05, g=0.05, b=0.05, a=1.0)) for p in poses]
        polygon = LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=self._pose(0, 0, 0),
                                thickness=0.03, scale_invariant=False,
                                points=[Point3(x=float(x), y=float(y), z=0.0) for x, y, _ in poses],
                                color=Color(r=0.2, g=0.2, b=0.2, a=1.0))
        above = self._pose(float(np.mean(poses[:, 0])), float(np.max(poses[:, 1])) + 3 * radius, 0)
        label = TextPrimitive(pose=above, billboard=True, font_size=14, scale_invariant=True,
                              color=Color(r=0.1, g=0.1, b=0.1, a=1.0),
                              text=f"t = {t:.1f} s  {STATUS_NAMES[status]}")
        entities.append(SceneEntity(timestamp=stamp, frame_id="world", id="formation", cylinders=robots,
                                    arrows=headings, lines=[polygon], texts=[label]))
        field = self.mission.avoidance.target
        if np.all(np.isfinite(target)):
            lines = [] if field is None else self._rings(target, field)
            entities.append(SceneEntity(timestamp=stamp, frame_id="world", id="target", lines=lines,
                                        cylinders=[disc(target[0], target[1], body(field),
                                                        Color(r=1.0, g=0.84, b=0.0, a=1.0))]))
        for i, obstacle in enumerate(self.mission.obstacles):
            c = obstacles[i]
            if not np.all(np.isfinite(c)):
                continue
            entities.append(SceneEntity(
                timestamp=stamp, frame_id="world", id=f"obstacle{i + 1}",
                cylinders=[disc(c[0], c[1], body(obstacle.field), Color(r=0.3, g=0.3, b=0.3, a=1.0))],
                lines=self._rings(c, obstacle.field)))
        return SceneUpdate(entities=entities)

    def log(self, i: int, result: SimResult) -> None:
        """Log tick ``i`` of ``result``."""
        self.log_tick({"t": float(result.t[i]), **{name: a[i] for name, a in result.channels.items()}})

    def log_tick(self, row: Mapping[str, Any]) -> None:
        """Log one tick: its *row*, ``t`` (s) and every channel of :data:`clusterspace.channels.CHANNELS`
        by name, shaped as in :class:`SimResult` at one tick (:class:`~clusterspace.sim.live.LiveSession`'s
        steps, the bridge's ticks); a channel left out is logged as unknown."""
        from foxglove.messages import PoseInFrame, PosesInFrame

        d = self.definition
        row = {**empty_row(d.n_robots, len(self.mission.obstacles)), **row}
        t = float(row["t"])
        self.ticks, self.t = self.ticks + 1, t
        ns = round(t * 1e9)
        stamp = self._stamp(t)
        poses = np.asarray(row["robots"], dtype=float).reshape(-1, 3)
        self.truth.log(PosesInFrame(timestamp=stamp, frame_id="world",
                                    poses=[self._pose(*p) for p in poses]), log_time=ns)
        seen = np.asarray(row["measured_robots"], dtype=float).reshape(-1, 3)
        self.measured.log(PosesInFrame(timestamp=stamp, frame_id="world",
                                       poses=[self._pose(*p) for p in seen if np.all(np.isfinite(p))]),
                          log_time=ns)
        target = np.asarray(row["target"], dtype=float)
        if np.all(np.isfinite(target)):
            self.target.log(PoseInFrame(timestamp=stamp, frame_id="world",
                                        pose=self._pose(target[0], target[1], 0.0)), log_time=ns)
        status = int(row["status"])
        self.scene.log(self._scene(t, poses, target, np.asarray(row["obstacles"], dtype=float).reshape(-1, 2),
                                   status), log_time=ns)
        for channel, values in ((self.state, row["cluster"]), (self.desired, row["desired"])):
            listed = _list(values)
            channel.log({"variables": list(d.variables), "units": list(d.units), "values": listed,
                         "by_name": dict(zip(d.variables, listed, strict=True))}, log_time=ns)
        body = np.asarray(row["commands"], dtype=float).reshape(-1, 3)
        self.commands.log({"v_forward": _list(body[:, 0]), "v_lateral": _list(body[:, 1]),
                           "omega": _list(body[:, 2]), "status": STATUS_NAMES[status]}, log_time=ns)
        self.tick.log({"t": t, **{c.name: _encode(c, row[c.name]) for c in CHANNELS}}, log_time=ns)


def _encode(channel: Channel, value: Any) -> Any:
    """A channel's value at one tick as JSON (:func:`_json_schema`)."""
    if channel.kind == "status":
        return STATUS_NAMES[int(value)]
    if channel.kind == "bool":
        return bool(value) if not channel.shape else [bool(v) for v in np.ravel(value)]
    listed = _list(np.asarray(value, dtype=float))
    return listed[0] if not channel.shape else listed


class LiveView:
    """A Foxglove WebSocket server on ``host:port`` (127.0.0.1 by default) that a RunRecorder publishes
    to; open Foxglove and connect to ``ws://host:port``. Stop it with :meth:`stop`."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "clusterspace") -> None:
        import foxglove

        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context)
        except RuntimeError as exc:   # the port is taken (or not ours to take)
            raise OutputError(f"cannot serve the live view on {host}:{port}: {exc}; give another --port "
                              "(0: any free one)") from None
        self.port = int(self.server.port)

    def stop(self) -> None:
        self.server.stop()


def write_mcap(result: SimResult, path: Path, mission_text: str | None = None) -> Path:
    """Write ``result`` as ``run.mcap`` (see the module doc)."""
    with RunRecorder(result.mission, result.definition, mcap_path=path, mission_text=mission_text) as rec:
        for i in range(len(result.t)):
            rec.log(i, result)
        rec.close(result.ended, result.failure)
    return path


#: Magnitude of a logged number at most (positions are within 1e7 m): larger is a corrupt log.
_LOGGED_MAX = 1e15


def _logged_number(v: object) -> bool:
    return v is None or (isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= _LOGGED_MAX)


def _decode(channel: Channel, raw: object, dims: tuple[int, ...]) -> tuple[Any, str | None]:
    """A channel's value at one tick, of shape ``dims``, from its JSON (a flat list, or one value for a
    channel of one, as :func:`_encode` writes it), or why it is not one."""
    size = math.prod(dims)
    if channel.kind == "status":
        return (STATUS_NAMES.index(raw), None) if raw in STATUS_NAMES else (
            None, f"expected a status ({', '.join(STATUS_NAMES)}), got {raw!r:.40}")
    if channel.kind == "bool":
        flags = [raw] if not channel.shape else raw
        if not isinstance(flags, list) or len(flags) != size or not all(isinstance(v, bool) for v in flags):
            expected = "a boolean" if not channel.shape else f"{size} booleans"
            return None, f"{channel.name}: expected {expected}"
        return np.array(flags, dtype=bool).reshape(dims), None
    values = [raw] if not channel.shape else raw
    if not isinstance(values, list) or len(values) != size or not all(map(_logged_number, values)):
        return None, f"{channel.name}: expected {size} numbers (or null) of magnitude at most {_LOGGED_MAX:g}"
    return _array(values).reshape(dims), None


def _tick_values(tick: object, n: int, k: int) -> tuple[dict[str, Any], str | None]:
    """The channels of a decoded ``/clusterspace/tick`` message (``n`` robots, ``k`` obstacles; one the
    message lacks as unknown), or what is wrong with it."""
    if not isinstance(tick, dict):
        return {}, "expected a JSON object"
    t = tick.get("t")
    if isinstance(t, bool) or not isinstance(t, int | float) or not (0 <= t <= 1e7):
        return {}, f"expected a time t (s), got {t!r:.40}"
    row: dict[str, Any] = {"t": float(t)}
    unknown = empty_row(n, k)
    for channel in CHANNELS:
        if tick.get(channel.name) is None and channel.name not in _REQUIRED:
            row[channel.name] = unknown[channel.name]
            continue
        value, problem = _decode(channel, tick.get(channel.name), shape(channel, n, k))
        if problem is not None:
            return {}, problem
        row[channel.name] = value
    return row, None


def _records(path: Path) -> tuple[dict[str, str], dict[str, str], list[tuple[int, bytes]], str | None]:
    """The ``clusterspace`` and end metadata, the tick messages (log time, JSON bytes) and, if the file
    stops early or breaks off, what went wrong; reading as far as it can (no index needed). The CRCs are
    checked: a chunk whose bytes were changed breaks the log off where it begins."""
    from mcap.records import Channel, Message, Metadata
    from mcap.stream_reader import StreamReader

    meta: dict[str, str] = {}
    end: dict[str, str] = {}
    ticks: list[tuple[int, bytes]] = []
    channel: int | None = None
    problem = None
    with path.open("rb") as fh:
        try:
            for record in StreamReader(fh, record_size_limit=max(path.stat().st_size, 1),
                                       validate_crcs=True).records:
                if isinstance(record, Metadata):
                    if record.name == "clusterspace":
                        meta = dict(record.metadata)
                    elif record.name == END_RECORD:
                        end = dict(record.metadata)
                elif isinstance(record, Channel) and record.topic == "/clusterspace/tick":
                    channel = record.id
                elif isinstance(record, Message) and record.channel_id == channel:
                    ticks.append((record.log_time, bytes(record.data)))
        except Exception as exc:   # McapError, struct.error, zstd's, EOFError, ...: the readers' on bad bytes
            detail = " ".join(str(exc).split())[:200]
            problem = f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__
    return meta, end, ticks, problem


def _array(values: Sequence[float | None]) -> Array:
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


def read_mcap(path: Path) -> tuple[SimResult, str]:
    """Rebuild the result of a run from its ``run.mcap``: returns the result (with metrics recomputed
    from the log) and the text of the mission file (the mission as run, when there was no file).

    A run that did not complete has its ``failure`` and ``ended`` from the log's end record; a truncated
    log (no end record, fewer ticks than it says, or bytes that break off) is replayed as far as it goes,
    with ``failure`` saying where it stops; a log without a tick raises ``EmptyRunError``, saying why.
    Raises ``MissionError`` (one line naming the file) for a file
    that is not a clusterspace run log or holds a malformed tick. The plugins the run imported are not
    imported: this process must have its cluster (``--plugin``, an entry point)."""
    from clusterspace.io.missions import parse_mission
    from clusterspace.io.reader import load_yaml
    from clusterspace.metrics import compute_metrics

    meta, end, raw, broken = _records(path)
    if not meta.get("mission_yaml"):
        detail = f" ({broken})" if broken else ""
        raise MissionError(f"{path}: not a clusterspace run log (no mission in its metadata){detail}")
    source = f"{path} (the mission in its metadata)"
    data = load_yaml(meta["mission_yaml"], source)
    # A log names the plugins its run imported, and is replayed without them: a log is data, not code to
    # run. The cluster comes from this process (--plugin, an installed package's entry point).
    plugins = data.pop("plugins", None) if isinstance(data, dict) else None
    try:
        mission = parse_mission(data if isinstance(data, dict) else meta["mission_yaml"], source=source)
    except MissionError as exc:
        if not plugins:
            raise
        raise MissionError(f"{exc} (the run imported the plugins {plugins}; replaying its log imports no "
                           "code: give them with --plugin)") from None
    seed = meta.get("seed", "")
    if not seed.isdigit():
        raise MissionError(f"{path}: metadata seed: expected a non-negative integer, got {seed!r:.40}")
    mission = mission.replace(seed=int(seed), source=meta.get("source", str(path)))
    definition = mission.definition()
    origin = "live" if meta.get("origin") == "live" else "simulated"
    n, k = definition.n_robots, len(mission.obstacles)
    ticks: list[dict[str, Any]] = []
    for i, (_, data) in enumerate(raw):
        try:
            decoded = json.loads(data)
        except (ValueError, RecursionError):
            raise MissionError(f"{path}: /clusterspace/tick message {i + 1}: expected JSON") from None
        row, problem = _tick_values(decoded, n, k)
        if problem is not None:
            raise MissionError(f"{path}: /clusterspace/tick message {i + 1}: {problem}")
        ticks.append(row)
    if not ticks:
        state = end.get("state") or ""
        if broken or not end:
            raise EmptyRunError(f"{path}: {TRUNCATED} before its first tick: "
                                + (f"it breaks off ({broken})" if broken else "it has no end record"))
        if state in ("failed", "interrupted"):
            raise EmptyRunError(f"{path}: the run {state} before its first tick: "
                                f"{end.get('reason') or 'no reason given'}")
        raise MissionError(f"{path}: the log has no /clusterspace/tick messages")
    times = [float(tick["t"]) for tick in ticks]
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise MissionError(f"{path}: /clusterspace/tick: expected increasing times")
    failure, ended = None, "completed"
    expected = end.get("ticks", "")
    whole = bool(end) and expected.isdigit() and int(expected) == len(ticks)
    state = end.get("state") or ""
    state = state if state in ("completed", "failed", "interrupted") else "failed"
    if not whole:
        why = (f"it breaks off ({broken})" if broken else "it has no end record" if not end
               else f"it has {len(ticks)} of its {expected} ticks")
        failure, ended = f"{TRUNCATED} at t = {times[-1]:.2f} s: {why}", "failed"
    elif broken:   # every tick and the end record are there; the index after them is cut
        failure, ended = (f"{TRUNCATED} after its end record ({broken}): the run's {len(ticks)} ticks are "
                          "all there", state)
    elif state != "completed":
        failure, ended = end.get("reason") or f"the run {state}", state

    result = SimResult(mission=mission, definition=definition, t=_array(times), metrics={}, failure=failure,
                       ended=ended, origin=origin,
                       **{c.name: np.array([row[c.name] for row in ticks]) for c in CHANNELS})
    result.metrics.update(compute_metrics(result))
    return result, _mission_text(meta, mission)


def _mission_text(meta: Mapping[str, str], mission: Mission) -> str:
    """The text a replay writes as ``mission.yaml``: the user's file as the run read it (with its
    comments), if the log holds one that says what the log's mission says; else the mission as run."""
    from clusterspace.io.missions import parse_mission
    from clusterspace.io.reader import load_yaml

    text = meta.get("mission_file") or ""
    if text:
        try:
            data = load_yaml(text, "the log's mission file")
            data.pop("plugins", None) if isinstance(data, dict) else None
            told = parse_mission(data if isinstance(data, dict) else text, source=mission.source)
        except ValueError:
            told = None
        if told is not None and told.replace(seed=mission.seed) == mission:
            return text
    return meta["mission_yaml"]
