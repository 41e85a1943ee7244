"""Every shipped example runs headless and writes what it says."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_avoidance_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = runpy.run_path(str(EXAMPLES / "avoidance_figures.py"))
    written = module["main"](tmp_path)
    assert [p.name for p in written] == ["avoidance_field.png", "obstacle_paths.png",
                                         "obstacle_split_paths.png"]
    assert all(p.stat().st_size > 10_000 for p in written)
    assert "obstacle_split: final position error" in capsys.readouterr().out
