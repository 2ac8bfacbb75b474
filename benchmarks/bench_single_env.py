"""Steps per second of the single env, PendubotTrack-v0/v1/v2 against Acrobot-v1, in one process.

Each env is made with ``gym.make`` and stepped through ``.unwrapped`` (no wrappers: the env's
own cost), with pre-generated random actions, resetting whenever an episode ends (the resets
are in the timing). The envs take turns window by window, so that a change of the machine's
load hits all of them alike; each rate is the median over the windows, by wall clock and by
process CPU time (on a shared machine the CPU-time figure is the steadier one). Pin it to one
core::

    taskset -c 0 python -m benchmarks.bench_single_env [--steps 50000] [--windows 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401  (registers the ids)
from benchmarks.provenance import provenance, write_results

PENDUBOT_IDS = ("PendubotTrack-v0", "PendubotTrack-v1", "PendubotTrack-v2")
BASELINE_ID = "Acrobot-v1"


def run_window(env: Any, actions: list[Any]) -> tuple[float, float]:
    """Wall and CPU seconds of ``len(actions)`` steps (with the resets they need)."""
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - t0, time.process_time() - c0


def measure(steps: int, windows: int) -> dict[str, tuple[float, float]]:
    """Median steps/s (wall, CPU) of each env id."""
    rng = np.random.default_rng(0)
    pend = [np.array([a], dtype=np.float32) for a in rng.uniform(-1.0, 1.0, steps)]
    acro = [int(a) for a in rng.integers(0, 3, steps)]
    with warnings.catch_warnings():  # v0 and v1 are "out of date": measured all the same
        warnings.simplefilter("ignore", DeprecationWarning)
        envs = {env_id: gym.make(env_id).unwrapped for env_id in (*PENDUBOT_IDS, BASELINE_ID)}
    acts = {env_id: pend for env_id in PENDUBOT_IDS} | {BASELINE_ID: acro}
    for env_id, env in envs.items():  # warm up: compiled kernels, caches
        run_window(env, acts[env_id][:2000])
    times: dict[str, list[tuple[float, float]]] = {env_id: [] for env_id in envs}
    for _ in range(windows):
        for env_id, env in envs.items():
            times[env_id].append(run_window(env, acts[env_id]))
    for env in envs.values():
        env.close()
    return {
        env_id: (
            steps / statistics.median(t[0] for t in ts),
            steps / statistics.median(t[1] for t in ts),
        )
        for env_id, ts in times.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000, help="steps per window")
    parser.add_argument("--windows", type=int, default=7, help="windows per env (median)")
    parser.add_argument("--json", type=Path, default=None, help="write the rates here")
    args = parser.parse_args()
    prov = provenance("python -m benchmarks.bench_single_env " + " ".join(sys.argv[1:]))
    rates = measure(args.steps, args.windows)
    base_wall, base_cpu = rates[BASELINE_ID]
    print(f"single env, unwrapped: median of {args.windows} windows of {args.steps} steps")
    print(f"{'env':<20}{'steps/s (wall)':>16}{'steps/s (CPU)':>16}{'x Acrobot (wall)':>18}"
          f"{'x Acrobot (CPU)':>17}")  # fmt: skip
    for env_id, (wall, cpu) in rates.items():
        print(f"{env_id:<20}{wall:>16,.0f}{cpu:>16,.0f}{wall / base_wall:>18.2f}"
              f"{cpu / base_cpu:>17.2f}")  # fmt: skip
    if args.json is not None:
        rows = [{"env": k, "wall": w, "cpu": c} for k, (w, c) in rates.items()]
        write_results(args.json, {"provenance": prov, "steps": args.steps,
                                  "windows": args.windows, "baseline": BASELINE_ID,
                                  "rows": rows})  # fmt: skip
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
