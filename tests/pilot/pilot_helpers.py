"""Shared set-up of the pilot's tests: a simulated session behind the web app, in process. (Not a
conftest.py: tests/ros2 has one too, and `from conftest import` would find whichever was loaded first.)"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from starlette.applications import Starlette

from clusterspace.io.missions import load_mission
from clusterspace.pilot.command import LOOPBACK_HOSTS
from clusterspace.pilot.drivers import Publish, run_simulation
from clusterspace.pilot.server import create_app
from clusterspace.pilot.session import Pilot
from clusterspace.sim.live import LiveSession


@dataclass
class Session:
    """A simulated pilot session and its app (the ticks run in real time once the app starts)."""

    app: Starlette
    pilot: Pilot
    live: LiveSession


def simulated(mission: str = "move", *, token: str | None = None, **options: Any) -> Session:
    m = load_mission(mission)
    live = LiveSession(m)
    pilot = Pilot(m, live.definition, source="sim", **options)

    def driver(publish: Publish, stop: threading.Event) -> None:
        run_simulation(live, pilot, publish, stop)

    app = create_app(pilot, hosts=("testserver", *LOOPBACK_HOSTS), token=token, driver=driver)
    return Session(app, pilot, live)


@contextlib.contextmanager
def serving(app: Starlette) -> Iterator[str]:
    """``app`` served by uvicorn on a free port of 127.0.0.1 in a thread; yields its base URL."""
    import uvicorn

    from clusterspace.pilot.command import listen

    sock = listen("127.0.0.1", 0)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws="websockets-sansio", lifespan="on",
                                           timeout_graceful_shutdown=1))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        end = time.monotonic() + 20
        while not server.started:
            if not thread.is_alive() or time.monotonic() > end:
                raise RuntimeError("the pilot's server did not start")
            time.sleep(0.02)
        yield f"http://127.0.0.1:{sock.getsockname()[1]}/"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()
