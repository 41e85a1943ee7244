"""Assertion helpers and strategies shared by the tests."""

from __future__ import annotations

import contextlib
import functools
import importlib
import itertools
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from clusterspace.angles import wrap
from clusterspace.clusters import user
from clusterspace.ros2.middleware import Callback, RosNode
from clusterspace.ros2.wire import Attachment, Codec


def assert_close(actual: ArrayLike, expected: ArrayLike, *, atol: float, rtol: float = 0.0,
                 angular: ArrayLike | None = None) -> None:
    """Assert ``actual ≈ expected`` elementwise; NaN anywhere fails; ``angular`` entries compare mod 2π."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"shape {a.shape} != {e.shape}"
    assert np.all(np.isfinite(a)), f"non-finite values in actual: {a}"
    assert np.all(np.isfinite(e)), f"non-finite values in expected: {e}"
    diff = a - e
    if angular is not None:
        mask = np.broadcast_to(np.asarray(angular, dtype=bool), diff.shape)
        diff = np.where(mask, wrap(diff), diff)
    bound = atol + rtol * np.abs(e)
    worst = np.unravel_index(np.argmax(np.abs(diff) - bound), diff.shape)
    assert np.all(np.abs(diff) <= bound), (
        f"max excess at {tuple(int(i) for i in worst)}: actual {a[worst]!r}, expected {e[worst]!r}, "
        f"|diff| {abs(diff[worst]):.3e} > {bound[worst]:.3e}")


def robot_angular(n: int) -> NDArray[np.bool_]:
    """Which robot-space entries of ``n`` robots are angles (every third: the headings)."""
    return np.array([False, False, True] * n)


ROBOT_ANGULAR = robot_angular(3)

coordinate = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
yaw = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)


def triangle_poses(min_separation: float = 0.05) -> st.SearchStrategy[NDArray[np.float64]]:
    """Robot poses (9,) of three robots with p, q and |robot 1 - centroid| above ``min_separation``.

    Both orientations of the triangle (robot 3 left or right of the line from robot 1 to robot 2) are
    drawn, as are collinear formations that are not singular.
    """
    def ok(R: NDArray[np.float64]) -> bool:
        r1, r2, r3 = R[0:2], R[3:5], R[6:8]
        return bool(min(np.linalg.norm(r2 - r1), np.linalg.norm(r3 - r1),
                        np.linalg.norm(r1 - (r1 + r2 + r3) / 3)) > min_separation)

    return st.tuples(*([coordinate, coordinate, yaw] * 3)).map(np.array).filter(ok)


def triangle_states(min_size: float = 0.05) -> st.SearchStrategy[NDArray[np.float64]]:
    """Cluster states (9,) of the triangle away from its singularities, any angles (unwrapped)."""
    length = st.floats(min_size, 10.0)
    angle = st.floats(-2 * math.pi, 2 * math.pi)

    def ok(C: NDArray[np.float64]) -> bool:
        p, q, b = C[6], C[7], C[8]
        return bool(math.sqrt(max(p * p + q * q + 2 * p * q * math.cos(b), 0.0)) / 3 > min_size)

    return st.tuples(coordinate, coordinate, angle, angle, angle, angle, length, length,
                     angle).map(np.array).filter(ok)


def central_difference(f: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64],
                       angular: ArrayLike, h: float = 1e-6) -> NDArray[np.float64]:
    """d f / d x ``(m, m)`` by central differences; ``angular`` outputs are differenced modulo 2π."""
    mask = np.asarray(angular, dtype=bool)
    columns = []
    for k in range(x.size):
        step = np.zeros_like(x)
        step[k] = h
        d = f(x + step) - f(x - step)
        columns.append(np.where(mask, wrap(d), d) / (2 * h))
    return np.stack(columns, axis=-1)


def rigid_motion(R: NDArray[np.float64], alpha: float, shift: tuple[float, float]) -> NDArray[np.float64]:
    """Robot poses ``(..., 3n)`` rotated by ``alpha`` (CCW) about the origin, then translated by ``shift``."""
    c, s = math.cos(alpha), math.sin(alpha)
    out = R.copy()
    x, y = R[..., 0::3], R[..., 1::3]
    out[..., 0::3] = c * x - s * y + shift[0]
    out[..., 1::3] = s * x + c * y + shift[1]
    out[..., 2::3] = R[..., 2::3] + alpha
    return out


# -- ROS 2 end-to-end tests ---------------------------------------------------------------------------

#: A short escort with a static target, for the tests that run the bridge against live robots.
LIVE_MISSION = """\
name: live_escort
description: Short escort for the ROS 2 end-to-end tests; the target is static.
duration: 60
seed: 3
cluster: triangle
robots:
  model: differential_drive
  max_speed: 0.5
  max_turn_rate: 2.0
  initial_poses:
    - [0.8, 1.6, 0.0]
    - [-1.5, -0.3, 0.0]
    - [0.6, -1.6, 1.57]
target:
  position: [0.0, 0.0]
tracker: {rate: 10, position_noise: 0.02, heading_noise: 0.01, latency: 0.1}
mission:
  type: escort
  shape: {p: 2.0, q: 2.0, beta: 60deg}
  orientation: 0deg
avoidance:
  target: {detection: 1.0, avoidance: 0.4}
metrics:
  transient: 12
"""


class Processes:
    """Subprocesses that are always reaped (killed if still running) at the end of a test. They inherit
    the environment without ``ROS_DOMAIN_ID``, plus ``env``."""

    def __init__(self, env: Mapping[str, str] | None = None) -> None:
        self.running: list[subprocess.Popen[str]] = []
        self.env = dict(env or {})

    def start(self, *args: str, cwd: Path, env: Mapping[str, str] | None = None) -> subprocess.Popen[str]:
        """``python *args`` in ``cwd``, with ``env`` on top of the group's environment."""
        environment = {**os.environ, "PYTHONUNBUFFERED": "1"}
        environment.pop("ROS_DOMAIN_ID", None)
        environment.update(self.env)
        environment.update(env or {})
        p = subprocess.Popen([sys.executable, *args], cwd=cwd, env=environment, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        self.running.append(p)
        return p

    def pilot(self, *args: str, cwd: Path) -> tuple[subprocess.Popen[str], str]:
        """``clusterspace pilot *args --no-browser --port 0 --out session`` in ``cwd``, and the URL it
        printed first (its stderr in the failure when it printed another line)."""
        pilot = self.start("-m", "clusterspace", "pilot", *args, "--no-browser", "--port", "0", "--out",
                           "session", cwd=cwd)
        assert pilot.stdout is not None
        line = pilot.stdout.readline()
        assert line.startswith("pilot: http://127.0.0.1:"), line + (pilot.stderr.read() if pilot.poll()
                                                                    else "")
        return pilot, line.split()[1]

    def close(self) -> None:
        for p in self.running:
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=10)


class Watch:
    """Twist commands received per robot topic ``/robot<i>/cmd_vel``: (arrival monotonic s, (v, vl, w)),
    on any :class:`~clusterspace.ros2.middleware.RosNode`."""

    def __init__(self, node: RosNode, robots: int) -> None:
        self.lock = threading.Lock()
        self.twists: dict[int, list[tuple[float, tuple[float, float, float]]]] = {
            i: [] for i in range(robots)}
        for i in range(robots):
            node.subscribe(f"/robot{i + 1}/cmd_vel", "geometry_msgs/msg/Twist", self._on(i))

    def _on(self, i: int) -> Callback:
        def on_twist(message: object, attachment: Attachment | None) -> None:
            with self.lock:
                self.twists[i].append((time.monotonic(), Codec.twist_of(message)))
        return on_twist

    def since(self, i: int, t: float) -> list[tuple[float, float, float]]:
        with self.lock:
            return [c for (s, c) in self.twists[i] if s >= t]


class Poses:
    """The poses ``nav_msgs/Odometry`` on ``/robot<i>/odom`` report per robot: (arrival monotonic s, (x, y,
    yaw)), on any :class:`~clusterspace.ros2.middleware.RosNode`."""

    def __init__(self, node: RosNode, robots: int) -> None:
        self.lock = threading.Lock()
        self.poses: dict[int, list[tuple[float, tuple[float, float, float]]]] = {i: [] for i in range(robots)}
        for i in range(robots):
            node.subscribe(f"/robot{i + 1}/odom", "nav_msgs/msg/Odometry", self._on(i))

    def _on(self, i: int) -> Callback:
        def on_odometry(message: object, attachment: Attachment | None) -> None:
            with self.lock:
                self.poses[i].append((time.monotonic(), Codec.pose_of(message)))
        return on_odometry

    def since(self, i: int, t: float) -> NDArray[np.float64]:
        """Robot ``i``'s poses ``(k, 3)`` since ``t`` (monotonic s)."""
        with self.lock:
            return np.array([p for (s, p) in self.poses[i] if s >= t], dtype=float).reshape(-1, 3)


class PilotPage:
    """A page of ``clusterspace pilot`` at ``url``, on its websocket (closed with ``stack``): it sends a
    heartbeat every 0.1 s while ``beating`` is set — or, while ``sending`` holds a message, that message
    (any message counts as a heartbeat)."""

    def __init__(self, url: str, stack: contextlib.ExitStack) -> None:
        import json

        from websockets.sync.client import connect

        self.ws = stack.enter_context(connect(url.replace("http://", "ws://") + "ws", open_timeout=10,
                                              close_timeout=1))
        self.hello = json.loads(self.ws.recv(timeout=10))
        self.beating = threading.Event()
        self.sending: dict[str, Any] | None = None
        self.closed = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()
        stack.callback(self.close)

    def _beat(self) -> None:
        import json

        from websockets.exceptions import ConnectionClosed

        while not self.closed.is_set():
            if self.beating.is_set():
                try:
                    self.ws.send(json.dumps(self.sending or {"type": "heartbeat"}))
                except ConnectionClosed:
                    return   # the session ended
            time.sleep(0.1)

    def send(self, message: dict[str, Any]) -> None:
        import json

        self.ws.send(json.dumps(message))

    def close(self) -> None:
        self.closed.set()
        self.thread.join(timeout=2)


def pilot_state(url: str) -> dict[str, Any]:
    """``GET /api/state`` of the pilot at ``url``."""
    import json
    import urllib.request

    with urllib.request.urlopen(url + "api/state", timeout=5) as response:
        value: dict[str, Any] = json.load(response)
        return value


def zenoh_node(endpoint: str) -> Any:
    """The test's own ROS 2 node (:class:`clusterspace.ros2.node.Node`) on the Zenoh router at
    ``endpoint``."""
    from clusterspace.ros2.node import Node
    from clusterspace.ros2.transport import Transport

    return Node("clusterspace_test", Transport(connect=(endpoint,), listen=("tcp/127.0.0.1:0",)))


def moving(watch: Watch, robots: range, t: float) -> bool:
    """Every robot in ``robots`` got a non-zero command since ``t`` (monotonic s)."""
    return all(any(np.any(np.abs(c) > 1e-6) for c in watch.since(i, t)) for i in robots)


def until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Wait for ``condition()`` (polled every 50 ms); fail the test after ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def require_rclpy() -> ModuleType:
    """rclpy, or skip the module without the dds extra; in CI (``CI`` set), a missing rclpy fails."""
    if os.environ.get("CI"):
        return importlib.import_module("rclpy")
    return pytest.importorskip("rclpy", reason="needs the dds extra: pip install -e '.[dds]'")


_domains = itertools.count()


def dds_environment() -> dict[str, str]:
    """A ROS domain of its own (unlikely to meet another test run's) with discovery on this host only."""
    domain = 1 + (os.getpid() * 17 + next(_domains)) % 200
    return {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def ellipse_point(distance: float, angle: float, center: tuple[float, float], nu: float,
                  xi: float) -> NDArray[np.float64]:
    """The point ``(2,)`` at ellipsoidal distance ``distance`` (eq. 27, axis scales ν, ξ) from ``center`` in
    the direction ``angle``."""
    return np.array([center[0] + distance * nu * math.cos(angle),
                     center[1] + distance * xi * math.sin(angle)])


CLUSTERS_DOC = Path(__file__).resolve().parents[1] / "docs" / "clusters.md"


@functools.cache
def tutorial() -> dict[str, Any]:
    """The namespace of the tutorial's python blocks, run in order (its registrations undone)."""
    namespace: dict[str, Any] = {"__name__": "clusters_tutorial"}
    before = set(user.registered())
    blocks = re.findall(r"^```python\n(.*?)^```", CLUSTERS_DOC.read_text(), flags=re.S | re.M)
    for k, block in enumerate(blocks):
        exec(compile(block, f"{CLUSTERS_DOC.name} python block {k + 1}", "exec"), namespace)
    for name in set(user.registered()) - before:
        user.unregister_cluster(name)
    return namespace


# -- the promise of every command (issue 16) ---------------------------------------------------------

class Hang(BaseException):
    """A command that did not finish within its deadline (a BaseException: nothing in it catches it)."""


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread if the block takes longer than ``seconds``."""
    def expire(signum: int, frame: object) -> None:
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


#: What a command may say on stderr with exit status 0: that it compiles the kernels (once).
_COMPILING = re.compile(r"^clusterspace: compiling the (\w+ )?kernels .*\n", re.M)


def invoke(argv: list[str], capsys: pytest.CaptureFixture[str],
           seconds: float = 60.0) -> tuple[int, str, str]:
    """``clusterspace argv`` in process: (exit status, stdout, stderr); a bad flag's SystemExit is its
    status. Fails the test on a hang; any exception that escapes is a traceback (the test fails)."""
    from clusterspace.cli import main

    capsys.readouterr()
    with deadline(seconds):
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return status, out, without_compile_notice(err)


def without_compile_notice(err: str) -> str:
    """``err`` without the line that says kernels compile (a cold cache's, said by any command)."""
    return _COMPILING.sub("", err)


#: A warning of `validate` or `run` about a valid mission (clusterspace.preflight), one line each.
_WARNING = re.compile(r"^clusterspace: warning: [^\n]+\n", re.M)


def assert_promise(status: int, err: str, place: str | None = None) -> None:
    """Exit 0 with nothing on stderr but the preflight's one-line warnings, or exit 1/2 with one line on
    stderr (after those warnings; naming ``place``)."""
    err = _WARNING.sub("", err)
    if status == 0:
        assert err == "", f"exit 0 with stderr: {err!r}"
        return
    assert status in (1, 2), f"exit {status}: {err!r}"
    assert err.endswith("\n"), f"not one line: {err!r}"
    assert err.count("\n") == 1, f"not one line: {err!r}"
    assert "Traceback" not in err
    if place is not None:
        assert place in err, f"the line does not name {place!r}: {err!r}"


#: trajectory.csv columns that may be NaN (what was lost or not known), never infinite.
_MAY_BE_NAN = re.compile(r"^(measured_|estimated_|target_|desired_|condition$)")


def assert_finite_outputs(folder: Path) -> None:
    """A run folder's metrics.json has no NaN or infinity (null stands for undefined) and its trajectory
    only finite numbers, but for measurements that were lost (NaN, never infinite)."""
    import csv
    import json

    def check(value: object, where: str) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                check(v, f"{where}.{k}")
        elif isinstance(value, list):
            for i, v in enumerate(value):
                check(v, f"{where}[{i}]")
        elif isinstance(value, float):
            assert math.isfinite(value), f"metrics.json {where} = {value}"

    check(json.loads((folder / "metrics.json").read_text(), parse_constant=float), "")
    path = folder / "trajectory.csv"
    if path.exists():
        with path.open(newline="") as fh:
            for row in csv.DictReader(fh):
                for name, text in row.items():
                    if name == "status":
                        continue
                    value = float(text)
                    assert not math.isinf(value), f"trajectory.csv {name} = {text} at t = {row['t']}"
                    assert math.isfinite(value) or _MAY_BE_NAN.match(name), f"trajectory.csv {name} = {text}"


# -- fuzzers: a fixed budget in CI, a longer one on request -------------------------------------------

#: Seconds of fuzzing asked for (``CLUSTERSPACE_FUZZ_SECONDS``); 0: the fixed CI budget.
FUZZ_SECONDS = float(os.environ.get("CLUSTERSPACE_FUZZ_SECONDS", "0") or 0)
#: The fuzz tests that share the budget (one share each).
FUZZERS = 8


def fuzz(body: Callable[..., None], strategies: Mapping[str, Any], examples: int, *args: object) -> None:
    """Run ``body(*args, **drawn)`` on values drawn from ``strategies`` (hypothesis): ``examples`` fixed,
    derandomised examples (CI); with ``CLUSTERSPACE_FUZZ_SECONDS``, rounds of ``examples`` random ones
    until its share of that time (one of :data:`FUZZERS`) is spent."""
    from hypothesis import HealthCheck, given, settings

    if not FUZZ_SECONDS:
        settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                 suppress_health_check=list(HealthCheck))(given(**strategies)(body))(*args)
        return
    end = time.monotonic() + FUZZ_SECONDS / FUZZERS
    while time.monotonic() < end:
        settings(max_examples=examples, deadline=None, derandomize=False,
                 suppress_health_check=list(HealthCheck))(given(**strategies)(body))(*args)


# -- plugins (clusterspace.clusters.plugins) ----------------------------------------------------------

@contextlib.contextmanager
def fresh_plugins(*folders: Path) -> Iterator[None]:
    """Forget, after the block, what its plugins did to this process: the clusters they registered and
    their modules (files imported as ``clusterspace_plugin_*``, and the modules under ``folders``), so that
    the next test imports them afresh and sees the registry as before."""
    registered = set(user.registered())
    modules = set(sys.modules)
    try:
        yield
    finally:
        for name in set(user.registered()) - registered:
            user.unregister_cluster(name)
        for name in set(sys.modules) - modules:
            file = getattr(sys.modules[name], "__file__", None) or ""
            if name.startswith("clusterspace_plugin_") or any(Path(file).is_relative_to(f) for f in folders):
                del sys.modules[name]


#: A plugin that registers a pair framed at its midpoint; ``{name}`` and ``{tag}`` (a word in a singularity's
#: name, which makes the expressions, and so the compiled module, new) are filled in.
PLUGIN = '''
import sympy as sp

from clusterspace.clusters import user

x1, y1, t1, x2, y2, t2 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2", real=True)
xc, yc, tc, f1, f2, d = variables = sp.symbols("xc yc thetac phi1 phi2 d", real=True)
heading = sp.atan2(x1 - x2, y1 - y2)
distance = sp.sqrt((x1 - x2)**2 + (y1 - y2)**2)
user.register_cluster(user.define_cluster(
    "{name}", robot, variables,
    [(x1 + x2) / 2, (y1 + y2) / 2, heading, t1 + heading, t2 + heading, distance],
    [xc + d / 2 * sp.sin(tc), yc + d / 2 * sp.cos(tc), f1 - tc,
     xc - d / 2 * sp.sin(tc), yc - d / 2 * sp.cos(tc), f2 - tc],
    units=["m", "m", "rad", "rad", "rad", "m"], shape_variables=["d"],
    robot_singularities={{"d = 0 (the robots coincide{tag})": distance}},
    cluster_singularities={{"d <= 0": d}}))
'''


def write_plugin(folder: Path, name: str = "plugin_pair", tag: str = "", file: str = "pair_plugin.py",
                 extra: str = "") -> Path:
    """:data:`PLUGIN` as ``folder/file`` (``extra``: code after it)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / file
    path.write_text(PLUGIN.format(name=name, tag=tag) + extra, encoding="utf-8")
    return path
