"""One controller call, measured poses to robot commands: what a live loop (the bridge, the pilot) calls.

Run: ``.venv/bin/python benchmarks/bench_controller.py``. Replays the measurements of simulated runs at 50 Hz
through ``cs.ClusterController(mission).step`` and prints (never asserts) the microseconds per call, best of
5 passes over the run, for the triangle escort and the hexagon patrol.
"""

from __future__ import annotations

import time

import numpy as np

import clusterspace as cs
from clusterspace.sensing import TrackerParams


def per_call(mission: cs.Mission) -> float:
    run = cs.simulate(mission, duration=20.0)
    n = mission.definition().n_robots
    robots = [r.reshape(n, 3).copy() for r in run.measured_robots]
    targets = [t.copy() for t in run.measured_target]
    best = np.inf
    for _ in range(5):
        controller = cs.ClusterController(mission)
        start = time.perf_counter()
        for t, r, g in zip(run.t, robots, targets, strict=True):
            controller.step(float(t), r, g)
        best = min(best, (time.perf_counter() - start) / len(run.t))
    return float(best * 1e6)


def main() -> None:
    for name in ("escort", "patrol_hexagon"):
        mission = cs.load_mission(name).replace(tracker=TrackerParams(rate=50.0))
        start = time.perf_counter()
        cs.ClusterController(mission)
        built = time.perf_counter() - start
        print(f"{name}: ClusterController built in {built * 1e3:.0f} ms (kernels from the cache); "
              f"a call {per_call(mission):.1f} us (1001 calls per pass, best of 5)")


if __name__ == "__main__":
    main()
