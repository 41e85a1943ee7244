"""Cost of one control step as the cluster grows: polygon clusters of n = 3, 6, 12, 24 robots.

Run: ``.venv/bin/python benchmarks/bench_step.py``. For each n it builds an escort mission around a
regular polygon, and prints the microseconds of one controller call (measured poses to robot commands,
what a real-robot loop calls) and of one whole simulated control tick (tracker, controller and physics),
for one episode and per episode in a batch of 100 (kernels warm), and the memory of the arrays a batch
of 1,000 episodes simulates with (metrics only), of which the scratch of the safety filter and the
kinematics (one per thread, not per episode).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

import clusterspace as cs
from clusterspace.clusters import polygon
from clusterspace.missions import MissionSpec
from clusterspace.sim import run_episodes
from clusterspace.sim.run import _batch, build_loop


def mission_for(n: int) -> cs.Mission:
    base = cs.load_mission("escort")
    radius = 0.4 * n / math.pi + 1.2            # keeps neighbours about 0.8 m apart
    shape = polygon.regular_shape(n, radius)
    angles = 2 * math.pi * np.arange(n) / n
    poses = tuple((float(1.2 * radius * math.sin(a)), float(1.2 * radius * math.cos(a)), 0.0) for a in angles)
    return base.replace(cluster="polygon", cluster_size=n, initial_poses=poses, duration=20.0,
                        metrics=dataclasses.replace(base.metrics, transient=0.0),
                        mission=MissionSpec(type="escort", shape=shape))


def per_call(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - start) / repeat)
    return best * 1e6


def megabytes(value: object) -> float:
    """The bytes of every array in a (nested) tuple of arrays, in MB."""
    if isinstance(value, np.ndarray):
        return value.nbytes / 1e6
    return sum(megabytes(v) for v in value) if isinstance(value, tuple) else 0.0


def main() -> None:
    print(f"{'n':>4}{'controller step (us)':>24}{'sim tick, 1 episode (us)':>28}"
          f"{'sim tick / episode, B=100 (us)':>34}{'B=1000 arrays (MB)':>22}{'of which scratch':>18}")
    for n in (3, 6, 12, 24):
        mission = mission_for(n)
        controller = cs.ClusterController(mission)
        poses = np.asarray(mission.initial_poses, dtype=np.float64)
        target = np.zeros(2)
        step = per_call(lambda c=controller, p=poses, g=target: c.step(0.0, p, g), 200)
        ticks = mission.duration * mission.tracker.rate + 1
        run_episodes(mission, [1], duration=1.0)
        start = time.perf_counter()
        run_episodes(mission, [1])
        single = (time.perf_counter() - start) / ticks * 1e6
        start = time.perf_counter()
        run_episodes(mission, list(range(100)))
        batch = (time.perf_counter() - start) / ticks / 100 * 1e6
        lp = build_loop(_batch(mission, list(range(1000))), mission.definition(), 0)
        memory, scratch = megabytes(lp), megabytes((lp.tick.safety, lp.tick.work))
        print(f"{n:>4}{step:>24.1f}{single:>28.1f}{batch:>34.2f}{memory:>22.1f}{scratch:>18.2f}")


if __name__ == "__main__":
    main()
