"""Make the figures of docs/avoidance.md: the field around an elliptical obstacle, and the paper's
Fig. 3 and Fig. 4 scenarios (built-in missions ``obstacle`` and ``obstacle_split``).

Run: ``.venv/bin/python examples/avoidance_figures.py [OUTDIR]`` (default ``runs/avoidance_figures``;
``docs/figures`` regenerates the committed figures).
"""

from __future__ import annotations

import sys
from pathlib import Path

import clusterspace as cs
from clusterspace import viz
from clusterspace.avoidance import ObstacleField

#: Where the figures go without an OUTDIR: not the committed docs/figures/.
DEFAULT_OUT = Path("runs/avoidance_figures")


def main(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig = viz.plot_field(ObstacleField(detection=1.5, avoidance=0.5, nu=1.0, xi=1.2))
    written.append(viz.save_figure(fig, out / "avoidance_field.png"))
    for name in ("obstacle", "obstacle_split"):
        result = cs.simulate(cs.load_mission(name))
        written.append(viz.save_figure(viz.plot_paths(result), out / f"{name}_paths.png"))
        m = result.metrics
        print(f"{name}: final position error {m['final_position_error']:.3f} m, obstacle clearance "
              f"{m['obstacle_clearance'][0]:.3f} m, deformed {m['deformed_time']:.1f} s, "
              f"recovered in {m['recovery_time']:.1f} s")
    return written


if __name__ == "__main__":
    for path in main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT):
        print(f"wrote {path}")
