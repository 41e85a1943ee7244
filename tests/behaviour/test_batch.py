"""Monte Carlo batches: equivalence with single runs, parameter grids, executors (threads, processes, a
local Dask cluster), and the `batch` command."""

from __future__ import annotations

import csv
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.cli import main
from clusterspace.io.missions import load_mission
from clusterspace.io.runs import write_batch
from clusterspace.sim.batch import BatchResult, Value, apply_parameters, flatten_metrics, simulate_batch
from helpers import fresh_plugins, write_plugin

MISSION = load_mission("escort").replace(duration=60.0)


def assert_same_metrics(a: dict[str, object], b: dict[str, object]) -> None:
    fa, fb = flatten_metrics(a), flatten_metrics(b)
    assert fa.keys() == fb.keys()
    for key, value in fa.items():
        if isinstance(value, float):
            assert fb[key] == pytest.approx(value, rel=1e-6), key
        else:
            assert fb[key] == value, key


@pytest.fixture(scope="module")
def grid() -> cs.batch.BatchResult:
    return simulate_batch(MISSION, [3, 4, 5], vary={"tracker.latency": [0.0, 0.3],
                                                     "control.position.kp": [0.5, 1.0]}, chunk_size=2)


def test_every_episode_equals_its_single_run(grid: cs.batch.BatchResult) -> None:
    assert len(grid) == 12
    assert grid.seeds == (3, 4, 5) * 4
    assert grid.parameters[4] == {"tracker.latency": 0.0, "control.position.kp": 1.0}
    for i in (0, 4, 7, 11):
        mission = apply_parameters(MISSION, grid.parameters[i])
        single = cs.simulate(mission, seed=grid.seeds[i])
        assert_same_metrics(single.metrics, grid.metrics[i])
    assert grid.results is None  # trajectories are not kept unless asked


def test_varied_parameters_change_the_outcome(grid: cs.batch.BatchResult) -> None:
    table = grid.table()
    slow = table["tracking_rmse"][table["control.position.kp"] == 0.5]
    fast = table["tracking_rmse"][table["control.position.kp"] == 1.0]
    assert not np.allclose(slow, fast)
    assert set(table["tracker.latency"]) == {0.0, 0.3}


def test_table_and_summary(grid: cs.batch.BatchResult) -> None:
    table = grid.table()
    assert table["episode"].tolist() == list(range(12))
    assert "shape_rmse.p" in table
    assert "status_ticks.ok" in table
    values = [m["tracking_rmse_x"] for m in grid.metrics]
    stats = grid.summary()["metrics"]["tracking_rmse_x"]
    assert stats["mean"] == pytest.approx(float(np.mean(values)))
    assert stats["std"] == pytest.approx(float(np.std(values, ddof=1)))
    assert stats["p50"] == pytest.approx(float(np.median(values)))
    assert stats["min"] <= stats["p5"] <= stats["p50"] <= stats["p95"] <= stats["max"]
    assert grid.summary()["failures"] == 0


def test_summary_per_grid_point(grid: cs.batch.BatchResult) -> None:
    """A sweep is summarised per grid point (in grid order), each from its own episodes only."""
    summary = grid.summary()
    assert summary["varied"] == ["tracker.latency", "control.position.kp"] == list(grid.varied)
    points = summary["points"]
    assert [p["parameters"] for p in points] == grid.points() == [
        {"tracker.latency": lat, "control.position.kp": kp} for lat in (0.0, 0.3) for kp in (0.5, 1.0)]
    for point in points:
        mine = [m["tracking_rmse"] for m, p in zip(grid.metrics, grid.parameters, strict=True)
                if p == point["parameters"]]
        assert point["episodes"] == len(mine) == 3
        assert point["metrics"]["tracking_rmse"]["mean"] == pytest.approx(float(np.mean(mine)))
        assert point["metrics"]["tracking_rmse"]["max"] == max(mine)
    assert len({p["metrics"]["tracking_rmse"]["mean"] for p in points}) == 4   # not one pooled figure
    assert "points" not in simulate_batch(MISSION, 2, duration=5.0).summary()   # nothing varied


def test_chunking_and_executors_do_not_change_results() -> None:
    seeds = [0, 1, 2, 3]
    local = simulate_batch(MISSION, seeds, duration=20.0, chunk_size=100)
    with ThreadPoolExecutor(2) as pool:
        threaded = simulate_batch(MISSION, seeds, duration=20.0, chunk_size=1, executor=pool)
    with ProcessPoolExecutor(2) as pool:
        processes = simulate_batch(MISSION, seeds, duration=20.0, chunk_size=2, executor=pool)
    for other in (threaded, processes):
        for a, b in zip(local.metrics, other.metrics, strict=True):
            assert_same_metrics(a, b)


def test_on_a_local_dask_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    seeds = [7, 8, 9]
    local = simulate_batch(MISSION, seeds, duration=15.0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1") as cluster, \
            distributed.Client(cluster) as client:
        remote = simulate_batch(MISSION, seeds, duration=15.0, chunk_size=1, executor=client.get_executor())
    for a, b in zip(local.metrics, remote.metrics, strict=True):
        assert_same_metrics(a, b)


PLUGIN_MISSION = """
name: plugin_escort
duration: 10
plugins: [pair_plugin.py]
cluster: plugin_pair
robots:
  initial_poses: [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
target:
  waypoints: [[0.0, 0.0], [3.0, 1.0]]
  speed: 0.2
mission:
  type: escort
  shape: {d: 2.0}
"""


def test_dask_workers_import_the_missions_plugins(tmp_path: Path) -> None:
    """A worker is a process of its own: it registers the mission's user cluster by importing the
    mission's plugin (each import writes its process id), and runs the same episodes."""
    distributed = pytest.importorskip("distributed")
    imported = tmp_path / "imported.txt"
    write_plugin(tmp_path, extra=f"\nwith open({str(imported)!r}, 'a') as log:\n"
                                 "    import os\n    log.write(f'{os.getpid()}\\n')\n")
    (tmp_path / "mission.yaml").write_text(PLUGIN_MISSION)
    with fresh_plugins(tmp_path):
        mission = load_mission(tmp_path / "mission.yaml")
        local = simulate_batch(mission, [1, 2], duration=5.0)
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None, host="127.0.0.1") as cluster, \
                distributed.Client(cluster) as client:
            remote = simulate_batch(mission, [1, 2], duration=5.0, chunk_size=1,
                                    executor=client.get_executor())
    for a, b in zip(local.metrics, remote.metrics, strict=True):
        assert_same_metrics(a, b)
    pids = {int(line) for line in imported.read_text().split()}
    assert os.getpid() in pids
    assert len(pids - {os.getpid()}) >= 1   # a worker imported the plugin itself


def test_initial_jitter_moves_the_start_per_episode() -> None:
    batch = simulate_batch(MISSION, [1, 2], vary={"initial_jitter": [0.5]}, duration=10.0,
                           keep_trajectories=True)
    assert batch.results is not None
    starts = [r.robots[0] for r in batch.results]
    assert not np.allclose(starts[0], starts[1])
    base = np.asarray(MISSION.initial_poses).reshape(-1)
    assert 0 < np.abs(starts[0] - base).max() < 3.0
    assert np.array_equal(starts[0][2::3], base[2::3])      # yaws are not jittered


@pytest.mark.parametrize(("vary", "message"), [
    ({"tracker.latenzy": [0.1]}, "TrackerParams has no field 'latenzy'"),
    ({"name": ["x"]}, "only numbers, flags and choices can be varied \\(it is a text\\)"),
    ({"mission.shape": [1.0]}, "it is a section"),
    ({"avoidance.gain": [1.0]}, "it is a list of values"),
    ({"tracker.latency": []}, "at least one value"),
    ({"safety.enabled": [1]}, "vary 'safety.enabled': expected true or false, got 1"),
    ({"robots.model": ["tank"]},
     "vary 'robots.model': expected one of differential_drive, holonomic, got 'tank'"),
    ({"tracker.latency": ["0.1"]}, "vary 'tracker.latency': expected a non-negative number"),
    # issue 28: seeds varied ran seeds 0…N−1 at every point and recorded the varied value as the seed
    ({"seed": [5, 6]}, "cannot vary 'seed': the seeds are the batch's own axis"),
    # issue 28: accepted, and did nothing
    ({"mission.rate": [0.1]}, "cannot vary 'mission.rate': an escort mission does not use it \\(only patrol"),
    ({"metrics.transient": [500.0]}, "metrics.transient: expected less than the duration"),
])
def test_bad_variations_are_explained(vary: dict[str, list[float]], message: str) -> None:
    with pytest.raises((KeyError, ValueError), match=message):
        simulate_batch(MISSION, 2, vary=vary, duration=1.0)


def test_seeds_and_durations_are_checked_as_in_a_mission_file_and_kept_exact(tmp_path: Path) -> None:
    """Issue 28: ``seeds="12"`` ran seeds 1 and 2, ``duration=-1`` ran no tick, NaN and "5" failed in
    numpy, and the seed column went through float64 (2⁵³ + 1 written as 2⁵³, 2⁶³ − 1 as −2⁶³)."""
    for seeds, field in (("12", "seeds"), (3.0, "seeds"), (True, "seeds"), ([1.5], "seed"), ([-1], "seed"),
                         ([2**63], "seed")):
        with pytest.raises(ValueError, match=f"^{field}: expected"):
            simulate_batch(MISSION, seeds, duration=0.1)   # type: ignore[arg-type]
    for duration in (-1.0, math.nan, "5", 86401.0, 0.0):
        with pytest.raises(ValueError, match=r"^duration: expected a positive number"):
            simulate_batch(MISSION, 1, duration=duration)   # type: ignore[arg-type]
        with pytest.raises(ValueError, match=r"^duration: expected a positive number"):
            cs.simulate(MISSION, duration=duration)         # type: ignore[arg-type]
    big = [2**63 - 1, 2**53 + 1]
    batch = simulate_batch(MISSION, big, duration=0.2)
    assert batch.table()["seed"].tolist() == big
    write_batch(batch, tmp_path / "b")
    with (tmp_path / "b" / "episodes.csv").open() as fh:
        assert [int(row["seed"]) for row in csv.DictReader(fh)] == big


def test_a_batch_stopped_before_its_first_episode_has_an_empty_table() -> None:
    """Issue 28: Ctrl-C inside the first chunk printed "error: episode" (the table had no episode column)."""
    empty = BatchResult(MISSION, (), (), (), interrupted="interrupted (SIGINT) after 0 of 3 episodes")
    table = empty.table()
    assert table["episode"].shape == table["seed"].shape == (0,)
    summary = empty.summary()
    assert (summary["episodes"], summary["failures"]) == (0, 0)


def test_a_variation_the_mission_rejects_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="position_noise"):
        simulate_batch(MISSION, 1, vary={"tracker.position_noise": [-1.0]}, duration=1.0)


def test_batch_command_writes_the_table_and_summary(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mc"
    assert main(["batch", "escort", "--seeds", "3", "--vary", "tracker.position_noise=0.02,0.1",
                 "--duration", "50", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"episodes.csv", "summary.json", "summary.txt", "episodes.parquet"} <= names
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    assert {r["tracker.position_noise"] for r in rows} == {"0.02", "0.1"}
    assert [r["seed"] for r in rows] == ["0", "1", "2"] * 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 6
    assert summary["failures"] == 0
    noisy = [float(r["measured_tracking_rmse_x"]) for r in rows if r["tracker.position_noise"] == "0.1"]
    quiet = [float(r["measured_tracking_rmse_x"]) for r in rows if r["tracker.position_noise"] == "0.02"]
    assert min(noisy) > max(quiet)
    import pyarrow.parquet as pq

    parquet = pq.read_table(out / "episodes.parquet")
    assert parquet.num_rows == 6
    assert parquet.column("tracking_rmse_x").to_pylist() == pytest.approx(
        [float(r["tracking_rmse_x"]) for r in rows])
    printed = capsys.readouterr().out.splitlines()
    assert "6 episodes" in printed[0]
    # One row per grid point on the terminal, with that point's own figures.
    header = printed[1].split()
    assert header[:3] == ["tracker.position_noise", "tracking_rmse", "tracking_rmse"]
    assert printed[2].split()[:2] == ["mean", "(m)"]
    by_noise = {float(line.split()[0]): line.split() for line in printed[3:5]}
    assert set(by_noise) == {0.02, 0.1}
    for noise, cells in by_noise.items():
        point = next(p for p in summary["points"] if p["parameters"] == {"tracker.position_noise": noise})
        assert float(cells[1]) == pytest.approx(point["metrics"]["tracking_rmse"]["mean"], rel=1e-3)
        assert cells[-2:] == ["3", "0"]           # episodes, failures
    text = (out / "summary.txt").read_text()
    assert "tracker.position_noise = 0.02: 3 episodes, 0 failed" in text
    assert "tracker.position_noise = 0.1: 3 episodes, 0 failed" in text
    assert "sweep.png" in names


@pytest.mark.parametrize(("argv", "message"), [
    (["batch", "escort", "--seeds", "2", "--first-seed", "9223372036854775807"], "--first-seed + --seeds"),
    (["batch", "escort", "--seeds", "2", "--vary", "tracker.latency"], "KEY=V1,V2"),
    (["batch", "escort", "--seeds", "2", "--vary", "tracker.latency=a,b"],
     "--vary tracker.latency=a: expected a non-negative number (s), at most 5, got 'a'"),
    (["batch", "escort", "--seeds", "1", "--vary", "tracker.rate=1e308"],
     "--vary tracker.rate=1e308: expected a positive number (Hz), at least 0.1 and at most 1000, "
     "got '1e308'"),
    (["batch", "escort", "--seeds", "1", "--vary", "physics_rate=1"],
     "--vary physics_rate=1: physics_rate: expected at least the tracker rate"),
    (["batch", "escort", "--seeds", "1", "--vary", "initial_jitter=nan"],
     "--vary initial_jitter=nan: expected a non-negative number (m)"),
    (["batch", "escort", "--seeds", "2", "--vary", "tracker.rat=1"], "no field 'rat'"),
    (["batch", "escort", "--seeds", "2", "--vary", "safety.enabled=true,maybe"],
     "--vary safety.enabled=maybe: expected true or false, got 'maybe'"),
    (["batch", "escort", "--seeds", "2", "--vary", "robots.model=holonomc"],
     "--vary robots.model=holonomc: expected one of differential_drive, holonomic, got 'holonomc' "
     "(did you mean 'holonomic'?)"),
    (["batch", "escort", "--seeds", "2", "--vary", "mission.type=patrol"],   # the mission's rules too
     "--vary mission.type=patrol: "),
    (["batch", "escort", "--seeds", "2", "--vary", "name=a,b"],
     "--vary name: cannot vary 'name': only numbers, flags and choices can be varied (it is a text)"),
    (["batch", "escort", "--seeds", "2", "--vary", "tracker.latency=0,0.1", "--plot", "tracking"],
     "--plot: unknown metric 'tracking' (did you mean 'tracking_rmse'?); expected one of duration, ticks,"),
    (["batch", "escort", "--seeds", "2", "--plot", "tracking_rmse"],
     "--plot: the sweep's figure shows metrics against a varied parameter; give --vary"),
])
def test_batch_command_errors_are_one_line(argv: list[str], message: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_a_flag_and_a_choice_vary_from_python() -> None:
    """`vary` takes a flag and a choice: each episode is the single run of the mission with those values,
    and the table, the grid points and the summary keep them as they are (not as numbers)."""
    vary: dict[str, list[Value]] = {"safety.enabled": [True, False],
                                  "robots.model": ["holonomic", "differential_drive"]}
    batch = simulate_batch(MISSION, [1, 2], vary=vary, duration=20.0)
    assert len(batch) == 8
    assert batch.parameters[2] == {"safety.enabled": True, "robots.model": "differential_drive"}
    for i in (2, 5):
        mission = apply_parameters(MISSION, batch.parameters[i])
        assert mission.safety.enabled is batch.parameters[i]["safety.enabled"]
        assert mission.robots.model == batch.parameters[i]["robots.model"]
        single = cs.simulate(mission, seed=batch.seeds[i], duration=20.0)
        assert_same_metrics(single.metrics, batch.metrics[i])
    table = batch.table()
    assert table["safety.enabled"].dtype == bool
    assert table["safety.enabled"].tolist() == [True] * 4 + [False] * 4
    assert table["robots.model"].tolist() == ["holonomic"] * 2 + ["differential_drive"] * 2 + [
        "holonomic"] * 2 + ["differential_drive"] * 2
    points = batch.summary()["points"]
    assert [p["parameters"] for p in points] == [{"safety.enabled": e, "robots.model": m}
                                                 for e in (True, False)
                                                 for m in ("holonomic", "differential_drive")]
    assert all(p["episodes"] == 2 for p in points)
    # The filter changes a differential-drive escort's commands: the on and off points differ.
    on, off = (p["metrics"]["min_robot_separation"]["mean"] for p in (points[1], points[3]))
    assert on != off


def test_a_flag_and_a_choice_vary_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """`--vary safety.enabled=1,off --vary robots.model=...` (the words of a flag, a choice by name) and
    `--plot`: episodes.csv and summary.json write the values by name, the terminal table and summary.txt
    too, and sweep.png has the chosen metrics' panels."""
    from clusterspace import viz

    drawn: list[tuple[str, ...] | None] = []
    plot = viz.plot_sweep_metrics

    def recording(batch: cs.BatchResult, metrics: tuple[str, ...] | None = None) -> object:
        drawn.append(metrics)
        figure = plot(batch, metrics)
        drawn.append(tuple(ax.get_ylabel() for ax in figure.axes if ax.get_visible()))
        return figure

    monkeypatch.setattr(viz, "plot_sweep_metrics", recording)
    out = tmp_path / "flag"
    assert main(["batch", "escort", "--seeds", "2", "--duration", "20", "--vary", "safety.enabled=1,off",
                 "--vary", "robots.model=differential_drive,holonomic",
                 "--plot", "min_body_gap,tracking_rmse", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[1].split()[:2] == ["safety.enabled", "robots.model"]
    assert [line.split()[:2] for line in printed[3:7]] == [
        ["true", "differential_drive"], ["true", "holonomic"], ["false", "differential_drive"],
        ["false", "holonomic"]]
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["safety.enabled"], r["robots.model"]) for r in rows[::2]] == [
        ("true", "differential_drive"), ("true", "holonomic"), ("false", "differential_drive"),
        ("false", "holonomic")]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["points"][2]["parameters"] == {"safety.enabled": False,
                                                  "robots.model": "differential_drive"}
    assert "safety.enabled = false, robots.model = holonomic: 2 episodes, 0 failed" in (
        out / "summary.txt").read_text()
    import pyarrow.parquet as pq

    parquet = pq.read_table(out / "episodes.parquet")
    assert parquet.column("safety.enabled").to_pylist() == [True] * 4 + [False] * 4
    assert parquet.column("robots.model").to_pylist()[:4] == ["differential_drive"] * 2 + ["holonomic"] * 2
    assert drawn == [("min_body_gap", "tracking_rmse"), ("min. body gap (m)", "tracking RMSE (m)")]
    assert (out / "sweep.png").stat().st_size > 0


def test_a_bad_flag_reads_as_in_a_mission_file(capsys: pytest.CaptureFixture[str]) -> None:
    """The words of a bad value are those of a mission file with the same value."""
    from clusterspace.errors import MissionError
    from clusterspace.io.missions import mission_path, parse_mission

    text = mission_path("escort").read_text().replace("seed: 1\n", "seed: 1\nsafety: {enabled: maybe}\n")
    with pytest.raises(MissionError) as raised:
        parse_mission(text, source="bad.yaml")
    expected = str(raised.value).split("safety.enabled: ")[1]
    assert expected == "expected true or false, got 'maybe'"
    assert main(["batch", "escort", "--seeds", "1", "--vary", "safety.enabled=maybe"]) == 2
    assert capsys.readouterr().err.strip().endswith(f"--vary safety.enabled=maybe: {expected}")


def test_the_python_example_in_docs_batch_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/batch.md's Python block, with 2 seeds instead of 200 and a 45 s mission."""
    import re

    text = (Path(__file__).resolve().parents[2] / "docs" / "batch.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)  # type: ignore[union-attr]
    assert "cs.simulate_batch(mission, 200," in code
    load = cs.load_mission
    monkeypatch.setattr(cs, "load_mission", lambda name: load(name).replace(duration=45.0))
    namespace: dict[str, object] = {}
    exec(code.replace("200", "2"), namespace)
    batch = namespace["batch"]
    assert isinstance(batch, cs.BatchResult)
    assert len(batch) == 8
