"""The command line, in process: output, and one-line errors with exit status 2."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from clusterspace.cli import main


def test_kinematics_from_poses_prints_named_variables(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["kinematics", "--poses", "0,1.1547005,0; -1,-0.5773503,0; 1,-0.5773503,90deg"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  ")}
    assert float(lines["p"][0]) == pytest.approx(2.0, abs=1e-6)
    assert lines["p"][1] == "m"
    assert float(lines["beta"][0]) == pytest.approx(1.047198, abs=1e-6)
    assert lines["phi3"][-2] == "90.000"
    assert "condition number" in out


def test_kinematics_from_cluster_inverts(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["kinematics", "--cluster", "1,2,0,0,0,0,2,2,60deg"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  ")}
    assert float(lines["x1"][0]) == pytest.approx(1.0)
    assert float(lines["y1"][0]) == pytest.approx(2 + 2 / 3**0.5, abs=1e-6)


@pytest.mark.parametrize(("argv", "message"), [
    (["kinematics", "--poses", "0,0,0;1,1"],
     "--poses needs 9 comma- or semicolon-separated numbers (x1, y1, theta1, x2, y2, theta2, x3, y3, "
     "theta3), got 5"),
    (["kinematics", "--cluster-name", "square", "--cluster", "0,0,0,0,0,0,0,0,0"],
     "--cluster needs 12 comma- or semicolon-separated numbers (xc, yc, thetac, phi1, phi2, phi3, phi4, r1, "
     "r2, a2, r3, a3), got 9"),
    (["kinematics", "--cluster-name", "polygon", "--robots", "5", "--cluster", "0"],
     "--cluster needs 15 comma- or semicolon-separated numbers (xc, yc, thetac, phi1, phi2, phi3, phi4, "
     "phi5, r1, r2, a2, r3, a3, r4, a4), got 1"),
    (["kinematics", "--poses", "0,0,0;0,0,0;1,1,0"], "singular triangle configuration: p = 0"),
    (["kinematics", "--poses", "0,0,0;a,0,0;1,1,0"], "--poses: x2 = 'a' is not a number (m)"),
    (["kinematics", "--cluster", "0,0,0,0,0,0,2,2,sixty"], "--cluster: beta: expected an angle"),
    (["kinematics", "--cluster", "0,0,0,0,0,0,2,2,180deg"], "robot 1 at the centroid"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1
    assert "Traceback" not in err


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as excinfo:
        main(["kinematics"])
    assert excinfo.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_compile_warms_the_kernel_cache_once(capsys: pytest.CaptureFixture[str]) -> None:
    from clusterspace._jit import JIT, needs_compile

    assert main(["compile"]) == 0
    first = capsys.readouterr().out
    if not JIT:
        assert "nothing to compile" in first
        return
    assert re.search(r"compiled the (simulation|controller|simulation and controller) kernels in", first) \
        or "compiled already" in first
    # what `run` and `batch`, and `bridge`, ask before they say "compiling"
    assert not needs_compile("simulation")
    assert not needs_compile("controller")
    assert main(["compile"]) == 0
    assert "the simulation and controller kernels are compiled already" in capsys.readouterr().out


def test_a_live_loop_says_when_it_compiles_the_controller_first(monkeypatch: pytest.MonkeyPatch,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    import clusterspace._jit as jit
    from clusterspace.console import controller_kernels
    from clusterspace.io.missions import load_mission

    marked: list[str] = []
    monkeypatch.setattr(jit, "needs_compile", lambda name: name not in marked)
    monkeypatch.setattr(jit, "mark_compiled", marked.append)
    controller_kernels(load_mission("escort"))
    assert capsys.readouterr().err == ("clusterspace: compiling the controller kernels for this installation "
                                       "(once; about a minute) ...\n")
    assert marked == ["controller"]
    controller_kernels(load_mission("patrol"))                 # compiled: nothing said
    assert capsys.readouterr().err == ""


def test_show_prints_a_mission_file_to_start_from(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from clusterspace.io.missions import load_mission, mission_path

    assert main(["show", "patrol"]) == 0
    text = capsys.readouterr().out
    assert text == mission_path("patrol").read_text()   # as shipped, comments and all
    (tmp_path / "mine.yaml").write_text(text)
    assert main(["show", "patrol", "--all"]) == 0
    full = capsys.readouterr().out
    assert "physics_rate: 100.0" in full   # the defaults filled in
    assert "safety:" in full
    (tmp_path / "full.yaml").write_text(full)
    base = load_mission("patrol")
    for name in ("mine.yaml", "full.yaml"):
        assert load_mission(tmp_path / name).replace(source=base.source) == base
    assert main(["show", "no_such_mission"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("clusterspace: error: no_such_mission: no built-in mission of that name")
    assert err.count("\n") == 1
