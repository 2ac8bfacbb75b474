"""Cold start: how long a fresh install waits for its first step, with an empty numba cache.

Every run is a new interpreter with its own empty ``NUMBA_CACHE_DIR``, so it compiles what it
needs from scratch, as on a fresh install. Three measurements, the median of ``--runs`` runs
each (default 3):

* ``gym.make``: from the interpreter's start (``import pendubot_env`` included) to the return
  of the first ``step`` of ``gym.make("PendubotTrack-v0")``; target <= 5 s;
* ``make_vec``: the same for ``gym.make_vec(..., num_envs=8,
  vectorization_mode="vector_entry_point")``; target <= 15 s;
* ``pendubot reproduce``: the whole command (the paper's 30 s scenario and its figure);
  target <= 20 s.

Run pinned to one core, on a machine as quiet as you can get::

    taskset -c 0 python -m benchmarks.bench_cold_start
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

MAKE = """
import time
t0 = time.perf_counter()
import numpy as np
import gymnasium as gym
import pendubot_env
env = gym.make("PendubotTrack-v0")
env.reset(seed=0)
env.step(np.zeros(1, np.float32))
print(time.perf_counter() - t0)
"""

MAKE_VEC = """
import time
t0 = time.perf_counter()
import numpy as np
import gymnasium as gym
import pendubot_env
env = gym.make_vec("PendubotTrack-v0", num_envs=8, vectorization_mode="vector_entry_point")
env.reset(seed=0)
env.step(np.zeros((8, 1), np.float32))
print(time.perf_counter() - t0)
"""

TARGETS = {"gym.make": 5.0, "make_vec": 15.0, "pendubot reproduce": 20.0}


def _startup() -> float:
    """Seconds for an interpreter that does nothing: included in every measurement."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


def _run(kind: str, cache: str, out: str) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "MPLBACKEND": "Agg"}
    if kind == "pendubot reproduce":
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "agents.cli", "reproduce", "--out", out]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        return time.perf_counter() - t0
    code = MAKE if kind == "gym.make" else MAKE_VEC
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
    )
    inner = float(res.stdout.strip().splitlines()[-1])
    # the wall time of the whole interpreter, start-up included (what a user waits for)
    return max(inner, time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per measurement (median)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    print(f"python {sys.version.split()[0]}, affinity {sorted(os.sched_getaffinity(0))}, "
          f"interpreter start-up {_startup():.2f} s")  # fmt: skip
    rows = []
    for kind, target in TARGETS.items():
        times = []
        for _ in range(args.runs):
            with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
                times.append(_run(kind, cache, out))
        med = statistics.median(times)
        rows.append((kind, med, times, target))
    print()
    print("| measurement | median (s) | runs (s) | target (s) | met |")
    print("|---|---|---|---|---|")
    for kind, med, times, target in rows:
        runs = ", ".join(f"{t:.2f}" for t in times)
        met = "yes" if med <= target else "NO"
        print(f"| {kind} | {med:.2f} | {runs} | <= {target:g} | {met} |")


if __name__ == "__main__":
    main()
