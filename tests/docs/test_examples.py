"""Every shipped example runs headless and writes what it says."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_avoidance_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = runpy.run_path(str(EXAMPLES / "avoidance_figures.py"))
    written = module["main"](tmp_path)
    assert [p.name for p in written] == ["avoidance_field.png", "obstacle_paths.png",
                                         "obstacle_split_paths.png"]
    assert all(p.stat().st_size > 10_000 for p in written)
    assert "obstacle_split: final position error" in capsys.readouterr().out


def test_monte_carlo_example_on_a_small_grid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = runpy.run_path(str(EXAMPLES / "monte_carlo.py"))
    written = module["main"](tmp_path, 2, noise=[0.02, 0.2], latency=[0.0, 0.4], duration=60.0)
    assert [p.name for p in written] == ["monte_carlo.png", "monte_carlo.csv"]
    lines = (tmp_path / "monte_carlo.csv").read_text().splitlines()
    assert len(lines) == 1 + 4
    rmse = {tuple(line.split(",")[:2]): float(line.split(",")[3]) for line in lines[1:]}
    assert rmse[("0.2", "0.4")] > rmse[("0.02", "0")]    # more noise and latency track worse
    assert "8 episodes" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["avoidance_figures.py", "monte_carlo.py"])
def test_examples_write_outside_the_committed_figures_by_default(name: str) -> None:
    default = Path(runpy.run_path(str(EXAMPLES / name))["DEFAULT_OUT"])
    assert default.parts[0] == "runs"           # ignored by git, like a run's results
    assert "docs" not in default.parts
