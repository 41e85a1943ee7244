"""The safety filter: the study of docs/safety.md and what the filter costs the batch engine.

Run: ``.venv/bin/python benchmarks/bench_safety.py [--episodes 10000] [--seed 1] [--batch 2000]``. Prints
(never asserts), with the kernels already compiled (a warm-up run first):

- the safety study (``clusterspace study safety``) with the filter on, per group and in all: avoidance-region
  entries, robot-body overlaps, episodes and ticks with no safe command, failed jobs, stalls, the smallest
  clearances and the median escort tracking RMSE; and the same study with the filter off, for comparison;
- episode-steps per second of ``cs.simulate_batch`` on the built-in ``escort`` and ``obstacle`` missions with
  the filter on and off, and their ratio (the target: at least 70 % of the speed with the filter on).
"""

from __future__ import annotations

import argparse
import time

import clusterspace as cs
from clusterspace.missions import Mission
from clusterspace.reshape import ReshapeParams
from clusterspace.studies.commands import table
from clusterspace.studies.safety import run_study, summarise, without_filter


def steps_per_second(mission: Mission, episodes: int) -> float:
    start = time.perf_counter()
    cs.simulate_batch(mission, seeds=episodes)
    elapsed = time.perf_counter() - start
    ticks = mission.ticks(mission.duration)
    return episodes * ticks / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10_000, help="episodes of the study (default 10000)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the study's generator (default 1)")
    parser.add_argument("--batch", type=int, default=2000,
                        help="episodes of each speed run (default 2000: shorter ones vary more than "
                             "the filter costs)")
    args = parser.parse_args()

    run_study(8, args.seed)                      # compile the kernels
    run_study(8, args.seed, change=without_filter)
    for label, change in (("on", None), ("off", without_filter)):
        start = time.perf_counter()
        study = run_study(args.episodes, args.seed, change=change)
        elapsed = time.perf_counter() - start
        print(f"safety study, filter {label}: {args.episodes} episodes, seed {args.seed}, {elapsed:.1f} s")
        print(table(summarise(study)))
        print()

    print(f"batch speed ({args.batch} episodes each), episode-steps/s:")
    for name in ("escort", "obstacle"):
        mission = cs.load_mission(name)
        steps_per_second(mission, 8)
        steps_per_second(without_filter(mission), 8)
        on = steps_per_second(mission, args.batch)
        off = steps_per_second(without_filter(mission), args.batch)
        print(f"  {name:<10} filter on {on:12,.0f}   off {off:12,.0f}   on/off {on / off:6.1%}")
    # The reshape stage, which the built-in obstacle switches off to reproduce the paper's Fig. 3.
    obstacle = cs.load_mission("obstacle")
    reshaping = obstacle.replace(reshape=ReshapeParams())
    steps_per_second(reshaping, 8)
    on, off = steps_per_second(reshaping, args.batch), steps_per_second(obstacle, args.batch)
    print(f"  {'obstacle':<10} reshape on {on:11,.0f}   off {off:12,.0f}   on/off {on / off:6.1%}")


if __name__ == "__main__":
    main()
