"""The recorded channels: one table (clusterspace.channels) that the loop's record, the result, the live rows,
the controller's row, run.mcap and trajectory.csv all follow."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.channels import CHANNELS, by_name, columns, empty_row, shape
from clusterspace.io.mcap import TICK_SCHEMA, read_mcap, write_mcap
from clusterspace.sim import loop
from clusterspace.sim.live import LiveSession


def test_every_channel_is_in_the_result_the_record_the_rows_and_the_log(tmp_path: Path) -> None:
    mission = cs.load_mission("obstacle")
    result = cs.simulate(mission, duration=1.0)
    d, n, k = result.definition, result.n_robots, len(mission.obstacles)
    recorded = loop.named(loop.record_arrays(1, 2, n, k), n, k)
    session = LiveSession(mission)
    row = session.step()
    controller = cs.ClusterController(mission)
    controller.step(0.0, np.asarray(mission.initial_poses), None, np.zeros((k, 2)))
    live = controller.row(0.0, np.asarray(mission.initial_poses), None, np.zeros((k, 2)))
    for channel in CHANNELS:
        size = shape(channel, n, k)
        assert getattr(result, channel.name).shape == (len(result.t), *size), channel.name
        assert np.shape(row[channel.name]) == size, channel.name
        assert np.shape(live[channel.name]) == size, channel.name
        assert channel.name in TICK_SCHEMA["properties"], channel.name
        assert (channel.name in recorded) == (channel.source != "derived"), channel.name
    assert set(row) == set(live) == {"t", *(c.name for c in CHANNELS)}
    log = write_mcap(result, tmp_path / "run.mcap")
    replayed, _ = read_mcap(log)
    for channel in CHANNELS:
        np.testing.assert_array_equal(getattr(replayed, channel.name), getattr(result, channel.name))
    assert columns(d)[:3] == ["t", "status", "x1"]
    assert len(columns(d)) == 1 + sum(len(c.columns) * (n if c.per == "robot" else len(d.variables)
                                                        if c.per == "variable" else 1)
                                      for c in CHANNELS if c.csv)


def test_a_log_whose_channels_are_unknown_at_some_ticks_replays_them_as_unknown(tmp_path: Path) -> None:
    """A bridge logs ``condition`` null while the configuration is singular, and the obstacles only when it
    has them: each tick's value keeps its channel's shape, given or not."""
    result = cs.simulate(cs.load_mission("obstacle"), duration=0.5)
    channels = dict(result.channels)
    channels["condition"] = channels["condition"].copy()
    channels["condition"][1] = np.nan                     # written as null
    channels["obstacles"] = channels["obstacles"].copy()
    channels["obstacles"][2] = np.nan
    gappy = cs.SimResult(mission=result.mission, definition=result.definition, t=result.t, metrics={},
                         **channels)
    replayed, _ = read_mcap(write_mcap(gappy, tmp_path / "run.mcap"))
    np.testing.assert_array_equal(replayed.condition, gappy.condition)
    np.testing.assert_array_equal(replayed.obstacles, gappy.obstacles)


def test_a_result_fills_a_channel_left_out_as_unknown_and_refuses_another_name() -> None:
    base = cs.simulate(cs.load_mission("escort"), duration=0.5)
    kept = {name: values for name, values in base.channels.items() if name != "safety_change"}
    result = cs.SimResult(mission=base.mission, definition=base.definition, t=base.t, metrics={}, **kept)
    assert np.all(result.safety_change == by_name("safety_change").unknown)
    assert np.all(np.isnan(cs.SimResult(mission=base.mission, definition=base.definition, t=base.t,
                                        metrics={}).desired))
    with pytest.raises(TypeError, match="no channel 'robot'"):
        cs.SimResult(mission=base.mission, definition=base.definition, t=base.t, metrics={},
                     robot=base.robots)
    with pytest.raises(KeyError, match="no recorded channel 'robot'"):
        by_name("robot")
    assert empty_row(3, 0)["status"] == 0


def test_a_channel_added_to_the_table_reaches_every_record(tmp_path: Path) -> None:
    """docs/architecture.md's example: one row in a copy of the table records the PID's command."""
    package = Path(cs.__file__).parent
    copy = tmp_path / "clusterspace"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    table = (copy / "channels.py").read_text()
    row = ('    Channel("cluster_command", ("3n",), "float", "m/s or rad/s", "the PID\'s cluster velocity '
           'command",\n            field="command", columns=("command_{v}",), per="variable"),\n')
    marker = "CHANNELS: tuple[Channel, ...] = (\n"
    assert marker in table
    (copy / "channels.py").write_text(table.replace(marker, marker + row))
    script = textwrap.dedent(f"""
        import numpy as np
        import clusterspace as cs
        from pathlib import Path
        from clusterspace.io.mcap import read_mcap, write_mcap
        from clusterspace.io.runs import write_trajectory
        from clusterspace.sim.live import LiveSession
        assert cs.__file__.startswith({str(copy)!r})
        mission = cs.load_mission("move")
        result = cs.simulate(mission, duration=0.3)
        assert result.cluster_command.shape == (4, 9) and np.any(result.cluster_command != 0)
        replayed, _ = read_mcap(write_mcap(result, Path({str(tmp_path / "run.mcap")!r})))
        np.testing.assert_array_equal(replayed.cluster_command, result.cluster_command)
        header = write_trajectory(result, Path({str(tmp_path / "t.csv")!r})).read_text().splitlines()[0]
        assert "command_xc" in header.split(","), header
        row = LiveSession(mission).step()
        np.testing.assert_array_equal(row["cluster_command"], result.cluster_command[0])
        print("ok")
    """)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "CLUSTERSPACE_JIT": "0"}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "ok"
