"""How to reach the ROS 2 system (:class:`Transport`: the middleware, the ROS domain, the Zenoh session's
settings), shared by both middlewares (:mod:`clusterspace.ros2.node` for Zenoh, :mod:`clusterspace.ros2.dds`
for DDS) and read from bridge.yaml and the command line (:mod:`clusterspace.ros2.config`)."""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Literal

from clusterspace.ros2.wire import WireError

__all__ = ["ENDPOINT", "MIDDLEWARES", "ZENOH_MODES", "Middleware", "Transport", "check_endpoints",
           "default_domain_id"]

Middleware = Literal["zenoh", "dds"]
#: The middlewares ``--transport`` and bridge.yaml's ``transport`` accept; the first is the default.
MIDDLEWARES: tuple[Middleware, ...] = ("zenoh", "dds")
ZenohMode = Literal["peer", "client"]
#: The Zenoh session modes bridge.yaml's ``zenoh.mode`` accepts; the first is the default.
ZENOH_MODES: tuple[ZenohMode, ...] = ("peer", "client")


#: What a Zenoh endpoint is, in words.
ENDPOINT = "a Zenoh endpoint <protocol>/<address>, e.g. tcp/127.0.0.1:7447"


def check_endpoints(endpoints: tuple[str, ...] | list[str], key: str = "connect") -> None:
    """Raise :class:`WireError` unless every endpoint is one Zenoh accepts (``tcp/127.0.0.1:7447``,
    ``udp/[::1]:7447``, ...), naming the first bad one."""
    import zenoh

    for endpoint in endpoints:
        try:
            zenoh.Config().insert_json5(f"{key}/endpoints", json.dumps([endpoint]))
        except (zenoh.ZError, TypeError, ValueError):
            raise WireError(f"expected {ENDPOINT}, got {endpoint!r:.80}") from None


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


def default_domain_id() -> int:
    """``ROS_DOMAIN_ID`` from the environment (0 when unset)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    try:
        return int(text) if text else 0
    except ValueError:
        raise WireError(f"ROS_DOMAIN_ID: expected an integer 0..232, got {text!r}") from None
