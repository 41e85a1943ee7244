"""The recorded channels of a run: one table that every record of a tick is made from.

A *channel* is one signal recorded at every control tick: the robots' true poses, the desired cluster
state, the commands, the controller's status, ... :data:`CHANNELS` names each with its shape (in terms of
the n robots and k obstacles), its kind, unit and meaning, where the simulation loop takes it from, and
how ``trajectory.csv`` names its columns. From this one table:

- the simulation loop's record (:class:`clusterspace.sim.loop.Record`: an array per channel, filled by one
  kernel for every channel a :class:`~clusterspace.control.step.Tick` field holds);
- :class:`clusterspace.result.SimResult` (``result.robots``, ``result.desired``, ...: an attribute per
  channel);
- a *row*: one tick as ``{channel name: array}`` (with ``t``), which ``clusterspace run --live``, the pilot
  and the bridge hand to :meth:`clusterspace.io.mcap.RunRecorder.log_tick`;
- ``run.mcap``'s ``/clusterspace/tick`` messages and their JSON schema, and reading them back;
- ``trajectory.csv``'s columns, and the bridge's ``--log`` CSV (the same row, its truth the measurements).

**Adding a channel** is one row here and the code that fills it: a field of the same name (or the
``source`` named) in :class:`~clusterspace.control.step.Tick`, written by a stage of the controller; the
record, the result, the logs and the files follow (docs/architecture.md shows an example).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from clusterspace.status import STATUS_NAMES

if TYPE_CHECKING:
    from clusterspace.clusters import ClusterDefinition

__all__ = ["CHANNELS", "Channel", "Kind", "Source", "by_name", "columns", "csv_cells", "dtype", "empty_row",
           "record_bytes", "shape", "width"]

#: What a channel holds: real numbers (NaN where unknown), flags, or a controller status (its code in
#: arrays, its name in files).
Kind = Literal["float", "bool", "status"]
#: Where the simulation loop takes a channel from: a body the world moves (the truth, or what the tracker
#: measured of it), the cluster state of the truth (formed after the run), or a field of the controller's
#: :class:`~clusterspace.control.step.Tick`.
Source = Literal["truth", "measured", "derived", "tick"]


@dataclasses.dataclass(frozen=True)
class Channel:
    """One recorded signal. ``shape`` is a tick's, with ``"n"`` the robots, ``"k"`` the obstacles and
    ``"3n"`` three per robot; ``columns`` names its columns in ``trajectory.csv`` (with ``per``: one set
    per robot, per cluster variable, or none for a fixed set) — empty: not in ``trajectory.csv``."""

    name: str
    shape: tuple[str | int, ...]
    kind: Kind
    unit: str
    meaning: str
    source: Source = "tick"
    field: str = ""                  # the Tick field it comes from (default: its name) ...
    bodies: str = ""                 # ... or the bodies ("robots", "target", "obstacles") of a world source
    columns: tuple[str, ...] = ()    # trajectory.csv: the column names ({i}: the robot's number)
    per: Literal["robot", "variable", ""] = ""
    csv: bool = True                 # in trajectory.csv
    unknown: float = math.nan        # a float channel's value where it is not known (a log without it)


CHANNELS: tuple[Channel, ...] = (
    Channel("status", (), "status", "", "the controller's status (clusterspace.status)",
            columns=("status",)),
    Channel("robots", ("3n",), "float", "m, m, rad", "the robots' true poses (x, y, θ) per robot; on real "
            "robots the measured ones", "truth", bodies="robots", columns=("x{i}", "y{i}", "theta{i}"),
            per="robot"),
    Channel("measured_robots", ("3n",), "float", "m, m, rad", "the poses the tracker reported (NaN where "
            "lost)", "measured", bodies="robots",
            columns=("measured_x{i}", "measured_y{i}", "measured_theta{i}"), per="robot"),
    Channel("commands", ("n", 3), "float", "m/s, m/s, rad/s", "the body commands (v_forward, v_lateral, ω) "
            "sent to each robot", field="body", columns=("cmd_v{i}", "cmd_vlateral{i}", "cmd_omega{i}"),
            per="robot"),
    Channel("target", (2,), "float", "m", "the target's true position (NaN without a target)", "truth",
            bodies="target", columns=("target_x", "target_y")),
    Channel("measured_target", (2,), "float", "m", "the target position the tracker reported (NaN where "
            "lost, or without a target)", "measured", bodies="target",
            columns=("measured_target_x", "measured_target_y")),
    Channel("target_estimate", (4,), "float", "m, m, m/s, m/s", "the filtered target (x, y, vx, vy) now, "
            "latency compensated", columns=("estimated_target_x", "estimated_target_y",
                                            "estimated_target_vx", "estimated_target_vy")),
    Channel("cluster", ("3n",), "float", "m or rad", "the true cluster state (forward kinematics of the "
            "true poses; on real robots the controller's estimate)", "derived", columns=("{v}",),
            per="variable"),
    Channel("desired", ("3n",), "float", "m or rad", "the desired cluster state",
            columns=("desired_{v}",), per="variable"),
    Channel("desired_velocity", ("3n",), "float", "m/s or rad/s", "the desired cluster velocity "
            "(feed-forward)", csv=False),
    Channel("condition", (), "float", "", "κ_F of the Jacobian at the estimated configuration",
            columns=("condition",)),
    Channel("safety_change", (), "float", "m/s", "how much the safety filter changed the commands (0: not "
            "at all; clusterspace.safety.command_change)", columns=("safety_change",), unknown=0.0),
    Channel("obstacles", ("k", 2), "float", "m", "the obstacles' true positions", "truth",
            bodies="obstacles", csv=False),
    Channel("measured_obstacles", ("k", 2), "float", "m", "the obstacle positions the tracker reported "
            "(NaN where lost)", "measured", bodies="obstacles", csv=False),
    Channel("stalled", ("n",), "bool", "", "robots held in a local minimum of the avoidance field",
            csv=False),
    Channel("reshaped", (), "bool", "", "the formation turned or scaled to pass a body "
            "(clusterspace.reshape)",
            csv=False),
)

_BY_NAME = {channel.name: channel for channel in CHANNELS}


def by_name(name: str) -> Channel:
    """The channel called ``name``; ``KeyError`` naming the channels for another."""
    if name not in _BY_NAME:
        raise KeyError(f"no recorded channel {name!r}; the channels are {', '.join(_BY_NAME)}")
    return _BY_NAME[name]


def shape(channel: Channel, n: int, k: int) -> tuple[int, ...]:
    """A tick's shape of ``channel`` for ``n`` robots and ``k`` obstacles."""
    sizes = {"n": n, "k": k, "3n": 3 * n}
    return tuple(sizes[d] if isinstance(d, str) else d for d in channel.shape)


def width(channel: Channel, n: int, k: int) -> int:
    """How many numbers a tick of ``channel`` holds."""
    return math.prod(shape(channel, n, k))


def dtype(channel: Channel) -> type[np.generic]:
    """The numpy type of ``channel``'s arrays."""
    return {"float": np.float64, "bool": np.bool_, "status": np.int8}[channel.kind]


def record_bytes(n: int, k: int, ticks: int) -> int:
    """Bytes of memory a recorded run of ``ticks`` ticks of ``n`` robots and ``k`` obstacles holds."""
    return ticks * sum(width(c, n, k) * np.dtype(dtype(c)).itemsize for c in CHANNELS)


def empty_row(n: int, k: int) -> dict[str, NDArray[Any]]:
    """A tick of every channel, unknown: ``unknown`` (NaN but where the table says), False and ``ok``."""
    return {c.name: np.full(shape(c, n, k), c.unknown if c.kind == "float" else 0, dtype=dtype(c))
            for c in CHANNELS}


def columns(definition: ClusterDefinition) -> list[str]:
    """The columns of ``trajectory.csv`` for a cluster of ``definition``: ``t``, then those of each channel
    with ``columns``, in the table's order."""
    names = ["t"]
    for channel in CHANNELS:
        if not channel.csv:
            continue
        if channel.per == "robot":
            names += [c.format(i=i) for i in range(1, definition.n_robots + 1) for c in channel.columns]
        elif channel.per == "variable":
            names += [c.format(v=v) for c in channel.columns for v in definition.variables]
        else:
            names += list(channel.columns)
    return names


def csv_cells(row: Mapping[str, Any]) -> list[str]:
    """A tick's cells of ``trajectory.csv`` from its ``row`` (``t`` and the channels), in the order of
    :func:`columns`: the status by name, numbers with 6 significant digits (``nan`` where unknown)."""
    cells = [f"{float(row['t']):.4f}"]
    for channel in CHANNELS:
        if not channel.csv:
            continue
        values = np.asarray(row[channel.name])
        if channel.kind == "status":
            cells.append(STATUS_NAMES[int(values)])
        else:
            cells += [f"{v:.6g}" for v in values.ravel().astype(np.float64)]
    return cells
