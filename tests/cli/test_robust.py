"""Issue 16, example by example: every input a new user or a fuzzer tried gives exit 0 with finite outputs
and nothing on stderr, or exit 1/2 with one line naming the place; never a traceback or a hang; no run is
lost or replaced, and a partial one says so."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

import clusterspace as cs
from clusterspace.io.missions import mission_path
from helpers import assert_finite_outputs, assert_promise, invoke, without_compile_notice


def builtin(name: str) -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(mission_path(name).read_text(encoding="utf-8"))
    return data


def write(tmp_path: Path, data: dict[str, Any] | str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
    path.write_text(text, encoding="utf-8")
    return path


def changed(name: str, dotted: str, value: object) -> dict[str, Any]:
    data = builtin(name)
    *parents, last = dotted.split(".")
    node: Any = data
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


# -- values that validate accepted and run broke on, or that validate spun on ---------------------

@pytest.mark.parametrize(("mission", "key", "value"), [
    ("patrol_hexagon", "robots.max_speed", 1e308),
    ("escort", "tracker.rate", 1e-320),
    ("escort", "tracker.rate", 1e-300),
    ("escort", "tracker.latency", 1e308),
    ("escort", "tracker.position_noise", 1e308),
    ("escort", "physics_rate", 1e308),
    ("patrol_hexagon", "physics_rate", 1e7),
    ("obstacle", "obstacles.0.nu", 1e-300),
    ("escort", "robots.initial_poses.0.0", 1e308),
    ("escort", "duration", 1e9),
])
def test_values_beyond_physics_are_refused_naming_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                           mission: str, key: str, value: object) -> None:
    path = write(tmp_path, changed(mission, key, value))
    status, _, err = invoke(["validate", str(path)], capsys, seconds=10)
    assert status == 2
    place = key.replace(".0.0", "[0][0]").replace(".0.", "[0].")
    assert_promise(status, err, f"{path}: {place}")


@pytest.mark.parametrize(("replace", "by", "place"), [
    ("latency: 0.1", "latency: 1" + "0" * 320, "tracker.latency: expected"),       # beyond any float
    ("latency: 0.1", "latency: 1" + "0" * 5000, "tracker.latency: expected"),      # beyond int() of a str
    ("name: escort", "name: " + "9" * 5000, "name: expected"),
    ("orientation: 0deg", "orientation: 1" + "0" * 400, "mission.orientation"),
    ("latency: 0.1", "latency: 0.1\x00", "line "),                                    # a NUL
    ("latency: 0.1", "latency: \x07", "line "),                                       # a control character
    ("name: escort", 'name: "\\ud800"', "line "),                                     # a lone surrogate
])
def test_text_that_broke_the_parser_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                replace: str, by: str, place: str) -> None:
    text = mission_path("escort").read_text(encoding="utf-8")
    assert replace in text
    path = write(tmp_path, text.replace(replace, by, 1))
    status, _, err = invoke(["validate", str(path)], capsys, seconds=10)
    assert status == 2
    assert_promise(status, err, f"{path}: ")
    assert place in err


def test_deep_nesting_many_values_aliases_and_size_are_refused_in_time(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = mission_path("escort").read_text(encoding="utf-8")
    laughs = ['&a [' + ",".join(['"lol"'] * 50) + ']']
    for i in range(1, 8):            # 50⁸ strings if expanded: a billion laughs
        laughs.append(f"&{chr(97 + i)} [" + ",".join([f"*{chr(96 + i)}"] * 50) + "]")
    cases = {
        "laughs.yaml": base.replace("name: escort", "name: [" + ", ".join(laughs) + "]"),
        "deep.yaml": base + "junk:" + "".join(f"\n{'  ' * (i + 1)}k{i}:" for i in range(40)) + " 1\n",
        "flow.yaml": base + "junk: " + "[" * 5000 + "]" * 5000 + "\n",
        "values.yaml": base + "junk: [" + ",".join(["1"] * 300_000) + "]\n",
        "big.yaml": base + "junk: [" + ",".join(["1"] * 25_000_000) + "]\n",
    }
    for name, text in cases.items():
        path = write(tmp_path, text, name)
        start = time.perf_counter()
        status, _, err = invoke(["validate", str(path)], capsys, seconds=10)
        assert status == 2, name
        assert_promise(status, err, f"{path}: ")
        assert time.perf_counter() - start < 5.0, name


def test_what_is_not_a_mission_file_is_named_for_what_it_is(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "a named pipe (FIFO)"), (Path("/dev/zero"), "a character device"),
                       (tmp_path, "a directory")):
        status, _, err = invoke(["validate", str(path)], capsys, seconds=10)
        assert status == 2
        assert_promise(status, err, f"{path}: expected a mission file, got {kind}")


# -- flags -----------------------------------------------------------------------------------------

@pytest.mark.parametrize(("argv", "place"), [
    (["run", "escort", "--duration", "inf"], "argument --duration"),
    (["run", "escort", "--duration", "1e308"], "argument --duration"),
    (["run", "escort", "--duration", "1e9"], "argument --duration"),
    (["run", "escort", "--duration", "nan"], "argument --duration"),
    (["run", "escort", "--seed", "-1"], "argument --seed"),
    (["run", "escort", "--live", "--port", "-1"], "argument --port"),
    (["run", "escort", "--live", "--port", "70000"], "argument --port"),
    (["run", "escort", "--live", "--speed", "0"], "argument --speed"),
    (["batch", "escort", "--seeds", "1180591620717411303424"], "argument --seeds"),
    (["batch", "escort", "--seeds", "0"], "argument --seeds"),
    (["batch", "escort", "--seeds", "2", "--first-seed", "1180591620717411303424"], "argument --first-seed"),
    (["batch", "escort", "--seeds", "2", "--duration", "1e308"], "argument --duration"),
    (["batch", "escort", "--seeds", "1", "--vary", "tracker.rate=1e308"], "--vary tracker.rate=1e308"),
    (["batch", "escort", "--seeds", "1", "--vary", "initial_jitter=nan"], "--vary initial_jitter=nan"),
    (["batch", "escort", "--seeds", "1", "--vary", "physics_rate=1"], "--vary physics_rate=1"),
    (["batch", "escort", "--seeds", "1000", "--vary", "tracker.latency=" + ",".join(["0.1"] * 1001)],
     "--seeds × --vary"),
    (["bridge", "escort", "--connect", "garbage"], "argument --connect"),
    (["fleet", "escort", "--cmd-timeout", "-1"], "argument --cmd-timeout"),
    (["bridge", "escort", "--domain", "233"], "argument --domain"),
    (["kinematics", "--cluster-name", "polygon", "--robots", "1000000", "--poses", "0,0,0"],
     "argument --robots"),
    (["run", "escort", "--duration", "100000", "--out", "x"], "--duration"),
    (["pilot", "move", "--port", "70000"], "argument --port"),     # issue 28: once an OverflowError
    (["kinematics", "--poses", "1e308,0,0;1,0,0;0,1,0"], "--poses: x1 = 1e308: expected a finite number"),
    (["kinematics", "--poses", "1,0,nan;1,0,0;0,1,0"], "--poses: theta1 = nan: expected a finite number"),
    (["pilot", "move", "--port", "-1"], "argument --port"),
])
def test_flags_are_checked_by_specs(argv: list[str], place: str, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, err = invoke(argv, capsys, seconds=20)
    assert status == 2
    assert_promise(status, err, place)


# -- runs that never lie ---------------------------------------------------------------------------

def test_an_output_folder_that_cannot_hold_the_run_is_named(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    (out / "run.mcap").mkdir(parents=True)       # a directory where a file goes
    status, _, err = invoke(["run", "move", "--duration", "1", "--out", str(out), "--force"], capsys)
    assert status == 2
    assert_promise(status, err, str(out / "run.mcap"))
    status, _, err = invoke(["run", "move", "--duration", "1", "--out", "/dev/zero"], capsys)
    assert status == 2
    assert_promise(status, err, "/dev/zero: expected a folder for the output, got a character device")


def test_force_never_removes_the_mission_being_run(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """`run D/mission.yaml --out D --force`: D holds a run whose mission.yaml the user edited and runs."""
    folder = tmp_path / "D"
    assert invoke(["run", "move", "--duration", "1", "--no-plots", "--out", str(folder)], capsys)[0] == 0
    mission = folder / "mission.yaml"
    text = mission.read_text().replace("duration: 90", "duration: 70")   # the user's edit
    assert text != mission.read_text()
    mission.write_text(text)
    status, _, err = invoke(["run", str(mission), "--duration", "1", "--out", str(folder), "--force"], capsys)
    assert status == 2
    assert_promise(status, err, f"{mission}: --force would remove it, and this command reads it")
    assert mission.read_text() == text
    assert (folder / "metrics.json").exists()   # nothing of the earlier run was touched either


def test_a_run_whose_bodies_overlapped_is_never_a_plain_success(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: robots that collided ran to "completed", exit 0 (a move whose formation is smaller than
    the robots' bodies, with the safety filter off)."""
    data = builtin("move")
    data["mission"]["shape"] = {"p": 0.3, "q": 0.3, "beta": "60deg"}
    data["safety"] = {"enabled": False}
    out = tmp_path / "run"
    status, _, err = invoke(["run", str(write(tmp_path, data)), "--duration", "30", "--no-plots", "--out",
                             str(out)], capsys)
    assert status == 1
    assert "the run completed, but robot bodies overlapped for " in err
    assert err.count("\n") == 1 + err.count("warning:")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["overlap_time"] > 0
    assert metrics["end"]["state"] == "completed"
    assert metrics["end"]["collided"] is True
    assert "robot bodies overlapped" in metrics["end"]["reason"]
    assert "COLLIDED: robot bodies overlapped" in (out / "run.log").read_text()
    status, _, err = invoke(["replay", str(out / "run.mcap"), "--no-plots"], capsys)
    assert status == 1
    assert "robot bodies overlapped" in err
    status, _, _ = invoke(["run", "escort", "--duration", "10", "--no-plots", "--out", str(tmp_path / "ok")],
                          capsys)
    assert status == 0
    assert json.loads((tmp_path / "ok" / "metrics.json").read_text())["end"]["collided"] is False


def test_robots_that_start_on_top_of_each_other_are_refused(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: they validated "ok" and ran with a numpy warning to "completed", min_body_gap −0.52 m."""
    data = builtin("escort")
    first = data["robots"]["initial_poses"][0]
    data["robots"]["initial_poses"][2] = [first[0] + 0.1, first[1], 0.0]
    status, _, err = invoke(["validate", str(write(tmp_path, data))], capsys)
    assert status == 2
    assert_promise(status, err, "robots.initial_poses[2]: expected robots whose bodies do not overlap at the "
                                "start: at least 2 · robots.radius = 0.52 m from robot 1, got 0.1 m from it")


def test_a_pose_list_may_begin_with_a_minus_sign(capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: argparse took ``-1,0,0;...`` for an option."""
    status, out, err = invoke(["kinematics", "--poses", "-1,0,0;1,0,0;0,1,0"], capsys)
    assert (status, err) == (0, "")
    assert "x1          -1.000000 m" in out
    status, out, err = invoke(["kinematics", "--cluster", "-1,0,0,0,0,0,2,2,1.0"], capsys)
    assert (status, err) == (0, "")
    assert "xc          -1.000000 m" in out


def test_a_busy_live_view_port_is_one_line_and_leaves_no_folder(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: once a Foxglove RuntimeError traceback (exit 1), and `run` left an empty --out."""
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = str(busy.getsockname()[1])
        status, _, err = invoke(["run", "escort", "--live", "--port", port, "--out", str(tmp_path / "o")],
                                capsys)
    assert_promise(status, err, f"cannot serve the live view on 127.0.0.1:{port}")
    assert status == 2
    assert not (tmp_path / "o").exists()


def test_a_bridge_log_and_its_mcap_are_never_one_file(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    same = str(tmp_path / "x")
    status, _, err = invoke(["bridge", "escort", "--log", same, "--mcap", str(tmp_path / "." / "x")], capsys)
    assert_promise(status, err, "--log and --mcap name the same file")
    assert status == 2
    assert not Path(same).exists()


def test_a_folder_of_another_kind_of_output_is_refused_even_with_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = tmp_path / "runs"
    one = runs / "one"
    assert invoke(["run", "move", "--duration", "1", "--no-plots", "--out", str(one)], capsys)[0] == 0
    batch = tmp_path / "batch"
    assert invoke(["batch", "move", "--seeds", "1", "--duration", "1", "--out", str(batch)], capsys)[0] == 0
    parent = tmp_path / "parent"
    (parent / "20260101-000000-seed1").mkdir(parents=True)
    (parent / "latest").symlink_to("20260101-000000-seed1")
    for argv, folder, found in ((["run", "move"], batch, "episodes.csv"),
                                (["batch", "move", "--seeds", "1"], runs / "one", "metrics.json"),
                                (["run", "move"], parent, "latest")):
        before = sorted(p.name for p in folder.iterdir())
        status, _, err = invoke([*argv, "--duration", "1", "--out", str(folder), "--force"], capsys)
        assert status == 2
        assert_promise(status, err, f"{folder}: holds another kind of output ({found}")
        assert sorted(p.name for p in folder.iterdir()) == before


@pytest.mark.parametrize("how", ["interrupted", "failed"])
def test_a_run_that_stops_at_the_first_tick_writes_what_it_has(
        how: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from clusterspace.sim import run

    def stop(*args: object) -> None:
        raise KeyboardInterrupt if how == "interrupted" else RuntimeError("a fault of the engine")

    monkeypatch.setattr(run, "draw_noise", stop)
    out = tmp_path / "run"
    status, _, err = invoke(["run", "patrol_hexagon", "--out", str(out)], capsys)
    assert status == (130 if how == "interrupted" else 1)
    assert err.count("\n") == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ticks"] == 0
    assert metrics["end"]["state"] == how
    assert metrics["end"]["reason"].startswith("interrupted (SIGINT) at t = 0.00 s" if how == "interrupted"
                                               else "failed at t = 0.00 s: RuntimeError: a fault of the "
                                                    "engine")
    assert set(metrics["end"]["files"]) == {p.name for p in out.iterdir()}
    assert (out / "trajectory.csv").read_text().count("\n") == 1        # the header
    assert ("INTERRUPTED" if how == "interrupted" else "FAILED") in (out / "run.log").read_text()


def test_an_interrupted_batch_writes_the_episodes_that_completed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from clusterspace.sim import run

    draws = []

    def interrupt_the_second_chunk(*args: object) -> None:
        draws.append(1)
        if len(draws) == 2:      # a 2 s episode is one block of noise: the second chunk's first draw
            raise KeyboardInterrupt
        draw_noise(*args)  # type: ignore[arg-type]

    draw_noise = run.draw_noise
    monkeypatch.setattr(run, "draw_noise", interrupt_the_second_chunk)
    out = tmp_path / "batch"
    status, _, err = invoke(["batch", "escort", "--seeds", "3", "--chunk-size", "1", "--duration", "2",
                             "--out", str(out)], capsys)
    assert status == 130
    assert_promise(1, err, "interrupted (SIGINT) after 1 of 3 episodes")
    assert len((out / "episodes.csv").read_text().splitlines()) == 1 + 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 1
    assert summary["interrupted"] == "interrupted (SIGINT) after 1 of 3 episodes"
    assert "INTERRUPTED" in (out / "summary.txt").read_text()


def test_replay_says_when_a_log_is_truncated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    assert invoke(["run", "escort", "--duration", "30", "--no-plots", "--out", str(run)], capsys)[0] == 0
    log = run / "run.mcap"
    record = {name: (run / name).read_bytes() for name in ("metrics.json", "run.log")}
    status, _, err = invoke(["replay", str(log), "--no-plots"], capsys)          # a complete log: replay/
    assert_promise(status, err)
    assert status == 0
    assert {name: (run / name).read_bytes() for name in record} == record      # the run's record is whole
    replayed = json.loads((run / "replay" / "metrics.json").read_text())
    assert replayed["end"]["files"] == ["mission.yaml", "metrics.json", "run.log"]
    assert f"replayed from {log}" in (run / "replay" / "run.log").read_text()
    assert invoke(["replay", str(log), "--no-plots"], capsys)[0] == 2           # replay/ holds a replay now
    assert invoke(["replay", str(log), "--no-plots", "--force"], capsys)[0] == 0
    status, _, err = invoke(["replay", str(log), "--no-plots", "--out", str(run), "--force"], capsys)
    assert status == 2                                                           # would remove the log read
    assert_promise(status, err, "--force would remove it, and this command reads it")
    assert log.read_bytes()
    data = log.read_bytes()
    for cut, state, where in ((2 * len(data) // 3, "failed", "at t = "),             # in the messages
                              (len(data) - 100, "completed", "after its end record")):  # in the index
        truncated = tmp_path / f"cut{cut}.mcap"
        truncated.write_bytes(data[:cut])
        again = tmp_path / f"r{cut}"
        status, _, err = invoke(["replay", str(truncated), "--no-plots", "--out", str(again)], capsys)
        assert status == 1
        assert_promise(status, err, f"{truncated}: the log is truncated {where}")
        metrics = json.loads((again / "metrics.json").read_text())
        assert metrics["end"]["state"] == state
        assert "truncated" in metrics["end"]["reason"]
        assert (metrics["duration"] < 30.0) == (state == "failed")
    shutil.copy(tmp_path / f"cut{2 * len(data) // 3}.mcap", run / "cut.mcap")
    shutil.rmtree(run / "replay")
    status, _, err = invoke(["replay", str(run / "cut.mcap")], capsys)     # beside, not over the run
    assert status == 1
    assert json.loads((run / "metrics.json").read_text())["duration"] == pytest.approx(30.0)
    assert json.loads((run / "replay" / "metrics.json").read_text())["duration"] < 30.0


def test_replay_refuses_a_damaged_chunk_and_says_a_log_without_ticks_is_a_failed_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: one flipped byte in the zstd chunk replayed with exit 0 and changed metrics (the CRCs were
    not checked); a log cut inside its only chunk, or a run stopped before its first tick, exited 2 "no
    tick messages" (a user's error) instead of 1 (a failed run, as a truncated log)."""
    from clusterspace.io.mcap import RunRecorder

    run = tmp_path / "run"
    assert invoke(["run", "escort", "--duration", "2", "--no-plots", "--out", str(run)], capsys)[0] == 0
    data = (run / "run.mcap").read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0x01                   # inside the one chunk (the index is at the end)
    cases = {"flipped.mcap": (bytes(flipped), "crc validation failed in Chunk"),
             "cut.mcap": (data[:len(data) // 2], "the log is truncated before its first tick")}
    mission = cs.load_mission("escort")
    with RunRecorder(mission, mission.definition(), mcap_path=tmp_path / "stopped.mcap") as recorder:
        recorder.close("interrupted", "interrupted (SIGINT) at t = 0.00 s")
    cases["stopped.mcap"] = ((tmp_path / "stopped.mcap").read_bytes(),
                             "the run interrupted before its first tick: interrupted (SIGINT)")
    for name, (content, reason) in cases.items():
        (tmp_path / name).write_bytes(content)
        status, _, err = invoke(["replay", str(tmp_path / name), "--no-plots", "--out", str(tmp_path / "r")],
                                capsys)
        assert status == 1, (name, err)
        assert_promise(status, err, reason)


def test_replay_writes_the_stored_mission_file_only_when_it_is_the_mission_run(tmp_path: Path) -> None:
    """Issue 28: a log whose stored mission_file differs from its mission (forged, or edited) had the file
    written as the replay's mission.yaml: the mission as run is what a replay must show."""
    from clusterspace.io.mcap import _mission_text
    from clusterspace.io.missions import dump_mission, load_mission, mission_path

    mission = load_mission("escort").replace(seed=7)
    shipped = mission_path("escort").read_text(encoding="utf-8")
    ran = dump_mission(mission)
    assert _mission_text({"mission_file": shipped, "mission_yaml": ran}, mission) == shipped   # its comments
    edited = shipped.replace("duration: 260", "duration: 99")
    assert edited != shipped
    for told in (edited, "type: [", "", "plugins: [x]\n"):
        assert _mission_text({"mission_file": told, "mission_yaml": ran}, mission) == ran


# -- signals (in a subprocess: the command's own handlers; warnings are errors there too) ---------

def _start(argv: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONWARNINGS": "error"}
    return subprocess.Popen([sys.executable, "-W", "error", "-m", "clusterspace", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition: Any, timeout: float, process: subprocess.Popen[str]) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < end, "timed out"
        time.sleep(0.005)


@pytest.mark.slow
def test_sigterm_while_the_run_is_written_leaves_consistent_files_and_exits_143(tmp_path: Path) -> None:
    out = tmp_path / "run"
    p = _start(["run", "escort", "--out", str(out)], tmp_path)
    _wait_for(lambda: any(out.glob(".writing-*/*")) or (out / "trajectory.csv").exists(), 60, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    err = without_compile_notice(err)
    assert p.returncode == 143, err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end"]["state"] == "interrupted"
    assert "SIGTERM" in metrics["end"]["reason"]
    present = {q.name for q in out.iterdir()}
    assert present == set(metrics["end"]["files"])              # no partial file, nothing unlisted
    assert "INTERRUPTED" in (out / "run.log").read_text()


@pytest.mark.slow
def test_ctrl_c_during_the_simulation_exits_130_and_replay_says_the_run_was_interrupted(
        tmp_path: Path) -> None:
    out = tmp_path / "run"
    # The finest physics (100 sub-steps a tick) and a long run make the simulation take long enough (about
    # 15 s on an idle machine) for the signal to come while it runs, after the kernels have loaded (under
    # load that took more than half a second, and an interruption before the first tick leaves no ticks).
    mission = write(tmp_path, changed("patrol_hexagon", "physics_rate", 1000))
    p = _start(["run", str(mission), "--duration", "20000", "--no-plots", "--out", str(out)], tmp_path)
    _wait_for(out.exists, 60, p)       # claimed before the simulation starts
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    err = without_compile_notice(err)
    assert p.returncode == 130, err
    assert err.count("\n") == 1, err
    assert "interrupted (SIGINT) at t = " in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end"]["state"] == "interrupted"
    assert_finite_outputs(out)
    replay = _start(["replay", str(out / "run.mcap"), "--no-plots", "--out", str(tmp_path / "again")],
                    tmp_path)
    _, err = replay.communicate(timeout=60)
    err = without_compile_notice(err)
    assert replay.returncode == 1, err
    assert err.count("\n") == 1
    assert "interrupted (SIGINT)" in err
