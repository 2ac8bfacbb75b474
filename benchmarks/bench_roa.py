"""Wall time of region-of-attraction maps (the target: the expert's 41 x 41 map over 10 s in
under 60 s on this 2-core machine).

Each map is one batched closed loop (:func:`agents.evaluation.roa.region_of_attraction`) of grid**2
starts ``(q1, q2, 0, 0)`` with the paper's reference phase ``w0 = (0, 1)``. The first call of
each policy is repeated once, so the table shows warm times (numba kernels compiled and
cached) next to the first call's.

    python -m benchmarks.bench_roa [--grid 41] [--duration 10] [--dt 0.01] [--policy ...]
"""

from __future__ import annotations

import argparse
import os
import time

from agents.evaluation.roa import region_of_attraction
from agents.policies.registry import POLICY_NAMES, policy_label


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=41)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--dt", type=float, nargs="+", default=[0.01])
    parser.add_argument("--policy", nargs="+", default=list(POLICY_NAMES))
    args = parser.parse_args()
    print(
        f"{args.grid}x{args.grid} starts, {args.duration:g} s simulated; "
        f"cpu affinity {sorted(os.sched_getaffinity(0))}, load {os.getloadavg()[0]:.2f}"
    )
    print()
    print("| policy | dt (s) | env-steps | first call (s) | warm (s) | converged |")
    print("|---|---|---|---|---|---|")
    for dt in args.dt:
        for name in args.policy:
            t0 = time.perf_counter()
            region_of_attraction(name, grid=args.grid, duration=args.duration, dt=dt)
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            m = region_of_attraction(name, grid=args.grid, duration=args.duration, dt=dt)
            warm = time.perf_counter() - t0
            steps = args.grid**2 * round(args.duration / dt)
            print(
                f"| {policy_label(name)} | {dt:g} | {steps:,} | {first:.2f} | {warm:.2f} | "
                f"{m.fraction:.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
