"""``clusterspace pilot --replay run.mcap``: a recorded run on the pilot's page, with a timeline.

:class:`Replay` reads the run with :func:`clusterspace.io.mcap.read_mcap` (and the pilot's inputs, when
the run was piloted, from :data:`~clusterspace.pilot.drivers.INPUT_TOPIC`) and takes the place of the
live :class:`~clusterspace.pilot.session.Pilot` behind the web server: :meth:`Replay.run` publishes the
tick at the play position at the run's tick rate, and the pages' ``replay`` messages play, pause, change
the rate and seek (scrub). Nothing can be driven, so every other message but ``heartbeat`` is refused
with a reason.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from clusterspace.pilot.drivers import INPUT_TOPIC, Publish
from clusterspace.pilot.reference import group_mask, parse_mode
from clusterspace.pilot.session import MessageError, Pages, check_keys, page_message, tick_state, world_info
from clusterspace.result import SimResult
from clusterspace.status import Safety

__all__ = ["Replay", "read_inputs"]

#: Play rates a page may choose.
RATES = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
_ACTIONS = ("play", "pause", "seek", "rate")


def read_inputs(path: Path) -> list[dict[str, Any]]:
    """The pilot's inputs recorded in ``path`` (``[]`` for a run that was not piloted)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=[INPUT_TOPIC])]


class Replay(Pages):
    """A recorded run (``result``) and the pilot's inputs during it, played back."""

    def __init__(self, result: SimResult, inputs: list[dict[str, Any]]) -> None:
        if not len(result.t):
            raise ValueError("the run has no ticks to replay")
        super().__init__()
        self.result, self.inputs = result, inputs
        self._input_t = np.array([i["t"] for i in inputs], dtype=float)
        self.index, self.playing, self.rate = 0, True, 1.0
        self.world = world_info(result.mission, result.definition)
        self.dt = float(result.t[1] - result.t[0]) if len(result.t) > 1 else result.mission.tracker.period

    # -- what the server calls (as for a Pilot) ---------------------------------------------------------
    def hello(self, client: int) -> dict[str, Any]:
        r = self.result
        return {**self.world, "type": "hello", "client": client, "pilot": False,
                "source": "replay", "mode": "replay", "speed": 0.0, "messages": ["heartbeat", "replay"],
                "replay": {"start": float(r.t[0]), "end": float(r.t[-1]), "ticks": len(r.t),
                           "rates": list(RATES), "piloted": bool(self.inputs)}}

    def set_estop(self, on: bool) -> None:
        raise MessageError("replay", "a replay has no robots to stop")

    def _handle(self, client: int, message: object) -> dict[str, Any] | None:
        message = page_message(message)
        kind = message.get("type")
        if kind == "heartbeat":
            return None
        if kind != "replay":
            raise MessageError("replay", f"{kind!r}: this is a replay; only heartbeat and replay messages "
                               "are taken")
        check_keys(message, ("action", "t", "rate"))
        action = message.get("action")
        if action not in _ACTIONS:
            raise MessageError("range", f"replay: action must be one of {', '.join(_ACTIONS)}, "
                               f"got {action!r}")
        with self.lock:
            if action == "play":
                if self.index >= len(self.result.t) - 1:
                    self.index = 0   # play again from the start
                self.playing = True
            elif action == "pause":
                self.playing = False
            elif action == "seek":
                t = message.get("t")
                if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
                    raise MessageError("type", f"replay: t must be a finite number, got {t!r}")
                self.index = int(np.clip(np.searchsorted(self.result.t, t - 1e-9), 0, len(self.result.t) - 1))
            else:
                rate = message.get("rate")
                if rate not in RATES:
                    raise MessageError("range", f"replay: rate must be one of {list(RATES)}, got {rate!r}")
                self.rate = float(rate)
        return None

    # -- playing ------------------------------------------------------------------------------------
    def state(self, i: int) -> dict[str, Any]:
        """The pages' state of tick ``i``."""
        r = self.result
        tick = {"t": r.t[i], "cluster": r.cluster[i], "desired": r.desired[i], "robots": r.robots[i],
                "target": r.target[i], "obstacles": r.obstacles[i], "commands": r.commands[i],
                "status": r.status[i], "condition": r.condition[i]}
        inputs = None
        if self.inputs:
            j = int(np.searchsorted(self._input_t, r.t[i] + 1e-9)) - 1
            inputs = self.inputs[j] if j >= 0 else None
        safety, owned = Safety.ok, []
        if inputs is not None:
            safety = (Safety.estop if inputs.get("estop")
                      else Safety.ok if inputs.get("heartbeat", True) else Safety.heartbeat)
            mask = group_mask(r.definition, parse_mode(inputs["mode"]))
            owned = [v for v, o in zip(r.definition.variables, mask, strict=True) if o]
        return {"type": "state", **tick_state(r.definition, tick), "source": "replay",
                "mode": inputs["mode"] if inputs else "replay", "owned": owned, "safety": safety.name,
                "estop": bool(inputs and inputs.get("estop")), "inputs": inputs,
                "condition_threshold": r.mission.control.condition_threshold,
                "condition_limit": None, "limit": inputs.get("limit", "") if inputs else "",
                "replay": {"index": i, "ticks": len(r.t), "playing": self.playing, "rate": self.rate,
                           "start": float(r.t[0]), "end": float(r.t[-1])},
                "clients": len(self.clients), "rejected": dict(self.rejected)}

    def run(self, publish: Publish, stop: threading.Event) -> None:
        """Publish the tick at the play position every tick period until ``stop`` is set."""
        position = float(self.index)
        last = time.monotonic()
        while not stop.wait(self.dt / 2):
            now = time.monotonic()
            with self.lock:
                if self.playing:
                    position = (position if int(position) == self.index else float(self.index)) + (
                        now - last) / self.dt * self.rate
                    if position >= len(self.result.t) - 1:
                        position, self.playing = float(len(self.result.t) - 1), False
                    self.index = int(position)
                else:
                    position = float(self.index)
                state = self.state(self.index)
                self._snapshot = state
            last = now
            publish(state)
