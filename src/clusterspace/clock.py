"""The clock of every real-time loop: the ROS 2 bridge and fleet, the pilot's simulation and robots, and
``clusterspace run --live`` all tick on :func:`ticks`.

Ticks come every ``period`` s of mission time, at ``speed`` times real time (``period / speed`` s apart on
the monotonic clock, from the first); each is yielded at its deadline, as a :class:`Tick`.

**A stalled loop skips, never bursts, and says so.** When the loop is still busy at a tick's deadline (the
machine was busy, a tick took longer than a period), the clock yields the newest tick that is due at once
and skips the older ones: a robot team gets one command for now, not a burst of commands for the past.
:attr:`Tick.skipped` counts the ticks skipped just before a tick, and each stall is logged (WARNING on the
``clusterspace.clock`` logger: once, then at most every 10 s with the count since, :class:`Throttle`).

**Mission time and wall time.** A tick's ``t`` is its place on the schedule, ``k · period``: the mission
time that the wall clock says it is, skipped ticks included. The bridge and the fleet run on it: their
robots, target and obstacles are real, or stand in for real ones, and do not wait for a stalled loop. A
simulation stepped live (``run --live``, the pilot's) steps once per tick instead: its mission time is the
ticks it has run, which after a stall is behind ``t`` by the ticks skipped (the simulated world waited).
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Iterator
from typing import NamedTuple

__all__ = ["Throttle", "Tick", "ticks"]

log = logging.getLogger("clusterspace.clock")


class Throttle:
    """Warnings that say a thing once, then at most every ``interval`` s how often it happened since: a
    bad publisher at 50 Hz gives one line, then one line every 10 s, not 50 lines a second."""

    def __init__(self, logger: logging.Logger, interval: float = 10.0) -> None:
        self.logger, self.interval = logger, interval
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._since: collections.Counter[str] = collections.Counter()

    def warn(self, key: str, message: str) -> None:
        """Log ``message`` if ``key`` is new or was last logged ``interval`` s ago (with the count since)."""
        now = time.monotonic()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self.interval:
                self._since[key] += 1
                return
            skipped = self._since.pop(key, 0)
            self._last[key] = now
        if skipped and last is not None:
            message += f" ({skipped} more like it in the last {now - last:.0f} s)"
        self.logger.warning("%s", message)


class Tick(NamedTuple):
    """One tick of a real-time loop."""

    t: float          # s of mission time: k · period, its place on the schedule
    deadline: float   # s, time.monotonic() when it was due
    skipped: int      # ticks skipped just before it, because the loop stalled (0: none)


def ticks(period: float, stop: threading.Event | None = None, *, duration: float | None = None,
          speed: float = 1.0) -> Iterator[Tick]:
    """The ticks of a live loop, every ``period`` s of mission time at ``speed`` times real time, for
    ``duration`` s of mission time (None: until ``stop`` is set; the loop may also stop by itself), each
    yielded at its deadline. Ticks whose deadline passed while the loop was busy are skipped (see the
    module doc)."""
    stop = stop or threading.Event()
    wall = period / speed
    throttle = Throttle(log)
    start = time.monotonic()
    k = skipped = 0
    while (duration is None or k * period <= duration + 1e-9) and not stop.is_set():
        deadline = start + k * wall
        if stop.wait(max(0.0, deadline - time.monotonic())):
            return
        yield Tick(k * period, deadline, skipped)
        due = math.floor((time.monotonic() - start) / wall)   # the newest tick whose deadline has passed
        skipped = max(0, due - k - 1)
        if skipped:
            throttle.warn("stall", f"the live loop stalled: skipped {skipped} ticks "
                          f"({skipped * period:.2f} s of mission time) after t = {k * period:.2f} s")
        k = max(k + 1, due)
