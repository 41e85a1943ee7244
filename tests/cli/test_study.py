"""`clusterspace study safety` in process: its files, and the figure of its hardest episode."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from matplotlib.figure import Figure
from PIL import Image

from clusterspace import viz
from clusterspace.cli import main
from clusterspace.robots import RobotParams
from clusterspace.studies.safety import FIELD, clearance, scenarios


def test_the_hardest_episode_is_titled_and_sized_like_the_other_figures(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """hardest.png is a page wide at the figures' resolution, titled with its episode (group and index, as
    in episodes.csv), its seed and its figures of merit: the episode of the smallest clearance."""
    titles: list[str] = []
    save = viz.save_figure

    def saving(fig: Figure, path: Path) -> Path:
        titles.append(fig.axes[0].get_title())
        return save(fig, path)

    monkeypatch.setattr(viz, "save_figure", saving)
    out = tmp_path / "study"
    assert main(["study", "safety", "--episodes", "4", "--seed", "3", "--out", str(out)]) == 0
    assert "wrote summary.txt, summary.json, episodes.csv, hardest.png" in capsys.readouterr().out
    with Image.open(out / "hardest.png") as png:
        assert png.size[0] == round(viz.style.PAGE * viz.DPI)
        assert png.info["dpi"] == pytest.approx((viz.DPI, viz.DPI), abs=0.01)
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))

    def closest(row: dict[str, str]) -> float:
        """The row's smallest clearance: to the target's region, and to the obstacles' (circles of r)."""
        values = [float(row["min_obstacle_distance"]) - FIELD.avoidance]
        return min(values + ([float(row["target_clearance"])] if row["target_clearance"] else []))

    assert len(rows) == 4
    (title,) = titles
    first, second = title.split("\n")
    group, _, index, _, seed = first.replace(",", "").split()
    row = next(r for r in rows if (r["group"], r["index"], r["seed"]) == (group, index, seed))
    assert first == f"{row['group']} episode {row['index']}, seed {row['seed']}"
    assert second.startswith("min. clearance ")
    assert ", min. body gap " in second
    gap = float(row["min_robot_separation"]) - 2 * RobotParams().radius
    assert second.endswith(f"min. body gap {gap:.3f} m")
    assert float(second.split()[2]) == pytest.approx(closest(row), abs=5e-4)
    assert closest(row) == min(closest(r) for r in rows)   # the smallest of them all


def test_the_clearance_of_an_episode_is_its_closest_region() -> None:
    episode = scenarios(1, 1)[0]
    assert clearance(episode, {"obstacle_clearance": [0.4, 0.2, None], "target_clearance": 0.3}) == 0.2
    assert clearance(episode, {"obstacle_clearance": [0.4], "target_clearance": -0.1}) == -0.1
    assert clearance(episode, {"obstacle_clearance": [], "target_clearance": None}) == float("inf")
