"""`clusterspace pilot` on the command line: its help, its one-line errors, a whole session (a page on its
websocket starts the clock) that ends by its --duration and writes run.mcap (which `clusterspace replay`
reads), and the token."""

from __future__ import annotations

import contextlib
import json
import re
import socket
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from clusterspace.cli import main

pytestmark = pytest.mark.slow


def test_help_names_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["pilot", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for option in ("--port", "--host", "--no-browser", "--replay", "--bridge", "--transport", "--token",
                   "--mode", "--duration", "--out", "--seed"):
        assert option in text, option
    assert "docs/pilot.md" in text


@pytest.mark.parametrize(("args", "message"), [
    (["pilot", "move", "--mode", "warp"], "mode 'warp'"),
    (["pilot", "--replay", "nowhere.mcap"], "no such run log"),
    (["pilot", "move", "--replay", "nowhere.mcap"], "give no MISSION"),
    (["pilot", "move", "--duration", "-1"], "argument --duration: expected a positive number (s)"),
    (["pilot", "no_such_mission"], "no_such_mission"),
])
def test_user_errors_are_one_line_and_exit_2(args: list[str], message: str, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    try:
        status = main([*args, "--no-browser"])
    except SystemExit as exc:   # argparse's own usage errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message in err


def test_a_busy_port_is_a_one_line_error_said_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """... before anything compiles or is written (every kernel counted as not compiled yet: a compile's
    notice would come first)."""
    import clusterspace._jit as jit

    monkeypatch.setattr(jit, "needs_compile", lambda name: True)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        out = tmp_path / "out"
        assert main(["pilot", "move", "--no-browser", "--port", str(port), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"clusterspace: error: cannot listen on 127.0.0.1:{port}: ")
    assert err.count("\n") == 1
    assert not out.exists()


@contextlib.contextmanager
def a_page(port: int, token: str | None = None) -> Iterator[None]:
    """A page on the session's websocket (once the server is up), sending heartbeats: the mission clock
    starts when the first page connects, so a session's --duration runs from then."""
    from websockets.exceptions import ConnectionClosed, InvalidStatus
    from websockets.sync.client import connect

    stop = threading.Event()

    def beat() -> None:
        url = f"ws://127.0.0.1:{port}/ws" + (f"?token={token}" if token else "")
        while not stop.is_set():
            try:
                with connect(url, open_timeout=2, close_timeout=1) as ws:
                    while not stop.wait(0.1):
                        ws.send(json.dumps({"type": "heartbeat"}))
            except (OSError, ConnectionClosed, InvalidStatus, TimeoutError):   # not up yet, or it ended
                stop.wait(0.1)

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=5)


def _poll(url: str, seen: list[dict[str, object]], stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                seen.append(json.load(response))
        except (OSError, json.JSONDecodeError):   # not up yet, gone, or slow (a loaded machine): next time
            pass
        time.sleep(0.1)


def test_a_session_runs_for_its_duration_and_its_log_replays(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    port = _free_port()
    seen: list[dict[str, object]] = []
    stop = threading.Event()
    poller = threading.Thread(target=_poll, args=(f"http://127.0.0.1:{port}/api/state?token=t0k", seen, stop))
    poller.start()
    try:
        with a_page(port, "t0k"):
            status = main(["pilot", "move", "--no-browser", "--port", str(port), "--duration", "2",
                           "--token", "t0k", "--out", str(tmp_path / "session")])
    finally:
        stop.set()
        poller.join()
    out = capsys.readouterr().out
    assert status == 0
    assert re.search(rf"pilot: http://127\.0\.0\.1:{port}/\?token=t0k", out)
    assert seen, "the API never answered"
    assert {s["mode"] for s in seen if s} == {"centroid"}
    log = tmp_path / "session" / "run.mcap"
    assert f"wrote {log}" in out
    assert main(["replay", str(log), "--no-plots", "--out", str(tmp_path / "replayed")]) == 0
    metrics = json.loads((tmp_path / "replayed" / "metrics.json").read_text())
    assert metrics["ticks"] == 21                     # 2 s at 10 Hz, both ends


def test_without_out_a_session_gets_a_new_run_folder_linked_as_latest(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        port = _free_port()
        with a_page(port):
            assert main(["pilot", "move", "--no-browser", "--port", str(port), "--duration", "0.5"]) == 0
    folders = sorted(p for p in (tmp_path / "runs" / "move").iterdir() if p.name != "latest")
    assert len(folders) == 2
    assert all(p.name.endswith(("-pilot", "-pilot-2")) and (p / "run.mcap").is_file() for p in folders)
    latest = tmp_path / "runs" / "move" / "latest"
    assert latest.resolve() == folders[-1].resolve()            # the newer (names sort by time, then -2)
    assert f"wrote {Path('runs') / 'move' / latest.resolve().name / 'run.mcap'}" in capsys.readouterr().out


def test_with_a_token_a_request_without_it_is_refused(tmp_path: Path) -> None:
    port = _free_port()
    codes: list[int] = []

    def ask() -> None:
        end = time.monotonic() + 20
        while time.monotonic() < end and not codes:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=2)
                codes.append(200)
            except urllib.error.HTTPError as exc:
                codes.append(exc.code)
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.1)

    asker = threading.Thread(target=ask)
    asker.start()
    with a_page(port, "x"):
        assert main(["pilot", "move", "--no-browser", "--port", str(port), "--duration", "1.5", "--token",
                     "x", "--out", str(tmp_path)]) == 0
    asker.join()
    assert codes == [401]


def test_only_loopback_hosts_go_without_a_token() -> None:
    from clusterspace.pilot.command import is_loopback, page_url, session_token

    assert session_token("127.0.0.1", None) is None
    assert session_token("127.0.0.1", "mine") == "mine"
    first, second = session_token("0.0.0.0", None), session_token("192.168.1.20", None)
    assert first is not None
    assert second is not None
    assert first != second
    assert len(first) >= 24
    assert page_url("10.1.2.3", 8765, first) == f"http://10.1.2.3:8765/?token={first}"

    assert is_loopback("127.0.0.1")
    assert is_loopback("127.4.5.6")
    assert is_loopback("::1")
    assert is_loopback("localhost")
    assert not is_loopback("0.0.0.0")
    assert not is_loopback("192.168.1.20")
    assert not is_loopback("robots.lab")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
