"""Time the triangle's transforms and Jacobians: one configuration, and a batch of 10,000.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_kinematics.py``. Prints microseconds per call
(single configuration) and per configuration (batch). The public methods validate their input (shape,
finite values, singularities); the ``raw_*`` methods apply the compiled functions to every row as they
are.
"""

from __future__ import annotations

import timeit

import numpy as np

import clusterspace as cs


def per_call(fn, arg, number: int) -> float:
    """Best of five repeats, microseconds per call."""
    return min(timeit.repeat(lambda: fn(arg), number=number, repeat=5)) / number * 1e6


def main() -> None:
    tri = cs.cluster("triangle")
    rng = np.random.default_rng(0)
    R1 = tri.inverse([0.0, 0.0, 0.3, 0.1, -0.2, 0.4, 2.0, 2.0, np.pi / 3])
    C1 = tri.forward(R1)
    Rb = tri.inverse(np.column_stack([rng.uniform(-5, 5, (10000, 6)), rng.uniform(1, 3, (10000, 2)),
                                      rng.uniform(0.5, 2.5, 10000)]))
    Cb = tri.forward(Rb)
    print(f"{'function':<26}{'single (us/call)':>18}{'batch 10k (us/config)':>24}")
    for name, arg1, argb in (("forward", R1, Rb), ("inverse", C1, Cb), ("jacobian", R1, Rb),
                             ("inverse_jacobian", C1, Cb), ("condition_number", R1, Rb)):
        fn = getattr(tri, name)
        print(f"{name:<26}{per_call(fn, arg1, 2000):>18.2f}{per_call(fn, argb, 5) / 10000:>24.4f}")
    for name, arg1, argb in (("raw_forward", R1, Rb), ("raw_inverse", C1, Cb),
                             ("raw_jacobian", R1, Rb), ("raw_inverse_jacobian", C1, Cb)):
        fn = getattr(tri, name)
        print(f"{name:<26}{per_call(fn, arg1, 2000):>18.2f}{per_call(fn, argb, 5) / 10000:>24.4f}")


if __name__ == "__main__":
    main()
