"""`clusterspace pilot --bridge` against the simulated fleet over Zenoh, each its own process: once the
pilot starts, the page's heartbeat keeps the robots driven, its loss sends zero commands, the e-stop stops
every robot, SIGTERM ends the session with zero commands, and the session's run.mcap replays with the
pilot's inputs.

The test is the page (a websocket client) and one more ROS 2 node that watches the commands.
"""

from __future__ import annotations

import contextlib
import json
import signal
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("zenoh")

from clusterspace.ros2.node import Node
from clusterspace.ros2.transport import Transport
from helpers import PilotPage, Processes, Watch, moving, pilot_state, until

pytestmark = pytest.mark.slow

WATCHDOG = 0.5 + 0.5   # s: the heartbeat timeout, and an allowance for scheduling and transport


def _estop(url: str, on: bool) -> None:
    request = urllib.request.Request(url + "api/estop", data=json.dumps({"on": on}).encode(), method="POST",
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=5) as response:
        assert json.load(response) == {"estop": on}


def _zero_since(watch: Watch, t: float) -> bool:
    return all(watch.since(i, t) and all(c == (0.0, 0.0, 0.0) for c in watch.since(i, t)) for i in range(3))


@pytest.fixture
def stack() -> Iterator[contextlib.ExitStack]:
    with contextlib.ExitStack() as pages:
        yield pages


def test_the_page_drives_the_bridge_and_its_heartbeat_is_a_deadman(
        router: str, mission: Path, procs: Processes,
        tmp_path: Path, stack: contextlib.ExitStack) -> None:
    fleet = procs.start("-m", "clusterspace", "fleet", str(mission), "--connect", router, cwd=tmp_path)
    with Node("clusterspace_test", Transport(connect=(router,), listen=("tcp/127.0.0.1:0",))) as node:
        watch = Watch(node, 3)
        pilot, url = procs.pilot(str(mission), "--bridge", "--connect", router, cwd=tmp_path)

        start = time.monotonic()
        until(lambda: all(len(watch.since(i, start)) > 10 for i in range(3)), 20, "the bridge's commands")
        assert _zero_since(watch, start)     # no page yet: the bridge keeps every robot at zero
        assert pilot_state(url)["safety"] == "heartbeat"

        page = PilotPage(url, stack)
        assert page.hello["source"] == "bridge"
        assert page.hello["pilot"] is True
        page.beating.set()
        until(lambda: pilot_state(url)["hold"], 15, "the pilot to hold the measured cluster")
        page.send({"type": "start"})          # take control: the mission's escort drives the robots
        beating = time.monotonic()
        until(lambda: moving(watch, range(3), beating), 15, "commands once the page's heartbeat runs")
        until(lambda: pilot_state(url)["safety"] == "ok", 5, "safety ok")

        page.beating.clear()                 # the page hangs: no heartbeat
        silent = time.monotonic()
        time.sleep(WATCHDOG + 1.0)
        assert _zero_since(watch, silent + WATCHDOG), "robots still driven after the heartbeat stopped"
        state = pilot_state(url)
        assert state["safety"] == "heartbeat"
        assert state["status"] == "stopped"

        page.beating.set()
        back = time.monotonic()
        until(lambda: moving(watch, range(3), back), 10, "commands once the heartbeat returns")

        _estop(url, True)
        pressed = time.monotonic()
        time.sleep(1.0)
        assert _zero_since(watch, pressed + 0.3)
        assert pilot_state(url)["safety"] == "estop"
        _estop(url, False)
        released = time.monotonic()
        until(lambda: moving(watch, range(3), released), 10, "commands once the e-stop is released")

        page.close()
        signalled = time.monotonic()
        pilot.send_signal(signal.SIGTERM)
        out, err = pilot.communicate(timeout=20)
        assert pilot.returncode == 0, err
        time.sleep(0.3)
        for i in range(3):
            assert watch.since(i, signalled)[-1] == (0.0, 0.0, 0.0)
    fleet.send_signal(signal.SIGTERM)
    assert fleet.wait(timeout=10) == 0
    assert "bridge live_escort" in out           # the bridge's summary
    assert "ticks by safety state" in out

    # The session's run.mcap: the bridge's ticks and the pilot's inputs, which `clusterspace replay` reads.
    from clusterspace.cli import main
    from clusterspace.pilot.replay import read_inputs

    log = tmp_path / "session" / "run.mcap"
    inputs = read_inputs(log)
    assert inputs
    assert any(not i["heartbeat"] for i in inputs)
    assert any(i["estop"] for i in inputs)
    assert main(["replay", str(log), "--no-plots", "--out", str(tmp_path / "replayed")]) == 0
    assert (tmp_path / "replayed" / "metrics.json").is_file()
