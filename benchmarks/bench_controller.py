"""One controller call, measured poses to robot commands (what a real-robot loop calls), plain vs compiled.

Run: ``.venv/bin/python benchmarks/bench_controller.py``. Replays the measurements of a plain escort run at
50 Hz through ``ClusterController(mission, 1).step`` and ``CompiledController(mission).step`` and prints
(never asserts) the microseconds per call, best of 5 passes over the run, and their ratio.
"""

from __future__ import annotations

import time

import numpy as np

import clusterspace as cs
from clusterspace.compiled import CompiledController
from clusterspace.controller import ClusterController
from clusterspace.sensing import TrackerParams


def main() -> None:
    base = cs.load_mission("escort")
    mission = base.replace(tracker=TrackerParams(rate=50.0))
    run = cs.simulate(mission, duration=20.0, engine="plain")
    n = mission.definition().n_robots
    robots = [r.reshape(n, 3).copy() for r in run.measured_robots]
    targets = [t.copy() for t in run.measured_target]

    def plain_pass() -> None:
        controller = ClusterController(mission, 1)
        for t, r, g in zip(run.t, robots, targets, strict=True):
            controller.step(float(t), r[None], g[None])

    def compiled_pass() -> None:
        controller = CompiledController(mission)
        for t, r, g in zip(run.t, robots, targets, strict=True):
            controller.step(float(t), r, g)

    start = time.perf_counter()
    CompiledController(mission).step(0.0, robots[0], targets[0])
    print(f"first compiled call (compile or cache load): {time.perf_counter() - start:.2f} s")
    results = {}
    for name, fn in (("plain", plain_pass), ("compiled", compiled_pass)):
        best = np.inf
        for _ in range(5):
            start = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - start)
        results[name] = best / len(run.t) * 1e6
    print(f"controller call, escort at 50 Hz ({len(run.t)} calls per pass): plain {results['plain']:.1f} us, "
          f"compiled {results['compiled']:.1f} us, ratio {results['plain'] / results['compiled']:.0f}x")


if __name__ == "__main__":
    main()
