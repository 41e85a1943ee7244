"""Simulation speed, plain vs compiled engine: the built-in escort at a 50 Hz control loop for 200 s.

Run: ``.venv/bin/python benchmarks/bench_sim.py [--batch 1000] [--plain-batch 100]``. Prints (never
asserts) control steps per second for one episode on each engine after a warm-up; episode-steps per
second for a batch with ``cs.simulate_batch`` (per-episode metrics only: the compiled engine runs episodes
in parallel over numba's threads and accumulates the metrics in its loop; the plain one broadcasts over
a smaller batch) and for a compiled batch that records every tick; the ratios; the compiled engine's
first call in this process (compile or cache load) and in a fresh process (the on-disk cache); and the
import times.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import clusterspace as cs
from clusterspace.sensing import TrackerParams
from clusterspace.sim import run_episodes

DURATION = 200.0


def mission() -> cs.Mission:
    base = cs.load_mission("escort")
    tracker = base.tracker
    return base.replace(tracker=TrackerParams(rate=50.0, position_noise=tracker.position_noise,
                                              heading_noise=tracker.heading_noise,
                                              latency=tracker.latency))


def timed(fn: object, repeat: int = 1) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()  # type: ignore[operator]
        best = min(best, time.perf_counter() - start)
    return best


def subprocess_seconds(code: str, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, stdout=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--plain-batch", type=int, default=100)
    args = parser.parse_args()
    m = mission()
    ticks = round(DURATION * m.tracker.rate) + 1
    print(f"escort, control loop {m.tracker.rate:g} Hz, physics {m.physics_rate:g} Hz, {DURATION:g} s "
          f"= {ticks} ticks, avoidance on")

    first = timed(lambda: run_episodes(m, [1], duration=1.0, engine="compiled"))
    cold = subprocess_seconds("import clusterspace as cs, time; m = cs.load_mission('escort'); "
                              "cs.simulate(m, duration=1.0, engine='compiled')", repeat=3)
    print(f"compiled engine, first call in this process: {first:.2f} s "
          f"(compile, or load from the on-disk cache); a whole fresh process running 1 s: {cold:.2f} s")

    plain = timed(lambda: run_episodes(m, [1], duration=DURATION, engine="plain"))
    compiled = timed(lambda: run_episodes(m, [1], duration=DURATION, engine="compiled"), repeat=5)
    print(f"one episode:  plain {ticks / plain:12,.0f} steps/s ({plain:.2f} s)   "
          f"compiled {ticks / compiled:12,.0f} steps/s ({compiled:.3f} s)   ratio {plain / compiled:.0f}x")

    pb = args.plain_batch
    plain_batch = timed(lambda: cs.simulate_batch(m, pb, duration=DURATION, engine="plain", chunk_size=pb))
    plain_rate = pb * ticks / plain_batch
    print(f"plain, batch of {pb}: {plain_rate:12,.0f} episode-steps/s ({plain_batch:.1f} s)")
    b = args.batch
    cs.simulate_batch(m, 2, duration=1.0, engine="compiled")   # warm up (compile or load) the batch kernel
    compiled_batch = timed(lambda: cs.simulate_batch(m, b, duration=DURATION, engine="compiled"))
    compiled_rate = b * ticks / compiled_batch
    print(f"compiled, batch of {b}: {compiled_rate:12,.0f} episode-steps/s ({compiled_batch:.1f} s; "
          f"cs.simulate_batch, chunks of 100, metrics accumulated in the loop)   "
          f"ratio to plain {compiled_rate / plain_rate:.0f}x")
    recorded = timed(lambda: run_episodes(m, list(range(pb)), duration=DURATION, engine="compiled"))
    print(f"compiled, batch of {pb} with trajectories: {pb * ticks / recorded:12,.0f} episode-steps/s "
          f"({recorded:.1f} s; run_episodes: every tick recorded, metrics computed from the arrays)")

    help_code = ("import sys; from clusterspace.cli import main; sys.argv = ['clusterspace', '--help']\n"
                 "try:\n    main()\nexcept SystemExit:\n    pass")
    help_time = subprocess_seconds(help_code)
    import_time = subprocess_seconds("import clusterspace")
    baseline = subprocess_seconds("pass")
    print(f"python -c pass {baseline * 1e3:.0f} ms; import clusterspace {import_time * 1e3:.0f} ms; "
          f"clusterspace --help {help_time * 1e3:.0f} ms (best of 5, whole process)")


if __name__ == "__main__":
    main()
