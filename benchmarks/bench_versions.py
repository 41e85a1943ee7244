"""The speed of this checkout against another version of clusterspace, measured side by side.

Run: ``git worktree add /tmp/before 7afd33d`` (the last commit before the one-engine rewrite), then
``.venv/bin/python benchmarks/bench_versions.py /tmp/before/src``. Each version runs in its own process
(``PYTHONPATH`` set to its ``src``), one after the other, on the built-in escort at a 50 Hz control loop for
200 s: one episode with metrics only (``episode_metrics``) and recorded (``run_episodes``), best of 8, and
``cs.simulate_batch`` of 1,000 episodes, best of 3. It prints episode-steps per second (never asserts). Only
API both versions have is used.

``--case polygon12`` measures instead the crossing 12-robot patrol of ``bench_sim.py`` (one episode, metrics
only, best of 7; both versions need ``clusters.polygon``). ``--rounds N`` runs the versions in turn N times,
so that a change of the machine's load shows as a change between rounds, not between versions.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

CODE = """
import time, clusterspace as cs
from clusterspace.sensing import TrackerParams
from clusterspace.sim import episode_metrics, run_episodes
b = cs.load_mission("escort"); t = b.tracker
m = b.replace(tracker=TrackerParams(rate=50.0, position_noise=t.position_noise, heading_noise=t.heading_noise,
                                    latency=t.latency))
run_episodes(m, [1], duration=1.0); episode_metrics(m, [1, 2], duration=1.0)
cs.simulate_batch(m, 2, duration=1.0)
def best(f, repeat):
    rates = []
    for _ in range(repeat):
        s = time.perf_counter(); f(); rates.append(1 / (time.perf_counter() - s))
    return max(rates)
ticks = 10001
metrics = ticks * best(lambda: episode_metrics(m, [1], duration=200.0), 8)
recorded = ticks * best(lambda: run_episodes(m, [1], duration=200.0), 8)
batch = 1000 * ticks * best(lambda: cs.simulate_batch(m, 1000, duration=200.0), 3)
print(f"one episode {metrics:>9,.0f} steps/s metrics only, {recorded:>9,.0f} recorded; "
      f"batch of 1000 {batch:>11,.0f} episode-steps/s")
"""


POLYGON12 = f"""
import sys, time
sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
from bench_sim import best, missions
from clusterspace.sim import episode_metrics
m = missions()["patrol, polygon 12"]
episode_metrics(m, [1], duration=1.0)
rate = 10001 / best(lambda: episode_metrics(m, [1], duration=200.0), 7)
print(f"crossing polygon 12 {{rate:>9,.0f}} steps/s metrics only")
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("others", nargs="*", metavar="SRC", help="the src folder of another version")
    parser.add_argument("--case", choices=("escort", "polygon12"), default="escort")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    here = Path(__file__).resolve().parents[1] / "src"
    code = CODE if args.case == "escort" else POLYGON12
    for _ in range(args.rounds):
        for label, src in (("this checkout", here), *((p, Path(p)) for p in args.others)):
            env = {**os.environ, "PYTHONPATH": str(src)}
            out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True,
                                 text=True)
            print(f"{label:<24} {out.stdout.strip()}", flush=True)


if __name__ == "__main__":
    main()
