"""Fuzzers of mission files, command lines, run logs (issue 16), the pilot's messages and the Python API
(issue 28), asserting the promise for each case: exit 0 with finite outputs and nothing on stderr, or exit
1/2 with one line naming the place (a refusal naming the field); never a traceback or a hang (every command
has a deadline); warnings are errors (pytest's filterwarnings).

In CI each runs a fixed, derandomised set of examples (about fifteen seconds for all eight). For a longer
run, give the seconds all fuzzers share: ``CLUSTERSPACE_FUZZ_SECONDS=600 .venv/bin/python -m pytest -q -k
fuzz`` (about ten minutes, random examples; see docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import event
from hypothesis import strategies as st

from clusterspace.io.missions import builtin_missions, mission_path
from helpers import assert_finite_outputs, assert_promise, fuzz, invoke

BUILTINS = sorted(builtin_missions())
#: Values a fuzzer puts where a mission value goes: the issue's classes (huge, tiny, NaN, inf, types).
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1, 3, 0.5, 1e-320, 1e-300, 1e-6, 1e6, 1e9, 1e150, 1e300, 1e308, -1e308, 2**63,
                     2**64, 10**400, -(10**5000)]),
    st.integers(-(10**30), 10**30),
    st.text(max_size=12),
    st.sampled_from(["60deg", "6deg/s", "-1rad", "1e400deg", "nan", "inf", "", "escort", "polygon", "..",
                     "a/b", "\x00", "\ud800", "é" * 200]),
    st.booleans(),
    st.none(),
    st.lists(st.floats(-1e9, 1e9), max_size=4),
    st.lists(st.lists(st.integers(-5, 5), max_size=3), max_size=3),
    st.dictionaries(st.sampled_from(["name", "n", "p", "q", "x", "detection"]), st.integers(-3, 3),
                    max_size=3),
)
#: Textual damage done to a dumped mission.
INSERTS = ["\x00", "\x07", "\t", "&a ", "*a ", "*b", "[", "{", "]", ": ", "- ", "\ufeff", "é",
           "!!python/object ", "<<: *a\n", "\n---\n", "%YAML 1.1\n"]


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every key path of a mapping of mappings and lists."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _at(data: Any, path: tuple[Any, ...]) -> tuple[Any, Any]:
    node = data
    for key in path[:-1]:
        node = node[key]
    return node, path[-1]


@st.composite
def mission_texts(draw: st.DrawFn) -> bytes:
    """A built-in mission with a few mutations of its values and keys, then perhaps of its text."""
    data = yaml.safe_load(mission_path(draw(st.sampled_from(BUILTINS))).read_text(encoding="utf-8"))
    for _ in range(draw(st.sampled_from([1, 1, 2, 3, 4]))):
        paths = [p for p in _paths(data) if p[0] != "cluster"]    # new cluster sizes compile kernels
        path = draw(st.sampled_from(paths))
        node, key = _at(data, path)
        value = node[key]
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        op = draw(st.sampled_from(["scale", "scale", "set", "set", "delete", "unknown"] if numeric
                                  else ["set", "set", "delete", "unknown"]))
        if op == "scale":      # near and across the edges of a valid range
            node[key] = value * draw(st.sampled_from([0, -1, 1e-3, 0.1, 0.5, 0.9, 1.1, 2, 10, 1e3, 1e6]))
        elif op == "set":
            node[key] = draw(VALUES)
        elif op == "delete":
            del node[key]
        elif isinstance(node, dict):
            node[draw(st.sampled_from(["bogus", "max_sped", "seeds", "x" * 300]))] = draw(VALUES)
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)       # to write a 5000-digit integer (the reader must cope with it)
    try:
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    finally:
        sys.set_int_max_str_digits(limit)
    damage = draw(st.sampled_from(["none", "none", "insert", "duplicate", "truncate", "bytes", "utf16"]))
    if damage == "insert":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.sampled_from(INSERTS)) + text[at:]
    elif damage == "duplicate":
        lines = text.splitlines(keepends=True)
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        text = "".join(lines[:i + 1] + lines[i:i + 1] + lines[i + 1:])
    elif damage == "truncate":
        text = text[:draw(st.integers(0, len(text)))]
    raw = text.encode("utf-8", "surrogatepass")
    if damage == "bytes" and raw:
        at = draw(st.integers(0, len(raw) - 1))
        raw = raw[:at] + bytes([draw(st.integers(0, 255))]) + raw[at + 1:]
    elif damage == "utf16":
        raw = text.encode("utf-16", "surrogatepass")
    return raw


@contextmanager
def folder() -> Iterator[Path]:
    path = Path(tempfile.mkdtemp(prefix="clusterspace-fuzz-"))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


def test_fuzz_mission_files(capsys: pytest.CaptureFixture[str]) -> None:
    fuzz(_mission_file, {"raw": mission_texts()}, 60, capsys)


def _mission_file(capsys: pytest.CaptureFixture[str], raw: bytes) -> None:
    with folder() as tmp:
        path = tmp / "fuzzed.yaml"
        path.write_bytes(raw)
        status, _, err = invoke(["validate", str(path)], capsys, seconds=20)
        assert_promise(status, err, f"{path}")
        event(f"validate: exit {status}")
        if status != 0:
            assert status == 2
            return
        # Whatever passes validate runs (one second of it).
        out = tmp / "run"
        status, _, err = invoke(["run", str(path), "--duration", "1", "--no-plots", "--out", str(out)],
                                capsys, seconds=60)
        assert_promise(status, err, str(out))
        assert status == 0, err
        assert_finite_outputs(out)


# -- command lines ---------------------------------------------------------------------------------

NUMBERS = st.one_of(st.sampled_from(["0", "-1", "1", "2", "0.5", "1e-320", "1e308", "1e9", "inf", "-inf",
                                     "nan", "1180591620717411303424", "9" * 5000, "", "abc", "1,2", " 3",
                                     "0x10", "1_000", "١"]),
                    st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-(10**25), 10**25).map(str))
SMALL = st.sampled_from(["0.5", "1", "2"])                        # valid durations that keep a case short
#: Values of flags, choices and angles as a command line writes them, and some that are none of them.
WORDS = st.sampled_from(["true", "OFF", "1", "0", "yes", "maybe", "holonomic", "patrol", "90deg", "6deg/s",
                         ""])
VARY = st.tuples(st.sampled_from(["tracker.latency", "tracker.rate", "physics_rate", "control.position.kp",
                                  "robots.max_speed", "initial_jitter", "seed", "nope", "tracker", "name",
                                  "mission.shape", "", "safety.enabled", "robots.model", "mission.type",
                                  "mission.orientation"]),
                 st.lists(st.one_of(NUMBERS, WORDS), min_size=0, max_size=3)
                 ).map(lambda kv: f"{kv[0]}={','.join(kv[1])}")
MISSION_ARG = st.sampled_from(["escort", "move", "obstacle", "patrol_hexagon", "escort", "move", "nope",
                               "/dev/null", "/dev/zero", "", "-", "escort.yaml", "../x"])


@st.composite
def argvs(draw: st.DrawFn, out: str) -> list[str]:
    """A command line of run, batch, validate, kinematics or list, with flags mostly odd."""
    command = draw(st.sampled_from(["run", "batch", "validate", "kinematics", "list"]))
    argv = [command]
    if command in ("run", "batch", "validate"):
        argv.append(draw(MISSION_ARG))
    flags: dict[str, st.SearchStrategy[str]] = {
        "run": {"--seed": NUMBERS, "--duration": st.one_of(SMALL, NUMBERS)},
        "batch": {"--seeds": st.one_of(st.sampled_from(["1", "2"]), NUMBERS),
                  "--first-seed": NUMBERS, "--duration": st.one_of(SMALL, NUMBERS), "--vary": VARY,
                  "--chunk-size": NUMBERS},
        "kinematics": {"--poses": st.text(max_size=30), "--cluster": st.text(max_size=30),
                       "--cluster-name": st.sampled_from(["triangle", "polygon", "pair", "nope"]),
                       # a valid size but 6 would compile a new polygon's kernels (seconds)
                       "--robots": st.sampled_from(["6", "2", "0", "-1", "101", "1e9", "x", ""])},
    }.get(command, {})   # type: ignore[assignment]
    for name in draw(st.lists(st.sampled_from(sorted(flags) or ["--help-me"]), max_size=4)):
        argv += [name, draw(flags[name])] if name in flags else [name]
    if command == "run":
        if "--duration" not in argv:
            argv += ["--duration", "1"]
        argv += ["--no-plots", "--out", out]
    if command == "batch":
        if "--seeds" not in argv:
            argv += ["--seeds", "1"]
        if "--duration" not in argv:
            argv += ["--duration", "1"]
        argv += ["--out", out]
    return argv


def _large(argv: list[str]) -> bool:
    """A case the fuzzer keeps out of the budget: a valid run of more than a minute of mission time or a
    valid batch of many episodes (they run, slowly: a day's mission, the longest allowed, takes minutes)."""
    def given(flag: str, kind: type[float] | type[int]) -> float:
        try:
            return kind(argv[argv.index(flag) + 1]) if flag in argv else 1
        except ValueError:
            return math.nan     # not a number: refused at once

    return 2 < given("--seeds", int) <= 1_000_000 or 60 < given("--duration", float) <= 86400


def test_fuzz_command_lines(capsys: pytest.CaptureFixture[str]) -> None:
    fuzz(_command_line, {"data": st.data()}, 60, capsys)


def _command_line(capsys: pytest.CaptureFixture[str], data: st.DataObject) -> None:
    with folder() as tmp:
        out = str(tmp / "out")
        argv = data.draw(argvs(out))
        if _large(argv):
            return
        status, _, err = invoke(argv, capsys, seconds=60)
        assert_promise(status, err)
        event(f"{argv[0]}: exit {status}")
        if status == 0 and argv[0] == "run":
            assert_finite_outputs(Path(out))


# -- paths and folders (issue 28) --------------------------------------------------------------------

#: What a folder a command is pointed at may hold: nothing, a run's files, a batch's, a `latest` link, the
#: mission file itself, a file of the user's.
CONTENTS = st.sampled_from(["missing", "empty", "run", "batch", "latest", "mission", "user_file", "file"])


def _prepare(root: Path, name: str, contents: str, mission_text: str) -> Path:
    """``root/name`` made to hold ``contents``; returns it."""
    path = root / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if contents == "file" and not path.is_dir():   # "." is the folder itself
        path.write_text("not a folder")
        return path
    if contents != "missing":
        path.mkdir(parents=True, exist_ok=True)
    if contents == "run":
        (path / "metrics.json").write_text("{}")
        (path / "run.log").write_text("an earlier run")
    elif contents == "batch":
        (path / "summary.json").write_text("{}")
    elif contents == "latest":
        (path / "latest").symlink_to(root, target_is_directory=True)
    elif contents == "mission":
        (path / "mission.yaml").write_text(mission_text)
    elif contents == "user_file":
        (path / "notes.txt").write_text("keep me")
    return path


def test_fuzz_paths_and_folders(capsys: pytest.CaptureFixture[str]) -> None:
    names = st.sampled_from(["out", "with space", "é", "-dash", "a/b/c", ".", "..x"])
    fuzz(_paths_and_folders, {"command": st.sampled_from(["run", "batch", "replay"]), "name": names,
                              "contents": CONTENTS, "force": st.booleans(), "mission_inside": st.booleans()},
         40, capsys)


def _paths_and_folders(capsys: pytest.CaptureFixture[str], command: str, name: str, contents: str,
                       force: bool, mission_inside: bool) -> None:
    """``--out`` at a folder of any kind, with or without --force, the mission file perhaps inside it: the
    promise holds, and the mission file and the user's own files are never removed."""
    text = mission_path("move").read_text(encoding="utf-8")
    with folder() as tmp:
        out = _prepare(tmp, name, contents, text)
        mission = (out if mission_inside and out.is_dir() else tmp) / "mission.yaml"
        if not mission.exists():
            mission.write_text(text)
        if command == "replay":
            log = tmp / "log" / "run.mcap"
            assert invoke(["run", str(mission), "--duration", "1", "--no-plots", "--out", str(log.parent)],
                          capsys)[0] == 0
            argv = ["replay", str(log), "--no-plots", "--out", str(out)]
        elif command == "run":
            argv = ["run", str(mission), "--duration", "1", "--no-plots", "--out", str(out)]
        else:
            argv = ["batch", str(mission), "--seeds", "1", "--duration", "1", "--out", str(out)]
        status, _, err = invoke([*argv, *(["--force"] if force else [])], capsys, seconds=60)
        assert_promise(status, err)
        event(f"{command} into {contents}: exit {status}")
        assert mission.read_text() == text, "the mission file was changed or removed"
        if contents == "user_file":
            assert (out / "notes.txt").read_text() == "keep me", "the user's file was removed"


# -- run logs --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A short run's run.mcap (a move with an obstacle: every channel)."""
    from clusterspace.cli import main

    out = tmp_path_factory.mktemp("log") / "run"
    assert main(["run", "obstacle", "--duration", "3", "--no-plots", "--out", str(out)]) == 0
    return (out / "run.mcap").read_bytes()


@st.composite
def damaged(draw: st.DrawFn, data: bytes) -> bytes:
    """``data`` cut, with bytes changed, inserted or zeroed."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["cut", "flip", "insert", "zero"]))
        at = draw(st.integers(0, max(len(out) - 1, 0)))
        if op == "cut":
            del out[at:]
        elif op == "flip" and out:
            out[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=64))
        elif op == "zero":
            out[at:at + draw(st.integers(1, 4096))] = bytes(min(4096, len(out) - at))
    return bytes(out)


#: JSON values of a forged tick message.
JSON = st.recursive(st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False),
                              st.integers(-(10**20), 10**20), st.text(max_size=8)),
                    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8),
                                                                                       children, max_size=4),
                    max_leaves=12)


def _forged(ticks: list[Any], meta: dict[str, str], end: dict[str, str] | None) -> bytes:
    """An MCAP file with the given metadata and /clusterspace/tick messages (JSON, or raw bytes as given),
    well framed: its CRCs are right, whatever the messages hold."""
    import io

    from mcap.writer import Writer

    buffer = io.BytesIO()
    writer = Writer(buffer)
    writer.start()
    writer.add_metadata("clusterspace", meta)
    schema = writer.register_schema("tick", "jsonschema", b"{}")
    channel = writer.register_channel("/clusterspace/tick", "json", schema)
    for i, tick in enumerate(ticks):
        data = tick if isinstance(tick, bytes) else json.dumps(tick).encode()
        writer.add_message(channel, log_time=i, publish_time=i, data=data)
    if end is not None:
        writer.add_metadata("clusterspace.end", end)
    writer.finish()
    return buffer.getvalue()


def test_fuzz_run_logs(log: bytes, capsys: pytest.CaptureFixture[str]) -> None:
    fuzz(_run_log, {"data": st.data()}, 50, log, capsys)


def _run_log(log: bytes, capsys: pytest.CaptureFixture[str], data: st.DataObject) -> None:
    from mcap.reader import make_reader

    kind = data.draw(st.sampled_from(["damaged", "forged", "framed"]))
    if kind == "damaged":
        raw = data.draw(damaged(log))
    elif kind == "framed":   # bytes of the messages damaged, the file rewritten around them: CRCs right
        import io

        reader = make_reader(io.BytesIO(log))
        meta = next(dict(m.metadata) for m in reader.iter_metadata() if m.name == "clusterspace")
        messages = [bytearray(m.data) for _, _, m in make_reader(io.BytesIO(log)).iter_messages(
            topics=["/clusterspace/tick"])]
        for _ in range(data.draw(st.integers(1, 6))):
            message = messages[data.draw(st.integers(0, len(messages) - 1))]
            at = data.draw(st.integers(0, len(message) - 1))
            message[at] = data.draw(st.integers(0, 255))
        end = {"state": "completed", "ticks": str(len(messages)), "t": "0", "reason": ""}
        raw = _forged([bytes(m) for m in messages], meta, end)
    else:   # a well-formed file whose metadata and ticks are forged
        import io

        reader = make_reader(io.BytesIO(log))
        meta = next(dict(m.metadata) for m in reader.iter_metadata() if m.name == "clusterspace")
        real = [json.loads(m.data) for _, _, m in make_reader(io.BytesIO(log)).iter_messages(
            topics=["/clusterspace/tick"])]
        ticks: list[Any] = real[:data.draw(st.integers(0, len(real)))]
        for _ in range(data.draw(st.integers(0, 3))):
            if ticks:
                i = data.draw(st.integers(0, len(ticks) - 1))
                if isinstance(ticks[i], dict) and ticks[i]:
                    key = data.draw(st.sampled_from(sorted(ticks[i])))
                    ticks[i][key] = data.draw(JSON)
                else:
                    ticks[i] = data.draw(JSON)
        if data.draw(st.booleans()):
            meta[data.draw(st.sampled_from(sorted(meta)))] = data.draw(st.text(max_size=30))
        whole = {"state": "completed", "ticks": str(len(ticks)), "t": "0", "reason": ""}
        end = data.draw(st.one_of(st.none(), st.just(whole),
                                  st.dictionaries(st.text(max_size=6), st.text(max_size=6), max_size=3)))
        raw = _forged(ticks, meta, end)
    with folder() as tmp:
        path = tmp / "run.mcap"
        path.write_bytes(raw)
        out = tmp / "replayed"
        status, _, err = invoke(["replay", str(path), "--no-plots", "--out", str(out)], capsys, seconds=30)
        assert_promise(status, err, str(path))
        event(f"replay: exit {status}")
        if status in (0, 1) and (out / "metrics.json").exists():
            assert_finite_outputs(out)


# -- the pilot's messages and the Python API (issue 28) ----------------------------------------------

#: Texts a page might send: JSON of anything, deep nesting, numbers of thousands of digits, broken JSON.
PAGE_TEXTS = st.one_of(
    JSON.map(json.dumps),
    st.fixed_dictionaries({"type": st.sampled_from(["input", "estop", "mode", "speed", "replay", "claim",
                                                    "start", "heartbeat"])},
                          optional={"axes": JSON, "on": JSON, "mode": JSON, "value": JSON, "action": JSON,
                                    "t": JSON, "rate": JSON}).map(json.dumps),
    st.integers(1, 5000).map(lambda k: "[" * k + "]" * k),
    st.integers(1, 4000).map(lambda k: '{"type": "speed", "value": ' + "9" * k + "}"),
    st.text(max_size=40),
)


@pytest.fixture(scope="module")
def cockpits() -> list[Any]:
    """A live pilot (its page connected) and a replay, without a server: what the websocket talks to."""
    from clusterspace.io.mcap import read_mcap, write_mcap
    from clusterspace.io.missions import load_mission
    from clusterspace.pilot.replay import Replay
    from clusterspace.pilot.session import Pilot
    from clusterspace.sim import simulate

    mission = load_mission("move")
    pilot = Pilot(mission, mission.definition(), source="sim")
    with tempfile.TemporaryDirectory() as tmp:
        result, _ = read_mcap(write_mcap(simulate(mission, duration=1.0), Path(tmp) / "run.mcap"))
    return [pilot, Replay(result, [])]


def test_fuzz_pilot_messages(cockpits: list[Any]) -> None:
    fuzz(_pilot_message, {"text": PAGE_TEXTS, "which": st.integers(0, 1)}, 200, cockpits)


def _pilot_message(cockpits: list[Any], text: str, which: int) -> None:
    """Every frame gets an error reply or none, never an exception (the connection dropped, 1006)."""
    from clusterspace.pilot.server import _reply

    cockpit = cockpits[which]
    client = cockpit.connect()
    reply = _reply(cockpit, client, {"text": text})
    assert reply is None or reply["type"] in ("error", "pilot"), reply
    if reply is not None and reply["type"] == "error":
        assert reply["reason"]
        event(f"pilot: refused ({reply['kind']})")
    json.dumps(reply, allow_nan=False)   # what the server sends back is JSON


#: Values a script might pass as a run's seed(s) or duration.
API_VALUES = st.one_of(VALUES, st.sampled_from(["12", b"1", 86400.0, 86401.0, 2**63 - 1, -0.0]),
                       st.floats(0.05, 1.0))


def test_fuzz_python_api() -> None:
    fuzz(_python_api, {"seeds": API_VALUES, "duration": st.one_of(st.none(), API_VALUES),
                       "batch": st.booleans()}, 60)


def _python_api(seeds: Any, duration: Any, batch: bool) -> None:
    """``simulate``/``simulate_batch`` either run or raise a ValueError naming the argument, never a numpy
    error or a run of other seeds than those given."""
    from hypothesis import assume

    import clusterspace as cs
    from clusterspace.sim.batch import simulate_batch

    short = isinstance(duration, float) and 0 < duration <= 1.0
    assume(duration is None or short or not (isinstance(duration, int | float) and 0 < duration <= 86400))
    escort = cs.load_mission("escort")
    mission = escort.replace(duration=1.0, metrics=dataclasses.replace(escort.metrics, transient=0.0))
    refused: ValueError | None = None
    try:
        if batch:
            result = simulate_batch(mission, seeds if not isinstance(seeds, int) or seeds <= 3 else 3,
                                    duration=duration)
            assert len(result) == (min(seeds, 3) if isinstance(seeds, int) else len(seeds))
        else:
            run = cs.run_episodes(mission, seeds, duration=duration)
            assert [r.mission.seed for r in run] == list(seeds)
    except ValueError as exc:
        refused = exc
    if refused is not None:
        assert str(refused).split(":")[0] in ("seeds", "seed", "duration"), refused
        assert "\n" not in str(refused)
        event("api: refused")
