"""docs/ros2.md's tables of bridge.yaml stay true to the code: one table per parameter object of
``ros2/config.py``, its keys the object's fields, its defaults and ranges the fields' specs."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import pytest

from clusterspace.parameters import show_value, spec_of
from clusterspace.ros2.config import BridgeFile, Gates, Monitoring, Ros, Topics, Watchdog, Zenoh

DOC = Path(__file__).resolve().parents[2] / "docs" / "ros2.md"

#: The heading of each table -> the parameter object whose fields it lists.
CLASSES: dict[str, Any] = {"Top level": BridgeFile, "`ros`": Ros, "`zenoh`": Zenoh,
                           "An entry of `robots`, `target` or `obstacles`": Topics,
                           "`monitoring`": Monitoring, "`watchdog`": Watchdog, "`gates`": Gates}


def _tables() -> dict[str, dict[str, list[str]]]:
    """Each ``####`` heading -> its table's rows, key -> [type, default, meaning]."""
    tables: dict[str, dict[str, list[str]]] = {}
    heading = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            heading = line.lstrip("#").strip() if line.startswith("#### ") else None
        elif heading is not None and line.startswith("| `"):
            key, *cells = (c.strip() for c in line.strip().strip("|").split("|"))
            tables.setdefault(heading, {})[key.strip("`")] = cells
    return tables


TABLES = _tables()


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", text.replace(",", ""))]


def test_one_table_per_parameter_object() -> None:
    assert set(TABLES) == set(CLASSES)


def _flat(value: object) -> list[object]:
    return [x for v in value for x in _flat(v)] if isinstance(value, tuple) else [value]


@pytest.mark.parametrize("heading", CLASSES)
def test_a_table_lists_exactly_the_fields_with_their_defaults_and_ranges(heading: str) -> None:
    rows = TABLES[heading]
    fields = dataclasses.fields(CLASSES[heading])
    assert list(rows) == [f.name for f in fields], f"{heading}: the doc's keys are not the fields"
    for field in fields:
        kind, default, _ = rows[field.name]
        if field.default is None or dataclasses.is_dataclass(field.default):
            continue   # a default said in words, or a nested section ("see below")
        for v in _flat(field.default):
            stated = (show_value(v) in default if isinstance(v, str | bool)
                      else any(math.isclose(x, v) for x in _numbers(default)))  # type: ignore[arg-type]
            assert stated, f"{heading} {field.name}: the doc's default {default!r}, the code's {v!r}"
        spec = spec_of(field)
        for bound in (spec.low, spec.high) if spec is not None and spec.kind in ("number", "integer") else ():
            assert bound is None or any(math.isclose(x, bound) for x in _numbers(kind)), \
                f"{heading} {field.name}: the doc's range {kind!r}, the code's bound {bound:g}"
