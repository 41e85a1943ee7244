"""How to reach the ROS 2 system (:class:`Transport`: the middleware, the ROS domain, the Zenoh session's
settings), shared by both middlewares (:mod:`clusterspace.ros2.node` for Zenoh, :mod:`clusterspace.ros2.dds`
for DDS) and read from bridge.yaml and the command line (:mod:`clusterspace.ros2.config`)."""

from __future__ import annotations

import dataclasses
import ipaddress
import json
import os
import re
from typing import TYPE_CHECKING, Literal

from clusterspace.ros2.wire import WireError

if TYPE_CHECKING:
    import zenoh

__all__ = ["ENDPOINT", "MIDDLEWARES", "ZENOH_MODES", "Middleware", "Transport", "check_endpoints",
           "default_domain_id", "load_zenoh_file"]

Middleware = Literal["zenoh", "dds"]
#: The middlewares ``--transport`` and bridge.yaml's ``transport`` accept; the first is the default.
MIDDLEWARES: tuple[Middleware, ...] = ("zenoh", "dds")
ZenohMode = Literal["peer", "client"]
#: The Zenoh session modes bridge.yaml's ``zenoh.mode`` accepts; the first is the default.
ZENOH_MODES: tuple[ZenohMode, ...] = ("peer", "client")


#: What a Zenoh endpoint is, in words.
ENDPOINT = "a Zenoh endpoint <protocol>/<address>, e.g. tcp/127.0.0.1:7447"


#: Zenoh's link protocols whose address is ``host:port``, and those whose address is a path.
HOST_PORT = ("tcp", "udp", "tls", "quic", "ws")
PATHS = ("unixsock-stream",)
#: A host name or an IPv4 address, or an IPv6 address in brackets; then the port.
_HOST_PORT = re.compile(r"(?:\[(?P<ipv6>[0-9A-Fa-f:.%a-z]+)\]"
                        r"|(?P<host>[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)):(?P<port>[0-9]{1,5})")


def endpoint_problem(endpoint: object) -> str | None:
    """None if ``endpoint`` is a Zenoh endpoint (``<protocol>/<address>[?metadata][#config]``: a
    ``host:port`` of a port in 0..65535 for tcp, udp, tls, quic and ws, a path for unixsock-stream), else
    what is wrong with it. Zenoh itself would take almost any string here and fail when the session opens."""
    if not isinstance(endpoint, str):
        return f"a string, got {type(endpoint).__name__}"
    protocol, slash, rest = endpoint.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    if not slash or protocol not in (*HOST_PORT, *PATHS):
        return f"a protocol of {', '.join((*HOST_PORT, *PATHS))} first"
    if protocol in PATHS:
        return None if address.strip() else "a path after the protocol"
    match = _HOST_PORT.fullmatch(address)
    if match is None:
        return "an address host:port (an IPv6 address in brackets)"
    if match["ipv6"] is not None:
        try:
            ipaddress.IPv6Address(match["ipv6"].split("%", 1)[0])
        except ValueError:
            return f"an IPv6 address, got {match['ipv6']!r}"
    if int(match["port"]) > 65535:
        return f"a port in 0..65535, got {match['port']}"
    return None


def check_endpoints(endpoints: tuple[str, ...] | list[str], key: str = "connect") -> None:
    """Raise :class:`WireError` unless every endpoint is a Zenoh endpoint (:func:`endpoint_problem`:
    ``tcp/127.0.0.1:7447``, ``udp/[::1]:7447``, ...) that Zenoh takes, naming the first bad one."""
    import zenoh

    for endpoint in endpoints:
        problem = endpoint_problem(endpoint)
        if problem is None:
            try:
                zenoh.Config().insert_json5(f"{key}/endpoints", json.dumps([endpoint]))
            except (zenoh.ZError, TypeError, ValueError) as exc:
                problem = str(exc)
        if problem is not None:
            raise WireError(f"expected {ENDPOINT}: {problem}; got {endpoint!r:.80}")


def load_zenoh_file(path: str) -> zenoh.Config:
    """The Zenoh configuration in the JSON5 file ``path``, or :class:`WireError` saying why not."""
    import zenoh

    try:
        return zenoh.Config.from_file(path)
    except (zenoh.ZError, OSError, ValueError) as exc:
        detail = " ".join(str(exc).split())[:200]
        raise WireError(f"{path}: not a Zenoh configuration (JSON5) Zenoh takes: {detail}") from None


@dataclasses.dataclass(frozen=True)
class Transport:
    """How to reach the ROS 2 system: the middleware, the ROS domain and the Zenoh session settings.

    ``middleware`` is ``zenoh`` (:class:`clusterspace.ros2.node.Node`) or ``dds`` (rclpy,
    :mod:`clusterspace.ros2.dds`: the Zenoh settings and ``humble`` do not apply). The Zenoh defaults are
    rmw_zenoh's session defaults (``DEFAULT_RMW_ZENOH_SESSION_CONFIG.json5``): a peer that connects to the
    router on ``tcp/localhost:7447``, listens on a free loopback port, and does no multicast scouting.
    ``config_file`` (a Zenoh JSON5 configuration, e.g. the one rmw_zenoh's
    ``ZENOH_SESSION_CONFIG_URI`` points to) replaces mode, connect and listen.
    """

    domain_id: int = 0                              # ROS_DOMAIN_ID
    middleware: Middleware = "zenoh"                # one of MIDDLEWARES
    humble: bool = False                            # Humble format: no type hashes, Humble messages
    mode: ZenohMode = "peer"
    connect: tuple[str, ...] = ("tcp/localhost:7447",)
    listen: tuple[str, ...] = ("tcp/localhost:0",)  # peers only
    config_file: str | None = None

    def __post_init__(self) -> None:
        if self.middleware not in MIDDLEWARES:
            raise ValueError(f"expected a middleware ({', '.join(MIDDLEWARES)}), got {self.middleware!r}")
        if self.config_file is None:
            check_endpoints(self.connect)
            check_endpoints(self.listen, "listen")
        elif self.middleware == "zenoh":
            load_zenoh_file(self.config_file)


def default_domain_id() -> int:
    """``ROS_DOMAIN_ID`` from the environment (0 when unset)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    try:
        return int(text) if text else 0
    except ValueError:
        raise WireError(f"ROS_DOMAIN_ID: expected an integer 0..232, got {text!r}") from None
