"""The pilot: the cost of one piloted tick, and the page's frame and state rates in chromium.

Run: ``.venv/bin/python benchmarks/bench_pilot.py`` (the second part needs Debian's chromium at
``/usr/bin/chromium`` and Playwright). Prints (never asserts):

1. microseconds per tick of a simulated session without the real-time wait, best of 5 passes of 300
   ticks, for its parts: the pilot's ``command`` (reference and limits, with an input held), the
   simulator's step, ``RunRecorder.log_tick`` to run.mcap, and the page's state (``observe`` and JSON);
2. the page in headless chromium for 5 s while an arrow key is held: frames drawn per second
   (``requestAnimationFrame``) and states received per second (the control rate, 10 Hz for ``move``).
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from clusterspace.io.mcap import RunRecorder
from clusterspace.io.missions import load_mission
from clusterspace.pilot.command import LOOPBACK_HOSTS
from clusterspace.pilot.drivers import run_simulation
from clusterspace.pilot.server import create_app
from clusterspace.pilot.session import Pilot
from clusterspace.sim.live import LiveSession

CHROMIUM = "/usr/bin/chromium"


def tick_costs(mission_name: str) -> dict[str, float]:
    mission = load_mission(mission_name)
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(5):
            session = LiveSession(mission)
            pilot = Pilot(mission, session.definition, source="sim")
            client = pilot.connect()
            recorder = RunRecorder(mission, session.definition, mcap_path=Path(folder) / "run.mcap")
            parts = {"command": 0.0, "step": 0.0, "log_tick": 0.0, "state": 0.0}
            last = None
            for _ in range(300):
                pilot.handle(client, {"type": "input", "axes": {"x": 1.0, "turn": 0.5}})
                t0 = time.perf_counter()
                pilot.command(session, last)
                t1 = time.perf_counter()
                tick = session.step()
                t2 = time.perf_counter()
                recorder.log_tick(tick)
                t3 = time.perf_counter()
                json.dumps(pilot.observe(tick), allow_nan=False)
                t4 = time.perf_counter()
                last = tick["desired"]
                for name, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                    parts[name] += dt
            recorder.close()
            for name, total in parts.items():
                best[name] = min(best.get(name, np.inf), total / 300 * 1e6)
    return best


def page_rates(seconds: float = 5.0) -> tuple[float, float]:
    import uvicorn
    from playwright.sync_api import sync_playwright

    from clusterspace.pilot.command import listen

    mission = load_mission("move")
    session = LiveSession(mission)
    pilot = Pilot(mission, session.definition, source="sim")
    app = create_app(pilot, hosts=LOOPBACK_HOSTS,
                     driver=lambda publish, stop: run_simulation(session, pilot, publish, stop))
    sock = listen("127.0.0.1", 0)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws="websockets-sansio"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(f"http://127.0.0.1:{sock.getsockname()[1]}/")
            page.wait_for_function("window.pilot && window.pilot.state && window.pilot.isPilot")
            # count the states the page takes (it assigns each to window.pilot.state)
            page.evaluate("""() => { window.benchStates = 0; let last = window.pilot.state;
                Object.defineProperty(window.pilot, "state", {configurable: true, get() { return last; },
                                      set(v) { last = v; window.benchStates++; }}); }""")
            page.keyboard.down("ArrowRight")
            frames0, start = page.evaluate("window.pilot.frames"), time.monotonic()
            time.sleep(seconds)
            frames1, states = page.evaluate("[window.pilot.frames, window.benchStates]")
            elapsed = time.monotonic() - start
            page.keyboard.up("ArrowRight")
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    return (frames1 - frames0) / elapsed, states / elapsed


def main() -> None:
    print("one piloted tick without the real-time wait, µs (best of 5 x 300 ticks)")
    print(f"{'mission':<16}{'command':>10}{'step':>10}{'log_tick':>10}{'state':>10}{'total':>10}")
    for name in ("move", "escort", "patrol_hexagon"):
        c = tick_costs(name)
        print(f"{name:<16}" + "".join(f"{c[k]:>10.1f}" for k in ("command", "step", "log_tick", "state"))
              + f"{sum(c.values()):>10.1f}")
    if not os.path.exists(CHROMIUM):
        print(f"no {CHROMIUM}: the page's rates are not measured (apt-get install chromium)")
        return
    fps, states = page_rates()
    print(f"page in headless chromium, 5 s with a key held: {fps:.1f} frames/s drawn, {states:.1f} states/s "
          "received")


if __name__ == "__main__":
    main()
