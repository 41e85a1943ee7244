"""The ``bridge``, ``fleet`` and ``router`` commands: argument parsing, signals and exit codes.

``add_commands(subparsers)`` adds ``bridge``, ``fleet`` and ``router`` to the ``clusterspace`` command
(also ``python -m clusterspace bridge ...``).
User errors print one line on stderr and exit with status 2; flags are checked by specs
(:mod:`clusterspace.parameters`), ``--duration`` by the mission field it mirrors and ``--connect`` by the same
check as ``zenoh.connect`` in bridge.yaml. SIGINT (Ctrl-C) and SIGTERM stop the loop cleanly: the bridge sends
zero commands, every session is closed, the ``--log`` and ``--mcap`` files are complete, and the exit status
is 0 (the bridge and the fleet are services: being stopped is how they end).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from clusterspace.console import (
    controller_kernels,
    duration_spec,
    handled,
    load_mission,
    plugin_option,
    seed_spec,
)
from clusterspace.errors import EXIT_USAGE, flag_type
from clusterspace.parameters import Spec

__all__ = ["PORT", "SPEED", "add_commands", "bridge_config", "log_to_stderr", "stop_on_signals",
           "transport_options"]

#: A TCP port (0: any free one).
PORT = Spec("integer", "a TCP port", sign="non-negative", high=65535, why="TCP ports are 16-bit")
#: Times real time, for ``run --live``.
SPEED = Spec("number", "times real time", sign="positive", low=1e-3, high=1000.0,
             why="faster than 1000 times real time is no live view")
_DOMAIN = Spec("integer", "a ROS domain id", sign="non-negative", high=232,
               why="ROS 2 domain ids are 0 to 232")
_TIMEOUT = Spec("number", "a timeout", "s", "positive", low=1e-3, high=3600.0, why="an hour")


def _endpoint(text: str) -> str:
    """``--connect``: an endpoint Zenoh accepts (the check of bridge.yaml's ``zenoh.connect``)."""
    from clusterspace.ros2.transport import check_endpoints
    from clusterspace.ros2.wire import WireError

    try:
        check_endpoints([text])
    except WireError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text

@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while inside the block (the previous handlers come back after)."""
    stop = threading.Event()
    with handled(lambda signum, frame: stop.set()):
        yield stop


def bridge_config(args: argparse.Namespace, mission: Any, path: str | None) -> Any:
    """The bridge configuration of ``path`` (defaults without one), with --transport, --connect, --domain
    and --humble applied; for DDS, rclpy is loaded (or its one-line error raised) before anything else."""
    import dataclasses

    from clusterspace.ros2.config import default_bridge_config, load_bridge_config

    config = load_bridge_config(path, mission) if path else default_bridge_config(mission)
    changes: dict[str, Any] = {} if args.transport is None else {"middleware": args.transport}
    if changes.get("middleware", config.transport.middleware) == "dds":
        for given, option in ((args.connect, "--connect"), (args.humble, "--humble")):
            if given:
                raise ValueError(f"{option} applies to --transport zenoh only (this run uses dds)")
        changes["humble"] = False  # a zenoh bridge.yaml run over dds
    if args.connect:
        if config.transport.config_file is not None:   # the file says where to connect: never drop it
            raise ValueError(f"--connect: {path} names zenoh.config_file ({config.transport.config_file}), "
                             "which says where to connect; give the endpoint there, or leave config_file out")
        changes.update(connect=tuple(args.connect))
    if args.domain is not None:
        changes["domain_id"] = args.domain
    if args.humble:
        changes["humble"] = True
    config = dataclasses.replace(config, transport=dataclasses.replace(config.transport, **changes))
    if config.transport.middleware == "dds":
        from clusterspace.ros2.dds import rclpy_module

        rclpy_module()   # a missing or unloadable rclpy is said now, not after a first compile's minute
    return config


def log_to_stderr(verbose: bool) -> None:
    """The bridge's log on stderr: warnings, and with ``verbose`` the informational lines too."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, stream=sys.stderr,
                        format="%(name)s: %(levelname)s: %(message)s")


def _cmd_bridge(args: argparse.Namespace) -> int:
    from clusterspace.ros2.bridge import run_bridge

    mission = load_mission(args, args.mission)
    config = bridge_config(args, mission, args.robots)
    log_to_stderr(args.verbose)
    from clusterspace.errors import OutputError
    from clusterspace.io.mcap import LiveView, RunRecorder

    if args.log and args.mcap and Path(args.log).resolve() == Path(args.mcap).resolve():
        raise OutputError(f"--log and --mcap name the same file ({args.log}): one would overwrite the other")
    for option, given in (("--log", args.log), ("--mcap", args.mcap)):
        if given and Path(given).exists() and not args.force:
            raise OutputError(f"{given}: already exists (an earlier run's {option} file?); pass --force to "
                              f"replace it, or give another {option}")
    controller_kernels(mission)   # before the live view and the node: a first compile takes a while
    view = LiveView(port=args.port) if args.live else None
    if view is not None:
        print(f"live view: connect Foxglove to ws://127.0.0.1:{view.port}", flush=True)
    mcap = Path(args.mcap) if args.mcap else None
    recorder = (RunRecorder(mission, mission.definition(), mcap_path=mcap, live=view, origin="live")
                if mcap is not None or view is not None else None)
    state, reason = "failed", "the bridge stopped on an error"
    try:
        with stop_on_signals() as stop:
            run_bridge(mission, config, duration=args.duration, log_path=args.log, stop=stop,
                       recorder=recorder)
            state, reason = ("interrupted", "stopped by a signal") if stop.is_set() else ("completed", "")
    finally:
        if recorder is not None:
            recorder.close(state, reason)
        if view is not None:
            view.stop()
    return 0


def _cmd_fleet(args: argparse.Namespace) -> int:
    from clusterspace.ros2.fleet import parse_selection, run_fleet

    mission = load_mission(args, args.mission)
    config = bridge_config(args, mission, args.config)
    selection = parse_selection(args.robots, mission)
    log_to_stderr(args.verbose)
    with stop_on_signals() as stop:
        run_fleet(mission, config, selection, duration=args.duration, seed=args.seed,
                  cmd_timeout=args.cmd_timeout, stop=stop)
    return 0


def transport_options(p: argparse.ArgumentParser) -> None:
    """The flags every live command shares (``bridge``, ``fleet``, ``pilot --bridge``): the middleware and how
    to reach it, the duration, the log level."""
    from clusterspace.ros2.transport import MIDDLEWARES

    p.add_argument("--transport", choices=MIDDLEWARES,
                   help="the ROS 2 middleware: zenoh (rmw_zenoh's protocol) or dds (real rclpy on Fast DDS; "
                        "needs the dds extra: pip install 'clusterspace[dds]'); default: the configuration's "
                        "transport, else zenoh")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", type=_endpoint,
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; overrides "
                        "zenoh.connect of the configuration; refused with a zenoh.config_file)")
    p.add_argument("--domain", type=flag_type(_DOMAIN), metavar="ID", help="ROS domain id (default: the "
                                                                           "configuration's, "
                   "else ROS_DOMAIN_ID, else 0)")
    p.add_argument("--humble", action="store_true",
                   help="use rmw_zenoh's Humble wire format (no type hashes; zenoh only)")
    p.add_argument("--duration", type=flag_type(duration_spec), metavar="S",
                   help="stop after S seconds (default: the mission's duration)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")


def add_commands(subparsers: Any) -> None:
    """Add ``bridge`` and ``fleet`` to an ``add_subparsers()`` object (made with
    ``parser_class=OneLineParser`` for one-line usage errors)."""
    bridge = subparsers.add_parser(
        "bridge", help="run a mission's controller live against ROS 2 robots (Zenoh or DDS)",
        description="Run the mission's cluster-space controller at its control rate against robots on "
                    "ROS 2, over Zenoh (rmw_zenoh's wire format, the default) or DDS (--transport dds, "
                    "real rclpy): subscribe to their poses and the "
                    "target's, publish geometry_msgs/Twist commands and the cluster state. The robots "
                    "start where they stand: a move's path starts from the cluster first measured, a "
                    "target mission goes to the target. A watchdog "
                    "stops every robot on a stale pose, a late tick or the e-stop topic; Ctrl-C and "
                    "SIGTERM send zero commands before exiting. See docs/ros2.md.")
    bridge.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    plugin_option(bridge)
    bridge.add_argument("--robots", metavar="BRIDGE_YAML",
                        help="topic mapping and safety settings (default: /robot<i>/odom, /robot<i>/cmd_vel, "
                             "/target/odom; over zenoh, a router at tcp/localhost:7447)")
    bridge.add_argument("--log", metavar="FILE", help="write one CSV row per control tick")
    bridge.add_argument("--mcap", metavar="FILE", help="log every tick to an MCAP file (opens in Foxglove)")
    bridge.add_argument("--live", action="store_true",
                        help="serve the run live on a Foxglove WebSocket (ws://127.0.0.1:PORT)")
    bridge.add_argument("--port", type=flag_type(PORT), default=8765,
                        help="port of the live view (default 8765; 0: any free port)")
    bridge.add_argument("--force", action="store_true", help="replace the --log and --mcap files of an "
                                                             "earlier "
                        "run")
    transport_options(bridge)
    bridge.set_defaults(func=_cmd_bridge)

    fleet = subparsers.add_parser(
        "fleet", help="simulate a mission's robots and target as ROS 2 nodes",
        description="Simulate the mission's robots (subscribing to Twist commands) and its target and "
                    "obstacles, publishing their poses at the tracker rate with the mission's tracker "
                    "noise and latency, over the same protocol as the bridge. See docs/ros2.md.")
    fleet.add_argument("mission", metavar="FILE_OR_NAME", help="mission file or built-in mission name")
    plugin_option(fleet)
    fleet.add_argument("--robots", default="all", metavar="LIST",
                       help="bodies to simulate: all (default), or e.g. 1,2,target or 3 or obstacles")
    fleet.add_argument("--config", metavar="BRIDGE_YAML", help="the bridge's topic mapping (default topics "
                       "without)")
    fleet.add_argument("--seed", type=flag_type(seed_spec), help="noise seed (default: the mission's)")
    fleet.add_argument("--cmd-timeout", type=flag_type(_TIMEOUT), default=0.5, metavar="S",
                       help="a robot stops when its last command is older (default 0.5 s)")
    transport_options(fleet)
    fleet.set_defaults(func=_cmd_fleet)

    router = subparsers.add_parser(
        "router", help="run a Zenoh router for rmw_zenoh systems (no ROS 2 installation needed)",
        description="A Zenoh router (what `ros2 run rmw_zenoh_cpp rmw_zenohd` starts), without multicast "
                    "scouting, until Ctrl-C or SIGTERM.")
    router.add_argument("--listen", action="append", metavar="ENDPOINT", type=_endpoint,
                        help="endpoint to listen on (repeatable; default tcp/[::]:7447, rmw_zenohd's)")
    router.set_defaults(func=_cmd_router)



def _cmd_router(args: argparse.Namespace) -> int:
    """``clusterspace router``: a Zenoh router (what ``ros2 run rmw_zenoh_cpp rmw_zenohd`` starts), for
    machines without ROS 2. Runs until SIGINT or SIGTERM."""
    import zenoh

    listen = args.listen or ["tcp/[::]:7447"]
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("scouting/multicast/enabled", "false")
    with stop_on_signals() as stop:
        try:
            session = zenoh.open(config)
        except zenoh.ZError as exc:
            print(f"clusterspace: error: cannot start the router: {exc}", file=sys.stderr)
            return EXIT_USAGE
        try:
            print(f"router {session.zid()} listening on {', '.join(listen)}", flush=True)
            stop.wait()
        finally:
            session.close()  # type: ignore[no-untyped-call]
    return 0
