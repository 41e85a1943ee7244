"""run.mcap: every message valid against its schema, the log replays to the same metrics, and the live
Foxglove WebSocket view serves frames to a subscribing client."""

from __future__ import annotations

import json
import socket
import struct
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

import clusterspace as cs
from clusterspace.cli import main
from clusterspace.io.mcap import LiveView, RunRecorder, read_mcap, write_mcap
from clusterspace.io.missions import mission_path, parse_mission
from clusterspace.io.reader import load_yaml


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> tuple[cs.SimResult, Path]:
    mission = cs.load_mission("escort").replace(
        obstacles=cs.load_mission("obstacle").obstacles)   # a target and an obstacle in one scene
    result = cs.simulate(mission, duration=20.0)
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    write_mcap(result, path, mission_path("escort").read_text())
    return result, path


def _protobuf_class(schema_name: str, data: bytes) -> type:
    files = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))  # type: ignore[no-any-return]


def test_every_message_is_valid_against_its_schema(logged: tuple[cs.SimResult, Path]) -> None:
    result, path = logged
    counts: dict[str, int] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            if schema.encoding == "protobuf":
                assert channel.message_encoding == "protobuf"
                assert schema.name.startswith("foxglove.")          # Foxglove's well-known schemas
                decoded = _protobuf_class(schema.name, schema.data).FromString(message.data)
                assert decoded.SerializeToString(deterministic=True)  # a complete, parseable message
            else:
                assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    ticks = len(result.t)
    for topic in ("/robots/truth", "/robots/measured", "/target", "/scene", "/cluster/state",
                  "/cluster/desired", "/commands", "/clusterspace/tick"):
        assert counts[topic] == ticks, topic


def test_scene_holds_formation_target_and_obstacle_to_scale(logged: tuple[cs.SimResult, Path]) -> None:
    result, path = logged
    with path.open("rb") as fh:
        reader = make_reader(fh)
        schema, _, message = next(iter(reader.iter_messages(topics=["/scene"])))
        assert schema is not None
        scene = _protobuf_class(schema.name, schema.data).FromString(message.data)
    ids = {entity.id for entity in scene.entities}
    assert ids == {"formation", "target", "obstacle1"}
    formation = next(e for e in scene.entities if e.id == "formation")
    radius = result.mission.robots.radius
    sizes = [(c.size.x, c.size.y) for c in formation.cylinders]
    assert sizes == [pytest.approx((2 * radius, 2 * radius))] * 3
    np.testing.assert_allclose([[c.pose.position.x, c.pose.position.y] for c in formation.cylinders],
                               result.poses[0, :, :2])
    assert len(formation.arrows) == 3      # the headings
    assert len(formation.lines[0].points) == 3
    target = next(e for e in scene.entities if e.id == "target")
    field = result.mission.avoidance.target
    assert field is not None
    (body,) = target.cylinders              # the target: a body no wider than its avoidance region
    assert body.size.x == pytest.approx(2 * min(radius, field.avoidance))
    ring = np.array([[p.x, p.y] for p in target.lines[1].points])   # the avoidance region, r around it
    np.testing.assert_allclose(np.hypot(*(ring - [body.pose.position.x, body.pose.position.y]).T),
                               field.avoidance)
    obstacle = next(e for e in scene.entities if e.id == "obstacle1")
    assert len(obstacle.lines) == 2   # detection and avoidance regions
    assert len(obstacle.cylinders) == 1


def test_truth_poses_in_the_log_are_the_results(logged: tuple[cs.SimResult, Path]) -> None:
    result, path = logged
    k = -1
    with path.open("rb") as fh:
        reader = make_reader(fh)
        for k, (schema, _, message) in enumerate(reader.iter_messages(topics=["/robots/truth"])):
            assert schema is not None
            poses = _protobuf_class(schema.name, schema.data).FromString(message.data).poses
            xy = np.array([[p.position.x, p.position.y] for p in poses])
            np.testing.assert_allclose(xy, result.poses[k, :, :2])
            yaw = 2 * np.arctan2([p.orientation.z for p in poses], [p.orientation.w for p in poses])
            np.testing.assert_allclose(cs.wrap(yaw - result.poses[k, :, 2]), 0, atol=1e-12)
            assert message.log_time == round(result.t[k] * 1e9)
    assert k + 1 == len(result.t)   # one truth message per tick


def test_replay_gives_the_same_result(logged: tuple[cs.SimResult, Path]) -> None:
    result, path = logged
    replayed, text = read_mcap(path)
    # the log holds escort.yaml as its file, but the run added an obstacle: the text is the mission as run
    assert text != mission_path("escort").read_text()
    assert parse_mission(load_yaml(text, "log"), source=result.mission.source).replace(
        seed=result.mission.seed) == result.mission
    np.testing.assert_array_equal(replayed.robots, result.robots)
    np.testing.assert_array_equal(replayed.status, result.status)
    assert replayed.metrics == result.metrics


def test_replay_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    assert main(["run", "move", "--duration", "10", "--out", str(run)]) == 0
    original = json.loads((run / "metrics.json").read_text())
    assert main(["replay", str(run / "run.mcap"), "--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert again.pop("end")["state"] == original.pop("end")["state"] == "completed"   # files differ
    assert again == original
    assert (tmp_path / "again" / "paths.png").stat().st_size > 0
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"not an mcap file")
    capsys.readouterr()
    assert main(["replay", str(bogus)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2


def test_replay_of_a_live_log_names_its_figures_as_measured(logged: tuple[cs.SimResult, Path], tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """A bridge's run.mcap (origin "live") holds measured poses where a simulation logs the truth: replay
    says so, and calls its tracking figure measured, never truth, nor the run simulated."""
    result, _ = logged
    path = tmp_path / "live.mcap"
    with RunRecorder(result.mission, result.definition, mcap_path=path, origin="live") as recorder:
        for i in range(len(result.t)):
            recorder.log(i, result)
    replayed, _ = read_mcap(path)
    assert replayed.origin == "live"
    assert read_mcap(logged[1])[0].origin == "simulated"
    assert main(["replay", str(path), "--out", str(tmp_path / "again"), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("mission escort (triangle): 20.0 s live on robots: the poses are the tracker's, "
                          "there is no truth\n")
    assert "simulated" not in out
    assert "truth " not in out
    assert "    measured " in out
    assert "ran live 20.00 s" in (tmp_path / "again" / "run.log").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_live_view_serves_frames_to_a_websocket_client(logged: tuple[cs.SimResult, Path]) -> None:
    from websockets.sync.client import connect

    result, _ = logged
    view = LiveView(port=_free_port())
    try:
        recorder = RunRecorder(result.mission, result.definition, live=view)
        with connect(f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                     open_timeout=5) as ws:
            channels: dict[str, int] = {}
            while "/robots/truth" not in channels:
                frame = ws.recv(timeout=5)
                if isinstance(frame, str):
                    info = json.loads(frame)
                    if info.get("op") == "advertise":
                        channels.update({c["topic"]: c["id"] for c in info["channels"]})
            ws.send(json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": 7, "channelId": channels["/robots/truth"]}]}))
            received = 0
            for i in range(len(result.t)):   # the server takes the subscription asynchronously: retry
                recorder.log(i, result)
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 1:       # opcode 1: message data
                    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                    assert subscription == 7
                    assert log_time == round(result.t[i] * 1e9)
                    received += 1
                if received >= 3:
                    break
            assert received >= 3
    finally:
        view.stop()


def test_run_live_serves_the_run_as_it_happens(tmp_path: Path) -> None:
    """`clusterspace run --live`: a client connects while the mission runs and receives its frames."""
    import threading
    import time

    from websockets.sync.client import connect

    port = _free_port()
    status: list[int] = []
    runner = threading.Thread(target=lambda: status.append(main(
        ["run", "move", "--live", "--port", str(port), "--speed", "2", "--duration", "8",
         "--out", str(tmp_path / "live"), "--no-plots"])))
    runner.start()
    try:
        deadline = time.monotonic() + 10
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],  # type: ignore[list-item]
                             open_timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        with ws:
            channels: dict[str, int] = {}
            while "/cluster/state" not in channels:
                frame = ws.recv(timeout=5)
                if isinstance(frame, str) and json.loads(frame).get("op") == "advertise":
                    channels.update({c["topic"]: c["id"] for c in json.loads(frame)["channels"]})
            ws.send(json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": 3, "channelId": channels["/cluster/state"]}]}))
            times = []
            while len(times) < 5:
                frame = ws.recv(timeout=5)
                if isinstance(frame, bytes) and frame[0] == 1:
                    assert runner.is_alive()   # the frame came while the mission was still running
                    times.append(struct.unpack_from("<Q", frame, 5)[0] / 1e9)
                    assert json.loads(frame[13:])["variables"][:3] == ["xc", "yc", "thetac"]
        assert times == sorted(times)
        assert times[-1] < 8.0
    finally:
        runner.join(timeout=30)
    assert status == [0]
    assert (tmp_path / "live" / "run.mcap").stat().st_size > 0
