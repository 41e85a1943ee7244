"""docs/pilot.md against the code: every option of `clusterspace pilot`, every websocket message, and the
figures of the limits and timeouts it quotes."""

from __future__ import annotations

import re
from pathlib import Path

from clusterspace.cli import _build_parser
from clusterspace.pilot import reference
from clusterspace.pilot.server import MAX_MESSAGE
from clusterspace.pilot.session import DEFAULT_SPEED, HEARTBEAT_TIMEOUT, INPUT_TIMEOUT, MESSAGES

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
    assert f"{reference.SPEED_FRACTION:.0%}".replace("%", " %") in DOC
    assert reference.CONDITION_FRACTION == 0.5
    assert "half of\n   `control.condition_threshold`" in DOC
    assert f"2 · `robots.radius` + {reference.CLEARANCE:g} m" in DOC
    assert f"θc turns at {reference.TURN_RATE:g} rad/s" in DOC
    assert f"changes at {reference.LENGTH_RATE:g} m/s and an angle at {reference.ANGLE_RATE:g} rad/s" in DOC
    assert f"{reference.SCALE_RATE:.0%}".replace("%", " %") + " of itself per second" in DOC
    assert f"nothing for\n  {HEARTBEAT_TIMEOUT:g} s" in DOC
    assert f"re-sent within {INPUT_TIMEOUT:g} s" in DOC
    assert f"at most {MAX_MESSAGE} characters" in DOC
    assert re.search(r"default\s+" + f"{DEFAULT_SPEED:.0%}".replace("%", " %"), DOC)
