"""The pilot's web server in process (Starlette's test client): the page, the JSON API, the websocket,
the deadman and heartbeat, the e-stop, the token, refused messages and the replay. Each test runs a
simulated session in real time for a few seconds."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pilot_helpers import Session, simulated
from starlette.testclient import TestClient, WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect

from clusterspace.io.missions import load_mission
from clusterspace.pilot.server import MAX_MESSAGE
from clusterspace.status import STATUS_NAMES

pytestmark = pytest.mark.slow

Socket = Any


class Page:
    """A page on the websocket: it receives states and sends heartbeats (unless ``silent``)."""

    def __init__(self, ws: Socket) -> None:
        self.ws = ws
        self.hello = ws.receive_json()
        assert self.hello["type"] == "hello"
        self.beat = 0.0
        self.replies: list[dict[str, Any]] = []

    def send(self, message: object) -> None:
        self.ws.send_text(json.dumps(message))

    def states(self, seconds: float, *, silent: bool = False, also: dict[str, Any] | None = None
               ) -> list[dict[str, Any]]:
        """The states received over ``seconds``; meanwhile a heartbeat (and ``also``) every 0.1 s."""
        end, out = time.monotonic() + seconds, []
        while time.monotonic() < end:
            if not silent and time.monotonic() - self.beat > 0.1:
                self.send(also or {"type": "heartbeat"})
                self.beat = time.monotonic()
            message = self.ws.receive_json()
            (out if message["type"] == "state" else self.replies).append(message)
        return out

    def until(self, check: Callable[[dict[str, Any]], bool], seconds: float = 5.0, **options: Any
              ) -> dict[str, Any]:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for state in self.states(0.1, **options):
                if check(state):
                    return state
        raise AssertionError(f"no state satisfied the check within {seconds} s")


@pytest.fixture
def move() -> Session:
    return simulated("move")


def test_the_page_and_its_assets_are_served_from_the_package(move: Session) -> None:
    with TestClient(move.app) as client:
        page = client.get("/")
        assert page.status_code == 200
        assert '<script src="static/pilot.js">' in page.text
        for asset in ("static/pilot.js", "static/pilot.css"):
            response = client.get("/" + asset)
            assert response.status_code == 200, asset
            # nothing is fetched from elsewhere: no CDN, no download at run time
            assert "http://" not in response.text
            assert "https://" not in response.text
        assert "http://" not in page.text
        assert "https://" not in page.text


def test_api_state_names_the_cluster_variables_in_si_units(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        Page(ws).until(lambda s: s["t"] > 0.3)
        state = client.get("/api/state").json()
    d = move.live.definition
    assert set(state) >= {"t", "mode", "cluster", "desired", "robots", "status", "safety"}
    assert list(state["cluster"]) == list(d.variables)
    assert list(state["desired"]) == list(d.variables)
    assert np.array(state["robots"]).shape == (3, 3)
    assert state["mode"] == "centroid"        # `clusterspace pilot move` starts driving the centroid
    assert state["status"] in STATUS_NAMES
    assert state["safety"] == "ok"
    # the robots are where the mission starts them (SI units, radians)
    np.testing.assert_allclose(np.array(state["robots"])[:, :2],
                               np.array(load_mission("move").initial_poses)[:, :2], atol=0.3)
    assert state["hold"] is True             # nothing pressed yet: the measured cluster (θc = 0) holds
    assert state["desired"]["thetac"] == pytest.approx(0.0, abs=0.1)


def test_the_mission_clock_starts_when_the_first_page_connects(move: Session) -> None:
    """A page opened a while after the server started finds the mission at its start (issue 30: a page
    opened at t = 19.5 s found the target about to leave at 30 s): nothing is stepped before."""
    with TestClient(move.app) as client:
        time.sleep(1.5)
        assert client.get("/api/state").json() == {}         # not a tick yet
        assert move.live.ticks == 0
        with client.websocket_connect("/ws") as ws:
            page = Page(ws)
            first = page.until(lambda s: True)
            assert first["t"] <= 0.2
            page.until(lambda s: s["t"] >= 0.5)
        with client.websocket_connect("/ws") as ws:          # a later page does not start it again
            assert Page(ws).until(lambda s: True)["t"] >= 0.5


def test_a_session_holds_the_measured_cluster_until_the_pilot_takes_control() -> None:
    """The escort's robots start 1.7 m from the target's formation. With no key pressed the desired state
    is the measured cluster and stays there, and the robots stand; an arrow key (the mission owns the
    centroid: it does nothing) does not end the hold; Q does: θc turns from where it was held and the
    mission takes the centroid to the target."""
    session = simulated("escort")
    with TestClient(session.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        held = page.states(2.0)[5:]
        arrows = page.states(1.0, also={"type": "input", "axes": {"x": 1.0}})
        held += arrows
    assert all(s["hold"] for s in held)
    desired = np.array([[s["desired"][v] for v in ("xc", "yc", "thetac", "p", "q", "beta")] for s in held])
    assert np.ptp(desired, axis=0).max() < 1e-9                       # it holds ...
    assert desired[0, :2] == pytest.approx([-5 / 3, -1 / 3], abs=0.15)  # ... where the robots are
    robots = np.array([s["robots"] for s in held])[:, :, :2]
    assert np.ptp(robots, axis=0).max() < 0.05                        # no motion beyond noise
    assert held[-1]["status"] == "ok"

    session = simulated("escort")
    with TestClient(session.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        page.send({"type": "speed", "value": 1.0})
        start = page.until(lambda s: s["t"] > 0.5)
        turned = page.states(1.5, also={"type": "input", "axes": {"turn": 1.0}})
        assert not turned[-1]["hold"]
        assert turned[-1]["desired"]["thetac"] < start["desired"]["thetac"] - 0.1   # from the hold
        assert turned[-1]["desired"]["xc"] == pytest.approx(0.0, abs=0.2)           # the target's
        assert turned[-1]["desired"]["yc"] == pytest.approx(0.0, abs=0.2)


def test_start_ends_the_hold_and_hands_the_cluster_to_the_mission() -> None:
    session = simulated("escort", groups=())
    with TestClient(session.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        held = page.until(lambda s: s["t"] > 0.5)
        assert held["hold"] is True
        assert held["mode"] == "mission"
        page.send({"type": "start"})
        started = page.until(lambda s: not s["hold"])
        assert started["desired"]["xc"] == pytest.approx(0.0, abs=0.2)    # the mission's: on the target
        assert started["desired"]["thetac"] == pytest.approx(0.0, abs=1e-9)


def test_a_held_input_moves_the_desired_centroid_and_release_holds_it(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        assert page.hello["pilot"] is True
        start = page.until(lambda s: s["t"] > 0.5)
        driven = page.states(1.5, also={"type": "input", "axes": {"x": 1.0, "y": 0.0}})
        assert driven[-1]["desired"]["xc"] > start["desired"]["xc"] + 0.2
        assert driven[-1]["desired"]["yc"] == pytest.approx(start["desired"]["yc"], abs=1e-9)
        # released (no more input messages): after the input timeout the desired state holds
        page.states(0.5)
        held = page.states(1.0)
        xs = [s["desired"]["xc"] for s in held]
        assert max(xs) - min(xs) < 1e-9
        assert held[-1]["cluster"]["xc"] > start["cluster"]["xc"] + 0.1   # the robots followed


def test_heartbeat_loss_holds_the_cluster(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        page.until(lambda s: s["safety"] == "ok")
        page.send({"type": "input", "axes": {"x": 1.0}})
        silent = page.states(1.2, silent=True)    # the page froze: no heartbeat, the input never released
        assert silent[-1]["safety"] == "heartbeat"
        assert silent[-1]["heartbeat"] is False
        late = [s["desired"]["xc"] for s in silent if s["safety"] == "heartbeat"]
        assert len(late) >= 4
        assert max(late) - min(late) < 1e-9      # holds where it is
        assert silent[-1]["status"] != "stopped"  # simulation: held, not stopped
        back = page.until(lambda s: s["safety"] == "ok")
        assert back["heartbeat"] is True


def test_estop_latches_stops_every_robot_and_releases(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        page.until(lambda s: s["t"] > 0.5)
        assert client.post("/api/estop", json={"on": True}).json() == {"estop": True}
        stopped = page.until(lambda s: s["safety"] == "estop")
        assert stopped["estop"] is True
        later = page.states(0.6)
        assert all(s["status"] == "stopped" for s in later)
        assert all(c == [0.0, 0.0, 0.0] for s in later for c in s["commands"])
        page.send({"type": "input", "axes": {"x": 1.0}})   # driving does nothing while stopped
        xs = [s["desired"]["xc"] for s in page.states(0.5)]
        assert max(xs) - min(xs) < 1e-9
        assert client.get("/api/state").json()["safety"] == "estop"   # latched
        page.send({"type": "estop", "on": False})
        released = page.until(lambda s: not s["estop"])
        assert released["safety"] == "ok"
        page.until(lambda s: s["status"] != "stopped")


@pytest.mark.parametrize(("body", "status"), [
    (b"{", 400), (b'{"on": 1}', 400), (b'{"on": true, "x": 1}', 400), (b"[true]", 400),
    (b"[" * 3000 + b"]" * 3000, 413), (b"[" * 2000 + b"]" * 2000, 400), (b'{"on": ' + b"1" * 30 + b"}", 400),
    (b"\xff\xfe", 400)])
def test_estop_refuses_bad_bodies_with_a_reason(move: Session, body: bytes, status: int) -> None:
    with TestClient(move.app) as client:
        response = client.post("/api/estop", content=body)
        assert response.status_code == status
        assert response.json()["reason"]
        assert move.pilot.snapshot() == {} or client.get("/api/state").json()["estop"] is False


def test_bad_messages_are_refused_with_a_reason_counted_and_never_crash(move: Session) -> None:
    bad: list[tuple[object, str]] = [
        ("not json", "json"), ([1, 2], "format"), ({"type": "fly"}, "type"),
        ({"type": "input", "axes": {"x": 2.0}}, "range"), ({"type": "input", "axes": {"x": "fast"}}, "type"),
        ({"type": "input", "axes": {"warp": 1}}, "key"),
        ({"type": "input", "axes": {"shape": {"r9": 1}}}, "key"),
        ({"type": "input", "axes": {"x": 1}, "extra": 0}, "key"), ({"type": "estop", "on": "yes"}, "type"),
        ({"type": "mode", "mode": "centroid+warp"}, "range"), ({"type": "speed", "value": 5}, "range"),
        ('{"type": "input", "axes": {"x": NaN}}', "json"), ("x" * (MAX_MESSAGE + 1), "size"),
        # found by the second adversarial pass (issue 28): each once dropped the connection with a traceback
        ({"type": []}, "type"), ({"type": {}}, "type"), ({"type": None}, "type"),
        ("[" * 2000 + "]" * 2000, "json"), ('{"type": "input", "axes": {"x": ' + "9" * 4000 + "}}", "json"),
        ('{"type": "speed", "value": -' + "1" * 400 + "}", "json"),
        ('{"type": "input", "axes": {"x": 1e400}}', "type"),
    ]
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        for message, kind in bad:
            ws.send_text(message if isinstance(message, str) else json.dumps(message))
            reply = ws.receive_json()
            while reply["type"] == "state":
                reply = ws.receive_json()
            assert reply["type"] == "error", message
            assert reply["kind"] == kind, (message, reply)
            assert reply["reason"]
        ws.send_bytes(b"\x00\x01")
        state = page.until(lambda s: sum(s["rejected"].values()) == len(bad) + 1)
        assert state["rejected"]["range"] == 3
        assert state["rejected"]["type"] == 7
        assert state["safety"] == "ok"                     # still flying
        assert page.states(0.3)                            # still streaming


def test_only_the_pilot_drives_until_another_page_claims(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as first, \
            client.websocket_connect("/ws") as second:
        one, two = Page(first), Page(second)
        assert one.hello["pilot"] is True
        assert two.hello["pilot"] is False
        two.send({"type": "input", "axes": {"x": 1.0}})
        two.until(lambda s: any(r.get("kind") == "pilot" for r in two.replies))
        two.send({"type": "claim"})
        state = two.until(lambda s: s["pilot"] == two.hello["client"])
        start = state["desired"]["xc"]
        driven = two.states(1.0, also={"type": "input", "axes": {"x": 1.0}})
        assert driven[-1]["desired"]["xc"] > start + 0.1
        one.states(0.1)


def test_mode_and_speed_messages_change_what_the_pilot_owns_and_how_fast(move: Session) -> None:
    with TestClient(move.app) as client, client.websocket_connect("/ws") as ws:
        page = Page(ws)
        page.send({"type": "mode", "mode": "orientation+shape"})
        page.send({"type": "speed", "value": 1.0})
        # Two messages: a tick may come between them (a busy machine), so wait for both.
        state = page.until(lambda s: s["mode"] == "orientation+shape" and s["speed"] == 1.0)
        assert state["owned"] == ["thetac", "p", "q", "beta"]
        theta = state["desired"]["thetac"]
        turned = page.states(1.0, also={"type": "input", "axes": {"turn": 1.0}})
        # Q turns the formation counter-clockwise: θc, measured clockwise from +y, decreases
        assert turned[-1]["desired"]["thetac"] < theta - 0.2


def test_a_token_guards_the_api_and_the_websocket() -> None:
    session = simulated("move", token="s3cret")
    with TestClient(session.app) as client:
        assert client.get("/api/state").status_code == 401
        assert client.post("/api/estop", json={"on": True}).status_code == 401
        assert client.get("/api/state?token=wrong").status_code == 401
        assert client.get("/api/state?token=s3cret").status_code == 200
        assert client.get("/api/state", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect("/ws"):
            pass
        assert closed.value.code == 1008
        with client.websocket_connect("/ws?token=s3cret") as ws:
            assert Page(ws).hello["type"] == "hello"
        assert client.get("/").status_code == 200   # the page is public; it reads the token from its URL


def test_another_sites_page_can_neither_connect_nor_post(move: Session) -> None:
    """A page of another site could reach 127.0.0.1 from the pilot's own browser: its Origin is refused."""
    evil = {"Origin": "http://attacker.example"}
    with TestClient(move.app) as client:
        assert client.post("/api/estop", json={"on": False}, headers=evil).status_code == 401
        assert client.get("/api/state", headers=evil).status_code == 401
        with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect("/ws", headers=evil):
            pass
        assert closed.value.code == 1008
        own = {"Origin": "http://testserver"}             # the page the server itself served
        with client.websocket_connect("/ws", headers=own) as ws:
            assert Page(ws).hello["type"] == "hello"
        assert client.post("/api/estop", json={"on": True}, headers=own).status_code == 200


def test_a_page_of_another_name_is_refused_even_from_this_machine() -> None:
    """DNS rebinding: a page served as http://evil.example:PORT whose name then resolves to 127.0.0.1 sends
    its own name as Host and as Origin; the same-origin test alone let it read the state, release the
    e-stop and pilot, without a token on a loopback address."""
    from clusterspace.pilot.command import served_names
    from clusterspace.pilot.server import create_app

    session = simulated("move")
    app = create_app(session.pilot, hosts=served_names("127.0.0.1"))
    evil = {"Host": "evil.example:8765", "Origin": "http://evil.example:8765"}
    with TestClient(app, base_url="http://evil.example:8765") as client:
        for response in (client.get("/", headers=evil), client.get("/api/state", headers=evil),
                         client.post("/api/estop", json={"on": False}, headers=evil)):
            assert response.status_code == 400
        with pytest.raises(WebSocketDenialResponse) as denied, \
                client.websocket_connect("ws://evil.example:8765/ws", headers=evil):
            pass
        assert denied.value.status_code == 400
    for name in ("localhost", "127.0.0.1", "[::1]"):
        with TestClient(app, base_url=f"http://{name}:8765") as client:
            own = {"Origin": f"http://{name}:8765"}
            assert client.get("/api/state", headers=own).status_code == 200, name
            with client.websocket_connect(f"ws://{name}:8765/ws", headers=own) as ws:
                assert Page(ws).hello["type"] == "hello"
    with pytest.raises(ValueError, match="needs a token"):
        create_app(session.pilot, hosts=("*",))
    assert served_names("0.0.0.0") == ("*",)              # any name: the token printed guards it
    assert served_names("127.0.0.2")[-1] == "127.0.0.2"


def test_a_replay_plays_pauses_and_seeks_and_refuses_to_drive(tmp_path: Path) -> None:
    from clusterspace.io.mcap import read_mcap
    from clusterspace.pilot.replay import Replay, read_inputs
    from clusterspace.pilot.server import create_app

    log = _piloted_log(tmp_path)
    result, _ = read_mcap(log)
    inputs = read_inputs(log)
    assert len(inputs) == len(result.t)                     # one input record per tick
    assert any(i["held"] for i in inputs)
    replay = Replay(result, inputs)
    with TestClient(create_app(replay, hosts=("testserver",), driver=replay.run)) as client, \
            client.websocket_connect("/ws") as ws:
        page = Page(ws)
        assert page.hello["source"] == "replay"
        assert page.hello["replay"]["end"] == pytest.approx(result.t[-1])
        playing = page.states(0.6)
        assert playing[-1]["t"] > playing[0]["t"]
        page.send({"type": "replay", "action": "pause"})
        page.until(lambda s: not s["replay"]["playing"])
        paused = page.states(0.4)
        assert len({s["t"] for s in paused}) == 1
        for seek in ('{"type": "replay", "action": "seek", "t": ' + "9" * 4000 + "}",
                     {"type": "replay", "action": "seek", "t": "0.8"}):
            page.send(seek) if isinstance(seek, dict) else ws.send_text(seek)
            page.until(lambda s: any(r.get("kind") in ("json", "type") for r in page.replies))
            page.replies.clear()
        page.send({"type": "replay", "action": "seek", "t": 0.8})
        seeked = page.until(lambda s: s["t"] == pytest.approx(0.8))
        i = int(np.argmin(np.abs(result.t - 0.8)))
        np.testing.assert_allclose(np.array(seeked["robots"]).ravel(), result.robots[i])
        assert seeked["mode"] == "centroid"                 # what the pilot owned then, from its inputs
        assert seeked["owned"] == ["xc", "yc"]
        page.send({"type": "input", "axes": {"x": 1.0}})
        page.until(lambda s: any(r.get("kind") == "replay" for r in page.replies))
        assert client.post("/api/estop", json={"on": True}).status_code == 409


def _piloted_log(tmp_path: Path) -> Path:
    """A 2.5 s piloted session (the centroid driven along +x for 1 s) recorded to run.mcap, by the tick
    loop of `clusterspace pilot`, without a server."""
    import threading

    from clusterspace.io.mcap import RunRecorder
    from clusterspace.pilot.drivers import run_simulation

    session = simulated("move")
    client = session.pilot.connect()
    path = tmp_path / "run.mcap"
    recorder = RunRecorder(session.live.mission, session.live.definition, mcap_path=path)
    stop = threading.Event()

    def drive(state: dict[str, Any]) -> None:
        session.pilot.handle(client, {"type": "heartbeat"})
        if state["t"] < 1.0:
            session.pilot.handle(client, {"type": "input", "axes": {"x": 1.0}})

    with recorder:
        run_simulation(session.live, session.pilot, drive, stop, recorder=recorder, duration=2.5)
    return path
