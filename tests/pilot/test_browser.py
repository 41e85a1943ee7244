"""The pilot end to end in a real browser: Playwright for Python driving Debian's chromium
(``/usr/bin/chromium``) against the pilot's server (uvicorn, in a thread) and a simulated session in real
time. Keys, the e-stop button, a gamepad injected into the page, the screenshot's pixels, and no console
errors.

Without chromium these tests skip: ``apt-get install chromium`` (Debian) enables them; ``.ci/run``
installs it. ``CLUSTERSPACE_UPDATE_DOCS=1`` also writes the screenshots to ``docs/pilot/``.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pilot_helpers import serving, simulated

pytestmark = pytest.mark.slow

CHROMIUM = "/usr/bin/chromium"
if not (os.path.exists(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
    pytest.skip(f"no {CHROMIUM}: `apt-get install chromium` (Debian) enables the pilot's browser tests",
                allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api",
                               reason="Playwright for Python: pip install -e '.[test]'")
Image = pytest.importorskip("PIL.Image")

DOCS = Path(__file__).resolve().parents[2] / "docs" / "pilot"
ESCORT = Path(__file__).with_name("escort_past_obstacle.yaml")
VIEWPORT = {"width": 1280, "height": 800}
#: A fake gamepad in the page, standard mapping, whose axes and buttons the test sets.
FAKE_GAMEPAD = """
window.fakePad = {axes: [0, 0, 0, 0],
                  buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0}))};
Object.defineProperty(navigator, "getGamepads", {configurable: true, value: () => [{
    id: "clusterspace test pad", index: 0, connected: true, mapping: "standard", timestamp: performance.now(),
    axes: window.fakePad.axes, buttons: window.fakePad.buttons}]});
"""


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            yield browser
        finally:
            browser.close()


class Cockpit:
    """A page of the pilot, its console errors, and the server's state."""

    def __init__(self, page: Any, base: str) -> None:
        self.page, self.base = page, base
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.goto(base)
        page.wait_for_function("window.pilot && window.pilot.state && window.pilot.isPilot", timeout=20000)

    def state(self) -> dict[str, Any]:
        value: dict[str, Any] = self.page.evaluate("window.pilot.state")
        return value

    def api(self) -> dict[str, Any]:
        value: dict[str, Any] = self.page.request.get(self.base + "api/state").json()
        return value

    def wait(self, check: Callable[[dict[str, Any]], bool], seconds: float = 10.0) -> dict[str, Any]:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            state = self.state()
            if check(state):
                return state
            time.sleep(0.05)
        raise AssertionError(f"the page's state did not satisfy the check within {seconds} s: {self.state()}")

    def sample(self, seconds: float) -> list[dict[str, Any]]:
        """The states over ``seconds`` (every 0.1 s)."""
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            out.append(self.state())
            time.sleep(0.1)
        return out


def started(cockpit: Cockpit) -> dict[str, Any]:
    """Take control with Enter (the session held the measured cluster) and wait for the formation to
    reach what the mission keeps (a move turns to the goal's θc) and come to rest (its robots may still
    turn on the spot)."""
    cockpit.wait(lambda s: s["t"] > 0.5)
    cockpit.page.keyboard.press("Enter")
    def settled(s: dict[str, Any]) -> bool:
        turned = abs(s["cluster"]["thetac"] - s["desired"]["thetac"]) < 0.05
        resting = max(math.hypot(v, lateral) for v, lateral, _ in s["commands"]) < 0.05
        return turned and resting and not s["hold"]

    return cockpit.wait(settled, 30)


@pytest.fixture
def cockpit(browser: Any, request: pytest.FixtureRequest) -> Iterator[Cockpit]:
    mission = getattr(request, "param", "move")
    context = browser.new_context(viewport=VIEWPORT)
    context.add_init_script(FAKE_GAMEPAD)
    try:
        with serving(simulated(mission).app) as base:
            page = context.new_page()
            c = Cockpit(page, base)
            yield c
            assert c.errors == [], f"console errors: {c.errors}"
    finally:
        context.close()


def test_holding_an_arrow_key_moves_the_centroid_and_release_holds_it(cockpit: Cockpit) -> None:
    start = started(cockpit)
    cockpit.page.keyboard.down("ArrowRight")
    time.sleep(2.0)
    driving = cockpit.state()
    cockpit.page.keyboard.up("ArrowRight")
    assert driving["desired"]["xc"] > start["desired"]["xc"] + 0.3
    assert driving["desired"]["yc"] == pytest.approx(start["desired"]["yc"], abs=1e-9)
    time.sleep(0.6)                                  # the release reaches the server
    held = cockpit.sample(1.0)
    xs = [s["desired"]["xc"] for s in held]
    assert max(xs) - min(xs) < 1e-9                  # the desired centroid stopped on release ...
    time.sleep(1.5)
    settled = cockpit.sample(1.0)                    # ... and so do the robots, on it
    measured = [s["cluster"]["xc"] for s in settled]
    assert max(measured) - min(measured) < 0.05
    assert measured[-1] == pytest.approx(xs[-1], abs=0.2)
    assert measured[-1] > start["cluster"]["xc"] + 0.2               # the robots followed
    assert cockpit.api()["desired"]["xc"] == pytest.approx(xs[-1])


def test_the_estop_button_stops_every_robot_until_released(cockpit: Cockpit) -> None:
    cockpit.wait(lambda s: s["t"] > 0.5)
    cockpit.page.keyboard.down("ArrowUp")             # moving when the e-stop is pressed
    time.sleep(1.5)
    cockpit.page.click("#estop")
    cockpit.page.keyboard.up("ArrowUp")
    cockpit.wait(lambda s: s["safety"] == "estop", 3)
    assert cockpit.page.is_visible("#release")
    assert cockpit.page.inner_text("#safety") == "estop"
    time.sleep(1.5)                                   # the robots decelerate at their acceleration limit
    states = cockpit.sample(1.0)
    robots = np.array([s["robots"] for s in states])[:, :, :2]
    assert np.ptp(robots, axis=0).max() < 0.02        # every robot at rest within 2 cm for a second
    assert all(s["status"] == "stopped" for s in states)
    cockpit.page.keyboard.down("ArrowUp")             # driving does nothing while it is latched
    time.sleep(0.5)
    cockpit.page.keyboard.up("ArrowUp")
    assert cockpit.state()["safety"] == "estop"
    cockpit.page.click("#release")
    released = cockpit.wait(lambda s: not s["estop"], 3)
    assert released["safety"] == "ok"
    assert not cockpit.page.is_visible("#release")


def test_a_gamepad_turns_the_formation(cockpit: Cockpit) -> None:
    cockpit.wait(lambda s: s["t"] > 0.5)
    cockpit.page.click("button.group[data-group='orientation']")
    start = cockpit.wait(lambda s: "thetac" in s["owned"], 3)
    assert cockpit.page.inner_text("#gamepad").startswith("gamepad: clusterspace test pad")
    cockpit.page.evaluate("window.fakePad.axes[2] = 1")    # right stick right: clockwise
    time.sleep(1.5)
    cockpit.page.evaluate("window.fakePad.axes[2] = 0")
    turned = cockpit.state()
    assert turned["desired"]["thetac"] > start["desired"]["thetac"] + 0.2   # θc is measured clockwise
    time.sleep(0.6)
    thetas = [s["desired"]["thetac"] for s in cockpit.sample(0.8)]
    assert max(thetas) - min(thetas) < 1e-9                # centred stick: it holds
    cockpit.page.evaluate("window.fakePad.buttons[1] = {pressed: true, touched: true, value: 1}")  # B
    cockpit.wait(lambda s: s["estop"], 3)


def test_dragging_the_ghost_pulls_the_desired_centroid(cockpit: Cockpit) -> None:
    cockpit.wait(lambda s: s["t"] > 2.0)                     # the view has come to the cluster ...
    cockpit.page.keyboard.press("KeyF")                      # ... and stops following it
    assert cockpit.page.evaluate("window.pilot.view.follow") is False
    start = cockpit.state()
    x, y = cockpit.page.evaluate("window.pilot.view.toScreen(window.pilot.state.desired.xc, "
                                 "window.pilot.state.desired.yc)")
    scale = cockpit.page.evaluate("window.pilot.view.scale")
    cockpit.page.mouse.move(x, y)
    cockpit.page.mouse.down()
    cockpit.page.mouse.move(x, y - 2 * scale, steps=5)     # 2 m up (+y) of the desired centroid
    time.sleep(2.0)
    pulled = cockpit.state()
    cockpit.page.mouse.up()
    assert pulled["desired"]["yc"] > start["desired"]["yc"] + 0.15
    assert pulled["desired"]["xc"] == pytest.approx(start["desired"]["xc"], abs=0.05)
    time.sleep(0.6)
    ys = [s["desired"]["yc"] for s in cockpit.sample(0.6)]
    assert max(ys) - min(ys) < 1e-9                          # released: it holds


def test_the_help_line_shows_only_the_keys_that_act_in_the_mode(cockpit: Cockpit) -> None:
    """A move, the pilot on the centroid: the arrows and no turn or shape keys, and what the mission keeps;
    taking the orientation adds Q/E. The session holds until the pilot starts: the banner, and Enter."""
    cockpit.wait(lambda s: s["t"] > 0.5)
    keys, keeps = cockpit.page.inner_text("#keys"), cockpit.page.inner_text("#keeps")
    assert "←↑→↓ centroid" in keys
    for other in ("Q/E", "W/S", "+/−"):
        assert other not in keys
    assert "Enter start" in keys
    assert keeps == "the mission owns θc (the goal's), the shape (constant)"
    assert cockpit.page.is_visible("#hold")
    cockpit.page.click("button.group[data-group='orientation']")
    cockpit.page.wait_for_function("document.querySelector('#keys').innerText.includes('Q/E turn')",
                                   timeout=3000)
    assert cockpit.page.inner_text("#keeps") == "the mission owns the shape (constant)"
    cockpit.page.keyboard.press("Enter")                          # start: the hold ends
    cockpit.wait(lambda s: not s["hold"], 3)
    cockpit.page.wait_for_function("document.querySelector('#hold').hidden", timeout=3000)
    assert "Enter start" not in cockpit.page.inner_text("#keys")


@pytest.mark.parametrize("cockpit", [str(ESCORT)], indirect=True)
def test_an_escorts_help_line_says_the_mission_owns_the_centroid(cockpit: Cockpit) -> None:
    """In an escort the arrows do nothing (the mission keeps the centroid on the target): the help line
    does not list them and says why, and pressing one says so instead of silently doing nothing."""
    cockpit.wait(lambda s: s["t"] > 0.5)
    keys = cockpit.page.inner_text("#keys")
    assert "←" not in keys
    assert "drag the ghost" not in keys
    for acting in ("Q/E turn", "+/− scale", "W/S"):
        assert acting in keys
    assert cockpit.page.inner_text("#keeps") == "the mission owns the centroid (on the target)"
    cockpit.page.keyboard.down("ArrowRight")
    time.sleep(0.5)
    cockpit.page.keyboard.up("ArrowRight")
    assert "the mission owns the centroid (on the target)" in cockpit.page.inner_text("#toast")
    assert cockpit.state()["hold"] is True                        # an arrow does not take control


def _robot_span(cockpit: Cockpit) -> tuple[float, list[list[float]]]:
    """The view's scale (px/m) and the robots' screen positions."""
    scale, points = cockpit.page.evaluate("[window.pilot.view.scale, window.pilot.state.robots.map("
                                          "p => window.pilot.view.toScreen(p[0], p[1]))]")
    return float(scale), points


def test_the_view_fits_the_formation_and_zooms_by_keys_buttons_and_wheel(browser: Any) -> None:
    """Issue 30: in a 1400x900 view a 3-robot formation was 1 m = 60 px. By default the view fits it (the
    formation spans over a third of the height); ] and [ and the buttons zoom by 1.25 and stop fitting, the
    wheel zooms, 0 fits again."""
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        with serving(simulated("move").app) as base:
            cockpit = Cockpit(context.new_page(), base)
            cockpit.wait(lambda s: s["t"] > 1.5)
            fitted, points = _robot_span(cockpit)
            assert fitted > 150
            ys = [p[1] for p in points]
            assert max(ys) - min(ys) > 900 / 3
            assert all(0 < x < 1400 and 0 < y < 900 for x, y in points)
            page = cockpit.page
            page.keyboard.press("BracketRight")
            assert _robot_span(cockpit)[0] == pytest.approx(1.25 * fitted, rel=0.02)
            assert "on" not in (page.get_attribute("#fit", "class") or "")
            time.sleep(0.5)                                        # no longer fitting: it stays
            assert _robot_span(cockpit)[0] == pytest.approx(1.25 * fitted, rel=0.02)
            page.keyboard.press("BracketLeft")
            page.keyboard.press("BracketLeft")
            assert _robot_span(cockpit)[0] == pytest.approx(fitted / 1.25, rel=0.02)
            page.click("#zoom-in")
            assert _robot_span(cockpit)[0] == pytest.approx(fitted, rel=0.02)
            page.click("#zoom-out")
            before = _robot_span(cockpit)[0]
            page.mouse.move(700, 450)
            page.mouse.wheel(0, -300)                               # wheel up: in
            page.wait_for_function(f"window.pilot.view.scale > {before * 1.2}", timeout=3000)
            page.keyboard.press("Digit0")                          # fit again
            page.wait_for_function(f"Math.abs(window.pilot.view.scale / {fitted} - 1) < 0.05", timeout=5000)
            assert "on" in (page.get_attribute("#fit", "class") or "")
            assert cockpit.errors == []
    finally:
        context.close()


def test_a_replay_plays_and_scrubs_on_the_page(browser: Any, tmp_path: Path) -> None:
    from test_server import _piloted_log

    from clusterspace.io.mcap import read_mcap
    from clusterspace.pilot.command import served_names
    from clusterspace.pilot.replay import Replay, read_inputs
    from clusterspace.pilot.server import create_app

    log = _piloted_log(tmp_path)
    result, _ = read_mcap(log)
    replay = Replay(result, read_inputs(log))
    context = browser.new_context(viewport=VIEWPORT)
    try:
        with serving(create_app(replay, hosts=served_names("127.0.0.1"), driver=replay.run)) as base:
            page = context.new_page()
            errors: list[str] = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(base)
            page.wait_for_function("window.pilot && window.pilot.state", timeout=20000)
            assert page.is_visible("#timeline")
            assert not page.is_visible("#estop")
            page.click("#play")                              # it was playing: pause
            page.wait_for_function("!window.pilot.state.replay.playing", timeout=5000)
            page.eval_on_selector("#scrub",
                                  "(el) => { el.value = 1.2; el.dispatchEvent(new Event('input')); }")
            page.wait_for_function("Math.abs(window.pilot.state.t - 1.2) < 1e-6", timeout=5000)
            assert "replay" in page.inner_text("#role")
            assert errors == []
    finally:
        context.close()


def _robot_pixels(image: Any, center: tuple[float, float], color: str, radius: float) -> float:
    """The fraction of the disc of ``radius`` px about ``center`` drawn in ``color`` (#rrggbb)."""
    rgb = np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)])
    pixels = np.asarray(image.convert("RGB"), dtype=int)
    y, x = np.mgrid[0:pixels.shape[0], 0:pixels.shape[1]]
    disc = (x - center[0]) ** 2 + (y - center[1]) ** 2 <= radius ** 2
    close = np.abs(pixels - rgb).max(axis=-1) <= 40
    return float(close[disc].mean())


@pytest.mark.parametrize("cockpit", [str(ESCORT), "move"], indirect=True)
def test_a_screenshot_shows_the_formation(cockpit: Cockpit, tmp_path: Path) -> None:
    if cockpit.page.evaluate("window.pilot.hello.mission.type") == "move":
        started(cockpit)                              # the formation turns to the goal's θc ...
        cockpit.page.keyboard.down("ArrowRight")      # ... and the pilot drives the centroid
        time.sleep(1.5)
        cockpit.page.keyboard.up("ArrowRight")
        time.sleep(0.5)
    else:
        cockpit.page.keyboard.down("KeyQ")            # the escort: the pilot turns the formation ...
        time.sleep(1.2)
        cockpit.page.keyboard.up("KeyQ")
        cockpit.page.keyboard.press("Digit1")         # ... and stretches p
        cockpit.page.keyboard.down("KeyW")
        time.sleep(0.8)
        cockpit.page.keyboard.up("KeyW")
    state = cockpit.wait(lambda s: s["t"] > 3.0)
    name = f"pilot-{cockpit.page.evaluate('window.pilot.hello.mission.name')}.png"
    png = cockpit.page.screenshot()
    positions = cockpit.page.evaluate(
        "window.pilot.state.robots.map(p => window.pilot.view.toScreen(p[0], p[1]))")
    colors, radius = cockpit.page.evaluate("[window.pilot.hello.colors, window.pilot.hello.radius * "
                                           "window.pilot.view.scale]")
    image = Image.open(io.BytesIO(png))
    assert image.size == (VIEWPORT["width"], VIEWPORT["height"])
    for i, (center, color) in enumerate(zip(positions, colors, strict=True)):
        assert _robot_pixels(image, center, color, 0.8 * radius) > 0.5, f"robot {i + 1} is not drawn there"
    # ... and nowhere near the far corner of the world view is a robot's colour
    assert _robot_pixels(image, (640, 780), colors[0], 10) == 0.0
    assert state["cluster"]["xc"] is not None
    assert "you are the pilot" in cockpit.page.inner_text("#role")
    (tmp_path / name).write_bytes(png)
    if os.environ.get("CLUSTERSPACE_UPDATE_DOCS"):
        DOCS.mkdir(parents=True, exist_ok=True)
        shutil.copy(tmp_path / name, DOCS / name)
