"""docs/missions.md stays true to the code: its keys, defaults and examples are the parser's."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from clusterspace.avoidance import AvoidanceParams, ObstacleField
from clusterspace.control import ControlParams, Gains
from clusterspace.errors import MissionError
from clusterspace.io import missions as config
from clusterspace.io.missions import builtin_missions, mission_path, parse_mission
from clusterspace.missions import MISSION_TYPES, MetricsParams, Mission, MissionSpec, Obstacle, WaypointPath
from clusterspace.parameters import Spec, spec_of
from clusterspace.reshape import ReshapeParams
from clusterspace.robots import RobotParams
from clusterspace.safety import SafetyParams
from clusterspace.sensing import TrackerParams
from clusterspace.sim import simulate

DOC = Path(__file__).resolve().parents[2] / "docs" / "missions.md"
SOURCE = "docs/missions.md"
REFERENCE = "2. Reference"
EXAMPLES = "4. Worked examples"

#: Reference section heading -> (the parser's keys, nested mappings documented as ``key.sub``).
SECTIONS = config.SECTIONS

#: Reference section heading -> the parameter class whose field specs describe its keys (and nested keys).
CLASSES: dict[str, tuple[Any, dict[str, Any]]] = {
    "Top level": (Mission, {}), "robots": (RobotParams, {}), "target": (WaypointPath, {}),
    "obstacles": (ObstacleField, {}), "tracker": (TrackerParams, {}), "mission": (MissionSpec, {}),
    "avoidance": (AvoidanceParams, {"target": ObstacleField, "robots": ObstacleField}),
    "reshape": (ReshapeParams, {}),
    "safety": (SafetyParams, {}),
    "control": (ControlParams, {group: Gains for group in ("position", "orientation", "shape")}),
    "metrics": (MetricsParams, {}),
}


def _defaults(cls: Any) -> dict[str, Any]:
    """Field defaults of a dataclass (those it has)."""
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


#: Reference section heading -> the object whose attributes are that section's defaults.
DEFAULTS: dict[str, Any] = {
    "Top level": {**_defaults(Mission), "cluster": "triangle"},
    "robots": RobotParams(),
    "target": _defaults(WaypointPath),
    "obstacles": {**_defaults(WaypointPath), **_defaults(ObstacleField), **_defaults(Obstacle)},
    "tracker": TrackerParams(),
    "mission": {**_defaults(MissionSpec),   # and what a type that takes a key gets without it
                **{f.name: f.metadata["default"] for f in dataclasses.fields(MissionSpec)
                   if "default" in f.metadata}},
    "avoidance": AvoidanceParams(),
    "reshape": ReshapeParams(),
    "safety": SafetyParams(),
    "control": ControlParams(),
    "metrics": MetricsParams(),
}


@dataclasses.dataclass(frozen=True)
class Row:
    section: str
    key: str
    kind: str
    default: str
    meaning: str


@dataclasses.dataclass(frozen=True)
class Block:
    chapter: str      # the "## " heading it is under
    heading: str      # the "### " heading it is under
    text: str


def _parse_doc() -> tuple[list[Row], list[Block]]:
    rows: list[Row] = []
    blocks: list[Block] = []
    chapter = heading = ""
    fence: list[str] | None = None
    fence_lang = ""
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if fence is not None:
            if line.startswith("```"):
                if fence_lang == "yaml":
                    blocks.append(Block(chapter, heading, "\n".join(fence) + "\n"))
                fence = None
            else:
                fence.append(line)
        elif line.startswith("```"):
            fence, fence_lang = [], line[3:].strip()
        elif line.startswith("## "):
            chapter, heading = line[3:].strip(), ""
        elif line.startswith("### "):
            heading = line[4:].strip().strip("`")
        elif chapter == REFERENCE and line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            assert len(cells) == 4, f"a reference row needs 4 cells (no '|' inside a cell): {line}"
            key = re.fullmatch(r"`([a-z_.]+)`", cells[0])
            assert key is not None, f"the first cell must be one key in backticks: {line}"
            rows.append(Row(heading, key.group(1), *cells[1:]))
    assert fence is None, "unclosed code fence in docs/missions.md"
    return rows, blocks


ROWS, BLOCKS = _parse_doc()


def _rows(section: str) -> dict[str, Row]:
    found = [r for r in ROWS if r.section == section]
    keys = [r.key for r in found]
    assert len(keys) == len(set(keys)), f"{section}: a key is listed twice"
    return {r.key: r for r in found}


def _example_type(block: Block) -> str:
    assert block.chapter == EXAMPLES, f"a yaml block outside '{EXAMPLES}' (under {block.chapter!r})"
    assert block.heading in MISSION_TYPES, f"a yaml block under {block.heading!r}, not a mission type"
    return block.heading


# -- worked examples ---------------------------------------------------------------------------------

def test_every_mission_type_has_a_worked_example() -> None:
    assert {_example_type(b) for b in BLOCKS} == set(MISSION_TYPES)


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: f"{b.heading}-{b.text.split()[1]}")
def test_example_parses_with_the_type_of_its_section(block: Block) -> None:
    mission = parse_mission(block.text, source=SOURCE)
    assert mission.mission.type == _example_type(block)


BUILTIN_BLOCKS = [b for b in BLOCKS if yaml.safe_load(b.text)["name"] in builtin_missions()]


@pytest.mark.parametrize("block", BUILTIN_BLOCKS, ids=lambda b: b.text.split()[1])
def test_example_named_after_a_builtin_is_that_builtin(block: Block) -> None:
    name = yaml.safe_load(block.text)["name"]
    assert yaml.safe_load(block.text) == yaml.safe_load(mission_path(name).read_text(encoding="utf-8"))


def test_every_builtin_mission_type_is_shown_as_a_builtin() -> None:
    assert {yaml.safe_load(b.text)["mission"]["type"] for b in BUILTIN_BLOCKS} == set(MISSION_TYPES)


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: f"{b.heading}-{b.text.split()[1]}")
def test_example_runs_and_gives_finite_metrics(block: Block) -> None:
    mission = parse_mission(block.text, source=SOURCE)
    # Score from t = 0: five seconds are shorter than the examples' transients.
    mission = mission.replace(metrics=dataclasses.replace(mission.metrics, transient=0.0))
    result = simulate(mission, duration=5.0)
    assert result.failure is None
    m = result.metrics
    figures = [m["position_rmse"], m["orientation_rmse"], *m["shape_rmse"].values(),
               m["min_robot_separation"], m["max_condition_number"]]
    if mission.target is not None:
        figures += [m["tracking_rmse"], m["measured_tracking_rmse_x"], m["measured_tracking_rmse_y"],
                    m["min_target_distance"]]
    else:
        figures.append(m["final_position_error"])
    assert all(isinstance(x, float) and math.isfinite(x) for x in figures), figures
    assert m["min_robot_separation"] > 0


# -- reference tables --------------------------------------------------------------------------------

def test_reference_has_one_table_per_section() -> None:
    assert {r.section for r in ROWS} == set(SECTIONS)
    # Every section with a table is a top-level key of a mission file.
    assert set(SECTIONS) - {"Top level"} <= set(SECTIONS["Top level"][0])


@pytest.mark.parametrize("section", SECTIONS)
def test_reference_table_names_exactly_the_keys_the_parser_accepts(section: str) -> None:
    keys, nested = SECTIONS[section]
    dotted = {f"{parent}.{sub}" for parent, subs in nested.items() for sub in subs}
    documented = set(_rows(section))
    assert documented <= set(keys) | dotted, f"not parser keys: {documented - set(keys) - dotted}"
    missing = (set(keys) - set(nested)) | dotted
    assert missing <= documented, f"parser keys not documented: {missing - documented}"


def _lookup(source: Any, key: str) -> Any:
    """The default of ``key`` (``a.b`` for nested) in a dataclass instance or a mapping; None if none."""
    value = source
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else getattr(value, part, None)
        if value is None:
            return None
    return value


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", text)]


def _states(cell: str, value: Any) -> bool:
    """Whether a default cell states ``value`` (numbers to 2e-3 relative, as printed, e.g. 5.236)."""
    if isinstance(value, bool):
        return ("true" if value else "false") in cell
    if isinstance(value, str):
        return "empty" in cell if value == "" else f"`{value}`" in cell
    if isinstance(value, tuple):
        return all(_states(cell, v) for v in value)
    if isinstance(value, int | float):
        return any(math.isclose(x, value, rel_tol=2e-3, abs_tol=1e-12) for x in _numbers(cell))
    return True  # a nested section: described in its own rows


@pytest.mark.parametrize("section", SECTIONS)
def test_stated_defaults_are_the_code_defaults(section: str) -> None:
    checked = 0
    for key, row in _rows(section).items():
        if "required" in row.default:
            # "required": test_keys_said_to_be_required_are_required. Conditional ones ("required in
            # patrol", ...) are not checked from the doc's side; tests/test_config.py has missing-key
            # cases for rate, contract_time, goal and speed.
            continue
        value = _lookup(DEFAULTS[section], key)
        if value is None or not isinstance(value, bool | str | tuple | int | float):
            continue  # no default, or a nested section described in its own rows
        assert _states(row.default, value), f"{section}.{key}: the doc says {row.default!r}, code {value!r}"
        checked += 1
    assert checked > 0


REQUIRED_ROWS = [r for r in ROWS if r.default == "required"]


def _builtin_with(section: str) -> dict[str, Any]:
    """A built-in mission (as a mapping) that has ``section``."""
    for name in builtin_missions():
        data: dict[str, Any] = yaml.safe_load(mission_path(name).read_text(encoding="utf-8"))
        if section == "Top level" or data.get(section):
            return data
    raise AssertionError(f"no built-in mission has a {section!r} section")


@pytest.mark.parametrize("row", REQUIRED_ROWS, ids=lambda r: f"{r.section}.{r.key}")
def test_keys_said_to_be_required_are_required(row: Row) -> None:
    data = _builtin_with(row.section)
    parse_mission(data, source=SOURCE)
    if row.section == "Top level":
        node, path = data, row.key
    elif row.section == "obstacles":  # a list: the key of its first item
        node, path = data["obstacles"][0], f"obstacles[0].{row.key}"
    else:
        node, path = data[row.section], f"{row.section}.{row.key}"
    del node[row.key]
    with pytest.raises(MissionError, match=re.escape(f"{SOURCE}: {path}")):
        parse_mission(data, source=SOURCE)


def test_type_only_keys_name_their_mission_types() -> None:
    """Each mission key that only some types take says which (MissionType.keys), and the types that need it
    (MissionType.required) say so in the default cell."""
    rows = _rows("mission")
    for key, row in rows.items():
        parent = key.split(".")[0]
        types = {kind.name for kind in MISSION_TYPES.values() if parent in kind.keys}
        needs = {kind.name for kind in MISSION_TYPES.values() if parent in kind.required}
        if not types:
            assert "Only in" not in row.meaning, f"mission.{key} is accepted by every mission type"
            continue
        assert row.meaning.startswith("Only in"), f"mission.{key}: say which mission types take it"
        named = set(re.findall(r"`([a-z_]+)`", row.meaning.split(":")[0]))
        assert named == types, f"mission.{key}: the doc says {named}, the records {types}"
        if key == parent:
            said = set(re.findall(r"required in `([a-z_]+)`", row.default))
            assert said == needs, f"mission.{key}: the doc says it is required in {said}, the records {needs}"


def _spec(section: str, key: str) -> Spec | None:
    """The spec of the field behind ``key`` of ``section`` (None for the structured keys)."""
    cls, nested = CLASSES[section]
    parent, _, sub = key.partition(".")
    if sub:
        cls, key = nested.get(parent), sub
    fields = {f.name: f for f in dataclasses.fields(cls)} if cls is not None else {}
    return spec_of(fields[key]) if key in fields else None


@pytest.mark.parametrize("section", SECTIONS)
def test_stated_kinds_units_and_signs_are_the_specs(section: str) -> None:
    """The "type / unit" cell of every key with a spec states its unit and its sign, as the parameter
    class declares them (the one description that also drives the parser and its messages)."""
    checked = 0
    for key, row in _rows(section).items():
        spec = _spec(section, key)
        if spec is None:
            continue
        cell = row.kind
        if spec.kind in ("number", "integer") and spec.unit:
            assert spec.unit in cell, f"{section}.{key}: the doc says {cell!r}, the unit is {spec.unit}"
        if spec.kind in ("angle", "rate"):
            assert ("angle" in cell) if spec.kind == "angle" else ("rad/s" in cell), (
                f"{section}.{key}: {cell!r}")
        if spec.kind == "flag":
            assert "true or false" in cell, f"{section}.{key}: {cell!r}"
        if spec.kind == "choice":
            assert all(f"`{c}`" in cell for c in spec.choices), f"{section}.{key}: {cell!r}"
        words = {"positive": "positive", "non-negative": "non-negative"}.get(spec.sign)
        if words and spec.words is None:
            assert words in cell, f"{section}.{key}: the doc says {cell!r}, the code {spec.sign}"
        checked += 1
    assert checked > 0 or section == "target"


def _bound_stated(cell: str, bound: float) -> bool:
    """Whether a "type / unit" cell states ``bound`` (as a number, ``π`` or ``2⁶³ − 1``)."""
    if bound == math.pi:
        return "π" in cell
    if bound == 2**63 - 1:
        return "2⁶³ − 1" in cell
    return any(math.isclose(abs(x), abs(bound), rel_tol=1e-9) for x in _numbers(cell))


@pytest.mark.parametrize("section", SECTIONS)
def test_stated_ranges_are_the_specs(section: str) -> None:
    """Every bound of a key's spec is in its "type / unit" cell, and the spec says why it is there."""
    for key, row in _rows(section).items():
        spec = _spec(section, key)
        if spec is None:
            continue
        bounds = [b for b in (spec.low, spec.high, spec.below) if b is not None]
        if bounds and spec.kind != "text":
            for bound in bounds:
                assert _bound_stated(row.kind, bound), f"{section}.{key}: {row.kind!r} does not state {bound}"
        if bounds:
            assert spec.why, f"{section}.{key}: a range without a reason (Spec.why)"


def test_every_reason_for_a_range_is_in_the_limits_table() -> None:
    text = DOC.read_text(encoding="utf-8")
    limits = text[text.index("### Limits"):text.index("### Running a mission")]
    for section in SECTIONS:
        for key in _rows(section):
            spec = _spec(section, key)
            for reason in (spec.why.split("; ") if spec is not None and spec.why else []):
                line = next((ln for ln in limits.splitlines() if ln.startswith(f"| {reason} |")), None)
                name = key if section == "Top level" else f"{section}.{key}"
                assert line is not None, f"{name}: the reason {reason!r} is not in docs/missions.md's limits"
                assert f"`{name}`" in line, f"{name}: not listed with its reason {reason!r}"


# -- metrics.json: the table of section 5 and METRIC_INFO ------------------------------------------------

def _metric_rows() -> dict[str, str]:
    """Key -> unit cell of the table of `metrics.json` (a row may name several keys)."""
    text = DOC.read_text(encoding="utf-8")
    table = text[text.index("### `metrics.json`"):text.index("### Controller status codes")]
    units: dict[str, str] = {}
    for line in table.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            for key in re.findall(r"`([a-z_]+)`", cells[0]):
                units[key] = cells[1]
    return units


def test_every_scalar_metric_has_a_label_and_the_unit_the_doc_states() -> None:
    """METRIC_INFO, the one table of a metric's label and unit (the batch's figures, tables and --plot),
    holds exactly the numbers and flags at the top of metrics.json, in its order, each with the unit
    docs/missions.md states for it."""
    from clusterspace.io.missions import load_mission
    from clusterspace.metrics import METRIC_INFO, SWEEP_METRICS

    runs = [simulate(load_mission(name)).metrics for name in ("escort", "obstacle")]
    # With a target and with obstacles (and no target): every metric has a value in one of them.
    keys = dict.fromkeys([*runs[1], *runs[0]])   # a run with a target has no final_position_error
    scalar = [k for k in keys if any(isinstance(m.get(k), int | float) for m in runs)]
    assert list(METRIC_INFO) == scalar
    documented = _metric_rows()
    for key, info in METRIC_INFO.items():
        assert key in documented, f"{key}: not in the table of metrics.json"
        cell = documented[key]
        if info.unit:
            assert cell.startswith(info.unit), f"{key}: the doc says {cell!r}, METRIC_INFO {info.unit!r}"
        else:
            assert cell in ("", "true or false"), f"{key}: the doc says {cell!r}, METRIC_INFO has no unit"
        assert info.label
        assert info.label == info.label.strip()
    assert set(SWEEP_METRICS) <= set(METRIC_INFO)
