"""The run, validate and list commands, in process."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from clusterspace.cli import main
from clusterspace.io.missions import mission_path
from helpers import invoke


def test_run_writes_metrics_trajectory_log_and_figures(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "escort"
    assert main(["run", "escort", "--duration", "50", "--out", str(out), "--seed", "7"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"metrics.json", "trajectory.csv", "run.log", "mission.yaml", "run.mcap", "paths.png",
                     "errors.png"}
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("tracking_rmse_x", "tracking_rmse_y", "tracking_rmse", "measured_tracking_rmse_x",
                "measured_tracking_rmse_y", "orientation_rmse", "shape_rmse", "min_target_distance",
                "min_obstacle_distance", "min_robot_separation", "settling_time"):
        assert key in metrics
    assert set(metrics["shape_rmse"]) == {"p", "q", "beta"}
    assert metrics["seed"] == 7
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("t,status,x1,y1,theta1")
    assert len(lines) == 1 + 501
    assert lines[1].split(",")[1] == "ok"
    stdout = capsys.readouterr().out
    assert stdout.startswith("mission escort (triangle, seed 7): 50.0 s simulated\n")
    rows = {line.split("  ")[2].strip(): line for line in stdout.splitlines() if line.startswith("    ")}
    # Each tracking figure says what it compares: the truth, and what the tracker measured (the paper's).
    assert "  tracking RMSE x / y (centroid − target, after 40 s)" in stdout
    assert f"{metrics['tracking_rmse_x']:.4f} m / {metrics['tracking_rmse_y']:.4f} m" in rows["truth"]
    assert (f"{metrics['measured_tracking_rmse_x']:.4f} m / {metrics['measured_tracking_rmse_y']:.4f} m"
            in rows["measured (as the paper)"])
    assert str(out) in stdout
    assert (out / "mission.yaml").read_text() == mission_path("escort").read_text()


def test_run_without_plots_and_with_animation(tmp_path: Path) -> None:
    assert main(["run", "move", "--duration", "3", "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    assert not (tmp_path / "a" / "paths.png").exists()
    assert main(["run", "move", "--duration", "3", "--out", str(tmp_path / "b"), "--animate"]) == 0
    assert (tmp_path / "b" / "animation.gif").stat().st_size > 0


def test_run_writes_vector_figures(tmp_path: Path) -> None:
    assert main(["run", "move", "--duration", "20", "--out", str(tmp_path), "--format", "pdf"]) == 0
    assert {"paths.pdf", "errors.pdf"} <= {p.name for p in tmp_path.iterdir()}
    assert not (tmp_path / "paths.png").exists()
    assert (tmp_path / "paths.pdf").read_bytes().startswith(b"%PDF")


def test_writing_the_animation_shows_its_progress(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    frames: list[tuple[int, int]] = []
    from clusterspace import viz

    animate = viz.animate

    def slow(*args: object, progress: object = None, **kwargs: object) -> object:
        def record(done: int, total: int) -> None:
            frames.append((done, total))
            time.sleep(1.1 / total)                 # the bar shows after a second
            progress(done, total)                   # type: ignore[operator]
        return animate(*args, progress=record, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(viz, "animate", slow)
    assert main(["run", "move", "--duration", "3", "--out", str(tmp_path), "--animate", "--no-plots"]) == 0
    assert frames[-1] == (frames[-1][1], frames[-1][1])
    assert len(frames) == frames[-1][1]
    err = capsys.readouterr().err
    assert "animation.gif [#########################] 100%" in err


def test_every_run_gets_its_own_folder_and_latest_points_at_the_newest(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", "move", "--duration", "2", "--no-plots"]) == 0
    assert main(["run", "move", "--duration", "2", "--no-plots", "--seed", "3"]) == 0
    runs = sorted(p for p in (tmp_path / "runs" / "move").iterdir() if not p.is_symlink())
    assert len(runs) == 2                                    # nothing replaced
    assert runs[0].name.endswith("-seed1")
    assert runs[1].name.endswith("-seed3")
    assert all((run / "metrics.json").exists() for run in runs)
    latest = tmp_path / "runs" / "move" / "latest"
    assert latest.resolve() == runs[1].resolve()
    assert json.loads((latest / "metrics.json").read_text())["seed"] == 3


def test_a_latest_that_is_not_a_link_is_left_and_said(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 28: a `latest` of the user's (a folder, a file) was left pointing nowhere without a word."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs" / "move" / "latest").mkdir(parents=True)
    (tmp_path / "runs" / "move" / "latest" / "mine.txt").write_text("keep")
    assert main(["run", "move", "--duration", "1", "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "runs/move/latest is not a link (a folder or file of yours?)" in err
    assert (tmp_path / "runs" / "move" / "latest" / "mine.txt").read_text() == "keep"


def test_an_explicit_out_holding_a_run_is_refused_without_force(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", "move", "--duration", "2", "--no-plots", "--out", str(out)]) == 0
    before = (out / "metrics.json").read_bytes()
    capsys.readouterr()
    assert main(["run", "move", "--duration", "3", "--no-plots", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "already holds a run" in err
    assert "--force" in err
    assert (out / "metrics.json").read_bytes() == before     # untouched
    (out / "animation.gif").write_bytes(b"an older run's")
    assert main(["run", "move", "--duration", "3", "--no-plots", "--out", str(out), "--force"]) == 0
    assert json.loads((out / "metrics.json").read_text())["duration"] == pytest.approx(3.0)
    assert not (out / "animation.gif").exists()              # the folder holds one run, not two mixed
    assert not [p for p in out.iterdir() if p.name.startswith(".")]   # no staging left behind


@pytest.mark.parametrize(("text", "message"), [
    ("name: x\nduration: 10\nrobots: {initial_poses: [[0, 0, 0]]}\n", "initial_poses"),
    ("name: x\nduration: -1\n", "duration"),
    ("name: [unclosed\n", "line"),
])
def test_bad_mission_file_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "bad.yaml" in err
    assert message in err
    assert not (tmp_path / "out").exists()


def test_missing_file_and_bad_duration_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(tmp_path / "nope.yaml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:    # a bad flag is argparse's usage error
        main(["run", "escort", "--duration", "0", "--out", str(tmp_path)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --duration: expected a positive number (s), at most 86400, got '0'" in err


def test_an_interrupted_run_writes_partial_results_and_exits_130(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from clusterspace.sim import run

    blocks = []

    def interrupt_the_second_block(*args: object) -> None:  # Ctrl-C after one block of 256 ticks
        blocks.append(1)
        if len(blocks) == 2:
            raise KeyboardInterrupt
        draw_noise(*args)  # type: ignore[arg-type]

    draw_noise = run.draw_noise
    monkeypatch.setattr(run, "draw_noise", interrupt_the_second_block)
    out = tmp_path / "partial"
    status, _, err = invoke(["run", "escort", "--out", str(out)], capsys)   # a compile's notice left out
    assert status == 130
    assert err.count("\n") == 1
    assert "interrupted (SIGINT) at t = 25.60 s" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["failure"] == "interrupted (SIGINT) at t = 25.60 s"
    assert metrics["end"]["state"] == "interrupted"
    assert metrics["end"]["t"] == pytest.approx(25.5)
    assert set(metrics["end"]["files"]) == {p.name for p in out.iterdir()}
    assert "INTERRUPTED" in (out / "run.log").read_text()
    assert len((out / "trajectory.csv").read_text().splitlines()) == 1 + 256


def test_validate_and_run_warn_of_a_frame_on_a_robot_asked_to_escort(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "leader.yaml"
    text = mission_path("escort").read_text()
    path.write_text(text.replace("cluster: triangle", "cluster: triangle_leader"))
    assert main(["validate", str(path), "escort"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].endswith("triangle_leader, 3 robots, 260 s), 1 warning:")
    assert lines[1].startswith("  warning: robot 1 sits at the origin of the triangle_leader cluster's frame")
    assert lines[2].endswith("escort mission 'escort', triangle, 3 robots, 260 s)")   # no warning
    argv = ["run", str(path), "--duration", "5", "--no-plots", "--out", str(tmp_path / "out")]
    status, _, err = invoke(argv, capsys)
    assert status == 0
    assert err.startswith(f"clusterspace: warning: {path}: robot 1 sits at the origin")
    assert err.count("\n") == 1


def test_validate_and_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "escort", "patrol"]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok (") == 2
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    for name in ("escort", "patrol", "oriented_escort", "entrapment", "move"):
        assert any(line.startswith(name + " ") for line in listing.splitlines())
    bad = tmp_path / "m.yaml"
    bad.write_text(mission_path("escort").read_text().replace("max_speed", "max_sped"))
    assert main(["validate", str(bad)]) == 2
    assert "did you mean 'max_speed'" in capsys.readouterr().err


def test_help_lists_commands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in ("kinematics", "run", "validate", "list"):
        assert command in out


def test_batch_help_says_what_vary_and_plot_take(capsys: pytest.CaptureFixture[str]) -> None:
    """`batch --help` names the kinds --vary takes and --plot's default, the metrics of SWEEP_METRICS."""
    from clusterspace.metrics import SWEEP_METRICS

    with pytest.raises(SystemExit) as info:
        main(["batch", "--help"])
    assert info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "a flag (safety.enabled=true,false; also on/off, yes/no, 1/0)" in out
    assert "a choice by name (robots.model=differential_drive,holonomic)" in out
    assert f"Default: those of {', '.join(SWEEP_METRICS)} that vary" in out
