"""The result of a simulated (or replayed) run: arrays over time, and its metrics.

Shapes use T control ticks and n robots. Truth arrays come from the simulated world; ``measured_*`` are what
the controller received (NaN where a measurement was lost).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from clusterspace.channels import CHANNELS, dtype, empty_row, shape
from clusterspace.clusters import ClusterDefinition
from clusterspace.missions import Mission

__all__ = ["ENDINGS", "SimResult"]

#: How a run ends: it ran to its duration, it stopped on an error, or SIGINT/SIGTERM stopped it.
ENDINGS = ("completed", "failed", "interrupted")

Array = NDArray[np.float64]


class SimResult:
    """One run: its mission, the times of its control ticks, an array per recorded channel, and its metrics.

    The channels are those of :data:`clusterspace.channels.CHANNELS` (``result.robots``,
    ``result.desired``, ``result.commands``, ...), each ``(T, *shape)``. Use :attr:`metrics` for figures
    and :mod:`clusterspace.viz` for plots.

    Parameters
    ----------
    mission : Mission
        The mission that ran.
    definition : ClusterDefinition
        Its cluster definition.
    t : array_like
        The times ``(T,)`` of its control ticks (s).
    metrics : dict
        Its figures (the keys of ``metrics.json``).
    failure : str, optional
        Why it stopped early, if it did.
    origin : str, optional
        ``"simulated"`` (default), or ``"live"`` for a run on robots — a bridge's run.mcap replayed: there is
        no truth then, and ``robots``/``target`` hold the measured poses, so "tracking" figures are measured
        ones.
    ended : str, optional
        How it ended: one of :data:`ENDINGS` (default ``"completed"``).
    **channels : array_like
        Every recorded channel by name, ``(T, *shape)``: a channel left out is unknown throughout (NaN,
        False, ``ok``).

    Raises
    ------
    TypeError
        For a name that is not a channel.
    """

    def __init__(self, mission: Mission, definition: ClusterDefinition, t: ArrayLike, metrics: dict[str, Any],
                 failure: str | None = None, origin: str = "simulated", ended: str = "completed",
                 **channels: ArrayLike) -> None:
        unknown = sorted(set(channels) - {c.name for c in CHANNELS})
        if unknown:
            raise TypeError(f"SimResult: no channel {', '.join(map(repr, unknown))}; the channels are "
                            f"{', '.join(c.name for c in CHANNELS)}")
        self.mission, self.definition, self.metrics = mission, definition, metrics
        self.failure, self.origin, self.ended = failure, origin, ended
        self.t: Array = np.asarray(t, dtype=np.float64)
        n, k, T = definition.n_robots, len(mission.obstacles), len(self.t)
        self.channels: dict[str, NDArray[Any]] = {}
        for channel in CHANNELS:
            size = shape(channel, n, k)
            if channel.name in channels:
                values = np.asarray(channels[channel.name], dtype=dtype(channel)).reshape(T, *size)
            else:
                values = np.broadcast_to(empty_row(n, k)[channel.name], (T, *size))
            self.channels[channel.name] = values

    def __getattr__(self, name: str) -> NDArray[Any]:
        """The channel ``name``, ``(T, *shape)``."""
        channels = self.__dict__.get("channels", {})
        if name in channels:
            value: NDArray[Any] = channels[name]
            return value
        raise AttributeError(f"SimResult has no attribute or channel {name!r}")

    @property
    def n_robots(self) -> int:
        """n, the number of robots.
        """
        return self.definition.n_robots

    @property
    def poses(self) -> Array:
        """True poses reshaped ``(T, n, 3)``."""
        return self.robots.reshape(len(self.t), self.n_robots, 3)
