"""Cold start: compiling the kernels into an empty cache, the triangle first, then each further cluster.

Run: ``.venv/bin/python benchmarks/bench_compile.py``. Each step runs in a fresh process with
``CLUSTERSPACE_CACHE_DIR`` pointing at a new temporary folder shared by the steps, and prints its wall time:
the first ``cs.simulate`` (the simulation loop, the controller and the triangle's kinematics compile), a
``cs.simulate_batch`` and a ``ClusterController`` (their own entry kernels), then a polygon mission and an
escort of a user-defined cluster (only that cluster's functions compile), then the same triangle run again
(everything loads from the cache).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

STEPS = {
    "triangle escort, first simulate": "cs.simulate(cs.load_mission('escort'), duration=1.0)",
    "simulate_batch of 4": "cs.simulate_batch(cs.load_mission('escort'), 4, duration=1.0)",
    "ClusterController": ("import numpy as np; m = cs.load_mission('escort'); "
                          "cs.ClusterController(m).step(0.0, np.array(m.initial_poses), np.zeros(2))"),
    "polygon 6 (patrol_hexagon)": "cs.simulate(cs.load_mission('patrol_hexagon'), duration=1.0)",
    "user cluster (side-length triangle)": (
        "import sys; sys.path.insert(0, 'benchmarks'); from bench_sim import side_length_triangle; "
        "from clusterspace.missions import MissionSpec; side_length_triangle(); "
        "cs.simulate(cs.load_mission('escort').replace(cluster='triangle_sides', "
        "mission=MissionSpec('escort', (2.0, 2.0, 2.0))), duration=1.0)"),
    "triangle escort again (cache warm)": "cs.simulate(cs.load_mission('escort'), duration=1.0)",
}


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "CLUSTERSPACE_CACHE_DIR": cache}
        for name, code in STEPS.items():
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", f"import clusterspace as cs; {code}"], env=env, check=True)
            print(f"{name:<40} {time.perf_counter() - start:6.1f} s", flush=True)


if __name__ == "__main__":
    main()
