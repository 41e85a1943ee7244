"""One status vocabulary (clusterspace.status): its codes do not clash, and the tables of docs/missions.md
(the controller's statuses) and docs/ros2.md (the bridge's safety states) are the enums'."""

from __future__ import annotations

import re
from pathlib import Path

from clusterspace.status import STATUS_NAMES, Safety, Status

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_the_codes_do_not_clash() -> None:
    codes = [int(s) for s in Status] + [int(s) for s in Safety]
    assert len(set(codes)) == len(codes)
    assert tuple(s.name for s in Status) == STATUS_NAMES


def test_the_controller_status_table_is_the_enum() -> None:
    text = (DOCS / "missions.md").read_text(encoding="utf-8")
    table = text[text.index("### Controller status codes"):]
    rows = re.findall(r"^\| (\d+) \| `([a-z_]+)` \|", table, flags=re.MULTILINE)
    assert [(int(code), name) for code, name in rows] == [(int(s), s.name) for s in Status]


def test_the_bridge_safety_table_is_the_enum() -> None:
    text = (DOCS / "ros2.md").read_text(encoding="utf-8")
    section = text[text.index("## 3. Safety"):]
    rows = re.findall(r"^\| `([a-z_]+)` \| (\d+) \|", section, flags=re.MULTILINE)
    held = [s for s in Safety if s not in (Safety.ok, Safety.heartbeat)]   # the states the bridge holds in
    assert [(name, int(code)) for name, code in rows] == [(s.name, int(s)) for s in held]
    assert f"`ok` ({int(Safety.ok)})" in section
    assert f"({int(Safety.heartbeat)}, `heartbeat`," in section
