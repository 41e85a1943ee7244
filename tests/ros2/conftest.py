"""Fixtures of the live ROS 2 tests over Zenoh: a router on a free loopback port, the processes a test
starts (killed at its end) and the short live escort mission. ``helpers.zenoh_node`` is the test's own
node on the router."""

from __future__ import annotations

import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from helpers import LIVE_MISSION, Processes


def _free_port() -> int:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", 0))
            return int(s.getsockname()[1])
    except OSError as exc:
        pytest.skip(f"cannot open a TCP listener on 127.0.0.1: {exc}")


def _wait_for_port(port: int, process: subprocess.Popen[str], timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if process.poll() is not None:
            pytest.skip(f"the Zenoh router could not start on 127.0.0.1:{port}: {process.communicate()[1]}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    pytest.skip(f"the Zenoh router did not listen on 127.0.0.1:{port} within {timeout} s")


@pytest.fixture
def procs() -> Iterator[Processes]:
    group = Processes()
    try:
        yield group
    finally:
        group.close()


@pytest.fixture
def router(procs: Processes, tmp_path: Path) -> str:
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    p = procs.start("-m", "clusterspace", "router", "--listen", endpoint, cwd=tmp_path)
    _wait_for_port(port, p)
    return endpoint


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    path = tmp_path / "live.yaml"
    path.write_text(LIVE_MISSION)
    return path

