"""docs/pilot.md against the code: every option of `clusterspace pilot`, every websocket message, and the
figures of the limits and timeouts it quotes."""

from __future__ import annotations

import re
from pathlib import Path

from clusterspace.cli import _build_parser
from clusterspace.pilot.reference import PilotParams
from clusterspace.pilot.server import MAX_MESSAGE
from clusterspace.pilot.session import MESSAGES

DOC = (Path(__file__).resolve().parents[2] / "docs" / "pilot.md").read_text(encoding="utf-8")


def test_every_option_of_the_command_is_documented() -> None:
    parser = _build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    pilot = sub.choices["pilot"]  # type: ignore[union-attr]
    options = [o for a in pilot._actions for o in a.option_strings if o.startswith("--") and o != "--help"]
    assert "--bridge" in options
    missing = [o for o in options if f"`{o}" not in DOC and f"{o} " not in DOC]
    assert not missing, f"docs/pilot.md does not mention {missing}"


def test_every_websocket_message_is_documented() -> None:
    for kind in [*MESSAGES, "replay", "hello", "state", "error", "pilot"]:
        assert f'"type": "{kind}"' in DOC or f"`{kind}`" in DOC, kind


def test_the_limits_and_timeouts_quoted_are_the_codes() -> None:
    p = PilotParams()

    def percent(fraction: float) -> str:
        return f"{fraction:.0%}".replace("%", " %")

    assert percent(p.speed_fraction) in DOC
    assert p.condition_fraction == 0.5
    assert "half of\n   `control.condition_threshold`" in DOC
    assert f"2 · `robots.radius` + {p.clearance:g} m" in DOC
    assert f"θc turns at {p.turn_rate:g} rad/s" in DOC
    assert f"changes at {p.length_rate:g} m/s and an angle at {p.angle_rate:g} rad/s" in DOC
    assert percent(p.scale_rate) + " of itself per second" in DOC
    assert f"nothing for\n  {p.heartbeat_timeout:g} s" in DOC
    assert f"re-sent within {p.input_timeout:g} s" in DOC
    assert f"at most {MAX_MESSAGE} characters" in DOC
    assert re.search(r"default\s+" + percent(p.default_speed), DOC)
    assert f"({percent(p.speed_range[0])} to {percent(p.speed_range[1])}," in DOC
