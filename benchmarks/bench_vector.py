"""Batched PendubotTrack-v0: env-steps/s against SyncVectorEnv, SB3 VecEnv, compile costs.

Prints one table. Random actions are pre-generated; resets (autoresets) are included in
the timing. Run on one core: ``taskset -c 0 python -m benchmarks.bench_vector``. Each rate
is measured over five windows: the median by wall clock, the median and the best by process
CPU time (on a shared virtual machine the hypervisor steals CPU time, which inflates the
wall-clock figures, and the neighbours' load changes from second to second; the steal share
is printed).

    python -m benchmarks.bench_vector [--seconds 0.5] [--skip-expert] [--json FILE]

``--json FILE`` also writes the measurements with their provenance (date, commit, command,
CPU affinity, load): ``python -m benchmarks.regenerate_docs`` renders the table of
``docs/performance.md`` from ``benchmarks/results/bench_vector/results.json``
(``python -m benchmarks.regenerate_docs --slow --only performance-vector`` re-measures it).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_env  # noqa: F401
from benchmarks.provenance import provenance, write_results

COLD = """
import time; t0 = time.perf_counter()
from pendubot_env.vector import PendubotTrackVectorEnv
t1 = time.perf_counter()
import numpy as np
env = PendubotTrackVectorEnv(16); env.reset(seed=0); env.step(np.zeros((16, 1), np.float32))
t2 = time.perf_counter(); print(t1 - t0, t2 - t1)
"""


def rate(step, actions, seconds: float, windows: int = 5) -> tuple[float, float, float]:
    """Env-steps/s over ``windows`` runs of ``seconds`` each: median by wall clock, median
    and best by process CPU time (the latter excludes time the hypervisor steals from a
    virtual CPU, which is large on shared cloud machines; the best window is the one least
    disturbed by the machine's neighbours, as ``timeit`` takes the minimum)."""
    step(actions[0])
    walls, cpus = [], []
    for _ in range(windows):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while True:
            for a in actions:
                step(a)
            n += len(actions)
            if time.perf_counter() - t0 > seconds:
                break
        m = n * actions.shape[1]
        walls.append(m / (time.perf_counter() - t0))
        cpus.append(m / (time.process_time() - c0))
    return float(np.median(walls)), float(np.median(cpus)), max(cpus)


def steal_fraction() -> float | None:
    """Share of this CPU's time stolen by the hypervisor so far (Linux /proc/stat)."""
    try:
        cpu = sorted(os.sched_getaffinity(0))[0]
        with open("/proc/stat") as f:
            for line in f:
                if line.startswith(f"cpu{cpu} "):
                    v = [int(x) for x in line.split()[1:]]
                    return v[7] / sum(v[:8])
    except (AttributeError, OSError, IndexError, ValueError):
        return None
    return None


def compile_times(cache_dir: str | None) -> tuple[float, float]:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, "-c", COLD], env=env, capture_output=True, text=True, check=True
    )
    a, b = out.stdout.split()
    return float(a), float(b)


def _provenance(argv: list[str]) -> dict[str, Any]:
    return provenance(" ".join(["python", "-m", "benchmarks.bench_vector", *argv]))


Row = tuple[str, str, str, str]


def _rate_row(name: str, step: Any, acts: np.ndarray, seconds: float, **kw: Any) -> Row:
    r, rc, best = rate(step, acts, seconds, **kw)
    return (name, f"{r:,.0f}", f"{rc:,.0f}", f"{best:,.0f}")


def batched_rows(rng: np.random.Generator, seconds: float) -> tuple[list[Row], float, float]:
    """The batched vector env at each N (and at N = 4096 with one substep): the rows, and
    the rate at N = 4096 by wall clock and by CPU time (the floors' figures)."""
    rows: list[Row] = []
    for n in (1, 16, 256, 4096, 65536):
        env = gym.make_vec("PendubotTrack-v0", num_envs=n, vectorization_mode="vector_entry_point")
        env.reset(seed=0)
        acts = rng.uniform(-1, 1, (max(2, 20000 // n), n, 1)).astype(np.float32)
        r, rc, best = rate(env.step, acts, seconds)
        rows.append((f"batched VectorEnv N={n}", f"{r:,.0f}", f"{rc:,.0f}", f"{best:,.0f}"))
        if n == 4096:
            r_batched, rc_batched = r, rc
    env = gym.make_vec(
        "PendubotTrack-v0", num_envs=4096, vectorization_mode="vector_entry_point", substeps=1
    )
    env.reset(seed=0)
    acts = rng.uniform(-1, 1, (5, 4096, 1)).astype(np.float32)
    rows.append(_rate_row("batched N=4096, substeps=1 (NOT default)", env.step, acts, seconds))
    return rows, r_batched, rc_batched


def sync_rows(
    rng: np.random.Generator, seconds: float, r_batched: float
) -> tuple[list[Row], float]:
    """``SyncVectorEnv`` at N = 4096 and the batched env's ratio to it (wall clock)."""
    sync = gym.make_vec("PendubotTrack-v0", num_envs=4096, vectorization_mode="sync")
    sync.reset(seed=0)
    acts = rng.uniform(-1, 1, (3, 4096, 1)).astype(np.float32)
    r_sync, rc, best = rate(sync.step, acts, seconds, windows=3)
    ratio = r_batched / r_sync
    return [
        ("SyncVectorEnv N=4096", f"{r_sync:,.0f}", f"{rc:,.0f}", f"{best:,.0f}"),
        ("ratio batched / Sync at N=4096 (wall)", f"{ratio:,.1f}x", "", ""),
    ], ratio


def sb3_row(rng: np.random.Generator, seconds: float) -> Row:
    from agents.rl.vec_env import PendubotSB3VecEnv

    sb3 = PendubotSB3VecEnv(4096)
    sb3.reset()
    acts = rng.uniform(-1, 1, (10, 4096, 1)).astype(np.float32)
    return _rate_row("SB3 VecEnv N=4096", sb3.step, acts, seconds)


def compile_rows() -> list[Row]:
    """Import and first step of the vector env in a fresh process, cold and warm cache."""
    with tempfile.TemporaryDirectory() as d:
        imp_c, first_c = compile_times(d)
        imp_w, first_w = compile_times(d)
    return [
        ("import vector env, cold cache (s)", f"{imp_c:.3f}", "", ""),
        ("first reset+step, cold cache (s)", f"{first_c:.3f}", "", ""),
        ("import vector env, warm cache (s)", f"{imp_w:.3f}", "", ""),
        ("first reset+step, warm cache (s)", f"{first_w:.3f}", "", ""),
    ]


def expert_row() -> Row:
    """The expert's 41 x 41 closed loops of 10 s at dt 0.001 through the batched driver."""
    try:
        from controllers.policy import SuperTwistingExpert
    except ImportError:
        return ("expert 41x41 x 10 s, dt=0.001", "controllers not available", "", "")
    from agents.evaluation.batch_rollout import batched_closed_loop

    g = np.linspace(-0.3, 0.3, 41)
    q1, q2 = np.meshgrid(0.5 * np.pi + g, g, indexing="ij")
    x0 = np.c_[q1.ravel(), q2.ravel(), np.zeros((1681, 2))]
    w0 = np.tile([0.0, 1.0], (1681, 1))
    expert = SuperTwistingExpert(dt=0.001)
    batched_closed_loop(expert, x0[:2], w0[:2], duration=0.01, dt=0.001, record=False)
    t0, c0 = time.perf_counter(), time.process_time()
    res = batched_closed_loop(expert, x0, w0, duration=10.0, dt=0.001, record=False)
    t, c = time.perf_counter() - t0, time.process_time() - c0
    fell = int(res.terminated.sum())
    return (f"expert 41x41 x 10 s, dt=0.001 (s; {fell} fell)", f"{t:.2f}", f"{c:.2f}", "")


def print_report(
    cores: list[int], steal: float | None, rows: list[Row], floors: dict[str, float]
) -> None:
    print(f"cores: {cores} (run under taskset -c 0 for one core)")
    if steal is not None:
        print(f"hypervisor steal on this CPU since boot: {100 * steal:.0f}%")
    print(f"{'measurement':<44}{'wall (median)':>16}{'CPU (median)':>14}{'CPU (best)':>14}")
    for name, val, cpu, best in rows:
        print(f"{name:<44}{val:>16}{cpu:>14}{best:>14}")
    print()
    print(
        "floors of the vector-env speed target (one run): N = 4096 >= 8M env-steps/s and >= "
        "200x SyncVectorEnv"
    )
    for what, value, floor, unit in (
        ("N = 4096, wall clock", floors["rate_4096_wall"], 8e6, "env-steps/s"),
        ("N = 4096, CPU time", floors["rate_4096_cpu"], 8e6, "env-steps/s"),
        ("ratio to SyncVectorEnv", floors["ratio"], 200.0, "x"),
    ):
        met = "met" if value >= floor else "NOT met"
        print(f"  {what:<26} {value:>14,.1f} {unit:<12} floor {floor:,.0f}: {met}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=0.5, help="time per window (5 windows per measurement)"
    )
    parser.add_argument("--skip-expert", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    prov = _provenance(sys.argv[1:])
    t_start = time.perf_counter()
    rng = np.random.default_rng(0)
    try:
        cores = sorted(os.sched_getaffinity(0))
    except AttributeError:
        cores = []
    rows, r_batched, rc_batched = batched_rows(rng, args.seconds)
    more, ratio = sync_rows(rng, args.seconds, r_batched)
    rows += [*more, sb3_row(rng, args.seconds), *compile_rows()]
    if not args.skip_expert:
        rows.append(expert_row())
    steal = steal_fraction()
    floors = {"rate_4096_wall": r_batched, "rate_4096_cpu": rc_batched, "ratio": ratio}
    if args.json is not None:
        prov["wall_seconds"] = round(time.perf_counter() - t_start, 1)
        if steal is not None:
            prov["steal_since_boot"] = round(steal, 3)
        write_results(args.json, {"provenance": prov, "rows": [list(r) for r in rows],
                                "floors": floors})  # fmt: skip
    print_report(cores, steal, rows, floors)


if __name__ == "__main__":
    main()
