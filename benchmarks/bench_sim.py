"""Simulation speed of the one engine: missions at a 50 Hz control loop for 200 s, one episode and a batch.

Run: ``.venv/bin/python benchmarks/bench_sim.py [--batch 1000]``. Prints (never asserts), with the kernels
already compiled (a warm-up run first): control steps per second of one episode recorded as
``cs.simulate`` records it and with metrics only (``episode_metrics``), for the triangle escort, the
hexagon patrol (polygon 6), a 12-robot polygon patrol twice and the escort of the user-defined
side-length triangle of ``docs/clusters.md`` (Newton's inverse); episode-steps per second of
``cs.simulate_batch`` of the triangle escort (best of three); the first call in this process and in a fresh
one; import and ``--help`` times.

The 12-robot patrol starts its robots mirrored (clockwise, where the formation numbers them
counter-clockwise), so each must cross the formation to its place: a crowd in which a fifth of the ticks
are stalled and some have no safe command, the safety filter's hardest case. The same patrol started in
place (counter-clockwise, as ``patrol_hexagon`` starts) is the second figure.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time

import clusterspace as cs
from clusterspace._jit import threads
from clusterspace.clusters import polygon
from clusterspace.missions import MissionSpec
from clusterspace.sensing import TrackerParams
from clusterspace.sim import episode_metrics, loop, run_episodes

DURATION = 200.0


def at_50_hz(mission: cs.Mission) -> cs.Mission:
    t = mission.tracker
    return mission.replace(tracker=TrackerParams(rate=50.0, position_noise=t.position_noise,
                                                 heading_noise=t.heading_noise, latency=t.latency))


def side_length_triangle() -> cs.ClusterDefinition:
    """The user-defined cluster of docs/clusters.md whose shape is the three side lengths (no inverse)."""
    import sympy as sp

    from clusterspace.clusters import user

    x1, y1, t1, x2, y2, t2, x3, y3, t3 = robot = sp.symbols("x1 y1 theta1 x2 y2 theta2 x3 y3 theta3",
                                                            real=True)
    heading = sp.atan2(2 * x1 - x2 - x3, 2 * y1 - y2 - y3)
    forward = [(x1 + x2 + x3) / 3, (y1 + y2 + y3) / 3, heading, *(t + heading for t in (t1, t2, t3)),
               sp.sqrt((x2 - x1)**2 + (y2 - y1)**2), sp.sqrt((x3 - x2)**2 + (y3 - y2)**2),
               sp.sqrt((x1 - x3)**2 + (y1 - y3)**2)]
    definition = user.define_cluster(
        "triangle_sides", robot, sp.symbols("xc yc thetac phi1 phi2 phi3 d12 d23 d31", real=True), forward,
        units=["m", "m", "rad", "rad", "rad", "rad", "m", "m", "m"], shape_variables=["d12", "d23", "d31"])
    user.register_cluster(definition, replace=True)
    return definition


def missions() -> dict[str, cs.Mission]:
    escort = at_50_hz(cs.load_mission("escort"))
    twelve = polygon.regular_shape(12, 3.0)
    angles = [2 * math.pi * i / 12 for i in range(12)]
    side_length_triangle()
    hexagon = at_50_hz(cs.load_mission("patrol_hexagon"))

    def patrol(way: float) -> cs.Mission:   # way -1: counter-clockwise, as the formation numbers them
        return hexagon.replace(cluster_size=12, mission=MissionSpec("patrol", twelve, rate=math.radians(6)),
                               initial_poses=tuple((way * 2.4 * math.sin(a), 2.4 * math.cos(a), 0.0)
                                                   for a in angles))

    return {
        "escort (triangle)": escort,
        "patrol_hexagon (polygon 6)": hexagon,
        "patrol, polygon 12": patrol(1.0),
        "patrol, polygon 12, started in place": patrol(-1.0),
        "escort, user side-length triangle": escort.replace(cluster="triangle_sides",
                                                            mission=MissionSpec("escort", (2.0, 2.0, 2.0))),
    }


def best(fn: object, repeat: int = 3) -> float:
    seconds = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()  # type: ignore[operator]
        seconds = min(seconds, time.perf_counter() - start)
    return seconds


def fresh_process(code: str, repeat: int = 5) -> float:
    return best(lambda: subprocess.run([sys.executable, "-c", code], check=True, stdout=subprocess.DEVNULL),
                repeat)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    args = parser.parse_args()
    cases = missions()
    escort = cases["escort (triangle)"]
    ticks = escort.ticks(DURATION)
    print(f"control loop 50 Hz, physics {escort.physics_rate:g} Hz, {DURATION:g} s = {ticks} ticks, "
          "avoidance on")
    first = best(lambda: run_episodes(escort, [1], duration=1.0), 1)
    compiled = sum(loop.run.stats.cache_misses.values()) > 0
    fresh = fresh_process("import clusterspace as cs; cs.simulate(cs.load_mission('escort'), duration=1.0)",
                          3)
    how = "kernels compiled: the cache did not have them" if compiled else "kernels loaded from the cache"
    print(f"first run in this process {first:.2f} s ({how}); a fresh process simulating 1 s: {fresh:.2f} s")
    for name, mission in cases.items():
        run_episodes(mission, [1], duration=1.0)   # warm up (load this cluster's functions)
        recorded = best(lambda m=mission: run_episodes(m, [1], duration=DURATION))
        metrics = best(lambda m=mission: episode_metrics(m, [1], duration=DURATION))
        print(f"one episode, {name:<38} {ticks / recorded:>10,.0f} steps/s recorded   "
              f"{ticks / metrics:>10,.0f} steps/s metrics only")
    cs.simulate_batch(escort, 2, duration=1.0)
    batch = best(lambda: cs.simulate_batch(escort, args.batch, duration=DURATION), 3)
    print(f"cs.simulate_batch, escort, {args.batch} episodes: {args.batch * ticks / batch:,.0f} "
          f"episode-steps/s (best of 3, {batch:.1f} s; chunks of 100 over {threads()} threads, metrics "
          "accumulated in the loop)")
    help_code = ("import sys; from clusterspace.cli import main; sys.argv = ['clusterspace', '--help']\n"
                 "try:\n    main()\nexcept SystemExit:\n    pass")
    print(f"python -c pass {fresh_process('pass') * 1e3:.0f} ms; import clusterspace "
          f"{fresh_process('import clusterspace') * 1e3:.0f} ms; clusterspace --help "
          f"{fresh_process(help_code) * 1e3:.0f} ms (best of 5, whole process)")


if __name__ == "__main__":
    main()
