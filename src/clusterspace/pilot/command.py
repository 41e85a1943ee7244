"""The ``clusterspace pilot`` command: a simulated or real cluster, or a recorded run, in the browser.

``add_command(subparsers)`` adds ``pilot`` to the ``clusterspace`` command. The server is bound before
anything else starts, so the URL printed is the one that answers; a bridge configuration is checked
before the server starts. Ctrl-C and SIGTERM end the session: uvicorn closes the pages, the tick thread
stops (the bridge sends zero commands) and run.mcap is finished. User errors print one line and exit 2.
"""

from __future__ import annotations

import argparse
import ipaddress
import secrets
import socket
import threading
from pathlib import Path
from typing import Any

__all__ = ["LOOPBACK_HOSTS", "add_command", "is_loopback", "listen", "page_url", "served_names",
           "session_token"]

#: The names of a server on a loopback address (the ``Host`` its pages send).
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "[::1]")
#: The pilot's port by default: not the live view's (Foxglove's 8765), so that both can run.
DEFAULT_PORT = 8766


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def session_token(host: str, given: str | None) -> str | None:
    """The token of a session on ``host``: ``given``, else none on a loopback address, else a random one."""
    return given or (None if is_loopback(host) else secrets.token_urlsafe(18))


def served_names(host: str) -> tuple[str, ...]:
    """The ``Host`` names a server on ``host`` answers: on a loopback address, the loopback names (and
    ``host``); on any other, any name (its token guards it)."""
    if not is_loopback(host):
        return ("*",)
    shown = f"[{host}]" if ":" in host else host
    return tuple(dict.fromkeys((*LOOPBACK_HOSTS, shown)))


def listen(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (0: a free port); ValueError saying why not."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(64)
    except OSError as exc:
        sock.close()
        raise ValueError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    return sock


def page_url(host: str, port: int, token: str | None) -> str:
    """The page's URL (with the token, when there is one)."""
    shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
    shown = f"[{shown}]" if ":" in shown else shown
    return f"http://{shown}:{port}/" + (f"?token={token}" if token else "")


def _cmd_pilot(args: argparse.Namespace) -> int:
    import webbrowser

    import uvicorn

    from clusterspace.pilot.server import create_app
    from clusterspace.ros2.commands import stop_on_signals

    token = session_token(args.host, args.token)
    sock = listen(args.host, args.port)   # first: a busy port is said at once, not after a compile
    ended: list[BaseException | None] = []
    server: uvicorn.Server | None = None
    recorder = None

    def on_exit(error: BaseException | None) -> None:
        ended.append(error)
        if server is not None:
            server.should_exit = True

    try:
        cockpit, driver, recorder, out = _session(args)
        url = page_url(args.host, int(sock.getsockname()[1]), token)
        app = create_app(cockpit, hosts=served_names(args.host), token=token, driver=driver,
                         on_exit=on_exit)
        server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws="websockets-sansio",
                                               lifespan="on", timeout_graceful_shutdown=2))
        print(f"pilot: {url} (Ctrl-C ends the session)", flush=True)
        if not args.no_browser:
            threading.Timer(0.2, webbrowser.open, [url]).start()
        # uvicorn shuts down gracefully on SIGINT and SIGTERM and then raises the signal again to the
        # handler it found: this one, which lets the session end with status 0.
        with stop_on_signals():
            server.run(sockets=[sock])
    finally:
        sock.close()
        if recorder is not None:
            recorder.close()
    error = ended[0] if ended else None
    if error is not None:
        raise error
    if out is not None:
        print(f"wrote {out / 'run.mcap'}; `clusterspace replay {out / 'run.mcap'}` makes its figures")
    return 0


def _session(args: argparse.Namespace) -> tuple[Any, Any, Any, Path | None]:
    """The cockpit, the tick driver, the recorder and the output folder of the command line's session."""
    from clusterspace.console import compiling, controller_kernels, load_mission, load_plugins, output_folder
    from clusterspace.io.mcap import RunRecorder

    if args.replay is not None:
        from clusterspace.io.mcap import read_mcap
        from clusterspace.pilot.replay import Replay, read_inputs

        load_plugins(args)
        if args.bridge is not None or args.mission is not None:
            raise ValueError("--replay plays the mission recorded in the log: give no MISSION and no "
                             "--bridge")
        path = Path(args.replay)
        if not path.is_file():
            raise ValueError(f"{path}: no such run log")
        result, _ = read_mcap(path)
        replay = Replay(result, read_inputs(path))
        return replay, replay.run, None, None

    from clusterspace.pilot import drivers
    from clusterspace.pilot.reference import parse_mode, prepare
    from clusterspace.pilot.session import Pilot

    mission = load_mission(args, args.mission or "move")
    if args.seed is not None:
        mission = mission.replace(seed=args.seed)
    groups = parse_mode(args.mode) if args.mode is not None else None
    definition = mission.definition()
    if args.bridge is not None:   # its configuration (and, for DDS, rclpy) checked before any compile
        from clusterspace.ros2.commands import bridge_config, log_to_stderr
        from clusterspace.ros2.config import check_run

        config = bridge_config(args, mission, args.bridge or None)
        check_run(config, mission, args.duration)
    with compiling():
        prepare(definition)
    if args.bridge is not None:
        log_to_stderr(args.verbose)
        controller_kernels(mission)
        pilot = Pilot(mission, definition, source="bridge", groups=groups, stop_on_silence=True)

        def robots(publish: drivers.Publish, stop: threading.Event) -> None:
            drivers.run_robots(pilot, config, publish, stop, recorder=recorder, duration=args.duration)
        driver: Any = robots
    else:
        from clusterspace.sim.live import LiveSession

        with compiling():
            session = LiveSession(mission, definition=definition)
        pilot = Pilot(mission, definition, source="sim", groups=groups)

        def simulation(publish: drivers.Publish, stop: threading.Event) -> None:
            drivers.run_simulation(session, pilot, publish, stop, recorder=recorder, duration=args.duration)
        driver = simulation
    out = output_folder(args, Path("runs") / mission.name, "pilot")   # once the settings are checked
    out.mkdir(parents=True, exist_ok=True)
    text = Path(mission.source).read_text(encoding="utf-8") if Path(mission.source).is_file() else None
    recorder = RunRecorder(mission, definition, mcap_path=out / "run.mcap", mission_text=text)
    return pilot, driver, recorder, out


def add_command(subparsers: Any) -> None:
    """Add ``pilot`` to an ``add_subparsers()`` object (made with ``parser_class=OneLineParser``)."""
    from clusterspace.console import plugin_option
    from clusterspace.errors import flag_type
    from clusterspace.ros2.commands import PORT, transport_options

    pilot = subparsers.add_parser(
        "pilot", help="drive a cluster from a browser: simulated, real robots (--bridge) or a replay",
        description="Serve a page that drives the cluster as one object — its centroid, orientation and "
                    "shape — while the mission's controller moves the robots: in simulation (default), on "
                    "ROS 2 robots through the bridge (--bridge), or a recorded run with a timeline "
                    "(--replay). The mission clock starts when the first page connects, and the session "
                    "holds the cluster where it is measured until you take control (Enter, or a key of "
                    "what you own). Arrow keys move the centroid, Q/E turn it, +/- scale the shape, as "
                    "the mode allows; a gamepad and the pointer work too; ] [ zoom and 0 fits the view. "
                    "Space is the e-stop. Every piloted session writes run.mcap with the pilot's inputs. "
                    "See docs/pilot.md.")
    pilot.add_argument("mission", nargs="?", metavar="FILE_OR_NAME",
                       help="mission file or built-in mission name (default: move)")
    plugin_option(pilot, "the mission (or the --replay log's, whose own plugins are not imported) is read")
    pilot.add_argument("--host", default="127.0.0.1",
                       help="address to serve on (default 127.0.0.1; any other needs the token printed in "
                            "the URL)")
    pilot.add_argument("--port", type=flag_type(PORT), default=DEFAULT_PORT,
                       help=f"port to serve on (default {DEFAULT_PORT}, beside the live view's 8765; 0: a "
                            "free one)")
    pilot.add_argument("--no-browser", action="store_true", help="do not open a browser; just print the URL")
    pilot.add_argument("--token", help="the token the API and the websocket require (default: none on "
                                       "127.0.0.1, a random one on any other address)")
    pilot.add_argument("--mode", metavar="MODE",
                       help="what the pilot owns at the start: mission, or centroid, orientation, shape "
                            "joined by + (default: centroid on a move, orientation+shape otherwise)")
    pilot.add_argument("--seed", type=int, help="random seed of the simulation (default: the mission's)")
    pilot.add_argument("--out", metavar="DIR",
                       help="where run.mcap is written (default: a new runs/<mission>/<date-time>-pilot/, "
                            "linked from runs/<mission>/latest)")
    pilot.add_argument("--replay", metavar="RUN.mcap", help="play a recorded run with a timeline instead")
    pilot.add_argument("--bridge", nargs="?", const="", metavar="BRIDGE_YAML",
                       help="drive ROS 2 robots through the bridge, with this topic mapping and safety "
                            "settings (without a file: the default topics; see docs/ros2.md)")
    transport_options(pilot)
    pilot.set_defaults(func=_cmd_pilot)
