"""What the ``dds`` extra costs at start-up: the ROS wheels' re-exec of every Python process, and rclpy.

``ros-wheels-bootstrapper`` (installed with the ROS 2 wheels of the ``dds`` extra) puts a ``.pth`` file in
the environment that, on every Python start without ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` set, computes an
``LD_LIBRARY_PATH`` with the wheels' libraries and re-executes the interpreter with it (the same process
id, a second start-up). This prints whole-process wall times (best of 5) in this environment:

* as a fresh process starts (the re-exec included), and
* with the guard variable and that ``LD_LIBRARY_PATH`` already set (what the re-exec leaves for the child
  processes: no re-exec; the same as an environment without the extra, plus the ``.pth`` import),

for ``python -c pass``, ``import clusterspace``, ``clusterspace --help``, ``import rclpy``, and a process
that opens and closes one ``dds`` node (``open_node``: an rclpy context, node and executor thread).

Run: ``.venv/bin/python benchmarks/bench_ros2_startup.py`` (needs the ``dds`` extra).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
NODE = ("from clusterspace.ros2.nodes import open_node; from clusterspace.ros2.transport import Transport; "
        "open_node('startup', Transport(middleware='dds', domain_id=211)).close()")
CASES = [
    ("python -c pass", [sys.executable, "-c", "pass"]),
    ("import clusterspace", [sys.executable, "-c", "import clusterspace"]),
    ("clusterspace --help", [sys.executable, "-m", "clusterspace.cli", "--help"]),
    ("import rclpy", [sys.executable, "-c", "import rclpy, rclpy.node"]),
    ("open and close a dds node", [sys.executable, "-c", NODE]),
]


def best_ms(command: list[str], env: dict[str, str], runs: int = 5) -> float:
    best = float("inf")
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        best = min(best, time.perf_counter() - start)
    return best * 1e3


def main() -> None:
    # This process was re-executed already: its LD_LIBRARY_PATH has the ROS libraries, and the guard is set.
    fresh = {k: v for k, v in os.environ.items() if k != GUARD}
    fresh["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    bootstrapped = {**fresh, GUARD: "1"}
    if not os.environ.get(GUARD):
        print("no ROS wheels' bootstrap in this environment (is the dds extra installed?)")
    print(f"{'whole process, best of 5':<26}{'fresh start':>14}{'guard already set':>20}")
    for name, command in CASES:
        print(f"{name:<26}{best_ms(command, fresh):>11.0f} ms{best_ms(command, bootstrapped):>17.0f} ms",
              flush=True)


if __name__ == "__main__":
    main()
