"""Make the figures of docs/avoidance.md: the field around an elliptical obstacle, and the paper's
Fig. 3 and Fig. 4 scenarios (built-in missions ``obstacle`` and ``obstacle_split``).

Run: ``.venv/bin/python examples/avoidance_figures.py [OUTDIR]`` (default ``docs/figures``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import clusterspace as cs
from clusterspace import viz
from clusterspace.avoidance import ObstacleField


def main(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig = viz.plot_field(ObstacleField(detection=1.5, avoidance=0.5, nu=1.0, xi=1.2))
    fig.savefig(out / "avoidance_field.png", dpi=120)
    written.append(out / "avoidance_field.png")
    for name in ("obstacle", "obstacle_split"):
        result = cs.simulate(cs.load_mission(name))
        path = out / f"{name}_paths.png"
        viz.plot_paths(result).savefig(path, dpi=120)
        written.append(path)
        m = result.metrics
        print(f"{name}: final position error {m['final_position_error']:.3f} m, obstacle clearance "
              f"{m['obstacle_clearance'][0]:.3f} m, deformed {m['deformed_time']:.1f} s, "
              f"recovered in {m['recovery_time']:.1f} s")
    return written


if __name__ == "__main__":
    for path in main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/figures")):
        print(f"wrote {path}")
