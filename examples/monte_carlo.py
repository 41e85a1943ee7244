"""Robustness of escort tracking to tracker noise and latency: a Monte Carlo study.

For every combination of tracker position noise (0.01-0.2 m) and latency (0-0.5 s) it runs the built-in
``escort`` mission with 200 seeds, and plots the mean true tracking RMSE (after the transient) with the
5-95 % band of the episodes. Writes ``monte_carlo.png`` and ``monte_carlo.csv`` (one row per point).

Run: ``.venv/bin/python examples/monte_carlo.py [OUTDIR] [--seeds N]`` (default ``runs/monte_carlo`` and
200 seeds; ``docs/figures`` regenerates the committed figure and table of ``docs/batch.md``).
The same study from the shell::

    clusterspace batch escort --seeds 200 --vary tracker.position_noise=0.01,0.05,0.1,0.15,0.2 \\
        --vary tracker.latency=0,0.1,0.2,0.3,0.4,0.5
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import clusterspace as cs
from clusterspace import viz
from clusterspace.sim.batch import BatchResult, simulate_batch

NOISE = [0.01, 0.05, 0.1, 0.15, 0.2]        # m, 1 sigma
LATENCY = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]    # s
#: Where the figure and table go without an OUTDIR: not the committed docs/figures/.
DEFAULT_OUT = Path("runs/monte_carlo")


def study(seeds: int, noise: list[float] = NOISE, latency: list[float] = LATENCY,
          duration: float | None = None) -> BatchResult:
    return simulate_batch(cs.load_mission("escort"), seeds, duration=duration,
                          vary={"tracker.position_noise": noise, "tracker.latency": latency})


def main(out: Path, seeds: int = 200, **kwargs: object) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    batch = study(seeds, **kwargs)  # type: ignore[arg-type]
    elapsed = time.perf_counter() - start
    fig = viz.plot_sweep(batch, "tracking_rmse", "tracker.latency", "tracker.position_noise",
                         xlabel="tracker latency (s)", ylabel="true tracking RMSE (m)",
                         series_label="tracker position noise, 1σ (m)")
    viz.save_figure(fig, out / "monte_carlo.png")
    table = batch.table()
    rows = ["position_noise,latency,episodes,tracking_rmse_mean,tracking_rmse_p95,min_target_distance_min"]
    for noise in sorted(set(table["tracker.position_noise"].tolist())):
        for lat in sorted(set(table["tracker.latency"].tolist())):
            sel = (table["tracker.position_noise"] == noise) & (table["tracker.latency"] == lat)
            rmse = table["tracking_rmse"][sel]
            rows.append(f"{noise:g},{lat:g},{int(sel.sum())},{np.mean(rmse):.5f},"
                        f"{np.percentile(rmse, 95):.5f},{np.min(table['min_target_distance'][sel]):.4f}")
    (out / "monte_carlo.csv").write_text("\n".join(rows) + "\n")
    print(f"{len(batch)} episodes in {elapsed:.1f} s, {batch.summary()['failures']} failed")
    print("\n".join(rows))
    return [out / "monte_carlo.png", out / "monte_carlo.csv"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default=DEFAULT_OUT, type=Path)
    parser.add_argument("--seeds", type=int, default=200)
    args = parser.parse_args()
    for path in main(args.out, args.seeds):
        print(f"wrote {path}")
